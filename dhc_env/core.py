"""The step of the environment for a batch of cylinders: one implementation for DHCEnv and DHCVectorEnv.

This module has no Gymnasium import. :class:`EnvConfig` resolves and validates the environment's
keyword arguments; :class:`Batch` holds the arrays of ``N`` episodes (states, packed parameters,
reference and drift tables, step counters, observations, an info buffer) and advances them with one
numba call per control step. :class:`~dhc_env.env.DHCEnv` is a batch of one,
:class:`~dhc_env.vector.DHCVectorEnv` a batch of ``N``; both only validate actions and build
Gymnasium's return values from the arrays.

One control step of a row, in one compiled pass (:func:`_step_rows`):

1. friction parameters of period ``k`` from the row's drift table (held after its end);
2. ``u = ACTION_SCALE * a``, load ``F_L`` of period ``k``; the plant integrated over ``dt``
   (:func:`dhc_env.plant.integrate_rows`, rows side by side);
3. ``k += 1``; termination: non-finite state, then ``|x| > x_limit``, then ``|p| > ps``;
4. observation (SI signals over :data:`OBS_SCALES`, float32; the previous one when the state is
   not finite or the observation would overflow), reward, and the info values of the step.

With sensor noise the pass stops after 3; the caller draws the noise from the row's generator
(only for rows whose state is finite, as the single env always did) and :func:`_observe_rows`
finishes. A reset draws, from the row's generator and in this order: the reference table, the
drift table, the initial position (``random_init``), the observation noise.

Info buffer layout: ``buf[j, i]`` is value ``j`` of row ``i``, ``j`` in :data:`INFO_COLUMNS`
(``t, x, v, p, z, F_f, u, x_ref, v_ref, F_L``, then the friction parameters in
:data:`~dhc_env.params.FRICTION_FIELDS` order), then the reward, the termination code, the clipped
action, the applied load and three noise draws.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np

from . import plant as _plant
from .drift import DriftSpec, make_drift
from .params import FRICTION_FIELDS, CylinderParams, LuGreParams, paper_preset
from .plant import (
    I_FC,
    LANES,
    METHODS,
    _integrate_one,
    friction_force,
    integrate_rows,
    pack_params,
    run_chunks,
)
from .references import TASKS, Reference

__all__ = [
    "ACTION_SCALE",
    "INFO_COLUMNS",
    "OBS_NAMES",
    "OBS_SCALES",
    "OBS_UNITS",
    "REWARD_ACTION_WEIGHT",
    "REWARD_ERROR_SCALE",
    "TERMINATION_PENALTY",
    "TERMINATION_REASONS",
    "Batch",
    "EnvConfig",
]

#: Controller output u at action +1 [u]. One action unit is a mechanical command of
#: ``ACTION_SCALE k4 / k2`` = 2.9 mm of piston; no baseline controller exceeds 30 % of it on any task.
ACTION_SCALE: float = 5e-5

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
TERMINATION_REASONS: tuple[str, ...] = ("", "non_finite", "position_limit", "pressure_limit")

#: Scalar info keys, in the order of the info dict and of the rows of the info buffer.
INFO_SCALARS: tuple[str, ...] = ("t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L")
#: Rows of the info buffer that are reported: the scalars, then ``info["friction"]``.
INFO_COLUMNS: tuple[str, ...] = INFO_SCALARS + FRICTION_FIELDS

# rows of the info buffer (module constants: literals for numba)
B_T, B_X, B_V, B_P, B_Z, B_FF, B_U, B_XREF, B_VREF, B_FL = range(10)
B_FRIC = 10  # .. 15
B_REWARD = 16
B_REASON = 17
B_ACTION = 18
B_LOAD = 19
B_NOISE = 20  # .. 22
NBUF = 23

# entries of the config array
C_DT, C_NSUB, C_METHOD, C_XLIM, C_PS, C_DRIFT, C_NOISE = range(7)
C_STD = 7  # .. 9: noise standard deviations of x, v, p
NCFG = 10

_R_NON_FINITE, _R_POSITION, _R_PRESSURE = 1, 2, 3
_NFRIC = len(FRICTION_FIELDS)
_OBS_SCALES = tuple(float(s) for s in OBS_SCALES)
_S0, _S1, _S2, _S3, _S4, _S5, _S6, _S7 = _OBS_SCALES


# ----------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------
def _coerce(kind: type, value: Any, name: str) -> Any:
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        return kind().replace(**dict(value))
    raise ValueError(f"{name} must be a {kind.__name__}, a dict of its fields or None, got {type(value).__name__}")


@dataclass(frozen=True)
class EnvConfig:
    """The resolved, validated configuration of an environment (every sub-env of a vector env shares it).

    Build it with :meth:`create` from the keyword arguments documented in
    :class:`~dhc_env.env.DHCEnv`.

    :param task_name: task name, or the class name of a custom reference.
    :param reference: the reference generator.
    :param cylinder: cylinder parameters.
    :param friction: nominal friction parameters (what controllers are told).
    :param drift: the drift specification.
    :param noise: sensor-noise standard deviations of ``(x, v, p)`` [m, m/s, Pa].
    :param integrator: integrator name, a key of :data:`~dhc_env.plant.METHODS`.
    :param substeps: integration steps per control period.
    :param dt: control period [s].
    :param duration: episode length over which references and drift are tabulated [s].
    :param random_init: whether the initial position is drawn.
    """

    task_name: str
    reference: Reference
    cylinder: CylinderParams
    friction: LuGreParams
    drift: DriftSpec
    noise: tuple[float, float, float]
    integrator: str
    substeps: int
    dt: float
    duration: float
    random_init: bool

    @classmethod
    def create(
        cls,
        task: str | Reference = "step",
        cylinder: CylinderParams | Mapping[str, Any] | None = None,
        friction: LuGreParams | Mapping[str, Any] | None = None,
        preset: str = "default",
        drift: str | DriftSpec | Mapping[str, Any] | None = "none",
        sensor_noise: Mapping[str, float] | None = None,
        steps_per_rev: int | None = None,
        integrator: str = "rk4",
        substeps: int = 20,
        dt: float = 1e-3,
        duration: float = 2.0,
        random_init: bool = False,
    ) -> EnvConfig:
        """Resolve and validate the environment's keyword arguments (see :class:`~dhc_env.env.DHCEnv`).

        :raises ValueError: naming the offending argument.
        """
        if isinstance(task, str):
            if task not in TASKS:
                raise ValueError(f"unknown task {task!r}; allowed: {sorted(TASKS)}")
            task_name, reference = task, TASKS[task]
        elif isinstance(task, Reference):
            task_name, reference = type(task).__name__, task
        else:
            raise ValueError(f"task must be a task name {sorted(TASKS)} or a Reference, got {task!r}")
        if preset not in ("default", "paper"):
            raise ValueError(f"preset must be 'default' or 'paper', got {preset!r}")
        base_cyl, base_fric = paper_preset() if preset == "paper" else (CylinderParams(), LuGreParams())
        cyl = base_cyl if cylinder is None else _coerce(CylinderParams, cylinder, "cylinder")
        if steps_per_rev is not None:
            cyl = cyl.replace(steps_per_rev=steps_per_rev)
        fric = (
            base_fric
            if friction is None
            else (
                base_fric.replace(**dict(friction))
                if isinstance(friction, Mapping)
                else _coerce(LuGreParams, friction, "friction")
            )
        )
        if integrator not in METHODS:
            raise ValueError(f"unknown integrator {integrator!r}; allowed: {sorted(METHODS)}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= 100000:
            raise ValueError(f"substeps must be an integer in [1, 100000], got {substeps!r}")
        if not (isinstance(dt, (int, float)) and 0 < dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {dt!r}")
        if not (isinstance(duration, (int, float)) and duration >= dt):
            raise ValueError(f"duration must be >= dt = {dt} s, got {duration!r}")
        noise = dict(sensor_noise or {})
        for k, std in noise.items():
            if k not in ("x", "v", "p"):
                raise ValueError(f"unknown sensor_noise channel {k!r}; allowed: ['p', 'v', 'x']")
            if not (isinstance(std, (int, float)) and np.isfinite(std) and std >= 0):
                raise ValueError(f"sensor_noise[{k!r}] must be a finite standard deviation >= 0, got {std!r}")
        return cls(
            task_name=task_name,
            reference=reference,
            cylinder=cyl,
            friction=fric,
            drift=make_drift(drift),
            noise=(float(noise.get("x", 0.0)), float(noise.get("v", 0.0)), float(noise.get("p", 0.0))),
            integrator=integrator,
            substeps=int(substeps),
            dt=float(dt),
            duration=float(duration),
            random_init=bool(random_init),
        )

    @property
    def n_table(self) -> int:
        """Rows of the reference and drift tables drawn at a reset: ``duration / dt + 1``."""
        return round(self.duration / self.dt) + 1

    @property
    def has_noise(self) -> bool:
        """Whether observations carry sensor noise (and draw from the generator)."""
        return any(s != 0.0 for s in self.noise)


# ----------------------------------------------------------------------------------------------
# compiled step
# ----------------------------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _begin_row(i, state, prm, ref, drift, kk, buf, cfg):
    """Friction row, controller output and load of period ``k`` of row ``i`` (before integration)."""
    k = kk[i]
    if cfg[C_DRIFT] != 0.0:
        di = i if drift.shape[0] > 1 else 0
        kd = min(k, drift.shape[1] - 1)
        for j in range(_NFRIC):
            prm[i, I_FC + j] = drift[di, kd, j]
    buf[B_U, i] = ACTION_SCALE * buf[B_ACTION, i]
    buf[B_LOAD, i] = ref[i if ref.shape[0] > 1 else 0, k, 3]


@nb.njit(cache=True, inline="always")
def _end_row(i, state, kk, buf, cfg):
    """``k += 1`` and the termination code of row ``i`` after integration."""
    kk[i] += 1
    x, v, p, z = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    reason = 0
    if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(p) and math.isfinite(z)):
        reason = _R_NON_FINITE
    elif abs(x) > cfg[C_XLIM]:
        reason = _R_POSITION
    elif abs(p) > cfg[C_PS]:
        reason = _R_PRESSURE
    buf[B_REASON, i] = reason


@nb.njit(cache=True, inline="always")
def _observe_row(i, state, prm, ref, kk, buf, obs, last_obs, cfg):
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
        mx, mv, mp = x, v, p
        if cfg[C_NOISE] != 0.0:
            mx = x + cfg[C_STD] * buf[B_NOISE, i]
            mv = v + cfg[C_STD + 1] * buf[B_NOISE + 1, i]
            mp = p + cfg[C_STD + 2] * buf[B_NOISE + 2, i]
        obs[i, 0] = (r0 - mx) / _S0
        obs[i, 1] = r0 / _S1
        obs[i, 2] = r1 / _S2
        obs[i, 3] = r2 / _S3
        obs[i, 4] = mx / _S4
        obs[i, 5] = mv / _S5
        obs[i, 6] = mp / _S6
        obs[i, 7] = r3 / _S7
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
    for j in range(_NFRIC):
        buf[B_FRIC + j, i] = prm[i, I_FC + j]


@nb.njit(cache=True, nogil=True)
def _step_rows(actions, active, state, prm, ref, drift, kk, buf, obs, last_obs, cfg, observe, r0, r1):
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
            _begin_row(i, state, prm, ref, drift, kk, buf, cfg)
            rows[nr] = i
            nr += 1
        if nr == LANES or (i == r1 and nr > 0):
            integrate_rows(
                state, buf[B_U], buf[B_LOAD], prm, rows, nr, cfg[C_DT], int(cfg[C_NSUB]), int(cfg[C_METHOD]), buf[B_FF]
            )
            for j in range(nr):
                _end_row(rows[j], state, kk, buf, cfg)
                if observe:
                    _observe_row(rows[j], state, prm, ref, kk, buf, obs, last_obs, cfg)
            nr = 0


@nb.njit(cache=True)
def _step_one(a0, state, prm, ref, drift, kk, buf, obs, last_obs, cfg, observe):
    """Step a batch of one with clipped action ``a0``; return the termination code."""
    buf[B_ACTION, 0] = a0
    _begin_row(0, state, prm, ref, drift, kk, buf, cfg)
    # integrate_rows of one row is _integrate_one
    buf[B_FF, 0] = _integrate_one(
        state[0], buf[B_U, 0], buf[B_LOAD, 0], prm[0], cfg[C_DT], int(cfg[C_NSUB]), int(cfg[C_METHOD])
    )
    _end_row(0, state, kk, buf, cfg)
    if observe:
        _observe_row(0, state, prm, ref, kk, buf, obs, last_obs, cfg)
    return int(buf[B_REASON, 0])


@nb.njit(cache=True)
def _observe_rows(mask, state, prm, ref, kk, buf, obs, last_obs, cfg):
    """Observation, reward and info values of the rows where ``mask`` is true."""
    for i in range(state.shape[0]):
        if mask[i]:
            _observe_row(i, state, prm, ref, kk, buf, obs, last_obs, cfg)


def _refresh_cache(dispatchers: Sequence[Any], dependencies: Sequence[str]) -> None:
    """Drop the on-disk numba caches of ``dispatchers`` when a source file they depend on changed.

    ``cache=True`` checks only the file that defines a function; these kernels compile the plant's
    integrator (:mod:`dhc_env.plant`) into themselves, so an edit of ``plant.py`` alone would
    otherwise leave them running the old integrator. A digest of ``dependencies`` is kept next to
    each cache index; on a mismatch the index is flushed and the kernel recompiles once.
    """
    try:
        digest = hashlib.sha1(b"".join(Path(f).read_bytes() for f in dependencies)).hexdigest()
    except OSError:
        return
    for fn in dispatchers:
        cache = getattr(fn, "_cache", None)
        path = getattr(cache, "cache_path", None)
        if cache is None or path is None:
            continue
        stamp = Path(path) / f"{fn.py_func.__module__}.{fn.py_func.__qualname__}.deps"
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        try:
            cache.flush()
            stamp.write_text(digest)
        except OSError:
            pass


_refresh_cache((_step_rows, _step_one, _observe_rows), [_plant.__file__])


def _entry_point(dispatcher: Any, args: tuple) -> Any:
    """The compiled function of ``dispatcher`` for the types of ``args``, called without numba's dispatch.

    Numba's dispatcher resolves the argument types at every call (~0.3 us for the batch of one's
    eleven arguments, a tenth of a single-env step). A batch keeps its arrays' types for life, so
    it resolves them once here; if anything about that fails, the dispatcher itself is returned.
    """
    try:
        sig = tuple(nb.typeof(a) for a in args)
        dispatcher.compile(sig)
        return dispatcher.overloads[sig].entry_point
    except Exception:  # whatever changes in numba internals: fall back to the dispatcher
        return dispatcher


# ----------------------------------------------------------------------------------------------
# the batch
# ----------------------------------------------------------------------------------------------
class Batch:
    """``N`` episodes of one :class:`EnvConfig`, advanced together.

    Arrays (row ``i`` is episode ``i``): ``state (N, 4)``, ``prm (N, NPARAM)`` (the friction
    columns hold the parameters of the current period), ``k (N,)`` steps since the reset,
    ``obs (N, 8)`` float32, ``buf (NBUF, N)`` the info buffer (module docstring). Reference and
    drift tables are ``(M, T, C)``: one table per row when they are random (``M = N``), else one
    shared table (``M = 1``), drawn once.

    :param config: the configuration.
    :param n: number of rows.
    :param threads: threads of a large batch's step; default :func:`~dhc_env.plant.num_threads`.
    """

    def __init__(self, config: EnvConfig, n: int = 1, threads: int | None = None) -> None:
        self.config = config
        self.n = int(n)
        self.threads = threads
        c = config
        self.n_table = c.n_table
        self._t = np.arange(self.n_table) * c.dt
        self.state = np.zeros((n, 4))
        self.prm = pack_params(c.cylinder, c.friction, n)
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
        self._noise = np.array(c.noise)
        self.ref_random = bool(c.reference.randomized)
        self.drift_random = self.has_drift and c.drift.randomized
        # tables (a fixed reference or drift does not draw: one shared table, computed here)
        if self.ref_random:
            self.ref = np.zeros((n, self.n_table, 4))
        else:
            self.ref = np.ascontiguousarray(c.reference.table(self._t, None)).reshape(1, self.n_table, 4)
        if not self.has_drift:
            self.drift = np.zeros((1, 1, len(FRICTION_FIELDS)))
        elif self.drift_random:
            self.drift = np.zeros((n, self.n_table, len(FRICTION_FIELDS)))
        else:
            self.drift = c.drift.table(c.friction, self._t, None).reshape(1, self.n_table, len(FRICTION_FIELDS))
        self._k0 = 0  # k of row 0, mirrored in Python for the batch of one
        self._bind()

    def _bind(self) -> None:
        """Prebuilt kernel arguments and row-0 views (rebuilt when a table is replaced or unpickled)."""
        self._args = (self.state, self.prm, self.ref, self.drift, self.k, self.buf, self.obs, self.last_obs, self.cfg)
        self._buf0 = self.buf[:, 0]
        self._obs0 = self.obs[0]
        self._step_one = _entry_point(_step_one, (0.0, *self._args, True)) if self.n == 1 else _step_one

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        for key in ("_args", "_buf0", "_obs0", "_step_one"):  # views (they would unpickle as copies), a closure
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

        Fills the rows' tables, state, observation and info values (``u = 0``, ``F_f`` at the
        initial state, termination code 0).

        :param rows: row indices.
        :param rngs: each row's generator (the env's ``np_random``).
        :param options: reset options; ``options["state"]`` sets the initial state ``(x, v, p, z)``.
        :raises ValueError: for a malformed ``options["state"]``.
        """
        c = self.config
        s0 = None
        if options and "state" in options:
            s0 = np.asarray(options["state"], dtype=np.float64)
            if s0.shape != (4,) or not np.all(np.isfinite(s0)):
                raise ValueError(f"options['state'] must be 4 finite numbers (x, v, p, z), got {options['state']!r}")
        rows = [int(i) for i in rows]
        for i, rng in zip(rows, rngs, strict=True):
            # fixed draw order: reference, drift, initial state (same seed, same episode)
            if self.ref_random:
                self.ref[i, : self.n_table] = c.reference.table(self._t, rng)
                if self.n_rows > self.n_table:
                    self.ref[i, self.n_table :] = self._hold_rows(self.ref[i, self.n_table - 1])
            if self.drift_random:
                self.drift[i] = c.drift.table(c.friction, self._t, rng)
            if self.has_drift:
                self.prm[i, I_FC : I_FC + len(FRICTION_FIELDS)] = self.drift[i if self.drift_random else 0, 0]
            self.state[i] = 0.0
            if c.random_init:
                self.state[i, 0] = rng.uniform(-5e-6, 5e-6)
            if s0 is not None:
                self.state[i] = s0
            if self.has_noise:
                self.buf[B_NOISE : B_NOISE + 3, i] = rng.standard_normal(3)
        idx = np.array(rows, dtype=np.int64)
        self.k[idx] = 0
        if 0 in rows:
            self._k0 = 0
        self.buf[B_ACTION, idx] = 0.0
        self.buf[B_U, idx] = 0.0
        self.buf[B_REASON, idx] = 0.0
        self.buf[B_LOAD, idx] = self.ref[idx if self.ref_random else 0, 0, 3]
        for i in rows:  # row by row, as a batch of one computes it
            self.buf[B_FF, i] = friction_force(self.state[i : i + 1], self.prm[i : i + 1])[0]
        mask = np.zeros(self.n, dtype=np.bool_)
        mask[idx] = True
        _observe_rows(mask, self.state, self.prm, self.ref, self.k, self.buf, self.obs, self.last_obs, self.cfg)

    # ----- step ---------------------------------------------------------------------------------
    def step_one(self, a0: float, rng: np.random.Generator | None) -> tuple[np.ndarray, float, int, dict[str, Any]]:
        """Step a batch of one with the clipped action ``a0``.

        :param a0: action in [-1, 1].
        :param rng: the env's generator (used for sensor noise only).
        :return: ``(observation, reward, termination code, info)``.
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
            _observe_rows(
                np.ones(1, dtype=np.bool_),
                self.state,
                self.prm,
                self.ref,
                self.k,
                self.buf,
                self.obs,
                self.last_obs,
                self.cfg,
            )
        v = self._buf0.tolist()
        return self._obs0.copy(), v[B_REWARD], reason, _info_dict(v)

    def step(self, actions: np.ndarray, active: np.ndarray, rngs: Sequence[np.random.Generator | None]) -> None:
        """Step the rows where ``active`` is true with clipped actions ``actions`` (float64, (N,)).

        The caller makes sure the tables reach far enough (:meth:`ensure_rows`).

        :param actions: clipped actions, one per row (inactive rows' are ignored).
        :param active: bool mask of the rows to step.
        :param rngs: each row's generator (used for sensor noise only).
        """
        run_chunks(_step_rows, self.n, (actions, active, *self._args, not self.has_noise), self.threads)
        if not self.has_noise:
            return
        for i in np.flatnonzero(active):
            if self.buf[B_REASON, i] != _R_NON_FINITE:
                self.buf[B_NOISE : B_NOISE + 3, i] = rngs[i].standard_normal(3)  # type: ignore[union-attr]
        _observe_rows(active, self.state, self.prm, self.ref, self.k, self.buf, self.obs, self.last_obs, self.cfg)

    # ----- results ------------------------------------------------------------------------------
    def info(self, i: int = 0) -> dict[str, Any]:
        """The info dict of row ``i`` (SI truth; ``termination_reason`` when it terminated)."""
        return _info_dict(self.buf[:, i].tolist())

    def infos(self, rows: Sequence[int] | np.ndarray | slice) -> list[dict[str, Any]]:
        """The info dicts of ``rows``."""
        cols = self.buf[:, rows].T.tolist()
        return [_info_dict(v) for v in cols]


def _info_dict(v: list[float]) -> dict[str, Any]:
    """The info dict from one column of the info buffer (as a list)."""
    info = {
        "t": v[0],
        "x": v[1],
        "v": v[2],
        "p": v[3],
        "z": v[4],
        "F_f": v[5],
        "u": v[6],
        "x_ref": v[7],
        "v_ref": v[8],
        "F_L": v[9],
        "friction": {"Fc": v[10], "Fs": v[11], "vs": v[12], "sigma0": v[13], "sigma1": v[14], "sigma2": v[15]},
    }
    if v[B_REASON]:
        info["termination_reason"] = TERMINATION_REASONS[int(v[B_REASON])]
    return info


assert FRICTION_FIELDS == ("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2")  # the literal dict of _info_dict
