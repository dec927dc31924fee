"""The plant kernel: a batch of digital hydraulic cylinders integrated over one control period.

This module has no Gymnasium import. It packs :class:`~dhc_env.params.CylinderParams` and the
(possibly drifted) :class:`~dhc_env.params.LuGreParams` of each cylinder into one row of a float64
array, and integrates the states ``(x, v, p, z)`` of ``N`` cylinders over one zero-order-hold
control period with a fixed inner step, in a numba-compiled loop. A single environment is a batch
of one; a vector environment is the same call with ``N`` rows (:mod:`dhc_env.core` compiles the
environment step around :func:`integrate_rows`).

Speed: RK4 advances :data:`LANES` cylinders side by side (:func:`integrate_rows`), bit for bit as
one at a time but about 3x faster per core; batches from :data:`PARALLEL_MIN_BATCH` rows run in
chunks on a small thread pool (:func:`run_chunks`; the kernels release the GIL).

Integrators (``method``):

``"rk4"``
    Classic fourth-order Runge-Kutta on all four states. The default, with 20 substeps per 1 ms
    period (h = 50 us).
``"rk4_expz"``
    Lie splitting: the bristle state z is advanced by its exact solution for frozen v (the equation
    is linear in z, ``z(t+h) = z_ss + (z - z_ss) exp(-|v| h / g(v))``, ``z_ss = sign(v) g(v)``),
    then ``(x, v, p)`` by RK4 with z frozen. Removes the stiff z mode of fast slips, but splits
    the strongly coupled stick oscillation: about 50x less accurate than ``rk4`` at equal cost
    (``dhc-bench bench``); not recommended.
``"heun"``
    Second-order Heun (explicit trapezoid).
``"euler"``
    Forward Euler, for reference only.

Notes
-----
Right-hand side (paper eqs. 1-5, corrected; see :mod:`dhc_env.params`)::

    theta_v = k4 u                  (quantized to 2 pi / steps_per_rev if set)
    x_v     = clip(k1 (theta_v - k2 x), -x_v_max, x_v_max)
    a(v)    = |v| sigma0 / (Fc + (Fs - Fc) exp(-(v/vs)^2))       = |v| / g(v)
    dz/dt   = v - a(v) z                                         (2)
    F_f     = sigma0 z + sigma1 dz/dt + sigma2 v                 (2)
    dv/dt   = (A p - F_f - F_L) / m                              (5)
    dp/dt   = beta / V0 (kq x_v - Kce p - A v)                   (3), (4)
    dx/dt   = v
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba as nb
import numpy as np

from . import drift as _drift
from . import layout as _layout
from . import params as _params
from .jit import refresh_cache
from .layout import KERNEL, PLANT_CONSTANTS, SENSING_CONSTANTS, Layout
from .params import FRICTION_FIELDS, CylinderParams, LuGreParams, SensingParams, stribeck

__all__ = [
    "FRICTION_COLS",
    "LANES",
    "MAX_SPLIT",
    "METHODS",
    "NPARAM",
    "PARAM",
    "PARAM_COLUMNS",
    "STATE_FIELDS",
    "friction_force",
    "integrate_rows",
    "num_threads",
    "pack_params",
    "run_chunks",
    "step_batch",
]

#: State layout, one row per cylinder.
STATE_FIELDS: tuple[str, ...] = ("x", "v", "p", "z")

#: Integrator names and their codes in the kernel.
METHODS: dict[str, int] = {"rk4": 0, "rk4_expz": 1, "heun": 2, "euler": 3}


#: The kernel's layouts (:mod:`dhc_env.layout`): columns of a packed parameter row.
PARAM = KERNEL.param
#: Columns in a packed row (:data:`PARAM`).
NPARAM = PARAM.size
# Column indices of a packed parameter row, taken from the generated layout (module constants, so
# that numba sees them as literals).
I_A, I_V0, I_BETA, I_M = PARAM.rows("A", "V0", "beta", "m")
I_KQ, I_KCE, I_K1, I_K2, I_K4, I_XVMAX, I_QTHETA = PARAM.rows("kq", "Kce", "k1", "k2", "k4", "x_v_max", "q_theta")
I_FC, I_FS, I_VS, I_S0, I_S1, I_S2 = PARAM.rows("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2")
#: Columns of the friction parameters, in FRICTION_FIELDS order.
FRICTION_COLS = PARAM.span(FRICTION_FIELDS)
# raw hydraulic fields (read only when they drift: kq and Kce are then recomputed from them)
I_KC, I_CTP, I_PS, I_CDW, I_RHO = PARAM.rows("kc", "ctp", "ps", "Cd_w", "rho")
# sensing (dhc_env.params.SensingParams) and the velocity observer's gains
I_XQ, I_XN, I_PQ, I_PN = PARAM.rows("x_resolution", "x_noise", "p_resolution", "p_noise")
I_FN, I_FO, I_OA, I_OB = PARAM.rows("load_noise", "load_offset", "obs_alpha", "obs_beta")

#: Packed column of every parameter a drift spec may name (:data:`dhc_env.drift.DRIFT_FIELDS`).
PARAM_COLUMNS: dict[str, int] = KERNEL.param_columns


def pack_params(
    cyl: CylinderParams,
    fric: LuGreParams | np.ndarray,
    n: int = 1,
    sensing: SensingParams | None = None,
    dt: float = 1e-3,
) -> np.ndarray:
    """Pack parameters into the kernel's ``(n, NPARAM)`` float64 layout.

    Parameters
    ----------
    cyl : CylinderParams
        Cylinder parameters.
    fric : LuGreParams or numpy.ndarray
        Friction parameters, or an array of shape ``(F,)`` or ``(n, F)`` in
        :data:`~dhc_env.params.FRICTION_FIELDS` order (``F`` fields).
    n : int
        Number of rows (cylinders).
    sensing : SensingParams, optional
        Sensor models (default ideal).
    dt : float
        Control period [s] (for the velocity observer's gains).

    Returns
    -------
    numpy.ndarray
        The packed array, columns :data:`PARAM` (``NPARAM`` in all).
    """
    derived = {  # the columns that are not an attribute of the same name
        "q_theta": 0.0 if cyl.steps_per_rev is None else 2.0 * math.pi / cyl.steps_per_rev,
        "Cd_w": cyl.Cd * cyl.w,
    }
    if sensing is not None:
        derived["obs_alpha"], derived["obs_beta"] = sensing.observer_gains(dt)
    row = np.zeros(NPARAM, dtype=np.float64)
    for name in dict.fromkeys(KERNEL.hydraulic + PLANT_CONSTANTS):  # CylinderParams fields and properties
        row[PARAM[name]] = derived[name] if name in derived else getattr(cyl, name)
    if sensing is not None:  # else ideal: zeros
        for name in dict.fromkeys(KERNEL.sensing + SENSING_CONSTANTS):
            row[PARAM[name]] = derived[name] if name in derived else getattr(sensing, name)
    out = np.tile(row, (n, 1))
    f = fric.as_array() if isinstance(fric, LuGreParams) else np.asarray(fric, dtype=np.float64)
    out[:, FRICTION_COLS] = f
    return out


@nb.njit(cache=True, inline="always")
def _bristle_rate(v: float, fc: float, fs: float, vs: float, s0: float) -> float:
    """``a(v) = |v| / g(v)`` [1/s]; 0 when friction is off (``Fs = 0``)."""
    gnum = stribeck(v, fc, fs, vs)
    if gnum <= 0.0:
        return 0.0
    return abs(v) * s0 / gnum


# The right-hand side, each formula once, as scalar helpers inlined into every integrator path
# (the scalar RK4, the other methods and the 8-lane RK4 of integrate_rows).
@nb.njit(cache=True, inline="always")
def _spool(theta, x, k1, k2, xvmax):
    """Spool opening ``x_v = clip(k1 (theta_v - k2 x), -x_v_max, x_v_max)`` [m] (nut and screw, eq. 1)."""
    xv = k1 * (theta - k2 * x)
    if xv > xvmax:
        return xvmax
    if xv < -xvmax:
        return -xvmax
    return xv


@nb.njit(cache=True, inline="always")
def _lugre(v, z, a, s0, s1, s2):
    """``(F_f, dz/dt)``: ``dz/dt = v - a z``, ``F_f = sigma0 z + sigma1 dz/dt + sigma2 v`` (paper eq. 2)."""
    dz = v - a * z
    return s0 * z + s1 * dz + s2 * v, dz


@nb.njit(cache=True, inline="always")
def _accel(p, ff, fl, area, m):
    """``dv/dt = (A p - F_f - F_L) / m`` [m/s^2] (force balance, paper eq. 5)."""
    return (area * p - ff - fl) / m


@nb.njit(cache=True, inline="always")
def _pressure_rate(xv, p, v, bv, kq, kce, area):
    """``dp/dt = (beta/V0) (kq x_v - Kce p - A v)`` [Pa/s], ``bv = beta/V0`` (valve eq. 3, continuity eq. 4)."""
    return bv * (kq * xv - kce * p - area * v)


@nb.njit(cache=True, inline="always")
def friction_at(v, z, prm):
    """LuGre friction force F_f [N] at velocity ``v`` [m/s] and bristle state ``z`` [m] (paper eq. 2)."""
    a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
    return _lugre(v, z, a, prm[I_S0], prm[I_S1], prm[I_S2])[0]


@nb.njit(cache=True, inline="always")
def _rate(v, prm):
    """``a(v)`` of the packed row ``prm``."""
    return _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])


@nb.njit(cache=True, inline="always")
def _rhs_a(x, v, p, z, a, theta, fl, prm):
    """``(dv, dp, dz, F_f)`` at one state given the bristle rate ``a = a(v)``."""
    xv = _spool(theta, x, prm[I_K1], prm[I_K2], prm[I_XVMAX])
    ff, dz = _lugre(v, z, a, prm[I_S0], prm[I_S1], prm[I_S2])
    dv = _accel(p, ff, fl, prm[I_A], prm[I_M])
    dp = _pressure_rate(xv, p, v, prm[I_BETA] / prm[I_V0], prm[I_KQ], prm[I_KCE], prm[I_A])
    return dv, dp, dz, ff


@nb.njit(cache=True, inline="always")
def _rhs(x, v, p, z, theta, fl, prm, zfrozen):
    """Time derivatives ``(dx, dv, dp, dz)`` and the friction force at one state."""
    dv, dp, dz, ff = _rhs_a(x, v, p, z, _rate(v, prm), theta, fl, prm)
    if zfrozen:
        dz = 0.0
    return v, dv, dp, dz, ff


@nb.njit(cache=True, inline="always")
def _theta(u, prm):
    """Stepper angle ``k4 u`` [rad], quantized to ``2 pi / steps_per_rev`` if set."""
    theta = prm[I_K4] * u
    q = prm[I_QTHETA]
    if q > 0.0:
        theta = q * math.floor(theta / q + 0.5)
    return theta


@nb.njit(cache=True, inline="always")
def _rk4(x, v, p, z, a, h, theta, fl, prm):
    """Classic RK4 step of size h, given ``a = a(v)`` of the first stage; returns the new ``(x, v, p, z)``."""
    k1v, k1p, k1z, _ = _rhs_a(x, v, p, z, a, theta, fl, prm)
    x2, v2, p2, z2 = x + 0.5 * h * v, v + 0.5 * h * k1v, p + 0.5 * h * k1p, z + 0.5 * h * k1z
    k2v, k2p, k2z, _ = _rhs_a(x2, v2, p2, z2, _rate(v2, prm), theta, fl, prm)
    x3, v3, p3, z3 = x + 0.5 * h * v2, v + 0.5 * h * k2v, p + 0.5 * h * k2p, z + 0.5 * h * k2z
    k3v, k3p, k3z, _ = _rhs_a(x3, v3, p3, z3, _rate(v3, prm), theta, fl, prm)
    x4, v4, p4, z4 = x + h * v3, v + h * k3v, p + h * k3p, z + h * k3z
    k4v, k4p, k4z, _ = _rhs_a(x4, v4, p4, z4, _rate(v4, prm), theta, fl, prm)
    c = h / 6.0
    return (
        x + c * (v + 2.0 * v2 + 2.0 * v3 + v4),
        v + c * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        p + c * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
        z + c * (k1z + 2.0 * k2z + 2.0 * k3z + k4z),
    )


#: Largest ``a(v) h`` a substep of each explicit method takes (below its real-axis stability limit:
#: RK4 2.785, Heun and Euler 2.0); a substep facing a stiffer bristle mode is split into equal parts.
STIFF_LIMIT: tuple[float, float, float, float] = (2.5, math.inf, 1.8, 1.8)
#: Most parts a substep is split into. A state whose bristle mode is stiffer still (``a(v) h`` above
#: ``MAX_SPLIT`` times the limit: sliding faster than ~6 m/s at the defaults, or a config with
#: almost no Coulomb friction) is not integrated further: the period ends there and the episode
#: terminates with ``integration_limit``. It bounds the work of a period at ``MAX_SPLIT`` times a
#: normal one.
MAX_SPLIT = 256


@nb.njit(cache=True, inline="always")
def _substep(x, v, p, z, h, theta, fl, prm, method):
    """One step of size h of the chosen method; returns the new ``(x, v, p, z)``."""
    if method == 0:
        return _rk4(x, v, p, z, _rate(v, prm), h, theta, fl, prm)
    if method == 1:
        # exact update of the bristle state for frozen v (linear in z), then RK4 with z frozen
        a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
        if a > 0.0:
            zss = v / a
            z = zss + (z - zss) * math.exp(-a * h)
        else:
            z = z + v * h
        k1x, k1v, k1p, k1z, _ = _rhs(x, v, p, z, theta, fl, prm, True)
        k2x, k2v, k2p, k2z, _ = _rhs(
            x + 0.5 * h * k1x, v + 0.5 * h * k1v, p + 0.5 * h * k1p, z + 0.5 * h * k1z, theta, fl, prm, True
        )
        k3x, k3v, k3p, k3z, _ = _rhs(
            x + 0.5 * h * k2x, v + 0.5 * h * k2v, p + 0.5 * h * k2p, z + 0.5 * h * k2z, theta, fl, prm, True
        )
        k4x, k4v, k4p, k4z, _ = _rhs(x + h * k3x, v + h * k3v, p + h * k3p, z + h * k3z, theta, fl, prm, True)
        c = h / 6.0
        return (
            x + c * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
            v + c * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
            p + c * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
            z + c * (k1z + 2.0 * k2z + 2.0 * k3z + k4z),
        )
    if method == 2:
        k1x, k1v, k1p, k1z, _ = _rhs(x, v, p, z, theta, fl, prm, False)
        k2x, k2v, k2p, k2z, _ = _rhs(x + h * k1x, v + h * k1v, p + h * k1p, z + h * k1z, theta, fl, prm, False)
        return (
            x + 0.5 * h * (k1x + k2x),
            v + 0.5 * h * (k1v + k2v),
            p + 0.5 * h * (k1p + k2p),
            z + 0.5 * h * (k1z + k2z),
        )
    k1x, k1v, k1p, k1z, _ = _rhs(x, v, p, z, theta, fl, prm, False)
    return x + h * k1x, v + h * k1v, p + h * k1p, z + h * k1z


@nb.njit(cache=True)
def _integrate_one(s, u, fl, prm, dt, nsub, method):
    """Integrate one cylinder's state ``s`` (length 4, in place); return the final friction force.

    ``nsub`` substeps of ``h = dt / nsub``; an explicit substep that would face a bristle mode
    stiffer than :data:`STIFF_LIMIT` (``a(v) h`` too large: fast slips, above ~2.5 cm/s at the
    default h = 50 us) is split into just enough equal parts, so the scheme stays stable at any
    speed and costs nothing extra where the tasks run.
    """
    theta = _theta(u, prm)
    h = dt / nsub
    lim = STIFF_LIMIT[method]
    x, v, p, z = s[0], s[1], s[2], s[3]
    for _ in range(nsub):
        a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
        if a * h > lim:
            if not a * h <= lim * MAX_SPLIT:
                s[0], s[1], s[2], s[3] = x, v, p, z
                return math.nan  # the integration limit (see MAX_SPLIT)
            m = math.ceil(a * h / lim)
            hm = h / m
            for _j in range(m):
                x, v, p, z = _substep(x, v, p, z, hm, theta, fl, prm, method)
        elif method == 0:  # the rate of the check is the first stage's
            x, v, p, z = _rk4(x, v, p, z, a, h, theta, fl, prm)
        else:
            x, v, p, z = _substep(x, v, p, z, h, theta, fl, prm, method)
    s[0], s[1], s[2], s[3] = x, v, p, z
    _, _, _, _, ff = _rhs(x, v, p, z, theta, fl, prm, False)
    return ff


#: Cylinders integrated side by side by the RK4 kernel (:func:`integrate_rows`).
LANES = 8

#: Rows of the scratch array of integrate_rows, one column per lane: state, per-lane constants
#: (``dF = Fs - Fc``, ``beta_V0 = beta / V0``), bristle rate and exp term, stage state, v2, v3, and
#: the ``(dv, dp, dz)`` of each of the four stages.
_LANE = Layout.of(
    *("x", "v", "p", "z", "theta", "F_L", "k1", "k2", "x_v_max", "Fc", "dF", "vs", "sigma0", "sigma1", "sigma2"),
    *("A", "m", "beta_V0", "kq", "Kce", "rate", "exp", "x_s", "v_s", "p_s", "z_s", "v2", "v3"),
    *(("d1", 3), ("d2", 3), ("d3", 3), ("d4", 3)),
)
_X, _V, _P, _Z, _TH, _FL = _LANE.rows("x", "v", "p", "z", "theta", "F_L")
_K1, _K2, _XM = _LANE.rows("k1", "k2", "x_v_max")
_FC, _DF, _VS, _S0, _S1, _S2 = _LANE.rows("Fc", "dF", "vs", "sigma0", "sigma1", "sigma2")
_A, _M, _BV, _KQ, _KCE = _LANE.rows("A", "m", "beta_V0", "kq", "Kce")
_RATE, _EXP, _XS, _VST, _PS, _ZS, _V2, _V3 = _LANE.rows("rate", "exp", "x_s", "v_s", "p_s", "z_s", "v2", "v3")
_D1, _D2, _D3, _D4 = _LANE.rows("d1", "d2", "d3", "d4")  # each: dv, dp, dz of a stage
_NSCRATCH = _LANE.size


@nb.njit(cache=True, inline="always")
def _lanes_rate(S, vrow):
    """``a(v)`` of :func:`_bristle_rate` for every lane, ``v`` in scratch row ``vrow`` (same arithmetic).

    The exponentials have a loop of their own, so that the arithmetic loops around them have no
    calls and the compiler can vectorize them across lanes.
    """
    for j in range(LANES):
        q = S[vrow, j] / S[_VS, j]
        S[_EXP, j] = -(q * q)
    for j in range(LANES):
        S[_EXP, j] = math.exp(S[_EXP, j])
    for j in range(LANES):
        gnum = S[_FC, j] + S[_DF, j] * S[_EXP, j]
        S[_RATE, j] = 0.0 if gnum <= 0.0 else abs(S[vrow, j]) * S[_S0, j] / gnum


@nb.njit(cache=True, inline="always")
def _lanes_rhs(S, xr, vr, pr, zr, d):
    """``(dv, dp, dz)`` of :func:`_rhs_a` for every lane into scratch rows ``d, d + 1, d + 2``."""
    for j in range(LANES):
        xv = _spool(S[_TH, j], S[xr, j], S[_K1, j], S[_K2, j], S[_XM, j])
        v, p = S[vr, j], S[pr, j]
        ff, dz = _lugre(v, S[zr, j], S[_RATE, j], S[_S0, j], S[_S1, j], S[_S2, j])
        S[d, j] = _accel(p, ff, S[_FL, j], S[_A, j], S[_M, j])
        S[d + 1, j] = _pressure_rate(xv, p, v, S[_BV, j], S[_KQ, j], S[_KCE, j], S[_A, j])
        S[d + 2, j] = dz


@nb.njit(cache=True, inline="always")
def _lanes_stage(S, hs, xr, d, vsave):
    """The next RK4 stage state of every lane: ``(x, v, p, z) + hs * (S[xr], dv, dp, dz of rows d..d + 2)``.

    Written into the stage rows ``_XS, _VST, _PS, _ZS``, its velocity also into row ``vsave``
    unless that is negative (the arithmetic of :func:`_rk4`).
    """
    for j in range(LANES):
        S[_XS, j] = S[_X, j] + hs * S[xr, j]
        S[_VST, j] = S[_V, j] + hs * S[d, j]
        S[_PS, j] = S[_P, j] + hs * S[d + 1, j]
        S[_ZS, j] = S[_Z, j] + hs * S[d + 2, j]
        if vsave >= 0:
            S[vsave, j] = S[_VST, j]


@nb.njit(cache=True)
def integrate_rows(state, u, fl, prm, rows, nrows, dt, nsub, method, ff_out):
    """Integrate the cylinders ``rows[:nrows]`` (at most :data:`LANES`) over one period, in place.

    The same arithmetic as :func:`_integrate_one` row by row, so the result is bit-identical to it.
    RK4 (``method`` 0) on three or more rows advances :data:`LANES` of them side by side, stage by
    stage, from a scratch array with one column per lane: their dependency chains (exp,
    divisions) are independent, so the CPU overlaps them, and the arithmetic between the
    exponentials vectorizes across lanes (about 3x the throughput of one row at a time). The
    ``a(v)`` of the stiffness check is reused as the first stage's; a substep in which any row
    needs splitting (see :data:`STIFF_LIMIT`) is taken row by row with :func:`_substep`.

    Parameters
    ----------
    state : numpy.ndarray
        ``(N, 4)`` states, rows ``rows[:nrows]`` overwritten.
    u : numpy.ndarray
        ``(N,)`` controller outputs.
    fl : numpy.ndarray
        ``(N,)`` load forces [N].
    prm : numpy.ndarray
        ``(N, NPARAM)`` packed parameters.
    rows : numpy.ndarray
        Row indices (int64), at least ``nrows`` of them.
    nrows : int
        Number of rows to integrate, ``<= LANES``.
    dt : float
        Control period [s].
    nsub : int
        Substeps per period.
    method : int
        Integrator code.
    ff_out : numpy.ndarray
        ``(N,)``; receives the friction force at the end of the period [N].
    """
    if method != 0 or nrows <= 2:  # too few rows to interleave: the scalar loop
        for j in range(nrows):
            i = rows[j]
            ff_out[i] = _integrate_one(state[i], u[i], fl[i], prm[i], dt, nsub, method)
        return
    h = dt / nsub
    c = h / 6.0
    lim = STIFF_LIMIT[0]
    S = np.empty((_NSCRATCH, LANES))
    stopped = np.zeros(LANES, dtype=np.bool_)  # rows past MAX_SPLIT: held, F_f NaN (integration_limit)
    for j in range(LANES):  # lanes beyond nrows repeat row 0 (computed, never stored)
        i = rows[j] if j < nrows else rows[0]
        pi = prm[i]
        S[_X, j], S[_V, j], S[_P, j], S[_Z, j] = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
        S[_TH, j], S[_FL, j] = _theta(u[i], pi), fl[i]
        S[_K1, j], S[_K2, j], S[_XM, j] = pi[I_K1], pi[I_K2], pi[I_XVMAX]
        S[_FC, j], S[_DF, j], S[_VS, j] = pi[I_FC], pi[I_FS] - pi[I_FC], pi[I_VS]
        S[_S0, j], S[_S1, j], S[_S2, j] = pi[I_S0], pi[I_S1], pi[I_S2]
        S[_A, j], S[_M, j], S[_BV, j] = pi[I_A], pi[I_M], pi[I_BETA] / pi[I_V0]
        S[_KQ, j], S[_KCE, j] = pi[I_KQ], pi[I_KCE]
    for _ in range(nsub):
        _lanes_rate(S, _V)
        split = False
        for j in range(nrows):
            if S[_RATE, j] * h > lim:
                split = True
        if split:  # rare (fast slips): the scalar path of _integrate_one, row by row
            for j in range(nrows):
                i = rows[j]
                x, v, p, z = S[_X, j], S[_V, j], S[_P, j], S[_Z, j]
                a = S[_RATE, j]
                if stopped[j]:
                    continue
                if a * h > lim:
                    if not a * h <= lim * MAX_SPLIT:
                        stopped[j] = True
                        continue
                    m = math.ceil(a * h / lim)
                    hm = h / m
                    for _j in range(m):
                        x, v, p, z = _substep(x, v, p, z, hm, S[_TH, j], fl[i], prm[i], 0)
                else:
                    x, v, p, z = _substep(x, v, p, z, h, S[_TH, j], fl[i], prm[i], 0)
                S[_X, j], S[_V, j], S[_P, j], S[_Z, j] = x, v, p, z
            continue
        # RK4 stage by stage on all lanes: the arithmetic of _rk4
        _lanes_rhs(S, _X, _V, _P, _Z, _D1)
        _lanes_stage(S, 0.5 * h, _V, _D1, _V2)
        _lanes_rate(S, _VST)
        _lanes_rhs(S, _XS, _VST, _PS, _ZS, _D2)
        _lanes_stage(S, 0.5 * h, _V2, _D2, _V3)
        _lanes_rate(S, _VST)
        _lanes_rhs(S, _XS, _VST, _PS, _ZS, _D3)
        _lanes_stage(S, h, _V3, _D3, -1)
        _lanes_rate(S, _VST)
        _lanes_rhs(S, _XS, _VST, _PS, _ZS, _D4)
        for j in range(LANES):
            x, v, p, z = S[_X, j], S[_V, j], S[_P, j], S[_Z, j]
            S[_X, j] = x + c * (v + 2.0 * S[_V2, j] + 2.0 * S[_V3, j] + S[_VST, j])
            S[_V, j] = v + c * (S[_D1, j] + 2.0 * S[_D2, j] + 2.0 * S[_D3, j] + S[_D4, j])
            S[_P, j] = p + c * (S[_D1 + 1, j] + 2.0 * S[_D2 + 1, j] + 2.0 * S[_D3 + 1, j] + S[_D4 + 1, j])
            S[_Z, j] = z + c * (S[_D1 + 2, j] + 2.0 * S[_D2 + 2, j] + 2.0 * S[_D3 + 2, j] + S[_D4 + 2, j])
    for j in range(nrows):
        i = rows[j]
        x, v, p, z = S[_X, j], S[_V, j], S[_P, j], S[_Z, j]
        state[i, 0], state[i, 1], state[i, 2], state[i, 3] = x, v, p, z
        ff_out[i] = math.nan if stopped[j] else _rhs(x, v, p, z, S[_TH, j], fl[i], prm[i], False)[4]


@nb.njit(cache=True, nogil=True)
def _step_serial(state, u, fl, prm, dt, nsub, method, ff_out, r0, r1):
    """Rows ``[r0, r1)`` in blocks of :data:`LANES` (releases the GIL: chunks run on threads)."""
    if r1 - r0 == 1:  # a batch of one: integrate_rows would call _integrate_one
        ff_out[r0] = _integrate_one(state[r0], u[r0], fl[r0], prm[r0], dt, nsub, method)
        return
    rows = np.empty(LANES, dtype=np.int64)
    for b0 in range(r0, r1, LANES):
        nr = min(LANES, r1 - b0)
        for j in range(nr):
            rows[j] = b0 + j
        integrate_rows(state, u, fl, prm, rows, nr, dt, nsub, method, ff_out)


#: Batch size from which the kernels run their rows on all threads (:func:`run_chunks`).
PARALLEL_MIN_BATCH = 256

_POOL: tuple[int, int, ThreadPoolExecutor] | None = None  # (pid, workers, pool)


def num_threads() -> int:
    """Threads the kernels use on a large batch: ``numba.get_num_threads()`` (``NUMBA_NUM_THREADS``)."""
    return max(1, int(nb.get_num_threads()))


def run_chunks(kernel: Callable[..., Any], n: int, args: tuple, threads: int | None = None) -> None:
    """Call ``kernel(*args, r0, r1)`` on contiguous chunks of rows ``[0, n)``, one per thread.

    The kernels are numba functions compiled with ``nogil=True``: the chunks run truly in parallel
    on a small thread pool (the calling thread takes the first). Unlike numba's ``prange`` under
    OpenMP, whose spinning threads slow a loaded machine down several-fold, a busy machine simply
    runs the chunks one after another. Batches below :data:`PARALLEL_MIN_BATCH` (or one thread)
    run in the calling thread.

    Parameters
    ----------
    kernel : callable
        ``kernel(*args, r0, r1)`` processes rows ``[r0, r1)``.
    n : int
        Number of rows.
    args : tuple
        The kernel's leading arguments.
    threads : int, optional
        Number of chunks; default :func:`num_threads`.
    """
    global _POOL
    if n < PARALLEL_MIN_BATCH:
        kernel(*args, 0, n)
        return
    t = num_threads() if threads is None else max(1, int(threads))
    if t == 1:
        kernel(*args, 0, n)
        return
    blocks = (n + LANES - 1) // LANES
    bounds = [min(n, (blocks * j // t) * LANES) for j in range(t + 1)]
    pid = os.getpid()
    if _POOL is None or _POOL[0] != pid or _POOL[1] < t - 1:  # (a forked child needs its own threads)
        _POOL = (pid, t - 1, ThreadPoolExecutor(max_workers=t - 1, thread_name_prefix="dhc_env"))
    futures = [_POOL[2].submit(kernel, *args, bounds[j], bounds[j + 1]) for j in range(1, t)]
    kernel(*args, bounds[0], bounds[1])
    for f in futures:
        f.result()


def step_batch(
    state: np.ndarray,
    u: np.ndarray,
    load: np.ndarray,
    prm: np.ndarray,
    dt: float,
    substeps: int,
    method: int,
    ff_out: np.ndarray,
) -> None:
    """Advance ``N`` cylinders by one zero-order-hold control period, in place.

    Parameters
    ----------
    state : numpy.ndarray
        ``(N, 4)`` float64 states ``(x [m], v [m/s], p [Pa], z [m])``; overwritten.
    u : numpy.ndarray
        ``(N,)`` float64 controller outputs (the paper's u; ``theta_v = k4 u`` [rad]).
    load : numpy.ndarray
        ``(N,)`` float64 load forces F_L [N], held over the period.
    prm : numpy.ndarray
        ``(N, NPARAM)`` float64 packed parameters (:func:`pack_params`).
    dt : float
        Control period [s].
    substeps : int
        Fixed integration steps per period.
    method : int
        Integrator code, a value of :data:`METHODS`.
    ff_out : numpy.ndarray
        ``(N,)`` float64; receives the friction force F_f [N] at the end of the period.
    """
    n = state.shape[0]
    if n < PARALLEL_MIN_BATCH:
        _step_serial(state, u, load, prm, dt, substeps, method, ff_out, 0, n)
    else:
        run_chunks(_step_serial, n, (state, u, load, prm, dt, substeps, method, ff_out))


@nb.njit(cache=True)
def _friction_rows(state, prm, out):
    for i in range(state.shape[0]):
        out[i] = friction_at(state[i, 1], state[i, 3], prm[i])


def friction_force(state: np.ndarray, prm: np.ndarray) -> np.ndarray:
    """LuGre friction force F_f [N] at states ``(N, 4)`` with packed parameters ``(N, NPARAM)`` (paper eq. 2)."""
    out = np.empty(state.shape[0])
    _friction_rows(np.ascontiguousarray(state, dtype=np.float64), np.ascontiguousarray(prm, dtype=np.float64), out)
    return out


# The kernels read the layout's columns as constants and inline stribeck(); numba's cache checks only
# this file, so it is dropped when the files they come from change (one recompilation).
refresh_cache(
    (_integrate_one, integrate_rows, _step_serial, _friction_rows),
    [m.__file__ for m in (_layout, _params, _drift)],
)
