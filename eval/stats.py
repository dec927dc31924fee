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
  controller (one run) still gets the interval of its evaluation seeds;
* :func:`performance_profile` - the fraction of run-column scores above each threshold (drawn by
  :func:`dhc_bench.reports.figures.plot_performance_profiles`).

:func:`summarize` gives everything an entry stores; :func:`is_provisional` says whether a learned
entry has enough seeds (:data:`MIN_RANKED_SEEDS`) to be ranked. The rliable package itself is an
optional extra (``pip install 'dhc-bench[stats]'``), used only to cross-check this module in the
tests: it pins arch, pandas and seaborn, which the core install does not need.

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
    "iqm",
    "is_provisional",
    "optimality_gap",
    "performance_profile",
    "probability_of_improvement",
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
            seeds = None
            for run in run_list:
                got = sorted(by[c].get(run, {}))
                if seeds is None:
                    seeds = got
                elif got != seeds:
                    raise ValueError(f"column {c}: run {run} has seeds {got}, run {run_list[0]} has {seeds}")
            cells[c] = np.array([[by[c][run][sd] for sd in seeds] for run in run_list])
        return cls(run_list, tuple(sorted(by)), cells)

    def matrix(self, columns: Sequence[tuple[str, str]] | None = None) -> np.ndarray:
        """The ``(runs, columns)`` matrix of run scores (mean over evaluation seeds) [-]."""
        cols = self.columns if columns is None else tuple(columns)
        return np.stack([self.cells[c].mean(axis=1) for c in cols], axis=1)

    def task_columns(self, task: str) -> tuple[tuple[str, str], ...]:
        """The columns of one task."""
        return tuple(c for c in self.columns if c[0] == task)


# ----- point statistics ------------------------------------------------------------------------
def iqm(scores: np.ndarray | Sequence[float]) -> float:
    """Interquartile mean of all entries: the mean of the middle 50 % (``trim_mean(x, 0.25)``)."""
    x = np.asarray(scores, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("iqm of no values")
    return float(_st.trim_mean(x, 0.25))


def optimality_gap(scores: np.ndarray | Sequence[float], gamma: float = 100.0) -> float:
    """The optimality gap (rliable's) ``gamma - mean(min(x, gamma))``: the shortfall from ``gamma`` [-]."""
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
def _resample(table: ScoreTable, columns: Sequence[tuple[str, str]], rng: np.random.Generator) -> np.ndarray:
    n = table.n_runs
    out = np.empty((n, len(columns)))
    for j, c in enumerate(columns):
        a = table.cells[c]
        runs = rng.integers(0, n, n)
        seeds = rng.integers(0, a.shape[1], a.shape[1])
        out[:, j] = a[np.ix_(runs, seeds)].mean(axis=1)
    return out


def stratified_bootstrap_ci(
    table: ScoreTable,
    statistic: Callable[[np.ndarray], float] = iqm,
    columns: Sequence[tuple[str, str]] | None = None,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval of ``statistic`` under the stratified (runs, nested evaluation seeds) bootstrap.

    Parameters
    ----------
    table : ScoreTable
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

    Returns
    -------
    tuple of float
        ``(lo, hi)``, widened if needed to contain the point estimate.
    """
    cols = table.columns if columns is None else tuple(columns)
    rng = np.random.default_rng(seed)
    vals = np.array([statistic(_resample(table, cols, rng)) for _ in range(n_resamples)])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(vals, [alpha, 1.0 - alpha])
    point = statistic(table.matrix(cols))
    return float(min(lo, point)), float(max(hi, point))


# ----- performance profiles --------------------------------------------------------------------
def performance_profile(table: ScoreTable, taus: np.ndarray | Sequence[float]) -> np.ndarray:
    """Fraction of run-column scores strictly above each threshold ``tau`` (rliable's score distribution)."""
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

    def p_base(mat: np.ndarray) -> float:
        return probability_of_improvement(mat, np.zeros((1, mat.shape[1])))

    per_task = {}
    for task in sorted({c[0] for c in table.columns}):
        cols = table.task_columns(task)
        per_task[task] = {
            "iqm": iqm(table.matrix(cols)),
            "ci": list(stratified_bootstrap_ci(table, iqm, cols, n_resamples=n_resamples, seed=seed)),
        }
    per_seed = [iqm(m[i]) for i in range(table.n_runs)]
    worst = int(np.argmin(per_seed))
    return {
        "score": iqm(m),
        "ci": list(stratified_bootstrap_ci(table, iqm, n_resamples=n_resamples, seed=seed)),
        "per_task": per_task,
        "per_seed": per_seed,
        "worst_seed": {"index": table.runs[worst], "score": per_seed[worst]},
        "optimality_gap": {
            "value": optimality_gap(m, gamma),
            "ci": list(
                stratified_bootstrap_ci(table, lambda x: optimality_gap(x, gamma), n_resamples=n_resamples, seed=seed)
            ),
        },
        "prob_improvement": {
            "value": p_base(m),
            "ci": list(stratified_bootstrap_ci(table, p_base, n_resamples=n_resamples, seed=seed)),
        },
        "n_seeds": table.n_runs,
    }
