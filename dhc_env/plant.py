"""The plant kernel: a batch of digital hydraulic cylinders integrated over one control period.

This module has no Gymnasium import. It packs :class:`~dhc_env.params.CylinderParams` and the
(possibly drifted) :class:`~dhc_env.params.LuGreParams` of each cylinder into one row of a float64
array, and integrates the states ``(x, v, p, z)`` of ``N`` cylinders over one zero-order-hold
control period with a fixed inner step, in a numba-compiled loop. A single environment is a batch
of one; a vector environment is the same call with ``N`` rows.

Integrators (``method``):

``"rk4"``
    Classic fourth-order Runge-Kutta on all four states. The default, with 20 substeps per 1 ms
    period (h = 50 us).
``"rk4_expz"``
    Lie splitting: the bristle state z is advanced by its exact solution for frozen v (the equation
    is linear in z, ``z(t+h) = z_ss + (z - z_ss) exp(-|v| h / g(v))``, ``z_ss = sign(v) g(v)``),
    then ``(x, v, p)`` by RK4 with z frozen. Removes the stiff z mode of fast slips.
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

import numba as nb
import numpy as np

from .params import CylinderParams, LuGreParams

__all__ = [
    "METHODS",
    "NPARAM",
    "FRICTION_COLS",
    "STATE_FIELDS",
    "friction_force",
    "pack_params",
    "step_batch",
]

#: State layout, one row per cylinder.
STATE_FIELDS: tuple[str, ...] = ("x", "v", "p", "z")

#: Integrator names and their codes in the kernel.
METHODS: dict[str, int] = {"rk4": 0, "rk4_expz": 1, "heun": 2, "euler": 3}


# Column indices of a packed parameter row (module constants, so that numba sees them as literals).
I_A = 0
I_V0 = 1
I_BETA = 2
I_M = 3
I_KQ = 4
I_KCE = 5
I_K1 = 6
I_K2 = 7
I_K4 = 8
I_XVMAX = 9
I_QTHETA = 10
I_FC = 11
I_FS = 12
I_VS = 13
I_S0 = 14
I_S1 = 15
I_S2 = 16
#: Columns of the friction parameters, in FRICTION_FIELDS order.
FRICTION_COLS = slice(I_FC, I_S2 + 1)


NPARAM = I_S2 + 1


def pack_params(cyl: CylinderParams, fric: LuGreParams | np.ndarray, n: int = 1) -> np.ndarray:
    """Pack parameters into the kernel's ``(n, NPARAM)`` float64 layout.

    :param cyl: cylinder parameters.
    :param fric: friction parameters, or an array of shape ``(6,)`` or ``(n, 6)`` in
        :data:`~dhc_env.params.FRICTION_FIELDS` order.
    :param n: number of rows (cylinders).
    :return: the packed array; columns as in :class:`P`.
    """
    row = np.empty(NPARAM, dtype=np.float64)
    row[I_A], row[I_V0], row[I_BETA], row[I_M] = cyl.A, cyl.V0, cyl.beta, cyl.m
    row[I_KQ], row[I_KCE], row[I_K1], row[I_K2], row[I_K4] = cyl.kq, cyl.Kce, cyl.k1, cyl.k2, cyl.k4
    row[I_XVMAX] = cyl.x_v_max
    row[I_QTHETA] = 0.0 if cyl.steps_per_rev is None else 2.0 * math.pi / cyl.steps_per_rev
    out = np.tile(row, (n, 1))
    f = fric.as_array() if isinstance(fric, LuGreParams) else np.asarray(fric, dtype=np.float64)
    out[:, FRICTION_COLS] = f
    return out


@nb.njit(cache=True, inline="always")
def _bristle_rate(v: float, fc: float, fs: float, vs: float, s0: float) -> float:
    """``a(v) = |v| / g(v)`` [1/s]; 0 when friction is off (``Fs = 0``)."""
    gnum = fc + (fs - fc) * math.exp(-((v / vs) ** 2))
    if gnum <= 0.0:
        return 0.0
    return abs(v) * s0 / gnum


@nb.njit(cache=True, inline="always")
def _rhs(x, v, p, z, theta, fl, prm, zfrozen):
    """Time derivatives ``(dx, dv, dp, dz)`` and the friction force at one state."""
    xv = prm[I_K1] * (theta - prm[I_K2] * x)
    xvmax = prm[I_XVMAX]
    if xv > xvmax:
        xv = xvmax
    elif xv < -xvmax:
        xv = -xvmax
    a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
    dz = v - a * z
    ff = prm[I_S0] * z + prm[I_S1] * dz + prm[I_S2] * v
    dv = (prm[I_A] * p - ff - fl) / prm[I_M]
    dp = prm[I_BETA] / prm[I_V0] * (prm[I_KQ] * xv - prm[I_KCE] * p - prm[I_A] * v)
    if zfrozen:
        dz = 0.0
    return v, dv, dp, dz, ff


#: Largest ``a(v) h`` a substep of each explicit method takes (below its real-axis stability limit:
#: RK4 2.785, Heun and Euler 2.0); a substep facing a stiffer bristle mode is split into equal parts.
STIFF_LIMIT: tuple[float, float, float, float] = (2.5, math.inf, 1.8, 1.8)


@nb.njit(cache=True, inline="always")
def _substep(x, v, p, z, h, theta, fl, prm, method):
    """One step of size h of the chosen method; returns the new ``(x, v, p, z)``."""
    if method == 0 or method == 1:
        frozen = method == 1
        if frozen:
            # exact update of the bristle state for frozen v (linear in z)
            a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
            if a > 0.0:
                zss = v / a
                z = zss + (z - zss) * math.exp(-a * h)
            else:
                z = z + v * h
        k1x, k1v, k1p, k1z, _ = _rhs(x, v, p, z, theta, fl, prm, frozen)
        k2x, k2v, k2p, k2z, _ = _rhs(x + 0.5 * h * k1x, v + 0.5 * h * k1v, p + 0.5 * h * k1p, z + 0.5 * h * k1z,
                                     theta, fl, prm, frozen)
        k3x, k3v, k3p, k3z, _ = _rhs(x + 0.5 * h * k2x, v + 0.5 * h * k2v, p + 0.5 * h * k2p, z + 0.5 * h * k2z,
                                     theta, fl, prm, frozen)
        k4x, k4v, k4p, k4z, _ = _rhs(x + h * k3x, v + h * k3v, p + h * k3p, z + h * k3z, theta, fl, prm, frozen)
        c = h / 6.0
        return (x + c * (k1x + 2.0 * k2x + 2.0 * k3x + k4x), v + c * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
                p + c * (k1p + 2.0 * k2p + 2.0 * k3p + k4p), z + c * (k1z + 2.0 * k2z + 2.0 * k3z + k4z))
    if method == 2:
        k1x, k1v, k1p, k1z, _ = _rhs(x, v, p, z, theta, fl, prm, False)
        k2x, k2v, k2p, k2z, _ = _rhs(x + h * k1x, v + h * k1v, p + h * k1p, z + h * k1z, theta, fl, prm, False)
        return x + 0.5 * h * (k1x + k2x), v + 0.5 * h * (k1v + k2v), p + 0.5 * h * (k1p + k2p), z + 0.5 * h * (k1z + k2z)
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
    theta = prm[I_K4] * u
    q = prm[I_QTHETA]
    if q > 0.0:
        theta = q * math.floor(theta / q + 0.5)
    h = dt / nsub
    lim = STIFF_LIMIT[method]
    x, v, p, z = s[0], s[1], s[2], s[3]
    for _ in range(nsub):
        a = _bristle_rate(v, prm[I_FC], prm[I_FS], prm[I_VS], prm[I_S0])
        if a * h > lim:
            m = int(math.ceil(a * h / lim))
            hm = h / m
            for _j in range(m):
                x, v, p, z = _substep(x, v, p, z, hm, theta, fl, prm, method)
        else:
            x, v, p, z = _substep(x, v, p, z, h, theta, fl, prm, method)
    s[0], s[1], s[2], s[3] = x, v, p, z
    _, _, _, _, ff = _rhs(x, v, p, z, theta, fl, prm, False)
    return ff


@nb.njit(cache=True)
def _step_serial(state, u, fl, prm, dt, nsub, method, ff_out):
    for i in range(state.shape[0]):
        ff_out[i] = _integrate_one(state[i], u[i], fl[i], prm[i], dt, nsub, method)


@nb.njit(cache=True, parallel=True)
def _step_parallel(state, u, fl, prm, dt, nsub, method, ff_out):
    for i in nb.prange(state.shape[0]):
        ff_out[i] = _integrate_one(state[i], u[i], fl[i], prm[i], dt, nsub, method)


#: Batch size from which the kernel runs its rows on all cores.
PARALLEL_MIN_BATCH = 256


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

    :param state: ``(N, 4)`` float64 states ``(x [m], v [m/s], p [Pa], z [m])``; overwritten.
    :param u: ``(N,)`` float64 controller outputs (the paper's u; ``theta_v = k4 u`` [rad]).
    :param load: ``(N,)`` float64 load forces F_L [N], held over the period.
    :param prm: ``(N, NPARAM)`` float64 packed parameters (:func:`pack_params`).
    :param dt: control period [s].
    :param substeps: fixed integration steps per period.
    :param method: integrator code, a value of :data:`METHODS`.
    :param ff_out: ``(N,)`` float64; receives the friction force F_f [N] at the end of the period.
    """
    if state.shape[0] >= PARALLEL_MIN_BATCH:
        _step_parallel(state, u, load, prm, dt, substeps, method, ff_out)
    else:
        _step_serial(state, u, load, prm, dt, substeps, method, ff_out)


def friction_force(state: np.ndarray, prm: np.ndarray) -> np.ndarray:
    """LuGre friction force F_f [N] at states ``(N, 4)`` with packed parameters ``(N, NPARAM)``."""
    v, z = state[:, 1], state[:, 3]
    fc, fs, vs, s0, s1, s2 = (prm[:, I_FC], prm[:, I_FS], prm[:, I_VS], prm[:, I_S0], prm[:, I_S1], prm[:, I_S2])
    gnum = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
    a = np.where(gnum > 0, np.abs(v) * s0 / np.where(gnum > 0, gnum, 1.0), 0.0)
    return s0 * z + s1 * (v - a * z) + s2 * v
