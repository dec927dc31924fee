"""Check simulator of the environment's numerics: a Radau reference of the closed loop, and the kernel loop.

Two functions run one closed loop (controller at the control instants, zero-order hold on the
controller output ``u`` and on the load force ``F_L`` in between) and return the sampled states:

Two functions run one closed loop (controller at the control instants, zero-order hold on the
controller output ``u`` and on the load force ``F_L`` in between) and return the sampled states:

* :func:`simulate_reference` integrates the plant with :func:`scipy.integrate.solve_ivp`
  (``method="Radau"``, ``rtol=1e-10``, per-state ``atol``, analytic Jacobian) from one control
  instant to the next. Its right-hand side (:func:`plant_rhs`, :func:`plant_jacobian`,
  :func:`friction_force`, the Stribeck curve included) is written here again, on purpose, in
  plain Python/NumPy from the equations (paper eqs. 1-5 as corrected in ``docs/model.md`` and
  ``docs/corrections.md``), independent of the numba kernel of :mod:`dhc_env.plant` and of
  :meth:`dhc_env.params.LuGreParams.g`: a check that shared the code it checks would check nothing.
* :func:`simulate_kernel` runs the same loop through :func:`dhc_env.plant.step_batch` (a batch of
  one) with a chosen fixed-step integrator, exactly as :class:`dhc_env.env.DHCEnv` does.

Both take the keyword arguments of :class:`~dhc_env.env.DHCEnv` (``env_kwargs``) and resolve them
through the environment's own constructor, so parameters, presets, stepper quantization and
friction drift are the environment's; references come from
:data:`dhc_env.tasks.TASKS` ``[task].reference.table`` and drifted friction rows from
:meth:`dhc_env.drift.DriftSpec.table`, drawn in the order of ``DHCEnv.reset(seed=seed)``.

A policy is a callable ``policy(meas, ref) -> u``: ``meas = (x [m], v [m/s], p [Pa])`` is the state
measured at the control instant (no sensor noise), ``ref = (x_ref [m], v_ref [m/s], a_ref [m/s^2],
F_L [N])`` the reference row of that instant, and ``u`` the paper's controller output (``theta_v =
k4 u`` [rad]; not the normalized action). If the policy has a ``reset()`` method it is called at
the start of every simulation. The applied ``u`` is clipped to ``+-ACTION_SCALE`` as the
environment clips its action. The caller brings the policy: this module knows no controller (the
benchmark's PID baselines in this form live with the benchmark, in ``dhc_bench.bench.policies``).

Right-hand side (see :mod:`dhc_env.plant`)::

    theta_v = k4 u                                  (quantized to 2 pi / steps_per_rev if set)
    x_v     = clip(k1 (theta_v - k2 x), -x_v_max, x_v_max)
    a(v)    = |v| / g(v),  g(v) = (Fc + (Fs - Fc) exp(-(v/vs)^2)) / sigma0
    dz/dt   = v - a(v) z                             (2)
    F_f     = sigma0 z + sigma1 dz/dt + sigma2 v     (2)
    dv/dt   = (A p - F_f - F_L) / m                  (5)
    dp/dt   = beta / V0 (kq x_v - Kce p - A v)       (3), (4)
    dx/dt   = v

Examples
--------
>>> from dhc_env.validation import simulate_kernel, simulate_reference
>>> def hold(meas, ref):  # any callable (meas, ref) -> u; here a proportional law [u]
...     return 0.01 * (ref[0] - meas[0])
>>> ref = simulate_reference({"task": "step"}, hold, 300)
>>> fix = simulate_kernel({"task": "step"}, hold, 300)
>>> bool(abs(ref["x"] - fix["x"]).max() < 1e-8)
True
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from dhc_env.drift import DriftSpec
from dhc_env.env import ACTION_SCALE, DHCEnv
from dhc_env.params import CylinderParams, LuGreParams
from dhc_env.plant import FRICTION_COLS, METHODS, pack_params, step_batch
from dhc_env.references import Reference

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "PlantConstants",
    "Policy",
    "Problem",
    "friction_force",
    "plant_jacobian",
    "plant_rhs",
    "resolve_problem",
    "simulate_kernel",
    "simulate_reference",
]

#: A controller: ``policy(meas, ref) -> u``; ``meas = (x, v, p)`` [m, m/s, Pa], ``ref = (x_ref,
#: v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N], ``u`` the paper's controller output.
Policy = Callable[[np.ndarray, np.ndarray], float]

#: Relative tolerance of the reference integration [-].
DEFAULT_RTOL: float = 1e-10
#: Absolute tolerances of ``(x, v, p, z)`` [m, m/s, Pa, m]: ``rtol`` times a typical magnitude of
#: each state on the tasks (1e-4 m, 1e-3 m/s, 1e6 Pa, 1e-6 m), so that the error control is
#: relative even while a state passes through zero.
DEFAULT_ATOL: tuple[float, float, float, float] = (1e-14, 1e-13, 1e-4, 1e-16)


# ----------------------------------------------------------------------------------------------
# problem set-up (parameters, references, drift), shared by both simulators
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Problem:
    """Everything a closed-loop simulation needs, resolved from the environment's keyword arguments.

    Attributes
    ----------
    cylinder : CylinderParams
        Cylinder parameters (with ``steps_per_rev`` applied).
    friction : LuGreParams
        Nominal friction parameters.
    drift : DriftSpec
        Friction drift specification.
    dt : float
        Control period [s].
    n_steps : int
        Number of control periods.
    ref : numpy.ndarray
        ``(n_steps + 1, 4)`` reference rows ``(x_ref [m], v_ref [m/s], a_ref [m/s^2], F_L [N])``.
    fric_rows : numpy.ndarray
        ``(n_steps + 1, 6)`` friction parameters in force during each period, in
        :data:`~dhc_env.params.FRICTION_FIELDS` order [SI].
    integrator : str
        The environment's integrator (used by :func:`simulate_kernel` when not overridden).
    substeps : int
        The environment's substeps per period.
    u_max : float
        Bound of the applied controller output, ``ACTION_SCALE`` [u].
    """

    cylinder: CylinderParams
    friction: LuGreParams
    drift: DriftSpec
    dt: float
    n_steps: int
    ref: np.ndarray
    fric_rows: np.ndarray
    integrator: str
    substeps: int
    u_max: float


def resolve_problem(env_kwargs: Mapping[str, Any] | None, n_steps: int, seed: int | None = 0) -> Problem:
    """Resolve :class:`~dhc_env.env.DHCEnv` keyword arguments into a :class:`Problem`.

    The environment's constructor validates the arguments and resolves presets, dicts of changes
    and drift scenario names. Reference and drift tables are drawn as ``DHCEnv.reset(seed=seed)``
    draws them (reference first, then drift, from ``np.random.default_rng(seed)``, which is the
    generator Gymnasium seeds), on the environment's table of ``duration / dt + 1`` instants;
    beyond it, rows are extended as the environment does (a randomized reference holds its last
    position at rest, a fixed one is evaluated further; the drift holds its last row).

    Parameters
    ----------
    env_kwargs : mapping or None
        Keyword arguments of :class:`~dhc_env.env.DHCEnv` (``task``, ``cylinder``, ``friction``,
        ``preset``, ``drift``, ``steps_per_rev``, ``integrator``, ``substeps``, ``dt``,
        ``duration``). Sensor noise and a random initial state are not supported (the comparison
        is deterministic; pass ``x0`` to the simulators instead).
    n_steps : int
        Number of control periods to simulate (>= 1).
    seed : int or None
        Seed of the randomized reference and drift draws [-]; default 0.

    Returns
    -------
    Problem
        The resolved problem.

    Raises
    ------
    ValueError
        For invalid arguments, sensor noise or ``random_init=True``.
    """
    kw = dict(env_kwargs or {})
    if kw.get("sensor_noise"):
        if any(float(s) != 0.0 for s in dict(kw["sensor_noise"]).values()):
            raise ValueError("sensor_noise is not supported by the reference simulation (it must be deterministic)")
    if kw.get("random_init"):
        raise ValueError("random_init is not supported; pass the initial state as x0")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    env = DHCEnv(**kw)
    dt = env.dt
    n_table = round(env.duration / dt) + 1
    t_tab = np.arange(n_table) * dt
    rng = np.random.default_rng(seed)
    reference: Reference = env.reference
    ref_tab = reference.table(t_tab, rng)
    fr_tab = (
        np.tile(env.friction.as_array(), (n_table, 1))
        if env.drift.is_identity
        else env.drift.table(env.friction, t_tab, rng)
    )
    n_rows = n_steps + 1
    if n_rows <= n_table:
        ref, fric_rows = ref_tab[:n_rows].copy(), fr_tab[:n_rows].copy()
    else:
        extra = np.arange(n_table, n_rows) * dt
        if reference.randomized:
            tail = np.tile(ref_tab[-1], (len(extra), 1))
            tail[:, 1:3] = 0.0
        else:
            tail = reference.table(extra)
        ref = np.vstack([ref_tab, tail])
        fric_rows = np.vstack([fr_tab, np.tile(fr_tab[-1], (len(extra), 1))])
    return Problem(
        cylinder=env.cylinder,
        friction=env.friction,
        drift=env.drift,
        dt=dt,
        n_steps=int(n_steps),
        ref=ref,
        fric_rows=fric_rows,
        integrator=env.integrator,
        substeps=env.substeps,
        u_max=ACTION_SCALE,
    )


# ----------------------------------------------------------------------------------------------
# the plant in plain Python
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantConstants:
    """Cylinder constants as Python floats, for :func:`plant_rhs` and :func:`plant_jacobian` [SI].

    Build with :meth:`of`; the friction parameters travel separately (they drift).

    Attributes
    ----------
    A : float
        Piston area [m^2].
    m : float
        Moving mass [kg].
    b : float
        ``beta / V0`` [Pa/m^3].
    kq : float
        Valve flow gain [m^2/s].
    Kce : float
        Total flow-pressure coefficient [m^3/(s Pa)].
    k1 : float
        Feedback-nut gain [m/rad].
    k2 : float
        Ball-screw gain [rad/m].
    k4 : float
        Stepper gain [rad per unit of u].
    xv_max : float
        Spool stroke limit [m].
    q_theta : float
        Stepper quantum [rad]; 0 for a continuous stepper.
    """

    A: float
    m: float
    b: float
    kq: float
    Kce: float
    k1: float
    k2: float
    k4: float
    xv_max: float
    q_theta: float

    @classmethod
    def of(cls, cyl: CylinderParams) -> PlantConstants:
        """Constants of the cylinder ``cyl``.

        Parameters
        ----------
        cyl : CylinderParams
            The cylinder (its values before any drift) [SI].

        Returns
        -------
        PlantConstants
            The constants the check simulator reads, with ``b = beta / V0`` [Pa/m^3] and the stepper
            quantum ``q_theta = 2 pi / steps_per_rev`` [rad] (0 without quantization).
        """
        return cls(
            A=cyl.A,
            m=cyl.m,
            b=cyl.beta / cyl.V0,
            kq=cyl.kq,
            Kce=cyl.Kce,
            k1=cyl.k1,
            k2=cyl.k2,
            k4=cyl.k4,
            xv_max=cyl.x_v_max,
            q_theta=0.0 if cyl.steps_per_rev is None else 2.0 * math.pi / cyl.steps_per_rev,
        )

    def theta(self, u: float) -> float:
        """Stepper angle [rad] for controller output ``u`` (quantized if set).

        Parameters
        ----------
        u : float
            Controller output [units of u] (the env's ``ACTION_SCALE`` times the clipped action).

        Returns
        -------
        float
            ``theta_v = k4 u`` [rad], rounded to the nearest multiple of ``q_theta`` when it is > 0.
        """
        th = self.k4 * u
        if self.q_theta > 0.0:
            th = self.q_theta * math.floor(th / self.q_theta + 0.5)
        return th


def _bristle(v: float, fr: Sequence[float]) -> tuple[float, float]:
    """``a(v) = |v| / g(v)`` [1/s] and ``da/dv`` [1/(m)] (0 when friction is off)."""
    fc, fs, vs, s0 = fr[0], fr[1], fr[2], fr[3]
    ex = math.exp(-((v / vs) ** 2))
    gnum = fc + (fs - fc) * ex
    if gnum <= 0.0:
        return 0.0, 0.0
    a = abs(v) * s0 / gnum
    dgnum = (fs - fc) * ex * (-2.0 * v / (vs * vs))
    sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    da = s0 * (sgn * gnum - abs(v) * dgnum) / (gnum * gnum)
    return a, da


def plant_rhs(
    s: Sequence[float], theta: float, f_load: float, c: PlantConstants, fr: Sequence[float]
) -> tuple[float, float, float, float]:
    """Time derivatives of ``(x, v, p, z)`` [m/s, m/s^2, Pa/s, m/s] (paper eqs. 1-5).

    Parameters
    ----------
    s : sequence of float
        State ``(x [m], v [m/s], p [Pa], z [m])``.
    theta : float
        Stepper angle ``theta_v`` [rad] (held).
    f_load : float
        Load force F_L [N] (held).
    c : PlantConstants
        Cylinder constants.
    fr : sequence of float
        Friction parameters ``(Fc [N], Fs [N], vs [m/s], sigma0 [N/m], sigma1 [N s/m], sigma2 [N s/m])``.

    Returns
    -------
    tuple of float
        ``(dx/dt, dv/dt, dp/dt, dz/dt)``.
    """
    x, v, p, z = s[0], s[1], s[2], s[3]
    xv = c.k1 * (theta - c.k2 * x)
    if xv > c.xv_max:
        xv = c.xv_max
    elif xv < -c.xv_max:
        xv = -c.xv_max
    a, _ = _bristle(v, fr)
    dz = v - a * z
    ff = fr[3] * z + fr[4] * dz + fr[5] * v
    dv = (c.A * p - ff - f_load) / c.m
    dp = c.b * (c.kq * xv - c.Kce * p - c.A * v)
    return v, dv, dp, dz


def plant_jacobian(s: Sequence[float], theta: float, c: PlantConstants, fr: Sequence[float]) -> np.ndarray:
    """Jacobian of :func:`plant_rhs` with respect to ``(x, v, p, z)`` [SI], a 4x4 array.

    At ``v = 0`` the one-sided derivative of ``|v|`` is taken as 0 (the right-hand side has a kink
    there; Radau's error control handles it).

    Parameters
    ----------
    s : sequence of float
        State ``(x [m], v [m/s], p [Pa], z [m])``.
    theta : float
        Stepper angle ``theta_v`` [rad] (held).
    c : PlantConstants
        Cylinder constants.
    fr : sequence of float
        Friction parameters in :data:`~dhc_env.params.FRICTION_FIELDS` order [SI].

    Returns
    -------
    numpy.ndarray
        ``(4, 4)`` Jacobian ``d(dx/dt, dv/dt, dp/dt, dz/dt) / d(x, v, p, z)`` [SI].
    """
    x, v, z = s[0], s[1], s[3]
    xv = c.k1 * (theta - c.k2 * x)
    dxv_dx = -c.k1 * c.k2 if -c.xv_max < xv < c.xv_max else 0.0
    a, da = _bristle(v, fr)
    s0, s1, s2 = fr[3], fr[4], fr[5]
    ddz_dv = 1.0 - da * z
    ddz_dz = -a
    dff_dv = s1 * ddz_dv + s2
    dff_dz = s0 + s1 * ddz_dz
    return np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, -dff_dv / c.m, c.A / c.m, -dff_dz / c.m],
            [c.b * c.kq * dxv_dx, -c.b * c.A, -c.b * c.Kce, 0.0],
            [0.0, ddz_dv, 0.0, ddz_dz],
        ]
    )


def friction_force(v: np.ndarray, z: np.ndarray, fric_rows: np.ndarray) -> np.ndarray:
    """LuGre friction force F_f [N] at velocities ``v`` [m/s] and bristle states ``z`` [m].

    Parameters
    ----------
    v, z : numpy.ndarray
        ``(n,)`` velocities [m/s] and bristle deflections [m].
    fric_rows : numpy.ndarray
        ``(n, 6)`` friction parameters in force [SI].

    Returns
    -------
    numpy.ndarray
        ``(n,)`` friction forces [N].
    """
    fc, fs, vs, s0, s1, s2 = (fric_rows[:, j] for j in range(6))
    gnum = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
    a = np.where(gnum > 0, np.abs(v) * s0 / np.where(gnum > 0, gnum, 1.0), 0.0)
    return s0 * z + s1 * (v - a * z) + s2 * v


# ----------------------------------------------------------------------------------------------
# closed-loop simulators
# ----------------------------------------------------------------------------------------------
def _initial_state(x0: Sequence[float] | None) -> np.ndarray:
    s = np.zeros(4) if x0 is None else np.array(x0, dtype=np.float64)
    if s.shape != (4,) or not np.all(np.isfinite(s)):
        raise ValueError(f"x0 must be 4 finite numbers (x [m], v [m/s], p [Pa], z [m]), got {x0!r}")
    return s


def _closed_loop(
    env_kwargs: Mapping[str, Any] | None, n_steps: int, seed: int | None, x0: Sequence[float] | None
) -> tuple[Problem, np.ndarray, np.ndarray]:
    """The set-up of a closed-loop run: the problem, its state history and its controller outputs.

    Returns ``(prob, states, u)``: :func:`resolve_problem` of the arguments, the ``(n_steps + 1, 4)``
    state history with the initial state in row 0 (the rest to be filled), and ``(n_steps,)`` for
    the controller outputs.
    """
    prob = resolve_problem(env_kwargs, n_steps, seed)
    states = np.empty((n_steps + 1, 4))
    states[0] = _initial_state(x0)
    return prob, states, np.empty(n_steps)


def _reset(policy: Policy) -> None:
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()


def _control(policy: Policy, s: np.ndarray, ref_row: np.ndarray, u_max: float) -> float:
    u = float(policy(s[:3].copy(), ref_row.copy()))
    if not math.isfinite(u):
        raise ValueError(f"policy returned a non-finite controller output {u!r}")
    return min(u_max, max(-u_max, u))


def _result(prob: Problem, states: np.ndarray, u: np.ndarray, ff: np.ndarray, **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "t": np.arange(prob.n_steps + 1) * prob.dt,
        "x": states[:, 0],
        "v": states[:, 1],
        "p": states[:, 2],
        "z": states[:, 3],
        "F_f": ff,
        "u": u,
        "x_ref": prob.ref[:, 0],
        "F_L": prob.ref[:, 3],
    }
    out.update(extra)
    return out


def simulate_reference(
    env_kwargs: Mapping[str, Any] | None,
    policy: Policy,
    n_steps: int,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: Sequence[float] = DEFAULT_ATOL,
    x0: Sequence[float] | None = None,
    seed: int | None = 0,
) -> dict[str, Any]:
    """Integrate the closed loop with Radau IIA (order 5) between the control instants.

    At each instant ``t_k = k dt`` the policy sees the state and reference row ``k``; ``u_k``
    (clipped to ``+-ACTION_SCALE``) and ``F_L`` of row ``k`` are held over ``[t_k, t_{k+1}]``,
    which is integrated by ``solve_ivp(method="Radau")`` with the analytic Jacobian (a fresh call
    per period, its first step the last accepted step of the previous period).

    Parameters
    ----------
    env_kwargs : mapping or None
        Keyword arguments of :class:`~dhc_env.env.DHCEnv` (see :func:`resolve_problem`).
    policy : Policy
        ``policy(meas, ref) -> u``; its ``reset()`` (if any) is called first.
    n_steps : int
        Number of control periods.
    rtol : float
        Relative tolerance [-]; default 1e-10.
    atol : sequence of 4 float
        Absolute tolerances of ``(x, v, p, z)`` [m, m/s, Pa, m]; default :data:`DEFAULT_ATOL`.
    x0 : sequence of 4 float, optional
        Initial state ``(x [m], v [m/s], p [Pa], z [m])``; default at rest, all zero.
    seed : int or None
        Seed of randomized references and drift [-]; default 0.

    Returns
    -------
    dict
        ``t`` [s], ``x`` [m], ``v`` [m/s], ``p`` [Pa], ``z`` [m], ``F_f`` [N] (each ``(n_steps + 1,)``
        at the control instants), ``u`` ``(n_steps,)`` [u], ``x_ref`` [m], ``F_L`` [N], and the
        solver statistics ``nfev``, ``njev``, ``nlu``, ``nsteps`` [-] and ``wall_time`` [s].

    Raises
    ------
    RuntimeError
        If the solver fails on a period.
    """
    t_start = time.perf_counter()
    prob, states, u_hist = _closed_loop(env_kwargs, n_steps, seed, x0)
    c = PlantConstants.of(prob.cylinder)
    atol_arr = np.broadcast_to(np.asarray(atol, dtype=np.float64), (4,)).copy()
    dt = prob.dt
    _reset(policy)
    stats = {"nfev": 0, "njev": 0, "nlu": 0, "nsteps": 0}
    h_prev: float | None = None
    for k in range(n_steps):
        s = states[k]
        u = _control(policy, s, prob.ref[k], prob.u_max)
        u_hist[k] = u
        theta = c.theta(u)
        f_load = float(prob.ref[k, 3])
        fr = tuple(float(f) for f in prob.fric_rows[k])

        def fun(_t: float, y: np.ndarray, theta: float = theta, f_load: float = f_load, fr: tuple = fr) -> np.ndarray:
            return np.array(plant_rhs(y.tolist(), theta, f_load, c, fr))

        def jac(_t: float, y: np.ndarray, theta: float = theta, fr: tuple = fr) -> np.ndarray:
            return plant_jacobian(y.tolist(), theta, c, fr)

        sol = solve_ivp(
            fun,
            (k * dt, (k + 1) * dt),
            s,
            method="Radau",
            rtol=rtol,
            atol=atol_arr,
            jac=jac,
            first_step=None if h_prev is None else min(h_prev, dt),
        )
        if not sol.success:
            raise RuntimeError(f"Radau failed in period {k} (t = {k * dt:.6g} s): {sol.message}")
        states[k + 1] = sol.y[:, -1]
        if len(sol.t) >= 3:  # the last step is often cut short to land on t_{k+1}
            h_prev = float(sol.t[-2] - sol.t[-3])
        elif len(sol.t) == 2:
            h_prev = float(sol.t[-1] - sol.t[-2])
        stats["nfev"] += sol.nfev
        stats["njev"] += sol.njev
        stats["nlu"] += sol.nlu
        stats["nsteps"] += len(sol.t) - 1
    # F_f at t_{k+1} with the friction parameters of period k, as the kernel reports it
    rows = np.vstack([prob.fric_rows[:1], prob.fric_rows[:-1]])
    ff = friction_force(states[:, 1], states[:, 3], rows)
    return _result(prob, states, u_hist, ff, **stats, wall_time=time.perf_counter() - t_start)


def simulate_kernel(
    env_kwargs: Mapping[str, Any] | None,
    policy: Policy,
    n_steps: int,
    integrator: str | None = None,
    substeps: int | None = None,
    *,
    x0: Sequence[float] | None = None,
    seed: int | None = 0,
) -> dict[str, Any]:
    """Run the closed loop of :func:`simulate_reference` through :func:`dhc_env.plant.step_batch`.

    A batch of one cylinder, parameters packed by :func:`dhc_env.plant.pack_params`, friction row
    ``k`` of the drift table in force during period ``k`` (as :class:`~dhc_env.env.DHCEnv` does).

    Parameters
    ----------
    env_kwargs : mapping or None
        Keyword arguments of :class:`~dhc_env.env.DHCEnv` (see :func:`resolve_problem`).
    policy : Policy
        ``policy(meas, ref) -> u``; its ``reset()`` (if any) is called first.
    n_steps : int
        Number of control periods.
    integrator : str, optional
        A key of :data:`dhc_env.plant.METHODS`; default the environment's (``"rk4"``).
    substeps : int, optional
        Fixed integration steps per control period; default the environment's (20).
    x0 : sequence of 4 float, optional
        Initial state ``(x [m], v [m/s], p [Pa], z [m])``; default at rest.
    seed : int or None
        Seed of randomized references and drift [-]; default 0.

    Returns
    -------
    dict
        As :func:`simulate_reference` (``F_f`` from the kernel), with ``integrator``, ``substeps``
        and ``wall_time`` [s] (the loop only, without the set-up).
    """
    prob, states, u_hist = _closed_loop(env_kwargs, n_steps, seed, x0)
    integrator = prob.integrator if integrator is None else integrator
    substeps = prob.substeps if substeps is None else substeps
    if integrator not in METHODS:
        raise ValueError(f"unknown integrator {integrator!r}; allowed: {sorted(METHODS)}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    method = METHODS[integrator]
    prm = pack_params(prob.cylinder, prob.fric_rows[0])
    state = states[:1].copy()
    ff = np.empty(n_steps + 1)
    ff[0] = friction_force(state[:, 1], state[:, 3], prob.fric_rows[:1])[0]
    u_arr, load, ff_out = np.zeros(1), np.zeros(1), np.zeros(1)
    _reset(policy)
    t_start = time.perf_counter()
    for k in range(n_steps):
        u = _control(policy, state[0], prob.ref[k], prob.u_max)
        u_hist[k] = u
        u_arr[0] = u
        load[0] = prob.ref[k, 3]
        prm[0, FRICTION_COLS] = prob.fric_rows[k]
        step_batch(state, u_arr, load, prm, prob.dt, int(substeps), method, ff_out)
        states[k + 1] = state[0]
        ff[k + 1] = ff_out[0]
    return _result(
        prob, states, u_hist, ff, integrator=integrator, substeps=int(substeps), wall_time=time.perf_counter() - t_start
    )
