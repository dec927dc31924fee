"""Property tests of the environment's inputs: a clear error naming a field, or a finite, bounded episode.

Each property draws keyword arguments of ``gym.make`` (friction, cylinder and sensing dicts,
drift specs in the dict form, delay, dt, duration, substeps, integrator, ...), reset states,
action sequences or malformed values, and checks one of two outcomes: a ``ValueError`` whose
message names a field, or an episode whose observations are finite float32 arrays and whose steps
each finish in bounded time. The runs are derandomized (the same examples every time) and small;
``make fuzz`` (:mod:`dhc_bench.bench.fuzz`) runs 10,000 cases. The regression tests at the end
are the reproducers the fuzzing found.
"""

from __future__ import annotations

import math
import time
from datetime import timedelta
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dhc_env
from dhc_bench.bench.fuzz import (
    BAD_OUTCOMES,
    Case,
    Result,
    make_case,
    names_a_field,
    run_case,
    run_fuzz,
)
from dhc_env import CylinderParams, DriftSpec, LuGreParams, Profile, SensingParams
from dhc_env.config import STATE_LIMITS
from dhc_env.drift import DRIFT_FIELDS, PROFILE_KINDS, PROFILE_RANGES
from dhc_env.params import CYLINDER_RANGES, FRICTION_RANGES, SENSING_RANGES, Range
from dhc_env.plant import METHODS

ENV_IDS = tuple(dhc_env.ENV_IDS)
#: Longest wall time of one step [s]: a step is at most MAX_SPLIT (256) times a normal one, a few ms
#: at 1000 substeps; the bound leaves room for a busy machine.
STEP_LIMIT = 2.0
#: The episodes of the properties [steps].
EPISODE = 30

FUZZ = settings(
    max_examples=40,
    deadline=timedelta(seconds=10),
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

HUGE = 10**400
JUNK = st.sampled_from(
    [math.nan, math.inf, -math.inf, HUGE, -HUGE, 1e308, 5e-324, True, None, "1", [1.0], 1 + 1j, b"x", {}, object()]
)


def in_range(rng: Range) -> st.SearchStrategy[float]:
    """Floats anywhere in ``rng`` (its ends included unless open)."""
    return st.floats(min_value=rng.low, max_value=rng.high, exclude_min=rng.low_open, allow_nan=False)


def near(default: float, rng: Range) -> st.SearchStrategy[float]:
    """Floats within a factor 3 of ``default``, clipped to ``rng``."""
    if default <= 0:
        return in_range(rng)
    return st.floats(-0.5, 0.5).map(lambda e: min(max(default * 10**e, rng.low), rng.high))


def value_for(rng: Range, default: float) -> st.SearchStrategy[Any]:
    """A value for a field: mostly near the default, some anywhere in the range, some out of it or junk."""
    return st.one_of(
        near(default, rng),
        in_range(rng),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-HUGE, max_value=HUGE),
        JUNK,
    )


@st.composite
def field_dict(draw: st.DrawFn, ranges: dict[str, Range], defaults: Any, max_size: int = 3) -> dict[str, Any]:
    names = draw(st.lists(st.sampled_from(sorted(ranges)), unique=True, max_size=max_size))
    return {n: draw(value_for(ranges[n], getattr(defaults, n))) for n in names}


def profile_value(name: str) -> st.SearchStrategy[Any]:
    rng = PROFILE_RANGES[name]
    plausible = {
        "amplitude": st.floats(-0.9, 1.5),
        "scale": st.floats(0.1, 10.0),
        "duration": st.floats(0.01, 10.0),
        "start": st.floats(-1.0, 2.0),
    }[name]
    pair = st.lists(plausible, min_size=2, max_size=2).map(sorted)
    return st.one_of(plausible, pair, in_range(rng), st.floats(), st.integers(-HUGE, HUGE), JUNK, st.lists(plausible))


@st.composite
def profile_dict(draw: st.DrawFn) -> dict[str, Any]:
    prof: dict[str, Any] = {"kind": draw(st.one_of(st.sampled_from(sorted(PROFILE_KINDS)), JUNK))}
    for name in draw(st.lists(st.sampled_from(sorted(PROFILE_RANGES)), unique=True)):
        prof[name] = draw(profile_value(name))
    return prof


DRIFT_DICTS = st.fixed_dictionaries(
    {"profiles": st.dictionaries(st.sampled_from(DRIFT_FIELDS), profile_dict(), max_size=4)},
    optional={"name": st.one_of(st.text(max_size=8), JUNK)},
)

FLOAT_ACTIONS = st.floats(allow_nan=False, allow_infinity=False, width=32).map(
    lambda x: np.array([x], dtype=np.float32)
)
MALFORMED_ACTIONS = st.sampled_from(
    [
        np.array([1 + 1j]),
        "abc",
        [[1.0], [2.0, 3.0]],
        object(),
        np.array(["1"]),
        HUGE,
        None,
        {"a": 1},
        np.array([math.nan], dtype=np.float32),
        np.zeros(2),
        np.zeros((1, 1)),
        b"\x00",
    ]
)


def _assert_observation(obs: Any) -> None:
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32 and obs.shape == (8,), repr(obs)
    assert np.all(np.isfinite(obs)), obs


def clear_error_or_finite_episode(env_id: str, kwargs: dict[str, Any], options: Any = None, actions: Any = None) -> str:
    """Make, reset and step; return ``"refused"`` (a ValueError naming a field) or ``"ran"``.

    Any other exception propagates (the property fails); so does a non-finite observation or reward,
    or a step slower than :data:`STEP_LIMIT`. A refused action (ValueError naming the action) is
    skipped and the episode goes on.
    """
    try:
        env = gym.make(env_id, **kwargs)
    except ValueError as err:
        assert type(err) is ValueError and names_a_field(str(err)), str(err)
        return "refused"
    try:
        obs, _ = env.reset(seed=0, options=options)
    except ValueError as err:
        assert type(err) is ValueError and names_a_field(str(err)), str(err)
        return "refused"
    _assert_observation(obs)
    if actions is None:
        actions = [np.array([a], dtype=np.float32) for a in np.sin(np.arange(EPISODE))]
    for a in actions:
        t0 = time.perf_counter()
        try:
            obs, reward, terminated, truncated, info = env.step(a)
        except ValueError as err:
            assert type(err) is ValueError and str(err).startswith("action must"), str(err)
            continue
        assert time.perf_counter() - t0 < STEP_LIMIT
        _assert_observation(obs)
        assert isinstance(reward, float) and math.isfinite(reward), reward
        if terminated:
            assert info["termination_reason"] in dhc_env.core.TERMINATION_REASONS
        if terminated or truncated:
            break
    return "ran"


# ----- properties over gym.make's keyword arguments ------------------------------------------------------
@FUZZ
@given(
    env_id=st.sampled_from(ENV_IDS),
    friction=st.one_of(st.none(), field_dict(FRICTION_RANGES, LuGreParams())),
    cylinder=st.one_of(st.none(), field_dict(CYLINDER_RANGES, CylinderParams())),
    sensing=st.one_of(st.none(), st.sampled_from(["ideal", "realistic"]), field_dict(SENSING_RANGES, SensingParams())),
)
def test_parameter_dicts(env_id: str, friction: Any, cylinder: Any, sensing: Any) -> None:
    kwargs = {
        k: v for k, v in {"friction": friction, "cylinder": cylinder, "sensing": sensing}.items() if v is not None
    }
    clear_error_or_finite_episode(env_id, kwargs)


@FUZZ
@given(env_id=st.sampled_from(ENV_IDS), drift=st.one_of(DRIFT_DICTS, st.sampled_from(sorted(dhc_env.SCENARIOS))))
def test_drift_specs(env_id: str, drift: Any) -> None:
    clear_error_or_finite_episode(env_id, {"drift": drift})


@FUZZ
@given(
    env_id=st.sampled_from(ENV_IDS),
    kwargs=st.fixed_dictionaries(
        {},
        optional={
            "delay": st.one_of(st.integers(-2, 52), st.tuples(st.integers(0, 50), st.integers(0, 50)), JUNK),
            "dt": st.one_of(st.floats(1e-5, 0.1), st.floats(), st.integers(-HUGE, HUGE), JUNK),
            "duration": st.one_of(st.floats(1e-3, 5.0), st.floats(), st.integers(-HUGE, HUGE), JUNK),
            "substeps": st.one_of(st.integers(1, 1000), st.integers(-HUGE, HUGE), JUNK),
            "integrator": st.one_of(st.sampled_from(sorted(METHODS)), st.text(max_size=6), JUNK),
            "sensor_noise": st.one_of(
                st.dictionaries(st.sampled_from("xvp"), st.one_of(st.floats(0.0, 1e-3), st.floats(), JUNK)), JUNK
            ),
            "steps_per_rev": st.one_of(st.integers(1, 10**7), st.integers(-HUGE, HUGE), JUNK),
            "random_init": st.one_of(st.booleans(), JUNK),
            "preset": st.one_of(st.sampled_from(["default", "paper"]), JUNK),
            "task": st.one_of(st.sampled_from(["step", "ramp", "triangle", "tracking"]), JUNK),
        },
    ),
)
def test_scalar_options(env_id: str, kwargs: dict[str, Any]) -> None:
    clear_error_or_finite_episode(env_id, kwargs)


# ----- reset states and actions ---------------------------------------------------------------------------
STATES = st.one_of(
    st.tuples(*(st.floats(-b, b) for b in STATE_LIMITS.values())),
    st.lists(st.one_of(st.floats(), st.integers(-HUGE, HUGE)), min_size=0, max_size=5),
    JUNK,
)


@FUZZ
@given(env_id=st.sampled_from(ENV_IDS), state=STATES)
def test_reset_states(env_id: str, state: Any) -> None:
    outcome = clear_error_or_finite_episode(env_id, {}, options={"state": state})
    if isinstance(state, tuple) and len(state) == 4:  # within STATE_LIMITS: always accepted
        assert outcome == "ran"


@FUZZ
@given(
    env_id=st.sampled_from(ENV_IDS),
    actions=st.lists(st.one_of(FLOAT_ACTIONS, FLOAT_ACTIONS, MALFORMED_ACTIONS), min_size=1, max_size=EPISODE),
)
def test_action_sequences(env_id: str, actions: list[Any]) -> None:
    assert clear_error_or_finite_episode(env_id, {}, actions=actions) == "ran"


# ----- the dataclasses directly -----------------------------------------------------------------------------
@FUZZ
@given(data=st.data())
def test_parameter_dataclasses_refuse_by_name(data: st.DataObject) -> None:
    for cls, ranges in (
        (CylinderParams, CYLINDER_RANGES),
        (LuGreParams, FRICTION_RANGES),
        (SensingParams, SENSING_RANGES),
    ):
        name = data.draw(st.sampled_from(sorted(ranges)))
        value = data.draw(value_for(ranges[name], getattr(cls(), name)))
        try:
            cls(**{name: value})
        except ValueError as err:
            assert names_a_field(str(err)), str(err)
            continue
        assert ranges[name].contains(value)  # accepted only inside the documented range


@FUZZ
@given(prof=profile_dict())
def test_profiles_refuse_by_name(prof: dict[str, Any]) -> None:
    try:
        spec = DriftSpec.from_dict({"profiles": {"Fc": prof}})
    except ValueError as err:
        assert "drift['profiles']['Fc']" in str(err) or "unknown drift profile kind" in str(err), str(err)
        return
    p = spec.profiles["Fc"]
    for name, rng in PROFILE_RANGES.items():
        v = getattr(p, name)
        assert all(rng.contains(x) for x in (v if isinstance(v, tuple) else (v,)))


# ----- the fuzz runner -------------------------------------------------------------------------------------
def test_fuzz_cases_are_clean() -> None:
    """A sample of the runner's cases, in this process: no case falls in a bad class."""
    results = [run_case(make_case(0, i, EPISODE)) for i in range(120)]
    bad = [(r.index, r.outcome, r.detail) for r in results if r.outcome in BAD_OUTCOMES]
    assert not bad, bad
    assert sum(r.outcome == "ok" for r in results) > 30  # most clean cases run an episode


def test_fuzz_cases_are_deterministic() -> None:
    a, b = make_case(7, 3), make_case(7, 3)
    assert a.describe() == b.describe()
    assert make_case(7, 3).describe() != make_case(8, 3).describe()


#: The case of :func:`test_fuzz_pool_runs_cases_and_reports_hangs` that never ends.
HANGING_CASE = 1
#: The pool's time limit of a case in that test [s]: a case takes milliseconds once its worker is up (at
#: most tens of ms with a cold numba cache: a worker loads or compiles the kernels before it reports
#: ready, and its start has a limit of its own), the hanging one forever.
POOL_TIMEOUT = 20.0


def _run_case_or_hang(case: Case) -> Result:
    """The pool's runner in the test: case :data:`HANGING_CASE` sleeps for good, the others run as usual."""
    if case.index == HANGING_CASE:
        time.sleep(1e6)
    return run_case(case)


def test_fuzz_pool_runs_cases_and_reports_hangs() -> None:
    """The worker pool returns one result per case; a case past its time limit is a hang, its worker replaced."""
    results = run_fuzz(4, seed=0, workers=1, timeout=POOL_TIMEOUT, steps=5, progress=False, runner=_run_case_or_hang)
    assert [r.index for r in results] == [0, 1, 2, 3]
    hung = results[HANGING_CASE]
    assert hung.outcome == "hang", hung
    assert hung.detail == f"no result within {POOL_TIMEOUT:g} s"
    # the other cases ran, the last two in the worker that replaced the hung one (there is one worker)
    others = [r for r in results if r.index != HANGING_CASE]
    assert all(r.outcome not in BAD_OUTCOMES for r in others), results
    assert [r.outcome for r in others] == [run_case(make_case(0, r.index, 5)).outcome for r in others]


@pytest.mark.parametrize(
    ("message", "names"),
    [
        ("m must be >= 0.001 and <= 1e+16 kg, got 0", True),
        ("drift['profiles']['Fc']: Profile.scale must be a number", True),
        ("options['state'] must be 4 finite numbers", True),
        ("The truth value of an array with more than one element is ambiguous. Use a.any() or a.all()", False),
        ("could not convert string to float: 'abc'", False),
        ("setting an array element with a sequence.", False),
    ],
)
def test_names_a_field(message: str, names: bool) -> None:
    assert names_a_field(message) is names


# ----- regressions: the reproducers -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"duration": math.inf}, r"^duration must be in \[dt, 200\] s"),
        ({"duration": HUGE}, r"^duration must be in \[dt, 200\] s"),
        ({"duration": math.nan}, r"^duration must be in"),
        ({"dt": HUGE}, r"^dt must be in \[1e-05, 0.1\] s"),
        ({"substeps": HUGE}, r"^substeps must be an integer in \[1, 1000\]"),
        ({"delay": HUGE}, r"^delay must lie in \[0, 50\]"),
        ({"steps_per_rev": HUGE}, r"^steps_per_rev must be None or an integer in \[1, 10000000\] steps/rev"),
        ({"cylinder": {"m": HUGE}}, r"^m must be >= 0.001 and <= 1e\+16 kg"),
        ({"cylinder": {"m": -HUGE}}, r"^m must be >= 0.001"),
        ({"cylinder": {"A": 1e200}}, r"^A must be >= 1e-06 and <= 10 m\^2"),
        ({"cylinder": {"V0": 5e-324}}, r"^V0 must be >= 1e-08"),
        ({"cylinder": {"Cd": 5e-324}}, r"^Cd must be >= 0.001 and <= 1,"),
        ({"cylinder": {"x_limit": 1e300}}, r"^x_limit must be >= 1e-06 and <= 10 m"),
        ({"cylinder": {"ps": 1e300}}, r"^ps must be >= 1000 and <= 1e\+09 Pa"),
        ({"cylinder": {"steps_per_rev": 10**7 + 1}}, r"^steps_per_rev must be None or an integer"),
        ({"friction": {"sigma0": HUGE}}, r"^sigma0 must be >= 0 and <= 1e\+17 N/m"),
        ({"friction": {"vs": 1e-300}}, r"^vs must be >= 1e-07 and <= 10 m/s"),
        ({"friction": {"Fc": "400"}}, r"^Fc must be a real number in \[0, 1e\+06\] N"),
        ({"friction": {"Fc": 1 + 1j}}, r"^Fc must be a real number"),
        ({"friction": {1: 2}}, r"^friction: field names must be strings"),
        ({"sensing": {"x_noise": HUGE}}, r"^x_noise must be >= 0 and <= 0.001 m"),
        ({"sensor_noise": "x"}, r"^sensor_noise must be a dict"),
        ({"sensor_noise": {"x": HUGE}}, r"^sensor_noise\['x'\] must be a finite standard deviation in \[0, 0.001\] m"),
        ({"sensor_noise": {1: 1e-6}}, r"^unknown sensor_noise channel 1"),
        ({"integrator": ["rk4"]}, r"^unknown integrator \['rk4'\]"),
        ({"random_init": np.array([1, 2])}, r"^random_init must be True or False"),
        ({"random_init": "yes"}, r"^random_init must be True or False"),
        ({"drift": {"profiles": [1]}}, r"^drift\['profiles'\] must be a dict"),
        (
            {"drift": {"profiles": {"Fc": {"kind": ["linear"]}}}},
            r"drift\['profiles'\]\['Fc'\]: unknown drift profile kind",
        ),
        (
            {"drift": {"profiles": {"Fc": {"kind": "linear", "duration": HUGE}}}},
            r"Profile\.duration must be a number in",
        ),
        ({"drift": {"profiles": {"Fc": {"kind": "sine", "duration": 0.0}}}}, r"Profile\.duration .*\[1e-06, 10000\] s"),
        ({"drift": {"profiles": {"Fc": {"kind": "linear", "scale": math.inf}}}}, r"Profile\.scale must be finite"),
        ({"drift": {"profiles": {"Fc": {"kind": "linear", "scale": 1e13}}}}, r"Profile\.scale .*\(0, 1e\+12\]"),
        ({"drift": {"profiles": {"Fc": {"kind": "linear", "start": "1"}}}}, r"Profile\.start must be a number in"),
        ({"drift": {"profiles": {"Fc": {"kind": "linear", "amplitude": [1, 2, 3]}}}}, r"Profile\.amplitude must be"),
        ({"drift": {"profiles": {"Fc": {"kind": "linear", "amplitude": [-1e3, 0]}}}}, r"Profile\.amplitude .*-100"),
    ],
)
def test_reproducers_are_refused_by_name(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make("DHC-Step-v0", **kwargs)


def test_profile_kind_of_unhashable_type() -> None:
    with pytest.raises(ValueError, match=r"^unknown drift profile kind \['linear'\]"):
        Profile(["linear"])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"substeps": 1000, "friction": {"Fc": 1e-9, "Fs": 1e-9}},
        {"friction": {"sigma0": 1e17}, "cylinder": {"m": 1e-3}},
        {"cylinder": {"beta": 1e11, "V0": 1e-8}},
        {"friction": {"sigma2": 1e9, "sigma1": 1e10}},
        {"drift": {"profiles": {"sigma0": {"kind": "random_walk", "duration": 1e-6, "amplitude": 100, "scale": 1e12}}}},
        {"drift": {"profiles": {"m": {"kind": "sine", "amplitude": -100, "duration": 1e-6}}}},
        {
            "drift": {
                "profiles": {"x_noise": {"kind": "random_walk", "duration": 1e-6, "amplitude": 100, "scale": 1e12}}
            }
        },
        {"drift": {"profiles": {"load_offset": {"kind": "constant", "scale": 1e12}}}, "sensing": {"load_offset": 1e5}},
        {"sensing": {"x_noise": 1e-3, "p_noise": 1e7, "load_noise": 1e5, "v_bandwidth": 828.0}},
        {"cylinder": {"x_limit": 10.0, "ps": 1e9}, "substeps": 1},
        {"dt": 0.1, "substeps": 1, "integrator": "euler"},
        {"dt": 1e-5, "duration": 2.0, "substeps": 1000},
    ],
    ids=[
        "frictionless-1000-substeps",
        "stiffest-bristles-lightest-mass",
        "stiffest-oil-smallest-volume",
        "largest-damping",
        "random-walk-sigma0-1e12",
        "sine-mass-negative-factor",
        "random-walk-encoder-noise",
        "load-offset-1e17",
        "noisiest-sensors",
        "widest-limits",
        "slowest-control-euler",
        "fastest-control",
    ],
)
def test_range_ends_run_finite_and_bounded(kwargs: dict[str, Any]) -> None:
    """Configs at the ends of the ranges (where overflows and hangs were found) give finite, bounded episodes."""
    for env_id in ("DHC-Step-v0", "DHC-Tracking-v1"):
        actions = [np.array([s], dtype=np.float32) for s in (1.0, -1.0) * (EPISODE // 2)]
        for state in (None, {"state": tuple(STATE_LIMITS.values())}):
            assert clear_error_or_finite_episode(env_id, kwargs, options=state, actions=actions) in ("ran", "refused")


def test_velocity_observer_is_refused_where_it_diverges() -> None:
    """The alpha-beta observer is stable for ``w_o dt < 2 (sqrt 2 - 1)``; past it the estimate diverged to -inf.

    Reproducer (fuzz seed 0, case 768): ``v_bandwidth = 471.8`` rad/s at ``dt = 2 ms`` (``w_o dt = 0.94``).
    """
    with pytest.raises(ValueError, match=r"sensing.v_bandwidth must be < 1/dt = 500 rad/s .* i.e. < 414.2 rad/s"):
        gym.make("DHC-Ramp-v0", sensing={"p_noise": 3.8e5, "v_bandwidth": 471.8}, dt=0.002)
    with pytest.raises(ValueError, match=r"sensing.v_bandwidth must be < .* i.e. < 828.4 rad/s"):
        gym.make("DHC-Step-v1", sensing={"v_bandwidth": 829.0})
    env = gym.make("DHC-Step-v1", sensing={"v_bandwidth": 828.0})  # just inside: a full episode stays finite
    env.reset(seed=0)
    for k in range(2000):
        obs, _, terminated, truncated, _ = env.step(np.array([(-1.0) ** (k // 50)], dtype=np.float32))
        _assert_observation(obs)
        if terminated or truncated:
            break


@pytest.mark.parametrize(
    "action",
    [np.array([1 + 1j]), "abc", [[1.0], [2.0, 3.0]], object(), np.array(["1"]), HUGE, None, {"a": 1}, b"\x00"],
    ids=["complex", "str", "ragged", "object", "str-array", "huge-int", "none", "dict", "bytes"],
)
def test_malformed_actions_are_refused_by_name(action: Any) -> None:
    env = gym.make("DHC-Step-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action must be real numbers of shape \(1,\) in \[-1, 1\]"):
        env.step(action)
    obs, *_ = env.step(np.zeros(1, dtype=np.float32))  # the env still steps
    _assert_observation(obs)


@pytest.mark.parametrize(
    "state",
    [[HUGE, 0, 0, 0], [1j, 0, 0, 0], ["1", "2", "3", "4"], [[0, 0], [0, 0]], [object()] * 4, "abcd"],
    ids=["huge-int", "complex", "strings", "nested", "objects", "str"],
)
def test_malformed_reset_states_are_refused_by_name(state: Any) -> None:
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match=r"^options\['state'\] must be 4 finite numbers .*\|x\| <= 1 m"):
        env.reset(seed=0, options={"state": state})


def test_array_as_reset_options_is_refused_by_name() -> None:
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match=r"^options must be a dict"):
        env.reset(seed=0, options=np.array([1.0, 2.0]))


@pytest.mark.parametrize("actions", [np.array([[1 + 1j]]), [["a"]], [[HUGE]]], ids=["complex", "str", "huge-int"])
def test_malformed_vector_actions_are_refused_by_name(actions: Any) -> None:
    envs = dhc_env.DHCVectorEnv(1)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions must be real numbers of shape \(1, 1\)"):
        envs.step(actions)
