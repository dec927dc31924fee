"""Tests of the references that bracket the scale: the oracle's gains, the privileged and full-information ones."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.adaptive import V1_GAINS, AdaptiveGains
from dhc_bench.agents.base import Signals
from dhc_bench.agents.feedforward import FeedforwardController
from dhc_bench.agents.oracle import FrictionTruth, OracleController
from dhc_bench.agents.privileged import (
    FULL_INFORMATION_TUNED,
    PRIVILEGED_TUNED,
    FrictionPrivilegedController,
    FullInformationController,
)


# ----- the oracle's gains ----------------------------------------------------------------------------
def test_oracle_runs_the_gains_the_adaptive_law_picks_for_its_catalogue():
    assert OracleController(gym.make("DHC-Step-v1")).gains == V1_GAINS
    assert OracleController(gym.make("DHC-Step-v0")).gains == AdaptiveGains()
    # the entries scored before this default are reproduced by passing the v0 gains
    assert OracleController(gym.make("DHC-Step-v1"), gains=AdaptiveGains()).gains == AdaptiveGains()
    card = OracleController(gym.make("DHC-Ramp-v1")).describe()
    assert card["gains"] == {"k": V1_GAINS.k, "ks": V1_GAINS.ks, "lambda_p": V1_GAINS.lambda_p}


def test_friction_truth_reads_the_true_load():
    env = gym.make("DHC-Step-v1")
    truth = FrictionTruth(env)
    env.reset(seed=0)
    for _ in range(600):  # past the 100 N load step at 0.5 s
        _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert truth.read()["F_L"] == info["F_L"] == pytest.approx(100.0)


# ----- the friction-privileged reference -------------------------------------------------------------
def _true_stribeck(f: dict, v_d: float, v_ref: float, v_band: float) -> float:
    return (f["Fc"] + (f["Fs"] - f["Fc"]) * math.exp(-((v_d / f["vs"]) ** 2))) * math.tanh(v_d / v_band) + f[
        "sigma2"
    ] * v_ref


def test_privileged_reference_is_the_zeros_law_with_the_true_friction_and_load():
    """One hand-computed step on a plant whose friction differs from the catalogue's."""
    env = gym.make("DHC-Ramp-v1", friction={"Fc": 560.0, "Fs": 1100.0, "sigma2": 3000.0})
    ctrl = FrictionPrivilegedController(env)
    obs, info = env.reset(seed=3)
    for _ in range(50):
        obs, _, _, _, info = env.step(ctrl.predict(obs)[0])
    state = list(ctrl._states[0])  # the integrator before the next step
    a, _ = ctrl.predict(obs)
    s = Signals.from_obs(obs)
    c, g = ctrl.model.cylinder, ctrl.gains
    e, de = c.k3 * s.error, c.k3 * (s.v_ref - s.v)
    integ = state[0] + (e * ctrl.model.dt if s.v_ref != 0.0 else 0.0)
    u_pid = g.Kp * e + g.Ki * integ + g.Kd * de
    u_ref = c.k2 * s.x_ref / c.k4 + c.A * s.v_ref / (c.kq * c.k1 * c.k4)
    force = _true_stribeck(info["friction"], s.v_ref + ctrl.lam * s.error, s.v_ref, ctrl.v_band) + info["F_L"]
    u = u_pid + u_ref + c.Kce / (c.A * c.kq * c.k1 * c.k4) * force
    assert info["friction"]["Fc"] == 560.0  # the truth, not the catalogue's 400
    assert float(a[0]) == pytest.approx(np.float32(u / ctrl.model.action_scale), rel=1e-6)
    # the zero on the same signals differs: it is told the catalogue
    zero = FeedforwardController(env, v_band=ctrl.v_band)
    assert zero.static_friction(1e-5, 5e-5) != pytest.approx(ctrl.static_friction(1e-5, 5e-5))


def test_privileged_reference_card_says_what_it_reads_and_refuses_a_model():
    env = gym.make("DHC-Step-v1")
    ctrl = FrictionPrivilegedController(env)
    card = ctrl.describe()
    assert ctrl.privileged and card["privileged"] == [
        "friction.Fc",
        "friction.Fs",
        "friction.vs",
        "friction.sigma2",
        "F_L",
    ]
    assert "F_L" not in card["observes"] and "PRIVILEGED" in card["knows"]
    assert {"v_band": ctrl.v_band, "lam": ctrl.lam, **vars(ctrl.gains)} == PRIVILEGED_TUNED
    assert "F_L" in FrictionPrivilegedController(env, true_load=False).describe()["observes"]
    with pytest.raises(TypeError):
        FrictionPrivilegedController(env.unwrapped.nominal)
    with pytest.raises(ValueError, match="one environment"):
        ctrl.predict(np.zeros((2, len(dhc_env.OBS_NAMES)), dtype=np.float32))


# ----- the full-information reference ----------------------------------------------------------------
def test_full_information_reference_needs_exact_sensing_and_no_delay():
    with pytest.raises(ValueError, match="sensing='ideal' and delay=0"):
        FullInformationController(gym.make("DHC-Step-v1"))
    with pytest.raises(ValueError, match="sensing='ideal' and delay=0"):
        FullInformationController(gym.make("DHC-Step-v1", sensing="ideal"))
    env = gym.make("DHC-Step-v1", sensing="ideal", delay=0)
    ctrl = FullInformationController(env)
    assert ctrl.gains == AdaptiveGains(**FULL_INFORMATION_TUNED) and ctrl.mode == "force" and ctrl.privileged
    assert FullInformationController(env, tuned=False).gains == AdaptiveGains()
    card = ctrl.describe()
    assert card["name"] == "full-information" and "no actuation delay" in card["privileged"]
