"""Safety rule v2: non-inferiority per metric against a measured paired null, and hard limits.

Rule v1 (:func:`dhc_bench.train.safety.check_safety`) asks every training seed to be no worse than
its base on every task and metric, with no tolerance at all. Evaluation noise alone breaks it: the
base against itself, with its action multiplied by ``1 + k 1e-6``, is up to 6 % "worse" than itself
on one seed's step peak-to-peak. Rule v2 (:func:`check_noninferiority`) reads that noise from a
measurement fixed in the repository (:data:`NULL_FILE`, written by ``dhc-bench safety-null``,
:func:`measure_null`) and asks, for every task and metric of the suite, paired with the base on the
same cells and seeds:

1. **every seed within the null:** each training seed's mean cost ratio to its base is at most
   ``1 + delta_metric``, where ``delta_metric`` is the 95th percentile of the worst-of-n ratio of
   the paired null (the same table for every agent);
2. **no worse on average:** the one-sided 95 % upper bound of the mean over seeds of the log ratio
   is at most 0 (Student's t bound, :func:`t_upper_bound`);
3. **hard limits:** no episode terminates, and no seed's cost exceeds :data:`CELL_LIMIT` times its
   base's on any single cell (IAE or the task's friction metric).

The costs compared are those of v1: the IAE and the task's friction metric
(:func:`dhc_bench.eval.metrics.primary_metric`); a seed's cost on a task is the mean over the
task's cells of the suite.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.eval.metrics import primary_metric

__all__ = [
    "CELL_LIMIT",
    "NULL_FILE",
    "NULL_STEP",
    "NoninferiorityReport",
    "PerturbedAgent",
    "add_null_arguments",
    "check_noninferiority",
    "format_v2",
    "load_delta",
    "measure_null",
    "null_cells",
    "null_statistics",
    "t_upper_bound",
    "worst_seed",
]

#: The committed paired-null measurement whose ``delta`` table rule v2 reads.
NULL_FILE: Path = Path(__file__).resolve().parent / "safety_null.json"
#: Hard limit: no seed's cost on a single cell above this multiple of its base's [-].
CELL_LIMIT: float = 1.5
#: Relative action perturbation per null "seed" k: the action is multiplied by ``1 + k NULL_STEP`` [-].
NULL_STEP: float = 1e-6
#: Seed offset between redraws of a suite's evaluation seeds in :func:`null_cells` [-].
REDRAW_OFFSET: int = 1000


def worst_seed(ratios: Mapping[tuple[int, str, str], float], task: str, metric: str) -> tuple[int, float]:
    """The worst seed and its ratio on ``task`` by ``metric``, from ``{(seed, task, metric): ratio}``.

    The one owner of this lookup for both safety rules (:class:`NoninferiorityReport` and
    :class:`dhc_bench.train.safety.SafetyReport`).

    Parameters
    ----------
    ratios : mapping
        ``{(agent_index, task, metric): agent cost / base cost}`` [-].
    task : str
        Task name (e.g. ``"step"``).
    metric : str
        Metric name (``"iae"`` or the task's friction metric).

    Returns
    -------
    tuple of (int, float)
        The training seed with the largest ratio, and that ratio (1 is the base; lower is better).

    Raises
    ------
    ValueError
        If ``ratios`` has no entry for ``task`` and ``metric``.
    """
    cand = [(s, r) for (s, t, m), r in ratios.items() if t == task and m == metric]
    return max(cand, key=lambda sr: sr[1])


@dataclass
class NoninferiorityReport:
    """The outcome of :func:`check_noninferiority` (the fields of rule v1's ``SafetyReport``, and more).

    Attributes
    ----------
    ok : bool
        Whether every condition of rule v2 holds.
    ratios : dict
        ``{(seed, task, metric): agent cost / base cost}`` [-], the mean over the task's cells.
    terminated : list
        ``(seed, env_id, scenario, eval_seed)`` of every terminated episode of the agent.
    failures : list of str
        One line per failed condition.
    delta : dict
        ``{"task/metric": delta}`` the seeds were held to [-].
    bounds : dict
        ``{(task, metric): upper bound}``: the one-sided 95 % upper bound of the mean log ratio [-].
    worst_cells : dict
        ``{(seed, task, metric): (ratio, scenario, eval_seed)}``: each seed's worst single cell.
    rule : str
        ``"v2"``.
    """

    ok: bool
    ratios: dict[tuple[int, str, str], float] = field(default_factory=dict)
    terminated: list[tuple[int, str, str, int]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    delta: dict[str, float] = field(default_factory=dict)
    bounds: dict[tuple[str, str], float] = field(default_factory=dict)
    worst_cells: dict[tuple[int, str, str], tuple[float, str, int]] = field(default_factory=dict)
    rule: str = "v2"

    def worst(self, task: str, metric: str) -> tuple[int, float]:
        """The worst seed and its ratio on ``task`` by ``metric``: :func:`worst_seed` of :attr:`ratios`.

        Parameters
        ----------
        task, metric : str
            The task (e.g. ``"step"``) and metric (``"iae"`` or the task's friction metric).
        """
        return worst_seed(self.ratios, task, metric)

    def worst_cell(self, task: str, metric: str) -> tuple[int, float, str, int]:
        """The seed, ratio, scenario and evaluation seed of the worst single cell on ``task`` by ``metric``.

        Parameters
        ----------
        task : str
            Task name of :attr:`worst_cells` (e.g. ``"step"``).
        metric : str
            Metric name of :attr:`worst_cells` (``"iae"`` or the task's friction metric).

        Returns
        -------
        tuple of (int, float, str, int)
            Over the seeds' worst cells: the training seed, the cell's ratio agent cost / base cost [-]
            (the largest), its scenario and its evaluation seed.

        Raises
        ------
        ValueError
            If :attr:`worst_cells` has no entry for ``task`` and ``metric``.
        """
        cand = [(s, *v) for (s, t, m), v in self.worst_cells.items() if t == task and m == metric]
        return max(cand, key=lambda c: c[1])

    def to_dict(self) -> dict[str, Any]:
        """JSON form: verdict, failures, and per task and metric the worst seed, bound, delta, worst cell."""
        out: dict[str, Any] = {"rule": self.rule, "ok": self.ok, "failures": self.failures, "worst": {}}
        for t, m in sorted({(t, m) for (_, t, m) in self.ratios}):
            s, r = self.worst(t, m)
            row: dict[str, Any] = {"seed": s, "ratio": r, "delta": self.delta.get(f"{t}/{m}")}
            row["log_ratio_upper_bound"] = self.bounds.get((t, m))
            if any(k[1:] == (t, m) for k in self.worst_cells):
                cs, cr, scen, es = self.worst_cell(t, m)
                row["worst_cell"] = {"seed": cs, "ratio": cr, "scenario": scen, "eval_seed": es}
            out["worst"][f"{t}/{m}"] = row
        out["terminated"] = len(self.terminated)
        return out


def t_upper_bound(x: Sequence[float], level: float = 0.95) -> float:
    r"""One-sided upper confidence bound of a mean, by Student's t.

    Parameters
    ----------
    x : sequence of float
        The sample (here: one log ratio per training seed).
    level : float
        Confidence level in (0, 1). Default 0.95.

    Returns
    -------
    float
        :math:`\bar x + t_{level,\,n-1}\, s / \sqrt{n}` with the sample standard deviation ``s``
        (``ddof=1``); ``inf`` for fewer than 2 values or a non-finite one.

    Notes
    -----
    The bound assumes the seeds' log ratios are independent draws of a distribution close enough to
    normal for the t interval (training seeds are independent; the log makes ratios symmetric).
    With 10 seeds, :math:`t_{0.95,9} = 1.833`.
    """
    from scipy.stats import t as student_t

    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    a = np.asarray(list(x), dtype=np.float64)
    if a.size < 2 or not np.all(np.isfinite(a)):
        return math.inf
    return float(a.mean() + student_t.ppf(level, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))


def load_delta(path: str | Path | None = None) -> dict[str, float]:
    """The ``delta`` table of a paired-null measurement (default the committed :data:`NULL_FILE`).

    Parameters
    ----------
    path : str or Path, optional
        A file written by :func:`measure_null` / ``dhc-bench safety-null``.

    Returns
    -------
    dict of str to float
        ``{"task/metric": delta}`` [-].
    """
    p = Path(path) if path is not None else NULL_FILE
    if not p.is_file():
        raise ValueError(f"no paired-null measurement at {p}: run dhc-bench safety-null first")
    data = json.loads(p.read_text())
    delta = data.get("delta")
    if not isinstance(delta, dict) or not delta:
        raise ValueError(f"{p}: 'delta' must be a non-empty table of 'task/metric': value")
    return {str(k): float(v) for k, v in delta.items()}


def _metric(row: Mapping[str, Any], metric: str) -> float:
    v = (row.get("metrics") or {}).get(metric)
    return math.nan if v is None else float(v)


def _ratio(j: float, j0: float) -> float:
    if j0 > 0:
        return j / j0
    return 1.0 if j == 0 else math.inf


def _compare(
    report: NoninferiorityReport,
    s: int,
    t: str,
    metric: str,
    cells: Sequence[Mapping[str, Any]],
    base: Mapping[tuple[str, str, int], Mapping[str, Any]],
    cell_limit: float,
) -> float:
    """One seed's ratio on one task and metric: recorded in ``report``, with its failures; returned."""
    j = np.array([_metric(r, metric) for r in cells])
    j0 = np.array([_metric(base[(r["env_id"], r["scenario"], int(r["seed"]))], metric) for r in cells])
    ratio = _ratio(float(np.mean(j)), float(np.mean(j0)))
    report.ratios[(s, t, metric)] = ratio
    lim = 1.0 + report.delta[f"{t}/{metric}"]
    if not ratio <= lim:
        report.failures.append(f"seed {s}: {t} {metric} is {ratio:.4g}x the base's (limit {lim:.4g})")
    per_cell = [_ratio(a, b) for a, b in zip(j, j0, strict=True)]
    i = 0 if all(math.isnan(c) for c in per_cell) else int(np.nanargmax(per_cell))
    report.worst_cells[(s, t, metric)] = (float(per_cell[i]), cells[i]["scenario"], int(cells[i]["seed"]))
    for c, r in zip(per_cell, cells, strict=True):
        if not c <= cell_limit:
            report.failures.append(
                f"seed {s}: {t} {metric} on {r['scenario']} seed {r['seed']} is {c:.3g}x the base's "
                f"(hard limit {cell_limit:g})"
            )
    return ratio


def check_noninferiority(
    rows: Sequence[Mapping[str, Any]],
    base_rows: Sequence[Mapping[str, Any]],
    delta: Mapping[str, float] | None = None,
    cell_limit: float = CELL_LIMIT,
    level: float = 0.95,
) -> NoninferiorityReport:
    """Safety rule v2: an agent's rows against its base's, paired on the same cells.

    Parameters
    ----------
    rows : sequence of mapping
        The agent's result rows (``task, env_id, scenario, seed, metrics, terminated`` and
        ``agent_index``, the training seed), as for :func:`dhc_bench.train.safety.check_safety`.
    base_rows : sequence of mapping
        The base's rows on the same cells (every cell of ``rows`` must be there).
    delta : mapping, optional
        ``{"task/metric": delta}`` [-]; default the committed table (:func:`load_delta`).
    cell_limit : float
        Hard limit on any single cell's ratio [-]. Default :data:`CELL_LIMIT` (1.5).
    level : float
        Confidence level of the one-sided bound on the mean log ratio. Default 0.95.

    Returns
    -------
    NoninferiorityReport
        Ratios per seed, task and metric, the bounds, the worst cells, terminations and failures;
        ``ok`` when every condition of the module's rule holds.

    Raises
    ------
    ValueError
        If a row's cell is missing from ``base_rows``, or ``delta`` lacks a task and metric of ``rows``.
    """
    d = dict(load_delta() if delta is None else delta)
    base = {(r["env_id"], r["scenario"], int(r["seed"])): r for r in base_rows}
    report = NoninferiorityReport(ok=True, delta=d)
    seeds = sorted({int(r.get("agent_index", 0)) for r in rows})
    tasks = sorted({r["task"] for r in rows})
    for r in rows:
        key = (r["env_id"], r["scenario"], int(r["seed"]))
        if key not in base:
            raise ValueError(f"base_rows has no row for cell {key}: the agent and its base must share their cells")
    for t in tasks:
        for metric in dict.fromkeys(("iae", primary_metric(t))):
            if f"{t}/{metric}" not in d:
                raise ValueError(f"delta has no entry {t}/{metric!s}; it has {sorted(d)}")
    logs: dict[tuple[str, str], list[float]] = {}
    for s in seeds:
        mine = [r for r in rows if int(r.get("agent_index", 0)) == s]
        for r in mine:
            if r.get("terminated"):
                report.terminated.append((s, r["env_id"], r["scenario"], int(r["seed"])))
                report.failures.append(f"seed {s}: {r['env_id']} {r['scenario']} seed {r['seed']} terminated")
        for t in tasks:
            cells = [r for r in mine if r["task"] == t and not r.get("terminated")]
            if not cells:
                continue
            for metric in dict.fromkeys(("iae", primary_metric(t))):
                ratio = _compare(report, s, t, metric, cells, base, cell_limit)
                logs.setdefault((t, metric), []).append(math.log(ratio) if ratio > 0 else -math.inf)
    for (t, metric), v in logs.items():
        ub = t_upper_bound(v, level)
        report.bounds[(t, metric)] = ub
        if not ub <= 0.0:
            report.failures.append(
                f"{t} {metric}: the {level:.0%} upper bound of the mean log ratio over {len(v)} seeds is "
                f"{ub:+.4f} > 0 (mean {float(np.mean(v)):+.4f})"
            )
    report.ok = not report.failures
    return report


def format_v2(report: NoninferiorityReport, title: str) -> str:
    """A plain-text table of a rule v2 report: worst seed, delta, bound and worst cell per task and metric.

    Parameters
    ----------
    report : NoninferiorityReport
        A report of :func:`check_noninferiority` (every task and metric of its ratios needs a worst cell).
    title : str
        First line of the table.

    Returns
    -------
    str
        The lines (no trailing newline): the title, one row per task and metric (worst seed, its ratio,
        ``1 + delta``, the upper bound of the mean log ratio, the worst cell's ratio), the number of
        terminated episodes, the verdict and up to 20 failures.
    """
    lines = [
        title,
        f"  {'task':9s} {'metric':20s} {'worst seed':>10s} {'ratio':>7s} {'1+delta':>7s} "
        f"{'UB log':>8s} {'worst cell':>10s}",
    ]
    for t, m in sorted({(t, m) for (_, t, m) in report.ratios}):
        s, r = report.worst(t, m)
        lim = 1.0 + report.delta.get(f"{t}/{m}", math.nan)
        ub = report.bounds.get((t, m), math.nan)
        _, cr, _, _ = report.worst_cell(t, m)
        lines.append(f"  {t:9s} {m:20s} {s:>10d} {r:>7.3f} {lim:>7.3f} {ub:>+8.4f} {cr:>10.3f}")
    lines.append(f"  terminated episodes: {len(report.terminated)}")
    lines.append("  PASS (rule v2)" if report.ok else f"  FAIL (rule v2): {len(report.failures)} failures")
    lines.extend(f"    {f}" for f in report.failures[:20])
    return "\n".join(lines)


# ----- the paired null ---------------------------------------------------------------------------
class _Scaled:
    """A built agent whose every action is multiplied by ``factor`` (then clipped to [-1, 1])."""

    def __init__(self, agent: Any, factor: float) -> None:
        self.agent, self.factor = agent, factor

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        action, state = self.agent.predict(obs, state, episode_start, deterministic)
        return np.clip(np.asarray(action, dtype=np.float64) * self.factor, -1.0, 1.0), state


@dataclass(frozen=True)
class PerturbedAgent:
    """A factory (picklable) of the agent ``spec`` with its action multiplied by ``1 + k NULL_STEP``.

    Parameters
    ----------
    spec : str
        A registered agent spec (e.g. ``"adaptive"``, ``"pid:B"``) or saved-agent folder.
    k : int
        The null's "seed": 0 is the agent itself (factor exactly 1).
    step : float
        Relative perturbation per unit of ``k`` [-]. Default :data:`NULL_STEP` (1e-6).
    """

    spec: str
    k: int
    step: float = NULL_STEP

    def __call__(self, env: Any) -> Any:
        """Build the agent for ``env`` (through :func:`dhc_bench.agents.registry.make_agent`)."""
        from dhc_bench.agents.registry import make_agent

        agent = make_agent(self.spec, env)
        return agent if self.k == 0 else _Scaled(agent, 1.0 + self.k * self.step)


def null_cells(suite: Any, draws: int) -> list[list[Any]]:
    """A suite's cells, and ``draws - 1`` redraws of them with every seed moved by :data:`REDRAW_OFFSET`.

    Parameters
    ----------
    suite : Suite
        The suite.
    draws : int
        Number of draws, >= 1; draw ``p`` runs every cell at seed ``seed + p REDRAW_OFFSET`` (draw 0
        is the suite itself). On v1, even a deterministic scenario's episode depends on the seed
        (its sensor noise), so every cell is redrawn.

    Returns
    -------
    list of list of Cell
        One list per draw, in the suite's cell order.
    """
    from dhc_bench.eval.suite import Cell

    if int(draws) < 1:
        raise ValueError(f"draws must be >= 1, got {draws!r}")
    return [[Cell(c.env_id, c.scenario, c.seed + p * REDRAW_OFFSET) for c in suite.cells()] for p in range(draws)]


def _null_chunk(args: tuple[Any, Any, list[tuple[int, int, Any]]]) -> list[tuple[int, int, Any]]:
    from dhc_bench.eval.suite import run_cell

    spec, suite, jobs = args
    return [(k, p, run_cell(PerturbedAgent(spec, k), suite, c).to_dict()) for k, p, c in jobs]


def _null_init() -> None:
    import signal

    from dhc_bench.eval.suite import limit_threads

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_threads()


def run_null(spec: str, suite: Any, n: int, draws: int, workers: int = 2, progress: bool = True) -> np.ndarray:
    """Run ``spec`` perturbed by ``k = 0..n`` on ``draws`` draws of a suite's cells.

    Parameters
    ----------
    spec : str
        The base (a registered agent spec).
    suite : Suite
        The suite.
    n : int
        Number of perturbed "seeds" (k = 1..n); k = 0 is the base itself.
    draws : int
        Draws of the evaluation seeds (:func:`null_cells`).
    workers : int
        Worker processes (1: in this process).
    progress : bool
        Show a progress bar.

    Returns
    -------
    numpy.ndarray of object
        ``(n + 1, draws, cells)`` array of result rows (dicts).
    """
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_all_start_methods, get_context

    from tqdm.auto import tqdm

    grid = null_cells(suite, draws)
    jobs = [(k, p, c) for k in range(n + 1) for p in range(draws) for c in grid[p]]
    index = {(p, c): i for p in range(draws) for i, c in enumerate(grid[p])}
    out = np.empty((n + 1, draws, len(grid[0])), dtype=object)
    bar = tqdm(total=len(jobs), desc=f"null of {spec} on {suite.name}", unit="ep", disable=not progress, leave=False)
    try:
        if workers <= 1:
            done = []
            for job in jobs:
                done.extend(_null_chunk((spec, suite, [job])))
                bar.update()
        else:
            chunks = [jobs[i :: workers * 8] for i in range(workers * 8)]
            method = "fork" if "fork" in get_all_start_methods() else "spawn"
            done = []
            with ProcessPoolExecutor(workers, mp_context=get_context(method), initializer=_null_init) as pool:
                for res in pool.map(_null_chunk, [(spec, suite, c) for c in chunks if c]):
                    done.extend(res)
                    bar.update(len(res))
    finally:
        bar.close()
    from dhc_bench.eval.suite import Cell

    for k, p, row in done:
        out[k, p, index[(p, Cell(row["env_id"], row["scenario"], int(row["seed"])))]] = row
    return out


def null_statistics(
    grid: np.ndarray, resamples: int = 2000, quantile: float = 0.95, rng_seed: int = 0
) -> dict[str, dict[str, Any]]:
    r"""The paired null's statistics per task and metric, from the rows of :func:`run_null`.

    Parameters
    ----------
    grid : numpy.ndarray of object
        ``(n + 1, draws, cells)`` rows: index 0 of the first axis is the base, 1..n its perturbed copies.
    resamples : int
        Redraws of the evaluation seeds by resampling: each redraw picks, for every cell of the suite,
        one of the ``draws`` real draws of that cell (with replacement, independently per cell).
    quantile : float
        The quantile of the worst-of-n ratio that is ``delta`` (default 0.95).
    rng_seed : int
        Seed of the resampling.

    Returns
    -------
    dict
        ``{"task/metric": {...}}`` with ``delta`` (the quantile of worst-of-n, minus 1), the direct
        worst-of-n of each real draw, the per-seed SD of the log ratio, the largest single-cell
        ratio of any perturbed copy, and the number of rule v1 failures of draw 0.

    Notes
    -----
    For a redraw, the perturbed copy k's cost ratio on a task is
    :math:`\rho_k = \sum_c J_{k,c} / \sum_c J_{0,c}` over the task's cells (the paired ratio of the
    means, as the rule computes it), and the worst-of-n is :math:`\max_{k=1..n} \rho_k`.
    """
    n1, draws, _ = grid.shape
    n = n1 - 1
    if n < 1:
        raise ValueError("the null needs at least one perturbed copy (n >= 1)")
    rows0 = list(grid[0, 0])
    tasks = sorted({r["task"] for r in rows0})
    rng = np.random.default_rng(rng_seed)
    out: dict[str, dict[str, Any]] = {}
    for t in tasks:
        idx = [i for i, r in enumerate(rows0) if r["task"] == t]
        for metric in dict.fromkeys(("iae", primary_metric(t))):
            j = np.array([[[_metric(grid[k, p, i], metric) for i in idx] for p in range(draws)] for k in range(n1)])
            term = np.array(
                [[[bool(grid[k, p, i]["terminated"]) for i in idx] for p in range(draws)] for k in range(n1)]
            )
            if term.any():
                raise ValueError(f"the base terminates on {t} under the null: it cannot be its own reference")
            ratios = j[1:].sum(axis=2) / j[0].sum(axis=1)  # (n, draws)
            direct = ratios.max(axis=0)
            pick = rng.integers(draws, size=(resamples, len(idx)))  # a draw per cell per redraw
            cols = np.arange(len(idx))
            num = j[1:][:, pick, cols].sum(axis=2)  # (n, resamples)
            den = j[0][pick, cols].sum(axis=1)
            worst = (num / den).max(axis=0)
            with np.errstate(divide="ignore", invalid="ignore"):
                cell = np.where(j[0] > 0, j[1:] / j[0], np.where(j[1:] == 0, 1.0, np.inf))
            out[f"{t}/{metric}"] = {
                "delta": float(np.quantile(worst, quantile) - 1.0),
                "worst_of_n_per_draw": [float(x) for x in direct],
                "worst_of_n_resampled_median": float(np.median(worst)),
                "log_ratio_sd_per_seed": float(np.mean(np.log(ratios).std(axis=0, ddof=1))),
                "max_cell_ratio": float(cell.max()),
                "v1_failures_draw0": int((ratios[:, 0] > 1.0).sum()),
            }
    return out


def measure_null(
    bases: Sequence[str],
    suites: Sequence[str],
    n: int = 10,
    draws: int = 4,
    resamples: int = 2000,
    workers: int = 2,
    progress: bool = True,
    command: str = "",
    out: str | Path | None = None,
) -> dict[str, Any]:
    """Measure the paired null of every base on every suite; ``delta`` is the max over them.

    Parameters
    ----------
    bases : sequence of str
        Registered agent specs (e.g. ``["pid:B", "adaptive"]``).
    suites : sequence of str
        Suite names; never ``heldout`` (the rule must be fixed before any held-out number is seen).
    n : int
        Perturbed copies per base (the worst-of-n is over them; match the seeds of a spec).
    draws : int
        Real draws of the evaluation seeds (:func:`null_cells`).
    resamples : int
        Redraws by resampling (:func:`null_statistics`).
    workers : int
        Worker processes.
    progress : bool
        Show progress.
    command : str
        The command line, stored with the result.
    out : str or Path, optional
        Written after every base and suite (``"partial": true`` until the last), so that an
        interrupted measurement keeps what it measured.

    Returns
    -------
    dict
        ``delta`` (``{"task/metric": max over bases and suites}``), the per-base and per-suite
        statistics, the suites' hashes, the settings, the date and the CPU time [s].
    """
    import time

    from dhc_bench.eval.suite import get_suite

    if any(get_suite(x).name == "heldout" for x in suites):
        raise ValueError("suites must not include 'heldout': the rule is fixed before any held-out number is seen")
    if int(n) < 2:
        raise ValueError(f"n must be >= 2 perturbed copies, got {n!r}")
    t0, c0 = time.perf_counter(), _cpu()
    per: dict[str, dict[str, Any]] = {}
    resolved = [get_suite(x) for x in suites]
    pairs = [(b, s) for s in resolved for b in bases]
    res: dict[str, Any] = {}
    for i, (b, s) in enumerate(pairs, 1):
        grid = run_null(b, s, n, draws, workers=workers, progress=progress)
        per.setdefault(b, {})[s.name] = null_statistics(grid, resamples=resamples)
        res = _null_result(per, bases, resolved, n, draws, resamples, command, t0, c0)
        if out is not None:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(json.dumps({**res, "partial": i < len(pairs)}, indent=2, sort_keys=True) + "\n")
        if progress:
            print(f"null of {b} on {s.name}: done ({time.perf_counter() - t0:.0f} s so far)", flush=True)
    return res


def _null_result(
    per: dict[str, dict[str, Any]],
    bases: Sequence[str],
    suites: Sequence[Any],
    n: int,
    draws: int,
    resamples: int,
    command: str,
    t0: float,
    c0: float,
) -> dict[str, Any]:
    import time

    by_name = {s.name: s for s in suites}
    done = [(b, by_name[s]) for b in per for s in per[b]]
    keys = sorted({k for b in per.values() for st in b.values() for k in st})
    # clamped at 0: a seed is never held to a ratio below 1
    delta = {k: max(0.0, *(st[k]["delta"] for b in per.values() for st in b.values() if k in st)) for k in keys}
    return {
        "what": "paired null of safety rule v2: each base against itself with its action x (1 + k 1e-6), "
        "k = 1..n, on the same cells; delta = 95th percentile of the worst-of-n per-seed mean cost ratio "
        "minus 1, max over bases and suites",
        "command": command,
        "date": _dt.date.today().isoformat(),
        "bases": list(bases),
        "suites": {s.name: s.hash for s in suites},
        "measured": [f"{b}@{s.name}" for b, s in done],
        "n": int(n),
        "draws": int(draws),
        "redraw_offset": REDRAW_OFFSET,
        "resamples": int(resamples),
        "step": NULL_STEP,
        "quantile": 0.95,
        "episodes": int(sum((n + 1) * draws * len(s.cells()) for _, s in done)),
        "wall_s": round(time.perf_counter() - t0, 1),
        "cpu_s": round(_cpu() - c0, 1),
        "delta": delta,
        "per_base": per,
    }


def _cpu() -> float:
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def add_null_arguments(parser: Any, workers: Any = int) -> Any:
    """Add the arguments of ``dhc-bench safety-null`` to ``parser`` (and set ``func``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("safety-null")``.
    workers : callable
        The argparse ``type`` of ``--workers``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument(
        "--base", nargs="+", default=["pid:B", "adaptive"], help="base agent specs (default: pid:B adaptive)"
    )
    parser.add_argument(
        "--suite", nargs="+", default=["validation"], help="suites, never heldout (default: validation)"
    )
    parser.add_argument("--seeds", type=int, default=10, help="perturbed copies k = 1..N (default: 10)")
    parser.add_argument("--draws", type=int, default=4, help="real draws of the evaluation seeds (default: 4)")
    parser.add_argument("--resamples", type=int, default=2000, help="redraws by resampling (default: 2000)")
    parser.add_argument("--out", default=str(NULL_FILE), help=f"the JSON written (default: {NULL_FILE.name} in train/)")
    parser.add_argument("--workers", type=workers, default=2, help="worker processes, 1 to 64 (default: 2)")
    parser.set_defaults(func=_cmd_null)
    return parser


def _cmd_null(args: Any) -> int:
    import shlex
    import sys

    if args.seeds < 2 or args.draws < 1 or args.resamples < 1:
        raise ValueError("--seeds must be >= 2, --draws >= 1 and --resamples >= 1")
    cmd = "dhc-bench " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    out = Path(args.out)
    res = measure_null(
        args.base, args.suite, args.seeds, args.draws, args.resamples, workers=args.workers, command=cmd, out=out
    )
    print(f"{'metric':28s} {'delta':>8s}   (per base and suite: delta / max cell ratio)")
    for k, v in res["delta"].items():
        parts = [
            f"{b}@{s}: {st[k]['delta']:.4f} / {st[k]['max_cell_ratio']:.3f}"
            for b, per in res["per_base"].items()
            for s, st in per.items()
            if k in st
        ]
        print(f"{k:28s} {v:>8.4f}   " + "; ".join(parts))
    print(f"{res['episodes']} episodes, {res['wall_s']} s wall, {res['cpu_s']} s CPU -> {out}")
    return 0
