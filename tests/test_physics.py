"""The plant against docs/model.md (derived figures, mechanical servo, LuGre) and docs/parameters.md (drift).

Expected numbers are the design's, hard-coded here; the code is checked against them, not against
itself.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.linalg import expm

from dhc_env import ACTION_SCALE, FRICTION_FIELDS, CylinderParams, DHCEnv, LuGreParams, paper_preset
from dhc_env.plant import METHODS, PARALLEL_MIN_BATCH, friction_force, pack_params, step_batch

DT = 1e-3
NSUB = 20


def _run_kernel(cyl, fric, state, u, load, n_steps, method="rk4", nsub=NSUB):
    """Integrate a batch with constant u and load; return the final state and friction force."""
    state = np.array(state, dtype=np.float64, ndmin=2)
    n = state.shape[0]
    prm = pack_params(cyl, fric, n)
    u = np.broadcast_to(np.asarray(u, dtype=np.float64), (n,)).copy()
    load = np.broadcast_to(np.asarray(load, dtype=np.float64), (n,)).copy()
    ff = np.zeros(n)
    for _ in range(n_steps):
        step_batch(state, u, load, prm, DT, nsub, METHODS[method], ff)
    return state, ff


# ----- derived figures of the design (section 1) --------------------------------------------------
def test_valve_flow_gain() -> None:
    assert CylinderParams().kq == pytest.approx(4.694, abs=5e-4)  # m^2/s


def test_velocity_gain() -> None:
    cyl = CylinderParams()
    assert cyl.Kv == pytest.approx(70.4, abs=0.05)  # 1/s
    assert cyl.Kv == pytest.approx(cyl.kq * cyl.k1 * cyl.k2 / cyl.A, rel=1e-12)


def test_hydraulic_frequency_and_damping() -> None:
    cyl = CylinderParams()
    assert cyl.omega_h == pytest.approx(264.6, abs=0.05)  # rad/s
    assert cyl.zeta_h(sigma2=2000.0) == pytest.approx(0.268, abs=5e-4)


def test_loop_is_stable() -> None:
    cyl = CylinderParams()
    # Kv < 2 zeta_h omega_h = 142 (design) and < the Routh-Hurwitz bound without viscous friction
    assert cyl.Kv < 2 * cyl.zeta_h(sigma2=2000.0) * cyl.omega_h
    assert 2 * cyl.zeta_h(sigma2=2000.0) * cyl.omega_h == pytest.approx(142.0, abs=0.5)
    assert cyl.Kv < cyl.Kv_critical
    assert cyl.is_stable() and cyl.is_stable(sigma2=2000.0)
    assert np.all(cyl.linear_eigenvalues(sigma2=2000.0).real < 0)
    assert np.all(cyl.linear_eigenvalues().real < 0)


def test_linearized_eigenvalues() -> None:
    ev = CylinderParams().linear_eigenvalues(sigma2=2000.0)
    real = ev[np.abs(ev.imag) < 1e-9]
    cplx = ev[ev.imag > 0]
    assert len(real) == 1 and len(cplx) == 1
    assert real[0].real == pytest.approx(-75.4, abs=0.05)
    assert cplx[0].real == pytest.approx(-34.3, abs=0.05)
    assert cplx[0].imag == pytest.approx(253.0, abs=0.5)


def test_routh_bound_agrees_with_eigenvalues() -> None:
    cyl = CylinderParams()
    assert cyl.Kv_critical == pytest.approx(140.0, rel=1e-9)  # beta Kce / V0 = 140 1/s
    for factor, stable in ((0.99, True), (1.01, False)):
        a = cyl.linear_matrix()
        a[2, 0] *= factor * cyl.Kv_critical / cyl.Kv  # the loop gain, scaled to near the bound
        assert (np.max(np.linalg.eigvals(a).real) < 0) == stable, factor


def test_pressure_time_constant() -> None:
    assert CylinderParams().tau_p == pytest.approx(7.1e-3, abs=0.05e-3)


def test_friction_deadband() -> None:
    cyl = CylinderParams()
    assert cyl.friction_deadband(LuGreParams().Fs) == pytest.approx(45e-6, abs=0.5e-6)


def test_kernel_matches_linear_model() -> None:
    """Frictionless (viscous 2000 N s/m) free response of the kernel = expm of the linear matrix."""
    cyl = CylinderParams()
    fric = LuGreParams.frictionless(sigma2=2000.0)
    s0 = np.array([1e-5, 0.0, 2e4, 0.0])
    a = cyl.linear_matrix(sigma2=2000.0)
    state = s0[None, :].copy()
    prm = pack_params(cyl, fric)
    ff = np.zeros(1)
    for k in range(1, 31):
        step_batch(state, np.zeros(1), np.zeros(1), prm, DT, NSUB, METHODS["rk4"], ff)
        ref = expm(a * k * DT) @ s0[:3]
        scale = np.array([1e-5, 1e-3, 2e4])  # initial size of each state (v: ~ x0 omega_h)
        np.testing.assert_allclose(state[0, :3] / scale, ref / scale, rtol=0, atol=1e-7)


# ----- mechanical position servo, friction off -------------------------------------------------------
@pytest.mark.parametrize("action", [0.01, -0.3, 1.0])
def test_frictionless_servo_rests_at_screw_position(action: float) -> None:
    cyl = CylinderParams()
    u = ACTION_SCALE * action
    theta_v = cyl.k4 * u
    x_expected = cyl.p2 * theta_v / (2 * math.pi)
    assert cyl.u_for_position(x_expected) == pytest.approx(u, rel=1e-12)

    env = DHCEnv(task="ramp", friction=LuGreParams.frictionless())  # ramp task: no load
    env.reset(seed=0)
    for _ in range(1000):
        _, _, term, _, info = env.step(np.array([action]))
        assert not term
    assert info["x"] == pytest.approx(x_expected, rel=1e-9)
    assert abs(info["v"]) < 1e-12 and abs(info["p"]) < 1e-3
    assert info["F_f"] == 0.0

    # the env is the kernel, bit for bit
    state, _ = _run_kernel(cyl, LuGreParams.frictionless(), np.zeros(4), u, 0.0, 1000)
    np.testing.assert_array_equal(state[0], env.unwrapped.state)


@pytest.mark.parametrize("integrator", ["rk4", "rk4_expz"])
def test_full_command_with_friction_rests_within_deadband(integrator: str) -> None:
    """a = +1 with friction on: the servo must come to rest within the friction deadband of 2.86 mm.

    An independent Radau solution (rtol 1e-8) reaches 0.24 m/s, peaks at 3.7 MPa < ps and settles.
    The default 1 cm safe range is never left.
    """
    env = gym.make("DHC-Ramp-v0", integrator=integrator)
    env.reset(seed=0)
    for _ in range(1000):
        _, _, term, _, info = env.step(np.ones(1, dtype=np.float32))
        assert not term, info
    cyl = env.unwrapped.cylinder
    x_expected = cyl.p2 * cyl.k4 * ACTION_SCALE / (2 * math.pi)
    assert abs(info["x"] - x_expected) <= cyl.friction_deadband(LuGreParams().Fs)
    assert abs(info["v"]) < 1e-9


# ----- stiction, pre-sliding and breakaway ----------------------------------------------------------
def test_slow_command_ramp_stays_in_presliding_until_stiction() -> None:
    """Mechanical command rising at 5e-5 m/s, friction on, no load.

    Until the pressure force A p nears Fs the piston only deflects the bristles. For a slowly
    rising force F < Fs, LuGre gives the pre-sliding law x = -(Fs/sigma0) ln(1 - F/Fs)
    (integrate dz = v (1 - z/g) with g = Fs/sigma0 for v << vs): 0.55 um at Fs/2, 2 Fs/sigma0 at
    0.865 Fs. Gross sliding starts when A p reaches Fs, after a command of one deadband (45 um).
    """
    cyl, fric = CylinderParams(), LuGreParams()
    rate = 5e-5  # m/s of mechanical command
    n = 1500
    state = np.zeros((1, 4))
    prm = pack_params(cyl, fric)
    ff = np.zeros(1)
    xs, ps = np.empty(n), np.empty(n)
    x_cmd = rate * (np.arange(n) + 0.5) * DT  # command held at the middle of each period
    for k in range(n):
        step_batch(state, np.array([cyl.u_for_position(x_cmd[k])]), np.zeros(1), prm, DT, NSUB, 0, ff)
        xs[k], ps[k] = state[0, 0], state[0, 2]
    force = cyl.A * ps
    presliding = fric.Fs / fric.sigma0  # 0.8 um

    # elastic range: below Fs/2 the piston moves less than Fs/sigma0; below 0.8 Fs less than twice that
    assert np.all(np.abs(xs[force <= 0.5 * fric.Fs]) <= presliding)
    assert np.all(np.abs(xs[force <= 0.8 * fric.Fs]) <= 2 * presliding)

    # the LuGre pre-sliding law holds before the force peak
    k_peak = int(np.argmax(force))
    sel = (force > 0.05 * fric.Fs) & (force < 0.95 * fric.Fs) & (np.arange(n) < k_peak)
    assert sel.sum() > 300
    law = -presliding * np.log(1.0 - force[sel] / fric.Fs)
    np.testing.assert_allclose(xs[sel], law, rtol=0.02)

    # breakaway: gross sliding (12.5 pre-sliding lengths) happens, at A p within 10 % of Fs
    gross = np.abs(xs) > 10e-6
    assert gross.any(), "the piston never broke away"
    k_slip = int(np.argmax(gross))
    assert 0.9 * fric.Fs <= force[k_slip] <= 1.1 * fric.Fs
    assert 0.9 * fric.Fs <= force[:k_slip].max() <= 1.1 * fric.Fs
    # ... after the command has run one friction deadband ahead of the piston
    dead = cyl.friction_deadband(fric.Fs)
    assert x_cmd[k_peak] - xs[k_peak] == pytest.approx(dead, rel=0.1)


# ----- steady sliding: the Stribeck curve ------------------------------------------------------------
def test_stribeck_curve_formula() -> None:
    fric = LuGreParams()
    v = 1e-3  # = vs: the Stribeck excess has fallen to 1/e
    assert fric.steady_state_force(v) == pytest.approx(400 + 400 / math.e + 2000 * v, rel=1e-12)
    assert fric.steady_state_force(-v) == pytest.approx(-(400 + 400 / math.e + 2000 * v), rel=1e-12)
    assert fric.steady_state_force(1e-6) == pytest.approx(800.0, rel=1e-5)  # stiction at v -> 0+


@pytest.mark.parametrize("method", ["rk4", "rk4_expz"])
def test_constant_velocity_friction_is_stribeck_curve(method: str) -> None:
    """Prescribed constant v (a 1e15 kg mass keeps v constant): F_f -> the Stribeck curve."""
    cyl = CylinderParams(m=1e15)
    fric = LuGreParams()
    v = np.array([5e-5, -5e-5, 1e-4, -3e-4, 1e-3, -1e-3, 2e-3, 5e-3, -1e-2])
    state = np.zeros((len(v), 4))
    state[:, 1] = v
    state, ff = _run_kernel(cyl, fric, state, 0.0, 0.0, 300, method=method)
    np.testing.assert_allclose(state[:, 1], v, rtol=1e-6)  # v really was constant
    np.testing.assert_allclose(ff, fric.steady_state_force(v), rtol=1e-3)
    prm = pack_params(cyl, fric, len(v))
    np.testing.assert_allclose(friction_force(state, prm), ff, rtol=1e-12)


# ----- drift (section 2) ------------------------------------------------------------------------------
def _friction_history(env_id: str, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    env = gym.make(env_id, **kwargs)
    _, info = env.reset(seed=0)
    ts, table = [info["t"]], [[info["friction"][f] for f in FRICTION_FIELDS]]
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        assert not term
        ts.append(info["t"])
        table.append([info["friction"][f] for f in FRICTION_FIELDS])
    assert trunc
    return np.array(ts), np.array(table)


def test_no_drift_keeps_friction_nominal(env_id: str) -> None:
    _, table = _friction_history(env_id, drift="none")
    nominal = LuGreParams().as_array()
    assert np.all(table == nominal)


def test_warmup_drift() -> None:
    """Fc and Fs +40 %, sigma0 x2, linear over 2 s; the others unchanged."""
    ts, table = _friction_history("DHC-Step-v0", drift="warmup")
    rel = table / LuGreParams().as_array()
    col = {f: rel[:, i] for i, f in enumerate(FRICTION_FIELDS)}
    assert np.all(table[0] == LuGreParams().as_array())
    # info reports the parameters in force during the step just taken (held from its start),
    # so each value lags its info["t"] by at most one period
    for name, gain in (("Fc", 0.4), ("Fs", 0.4), ("sigma0", 1.0)):
        ideal = 1.0 + gain * ts / 2.0
        assert np.all(np.abs(col[name] - ideal) <= gain * DT / 2.0 + 1e-12), name
        assert col[name][-1] == pytest.approx(1.0 + gain, rel=1e-3), name
        assert np.all(np.diff(col[name]) >= 0) and np.ptp(np.diff(col[name][1:])) < 1e-9, name
    for name in ("vs", "sigma1", "sigma2"):
        assert np.all(col[name] == 1.0), name


# ----- the batch kernel -----------------------------------------------------------------------------
def _exciting_run(state, u, load, prm, n_steps=300):
    ff = np.zeros(state.shape[0])
    for k in range(n_steps):
        uk = u * (1.0 if k < 150 else -0.5)
        step_batch(state, uk, load, prm, DT, NSUB, METHODS["rk4"], ff)
    return ff


@pytest.mark.parametrize("n", [5, PARALLEL_MIN_BATCH])  # serial and parallel paths
def test_batch_of_identical_cylinders_gives_identical_rows(n: int) -> None:
    cyl, fric = CylinderParams(), LuGreParams()
    state = np.zeros((n, 4))
    u = np.full(n, cyl.u_for_position(1e-4))
    load = np.full(n, 100.0)
    ff = _exciting_run(state, u, load, pack_params(cyl, fric, n))
    assert abs(state[0, 0]) > 1e-5  # it moved
    assert np.all(state == state[0]) and np.all(ff == ff[0])


@pytest.mark.parametrize("n", [5, PARALLEL_MIN_BATCH])
def test_batch_rows_match_separate_calls_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(0)
    cyl, fric = CylinderParams(), LuGreParams()
    f_rows = fric.as_array() * rng.uniform(0.7, 1.4, size=(n, 6))
    f_rows[:, 1] = np.maximum(f_rows[:, 1], f_rows[:, 0])
    u = cyl.u_for_position(1e-4) * rng.uniform(-1.0, 1.0, size=n)
    load = rng.uniform(-200.0, 200.0, size=n)
    state = np.zeros((n, 4))
    ff = _exciting_run(state, u, load, pack_params(cyl, f_rows, n))
    for i in range(0, n, max(1, n // 8)):
        s1 = np.zeros((1, 4))
        ff1 = _exciting_run(s1, u[i : i + 1], load[i : i + 1], pack_params(cyl, f_rows[i], 1))
        np.testing.assert_array_equal(s1[0], state[i])
        assert ff1[0] == ff[i]


# ----- presets ---------------------------------------------------------------------------------------
def test_paper_preset_has_printed_stribeck_velocity() -> None:
    cyl, fric = paper_preset()
    assert fric.vs == 0.1
    assert LuGreParams().vs == 1e-3  # the corrected default
    assert cyl == CylinderParams() and fric.replace(vs=1e-3) == LuGreParams()
    env = gym.make("DHC-Step-v0", preset="paper")
    assert env.unwrapped.friction.vs == 0.1
    _, info = env.reset(seed=0)
    assert info["friction"]["vs"] == 0.1
    # the design's remark: at 50 um/s the printed vs changes the Stribeck term by (v/vs)^2 = 2.5e-7
    v = 5e-5
    drop = (fric.Fs - fric.Fc) - (fric.steady_state_force(v) - fric.Fc - fric.sigma2 * v)
    assert drop / (fric.Fs - fric.Fc) == pytest.approx(2.5e-7, rel=1e-3)


def test_default_parameters_are_the_design_table() -> None:
    cyl, fric = CylinderParams(), LuGreParams()
    expected_cyl = dict(
        A=0.005,
        V0=5e-4,
        w=0.0848,
        m=500.0,
        ps=7e6,
        p1=1.5e-3,
        p2=20e-3,
        k3=0.5,
        k4=18000.0,
        beta=7e8,
        rho=850.0,
        Cd=0.61,
        kc=9.5e-11,
        ctp=5e-12,
        x_v_max=1e-3,
        steps_per_rev=None,
    )
    for k, v in expected_cyl.items():
        assert getattr(cyl, k) == v, k
    assert cyl.Kce == pytest.approx(1e-10, rel=1e-12)
    expected_fric = dict(Fc=400.0, Fs=800.0, vs=1e-3, sigma0=1e9, sigma2=2000.0)
    for k, v in expected_fric.items():
        assert getattr(fric, k) == v, k
    assert fric.sigma1 == pytest.approx(1.414e5, rel=1e-3)
