"""The v1 plant: sensor models, actuation delay, hydraulic drift, the nominal-model rule, and v0 kept bit for bit."""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.base import PlantModel, actual_model, plant_model
from dhc_bench.agents.pid import PIDController
from dhc_bench.eval.metrics import Trajectory, iae
from dhc_bench.eval.rollout import rollout
from dhc_env import SENSING_PROFILES, DHCVectorEnv, SensingParams

CONTROLLERS = {
    "PID-B": lambda env, **kw: PIDController(env, **kw),
    "PID-A": lambda env, **kw: PIDController(env, tuning="A", **kw),
    "adaptive": lambda env, **kw: AdaptiveController(env, **kw),
    "adaptive-fixed": lambda env, **kw: AdaptiveController(env, adapt=False, **kw),
}
MISMATCH = {"beta": 4.9e8, "m": 750.0}


def _actions(n: int, seed: int = 0, amplitude: float = 0.05) -> np.ndarray:
    return (amplitude * np.random.default_rng(seed).uniform(-1, 1, size=(n, 1))).astype(np.float32)


# ----- v0 stays the paper's plant, bit for bit ------------------------------------------------------------
def test_v0_pid_step_iae_is_unchanged() -> None:
    ep = rollout(lambda env: PIDController(env), "DHC-Step-v0", seed=0)
    assert iae(Trajectory.from_infos(ep.infos)) == 3.4529986063139135e-05


def test_v0_is_ideal_and_undelayed_v1_realistic_and_delayed() -> None:
    v0, v1 = gym.make("DHC-Step-v0").unwrapped, gym.make("DHC-Step-v1").unwrapped
    assert v0.sensing == SENSING_PROFILES["ideal"] and v0.delay == (0, 0) and v0.version == 0
    assert v1.sensing == SENSING_PROFILES["realistic"] and v1.delay == (1, 1) and v1.version == 1
    assert set(dhc_env.V1_IDS) <= set(dhc_env.ENV_IDS)
    assert {i.replace("-v0", "-v1") for i in dhc_env.PAPER_IDS} == set(dhc_env.V1_IDS)


# ----- sensors -------------------------------------------------------------------------------------------------
def test_v1_observation_holds_no_exact_signal() -> None:
    env = gym.make("DHC-Ramp-v1")
    obs, info = env.reset(seed=0)
    v_err, x_err, p_err, f_err = [], [], [], []
    for a in _actions(400):
        obs, _, _, _, info = env.step(a)
        sig = obs.astype(np.float64) * dhc_env.OBS_SCALES
        x_err.append(sig[4] - info["x"])
        v_err.append(sig[5] - info["v"])
        p_err.append(sig[6] - info["p"])
        f_err.append(sig[7] - info["F_L"])
    s = SensingParams()
    # encoder: quantized to 0.1 um, noise 0.05 um; pressure: noise 1e4 Pa; load cell: 2 N offset, 1 N noise
    assert 0.3 * s.x_noise < np.std(x_err) < 3 * (s.x_noise + s.x_resolution)
    assert 0.8 * s.p_noise < np.std(p_err) < 1.2 * s.p_noise
    assert abs(np.mean(f_err) - s.load_offset) < 0.3 and 0.8 < np.std(f_err) < 1.2
    assert np.all(np.array(v_err[50:]) != 0.0)  # once moving, the velocity is an estimate, never the true one


def test_encoder_reading_is_quantized() -> None:
    env = gym.make("DHC-Step-v1", sensing={"x_noise": 0.0})
    env.reset(seed=0)
    for a in _actions(50):
        obs, *_ = env.step(a)
        x_m = float(obs[4]) * 1e-4
        assert abs(x_m / 1e-7 - round(x_m / 1e-7)) < 1e-3


def test_velocity_observer_tracks_a_creep_without_lag() -> None:
    """On the ramp the estimate is unbiased and beats differencing the 0.1 um counts."""
    env = gym.make("DHC-Ramp-v1", delay=0)
    ctrl = AdaptiveController(env)
    obs, _ = env.reset(seed=0)
    v_hat, v_true, x_m = [], [], []
    for k in range(2000):
        a, _ = ctrl.predict(obs, episode_start=k == 0)
        obs, _, term, _, info = env.step(a)
        assert not term
        v_hat.append(float(obs[5]) * 1e-3)
        x_m.append(float(obs[4]) * 1e-4)
        v_true.append(info["v"])
    v_hat, v_true = np.array(v_hat[500:]), np.array(v_true[500:])
    v_diff = np.diff(np.array(x_m))[499:] / 1e-3
    assert abs(np.mean(v_hat) - 5e-5) < 2e-6
    assert np.std(v_hat - v_true) < 0.7 * np.std(v_diff - v_true)


def test_sensor_noise_is_seeded_and_vector_equals_single() -> None:
    kwargs = {"drift": "randomized", "delay": (0, 3), "random_init": True}
    envs = DHCVectorEnv(3, task="tracking", version=1, **kwargs)
    obs_v, _ = envs.reset(seed=7)
    singles = [gym.make("DHC-Tracking-v1", **kwargs) for _ in range(3)]
    obs_s = [e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs_v, np.array(obs_s))
    acts = _actions(300, 1)
    for a in acts:
        obs_v, r_v, *_ = envs.step(np.repeat(a[None], 3, axis=0))
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a)
            np.testing.assert_array_equal(obs_v[i], o)
            assert r_v[i] == r
    # a different seed draws different noise
    e2 = gym.make("DHC-Tracking-v1", **kwargs)
    assert not np.array_equal(e2.reset(seed=8)[0], singles[0].reset(seed=7)[0])


# ----- actuation delay -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_shifts_the_applied_command(delay: int) -> None:
    env = gym.make("DHC-Step-v1", delay=delay)
    env.reset(seed=0)
    acts = _actions(30)
    for k, a in enumerate(acts):
        _, _, _, _, info = env.step(a)
        expected = float(acts[k - delay][0]) if k >= delay else 0.0
        assert info["u"] == dhc_env.ACTION_SCALE * expected


def test_delay_range_is_drawn_per_reset_and_seeded() -> None:
    env = gym.make("DHC-Step-v1", delay=(0, 4))
    drawn = set()
    for seed in range(20):
        env.reset(seed=seed)
        drawn.add(int(env.unwrapped._batch.dly[0]))
    assert drawn <= set(range(5)) and len(drawn) >= 3
    env.reset(seed=3)
    d3 = int(env.unwrapped._batch.dly[0])
    env.reset(seed=3)
    assert int(env.unwrapped._batch.dly[0]) == d3


def test_one_sample_of_delay_changes_results() -> None:
    def run(delay: int) -> float:
        ep = rollout(lambda env: PIDController(env), "DHC-Step-v0", env_kwargs={"delay": delay})
        return iae(Trajectory.from_infos(ep.infos))

    assert run(1) > run(0) * 1.05


# ----- hydraulic drift ------------------------------------------------------------------------------------------
def test_hydraulic_drift_dict_form() -> None:
    env = gym.make("DHC-Step-v1", drift={"profiles": {"beta": {"kind": "constant", "scale": 0.7}}})
    _, info = env.reset(seed=0)
    assert info["hydraulics"]["beta"] == pytest.approx(0.7 * 7e8)
    _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert info["hydraulics"]["beta"] == pytest.approx(0.7 * 7e8)
    assert info["friction"]["Fc"] == 400.0  # friction does not drift


def test_named_hydraulic_scenarios() -> None:
    env = gym.make("DHC-Step-v1", drift="oil_warmup")
    _, info0 = env.reset(seed=0)
    for _ in range(2000):
        _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert info0["hydraulics"]["beta"] == pytest.approx(7e8)
    assert info["hydraulics"]["beta"] == pytest.approx(0.7 * 7e8, rel=1e-3)  # linear over the 2 s
    assert info["hydraulics"]["ctp"] == pytest.approx(2.5 * 5e-12, rel=1e-3)
    assert info["hydraulics"]["kc"] == pytest.approx(2.5 * 9.5e-11, rel=1e-3)
    assert gym.make("DHC-Step-v1", drift="payload").reset(seed=0)[1]["hydraulics"]["m"] == pytest.approx(750)
    assert gym.make("DHC-Step-v1", drift="supply_sag").reset(seed=0)[1]["hydraulics"]["ps"] == pytest.approx(5.95e6)


def test_hydraulic_drift_changes_the_dynamics_like_the_mismatched_plant() -> None:
    """A constant drift of beta and m is the same plant as cylinder={...} (kq, Kce recomputed exactly)."""

    def iae_of(**kw: object) -> float:
        ep = rollout(lambda env: PIDController(env), "DHC-Step-v0", env_kwargs=kw)
        return iae(Trajectory.from_infos(ep.infos))

    drifted = iae_of(
        drift={"profiles": {"beta": {"kind": "constant", "scale": 0.7}, "m": {"kind": "constant", "scale": 1.5}}}
    )
    assert drifted == pytest.approx(iae_of(cylinder=MISMATCH), rel=1e-9)
    assert drifted != iae_of()
    sag = iae_of(drift={"profiles": {"ps": {"kind": "constant", "scale": 0.8}}})
    assert sag == pytest.approx(iae_of(cylinder={"ps": 0.8 * 7e6}), rel=1e-9)


def test_randomized_scenario_draws_friction_hydraulics_and_sensing() -> None:
    env = gym.make("DHC-Tracking-v1", drift="randomized")
    seen = []
    for seed in range(3):
        env.reset(seed=seed)
        prm = env.unwrapped._batch.prm[0]
        seen.append(prm.copy())
    seen = np.array(seen)
    from dhc_env.plant import PARAM_COLUMNS

    for field in ("Fc", "sigma0", "beta", "kc", "ps", "m", "x_noise", "p_noise", "load_offset"):
        col = seen[:, PARAM_COLUMNS[field]]
        assert len(set(col.tolist())) == 3, field


def test_v0_scenarios_unchanged() -> None:
    assert set(dhc_env.SCENARIOS) >= {"none", "warmup", "wear", "random"}
    assert dhc_env.SCENARIOS["warmup"].columns == dhc_env.FRICTION_FIELDS
    assert dhc_env.SCENARIOS["random"].columns == dhc_env.FRICTION_FIELDS


# ----- the nominal-model rule ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("env_id", ["DHC-Triangle-v0", "DHC-Triangle-v1"])
def test_controllers_are_told_the_catalogue_never_the_plant(name: str, env_id: str) -> None:
    nominal = gym.make(env_id)
    mismatched = gym.make(env_id, cylinder=MISMATCH, friction={"Fc": 300.0}, delay=2, drift="wear")
    vec = DHCVectorEnv(2, task="triangle", version=int(env_id[-1]), cylinder=MISMATCH)
    wrapped = gym.wrappers.RecordEpisodeStatistics(gym.make(env_id, cylinder=MISMATCH))
    obs_seq = []
    obs, _ = mismatched.reset(seed=0)
    for a in _actions(300, 5):
        obs, *_ = mismatched.step(a)
        obs_seq.append(obs)
    make = CONTROLLERS[name]
    ctrls = [make(nominal), make(mismatched), make(vec), make(wrapped), make(plant_model(mismatched))]
    for c in ctrls:
        assert c.model == nominal.unwrapped.nominal
    actions = [[c.predict(o, episode_start=k == 0)[0] for k, o in enumerate(obs_seq)] for c in ctrls]
    for other in actions[1:]:
        np.testing.assert_array_equal(np.array(actions[0]), np.array(other))


def test_more_knowledge_is_explicit_and_on_the_card() -> None:
    env = gym.make("DHC-Step-v1", cylinder=MISMATCH)
    told = AdaptiveController(env, model=actual_model(env))
    assert told.model.cylinder.beta == 4.9e8 and told.model.cylinder.m == 750.0
    assert told.describe()["told"] == "designer-supplied model"
    assert told.describe()["knows"].startswith("designer-supplied hydraulic and LuGre parameters")
    assert AdaptiveController(env).describe()["told"] == "nominal (catalogue) model"
    assert AdaptiveController(env).describe()["knows"].startswith("nominal hydraulic and LuGre parameters")
    assert isinstance(plant_model(env), PlantModel) and plant_model(env).cylinder.beta == 7e8


def test_plant_model_from_the_sb3_adapter(one_torch_thread: None) -> None:
    from dhc_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("DHC-Step-v1", n_envs=2, seed=0, cylinder=MISMATCH)
    assert plant_model(venv) == gym.make("DHC-Step-v1").unwrapped.nominal
    with pytest.raises(TypeError, match="expected a DHC environment"):
        plant_model(object())


# ----- bounded work and bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"friction": {"Fc": 1e-9, "Fs": 1e-9}},
        {"friction": {"sigma0": 1.3e16}},
        {"friction": {"sigma2": 1.2e8}},
        {"friction": {"Fc": 2e-4}},
        {"drift": {"profiles": {"sigma0": {"kind": "constant", "scale": 1e12}}}},
    ],
    ids=["tiny-friction", "stiff-bristles", "huge-viscous", "tiny-coulomb", "drift-1e12"],
)
def test_configs_that_used_to_hang_end_in_bounded_time(kwargs: dict) -> None:
    env = gym.make("DHC-Step-v0", **kwargs)
    env.reset(seed=0)
    t0 = time.perf_counter()
    steps = 0
    for a in _actions(200, 2, amplitude=0.5):
        obs, _, term, _, info = env.step(a)
        steps += 1
        assert np.all(np.isfinite(obs))
        if term:
            assert info["termination_reason"] in dhc_env.core.TERMINATION_REASONS
            break
    # a generous bound on wall time (the unbounded split took minutes per step)
    assert time.perf_counter() - t0 < 30.0, steps


def test_integration_limit_is_a_termination_reason() -> None:
    env = gym.make("DHC-Step-v0", friction={"Fc": 1e-9, "Fs": 1e-9})
    env.reset(seed=0, options={"state": (0.0, 0.01, 0.0, 0.0)})
    _, reward, term, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert term and info["termination_reason"] == "integration_limit"
    assert math.isfinite(info["F_f"]) and reward == -dhc_env.core.TERMINATION_PENALTY


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sensing": "perfect"}, r"unknown sensing profile 'perfect'; allowed: \['ideal', 'realistic'\]"),
        ({"sensing": {"x_noise": -1.0}}, r"x_noise must be >= 0"),
        ({"sensing": {"p_noise": math.nan}}, r"p_noise must be finite"),
        ({"sensing": {"v_bandwidth": 2000.0}}, r"sensing.v_bandwidth must be < 1/dt = 1000 rad/s"),
        ({"sensing": {"lag": 1.0}}, r"unknown SensingParams field\(s\) \['lag'\]"),
        ({"sensing": 3}, r"sensing must be a SensingParams, a dict of its fields or None"),
        ({"delay": -1}, r"delay must lie in \[0, 50\] control periods"),
        ({"delay": 51}, r"delay must lie in \[0, 50\] control periods"),
        ({"delay": (2, 1)}, r"delay must lie in \[0, 50\] control periods with low <= high"),
        ({"delay": 1.5}, r"delay must be an integer in \[0, 50\]"),
        ({"version": 2}, r"version must be one of \[0, 1\]"),
        ({"sensor_noise": {"x": 1e-7}}, r"sensor_noise is the v0 option for ideal sensing"),
        ({"drift": {"profiles": {"mu": {"kind": "constant"}}}}, r"unknown drift parameter 'mu'"),
        ({"drift": {"profiles": [1]}}, r"drift\['profiles'\] must be a dict"),
        ({"drift": {"profiles": {"beta": {"kind": "constant", "size": 2}}}}, r"unknown field\(s\) \['size'\]"),
        ({"drift": {"profiles": {"beta": {"kind": "wobble"}}}}, r"unknown drift profile kind 'wobble'"),
        ({"duration": 1e7}, r"duration must be in \[dt, 200\] s"),
        ({"dt": 1e-9}, r"dt must be in \[1e-05, 0.1\] s"),
        ({"friction": {1: 2}}, r"friction: field names must be strings"),
        ({"integrator": ["rk4"]}, r"unknown integrator \['rk4'\]"),
        ({"sensor_noise": "x"}, r"sensor_noise must be a dict"),
    ],
)
def test_bad_v1_options_are_refused_by_name(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make("DHC-Step-v1", **kwargs)


@pytest.mark.parametrize(
    "state",
    [(1e300, 0, 0, 0), (1e-5, 1e8, 1e9, 1e10), (0, 0, 0, math.inf)],
    ids=["huge-x", "huge-v", "inf-z"],
)
def test_reset_states_that_overflow_are_refused(state: tuple) -> None:
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match=r"options\['state'\]"):
        env.reset(seed=0, options={"state": state})


def test_observation_is_finite_from_reset_at_the_range_ends() -> None:
    env = gym.make("DHC-Step-v0", sensor_noise={"x": 1e-3, "v": 1.0, "p": 1e7})
    obs, _ = env.reset(seed=0, options={"state": (1.0, 10.0, 1e9, 1e-2)})
    assert np.all(np.isfinite(obs))


# ----- the baselines on the v1 catalogue ------------------------------------------------------------------------
def test_adaptive_law_picks_its_gains_from_the_catalogue() -> None:
    from dhc_bench.agents.adaptive import V1_GAINS, AdaptiveGains

    assert AdaptiveController(gym.make("DHC-Step-v0")).gains == AdaptiveGains()
    assert AdaptiveController(gym.make("DHC-Step-v1")).gains == V1_GAINS
    # a plant told v0's catalogue keeps the paper's design even with v1 sensors (the nominal-model rule)
    assert AdaptiveController(gym.make("DHC-Step-v0", sensing="realistic")).gains == AdaptiveGains()


@pytest.mark.parametrize(
    ("env_id", "bound"), [("DHC-Step-v1", 4.0e-6), ("DHC-Ramp-v1", 0.7e-6), ("DHC-Triangle-v1", 1.0e-6)]
)
def test_adaptive_law_on_v1_with_a_delay_margin(env_id: str, bound: float) -> None:
    """Measured 3.39 / 0.56 / 0.81 um s nominal; with one extra period of delay within 1.5x."""
    nominal = rollout(lambda env: AdaptiveController(env), env_id, seed=0)
    delayed = rollout(lambda env: AdaptiveController(env), env_id, seed=0, env_kwargs={"delay": 2})
    j_nom = iae(Trajectory.from_infos(nominal.infos))
    j_del = iae(Trajectory.from_infos(delayed.infos))
    assert not nominal.terminated and not delayed.terminated
    assert j_nom < bound
    assert j_del < 1.5 * j_nom
