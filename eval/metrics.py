r"""Tracking, friction and effort metrics of dhc-bench episodes (numpy only, no Gymnasium import).

An episode is turned into a :class:`Trajectory` (equal-length float arrays of the SI truth the env
puts in ``info``) with :meth:`Trajectory.from_infos`; the functions below compute one number each,
in SI units (metres, seconds, ...), never micrometres. :func:`task_metrics` returns the set that
belongs to a task under stable key names, whose units are listed in :data:`METRIC_UNITS`.

Conventions
-----------
* The tracking error is :math:`e_k = x_{ref,k} - x_k` [m] (the env's observation ``error``).
* A *window* ``(a, b)`` holds the samples with :math:`a \le t_k \le b` (both ends included, with a
  tolerance of :data:`TIME_TOL` s so that ``t = 200 * 1e-3`` counts as 0.2); ``t_from`` keeps
  :math:`t_k \ge t_{from}`.
* Time integrals are trapezoid sums over the sample times, i.e. the integral from the first to
  the last sample of the window of the piecewise-linear interpolant.
* Build the trajectory from the reset info followed by every step info (``[info0, info1, ...]``,
  t = 0, dt, ..., T): the DESIGN §5 figures were computed that way (the t = 0 sample carries the
  full initial error of the step task and moves the whole-episode RMS by ~1 %).
* A metric whose window holds no sample raises ``ValueError``; :func:`task_metrics` reports it as
  ``nan`` instead (an episode that terminated early), and always reports ``terminated``.

Metric table
------------
The keys of :func:`task_metrics`, per task (``x`` = included; ``*`` = the task's primary metric,
:func:`primary_metric`):

==========================  =======  ====  ====  ========  ========  ================================
key                         unit     step  ramp  triangle  tracking  definition
==========================  =======  ====  ====  ========  ========  ================================
``iae``                     m*s      x     x     x         x *       :func:`iae` over the episode
``rms_error``               m        x     x     x         x         :func:`rms_error`, t >= 0.2 s
``rms_error_full``          m        x     x     x         x         :func:`rms_error`, t >= 0
``max_error``               m        x     x *   x         x         :func:`max_error`, t >= 0.2 s
``mean_error_pre_load``     m        x                               :func:`step_mean_error` [0.3, 0.5]
``mean_error_post_load``    m        x                               :func:`step_mean_error` [1.5, 2]
``p2p_pre_load``            m        x                               :func:`limit_cycle_p2p` [0.3, 0.5]
``p2p_post_load``           m        x *                             :func:`limit_cycle_p2p` [1.5, 2]
``v_min``, ``v_max``        m/s            x                         :func:`ramp_velocity_range`
``v_ripple``                m/s            x                         :func:`ramp_velocity_ripple`
``stuck_fraction``          1              x     x                   :func:`stuck_fraction`
``reversal_peak_error``     m                    x *                 :func:`reversal_peak_error`
``reversal_rms_error``      m                    x                   :func:`reversal_rms_error`
``control_tv``              u        x     x     x         x         :func:`control_total_variation`
``stepper_pulses``          1        x     x     x         x         :func:`stepper_pulses` (nan if
                                                                     the stepper is continuous)
``t_end``                   s        x     x     x         x         time of the last sample
``terminated``              1        x     x     x         x         1.0 if the episode terminated
==========================  =======  ====  ====  ========  ========  ================================

``u`` is the controller output (the paper's u; the stepper angle is ``k4 u`` rad). The DESIGN
table (§5) reports "RMS / max error after 0.2 s" (step, ramp) and "RMS / peak error within 0.2 s
after a reversal" (triangle); recomputed on PID-A/PID-B episodes (reset info included), its RMS
figures are ``rms_error_full`` (the RMS over the whole episode, start transient included: an
RMS above the max error is only possible that way), its max figures ``max_error`` and
``reversal_peak_error``; mean errors, peak-to-peak and velocity ranges match the keys above.

Metrics of a terminated episode are computed on the samples that exist and are not comparable
with complete episodes (a shorter episode has a smaller IAE): rank by ``terminated`` first.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

__all__ = [
    "ARRAY_FIELDS",
    "DEFAULT_K4",
    "METRIC_DESCRIPTIONS",
    "METRIC_UNITS",
    "PRIMARY_METRICS",
    "REVERSAL_WINDOW",
    "SETTLE_TIME",
    "STEP_POST_LOAD_WINDOW",
    "STEP_PRE_LOAD_WINDOW",
    "STUCK_THRESHOLD",
    "TASK_METRIC_KEYS",
    "TIME_TOL",
    "Trajectory",
    "control_total_variation",
    "detect_reversals",
    "iae",
    "limit_cycle_p2p",
    "max_error",
    "primary_metric",
    "ramp_velocity_range",
    "ramp_velocity_ripple",
    "reversal_peak_error",
    "reversal_rms_error",
    "rms_error",
    "step_mean_error",
    "stepper_pulses",
    "stuck_fraction",
    "task_metrics",
]

#: Start-up time excluded from the "after settling" metrics [s].
SETTLE_TIME: float = 0.2
#: Step task: window before the 100 N load step at 0.5 s [s].
STEP_PRE_LOAD_WINDOW: tuple[float, float] = (0.3, 0.5)
#: Step task: window after the load step, at the end of the 2-s episode [s].
STEP_POST_LOAD_WINDOW: tuple[float, float] = (1.5, 2.0)
#: Length of the window after each reference velocity reversal [s].
REVERSAL_WINDOW: float = 0.2
#: The piston counts as stuck when ``|v| < STUCK_THRESHOLD * |v_ref|`` [-] (10 % of the reference speed).
STUCK_THRESHOLD: float = 0.1
#: Stepper gear ``theta_v = k4 u`` [rad/u] (paper default).
DEFAULT_K4: float = 18000.0
#: Tolerance on window edges [s].
TIME_TOL: float = 1e-9

#: The per-sample arrays of a :class:`Trajectory`, in the order of the env's ``info`` keys.
ARRAY_FIELDS: tuple[str, ...] = ("t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L")

#: Unit of every key :func:`task_metrics` can return (SI; ``u`` is the controller output, ``1`` a pure number).
METRIC_UNITS: dict[str, str] = {
    "iae": "m*s",
    "rms_error": "m",
    "rms_error_full": "m",
    "max_error": "m",
    "mean_error_pre_load": "m",
    "mean_error_post_load": "m",
    "p2p_pre_load": "m",
    "p2p_post_load": "m",
    "v_min": "m/s",
    "v_max": "m/s",
    "v_ripple": "m/s",
    "stuck_fraction": "1",
    "reversal_peak_error": "m",
    "reversal_rms_error": "m",
    "control_tv": "u",
    "stepper_pulses": "1",
    "t_end": "s",
    "terminated": "1",
}

#: One-line definition of every key of :data:`METRIC_UNITS`.
METRIC_DESCRIPTIONS: dict[str, str] = {
    "iae": "integral of |x_ref - x| dt over the whole episode",
    "rms_error": "RMS of x_ref - x for t >= 0.2 s",
    "rms_error_full": "RMS of x_ref - x over the whole episode (the DESIGN table's 'RMS')",
    "max_error": "max |x_ref - x| for t >= 0.2 s",
    "mean_error_pre_load": "signed mean of x_ref - x over [0.3, 0.5] s (before the load step)",
    "mean_error_post_load": "signed mean of x_ref - x over [1.5, 2.0] s (after the load step)",
    "p2p_pre_load": "peak-to-peak of x over [0.3, 0.5] s (limit cycle before the load step)",
    "p2p_post_load": "peak-to-peak of x over [1.5, 2.0] s (limit cycle after the load step)",
    "v_min": "min of v for t >= 0.2 s",
    "v_max": "max of v for t >= 0.2 s",
    "v_ripple": "standard deviation (ddof 0) of v for t >= 0.2 s",
    "stuck_fraction": "fraction of samples with t >= 0.2 s and v_ref != 0 where |v| < 0.1 |v_ref|",
    "reversal_peak_error": "max |x_ref - x| within 0.2 s after any reversal of v_ref",
    "reversal_rms_error": "RMS of x_ref - x over the samples within 0.2 s after a reversal of v_ref",
    "control_tv": "total variation sum |u_k - u_(k-1)| of the controller output, from u = 0",
    "stepper_pulses": "stepper pulses sum |n_k - n_(k-1)|, n = round(k4 u / (2 pi / steps_per_rev))",
    "t_end": "time of the last sample",
    "terminated": "1.0 if the episode ended on leaving the safe range, else 0.0",
}

_COMMON_KEYS: tuple[str, ...] = ("iae", "rms_error", "rms_error_full", "max_error")
_TAIL_KEYS: tuple[str, ...] = ("control_tv", "stepper_pulses", "t_end", "terminated")

#: The keys :func:`task_metrics` returns for each task, in order.
TASK_METRIC_KEYS: dict[str, tuple[str, ...]] = {
    "step": (
        *_COMMON_KEYS,
        "mean_error_pre_load",
        "mean_error_post_load",
        "p2p_pre_load",
        "p2p_post_load",
        *_TAIL_KEYS,
    ),
    "ramp": (*_COMMON_KEYS, "v_min", "v_max", "v_ripple", "stuck_fraction", *_TAIL_KEYS),
    "triangle": (*_COMMON_KEYS, "reversal_peak_error", "reversal_rms_error", "stuck_fraction", *_TAIL_KEYS),
    "tracking": (*_COMMON_KEYS, *_TAIL_KEYS),
}

#: The metric a task is ranked by (lower is better), e.g. for the normalized score.
PRIMARY_METRICS: dict[str, str] = {
    "step": "p2p_post_load",
    "ramp": "max_error",
    "triangle": "reversal_peak_error",
    "tracking": "iae",
}


# ----- the trajectory --------------------------------------------------------------------------
def _as_1d(name: str, value: Any) -> np.ndarray:
    a = np.array(value, dtype=np.float64, copy=True)
    if a.ndim != 1:
        raise ValueError(f"Trajectory.{name} must be 1-D, got shape {a.shape}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode as equal-length float64 arrays of the env's SI truth.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], strictly increasing.
    x, v, p, z : numpy.ndarray
        Piston position [m], velocity [m/s], control-chamber pressure [Pa], LuGre bristle
        deflection [m].
    F_f : numpy.ndarray
        Friction force [N].
    u : numpy.ndarray
        Controller output applied (the paper's u; stepper angle ``k4 u`` [rad]).
    x_ref, v_ref : numpy.ndarray
        Reference position [m] and velocity [m/s].
    F_L : numpy.ndarray
        Load force [N].
    dt : float
        Control period [s] (metadata; integrals use ``t``); default 1e-3.
    steps_per_rev : int or None
        Stepper resolution if the motor is quantized, else ``None`` (continuous).
    k4 : float
        Stepper gear ``theta_v = k4 u`` [rad/u]; default 18000.
    terminated : bool
        Whether the episode ended by termination (safe range left), not by the time limit.
    termination_reason : str
        The env's ``info["termination_reason"]`` (``""`` if not terminated).

    Notes
    -----
    The arrays are copied and made read-only, so a trajectory cannot change after it is built.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    z: np.ndarray
    F_f: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray
    v_ref: np.ndarray
    F_L: np.ndarray
    dt: float = 1e-3
    steps_per_rev: int | None = None
    k4: float = DEFAULT_K4
    terminated: bool = False
    termination_reason: str = field(default="")

    def __post_init__(self) -> None:
        n = None
        for name in ARRAY_FIELDS:
            a = _as_1d(name, getattr(self, name))
            if n is None:
                n = len(a)
            elif len(a) != n:
                raise ValueError(f"Trajectory arrays must have equal lengths: t has {n}, {name} has {len(a)}")
            object.__setattr__(self, name, a)
        if not n:
            raise ValueError("Trajectory needs at least one sample")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) <= 0):
            raise ValueError("Trajectory.t must be finite and strictly increasing")
        if not (isinstance(self.dt, (int, float, np.floating)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite period > 0 s, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        if self.steps_per_rev is not None:
            if (
                isinstance(self.steps_per_rev, bool)
                or not isinstance(self.steps_per_rev, (int, np.integer))
                or (self.steps_per_rev < 1)
            ):
                raise ValueError(f"steps_per_rev must be None or an integer >= 1, got {self.steps_per_rev!r}")
            object.__setattr__(self, "steps_per_rev", int(self.steps_per_rev))
        if not (math.isfinite(self.k4) and self.k4 > 0):
            raise ValueError(f"k4 must be finite and > 0, got {self.k4!r}")
        object.__setattr__(self, "k4", float(self.k4))
        object.__setattr__(self, "terminated", bool(self.terminated))
        object.__setattr__(self, "termination_reason", str(self.termination_reason or ""))

    # ----- constructors ---------------------------------------------------------------------
    @classmethod
    def from_infos(
        cls,
        infos: Sequence[Mapping[str, Any]],
        dt: float = 1e-3,
        steps_per_rev: int | None = None,
        *,
        k4: float = DEFAULT_K4,
        terminated: bool | None = None,
        termination_reason: str | None = None,
    ) -> Trajectory:
        """Build a trajectory from the env's ``info`` dicts, one per sample.

        Parameters
        ----------
        infos : sequence of mapping
            The ``info`` of ``env.step`` (optionally preceded by that of ``env.reset``), each with
            the keys of :data:`ARRAY_FIELDS`; other keys (``friction``, ...) are ignored. Pass the
            reset info first to match the DESIGN figures (see the module docstring).
        dt : float
            Control period [s]; default 1e-3.
        steps_per_rev : int or None
            Stepper resolution used by the env, if quantized.
        k4 : float
            Stepper gear [rad/u]; default 18000.
        terminated, termination_reason : bool or None, str or None
            Override what is read from the infos; by default the episode counts as terminated when
            an info carries ``termination_reason`` (the env adds it on termination only).

        Returns
        -------
        Trajectory
        """
        if len(infos) == 0:
            raise ValueError("from_infos needs at least one info dict")
        cols: dict[str, Any] = {}
        for name in ARRAY_FIELDS:
            try:
                cols[name] = [float(info[name]) for info in infos]
            except KeyError as exc:
                raise ValueError(f"info dict without key {exc.args[0]!r}; needed: {list(ARRAY_FIELDS)}") from None
        reasons = [str(info["termination_reason"]) for info in infos if info.get("termination_reason")]
        if terminated is None:
            terminated = bool(reasons)
        if termination_reason is None:
            termination_reason = reasons[-1] if reasons else ""
        return cls(
            **cols,
            dt=dt,
            steps_per_rev=steps_per_rev,
            k4=k4,
            terminated=terminated,
            termination_reason=termination_reason,
        )

    @classmethod
    def from_arrays(cls, t: Any, x: Any, x_ref: Any, **kwargs: Any) -> Trajectory:
        """Build a trajectory from arrays; missing signals (v, p, z, F_f, u, v_ref, F_L) are zeros.

        Parameters
        ----------
        t, x, x_ref : array_like
            Times [s], position [m], reference position [m].
        **kwargs
            Other arrays of :data:`ARRAY_FIELDS` and the scalar fields (``dt``, ``steps_per_rev``,
            ``k4``, ``terminated``, ``termination_reason``).

        Returns
        -------
        Trajectory
        """
        known = {f.name for f in fields(cls)}
        unknown = set(kwargs) - known
        if unknown:
            raise TypeError(f"unknown Trajectory fields {sorted(unknown)}")
        n = len(np.asarray(t))
        cols = {name: kwargs.pop(name, np.zeros(n)) for name in ARRAY_FIELDS if name not in ("t", "x", "x_ref")}
        return cls(t=t, x=x, x_ref=x_ref, **cols, **kwargs)

    # ----- helpers --------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.t)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``x_ref - x`` [m]."""
        return self.x_ref - self.x

    def mask(self, t_from: float = -math.inf, t_to: float = math.inf) -> np.ndarray:
        """Boolean mask of the samples with ``t_from <= t <= t_to`` (within :data:`TIME_TOL`) [-]."""
        return (self.t >= t_from - TIME_TOL) & (self.t <= t_to + TIME_TOL)


def _window(traj: Trajectory, t_from: float, t_to: float = math.inf, what: str = "metric") -> np.ndarray:
    m = traj.mask(t_from, t_to)
    if not m.any():
        raise ValueError(f"{what}: no sample in [{t_from}, {t_to}] s (trajectory spans [{traj.t[0]}, {traj.t[-1]}] s)")
    return m


def _check_window(window: tuple[float, float]) -> tuple[float, float]:
    a, b = (float(w) for w in window)
    if not b >= a:
        raise ValueError(f"window must be (start, end) with end >= start [s], got {window!r}")
    return a, b


# ----- tracking error --------------------------------------------------------------------------
def rms_error(traj: Trajectory, t_from: float = SETTLE_TIME) -> float:
    r"""Root-mean-square tracking error after ``t_from``.

    .. math:: e_{RMS} = \sqrt{\frac{1}{N} \sum_{t_k \ge t_{from}} (x_{ref,k} - x_k)^2} \quad [m]

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2 (after the start transient). Use 0 for the RMS over
        the whole episode (the DESIGN table's "RMS").

    Returns
    -------
    float
        RMS error [m].
    """
    m = _window(traj, t_from, what="rms_error")
    return float(np.sqrt(np.mean(traj.error[m] ** 2)))


def iae(traj: Trajectory, t_from: float = 0.0) -> float:
    r"""Integral of the absolute tracking error after ``t_from``.

    .. math:: IAE = \int_{t_{from}}^{T} |x_{ref} - x| \, dt
              \approx \sum_{k} \frac{t_{k+1} - t_k}{2} (|e_k| + |e_{k+1}|) \quad [m \cdot s]

    (trapezoid rule over the samples with :math:`t_k \ge t_{from}`; a single sample gives 0). On
    a uniform grid this differs from the reward-style sum :math:`\Delta t \sum_k |e_k|` only by
    half the end samples.

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.

    Returns
    -------
    float
        IAE [m·s].
    """
    m = _window(traj, t_from, what="iae")
    ae = np.abs(traj.error[m])
    tt = traj.t[m]
    return float(np.sum(0.5 * np.diff(tt) * (ae[1:] + ae[:-1])))


def max_error(traj: Trajectory, t_from: float = SETTLE_TIME) -> float:
    r"""Largest absolute tracking error after ``t_from``.

    .. math:: e_{max} = \max_{t_k \ge t_{from}} |x_{ref,k} - x_k| \quad [m]

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2.

    Returns
    -------
    float
        Max error [m].
    """
    m = _window(traj, t_from, what="max_error")
    return float(np.max(np.abs(traj.error[m])))


# ----- step task -------------------------------------------------------------------------------
def step_mean_error(traj: Trajectory, window: tuple[float, float] = STEP_POST_LOAD_WINDOW) -> float:
    r"""Signed mean tracking error (static offset) over a window.

    .. math:: \bar e = \frac{1}{N} \sum_{a \le t_k \le b} (x_{ref,k} - x_k) \quad [m]

    Positive when the piston stays short of the reference. The step task's standard windows are
    :data:`STEP_PRE_LOAD_WINDOW` (0.3, 0.5) s, before the 100 N load step at 0.5 s, and
    :data:`STEP_POST_LOAD_WINDOW` (1.5, 2.0) s, after it.

    Parameters
    ----------
    traj : Trajectory
    window : tuple of float
        ``(a, b)`` [s], both ends included; default (1.5, 2.0).

    Returns
    -------
    float
        Mean error [m].
    """
    a, b = _check_window(window)
    m = _window(traj, a, b, what="step_mean_error")
    return float(np.mean(traj.error[m]))


def limit_cycle_p2p(traj: Trajectory, window: tuple[float, float] = STEP_POST_LOAD_WINDOW) -> float:
    r"""Peak-to-peak piston position over a window (amplitude of a stick-slip limit cycle).

    .. math:: x_{p2p} = \max_{a \le t_k \le b} x_k - \min_{a \le t_k \le b} x_k \quad [m]

    Meant for a constant reference (the step task); standard windows as in
    :func:`step_mean_error`.

    Parameters
    ----------
    traj : Trajectory
    window : tuple of float
        ``(a, b)`` [s], both ends included; default (1.5, 2.0).

    Returns
    -------
    float
        Peak-to-peak of x [m].
    """
    a, b = _check_window(window)
    m = _window(traj, a, b, what="limit_cycle_p2p")
    xs = traj.x[m]
    return float(np.max(xs) - np.min(xs))


# ----- ramp task -------------------------------------------------------------------------------
def ramp_velocity_range(traj: Trajectory, t_from: float = SETTLE_TIME) -> tuple[float, float]:
    r"""Smallest and largest piston velocity after ``t_from`` (creep / stick-slip indicator).

    .. math:: (v_{min}, v_{max}) = (\min_{t_k \ge t_{from}} v_k, \max_{t_k \ge t_{from}} v_k) \quad [m/s]

    A smooth ramp at 5e-5 m/s gives both close to 5e-5; stick-slip gives ``v_min`` near or below 0
    and ``v_max`` far above the reference speed.

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2.

    Returns
    -------
    tuple of float
        ``(v_min, v_max)`` [m/s].
    """
    m = _window(traj, t_from, what="ramp_velocity_range")
    vs = traj.v[m]
    return float(np.min(vs)), float(np.max(vs))


def ramp_velocity_ripple(traj: Trajectory, t_from: float = SETTLE_TIME) -> float:
    r"""Velocity ripple: population standard deviation of the piston velocity after ``t_from``.

    .. math:: \sigma_v = \sqrt{\frac{1}{N} \sum_{t_k \ge t_{from}} (v_k - \bar v)^2} \quad [m/s]

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2.

    Returns
    -------
    float
        Standard deviation of v (ddof 0) [m/s].
    """
    m = _window(traj, t_from, what="ramp_velocity_ripple")
    return float(np.std(traj.v[m]))


def stuck_fraction(traj: Trajectory, t_from: float = SETTLE_TIME, threshold: float = STUCK_THRESHOLD) -> float:
    r"""Fraction of the time the piston is stuck while the reference moves.

    A sample counts as *stuck* when the piston is slower than ``threshold`` times the reference
    speed; only samples with :math:`t_k \ge t_{from}` and a moving reference
    (:math:`v_{ref,k} \ne 0`) are counted:

    .. math::
        f_{stuck} = \frac{\#\{k : t_k \ge t_{from},\ v_{ref,k} \ne 0,\ |v_k| < c\,|v_{ref,k}|\}}
                         {\#\{k : t_k \ge t_{from},\ v_{ref,k} \ne 0\}} \quad [-]

    with :math:`c` = ``threshold`` (default 0.1: below 10 % of the reference speed).

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2.
    threshold : float
        Fraction of the reference speed below which the piston is stuck [-]; default 0.1.

    Returns
    -------
    float
        Stuck fraction in [0, 1] [-].
    """
    if not (math.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be finite and > 0, got {threshold!r}")
    m = _window(traj, t_from, what="stuck_fraction") & (traj.v_ref != 0)
    if not m.any():
        raise ValueError("stuck_fraction: the reference does not move (v_ref == 0) in the window")
    stuck = np.abs(traj.v[m]) < threshold * np.abs(traj.v_ref[m])
    return float(np.mean(stuck))


# ----- velocity reversals (triangle task) ------------------------------------------------------
def detect_reversals(t: Any, v_ref: Any, max_gap: float = 0.01, tol: float = 0.0) -> np.ndarray:
    r"""Detect the times at which the reference velocity changes sign [s].

    Samples with :math:`|v_{ref}| \le` ``tol`` count as zero and are skipped; a reversal is a
    sign change between two consecutive non-zero samples :math:`i < j` at most ``max_gap`` apart
    (a longer pause at zero speed is a hold, not a reversal). Its time is the linear interpolation
    of the zero crossing,

    .. math:: t_r = t_i + (t_j - t_i) \frac{v_{ref,i}}{v_{ref,i} - v_{ref,j}} \quad [s]

    which is exact for a triangle (symmetric slopes) and for a sampled sine to second order. For
    the env's triangle the reversals come out at 0.2 + 0.4 k s.

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing.
    v_ref : array_like
        Reference velocity [m/s].
    max_gap : float
        Longest zero-speed gap bridged by a reversal [s]; default 0.01.
    tol : float
        Speeds up to ``tol`` count as zero [m/s]; default 0.

    Returns
    -------
    numpy.ndarray
        Reversal times [s], increasing.
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v_ref, dtype=np.float64)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"t and v_ref must be 1-D of equal length, got {t.shape} and {v.shape}")
    nz = np.flatnonzero(np.abs(v) > tol)
    if len(nz) < 2:
        return np.zeros(0)
    i, j = nz[:-1], nz[1:]
    flip = (np.sign(v[i]) != np.sign(v[j])) & (t[j] - t[i] <= max_gap + TIME_TOL)
    i, j = i[flip], j[flip]
    return t[i] + (t[j] - t[i]) * v[i] / (v[i] - v[j])


def _reversal_mask(traj: Trajectory, reversal_times: Any | None, window: float, what: str) -> list[np.ndarray]:
    if not (math.isfinite(window) and window > 0):
        raise ValueError(f"window must be a finite length > 0 s, got {window!r}")
    times = (
        detect_reversals(traj.t, traj.v_ref)
        if reversal_times is None
        else np.atleast_1d(np.asarray(reversal_times, dtype=np.float64))
    )
    masks = [traj.mask(tr, tr + window) for tr in times]
    masks = [m for m in masks if m.any()]
    if not masks:
        raise ValueError(f"{what}: no sample within {window} s after a reversal (reversal times {times.tolist()})")
    return masks


def reversal_peak_error(traj: Trajectory, reversal_times: Any | None = None, window: float = REVERSAL_WINDOW) -> float:
    r"""Largest absolute tracking error within ``window`` after any velocity reversal.

    .. math:: e_{rev} = \max_r \max_{t_r \le t_k \le t_r + w} |x_{ref,k} - x_k| \quad [m]

    Parameters
    ----------
    traj : Trajectory
    reversal_times : array_like or None
        Reversal times :math:`t_r` [s]; by default detected from ``traj.v_ref`` with
        :func:`detect_reversals` (0.2 + 0.4 k s on the triangle task). Reversals with no sample in
        their window (past the end) are ignored.
    window : float
        Window length :math:`w` after each reversal [s]; default 0.2.

    Returns
    -------
    float
        Peak error after reversals [m].
    """
    masks = _reversal_mask(traj, reversal_times, window, "reversal_peak_error")
    err = np.abs(traj.error)
    return float(max(np.max(err[m]) for m in masks))


def reversal_rms_error(traj: Trajectory, reversal_times: Any | None = None, window: float = REVERSAL_WINDOW) -> float:
    r"""RMS tracking error over the samples within ``window`` after a velocity reversal.

    .. math:: e_{rev,RMS} = \sqrt{\frac{1}{|K|} \sum_{k \in K} (x_{ref,k} - x_k)^2}, \quad
              K = \{k : \exists r,\ t_r \le t_k \le t_r + w\} \quad [m]

    Each sample counts once even where windows overlap.

    Parameters
    ----------
    traj : Trajectory
    reversal_times : array_like or None
        Reversal times [s]; detected from ``traj.v_ref`` by default (see :func:`reversal_peak_error`).
    window : float
        Window length :math:`w` after each reversal [s]; default 0.2.

    Returns
    -------
    float
        RMS error after reversals [m].
    """
    masks = _reversal_mask(traj, reversal_times, window, "reversal_rms_error")
    m = np.logical_or.reduce(masks)
    return float(np.sqrt(np.mean(traj.error[m] ** 2)))


# ----- control effort --------------------------------------------------------------------------
def control_total_variation(traj: Trajectory, u_init: float = 0.0) -> float:
    r"""Total variation of the controller output.

    .. math:: TV(u) = |u_0 - u_{init}| + \sum_{k \ge 1} |u_k - u_{k-1}| \quad [u]

    with :math:`u_{init}` the output before the first sample (the env resets it to 0, so the
    result is the same whether or not the reset info, with u = 0, is part of the trajectory).

    Parameters
    ----------
    traj : Trajectory
    u_init : float
        Controller output before the first sample [u]; default 0.

    Returns
    -------
    float
        Total variation [u] (stepper angle travelled: ``k4 TV`` [rad]).
    """
    return float(np.sum(np.abs(np.diff(traj.u, prepend=u_init))))


def stepper_pulses(
    traj: Trajectory, steps_per_rev: int | None = None, k4: float | None = None, u_init: float = 0.0
) -> float:
    r"""Count the stepper pulses the controller output commands (quantized stepper).

    .. math::
        n_k = \left\lfloor \frac{k_4 u_k}{2\pi / N_{rev}} + \tfrac12 \right\rfloor, \qquad
        P = |n_0 - n_{init}| + \sum_{k \ge 1} |n_k - n_{k-1}| \quad [-]

    (the plant's quantization, rounding half up), with :math:`N_{rev}` = ``steps_per_rev`` and
    :math:`n_{init}` the step count of ``u_init``.

    Parameters
    ----------
    traj : Trajectory
    steps_per_rev : int or None
        Stepper resolution; default ``traj.steps_per_rev``. Required (one or the other).
    k4 : float or None
        Stepper gear [rad/u]; default ``traj.k4`` (18000).
    u_init : float
        Controller output before the first sample [u]; default 0.

    Returns
    -------
    float
        Pulse count [-] (an integer value).
    """
    spr = traj.steps_per_rev if steps_per_rev is None else steps_per_rev
    if spr is None:
        raise ValueError("stepper_pulses: the stepper is continuous (steps_per_rev is None)")
    if isinstance(spr, bool) or not isinstance(spr, (int, np.integer)) or spr < 1:
        raise ValueError(f"steps_per_rev must be an integer >= 1, got {spr!r}")
    gear = traj.k4 if k4 is None else float(k4)
    q = 2.0 * math.pi / spr
    n = np.floor(gear * np.concatenate(([u_init], traj.u)) / q + 0.5)
    return float(np.sum(np.abs(np.diff(n))))


# ----- per-task sets ---------------------------------------------------------------------------
def primary_metric(task: str) -> str:
    """Key of the metric a task is ranked by (lower is better).

    ``step``: ``p2p_post_load`` [m] (limit cycle after the load step); ``ramp``: ``max_error`` [m]
    after 0.2 s; ``triangle``: ``reversal_peak_error`` [m]; ``tracking``: ``iae`` [m·s]. IAE is
    reported for every task.

    Parameters
    ----------
    task : str
        ``"step"``, ``"ramp"``, ``"triangle"`` or ``"tracking"``.

    Returns
    -------
    str
        A key of :data:`METRIC_UNITS`.
    """
    try:
        return PRIMARY_METRICS[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}; allowed: {sorted(PRIMARY_METRICS)}") from None


def _nan_if_empty(fn: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return fn(*args, **kwargs)
    except ValueError:
        return math.nan


def task_metrics(task_name: str, traj: Trajectory) -> dict[str, float]:
    """Compute the metrics of a task, under the stable keys of :data:`TASK_METRIC_KEYS`.

    Units are those of :data:`METRIC_UNITS` (SI); the table in the module docstring defines each
    key. A metric whose window holds no sample (an episode that terminated early, a continuous
    stepper for ``stepper_pulses``) is ``nan``; ``terminated`` is 1.0 or 0.0.

    Parameters
    ----------
    task_name : str
        ``"step"``, ``"ramp"``, ``"triangle"`` or ``"tracking"``.
    traj : Trajectory
        The episode.

    Returns
    -------
    dict of str to float
        Metric values, keys in the order of ``TASK_METRIC_KEYS[task_name]``.
    """
    if task_name not in TASK_METRIC_KEYS:
        raise ValueError(f"unknown task {task_name!r}; allowed: {sorted(TASK_METRIC_KEYS)}")
    out: dict[str, float] = {}
    for key in TASK_METRIC_KEYS[task_name]:
        if key == "iae":
            val = _nan_if_empty(iae, traj, 0.0)
        elif key == "rms_error":
            val = _nan_if_empty(rms_error, traj, SETTLE_TIME)
        elif key == "rms_error_full":
            val = _nan_if_empty(rms_error, traj, 0.0)
        elif key == "max_error":
            val = _nan_if_empty(max_error, traj, SETTLE_TIME)
        elif key == "mean_error_pre_load":
            val = _nan_if_empty(step_mean_error, traj, STEP_PRE_LOAD_WINDOW)
        elif key == "mean_error_post_load":
            val = _nan_if_empty(step_mean_error, traj, STEP_POST_LOAD_WINDOW)
        elif key == "p2p_pre_load":
            val = _nan_if_empty(limit_cycle_p2p, traj, STEP_PRE_LOAD_WINDOW)
        elif key == "p2p_post_load":
            val = _nan_if_empty(limit_cycle_p2p, traj, STEP_POST_LOAD_WINDOW)
        elif key in ("v_min", "v_max"):
            rng = _nan_if_empty(ramp_velocity_range, traj, SETTLE_TIME)
            val = rng if isinstance(rng, float) else rng[0 if key == "v_min" else 1]
        elif key == "v_ripple":
            val = _nan_if_empty(ramp_velocity_ripple, traj, SETTLE_TIME)
        elif key == "stuck_fraction":
            val = _nan_if_empty(stuck_fraction, traj, SETTLE_TIME)
        elif key == "reversal_peak_error":
            val = _nan_if_empty(reversal_peak_error, traj)
        elif key == "reversal_rms_error":
            val = _nan_if_empty(reversal_rms_error, traj)
        elif key == "control_tv":
            val = control_total_variation(traj)
        elif key == "stepper_pulses":
            val = _nan_if_empty(stepper_pulses, traj)
        elif key == "t_end":
            val = float(traj.t[-1])
        elif key == "terminated":
            val = 1.0 if traj.terminated else 0.0
        else:  # pragma: no cover - TASK_METRIC_KEYS and this dispatch are kept in step by a test
            raise AssertionError(key)
        out[key] = float(val)
    return out
