"""Bad inputs are refused with a ValueError whose message names the offending field."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from dhc_env import CylinderParams, DHCEnv, DriftSpec, LuGreParams, Profile, make_drift


@pytest.fixture
def env(env_id: str) -> gym.Env:
    e = gym.make(env_id)
    e.reset(seed=0)
    return e


# ----- actions ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_action(env: gym.Env, value: float) -> None:
    with pytest.raises(ValueError, match=r"^action must be finite"):
        env.step(np.array([value], dtype=np.float32))


@pytest.mark.parametrize("shape", [(2,), (1, 1), (0,)])
def test_wrong_action_shape(env: gym.Env, shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"^action must have shape \(1,\)"):
        env.step(np.zeros(shape, dtype=np.float32))


def test_out_of_range_action_is_clipped_not_refused(env: gym.Env) -> None:
    for _ in range(env.unwrapped.delay[1] + 1):  # the action acts after the delay
        _, _, _, _, info = env.step(np.array([3.0], dtype=np.float32))
    assert info["u"] == pytest.approx(5e-5)  # ACTION_SCALE * 1


def test_bad_reset_state(env: gym.Env) -> None:
    with pytest.raises(ValueError, match=r"options\['state'\]"):
        env.reset(options={"state": (0.0, 0.0, 0.0)})
    with pytest.raises(ValueError, match=r"options\['state'\]"):
        env.reset(options={"state": (0.0, 0.0, math.nan, 0.0)})


# ----- cylinder parameters ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("m", -1.0),
        ("A", 0.0),
        ("V0", -5e-4),
        ("beta", -7e8),
        ("ps", 0.0),
        ("x_limit", -1.0),
        ("Cd", 1.5),
        ("kc", -1e-11),
    ],
)
def test_bad_cylinder_value(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        CylinderParams(**{field: value})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", ["A", "m", "beta", "kc"])
def test_non_finite_cylinder_value(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^{field} must be finite"):
        CylinderParams(**{field: value})


def test_non_numeric_cylinder_value() -> None:
    with pytest.raises(ValueError, match=r"^m must be a real number"):
        CylinderParams(m="500")  # type: ignore[arg-type]


def test_bad_steps_per_rev() -> None:
    with pytest.raises(ValueError, match=r"^steps_per_rev"):
        CylinderParams(steps_per_rev=0)
    with pytest.raises(ValueError, match=r"^steps_per_rev"):
        gym.make("DHC-Step-v0", steps_per_rev=1.5)


def test_unstable_loop_from_wide_valve() -> None:
    """Kv grows with w; Routh gives Kv < beta Kce / V0 = 140 1/s, i.e. w < 0.1686 m."""
    w_crit = 0.0848 * 140.0 / CylinderParams().Kv
    assert CylinderParams(w=0.98 * w_crit).is_stable()
    with pytest.raises(ValueError, match=r"unstable.*Kv = 1\d\d.*1/s.*raise kc/ctp or lower w"):
        CylinderParams(w=1.02 * w_crit)
    with pytest.raises(ValueError, match=r"unstable.*Kv"):
        CylinderParams(w=0.2)


def test_unstable_loop_without_leakage() -> None:
    """kc = ctp = 0: no pressure damping (Kce = 0), the Routh coefficient a2 vanishes."""
    with pytest.raises(ValueError, match=r"unstable.*Kce = kc \+ ctp = 0"):
        CylinderParams(kc=0.0, ctp=0.0)


def test_unknown_cylinder_field() -> None:
    with pytest.raises(ValueError, match=r"unknown CylinderParams field\(s\) \['bogus'\]"):
        gym.make("DHC-Step-v0", cylinder={"bogus": 1.0})


def test_bad_cylinder_through_make() -> None:
    with pytest.raises(ValueError, match=r"^m must be"):
        gym.make("DHC-Step-v0", cylinder={"m": -1.0})


# ----- friction parameters ----------------------------------------------------------------------------------
def test_stiction_below_coulomb() -> None:
    with pytest.raises(ValueError, match=r"^Fs must be >= Fc"):
        LuGreParams(Fs=100.0, Fc=400.0)


def test_stiction_below_coulomb_through_make() -> None:
    with pytest.raises(ValueError, match=r"^Fs must be >= Fc"):
        gym.make("DHC-Step-v0", friction={"Fs": 100.0})


@pytest.mark.parametrize(
    ("field", "value"), [("Fc", -1.0), ("vs", 0.0), ("sigma0", -1.0), ("sigma1", -1.0), ("sigma2", -1.0)]
)
def test_bad_friction_value(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        LuGreParams(**{field: value})


@pytest.mark.parametrize("field", ["Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2"])
def test_non_finite_friction_value(field: str) -> None:
    with pytest.raises(ValueError, match=rf"^{field} must be finite"):
        LuGreParams(**{field: math.inf})


def test_bristles_needed_with_stiction() -> None:
    with pytest.raises(ValueError, match=r"^sigma0 must be > 0 when Fs > 0"):
        LuGreParams(sigma0=0.0)


def test_unknown_friction_field() -> None:
    with pytest.raises(ValueError, match=r"unknown LuGreParams field\(s\) \['mu'\]"):
        gym.make("DHC-Step-v0", friction={"mu": 0.1})


# ----- drift --------------------------------------------------------------------------------------------------
def test_unknown_drift_scenario() -> None:
    with pytest.raises(ValueError, match=r"unknown drift scenario 'bogus'"):
        gym.make("DHC-Step-v0", drift="bogus")


def test_drift_of_wrong_type() -> None:
    with pytest.raises(ValueError, match=r"^drift must be"):
        make_drift(3)  # type: ignore[arg-type]


def test_unknown_profile_kind() -> None:
    with pytest.raises(ValueError, match=r"unknown drift profile kind 'bogus'"):
        Profile("bogus")
    with pytest.raises(ValueError, match=r"unknown drift profile kind 'bogus'"):
        gym.make("DHC-Step-v0", drift={"profiles": {"Fc": {"kind": "bogus"}}})


def test_unknown_friction_field_in_drift_spec() -> None:
    with pytest.raises(ValueError, match=r"unknown drift parameter 'mu' in drift spec"):
        DriftSpec({"mu": Profile("linear", amplitude=0.1)})
    with pytest.raises(ValueError, match=r"unknown drift parameter 'mu' in drift spec"):
        gym.make("DHC-Step-v0", drift={"profiles": {"mu": {"kind": "linear"}}})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"amplitude": math.nan}, "amplitude"),
        ({"scale": -1.0}, "scale"),
        ({"duration": 0.0}, "duration"),
        ({"start": math.inf}, "start"),
        ({"scale": (2.0, 1.0)}, "scale"),
        ({"amplitude": (0.1,)}, "amplitude"),
    ],
)
def test_bad_profile_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=rf"^Profile\.{field}"):
        Profile("linear", **kwargs)


def test_profile_given_as_non_profile() -> None:
    with pytest.raises(ValueError, match=r"drift profile for 'Fc' must be a Profile"):
        DriftSpec({"Fc": {"kind": "linear"}})  # type: ignore[dict-item]


# ----- environment options ----------------------------------------------------------------------------------
def test_unknown_task() -> None:
    with pytest.raises(ValueError, match=r"unknown task 'bogus'"):
        gym.make("DHC-Step-v0", task="bogus")


def test_unknown_integrator() -> None:
    with pytest.raises(ValueError, match=r"unknown integrator 'rk45'"):
        gym.make("DHC-Step-v0", integrator="rk45")


@pytest.mark.parametrize("substeps", [0, -5, 2.5, True, 10**6])
def test_bad_substeps(substeps: object) -> None:
    with pytest.raises(ValueError, match=r"^substeps must be"):
        gym.make("DHC-Step-v0", substeps=substeps)


def test_unknown_sensor_noise_channel() -> None:
    with pytest.raises(ValueError, match=r"unknown sensor_noise channel 'q'"):
        gym.make("DHC-Step-v0", sensor_noise={"q": 1e-6})


@pytest.mark.parametrize("std", [-1e-6, math.nan, math.inf])
def test_bad_sensor_noise_std(std: float) -> None:
    with pytest.raises(ValueError, match=r"sensor_noise\['x'\] must be"):
        gym.make("DHC-Step-v0", sensor_noise={"x": std})


def test_bad_preset() -> None:
    with pytest.raises(ValueError, match=r"^preset must be"):
        gym.make("DHC-Step-v0", preset="bogus")


@pytest.mark.parametrize("dt", [0.0, -1e-3, 1.0])
def test_bad_dt(dt: float) -> None:
    with pytest.raises(ValueError, match=r"^dt must be"):
        DHCEnv(dt=dt)


def test_bad_duration() -> None:
    with pytest.raises(ValueError, match=r"^duration must be"):
        DHCEnv(duration=1e-4)


def test_bad_render_mode() -> None:
    with pytest.raises(ValueError, match=r"^render_mode must be"):
        DHCEnv(render_mode="human")
