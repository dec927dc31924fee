r"""Tracking, friction and effort metrics of dhc-bench episodes (numpy only, no Gymnasium import).

The functions below compute one number each from a :class:`~dhc_bench.eval.trajectory.Trajectory`,
in SI units (metres, seconds, ...), never micrometres. :data:`METRICS` is the registry of the
metrics a task reports: key, unit, definition, the function that computes it, the tasks that
report it and the tasks it ranks; :func:`task_metrics` returns a task's set under those keys. The
tables :data:`METRIC_UNITS`, :data:`METRIC_DESCRIPTIONS`, :data:`TASK_METRIC_KEYS` and
:data:`PRIMARY_METRICS` are views of it. The definitions and the reasons behind them:
``docs/scoring.md``.

Conventions
-----------
* The tracking error is :math:`e_k = x_{ref,k} - x_k` [m] (the env's observation ``error``).
* A *window* ``(a, b)`` holds the samples with :math:`a \le t_k \le b` (both ends included, with a
  tolerance of :data:`TIME_TOL` s so that ``t = 200 * 1e-3`` counts as 0.2); ``t_from`` keeps
  :math:`t_k \ge t_{from}`.
* Time integrals are trapezoid sums over the sample times, i.e. the integral from the first to
  the last sample of the window of the piecewise-linear interpolant.
* Build the trajectory from the reset info followed by every step info (``[info0, info1, ...]``,
  t = 0, dt, ..., T): the validation table of ``docs/scoring.md`` was computed that way (the t = 0
  sample carries the full initial error of the step task and moves the whole-episode RMS by ~1 %).
* A metric whose window holds no sample raises ``ValueError``; :func:`task_metrics` reports it as
  ``nan`` instead (an episode that terminated early), and always reports ``terminated``.
* ``u`` is the controller output (the paper's u; the stepper angle is ``k4 u`` rad).

The validation table reports "RMS / max error after 0.2 s" (step, ramp) and "RMS / peak error
within 0.2 s after a reversal" (triangle): its RMS figures are ``rms_error_full`` (the RMS over
the whole episode, start transient included: an RMS above the max error is only possible that
way), its max figures ``max_error`` and ``reversal_peak_error``; mean errors, peak-to-peak and
velocity ranges are the keys of the same names.

Metrics of a terminated episode are computed on the samples that exist and are not comparable
with complete episodes (a shorter episode has a smaller IAE): rank by ``terminated`` first.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from dhc_bench.eval.effort import control_total_variation, stepper_pulses
from dhc_bench.eval.trajectory import ARRAY_FIELDS, TIME_TOL, Trajectory

if TYPE_CHECKING:
    from dhc_env.tasks import Task

__all__ = [
    "ARRAY_FIELDS",
    "METRICS",
    "METRIC_DESCRIPTIONS",
    "METRIC_UNITS",
    "PRIMARY_METRICS",
    "REVERSAL_WINDOW",
    "SETTLE_TIME",
    "STEP_LOAD_RECOVERY_WINDOW",
    "STEP_POST_LOAD_WINDOW",
    "STEP_PRE_LOAD_WINDOW",
    "STUCK_THRESHOLD",
    "TASKS",
    "TASK_METRIC_KEYS",
    "TIME_TOL",
    "Metric",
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
    "settled_abs_mean_error",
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
#: Step task: the recovery from the 100 N load step at 0.5 s [s].
STEP_LOAD_RECOVERY_WINDOW: tuple[float, float] = (0.5, 0.7)
#: Length of the window after each reference velocity reversal [s].
REVERSAL_WINDOW: float = 0.2
#: The piston counts as stuck when ``|v| < STUCK_THRESHOLD * |v_ref|`` [-] (10 % of the reference speed).
STUCK_THRESHOLD: float = 0.1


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
        the whole episode (the validation table's "RMS", ``docs/scoring.md``).

    Returns
    -------
    float
        RMS error [m].
    """
    m = traj.window(t_from, what="rms_error")
    return float(np.sqrt(np.mean(traj.error[m] ** 2)))


def iae(traj: Trajectory, t_from: float = 0.0, t_to: float | None = None) -> float:
    r"""Integral of the absolute tracking error over ``[t_from, t_to]``.

    .. math:: IAE = \int_{t_{from}}^{t_{to}} |x_{ref} - x| \, dt
              \approx \sum_{k} \frac{t_{k+1} - t_k}{2} (|e_k| + |e_{k+1}|) \quad [m \cdot s]

    (trapezoid rule over the samples with :math:`t_k \ge t_{from}`; a single sample gives 0). On
    a uniform grid this differs from the reward-style sum :math:`\Delta t \sum_k |e_k|` only by
    half the end samples.

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.
    t_to : float or None
        End of the window [s]; default the last sample.

    Returns
    -------
    float
        IAE [m·s].
    """
    m = traj.window(t_from, what="iae") if t_to is None else traj.window(t_from, float(t_to), what="iae")
    ae = np.abs(traj.error[m])
    tt = traj.t[m]
    return float(np.sum(0.5 * np.diff(tt) * (ae[1:] + ae[:-1])))


def max_error(traj: Trajectory, t_from: float = SETTLE_TIME, t_to: float | None = None) -> float:
    r"""Largest absolute tracking error over ``[t_from, t_to]``.

    .. math:: e_{max} = \max_{t_{from} \le t_k \le t_{to}} |x_{ref,k} - x_k| \quad [m]

    Parameters
    ----------
    traj : Trajectory
    t_from : float
        Start of the window [s]; default 0.2.
    t_to : float or None
        End of the window [s]; default the last sample.

    Returns
    -------
    float
        Max error [m].
    """
    m = traj.window(t_from, what="max_error") if t_to is None else traj.window(t_from, float(t_to), what="max_error")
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
    m = traj.window(a, b, what="step_mean_error")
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
    m = traj.window(a, b, what="limit_cycle_p2p")
    xs = traj.x[m]
    return float(np.max(xs) - np.min(xs))


def settled_abs_mean_error(
    traj: Trajectory, windows: tuple[tuple[float, float], ...] = (STEP_PRE_LOAD_WINDOW, STEP_POST_LOAD_WINDOW)
) -> float:
    r"""Largest static offset once settled: the largest :math:`|\bar e|` over the windows.

    .. math:: |\bar e|_{max} = \max_w \left| \frac{1}{N_w} \sum_{t_k \in w} (x_{ref,k} - x_k) \right| \quad [m]

    with :func:`step_mean_error` on each window (default the step task's (0.3, 0.5) and (1.5, 2.0) s).

    Parameters
    ----------
    traj : Trajectory
    windows : tuple of (float, float)
        The windows [s].

    Returns
    -------
    float
        Largest absolute mean error [m].
    """
    if not windows:
        raise ValueError("settled_abs_mean_error needs at least one window")
    return float(max(abs(step_mean_error(traj, w)) for w in windows))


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
    m = traj.window(t_from, what="ramp_velocity_range")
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
    m = traj.window(t_from, what="ramp_velocity_ripple")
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
    m = traj.window(t_from, what="stuck_fraction") & (traj.v_ref != 0)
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


# ----- the registry ----------------------------------------------------------------------------
_T = TypeVar("_T")


class _TaskView(Mapping[str, _T], Generic[_T]):
    """``task name -> f(task)`` over :data:`dhc_env.tasks.TASKS`, read on access.

    The registry is imported at the first look, not with this module, so that computing metrics
    needs neither the environment package nor Gymnasium.
    """

    def __init__(self, f: Callable[[Task], _T]) -> None:
        self._f = f

    @staticmethod
    def _tasks() -> Mapping[str, Task]:
        from dhc_env.tasks import TASKS

        return TASKS

    def __getitem__(self, name: str) -> _T:
        return self._f(self._tasks()[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._tasks())

    def __len__(self) -> int:
        return len(self._tasks())


#: The tasks :func:`task_metrics` knows (the env's task names; a view of :data:`dhc_env.tasks.TASKS`).
TASKS: Mapping[str, Task] = _TaskView(lambda t: t)


@dataclass(frozen=True)
class Metric:
    """One metric of :func:`task_metrics`.

    Attributes
    ----------
    key : str
        Stable key in results and leaderboard entries.
    unit : str
        SI unit (``u`` the controller output, ``1`` a pure number).
    description : str
        One-line definition.
    compute : callable
        ``compute(traj) -> float`` [unit]; may raise ``ValueError`` (no sample in its window).
    tasks : tuple of str, optional
        The tasks that report it; ``None`` (default): every task (a generic metric), so that a new
        task (:func:`dhc_env.tasks.register_task`) reports it without an edit here. The metric a
        task is ranked by is its record's ``primary_metric``.
    """

    key: str
    unit: str
    description: str
    compute: Callable[[Trajectory], float]
    tasks: tuple[str, ...] | None = None

    def reported_by(self, task: str) -> bool:
        """Whether ``task`` reports this metric.

        Parameters
        ----------
        task : str
            A task name (``"step"``, ``"ramp"``, ``"triangle"``, ``"tracking"``).

        Returns
        -------
        bool
            True when the metric is reported by every task (``tasks`` None) or ``task`` is listed.
        """
        return self.tasks is None or task in self.tasks


def _span(w: tuple[float, float]) -> str:
    return f"[{w[0]:g}, {w[1]:g}] s"


_PRE, _POST, _SETTLE = _span(STEP_PRE_LOAD_WINDOW), _span(STEP_POST_LOAD_WINDOW), f"t >= {SETTLE_TIME:g} s"
_LOAD = _span(STEP_LOAD_RECOVERY_WINDOW)
_REV = f"within {REVERSAL_WINDOW:g} s after"

#: Every metric of :func:`task_metrics`, by key, in the order a task reports them.
METRICS: dict[str, Metric] = {
    m.key: m
    for m in (
        Metric(
            "iae",
            "m*s",
            "integral of |x_ref - x| dt over the whole episode",
            lambda tr: iae(tr, 0.0),
        ),
        Metric(
            "iae_settled",
            "m*s",
            f"integral of |x_ref - x| dt for {_SETTLE} (after the start transient)",
            lambda tr: iae(tr, SETTLE_TIME),
        ),
        Metric("rms_error", "m", f"RMS of x_ref - x for {_SETTLE}", lambda tr: rms_error(tr, SETTLE_TIME)),
        Metric(
            "rms_error_full",
            "m",
            "RMS of x_ref - x over the whole episode (the validation table's 'RMS')",
            lambda tr: rms_error(tr, 0.0),
        ),
        Metric(
            "max_error",
            "m",
            f"max |x_ref - x| for {_SETTLE}",
            lambda tr: max_error(tr, SETTLE_TIME),
        ),
        Metric(
            "mean_error_pre_load",
            "m",
            f"signed mean of x_ref - x over {_PRE} (before the load step)",
            lambda tr: step_mean_error(tr, STEP_PRE_LOAD_WINDOW),
            ("step",),
        ),
        Metric(
            "mean_error_post_load",
            "m",
            f"signed mean of x_ref - x over {_POST} (after the load step)",
            lambda tr: step_mean_error(tr, STEP_POST_LOAD_WINDOW),
            ("step",),
        ),
        Metric(
            "p2p_pre_load",
            "m",
            f"peak-to-peak of x over {_PRE} (limit cycle before the load step)",
            lambda tr: limit_cycle_p2p(tr, STEP_PRE_LOAD_WINDOW),
            ("step",),
        ),
        Metric(
            "p2p_post_load",
            "m",
            f"peak-to-peak of x over {_POST} (limit cycle after the load step)",
            lambda tr: limit_cycle_p2p(tr, STEP_POST_LOAD_WINDOW),
            ("step",),
        ),
        Metric(
            "abs_mean_error_settled",
            "m",
            f"largest |signed mean of x_ref - x| over {_PRE} and {_POST} (static offset once settled)",
            settled_abs_mean_error,
            ("step",),
        ),
        Metric(
            "load_recovery_iae",
            "m*s",
            f"integral of |x_ref - x| dt over {_LOAD} (recovery from the 100 N load step at 0.5 s)",
            lambda tr: iae(tr, *STEP_LOAD_RECOVERY_WINDOW),
            ("step",),
        ),
        Metric(
            "load_recovery_max_error",
            "m",
            f"max |x_ref - x| over {_LOAD} (after the 100 N load step at 0.5 s)",
            lambda tr: max_error(tr, *STEP_LOAD_RECOVERY_WINDOW),
            ("step",),
        ),
        Metric(
            "v_min", "m/s", f"min of v for {_SETTLE}", lambda tr: ramp_velocity_range(tr, SETTLE_TIME)[0], ("ramp",)
        ),
        Metric(
            "v_max", "m/s", f"max of v for {_SETTLE}", lambda tr: ramp_velocity_range(tr, SETTLE_TIME)[1], ("ramp",)
        ),
        Metric(
            "v_ripple",
            "m/s",
            f"standard deviation (ddof 0) of v for {_SETTLE}",
            lambda tr: ramp_velocity_ripple(tr, SETTLE_TIME),
            ("ramp",),
        ),
        Metric(
            "reversal_peak_error",
            "m",
            f"max |x_ref - x| {_REV} any reversal of v_ref",
            reversal_peak_error,
            ("triangle",),
        ),
        Metric(
            "reversal_rms_error",
            "m",
            f"RMS of x_ref - x over the samples {_REV} a reversal of v_ref",
            reversal_rms_error,
            ("triangle",),
        ),
        Metric(
            "stuck_fraction",
            "1",
            f"fraction of samples with {_SETTLE} and v_ref != 0 where |v| < {STUCK_THRESHOLD:g} |v_ref|",
            lambda tr: stuck_fraction(tr, SETTLE_TIME),
            ("ramp", "triangle"),
        ),
        Metric(
            "control_tv",
            "u",
            "total variation sum |u_k - u_(k-1)| of the controller output, from u = 0",
            control_total_variation,
        ),
        Metric(
            "stepper_pulses",
            "1",
            "stepper pulses sum |n_k - n_(k-1)|, n = round(k4 u / (2 pi / steps_per_rev))",
            stepper_pulses,
        ),
        Metric("t_end", "s", "time of the last sample", lambda tr: float(tr.t[-1])),
        Metric(
            "terminated",
            "1",
            "1.0 if the episode ended on leaving the safe range, else 0.0",
            lambda tr: 1.0 if tr.terminated else 0.0,
        ),
    )
}

#: Unit of every key :func:`task_metrics` can return (a view of :data:`METRICS`).
METRIC_UNITS: dict[str, str] = {k: m.unit for k, m in METRICS.items()}
#: One-line definition of every key (a view of :data:`METRICS`).
METRIC_DESCRIPTIONS: dict[str, str] = {k: m.description for k, m in METRICS.items()}
#: The keys :func:`task_metrics` returns for each task, in order (a view of :data:`METRICS` and the tasks).
TASK_METRIC_KEYS: Mapping[str, tuple[str, ...]] = _TaskView(
    lambda t: tuple(k for k, m in METRICS.items() if m.reported_by(t.name))
)
#: The metric a task is ranked by, lower is better (a view of :data:`dhc_env.tasks.TASKS`).
PRIMARY_METRICS: Mapping[str, str] = _TaskView(lambda t: t.primary_metric)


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
        A key of :data:`METRICS`.
    """
    try:
        return PRIMARY_METRICS[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}; allowed: {sorted(PRIMARY_METRICS)}") from None


def task_metrics(task_name: str, traj: Trajectory) -> dict[str, float]:
    """Compute the metrics of a task, under the stable keys of :data:`TASK_METRIC_KEYS`.

    Units are those of :data:`METRICS` (SI). A metric whose window holds no sample (an episode
    that terminated early, a continuous stepper for ``stepper_pulses``) is ``nan``;
    ``terminated`` is 1.0 or 0.0.

    Parameters
    ----------
    task_name : str
        ``"step"``, ``"ramp"``, ``"triangle"`` or ``"tracking"``.
    traj : Trajectory
        The episode.

    Returns
    -------
    dict of str to float
        Metric values [SI], keys in the order of ``TASK_METRIC_KEYS[task_name]``.
    """
    if task_name not in TASK_METRIC_KEYS:
        raise ValueError(f"unknown task {task_name!r}; allowed: {sorted(TASK_METRIC_KEYS)}")
    out: dict[str, float] = {}
    for key in TASK_METRIC_KEYS[task_name]:
        try:
            out[key] = float(METRICS[key].compute(traj))
        except ValueError:
            out[key] = math.nan
    return out
