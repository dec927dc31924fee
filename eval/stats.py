r"""Statistics of scores over training seeds, after rliable (Agarwal et al., NeurIPS 2021), in numpy.

The unit of uncertainty is the **training seed** (a *run*: one trained agent, ``agent_index`` in an
entry), not the cell. Scores are arranged in a :class:`ScoreTable`: for each *column* (a task and
drift scenario, rliable's "task") a matrix ``(runs, evaluation seeds)`` of cell scores. A run's
score on a column is the mean over its evaluation seeds; the statistics below are computed on the
``(runs, columns)`` matrix of those means, as rliable does on its ``(runs, tasks)`` matrices:

* :func:`iqm` - interquartile mean of all entries (``scipy.stats.trim_mean(x, 0.25)``);
* :func:`optimality_gap` - ``gamma - mean(min(x, gamma))``, the shortfall from the perfect score;
* :func:`probability_of_improvement` - ``P(X > Y)`` per column by the Mann-Whitney U statistic over
  runs (ties count one half), averaged over columns;
* :func:`stratified_bootstrap_ci` - percentile interval of any of them under rliable's stratified
  bootstrap (runs resampled with replacement within each column) with, nested, the evaluation
  seeds of each column resampled (one draw per column, shared by its runs), so that a fixed
  controller (one run) still gets the interval of its evaluation seeds. All resamples are drawn at
  once (:func:`bootstrap_matrices`) and the statistic reduced along an axis, with the numbers of the
  former per-resample loop at the same seed (``dhc-bench bench --section board`` times both);
* :func:`probability_of_improvement_ci` - the same bootstrap of ``P(X > Y)`` between two entries;
* :func:`bootstrap_ci` and :func:`iqm_bootstrap_interval` - the plain percentile bootstrap of the
  IQM of one flat sample (the board's per-scenario columns; the learning curves);
* :func:`performance_profile` - the fraction of run-column scores above each threshold (drawn by
  :func:`dhc_bench.reports.figures.plot_performance_profiles`).

:func:`summarize` gives everything an entry stores; :func:`is_provisional` says whether a learned
entry has enough seeds (:data:`MIN_RANKED_SEEDS`) to be ranked. This module is the one owner of the
IQM and of every bootstrap: :mod:`dhc_bench.eval.scores`, the leaderboard and the headline figures
call it. The rliable package itself is an optional extra (``pip install 'dhc-bench[stats]'``), used
only to cross-check this module in the tests: it pins arch, pandas and seaborn, which the core
install does not need.

References
----------
.. [1] R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare, "Deep Reinforcement
   Learning at the Edge of the Statistical Precipice", NeurIPS 2021.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _st

__all__ = [
    "LEARNED_KINDS",
    "MIN_RANKED_SEEDS",
    "ScoreTable",
    "bootstrap_ci",
    "bootstrap_matrices",
    "iqm",
    "iqm_bootstrap_interval",
    "is_provisional",
    "optimality_gap",
    "percentile_interval",
    "performance_profile",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "stratified_bootstrap_ci",
    "summarize",
]

#: A learned entry is ranked only with at least this many training seeds.
MIN_RANKED_SEEDS: int = 10
#: Entry kinds that are trained (and so need :data:`MIN_RANKED_SEEDS` seeds).
LEARNED_KINDS: frozenset[str] = frozenset({"rl", "residual"})


# ----- the table -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScoreTable:
    """Cell scores by column ``(task, scenario)``, run and evaluation seed.

    Attributes
    ----------
    runs : tuple of int
        Run (training seed) indices, sorted.
    columns : tuple of (str, str)
        ``(task, scenario)`` columns, sorted.
    cells : dict
        ``cells[column]`` is a float array ``(n_runs, n_eval_seeds)`` of cell scores [-].
    """

    runs: tuple[int, ...]
    columns: tuple[tuple[str, str], ...]
    cells: dict[tuple[str, str], np.ndarray]

    @property
    def n_runs(self) -> int:
        """Number of runs (training seeds)."""
        return len(self.runs)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]], scores: Sequence[float]) -> ScoreTable:
        """Arrange the cell scores of an entry's rows.

        Parameters
        ----------
        rows : sequence of mapping
            Result rows (``task``, ``scenario``, ``seed``, optional ``agent_index``, default 0).
        scores : sequence of float
            The score of each row.

        Returns
        -------
        ScoreTable

        Raises
        ------
        ValueError
            When the lengths differ, a score is not finite, a cell appears twice, or the runs do
            not share the same evaluation seeds in a column.
        """
        if len(rows) != len(scores):
            raise ValueError(f"{len(rows)} rows but {len(scores)} scores")
        if not rows:
            raise ValueError("no rows to score")
        by: dict[tuple[str, str], dict[int, dict[int, float]]] = {}
        runs: set[int] = set()
        for r, s in zip(rows, scores, strict=True):
            if not math.isfinite(s):
                raise ValueError(f"cell {(r['task'], r['scenario'], r['seed'])} has no finite score ({s!r})")
            run = int(r.get("agent_index", 0) or 0)
            runs.add(run)
            col = by.setdefault((str(r["task"]), str(r["scenario"])), {}).setdefault(run, {})
            if int(r["seed"]) in col:
                raise ValueError(f"cell {(r['task'], r['scenario'], r['seed'])} of run {run} appears twice")
            col[int(r["seed"])] = float(s)
        run_list = tuple(sorted(runs))
        cells = {}
        for c in sorted(by):
            seeds: list[int] | None = None
            for run in run_list:
                got = sorted(by[c].get(run, {}))
                if seeds is None:
                    seeds = got
                elif got != seeds:
                    raise ValueError(f"column {c}: run {run} has seeds {got}, run {run_list[0]} has {seeds}")
            cells[c] = np.array([[by[c][run][sd] for sd in seeds or ()] for run in run_list])
        return cls(run_list, tuple(sorted(by)), cells)

    def matrix(self, columns: Sequence[tuple[str, str]] | None = None) -> np.ndarray:
        """The ``(runs, columns)`` matrix of run scores (mean over evaluation seeds) [-].

        Parameters
        ----------
        columns : sequence of tuple, optional
            ``(task, scenario)`` columns to include, in this order; default every column
            (:attr:`columns`).

        Returns
        -------
        numpy.ndarray
            Shape ``(len(runs), len(columns))``: entry ``[i, j]`` is run ``i``'s score in column ``j``,
            averaged over its evaluation seeds [-].

        Raises
        ------
        KeyError
            For a column that is not in the table.
        """
        cols = self.columns if columns is None else tuple(columns)
        return np.stack([self.cells[c].mean(axis=1) for c in cols], axis=1)

    def task_columns(self, task: str) -> tuple[tuple[str, str], ...]:
        """The columns of one task.

        Parameters
        ----------
        task : str
            A task name (``"step"``, ``"ramp"``, ...).

        Returns
        -------
        tuple of tuple
            The ``(task, scenario)`` columns of ``task``, in the table's order (empty if it has none).
        """
        return tuple(c for c in self.columns if c[0] == task)


# ----- point statistics ------------------------------------------------------------------------
def iqm(scores: np.ndarray | Sequence[float]) -> float:
    """Interquartile mean of all entries: the mean of the middle 50 % (``trim_mean(x, 0.25)``).

    Parameters
    ----------
    scores : array_like
        The values [-] (any shape, flattened; at least one).

    Returns
    -------
    float
        The mean of the values left after a quarter is cut from each end [-].

    Raises
    ------
    ValueError
        For no values.
    """
    x = np.asarray(scores, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("iqm of no values")
    return float(_st.trim_mean(x, 0.25))


def optimality_gap(scores: np.ndarray | Sequence[float], gamma: float = 100.0) -> float:
    """The optimality gap (rliable's) ``gamma - mean(min(x, gamma))``: the shortfall from ``gamma`` [-].

    Parameters
    ----------
    scores : array_like
        The scores [-] (any shape, flattened; at least one).
    gamma : float
        The target score [-]: scores above it count as ``gamma``. Default 100.

    Returns
    -------
    float
        The gap [-], >= 0 (at most ``gamma - min(scores)``); 0 when every score reaches ``gamma``.

    Raises
    ------
    ValueError
        For no values.
    """
    x = np.asarray(scores, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("optimality gap of no values")
    return float(gamma - np.mean(np.minimum(x, gamma)))


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """``P(X > Y)``: per column the Mann-Whitney U of runs of X over runs of Y / (m n), averaged.

    Parameters
    ----------
    x, y : numpy.ndarray
        ``(runs_x, columns)`` and ``(runs_y, columns)`` run scores on the same columns.

    Returns
    -------
    float
        Probability in [0, 1] (ties count one half) [-].
    """
    x, y = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(y, dtype=float))
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must have the same columns, got {x.shape} and {y.shape}")
    ps = []
    for j in range(x.shape[1]):
        diff = x[:, j][:, None] - y[:, j][None, :]
        ps.append(float(np.mean((diff > 0) + 0.5 * (diff == 0))))
    return float(np.mean(ps))


# ----- the stratified bootstrap ----------------------------------------------------------------
#: Most resampled cells held in memory at once by :func:`bootstrap_matrices` (resamples x runs x
#: evaluation seeds of one column); larger bootstraps are drawn in chunks, from the same stream.
_CHUNK_CELLS = 1 << 22


def bootstrap_matrices(
    table: ScoreTable,
    columns: Sequence[tuple[str, str]] | None = None,
    n_resamples: int = 2000,
    seed: int = 0,
) -> np.ndarray:
    """The ``(runs, columns)`` run-score matrices of the stratified bootstrap, all resamples at once.

    For each resample and each column (in order), ``n_runs`` runs are drawn with replacement, then
    the column's evaluation seeds (one draw per column, shared by its runs); the resampled run score
    is the mean over the drawn seeds of each drawn run.

    Parameters
    ----------
    table : ScoreTable
        The scores.
    columns : sequence of (str, str), optional
        Restrict to these columns (default all).
    n_resamples : int
        Bootstrap resamples (>= 1).
    seed : int
        Generator seed (``numpy.random.default_rng``; deterministic).

    Returns
    -------
    numpy.ndarray
        ``(n_resamples, n_runs, n_columns)`` resampled run scores [-].

    Notes
    -----
    Every index is drawn by one ``Generator.integers`` call per chunk of resamples with an array of
    upper bounds laid out as ``[n_runs] * n_runs + [n_seeds_j] * n_seeds_j`` per column ``j``. Numpy
    draws a bounded integer per element in that order from one continuous stream, so the indices, and
    hence every interval, are the ones of a loop drawing ``integers(0, n_runs, n_runs)`` then
    ``integers(0, n_seeds_j, n_seeds_j)`` per resample and column (the implementation up to
    dhc-bench 1.x; ``tests/test_stats_bootstrap.py`` checks them equal bit for bit).
    """
    cols = table.columns if columns is None else tuple(columns)
    if not cols:
        raise ValueError("columns: give at least one (task, scenario) column")
    if int(n_resamples) < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples!r}")
    n_resamples = int(n_resamples)
    n = table.n_runs
    mats = [table.cells[c] for c in cols]
    widths = [n + a.shape[1] for a in mats]
    highs = np.concatenate([np.r_[np.full(n, n), np.full(a.shape[1], a.shape[1])] for a in mats])
    starts = np.concatenate([[0], np.cumsum(widths)])
    rng = np.random.default_rng(seed)
    out = np.empty((n_resamples, n, len(cols)))
    chunk = max(1, _CHUNK_CELLS // max(n * max(a.shape[1] for a in mats), 1))
    for b0 in range(0, n_resamples, chunk):
        b1 = min(b0 + chunk, n_resamples)
        draws = rng.integers(0, np.broadcast_to(highs, (b1 - b0, highs.size)))
        for j, a in enumerate(mats):
            runs = draws[:, starts[j] : starts[j] + n]
            seeds = draws[:, starts[j] + n : starts[j + 1]]
            out[b0:b1, :, j] = a[runs[:, :, None], seeds[:, None, :]].mean(axis=2)
    return out


def _iqm_stack(stack: np.ndarray) -> np.ndarray:
    """:func:`iqm` of each matrix of a ``(resamples, runs, columns)`` stack."""
    return np.asarray(_st.trim_mean(stack.reshape(stack.shape[0], -1), 0.25, axis=1), dtype=float)


def _gap_stack(stack: np.ndarray, gamma: float = 100.0) -> np.ndarray:
    """:func:`optimality_gap` of each matrix of a stack."""
    return gamma - np.mean(np.minimum(stack.reshape(stack.shape[0], -1), gamma), axis=1)


def _improvement_stack(stack: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`probability_of_improvement` of each matrix of a stack over one ``(runs_y, columns)`` matrix ``y``."""
    d = stack[:, :, None, :] - np.atleast_2d(np.asarray(y, dtype=float))[None, None, :, :]  # (B, runs_x, runs_y, C)
    per_col = ((d > 0) + 0.5 * (d == 0)).mean(axis=(1, 2))  # sums of halves: exact in any order
    return np.mean(per_col, axis=1)


#: Stacked forms of this module's statistics (a ``(B, runs, columns)`` stack -> ``(B,)``), equal value
#: for value to the statistic on each matrix; :func:`stratified_bootstrap_ci` uses them when it can.
_STACKED: dict[Callable[..., Any], Callable[[np.ndarray], np.ndarray]] = {iqm: _iqm_stack, optimality_gap: _gap_stack}


def percentile_interval(
    samples: np.ndarray | Sequence[float], confidence: float = 0.95, point: float | None = None
) -> tuple[float, float]:
    """The percentile interval of bootstrap ``samples``, widened if needed to contain ``point``.

    Parameters
    ----------
    samples : array_like
        The statistic on each resample.
    confidence : float
        Coverage, in (0, 1); default 0.95.
    point : float, optional
        The point estimate the interval must contain.

    Returns
    -------
    tuple of float
        ``(lo, hi)``: the ``alpha`` and ``1 - alpha`` quantiles (linear interpolation),
        ``alpha = (1 - confidence) / 2``.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(np.asarray(samples, dtype=float), [alpha, 1.0 - alpha])
    if point is None:
        return float(lo), float(hi)
    return float(min(lo, point)), float(max(hi, point))


def stratified_bootstrap_ci(
    table: ScoreTable,
    statistic: Callable[[np.ndarray], float] = iqm,
    columns: Sequence[tuple[str, str]] | None = None,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
    stacked: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[float, float]:
    """Percentile interval of ``statistic`` under the stratified (runs, nested evaluation seeds) bootstrap.

    Parameters
    ----------
    table : ScoreTable
        The scores.
    statistic : callable
        ``statistic(matrix (runs, columns)) -> float``; default :func:`iqm`.
    columns : sequence of (str, str), optional
        Restrict to these columns (default all).
    confidence : float
        Coverage of the interval; default 0.95.
    n_resamples : int
        Bootstrap resamples; default 2000.
    seed : int
        Generator seed (deterministic).
    stacked : callable, optional
        The statistic on a ``(resamples, runs, columns)`` stack at once, ``-> (resamples,)``; default
        the stacked form of :func:`iqm` and :func:`optimality_gap` (default ``gamma``), else
        ``statistic`` is called on each resample.

    Returns
    -------
    tuple of float
        ``(lo, hi)``, widened if needed to contain the point estimate.
    """
    cols = table.columns if columns is None else tuple(columns)
    mats = bootstrap_matrices(table, cols, n_resamples, seed)
    fn = stacked or _STACKED.get(statistic)
    vals = fn(mats) if fn is not None else np.array([statistic(m) for m in mats])
    return percentile_interval(vals, confidence, statistic(table.matrix(cols)))


def bootstrap_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the IQM of a flat sample of ``values`` (no strata).

    The interval of a group of cells pooled over runs and seeds (the board's per-scenario columns,
    and scale v0): ``scipy.stats.bootstrap`` with ``method="percentile"``.

    Parameters
    ----------
    values : array_like
        The sample [-].
    confidence : float
        Coverage; default 0.95.
    n_resamples : int
        Bootstrap resamples; default 2000.
    seed : int
        Generator seed (deterministic).

    Returns
    -------
    tuple of float
        ``(lo, hi)``, widened if needed to contain the IQM; a single value, or values all equal,
        give the degenerate interval ``(x, x)``.
    """
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("bootstrap of no values")
    if x.size == 1 or np.all(x == x[0]):
        return float(x[0]), float(x[0])
    res = _st.bootstrap(
        (x,),
        lambda s, axis=-1: _st.trim_mean(s, 0.25, axis=axis),
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    point = iqm(x)
    return min(lo, point), max(hi, point)


def iqm_bootstrap_interval(
    values: Sequence[float] | np.ndarray, rng: np.random.Generator, n_resamples: int = 2000, confidence: float = 0.95
) -> tuple[float, float]:
    """Percentile interval of the IQM of ``values`` resampled with replacement, drawing from ``rng``.

    For a series of small samples that share one generator (the learning curves, one sample of
    runs per evaluation step); :func:`bootstrap_ci` draws its own.

    Parameters
    ----------
    values : array_like
        The sample [-] (at least one value).
    rng : numpy.random.Generator
        The generator (advanced by one ``(n_resamples, size)`` draw).
    n_resamples : int
        Bootstrap resamples; default 2000.
    confidence : float
        Coverage; default 0.95.

    Returns
    -------
    tuple of float
        ``(lo, hi)`` (:func:`percentile_interval`, not widened).
    """
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0:
        raise ValueError("bootstrap of no values")
    samples = _st.trim_mean(v[rng.integers(0, v.size, (int(n_resamples), v.size))], 0.25, axis=1)
    return percentile_interval(samples, confidence)


def probability_of_improvement_ci(
    x: ScoreTable, y: ScoreTable, n_resamples: int = 2000, seed: int = 0, confidence: float = 0.95
) -> tuple[float, tuple[float, float]]:
    """``P(X > Y)`` (:func:`probability_of_improvement`) of two entries with a stratified bootstrap interval.

    Per column, the runs of X and of Y are resampled independently and the evaluation seeds once
    for both (the entries ran the same cells), as in :func:`stratified_bootstrap_ci`.

    Parameters
    ----------
    x, y : ScoreTable
        The two entries' scores, on the same columns and evaluation seeds.
    n_resamples, seed : int
        Bootstrap resamples and generator seed (deterministic).
    confidence : float
        Coverage of the percentile interval.

    Returns
    -------
    tuple
        ``(p, (lo, hi))`` [-], the interval widened if needed to contain ``p``.

    Raises
    ------
    ValueError
        When the tables' columns or evaluation seed counts differ.
    """
    if x.columns != y.columns or any(x.cells[c].shape[1] != y.cells[c].shape[1] for c in x.columns):
        raise ValueError("the two entries were not scored on the same cells")
    point = probability_of_improvement(x.matrix(), y.matrix())
    rng = np.random.default_rng(seed)
    per_col = []
    for c in x.columns:
        a, b = x.cells[c], y.cells[c]
        sd = rng.integers(0, a.shape[1], (n_resamples, 1, a.shape[1]))
        xa = a[rng.integers(0, a.shape[0], (n_resamples, a.shape[0], 1)), sd].mean(axis=2)
        yb = b[rng.integers(0, b.shape[0], (n_resamples, b.shape[0], 1)), sd].mean(axis=2)
        d = xa[:, :, None] - yb[:, None, :]
        per_col.append(((d > 0) + 0.5 * (d == 0)).mean(axis=(1, 2)))
    return point, percentile_interval(np.mean(per_col, axis=0), confidence, point)


# ----- performance profiles --------------------------------------------------------------------
def performance_profile(table: ScoreTable, taus: np.ndarray | Sequence[float]) -> np.ndarray:
    """Fraction of run-column scores strictly above each threshold ``tau`` (rliable's score distribution).

    Parameters
    ----------
    table : ScoreTable
        The run scores; each (run, column) score is the mean over its evaluation seeds
        (:meth:`ScoreTable.matrix`).
    taus : array_like
        The thresholds [-], shape ``(k,)``.

    Returns
    -------
    numpy.ndarray
        The fraction in [0, 1] of run-column scores above each threshold, shape ``(k,)``.
    """
    m = table.matrix().ravel()
    t = np.asarray(taus, dtype=float)
    return np.array([float(np.mean(m > tau)) for tau in t])


# ----- entry summaries -------------------------------------------------------------------------
def is_provisional(entry: Mapping[str, Any]) -> bool:
    """Whether a learned entry has fewer than :data:`MIN_RANKED_SEEDS` training seeds (shown, not ranked).

    Parameters
    ----------
    entry : mapping
        An entry, or any mapping with ``kind`` and either ``n_seeds`` or ``agents`` (one agent per
        training seed).

    Returns
    -------
    bool
        ``True`` for a learned kind (:data:`LEARNED_KINDS`) with too few seeds; fixed controllers
        never are.
    """
    if entry.get("kind") not in LEARNED_KINDS:
        return False
    n = entry.get("n_seeds")
    if n is None:
        n = len(entry.get("agents") or [])
    return int(n) < MIN_RANKED_SEEDS


def summarize(table: ScoreTable, gamma: float = 100.0, n_resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Everything an entry stores about its scores.

    Parameters
    ----------
    table : ScoreTable
    gamma : float
        Threshold of the optimality gap (the perfect score, 100).
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Bootstrap seed.

    Returns
    -------
    dict
        ``score`` and ``ci`` (IQM over runs x columns), ``per_task`` ({task: {"iqm", "ci"}}),
        ``per_seed`` (IQM over the columns of each run, in run order), ``worst_seed`` ({"index",
        "score"}), ``optimality_gap`` ({"value", "ci"}), ``prob_improvement`` (over the base, whose
        scores are 0 by construction: {"value", "ci"}), ``n_seeds``.
    """
    m = table.matrix()
    zero = np.zeros((1, m.shape[1]))  # the base: 0 on every cell by construction

    def ci(samples: np.ndarray, point: float) -> list[float]:
        return list(percentile_interval(samples, 0.95, point))

    per_task = {}
    for task in sorted({c[0] for c in table.columns}):
        cols = table.task_columns(task)
        point = iqm(table.matrix(cols))
        per_task[task] = {"iqm": point, "ci": ci(_iqm_stack(bootstrap_matrices(table, cols, n_resamples, seed)), point)}
    per_seed = [iqm(m[i]) for i in range(table.n_runs)]
    worst = int(np.argmin(per_seed))
    stack = bootstrap_matrices(table, None, n_resamples, seed)  # one resampling for the three overall statistics
    score, gap, p_base = iqm(m), optimality_gap(m, gamma), probability_of_improvement(m, zero)
    return {
        "score": score,
        "ci": ci(_iqm_stack(stack), score),
        "per_task": per_task,
        "per_seed": per_seed,
        "worst_seed": {"index": table.runs[worst], "score": per_seed[worst]},
        "optimality_gap": {"value": gap, "ci": ci(_gap_stack(stack, gamma), gap)},
        "prob_improvement": {"value": p_base, "ci": ci(_improvement_stack(stack, zero), p_base)},
        "n_seeds": table.n_runs,
    }
