r"""One tuning procedure for every model-based controller: the same cells, the same budget, the board's score.

Every model-based baseline and contender is tuned the same way, so that a ranking compares
controllers, not the care their authors took:

* **Tuning cells** (:data:`TUNING_CELLS`): the v1 tasks (step, ramp, triangle) under the friction
  drift scenarios of ``standard`` (``none``, ``warmup``, ``wear``: seeds :data:`TUNING_SEEDS_FIXED`;
  ``random``: seeds :data:`TUNING_SEEDS_RANDOM`). Their seeds are used by no suite: the sensor
  noise of every cell and the friction drawn by ``random`` are draws no suite scores
  (``tests/test_tuning.py`` checks every cell against every suite of
  :data:`dhc_bench.eval.suite.SUITES`). No plant mismatch of ``heldout`` is tuned on.
* **A search space per controller, declared as data** (:data:`SPACES`): for each parameter its
  range, whether it is searched on a log scale, and the controller's default. The spaces, the
  points drawn in them (:func:`configurations`, :func:`local_configurations`) and the factories
  (:data:`FACTORIES`, :data:`REFERENCES`) live in :mod:`dhc_bench.eval.tuning_spaces` and are
  re-exported here: ``pid+ff``, ``privileged``, ``full-information``, and the contenders
  ``adaptive`` (the paper's law), ``adaptive:v1``, ``lqg``, ``arc``.
* **One budget for all** (:data:`DEFAULT_BUDGET` configurations): the default configuration first,
  then the first points of a scrambled Halton sequence (:class:`scipy.stats.qmc.Halton`, seeded) over
  the unit cube, mapped to the ranges. Deterministic: same space, budget and seed, same
  configurations and (the plant and controllers being deterministic) the same record.
* **The objective is the board's own score** on the tuning cells: each cell scored against the
  board's zero (:data:`dhc_bench.eval.scores.BASE_SPEC`) on the same cell
  (:func:`dhc_bench.eval.scores.score_cells`), then the IQM over the ``(task, scenario)`` columns
  (:func:`dhc_bench.eval.stats.iqm` of :meth:`~dhc_bench.eval.stats.ScoreTable.matrix`), the point
  estimate :func:`dhc_bench.eval.scores.aggregate_entry` reports as ``score``. The configuration of
  highest objective is chosen (ties: the earliest, so the default wins a tie).
* **A tuning record** (:class:`TuningRecord`, JSON): the cells, the space, the budget and seed,
  every configuration with its objective and per-task IQMs, the chosen point and the CPU time.

Public API: :func:`tune` ``(factory, space, budget, seed) -> TuningRecord``;
:func:`evaluate_on_suite` (a controller's board scores on a suite against the zero);
:data:`TUNING_CELLS`, :data:`SPACES`, :data:`DEFAULT_BUDGET`. ``dhc-bench tuning
tune pid+ff --out FILE`` tunes a controller of :data:`FACTORIES` and writes its record;
``dhc-bench tuning score oracle`` prints a reference's scores on ``standard`` and
``heldout`` against the zero (:data:`REFERENCES`).

Notes
-----
With the configurations :math:`\theta_0` (the default) and :math:`\theta_1 \dots \theta_{N-1}`
(Halton points :math:`h_i \in [0, 1)^d` mapped per parameter as :math:`\ell + h (u - \ell)`, or
:math:`\ell (u / \ell)^h` on a log scale), the chosen point is

.. math:: \hat\theta = \arg\max_i \; \mathrm{IQM}_{c}\Big(\frac{1}{|S_c|}\sum_{s \in S_c}
          \mathrm{score}(J_{c,s}(\theta_i);\, J_{c,s}(\text{zero}))\Big)

over the columns :math:`c` = (task, scenario) and their seeds :math:`S_c`. A random or
quasi-random search of a fixed budget is the baseline of hyperparameter optimization that
Bergstra and Bengio (2012) showed to match grid search with far fewer trials.

References
----------
.. [1] J. Bergstra, Y. Bengio, "Random Search for Hyper-Parameter Optimization", JMLR 13, 2012.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Any

import dhc_env
from dhc_bench.eval.suite import Cell, Suite, get_suite, run_suite
from dhc_bench.eval.tuning_spaces import (
    ADAPTIVE_TUNED,
    EXACT_SENSING,
    FACTORIES,
    LOCAL_WIDTH,
    REFERENCES,
    SPACES,
    Param,
    check_budget,
    configurations,
    local_configurations,
    parse_space,
)

__all__ = [
    "ADAPTIVE_TUNED",
    "DEFAULT_BUDGET",
    "EXACT_SENSING",
    "FACTORIES",
    "LOCAL_WIDTH",
    "REFERENCES",
    "SPACES",
    "TUNING_CELLS",
    "TUNING_SCENARIOS",
    "TUNING_SEEDS_FIXED",
    "TUNING_SEEDS_RANDOM",
    "TUNING_SUITE",
    "Param",
    "Trial",
    "TuningRecord",
    "add_tuning_arguments",
    "configurations",
    "evaluate_on_suite",
    "exact_variant",
    "local_configurations",
    "parse_space",
    "score_rows",
    "shared_cells",
    "tune",
]

#: The friction drift scenarios tuned on (those of ``standard``; none of ``heldout``'s mismatches).
TUNING_SCENARIOS: tuple[str, ...] = ("none", "warmup", "wear", "random")
#: Seed of the deterministic scenarios (``none``, ``warmup``, ``wear``): a sensor-noise draw no
#: suite uses (the suites run these scenarios at seed 0).
TUNING_SEEDS_FIXED: tuple[int, ...] = (200,)
#: Seeds of ``random`` (friction scales and drifts drawn from the seed): no suite uses 200-205.
TUNING_SEEDS_RANDOM: tuple[int, ...] = tuple(range(200, 206))
#: The suite whose env kwargs the tuning cells run with (v1, the scenarios above); its own
#: :meth:`~dhc_bench.eval.suite.Suite.cells` are *not* the tuning cells (they would run the
#: deterministic scenarios at seed 0, as ``standard`` does): :data:`TUNING_CELLS` are.
TUNING_SUITE: Suite = Suite("tuning", 1, env_ids=dhc_env.V1_IDS, scenarios=TUNING_SCENARIOS)
#: The tuning cells: 3 tasks x (3 deterministic scenarios x 1 seed + ``random`` x 6 seeds) = 27.
TUNING_CELLS: tuple[Cell, ...] = tuple(
    Cell(e, s, seed)
    for e in dhc_env.V1_IDS
    for s in TUNING_SCENARIOS
    for seed in (TUNING_SEEDS_RANDOM if s == "random" else TUNING_SEEDS_FIXED)
)
#: The budget of every controller: configurations evaluated on all the tuning cells (the default first).
DEFAULT_BUDGET: int = 32


def _episode_key(suite: Suite, cell: Cell) -> tuple[str, str, int]:
    kwargs = json.dumps(suite.env_kwargs_for(cell), sort_keys=True, default=str)
    return (cell.env_id, kwargs, int(cell.seed))


def shared_cells(cells: Sequence[Cell], suites: Iterable[Suite]) -> list[Cell]:
    """The tuning cells that some suite also runs: same ID, same env kwargs, same reset seed.

    Parameters
    ----------
    cells : sequence of Cell
        Cells run with :data:`TUNING_SUITE`'s env kwargs.
    suites : iterable of Suite
        The suites to check against (e.g. ``SUITES.values()``).

    Returns
    -------
    list of Cell
        The cells of ``cells`` that are episodes of a suite (empty for :data:`TUNING_CELLS`).
    """
    used = {_episode_key(s, c) for s in suites for c in s.cells()}
    return [c for c in cells if _episode_key(TUNING_SUITE, c) in used]


def score_rows(rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The board's score point estimates of result rows against the zero's rows on the same cells.

    Parameters
    ----------
    rows : sequence of mapping
        Result rows (:meth:`~dhc_bench.eval.suite.CellResult.to_dict`).
    base_rows : sequence of mapping
        The zero's rows on the same cells.

    Returns
    -------
    dict
        ``score`` (IQM over the (task, scenario) columns [-]), ``per_task`` ({task: IQM}),
        ``terminated`` (number of terminated episodes).
    """
    from dhc_bench.eval import stats
    from dhc_bench.eval.scores import score_cells

    cell = score_cells(rows, base_rows)
    table = stats.ScoreTable.from_rows(rows, cell)
    per_task = {t: stats.iqm(table.matrix(table.task_columns(t))) for t in sorted({c[0] for c in table.columns})}
    return {
        "score": stats.iqm(table.matrix()),
        "per_task": per_task,
        "terminated": sum(bool(r.get("terminated")) for r in rows),
    }


@dataclass
class Trial:
    """One configuration of a tuning run and its objective.

    Attributes
    ----------
    index : int
        Position in the run (0: the default).
    params : dict
        The configuration.
    objective : float
        The board's score on the tuning cells [-].
    per_task : dict
        IQM per task [-].
    terminated : int
        Terminated episodes.
    cpu_s : float
        CPU time of its evaluation [s].
    stage : str
        ``"global"`` (the default and Halton points over the whole box) or ``"local"`` (around the
        best of the global stage).
    """

    index: int
    params: dict[str, float]
    objective: float
    per_task: dict[str, float]
    terminated: int
    cpu_s: float
    stage: str = "global"


@dataclass
class TuningRecord:
    """What a tuning run did and found (written as JSON beside the tuned preset).

    Attributes
    ----------
    controller : str
        Name of the controller tuned.
    cells : list
        The tuning cells ``[env_id, scenario, seed]``.
    suite_hash : str
        Hash of :data:`TUNING_SUITE`'s definition (the env kwargs of the cells).
    base : str
        The zero the objective is scored against.
    space : dict
        The search space (data form).
    budget : int
        Configurations evaluated.
    seed : int
        Seed of the search.
    trials : list of Trial
        Every configuration, in order.
    best : int
        Index of the chosen configuration.
    cpu_s : float
        CPU time of the whole run, the zero's cells included [s].
    package_version : str
        ``dhc_env.__version__``.
    exact_sensing : bool
        The controller ran on the exact-sensing variants of the cells (:func:`exact_variant`).
    """

    controller: str
    cells: list[list[Any]]
    suite_hash: str
    base: str
    space: dict[str, dict[str, Any]]
    budget: int
    seed: int
    trials: list[Trial] = field(default_factory=list)
    best: int = 0
    cpu_s: float = 0.0
    package_version: str = dhc_env.__version__
    exact_sensing: bool = False

    @property
    def chosen(self) -> dict[str, float]:
        """The chosen configuration."""
        return dict(self.trials[self.best].params)

    @property
    def default_objective(self) -> float:
        """Objective of the default configuration (trial 0) [-]."""
        return self.trials[0].objective

    def to_dict(self) -> dict[str, Any]:
        """JSON form (with ``chosen`` and its objective spelled out)."""
        d = asdict(self)
        d["chosen"] = self.chosen
        d["chosen_objective"] = self.trials[self.best].objective
        d["default_objective"] = self.default_objective
        return d

    def save(self, path: str | Path) -> Path:
        """Write the record as JSON (indented) and return the path.

        Parameters
        ----------
        path : str or pathlib.Path
            File to write (replaced if it exists); missing parent folders are created.

        Returns
        -------
        pathlib.Path
            ``path``, as a path. The file holds :meth:`to_dict` (the derived ``chosen``,
            ``chosen_objective`` and ``default_objective`` included, for a reader).
        """
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return p

    @classmethod
    def load(cls, path: str | Path) -> TuningRecord:
        """Read a record written by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            A JSON file written by :meth:`save`; its derived fields (``chosen``, ``chosen_objective``,
            ``default_objective``) are dropped and recomputed from the trials.

        Returns
        -------
        TuningRecord
            The record, its ``trials`` as :class:`Trial` objects.

        Raises
        ------
        OSError
            If the file cannot be read.
        ValueError
            If it is not JSON (:class:`json.JSONDecodeError`).
        KeyError, TypeError
            If it has no ``trials``, or fields a record does not have (or lacks required ones).
        """
        d = json.loads(Path(path).read_text())
        for k in ("chosen", "chosen_objective", "default_objective"):
            d.pop(k, None)
        d["trials"] = [Trial(**t) for t in d["trials"]]
        return cls(**d)


def _space_data(params: Mapping[str, Param]) -> dict[str, dict[str, Any]]:
    return {k: asdict(p) for k, p in params.items()}


def _rows(agent: Any, cells: Sequence[Cell], suite: Suite = TUNING_SUITE) -> list[dict[str, Any]]:
    return [r.to_dict() for r in run_suite(agent, suite, workers=1, progress=False, cells=list(cells))]


def exact_variant(suite: Suite) -> Suite:
    """The same cells with exact signals and no actuation delay (``sensing="ideal"``, ``delay=0``).

    The delay is removed from the conditions too (``heldout``'s ``delay_2`` then runs the nominal
    cylinder, ``combined`` its cylinder changes and friction drift): the full-information
    reference has no delay by definition. Every other mismatch of a condition stays.

    Parameters
    ----------
    suite : Suite
        A suite (v1).

    Returns
    -------
    Suite
        A copy with ``sensing="ideal"`` and ``delay=0`` in its env kwargs and its conditions (same
        cells, same names).
    """
    conditions = {k: {**dict(v), "delay": 0} if "delay" in v else dict(v) for k, v in suite.conditions.items()}
    return replace(suite, env_kwargs={**dict(suite.env_kwargs), "sensing": "ideal", "delay": 0}, conditions=conditions)


def _evaluate(
    factory: Callable[..., Any],
    params: Mapping[str, float],
    cells: Sequence[Cell],
    base_rows: Sequence[Any],
    exact: bool = False,
) -> tuple[dict[str, Any], float]:
    t0 = time.process_time()
    rows = _rows(partial(factory, **params), cells, exact_variant(TUNING_SUITE) if exact else TUNING_SUITE)
    return score_rows(rows, base_rows), time.process_time() - t0


def _evaluate_job(args: tuple[Callable[..., Any], dict[str, float], list[Cell], list[Any], bool]) -> tuple[dict, float]:
    from dhc_bench.eval.suite import limit_threads

    limit_threads()
    return _evaluate(*args)


def tune(
    factory: Callable[..., Any],
    space: Mapping[str, Any] | str,
    budget: int = DEFAULT_BUDGET,
    seed: int = 0,
    name: str | None = None,
    cells: Sequence[Cell] = TUNING_CELLS,
    workers: int = 1,
    progress: bool = True,
    exact_sensing: bool = False,
) -> TuningRecord:
    """Tune a controller by the benchmark's one procedure and return the record.

    Parameters
    ----------
    factory : callable
        ``factory(env, **params) -> agent`` (an object with SB3's ``predict``), e.g. a controller
        class; with ``workers > 1`` it must be picklable (a module-level class or function).
    space : mapping or str
        The search space (:func:`parse_space`; a name of :data:`SPACES`); its keys are the
        factory's keyword arguments.
    budget : int
        Configurations evaluated, the default first; default :data:`DEFAULT_BUDGET`, the same for
        every controller on the board.
    seed : int
        Seed of the quasi-random search (deterministic).
    name : str, optional
        The controller's name in the record (default the factory's ``__name__``).
    cells : sequence of Cell
        The cells (default :data:`TUNING_CELLS`; a subset only for tests).
    workers : int
        Processes evaluating configurations (>= 1; fork where the platform has it).
    progress : bool
        One line per configuration on stderr.
    exact_sensing : bool
        Run the controller on the exact-sensing variants of the cells (:func:`exact_variant`),
        scored against the zero on the realistic cells: for the full-information reference only.

    Returns
    -------
    TuningRecord
        Every configuration with its objective, the chosen one (highest objective, earliest on a
        tie) and the CPU time.
    """
    from dhc_bench.eval.scores import BASE_SPEC

    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    params = parse_space(space)
    n_total = check_budget(budget)
    n_global = (n_total + 1) // 2
    cells = list(cells)
    label = name or getattr(factory, "__name__", type(factory).__name__)
    t0 = time.process_time()
    base_rows = _rows(BASE_SPEC, cells)
    base_cpu = time.process_time() - t0
    if progress:
        head = f"tune {label}: {n_total} configurations ({n_global} global, {n_total - n_global} local)"
        head += f" x {len(cells)} cells"
        print(f"{head}, zero {BASE_SPEC!r} ({base_cpu:.1f} CPU-s)", file=sys.stderr, flush=True)
    record = TuningRecord(
        controller=str(label),
        cells=[[c.env_id, c.scenario, c.seed] for c in cells],
        suite_hash=TUNING_SUITE.hash,
        base=BASE_SPEC,
        space=_space_data(params),
        budget=n_total,
        seed=int(seed),
        exact_sensing=bool(exact_sensing),
    )
    pool = None
    if workers > 1:
        method = "fork" if "fork" in get_all_start_methods() else "spawn"
        pool = ProcessPoolExecutor(workers, mp_context=get_context(method))
    best = -math.inf
    try:
        stages = [("global", n_global), ("local", n_total - n_global)]
        for stage, n in stages:
            if n == 0:
                continue
            if stage == "global":
                configs = configurations(params, n, seed)
            else:
                configs = local_configurations(params, record.chosen, n, seed)
            jobs = [(factory, c, cells, base_rows, exact_sensing) for c in configs]
            results = map(lambda j: _evaluate(*j), jobs) if pool is None else pool.map(_evaluate_job, jobs)
            for cfg, (res, cpu) in zip(configs, results, strict=True):
                i = len(record.trials)
                trial = Trial(i, dict(cfg), float(res["score"]), res["per_task"], int(res["terminated"]), cpu, stage)
                record.trials.append(trial)
                if trial.objective > best:
                    best, record.best = trial.objective, i
                if progress:
                    shown = " ".join(f"{k}={v:.3g}" for k, v in trial.params.items())
                    line = f"  [{i + 1}/{n_total} {stage}] {trial.objective:+7.2f}  best {best:+7.2f}  {shown}"
                    print(line, file=sys.stderr, flush=True)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    record.cpu_s = base_cpu + sum(t.cpu_s for t in record.trials)
    return record


def evaluate_on_suite(
    agent: Any, suite: str | Suite = "standard", exact_sensing: bool = False, progress: bool = True
) -> dict[str, Any]:
    """A controller's board scores on a suite, against the zero's rows on the same cells.

    The scores are what :func:`dhc_bench.board.submission.score_results` gives an entry (the
    stratified bootstrap of :func:`dhc_bench.eval.scores.aggregate_entry`): the overall IQM with its
    95 % interval and the same per task.

    Parameters
    ----------
    agent : str, object with ``predict``, or callable
        What :func:`~dhc_bench.eval.suite.run_suite` runs (a factory is called with each cell's env).
    suite : str or Suite
        The suite.
    exact_sensing : bool
        Run the agent on the suite's cells with exact signals and no delay (:func:`exact_variant`),
        scored against the zero's rows on the realistic cells (same keys): the full-information
        reference.
    progress : bool
        Progress bars on stderr.

    Returns
    -------
    dict
        ``score``, ``ci``, ``per_task`` ({task: {"iqm", "ci"}}), ``terminated``, ``rows`` (the
        agent's result rows).
    """
    from dhc_bench.eval.scores import aggregate_entry, base_spec

    s = get_suite(suite)
    base_rows = [r.to_dict() for r in run_suite(base_spec(s), s, progress=progress)]
    run_on = exact_variant(s) if exact_sensing else s
    rows = [r.to_dict() for r in run_suite(agent, run_on, workers=1, progress=progress, cells=s.cells())]
    agg = aggregate_entry(rows, base_rows)
    return {
        "score": agg["score"],
        "ci": agg["ci"],
        "per_task": agg["per_task"],
        "terminated": sum(bool(r["terminated"]) for r in rows),
        "rows": rows,
    }


def _print_rebased(suite: str) -> None:
    """Print every reference's score on ``suite`` against today's zero and against the tuned zero."""
    from dhc_bench.eval.scores import BASE_SPEC, COST_COMPONENTS, aggregate_entry, score_cell

    s = get_suite(suite)
    rows = {"pid+ff": [r.to_dict() for r in run_suite(BASE_SPEC, s, workers=1, progress=False)]}
    for name in ("pid+ff:tuned", "oracle", "privileged"):
        rows[name] = [r.to_dict() for r in run_suite(REFERENCES[name][0], s, progress=False)]
    rows["pid:B"] = [r.to_dict() for r in run_suite("pid:B", s, workers=1, progress=False)]
    rows["perfect tracker"] = [
        {**r, "metrics": dict.fromkeys(r["metrics"], 0.0), "terminated": False} for r in rows["pid+ff"]
    ]
    for zero in ("pid+ff", "pid+ff:tuned"):
        base = rows[zero]
        capped = sum(len(score_cell(r["task"], r["metrics"], r["metrics"]).capped) for r in base)
        n_costs = sum(len(COST_COMPONENTS[r["task"]]) for r in base)
        print(f"zero = {zero} on {suite}: capped cost-cells {capped}/{n_costs}")
        for name, rr in rows.items():
            agg = aggregate_entry(rr, base)
            tasks = " / ".join(f"{t} {v['iqm']:+.1f}" for t, v in agg["per_task"].items())
            print(f"  {name:16s} {agg['score']:+6.1f} [{agg['ci'][0]:+.1f}, {agg['ci'][1]:+.1f}]  {tasks}", flush=True)


def add_tuning_arguments(parser: argparse.ArgumentParser, workers: Any = int) -> argparse.ArgumentParser:
    """Add the actions of ``dhc-bench tuning {tune,score,zero}`` to ``parser`` (and set ``func``).

    ``tune NAME --out FILE`` tunes a controller of :data:`FACTORIES` and writes its record;
    ``score NAME [--suite S ...]`` prints the board's scores of a controller of :data:`REFERENCES`
    against the zero (overall and per task, IQM with its 95 % interval); ``zero [--suite S]``
    prints the references' scores against today's zero and against the tuned one (what changing
    the zero would move).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("tuning")``.
    workers : callable
        The argparse ``type`` of ``--workers`` (the command line passes its range check).

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    sub = parser.add_subparsers(dest="tuning_action", required=True, metavar="ACTION")
    t = sub.add_parser("tune", help="tune a controller on the tuning cells and write its record")
    t.add_argument("name", choices=sorted(FACTORIES))
    t.add_argument(
        "--budget", type=int, default=DEFAULT_BUDGET, help=f"configurations tried (default: {DEFAULT_BUDGET})"
    )
    t.add_argument("--seed", type=int, default=0, help="the search's seed (default: 0)")
    t.add_argument("--workers", type=workers, default=1, help="worker processes (default: 1)")
    t.add_argument("--out", type=Path, required=True, help="the record's JSON file")
    sc = sub.add_parser("score", help="score a reference on suites against the zero")
    sc.add_argument("name", choices=sorted(REFERENCES))
    sc.add_argument("--suite", nargs="+", default=["standard", "heldout"], help="suites (default: standard heldout)")
    z = sub.add_parser("zero", help="score the references against today's zero and against the tuned zero")
    z.add_argument("--suite", default="standard", help="suite (default: standard)")
    parser.set_defaults(func=_cmd_tuning)
    return parser


def _cmd_tuning(a: argparse.Namespace) -> int:
    if a.tuning_action == "zero":
        _print_rebased(a.suite)
        return 0
    if a.tuning_action == "tune":
        exact = a.name in EXACT_SENSING
        rec = tune(FACTORIES[a.name], a.name, a.budget, a.seed, name=a.name, workers=a.workers, exact_sensing=exact)
        rec.save(a.out)
        best = rec.trials[rec.best]
        found = f"chosen {best.params} objective {best.objective:+.2f} (default {rec.default_objective:+.2f})"
        print(f"{a.name}: {found}; {rec.cpu_s:.0f} CPU-s -> {a.out}")
        return 0
    factory, exact = REFERENCES[a.name]
    for suite in a.suite:
        t0 = time.process_time()
        res = evaluate_on_suite(factory, suite, exact_sensing=exact, progress=False)
        tasks = "  ".join(
            f"{k} {v['iqm']:+.1f} [{v['ci'][0]:+.1f}, {v['ci'][1]:+.1f}]" for k, v in res["per_task"].items()
        )
        where = f"{a.name} on {suite}" + (" (exact sensing, no delay)" if exact else "")
        overall = f"{res['score']:+.1f} [{res['ci'][0]:+.1f}, {res['ci'][1]:+.1f}]"
        cpu = time.process_time() - t0
        print(f"{where}: {overall}  {tasks}  terminated {res['terminated']}  ({cpu:.0f} CPU-s)", flush=True)
    return 0
