"""The delay-aware LQG servo: its documented equations, the nominal-model rule, episodes, the optional extra."""

from __future__ import annotations

import builtins
import importlib.util
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg as sla

import dhc_env
from dhc_bench.agents.base import Signals
from dhc_bench.agents.lqg import P_UNIT, V_UNIT, X_UNIT, LQGController, LQGDesign
from dhc_bench.agents.pid import PIDController
from dhc_bench.eval.rollout import rollout

#: The tests that design a controller need the optional extra; the ImportError test does not.
needs_control = pytest.mark.skipif(importlib.util.find_spec("control") is None, reason="needs dhc-bench[control]")


def _independent_matrices(model, delay):
    """Phi, Gam, Gam_f of the documented continuous model (SI -> design units), by the matrix exponential."""
    c, f = model.cylinder, model.friction
    kb = c.beta / c.V0
    U = model.action_scale
    # SI model: s = (x, v, p), inputs (u, F)
    A = np.array(
        [[0, 1, 0], [0, -f.sigma2 / c.m, c.A / c.m], [-kb * c.kq * c.k1 * c.k2, -kb * c.A, -kb * (c.kc + c.ctp)]]
    )
    B = np.array([[0, 0], [0, -1 / c.m], [kb * c.kq * c.k1 * c.k4, 0]])
    big = np.zeros((5, 5))
    big[:3, :3], big[:3, 3:] = A * model.dt, B * model.dt
    e = sla.expm(big)
    Phi, G = e[:3, :3], e[:3, 3:]
    T = np.diag([X_UNIT, V_UNIT, P_UNIT])  # SI = T design
    Ti = np.linalg.inv(T)
    Phi_s = Ti @ Phi @ T
    Gam = Ti @ G[:, :1] * U
    Gam_f = Ti @ G[:, 1:] * (c.A * P_UNIT)
    return Phi_s, Gam, Gam_f


def _obs(x_ref, v_ref, a_ref, x, v, p, F_L):
    vals = np.array([x_ref - x, x_ref, v_ref, a_ref, x, v, p, F_L])
    return (vals / dhc_env.OBS_SCALES).astype(np.float32)


@needs_control
def test_gains_solve_the_documented_riccati_equations():
    env = gym.make("DHC-Step-v1")
    c = LQGController(env)
    model = env.unwrapped.nominal
    Phi, Gam, Gam_f = _independent_matrices(model, c.delay)
    np.testing.assert_allclose(c.Phi, Phi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(c.Gam, Gam, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(c.Gam_f, Gam_f, rtol=1e-9, atol=1e-12)
    # LQR on xi = (x, v, p, a_{k-1}) with Bryson's weights
    d = model.delay
    assert d == 1
    Pa = np.zeros((4, 4))
    Pa[:3, :3], Pa[:3, 3:] = Phi, Gam
    Ga = np.array([[0.0], [0.0], [0.0], [1.0]])
    des = c.design
    Q = np.diag([(X_UNIT / des.x_tol) ** 2, (V_UNIT / des.v_tol) ** 2, 0.0, 0.0])
    R = np.array([[(model.action_scale / des.u_tol) ** 2]])
    S = sla.solve_discrete_are(Pa, Ga, Q, R)
    K = np.linalg.solve(R + Ga.T @ S @ Ga, Ga.T @ S @ Pa).ravel()
    np.testing.assert_allclose(c.K, K, rtol=1e-6)
    assert np.all(np.abs(np.linalg.eigvals(Pa - Ga @ K[None, :])) < 1)
    # current estimator on z = (x, v, p, f), measurements (x_m, p_m)
    Pe = np.zeros((4, 4))
    Pe[:3, :3], Pe[:3, 3:], Pe[3, 3] = Phi, Gam_f, 1.0
    Gw = np.zeros((4, 2))
    Gw[:3, :1], Gw[3, 1] = Gam_f, 1.0
    fu = model.cylinder.A * P_UNIT
    QN = np.diag([(des.force_noise / fu) ** 2, (des.disturbance_rate * math.sqrt(model.dt) / fu) ** 2])
    s = model.sensing
    RN = np.diag(
        [
            (s.x_noise**2 + s.x_resolution**2 / 12) / X_UNIT**2,
            (s.p_noise**2 + s.p_resolution**2 / 12) / P_UNIT**2,
        ]
    )
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    P = sla.solve_discrete_are(Pe.T, C.T, Gw @ QN @ Gw.T, RN)  # prior covariance
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
    np.testing.assert_allclose(c.M, M, rtol=1e-6, atol=1e-12)


@needs_control
@pytest.mark.parametrize("hold", [0.06, 0.002])
def test_steps_equal_the_documented_equations(hold):
    """Five steps by hand from the documented matrices and equations (Notes, 'One step' and the hold).

    The reference velocity reverses at step 2: the compensation leaves out the disturbance estimate
    for ``round(hold / dt)`` steps (all the rest with 0.06 s, steps 2 and 3 with 0.002 s).
    """
    env = gym.make("DHC-Ramp-v1")
    c = LQGController(env, reversal_hold=hold)
    assert (c.lam, c.v_band) == (10.0, 2e-5)  # the documented defaults used below
    mdl = env.unwrapped.nominal
    cy, fr = mdl.cylinder, mdl.friction
    U, dt, fu = mdl.action_scale, mdl.dt, cy.A * P_UNIT
    n_hold = round(hold / dt)
    obs_seq = [
        _obs(0.0, 5e-5, 0.0, 0.0, 0.0, 0.0, 2.0),
        _obs(5e-8, 5e-5, 0.0, 3e-7, 1e-5, 2e4, 1.0),
        _obs(1e-7, -5e-5, 0.0, -2e-7, 2e-5, 1.2e5, 3.0),
        _obs(5e-8, -5e-5, 0.0, 4e-7, -1e-5, 9e4, 2.5),
        _obs(0.0, -5e-5, 0.0, 1e-7, -3e-5, -4e4, 1.5),
    ]
    z = np.zeros(4)
    buf, ff = 0.0, 0.0  # d = 1: one action in flight and its feed-forward
    left, left_out = 0, []
    for k, o in enumerate(obs_seq):
        action, _ = c.predict(o, episode_start=(k == 0))
        s = Signals.from_obs(o)
        y = np.array([s.x / X_UNIT, s.p / P_UNIT])
        zp = z + c.M @ (y - np.array([z[0], z[2]]))
        v_d = s.v_ref + 10.0 * (s.x_ref - zp[0] * X_UNIT)
        f_ff = s.F_L + (fr.Fc + (fr.Fs - fr.Fc) * math.exp(-((v_d / fr.vs) ** 2))) * math.tanh(v_d / 2e-5)
        if k == 2:  # the reversal
            left = n_hold
        if left > 0:
            left_out.append(fu * zp[3])
        f_c = f_ff + (0.0 if left > 0 else fu * zp[3])
        left -= 1
        tau = 1.5 * dt
        x_s = s.x_ref + s.v_ref * tau + s.a_ref * tau**2 / 2
        v_s = s.v_ref + s.a_ref * tau
        p_s = (cy.m * s.a_ref + fr.sigma2 * v_s + f_c) / cy.A
        a_s = (cy.kq * cy.k1 * cy.k2 * x_s + cy.Kce * p_s + cy.A * v_s) / (cy.kq * cy.k1 * cy.k4 * U)
        p0 = (cy.m * s.a_ref + fr.sigma2 * s.v_ref + f_c) / cy.A
        dev = np.array([zp[0] - s.x_ref / X_UNIT, zp[1] - s.v_ref / V_UNIT, zp[2] - p0 / P_UNIT, buf - ff])
        a = float(np.clip(a_s - c.K @ dev, -1, 1))
        assert float(action[0]) == pytest.approx(a, rel=1e-5, abs=1e-7), k
        z = c.Phi_e @ zp + c.Gam_e[:, 0] * buf + c.Gam_fe[:, 0] * (f_ff / fu)
        buf, ff = a, a_s
    assert abs(a) > 1e-4  # the check compared something
    assert len(left_out) == min(n_hold, 3) and max(abs(d) for d in left_out) > 1.0  # the hold changed something


@needs_control
def test_told_only_the_nominal_model():
    mismatched = gym.make(
        "DHC-Step-v1",
        cylinder={"beta": 4.9e8, "m": 750.0, "ctp": 1.5e-11},
        friction={"Fc": 200.0, "Fs": 500.0, "sigma2": 4000.0},
        sensing="ideal",
        delay=3,
        drift="warmup",
    )
    nominal = gym.make("DHC-Step-v1")
    a, b = LQGController(mismatched), LQGController(nominal)
    assert a.delay == b.delay == 1
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(a.M, b.M)
    assert a.describe() == b.describe()
    assert a.describe()["told"] == "nominal (catalogue) model"


@needs_control
@pytest.mark.parametrize("env_id", [*dhc_env.V1_IDS, "DHC-Tracking-v1"])
def test_one_episode_of_each_v1_task(env_id):
    ep = rollout(LQGController, env_id, seed=0)
    assert not ep.terminated, ep.termination_reason
    assert len(ep.infos) == 2001
    err = np.abs([i["x_ref"] - i["x"] for i in ep.infos[1:]])
    assert np.all(np.isfinite(err))
    pid = rollout(PIDController, env_id, seed=0)
    pid_err = np.abs([i["x_ref"] - i["x"] for i in pid.infos[1:]])
    assert err.sum() < 0.5 * pid_err.sum()  # it tracks: less than half PID-B's IAE on the same episode


def test_missing_python_control_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "control" or name.startswith("control."):
            raise ImportError("No module named 'control'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match=r"pip install dhc-bench\[control\]"):
        LQGController(gym.make("DHC-Step-v1"))


@needs_control
def test_bad_design_field_is_a_one_line_error():
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match="x_tol"):
        LQGController(env, x_tol=-1.0)
    with pytest.raises(ValueError, match="unknown LQGController design field"):
        LQGController(env, q_x=1.0)
    with pytest.raises(ValueError, match="delay"):
        LQGController(env, delay=-1)
    with pytest.raises(ValueError, match="reversal_hold"):
        LQGController(env, reversal_hold=float("nan"))
    assert isinstance(LQGDesign(), LQGDesign)


@needs_control
def test_measure_example_runs_short():
    """``examples/lqg_measure.py --short`` prints the frictionless IAE, the delay rows and the step time."""
    script = Path(__file__).resolve().parent.parent / "examples" / "lqg_measure.py"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, str(script), "--short"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=900)  # a guard against hangs only
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    assert re.search(r"DHC-Step-v1\s+False\s+[0-9.]+", out), out
    assert re.search(r"nominal\s+\+1: [0-9.]+", out), out
    assert re.search(r"frictionless \+1: [0-9.]+", out), out
    m = re.search(r"mean ([0-9.]+) us of CPU", out)
    assert m and float(m.group(1)) > 0, out
