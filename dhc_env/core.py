"""The step of the environment for a batch of cylinders: one implementation for DHCEnv and DHCVectorEnv.

This module has no Gymnasium import. :class:`EnvConfig` resolves and validates the environment's
keyword arguments; :class:`Batch` holds the arrays of ``N`` episodes (states, packed parameters,
reference and drift tables, step counters, sensor and actuator states, observations, an info
buffer) and advances them with one numba call per control step. :class:`~dhc_env.env.DHCEnv` is a
batch of one, :class:`~dhc_env.vector.DHCVectorEnv` a batch of ``N``; both only validate actions
and build Gymnasium's return values from the arrays.

One control step of a row, in one compiled pass (:func:`_step_rows`):

1. parameters of period ``k`` from the row's drift table (held after its end): friction,
   hydraulics (then ``kq`` and ``Kce`` are recomputed from ``ps``, ``kc``, ``ctp``) and sensing;
2. the actuation delay: the action enters the row's queue and the one given ``delay`` periods
   earlier leaves it (zeros fill the queue at a reset);
3. ``u = ACTION_SCALE * a``, load ``F_L`` of period ``k``; the plant integrated over ``dt``
   (:func:`dhc_env.plant.integrate_rows`, rows side by side);
4. ``k += 1``; termination: non-finite state, the integration limit, then ``|x| > x_limit``, then
   ``|p| > ps``;
5. the sensors (:class:`~dhc_env.params.SensingParams`; their noise from a counter-based
   generator keyed by a seed each row draws from its ``np_random`` at reset), the observation
   (SI signals over :data:`OBS_SCALES`, float32; the previous one when the state is not finite or
   the observation would overflow), reward, and the info values of the step.

The v0 option ``sensor_noise`` (Gaussian noise on the exact signals) stops the pass after 4; the
caller draws that noise from the row's generator (only for rows whose state is finite, as the
single env always did) and :func:`_observe_rows` finishes. A reset draws, from the row's generator
and in this order: the reference table, the drift table, the initial position (``random_init``),
the v0 observation noise, the sensor seed (non-ideal sensing), the delay (when it is a range).

Info buffer layout (generated, :mod:`dhc_env.layout`): ``buf[j, i]`` is value ``j`` of row ``i``,
``j`` in :data:`INFO_COLUMNS` (``t, x, v, p, z, F_f, u, x_ref, v_ref, F_L``, then the friction
parameters in :data:`~dhc_env.params.FRICTION_FIELDS` order, then the hydraulic ones in
:data:`~dhc_env.drift.HYDRAULIC_FIELDS` order), then the reward, the termination code, the
clipped action, the applied load and three noise draws. The info dict is built from the same
layout (:attr:`dhc_env.layout.KernelLayout.info_dict`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numba as nb
import numpy as np

from . import config as _config
from . import drift as _drift
from . import layout as _layout
from . import params as _params
from . import plant as _plant
from .config import ACTION_SCALE, MAX_DELAY, MAX_TABLE_ROWS, VERSIONS, EnvConfig, PlantModel, initial_state
from .drift import HYDRAULIC_FIELDS
from .jit import entry_point, refresh_cache
from .layout import INFO_SCALARS as INFO_SCALARS  # the scalar info keys (dhc_env.vector reads them here)
from .layout import KERNEL, Layout
from .params import FRICTION_FIELDS
from .plant import (
    I_CDW,
    I_CTP,
    I_FN,
    I_FO,
    I_KC,
    I_KCE,
    I_KQ,
    I_OA,
    I_OB,
    I_PN,
    I_PQ,
    I_PS,
    I_RHO,
    I_XN,
    I_XQ,
    LANES,
    METHODS,
    PARAM_COLUMNS,
    friction_at,
    friction_force,
    integrate_one,
    integrate_rows,
    pack_params,
    run_chunks,
)

__all__ = [
    "ACTION_SCALE",
    "INFO_COLUMNS",
    "MAX_DELAY",
    "MAX_TABLE_ROWS",
    "OBS_NAMES",
    "OBS_SCALES",
    "OBS_UNITS",
    "REWARD_ACTION_WEIGHT",
    "REWARD_ERROR_SCALE",
    "TERMINATION_PENALTY",
    "TERMINATION_REASONS",
    "VERSIONS",
    "Batch",
    "EnvConfig",
    "PlantModel",
]


#: Names, scales (SI value of 1.0) and units of the observation entries.
OBS_NAMES: tuple[str, ...] = ("error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L")
OBS_SCALES: np.ndarray = np.array([1e-5, 1e-4, 1e-4, 1e-2, 1e-4, 1e-3, 1e6, 100.0])
OBS_UNITS: tuple[str, ...] = ("m", "m", "m/s", "m/s^2", "m", "m/s", "Pa", "N")

#: Scale of the tracking error in the reward [m].
REWARD_ERROR_SCALE = 1e-5
#: Weight of the control-effort term of the reward [-].
REWARD_ACTION_WEIGHT = 1e-3
#: Reward given once when the episode terminates on leaving the safe range [-].
TERMINATION_PENALTY = 1e4

#: ``info["termination_reason"]`` by termination code (0: the episode goes on).
TERMINATION_REASONS: tuple[str, ...] = ("", "non_finite", "position_limit", "pressure_limit", "integration_limit")

#: Rows of the info buffer that are reported: the scalars, ``info["friction"]``, ``info["hydraulics"]``.
INFO_COLUMNS: tuple[str, ...] = KERNEL.info_columns


# rows of the info buffer, from the generated layout (dhc_env.layout; module constants: literals for numba)
_INFO = KERNEL.info
B_T, B_X, B_V, B_P, B_Z, B_FF, B_U = _INFO.rows("t", "x", "v", "p", "z", "F_f", "u")
B_XREF, B_VREF, B_FL = _INFO.rows("x_ref", "v_ref", "F_L")
B_FRIC = _INFO[FRICTION_FIELDS[0]]  # the friction fields, then the hydraulic ones
B_HYD = _INFO[HYDRAULIC_FIELDS[0]]
B_REWARD, B_REASON, B_ACTION, B_LOAD, B_NOISE = _INFO.rows("reward", "reason", "action", "load", "noise")
NBUF = _INFO.size
# the friction and hydraulic columns of a packed row, copied to the info rows from B_FRIC on at every step
_P_REPORTED = KERNEL.reported.start
_N_REPORTED = KERNEL.reported.stop - KERNEL.reported.start

# entries of the config array: v0 noise standard deviations of x, v, p (3); sensors modelled
# (non-ideal sensing); hydraulic fields drift (recompute kq and Kce)
_CFG = Layout.of("dt", "nsub", "method", "x_limit", "ps", "drift", "noise", ("std", 3), "sense", "hydrift")
C_DT, C_NSUB, C_METHOD, C_XLIM = _CFG.rows("dt", "nsub", "method", "x_limit")
C_PS, C_DRIFT, C_NOISE = _CFG.rows("ps", "drift", "noise")
C_STD, C_SENSE, C_HYDRIFT = _CFG.rows("std", "sense", "hydrift")
NCFG = _CFG.size

_R_NON_FINITE, _R_POSITION, _R_PRESSURE, _R_INTEGRATION = 1, 2, 3, 4
_OBS_SCALES = tuple(float(s) for s in OBS_SCALES)
_OS0, _OS1, _OS2, _OS3, _OS4, _OS5, _OS6, _OS7 = _OBS_SCALES
_GAMMA = np.uint64(0x9E3779B97F4A7C15)  # splitmix64's increment
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


# ----------------------------------------------------------------------------------------------
# compiled step
# ----------------------------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _begin_row(i, prm, ref, drift, dcols, kk, buf, cfg, queue, dly):
    """Parameters, delayed controller output and load of period ``k`` of row ``i`` (before integration)."""
    k = kk[i]
    if cfg[C_DRIFT] != 0.0:
        di = i if drift.shape[0] > 1 else 0
        kd = min(k, drift.shape[1] - 1)
        for j in range(dcols.shape[0]):
            prm[i, dcols[j]] = drift[di, kd, j]
        if cfg[C_HYDRIFT] != 0.0:
            prm[i, I_KQ] = prm[i, I_CDW] * math.sqrt(prm[i, I_PS] / prm[i, I_RHO])
            prm[i, I_KCE] = prm[i, I_KC] + prm[i, I_CTP]
    a = buf[B_ACTION, i]
    d = dly[i]
    if d > 0:  # the queue holds the last d actions, newest first
        applied = queue[i, d - 1]
        for j in range(d - 1, 0, -1):
            queue[i, j] = queue[i, j - 1]
        queue[i, 0] = a
        a = applied
    buf[B_U, i] = ACTION_SCALE * a
    buf[B_LOAD, i] = ref[i if ref.shape[0] > 1 else 0, k, 3]


@nb.njit(cache=True, inline="always")
def _end_row(i, state, prm, kk, buf, cfg):
    """``k += 1`` and the termination code of row ``i`` after integration."""
    kk[i] += 1
    x, v, p, z = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    reason = 0
    if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(p) and math.isfinite(z)):
        reason = _R_NON_FINITE
    elif math.isnan(buf[B_FF, i]):  # the integrator stopped (dhc_env.plant.MAX_SPLIT)
        reason = _R_INTEGRATION
        buf[B_FF, i] = friction_at(v, z, prm[i])
    elif abs(x) > cfg[C_XLIM]:
        reason = _R_POSITION
    elif abs(p) > cfg[C_PS]:
        reason = _R_PRESSURE
    buf[B_REASON, i] = reason


@nb.njit(cache=True, inline="always")
def _mix64(z):
    """splitmix64's output function: a bijective avalanche of a 64-bit word."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@nb.njit(cache=True, inline="always")
def _normals(seed, counter):
    """Two independent standard normal draws number ``counter`` of the stream ``seed`` (Box-Muller).

    The words are splitmix64's outputs ``mix(seed + j gamma)`` for ``j = 2 counter + 1, 2 counter + 2``:
    a counter-based generator, so that a row's noise depends only on its seed and step.
    """
    j = np.uint64(2) * np.uint64(counter)
    w1 = _mix64(seed + (j + np.uint64(1)) * _GAMMA)
    w2 = _mix64(seed + (j + np.uint64(2)) * _GAMMA)
    u1 = (float(w1 >> np.uint64(11)) + 1.0) * 1.1102230246251565e-16  # (0, 1]
    u2 = float(w2 >> np.uint64(11)) * 1.1102230246251565e-16  # [0, 1)
    r = math.sqrt(-2.0 * math.log(u1))
    return r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)


@nb.njit(cache=True, inline="always")
def _quantize(value, q):
    """``q round(value / q)``, or ``value`` when ``q = 0``."""
    if q > 0.0:
        return q * math.floor(value / q + 0.5)
    return value


@nb.njit(cache=True, inline="always")
def _sense(i, k, x, v, p, load, prm, sens, seeds, dt):
    """Measured ``(x, v, p, F_L)`` of row ``i`` at step ``k`` (:class:`~dhc_env.params.SensingParams`)."""
    nx, npr = _normals(seeds[i], 2 * k)
    nf, _ = _normals(seeds[i], 2 * k + 1)
    mx = _quantize(x + prm[i, I_XN] * nx, prm[i, I_XQ])
    alpha = prm[i, I_OA]
    if alpha > 0.0:  # the drive's tracking observer on the encoder reading
        if k == 0:
            sens[i, 0] = mx
            sens[i, 1] = 0.0
        else:
            xp = sens[i, 0] + sens[i, 1] * dt
            r = mx - xp
            sens[i, 0] = xp + alpha * r
            sens[i, 1] = sens[i, 1] + prm[i, I_OB] * r
        mv = sens[i, 1]
    else:
        mv = v
    mp = _quantize(p + prm[i, I_PN] * npr, prm[i, I_PQ])
    mf = load + prm[i, I_FO] + prm[i, I_FN] * nf
    return mx, mv, mp, mf


@nb.njit(cache=True, inline="always")
def _observe_row(i, state, prm, ref, kk, buf, obs, last_obs, cfg, sens, seeds):
    """Observation, reward and info values of row ``i`` at its step ``k`` (termination code in buf)."""
    k = kk[i]
    ri = i if ref.shape[0] > 1 else 0
    r0, r1, r2, r3 = ref[ri, k, 0], ref[ri, k, 1], ref[ri, k, 2], ref[ri, k, 3]
    x, v, p, z = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    reason = int(buf[B_REASON, i])
    if reason == _R_NON_FINITE:
        for j in range(8):
            obs[i, j] = last_obs[i, j]
    else:
        mx, mv, mp, mf = x, v, p, r3
        if cfg[C_NOISE] != 0.0:
            mx = x + cfg[C_STD] * buf[B_NOISE, i]
            mv = v + cfg[C_STD + 1] * buf[B_NOISE + 1, i]
            mp = p + cfg[C_STD + 2] * buf[B_NOISE + 2, i]
        if cfg[C_SENSE] != 0.0:
            mx, mv, mp, mf = _sense(i, k, x, v, p, r3, prm, sens, seeds, cfg[C_DT])
        obs[i, 0] = (r0 - mx) / _OS0
        obs[i, 1] = r0 / _OS1
        obs[i, 2] = r1 / _OS2
        obs[i, 3] = r2 / _OS3
        obs[i, 4] = mx / _OS4
        obs[i, 5] = mv / _OS5
        obs[i, 6] = mp / _OS6
        obs[i, 7] = mf / _OS7
        if reason != 0:  # a diverged state overflows float32: keep the observation finite
            finite = True
            for j in range(8):
                if not math.isfinite(obs[i, j]):
                    finite = False
            if not finite:
                for j in range(8):
                    obs[i, j] = last_obs[i, j]
    for j in range(8):
        last_obs[i, j] = obs[i, j]
    a0 = buf[B_ACTION, i]
    if reason != 0:
        buf[B_REWARD, i] = -TERMINATION_PENALTY
    else:
        buf[B_REWARD, i] = -abs(r0 - x) / REWARD_ERROR_SCALE - REWARD_ACTION_WEIGHT * a0 * a0
    buf[B_T, i] = k * cfg[C_DT]
    buf[B_X, i], buf[B_V, i], buf[B_P, i], buf[B_Z, i] = x, v, p, z
    buf[B_XREF, i], buf[B_VREF, i], buf[B_FL, i] = r0, r1, r3
    for j in range(_N_REPORTED):  # friction, then hydraulics: one block in both arrays
        buf[B_FRIC + j, i] = prm[i, _P_REPORTED + j]


@nb.njit(cache=True, nogil=True)
def _step_rows(
    actions,
    active,
    state,
    prm,
    ref,
    drift,
    dcols,
    kk,
    buf,
    obs,
    last_obs,
    cfg,
    sens,
    seeds,
    queue,
    dly,
    observe,
    r0,
    r1,
):
    """Step the active rows of ``[r0, r1)`` with clipped actions ``actions``; see the module docstring.

    Rows go through the plant in blocks of up to :data:`~dhc_env.plant.LANES` active rows
    (:func:`~dhc_env.plant.integrate_rows`). Releases the GIL: chunks of rows run on threads
    (:func:`~dhc_env.plant.run_chunks`).
    """
    rows = np.empty(LANES, dtype=np.int64)
    nr = 0
    for i in range(r0, r1 + 1):
        if i < r1 and active[i]:
            buf[B_ACTION, i] = actions[i]
            _begin_row(i, prm, ref, drift, dcols, kk, buf, cfg, queue, dly)
            rows[nr] = i
            nr += 1
        if nr == LANES or (i == r1 and nr > 0):
            integrate_rows(
                state, buf[B_U], buf[B_LOAD], prm, rows, nr, cfg[C_DT], int(cfg[C_NSUB]), int(cfg[C_METHOD]), buf[B_FF]
            )
            for j in range(nr):
                _end_row(rows[j], state, prm, kk, buf, cfg)
                if observe:
                    _observe_row(rows[j], state, prm, ref, kk, buf, obs, last_obs, cfg, sens, seeds)
            nr = 0


@nb.njit(cache=True)
def _step_one(a0, state, prm, ref, drift, dcols, kk, buf, obs, last_obs, cfg, sens, seeds, queue, dly, observe):
    """Step a batch of one with clipped action ``a0``; return the termination code."""
    buf[B_ACTION, 0] = a0
    _begin_row(0, prm, ref, drift, dcols, kk, buf, cfg, queue, dly)
    # integrate_rows of one row is integrate_one
    buf[B_FF, 0] = integrate_one(
        state[0], buf[B_U, 0], buf[B_LOAD, 0], prm[0], cfg[C_DT], int(cfg[C_NSUB]), int(cfg[C_METHOD])
    )
    _end_row(0, state, prm, kk, buf, cfg)
    if observe:
        _observe_row(0, state, prm, ref, kk, buf, obs, last_obs, cfg, sens, seeds)
    return int(buf[B_REASON, 0])


@nb.njit(cache=True)
def _observe_rows(mask, state, prm, ref, kk, buf, obs, last_obs, cfg, sens, seeds):
    """Observation, reward and info values of the rows where ``mask`` is true."""
    for i in range(state.shape[0]):
        if mask[i]:
            _observe_row(i, state, prm, ref, kk, buf, obs, last_obs, cfg, sens, seeds)


refresh_cache(
    (_step_rows, _step_one, _observe_rows),
    [str(f.__file__) for f in (_plant, _config, _layout, _params, _drift)],  # what their constants come from
)


# ----------------------------------------------------------------------------------------------
# the batch
# ----------------------------------------------------------------------------------------------
class Batch:
    """``N`` episodes of one :class:`EnvConfig`, advanced together.

    Arrays (row ``i`` is episode ``i``): ``state (N, 4)``, ``prm (N, NPARAM)`` (the drifting
    columns hold the parameters of the current period), ``k (N,)`` steps since the reset,
    ``obs (N, 8)`` float32, ``buf (NBUF, N)`` the info buffer (module docstring), ``sens (N, 2)``
    the velocity observer's state, ``seeds (N,)`` the sensor-noise keys, ``queue (N, D)`` the
    actions in flight and ``dly (N,)`` each row's delay. Reference and drift tables are
    ``(M, T, C)``: one table per row when they are random (``M = N``), else one shared table
    (``M = 1``), drawn once; ``dcols`` names the packed column of each drift column.

    Parameters
    ----------
    config : EnvConfig
        The configuration.
    n : int
        Number of rows.
    threads : int, optional
        Threads of a large batch's step; default :func:`~dhc_env.plant.num_threads`.
    """

    def __init__(self, config: EnvConfig, n: int = 1, threads: int | None = None) -> None:
        self.config = config
        self.n = int(n)
        self.threads = threads
        c = config
        self.n_table = c.n_table
        self._t = np.arange(self.n_table) * c.dt
        self.state = np.zeros((n, 4))
        self.prm = pack_params(c.cylinder, c.friction, n, c.sensing, c.dt)
        self.k = np.zeros(n, dtype=np.int64)
        self.buf = np.zeros((NBUF, n))
        self.obs = np.zeros((n, len(OBS_NAMES)), dtype=np.float32)
        self.last_obs = np.zeros((n, len(OBS_NAMES)), dtype=np.float32)
        self.cfg = np.zeros(NCFG)
        self.cfg[C_DT], self.cfg[C_NSUB], self.cfg[C_METHOD] = c.dt, c.substeps, METHODS[c.integrator]
        self.cfg[C_XLIM], self.cfg[C_PS] = c.cylinder.x_limit, c.cylinder.ps
        self.has_drift = not c.drift.is_identity
        self.cfg[C_DRIFT] = float(self.has_drift)
        self.has_noise = c.has_noise
        self.cfg[C_NOISE] = float(self.has_noise)
        self.cfg[C_STD : C_STD + 3] = c.noise
        self.models_sensors = c.models_sensors
        self.cfg[C_SENSE] = float(self.models_sensors)
        columns = c.drift.columns if self.has_drift else ()
        self.cfg[C_HYDRIFT] = float(any(k in HYDRAULIC_FIELDS for k in columns))
        self.dcols = np.array([PARAM_COLUMNS[k] for k in columns], dtype=np.int64)
        self.sens = np.zeros((n, 2))
        self.seeds = np.zeros(n, dtype=np.uint64)
        self.delay_random = c.delay[0] != c.delay[1]
        self.dly = np.full(n, c.delay[1], dtype=np.int64)
        self.queue = np.zeros((n, max(1, c.delay[1])))
        self.ref_random = bool(c.reference.randomized)
        self.drift_random = self.has_drift and c.drift.randomized
        # tables (a fixed reference or drift does not draw: one shared table, computed here)
        if self.ref_random:
            self.ref = np.zeros((n, self.n_table, 4))
        else:
            self.ref = np.ascontiguousarray(c.reference.table(self._t, None)).reshape(1, self.n_table, 4)
        self._drift_nominal = c.drift_nominal()
        if not self.has_drift:
            self.drift = np.zeros((1, 1, 1))
        elif self.drift_random:
            self.drift = np.zeros((n, self.n_table, len(columns)))
        else:
            self.drift = c.drift.table(self._drift_nominal, self._t, None).reshape(1, self.n_table, len(columns))
        self._k0 = 0  # k of row 0, mirrored in Python for the batch of one
        self._bind()

    def _bind(self) -> None:
        """Prebuilt kernel arguments and row-0 views (rebuilt when a table is replaced or unpickled)."""
        self._args = (
            self.state,
            self.prm,
            self.ref,
            self.drift,
            self.dcols,
            self.k,
            self.buf,
            self.obs,
            self.last_obs,
            self.cfg,
            self.sens,
            self.seeds,
            self.queue,
            self.dly,
        )
        self._obs_args = (
            self.state,
            self.prm,
            self.ref,
            self.k,
            self.buf,
            self.obs,
            self.last_obs,
            self.cfg,
            self.sens,
            self.seeds,
        )
        self._buf0 = self.buf[:, 0]
        self._obs0 = self.obs[0]
        self._step_one = entry_point(_step_one, (0.0, *self._args, True)) if self.n == 1 else _step_one

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        for key in ("_args", "_obs_args", "_buf0", "_obs0", "_step_one"):  # views (would unpickle as copies)
            del d[key]
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        self.__dict__.update(d)
        self._bind()

    # ----- tables past their horizon ------------------------------------------------------------
    @property
    def n_rows(self) -> int:
        """Rows of the reference tables (``n_table``, more once extended)."""
        return self.ref.shape[1]

    def ensure_rows(self, k_max: int) -> None:
        """Extend the reference tables so that step ``k_max`` can run (it reads row ``k_max + 1``).

        Past the tabulated horizon a randomized reference holds its last position at rest; a fixed
        one is evaluated at each further instant (as :class:`~dhc_env.env.DHCEnv` always did).

        Parameters
        ----------
        k_max : int
            The largest step count about to be stepped.
        """
        need = k_max + 2
        if need <= self.n_rows:
            return
        old = self.n_rows
        new = max(need, 2 * old)
        ext = np.zeros((self.ref.shape[0], new, 4))
        ext[:, :old] = self.ref
        if self.ref_random:
            ext[:, old:] = self._hold_rows(ext[:, self.n_table - 1])[:, None, :]
        else:
            for j in range(old, new):
                ext[0, j] = self.config.reference.table(np.array([j * self.config.dt]))[0]
        self.ref = ext
        self._bind()

    @staticmethod
    def _hold_rows(last: np.ndarray) -> np.ndarray:
        hold = last.copy()
        hold[..., 1:3] = 0.0
        return hold

    # ----- reset --------------------------------------------------------------------------------
    def reset_rows(
        self, rows: Sequence[int], rngs: Sequence[np.random.Generator], options: Mapping[str, Any] | None = None
    ) -> None:
        """Start new episodes in ``rows``, drawing from ``rngs`` (one generator per row, same order).

        Fills the rows' tables, state, sensor and actuator states, observation and info values
        (``u = 0``, ``F_f`` at the initial state, termination code 0).

        Parameters
        ----------
        rows : sequence of int
            Row indices.
        rngs : sequence of numpy.random.Generator
            Each row's generator (the env's ``np_random``).
        options : mapping, optional
            Reset options; ``options["state"]`` sets the initial state ``(x, v, p, z)``.

        Raises
        ------
        ValueError
            For a malformed or out-of-range ``options["state"]``, or unknown options.
        """
        s0 = None
        if options is not None:
            if not isinstance(options, Mapping):
                raise ValueError(f"options must be a dict, got {type(options).__name__}")
            if "state" in options:
                s0 = initial_state(options["state"])
        rows = [int(i) for i in rows]
        for i, rng in zip(rows, rngs, strict=True):
            self._draw_row(i, rng, s0)
        idx = np.array(rows, dtype=np.int64)
        self.k[idx] = 0
        if 0 in rows:
            self._k0 = 0
        self.sens[idx] = 0.0
        self.queue[idx] = 0.0
        self.buf[B_ACTION, idx] = 0.0
        self.buf[B_U, idx] = 0.0
        self.buf[B_REASON, idx] = 0.0
        self.buf[B_LOAD, idx] = self.ref[idx if self.ref_random else 0, 0, 3]
        self.buf[B_FF, idx] = friction_force(self.state[idx], self.prm[idx])
        mask = np.zeros(self.n, dtype=np.bool_)
        mask[idx] = True
        _observe_rows(mask, *self._obs_args)

    def _draw_row(self, i: int, rng: np.random.Generator, s0: np.ndarray | None) -> None:
        """Draw row ``i``'s episode from ``rng``: its tables, initial state, noise, sensor seed and delay."""
        c = self.config
        # fixed draw order: reference, drift, initial state, v0 noise, sensor seed, delay
        if self.ref_random:
            self.ref[i, : self.n_table] = c.reference.table(self._t, rng)
            if self.n_rows > self.n_table:
                self.ref[i, self.n_table :] = self._hold_rows(self.ref[i, self.n_table - 1])
        if self.drift_random:
            self.drift[i] = c.drift.table(self._drift_nominal, self._t, rng)
        if self.has_drift:
            self.prm[i, self.dcols] = self.drift[i if self.drift_random else 0, 0]
            if self.cfg[C_HYDRIFT]:
                pi = self.prm[i]
                pi[I_KQ] = pi[I_CDW] * math.sqrt(pi[I_PS] / pi[I_RHO])
                pi[I_KCE] = pi[I_KC] + pi[I_CTP]
        self.state[i] = 0.0
        if c.random_init:
            self.state[i, 0] = rng.uniform(-5e-6, 5e-6)
        if s0 is not None:
            self.state[i] = s0
        if self.has_noise:
            self.buf[B_NOISE : B_NOISE + 3, i] = rng.standard_normal(3)
        if self.models_sensors:
            self.seeds[i] = rng.integers(0, 2**64, dtype=np.uint64)
        if self.delay_random:
            self.dly[i] = rng.integers(c.delay[0], c.delay[1] + 1)

    # ----- step ---------------------------------------------------------------------------------
    def step_one(self, a0: float, rng: np.random.Generator | None) -> tuple[np.ndarray, float, int, dict[str, Any]]:
        """Step a batch of one with the clipped action ``a0``.

        Parameters
        ----------
        a0 : float
            Action in [-1, 1].
        rng : numpy.random.Generator or None
            The env's generator (used for the v0 sensor noise only).

        Returns
        -------
        tuple
            ``(observation, reward, termination code, info)``.
        """
        k = self._k0
        if k + 2 > self.ref.shape[1]:
            self.ensure_rows(k)
        self._k0 = k + 1
        if not self.has_noise:
            reason = self._step_one(a0, *self._args, True)
        else:
            reason = self._step_one(a0, *self._args, False)
            if reason != _R_NON_FINITE:
                assert rng is not None
                self.buf[B_NOISE : B_NOISE + 3, 0] = rng.standard_normal(3)
            _observe_rows(np.ones(1, dtype=np.bool_), *self._obs_args)
        v = self._buf0.tolist()
        return self._obs0.copy(), v[B_REWARD], reason, _info_dict(v)

    def step(self, actions: np.ndarray, active: np.ndarray, rngs: Sequence[np.random.Generator | None]) -> None:
        """Step the rows where ``active`` is true with clipped actions ``actions`` (float64, (N,)).

        The caller makes sure the tables reach far enough (:meth:`ensure_rows`).

        Parameters
        ----------
        actions : numpy.ndarray
            Clipped actions, one per row (inactive rows' are ignored).
        active : numpy.ndarray
            Bool mask of the rows to step.
        rngs : sequence of numpy.random.Generator or None
            Each row's generator (used for the v0 sensor noise only).
        """
        run_chunks(_step_rows, self.n, (actions, active, *self._args, not self.has_noise), self.threads)
        if not self.has_noise:
            return
        for i in np.flatnonzero(active):
            if self.buf[B_REASON, i] != _R_NON_FINITE:
                self.buf[B_NOISE : B_NOISE + 3, i] = rngs[int(i)].standard_normal(3)  # type: ignore[union-attr]
        _observe_rows(active, *self._obs_args)

    # ----- results ------------------------------------------------------------------------------
    def info(self, i: int = 0) -> dict[str, Any]:
        """The info dict of row ``i`` (SI truth; ``termination_reason`` when it terminated).

        Parameters
        ----------
        i : int
            Row index, in ``[0, n)``. Default 0 (the single-env row).

        Returns
        -------
        dict
            ``DHCEnv.step``'s info (module docstring): the scalars and the friction and hydraulic
            groups as Python floats [SI], and ``termination_reason`` (a string) when it terminated.
        """
        return _info_dict(self.buf[:, i].tolist())

    def infos(self, rows: Sequence[int] | np.ndarray | slice) -> list[dict[str, Any]]:
        """The info dicts of ``rows``.

        Parameters
        ----------
        rows : sequence of int, numpy.ndarray or slice
            The rows, each in ``[0, n)`` (any index of the batch's second buffer axis).

        Returns
        -------
        list of dict
            One info dict per row, in the order of ``rows``, as :meth:`info` builds them.
        """
        cols = self.buf[:, rows].T.tolist()
        return [_info_dict(v) for v in cols]


#: The info dict from one column of the info buffer (as a list), ``termination_reason`` included when
#: it terminated: generated from the layout (:meth:`dhc_env.layout.KernelLayout.info_function`).
_info_dict = KERNEL.info_function(TERMINATION_REASONS)


# the info rows of friction and hydraulics follow each other, as their columns in a packed row do
assert B_HYD == B_FRIC + len(FRICTION_FIELDS) and _N_REPORTED == len(FRICTION_FIELDS) + len(HYDRAULIC_FIELDS)
