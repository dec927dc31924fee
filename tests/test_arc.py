"""Adaptive robust control (agents/arc.py): equations, projection, knowledge, episodes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dhc_env
from dhc_bench.agents.arc import ARC_GAINS, ARCController, ARCGains, project
from dhc_bench.agents.base import PlantModel, plant_model
from dhc_env import OBS_SCALES, LuGreParams


def _obs(error=0.0, x_ref=0.0, v_ref=0.0, a_ref=0.0, x=0.0, v=0.0, p=0.0, F_L=0.0) -> np.ndarray:
    """An observation row from SI signals."""
    return (np.array([error, x_ref, v_ref, a_ref, x, v, p, F_L]) / OBS_SCALES).astype(np.float32)


def _si(obs: np.ndarray) -> list[float]:
    """The SI signals the controller reads back from a float32 observation."""
    return (obs.astype(np.float64) * OBS_SCALES).tolist()


def _hand_step(model: PlantModel, g: ARCGains, theta: list[float], sig: list[float], pressure_step: bool = False):
    """The documented equations, written out term by term (no code shared with the controller)."""
    c, f = model.cylinder, model.friction
    error, _x_ref, v_ref, a_ref, x, v, p, F_L = sig
    e1 = -error  # x - x_ref, from the observed tracking error
    alpha = v_ref - g.k * e1
    z2 = v - alpha
    alpha_dot = a_ref - g.k * (v - v_ref)
    alpha_f = v_ref - g.k_f * e1
    S = (f.Fc + (f.Fs - f.Fc) * math.exp(-((alpha_f / f.vs) ** 2))) * math.tanh(alpha_f / g.v_band)
    phi = [S, alpha, 1.0]
    lo = [g.scale_bounds[0], g.viscous_bounds[0] * f.sigma2, g.offset_bounds[0]]
    hi = [g.scale_bounds[1], g.viscous_bounds[1] * f.sigma2, g.offset_bounds[1]]
    F_a = c.m * alpha_dot + F_L + sum(t * ph for t, ph in zip(theta, phi, strict=True))
    h = sum((hi[i] - lo[i]) * abs(phi[i]) for i in range(3)) + g.delta
    F_d = F_a - g.ks * z2 - h * math.tanh(h * z2 / g.eps)
    kq_k1 = c.kq * c.k1
    if pressure_step:
        Q = c.A * v + c.Kce * p + (c.V0 / c.beta) * (0.0 - g.lambda_p * (p - F_d / c.A))
    else:
        Q = c.A * alpha + c.Kce * F_d / c.A  # tau_f = 0: no compressibility feed-forward
    u = (Q + kq_k1 * c.k2 * x) / (kq_k1 * c.k4)
    new = [min(hi[i], max(lo[i], theta[i] - g.gamma[i] * phi[i] * z2 * model.dt)) for i in range(3)]
    return u, new


@pytest.mark.parametrize("pressure_step", [False, True])
def test_equals_documented_equations_on_hand_computed_steps(pressure_step):
    env = gym.make("DHC-Ramp-v1")
    g = ARCGains(k=120.0, k_f=60.0, ks=3e4, eps=500.0, delta=80.0, gamma=(40.0, 5e11, 2e7), tau_f=0.0)
    ctrl = ARCController(env, gains=g, pressure_step=pressure_step)
    model = ctrl.model
    theta = [1.0, model.friction.sigma2, 0.0]
    rows = [
        _obs(error=2e-6, x_ref=5e-5, v_ref=5e-5, a_ref=0.0, x=4.8e-5, v=4.0e-5, p=1.2e5, F_L=3.0),
        _obs(error=-1e-6, x_ref=5.5e-5, v_ref=5e-5, a_ref=0.0, x=5.6e-5, v=6.5e-5, p=1.5e5, F_L=-1.0),
        _obs(error=5e-7, x_ref=6e-5, v_ref=-5e-5, a_ref=-1e-3, x=5.95e-5, v=-1e-5, p=-4e4, F_L=0.5),
    ]
    for i, row in enumerate(rows):
        action, _ = ctrl.predict(row, episode_start=(i == 0))
        u, theta = _hand_step(model, g, theta, _si(row), pressure_step)
        assert action.shape == (1,)
        assert float(action[0]) == pytest.approx(np.float32(u / model.action_scale), rel=1e-6, abs=1e-9)
        est = ctrl.estimates
        assert [est["theta_c"], est["theta_v"], est["theta_d"]] == pytest.approx(theta, rel=1e-12, abs=1e-12)
    # adaptation frozen while the reference stands still
    before = dict(ctrl.estimates)
    ctrl.predict(_obs(error=1e-6, x_ref=1e-4, x=0.99e-4, v=1e-4), episode_start=False)
    assert ctrl.estimates == before


def test_compressibility_feedforward_is_the_filtered_backward_difference():
    env = gym.make("DHC-Step-v1")
    g = ARCGains(tau_f=2e-3, gamma=(0.0, 0.0, 0.0))
    ctrl = ARCController(env, gains=g)
    ref = ARCController(env, gains=ARCGains(tau_f=0.0, gamma=(0.0, 0.0, 0.0)))
    c, dt = ctrl.model.cylinder, ctrl.model.dt
    rows = [_obs(error=1e-4, x_ref=1e-4), _obs(error=0.9e-4, x_ref=1e-4, x=1e-5, v=1e-3)]
    df = 0.0
    f_prev = None
    for i, row in enumerate(rows):
        a, _ = ctrl.predict(row, episode_start=(i == 0))
        a0, _ = ref.predict(row, episode_start=(i == 0))
        # the force F_d is the same in both; recover it from the reduced flow of the reference
        e1, alpha = -_si(row)[0], _si(row)[2] - g.k * (-_si(row)[0])
        u0 = float(a0[0]) * ctrl.model.action_scale
        f_d = ((u0 * c.kq * c.k1 * c.k4 - c.kq * c.k1 * c.k2 * _si(row)[4]) - c.A * alpha) * c.A / c.Kce
        if f_prev is not None:
            df += ((f_d - f_prev) / dt - df) * dt / (g.tau_f + dt)
        f_prev = f_d
        du = (c.V0 / c.beta) * df / c.A / (c.kq * c.k1 * c.k4)
        assert float(a[0]) * ctrl.model.action_scale == pytest.approx(u0 + du, rel=1e-5, abs=1e-12)
        assert e1 == pytest.approx(-_si(row)[0])
    assert df != 0.0


finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(st.lists(finite, min_size=8, max_size=8), min_size=1, max_size=30),
    gamma=st.tuples(*[st.floats(min_value=0.0, max_value=1e30, allow_nan=False)] * 3),
)
def test_projection_keeps_every_estimate_in_its_bounds(rows, gamma):
    model = plant_model(gym.make("DHC-Triangle-v1"))
    ctrl = ARCController(model, gamma=gamma)
    for i, r in enumerate(rows):
        ctrl.predict(np.asarray(r, dtype=np.float32), episode_start=(i == 0))
        th = ctrl._states[0].theta
        for t, lo, hi in zip(th, ctrl.theta_min, ctrl.theta_max, strict=True):
            assert lo <= t <= hi


@given(
    theta=st.floats(-10, 10, allow_nan=False),
    step=st.floats(-1e300, 1e300, allow_nan=False),
    low=st.floats(-10, 0, allow_nan=False),
    width=st.floats(0, 20, allow_nan=False),
)
def test_project_stays_in_bounds_and_moves_freely_inside(theta, step, low, width):
    high = low + width
    theta = min(high, max(low, theta))
    t = project(theta, step, low, high)
    assert low <= t <= high
    if low <= theta + step <= high:
        assert t == theta + step


def test_told_only_the_nominal_model_whatever_env():
    plain = ARCController(gym.make("DHC-Step-v1"))
    mismatched = gym.make(
        "DHC-Step-v1",
        friction={"Fs": 1500.0, "Fc": 700.0, "sigma2": 5000.0},
        cylinder={"beta": 4.9e8, "m": 750.0},
        drift="warmup",
        delay=3,
    )
    ctrl = ARCController(gym.wrappers.TimeLimit(mismatched, 2000))
    assert ctrl.model == plain.model == mismatched.unwrapped.nominal
    assert ctrl.model.friction == LuGreParams()
    assert ctrl.model.cylinder.beta == 7e8 and ctrl.model.delay == 1
    assert ctrl.theta_max[1] == ARC_GAINS.viscous_bounds[1] * LuGreParams().sigma2
    card = ctrl.describe()
    assert card["told"] == "nominal (catalogue) model" and card["knows"].startswith("nominal hydraulic model")
    assert set(card) >= {"name", "observes", "knows", "gains", "bounds"}
    assert "p" not in card["observes"]
    told = ARCController(mismatched, model=PlantModel(ctrl.model.cylinder, LuGreParams.frictionless(), 1e-3))
    assert told.describe()["told"] == "designer-supplied model"
    assert told.stribeck(1e-3) == 0.0 and told.theta_max[1] == 0.0


def test_bad_arguments_are_one_line_errors():
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match="bogus"):
        ARCController(env, bogus=1.0)
    with pytest.raises(ValueError, match=r"ARCGains\.k "):
        ARCController(env, k=-1.0)
    with pytest.raises(ValueError, match=r"ARCGains\.eps"):
        ARCGains(eps=0.0)
    with pytest.raises(ValueError, match=r"ARCGains\.gamma"):
        ARCGains(gamma=(1.0, float("nan"), 1.0))
    with pytest.raises(ValueError, match=r"ARCGains\.offset_bounds"):
        ARCGains(offset_bounds=(1.0, -1.0))
    with pytest.raises(ValueError, match=r"ARCGains\.scale_bounds"):
        ARCGains(scale_bounds=(-1.0, 2.0))


@pytest.mark.parametrize("env_id", dhc_env.V1_IDS)
def test_one_episode_of_each_v1_task_without_termination(env_id):
    env = gym.make(env_id)
    ctrl = ARCController(env)
    obs, _ = env.reset(seed=0)
    start, steps = True, 0
    while True:
        action, _ = ctrl.predict(obs, episode_start=start)
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        assert not terminated, (env_id, steps, info.get("termination_reason"))
        if truncated:
            break
    assert steps == 2000
    assert abs(info["x_ref"] - info["x"]) < 5e-6
