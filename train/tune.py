"""Hyperparameter studies of a training recipe: ``dhc-bench tune SPACE.yml`` on Optuna.

A *space file* (YAML, beside the sweep files: ``train/sweeps/tune_*.yml``) names a recipe (a sweep
spec without seeds), the hyperparameters to search with their ranges, the budget (trials x agent
steps) and the objective; ``dhc-bench tune`` runs the study and writes its best configuration as
a sweep file that ``dhc-bench sweep`` trains at 10 or more seeds::

    name: tune-ppo-residual-pid          # the study's name (and folder, {out}/{name}/)
    budget:
      trials: 24                         # trials of the study (--n-trials overrides)
      timesteps: 100000                  # agent steps of every trial
      reports: 4                         # the trial trains in this many chunks; pruned between them
    recipe:                              # what a trial trains: a sweep spec without seeds
      algo: ppo
      base: pid
      task: DHC-Tracking-v1
      drift: randomized
      set: {env_kwargs.delay: [1, 2]}
    seed: 0                              # the training seed of every trial
    sampler: {seed: 0, n_startup_trials: 8}        # TPE (optuna.samplers.TPESampler)
    pruner: {n_startup_trials: 4, n_warmup_steps: 0}   # median (optuna.pruners.MedianPruner)
    objective:                           # the validation suite only (never standard or heldout)
      suite: validation
      intermediate: {scenarios: [box_soft, randomized], seeds: [100]}
    space:                               # dotted keys of the run configuration (as --set)
      model.learning_rate: {distribution: float, low: 3.0e-5, high: 1.0e-3, log: true}
      model.n_epochs: {distribution: int, low: 3, high: 20}
      model.policy_kwargs.net_arch: {distribution: categorical, choices: [[64, 64], [128, 128]]}
    start: [{model.learning_rate: 3.0e-4, model.n_epochs: 10}]  # optional: trials run first
    best: {seeds: 10}                    # the sweep file of the best configuration

:func:`load_space` reads and checks it (one line naming the field for an unknown parameter, a
``low`` above its ``high``, an unknown distribution, an objective on another suite).

The study
---------
* **Sampler and pruner.** Optuna's TPE sampler, seeded, and its median pruner. A trial trains in
  ``reports`` chunks of ``timesteps / reports`` agent steps (one ``learn()``, a callback between
  chunks); after each chunk but the last its policy is scored on the *intermediate* cells and the
  value reported (``trial.report``, step = agent steps); a pruned trial stops at once. After the
  last chunk the exported agent is scored on the objective's cells: its value.
* **The objective** is the board's score on the ``validation`` suite (:data:`OBJECTIVE_SUITE`):
  every cell scored against the board's zero (``pid+ff``) on the same cell, then the IQM over the
  (task, scenario) columns (:func:`dhc_bench.eval.tuning.score_rows`, the point estimate the
  leaderboard reports as ``score``); higher is better. ``standard`` and ``heldout`` are test
  suites: :func:`check_tuning_cells` refuses them (and any cell they share) wherever cells are
  chosen or run. The intermediate cells default to :data:`DEFAULT_INTERMEDIATE` (6 of the 39
  cells: the soft corner of the training box and one draw of the training scenario, per task).
* **Determinism.** Trials are asked in batches of ``--batch`` (default: the number of workers),
  run as tasks of the sweep engines (:mod:`dhc_bench.train.engines`: local processes, or Dask with
  ``--engine dask``), and told in trial-number order once the whole batch has finished. Each ask
  uses a TPE sampler seeded from the study's seed and the trial's place in the study, and the
  pruner decides against the trials completed before the batch started (the task runs it on a
  copy of their intermediate values). A trial is thus a function of the study's file, its seed,
  the batch size and its place: local and Dask give the same trials, and a study stopped and
  resumed gives the trials an uninterrupted one gives.
* **Storage.** Optuna's ``JournalStorage`` on a file (``{out}/{name}/journal.log`` unless
  ``--storage``), or an RDB URL (``--storage sqlite:///tune.db``, ``postgresql://...``).
  Re-running the command continues the study toward its number of trials (``--resume`` insists
  that it exists). Several drivers may share one storage (e.g. one per machine): each asks and
  tells its own batches. The file that made a study is fingerprinted in the study; a changed
  file is refused (give another ``name`` instead).
* **Folders.** Trial ``n`` trains under ``{out}/{name}/trials/{n:04d}/``; a pruned, failed or
  interrupted trial's folder is removed. An interrupted trial (Ctrl-C, or a driver that died on
  this host) is marked failed and its parameters queued again, so a rerun retries it; it does not
  count toward the number of trials.
* **The best configuration** is written as a sweep file (``{out}/{name}/best_sweep.yml`` unless
  ``--best``), checked with :func:`dhc_bench.train.sweep_plan.plan_runs` before it is written.

Optuna is an optional extra (``pip install -e .[tune]``), imported only when a study runs.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.agents import schema
from dhc_bench.train import config as _config
from dhc_bench.train import engines as _engines
from dhc_bench.train import sweep_plan as _plan

__all__ = [
    "DEFAULT_INTERMEDIATE",
    "DISTRIBUTIONS",
    "NO_OPTUNA",
    "OBJECTIVE_SUITE",
    "TEST_SUITES",
    "Param",
    "StudyResult",
    "TuneSpec",
    "add_tune_arguments",
    "best_sweep",
    "check_tuning_cells",
    "load_space",
    "objective_cells",
    "run_study",
    "run_trial",
    "shared_episodes",
    "trial_config",
]

#: The one suite a study may be scored on.
OBJECTIVE_SUITE: str = "validation"
#: The test suites: never part of tuning (:func:`check_tuning_cells`).
TEST_SUITES: tuple[str, ...] = ("standard", "heldout")
#: The distributions of a searched parameter.
DISTRIBUTIONS: tuple[str, ...] = ("float", "int", "categorical")
#: The intermediate cells when the file does not choose them: per task, the soft corner of the
#: training box (every hydraulic field at its soft end, 2 periods of delay) and the training
#: scenario on the first validation seed (6 of the 39 cells).
DEFAULT_INTERMEDIATE: dict[str, Any] = {"scenarios": ["box_soft", "randomized"], "seeds": [100]}
#: The one line said when Optuna is missing.
NO_OPTUNA: str = "dhc-bench tune needs Optuna: pip install -e .[tune] (or pip install 'dhc-bench[tune]')"
#: Keys a space may not search: the study sets them (``seed``, the budget) or they do not change
#: what a run computes.
_STUDY_KEYS: tuple[str, ...] = ("seed", "algo", "task", "base", "drift", "n_timesteps")
_EXECUTION_ONLY: tuple[str, ...] = ("progress_bar", "vec", "checkpoint_freq", "eval")
#: Overrides of every trial's run (not of the best configuration's): no held-out drift evaluation
#: of the run itself (the study scores on validation), no checkpoints, no progress bar. Neither
#: changes the trained weights.
TRIAL_SET: dict[str, Any] = {"eval.scenarios": [], "checkpoint_freq": 0, "progress_bar": False}
_NAME = r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}"
MAX_TRIALS: int = 10_000
MAX_REPORTS: int = 100
MIN_BEST_SEEDS: int = 10


# ----- the space file ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """One searched hyperparameter.

    Attributes
    ----------
    key : str
        Dotted key of the run configuration (as ``dhc-bench train --set KEY=VALUE``).
    distribution : {"float", "int", "categorical"}
        How it is drawn.
    low, high : float or int or None
        The range (``float``, ``int``), ``low < high``; both > 0 with ``log``.
    log : bool
        Drawn on a log scale.
    step : float or int or None
        Discretization step of the range.
    choices : tuple or None
        The values (``categorical``): scalars, or lists (e.g. ``net_arch``), at least two.
    """

    key: str
    distribution: str
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Any, ...] | None = None

    @property
    def encoded(self) -> bool:
        """Whether the choices are stored in Optuna as JSON text (some are lists or mappings)."""
        return self.choices is not None and any(isinstance(c, (list, dict)) for c in self.choices)

    def to_optuna(self) -> Any:
        """The Optuna distribution (``optuna`` imported here)."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

        if self.distribution == "float":
            return FloatDistribution(float(self.low), float(self.high), log=self.log, step=self.step)  # type: ignore[arg-type]
        if self.distribution == "int":
            return IntDistribution(int(self.low), int(self.high), log=self.log, step=int(self.step or 1))  # type: ignore[arg-type]
        assert self.choices is not None
        return CategoricalDistribution([self.encode(c) for c in self.choices])

    def encode(self, value: Any) -> Any:
        """A value as Optuna stores it (JSON text for the choices of an encoded categorical)."""
        return json.dumps(value, separators=(",", ":")) if self.encoded else value

    def decode(self, value: Any) -> Any:
        """A value as Optuna stores it, back to the configuration's value."""
        if self.encoded:
            return json.loads(value)
        if self.distribution == "int":
            return int(value)
        if self.distribution == "float":
            return float(value)
        return value

    def to_dict(self) -> dict[str, Any]:
        """JSON form (as in the file)."""
        out: dict[str, Any] = {"distribution": self.distribution}
        if self.choices is not None:
            out["choices"] = list(self.choices)
        else:
            out.update(low=self.low, high=self.high, log=self.log)
            if self.step is not None:
                out["step"] = self.step
        return out


@dataclass(frozen=True)
class TuneSpec:
    """A space file, checked (:func:`load_space`).

    Attributes
    ----------
    name : str
        The study's name.
    path : Path
        The file.
    n_trials : int
        Trials of the study.
    timesteps : int
        Agent steps of every trial.
    reports : int
        Chunks of a trial (``reports - 1`` intermediate reports, then the objective).
    recipe : dict
        The sweep spec trained (``algo``, ``base``, ``task``, ``drift``, ``hyperparams``, ``set``).
    seed : int
        Training seed of every trial.
    sampler, pruner : dict
        Keyword arguments of ``TPESampler`` (``seed``, ``n_startup_trials``) and ``MedianPruner``.
    objective : dict
        ``suite`` and the cell filters (``tasks``, ``scenarios``, ``seeds``, ``intermediate``).
    space : dict of str to Param
        The searched parameters, in file order.
    start : list of dict
        Parameters of the trials run first (enqueued when the study is created).
    best : dict
        ``seeds``, ``name``, ``timesteps``, ``out`` of the best configuration's sweep file.
    """

    name: str
    path: Path
    n_trials: int
    timesteps: int
    reports: int
    recipe: dict[str, Any]
    seed: int
    sampler: dict[str, Any]
    pruner: dict[str, Any]
    objective: dict[str, Any]
    space: dict[str, Param]
    start: list[dict[str, Any]] = field(default_factory=list)
    best: dict[str, Any] = field(default_factory=dict)

    @property
    def report_steps(self) -> list[int]:
        """The agent steps after which a trial reports an intermediate value (``reports - 1`` of them)."""
        return [self.timesteps * k // self.reports for k in range(1, self.reports)]

    def fingerprint(self) -> str:
        """SHA-256 (16 hex digits) of everything that decides a trial's result (not ``n_trials``)."""
        data = {
            "recipe": self.recipe,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "reports": self.reports,
            "sampler": self.sampler,
            "pruner": self.pruner,
            "objective": self.objective,
            "space": {k: p.to_dict() for k, p in self.space.items()},
            "start": self.start,
        }
        blob = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def budget_line(self) -> str:
        """The budget in one line: trials x agent steps, and the evaluation per trial."""
        final, inter = objective_cells(self.objective)
        n_out = len(objective_cells(self.objective, keep_shared=True)[0]) - len(final)
        total = self.n_trials * self.timesteps
        return (
            f"budget: {self.n_trials} trials x {self.timesteps:,} agent steps = {total:,} agent steps "
            f"(at most); {self.reports - 1} intermediate report(s) per trial on {len(inter)} validation cells, "
            f"objective on {len(final)} validation cells"
            + (f" ({n_out} left out: episodes of a test suite too)" if n_out else "")
        )


def _positive_int(lo: int, hi: int, required: bool = True) -> schema.Field:
    return schema.integer(lo, hi, required=required)


def _space_file_schema() -> schema.Field:
    cell_filter = {
        "tasks": schema.array(schema.string(), min_items=1, required=False),
        "scenarios": schema.array(schema.string(), min_items=1, required=False),
        "seeds": schema.array(schema.integer(0, _config.MAX_SEED), min_items=1, required=False),
    }
    return schema.mapping(
        {
            "name": schema.string(pattern=_NAME),
            "budget": schema.mapping(
                {
                    "trials": _positive_int(1, MAX_TRIALS),
                    "timesteps": _positive_int(1, _config.MAX_TIMESTEPS),
                    "reports": _positive_int(1, MAX_REPORTS, required=False),
                }
            ),
            "recipe": schema.mapping(
                {
                    "algo": schema.string(choices=_config.ALGOS),
                    "base": schema.string(choices=_config.BASES, required=False),
                    "task": schema.string(required=False),
                    "drift": schema.string(required=False),
                    "hyperparams": schema.string(required=False, nullable=True),
                    "set": schema.mapping(extra=True, required=False),
                }
            ),
            "seed": schema.integer(0, _config.MAX_SEED, required=False),
            "sampler": schema.mapping(
                {
                    "seed": schema.integer(0, _config.MAX_SEED, required=False),
                    "n_startup_trials": schema.integer(0, MAX_TRIALS, required=False),
                },
                required=False,
            ),
            "pruner": schema.mapping(
                {
                    "n_startup_trials": schema.integer(0, MAX_TRIALS, required=False),
                    "n_warmup_steps": schema.integer(0, _config.MAX_TIMESTEPS, required=False),
                    "interval_steps": schema.integer(1, _config.MAX_TIMESTEPS, required=False),
                    "n_min_trials": schema.integer(1, MAX_TRIALS, required=False),
                },
                required=False,
            ),
            "objective": schema.mapping(
                {
                    "suite": schema.string(required=False),
                    **cell_filter,
                    "intermediate": schema.mapping(cell_filter, required=False),
                },
                required=False,
            ),
            "space": schema.mapping(extra=True),
            "start": schema.array(schema.mapping(extra=True), required=False),
            "best": schema.mapping(
                {
                    "seeds": schema.integer(MIN_BEST_SEEDS, _plan.MAX_SEEDS, required=False),
                    "name": schema.string(pattern=_NAME, required=False),
                    "timesteps": schema.integer(1, _config.MAX_TIMESTEPS, required=False),
                    "out": schema.string(required=False),
                },
                required=False,
            ),
        }
    )


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _parse_param(where: str, key: Any, raw: Any) -> Param:
    """One entry of ``space``, checked; errors name ``space.KEY`` and the bad field."""
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise schema.fail(where, f"space.{key}", "must be a dotted key of the run configuration, e.g. model.gamma")
    name = f"space.{key}"
    top = key.split(".")[0]
    if key in _STUDY_KEYS or top in _STUDY_KEYS:
        raise schema.fail(where, name, "is set by the study (seed, budget, recipe), not searched")
    if top in _EXECUTION_ONLY:
        raise schema.fail(where, name, "does not change what a run computes; search a hyperparameter")
    if not isinstance(raw, dict):
        raise schema.fail(where, name, f"must be a mapping with a 'distribution' ({', '.join(DISTRIBUTIONS)})")
    dist = raw.get("distribution")
    if dist not in DISTRIBUTIONS:
        raise schema.fail(where, f"{name}.distribution", f"must be one of {list(DISTRIBUTIONS)}, got {dist!r}")
    allowed = {"distribution", "choices"} if dist == "categorical" else {"distribution", "low", "high", "log", "step"}
    for k in raw:
        if k not in allowed:
            raise schema.fail(
                where, f"{name}.{k}", f"is not a field of a {dist} distribution (allowed: {sorted(allowed)})"
            )
    if dist == "categorical":
        return _parse_choices(where, key, raw)
    return _parse_range(where, key, dist, raw)


def _parse_choices(where: str, key: str, raw: Mapping[str, Any]) -> Param:
    name = f"space.{key}"
    choices = raw.get("choices")
    if not isinstance(choices, list) or len(choices) < 2:
        raise schema.fail(where, f"{name}.choices", f"must list at least two values, got {choices!r}")
    texts = [json.dumps(c, sort_keys=True) for c in choices]
    if len(set(texts)) != len(texts):
        raise schema.fail(where, f"{name}.choices", f"must be distinct, got {choices!r}")
    return Param(key, "categorical", choices=tuple(choices))


def _parse_range(where: str, key: str, dist: str, raw: Mapping[str, Any]) -> Param:
    name = f"space.{key}"
    num = _is_int if dist == "int" else _is_num
    kind = "an integer" if dist == "int" else "a finite number"
    for k in ("low", "high"):
        if k not in raw:
            raise schema.fail(where, f"{name}.{k}", "is required")
        if not num(raw[k]):
            raise schema.fail(where, f"{name}.{k}", f"must be {kind}, got {raw[k]!r}")
    low, high = raw["low"], raw["high"]
    if not low < high:
        raise schema.fail(where, name, f"low ({low!r}) must be below high ({high!r})")
    log = raw.get("log", False)
    if not isinstance(log, bool):
        raise schema.fail(where, f"{name}.log", f"must be true or false, got {log!r}")
    if log and low <= 0:
        raise schema.fail(where, f"{name}.low", f"must be > 0 on a log scale, got {low!r}")
    step = raw.get("step")
    if step is not None:
        if not num(step) or step <= 0:
            raise schema.fail(where, f"{name}.step", f"must be {kind} > 0, got {step!r}")
        if log:
            raise schema.fail(where, f"{name}.step", "cannot be combined with log: true")
    return Param(key, dist, low, high, log, step)


def _filter_values(where: str, name: str, values: Any, allowed: Sequence[Any]) -> None:
    for v in values:
        if v not in allowed:
            raise schema.fail(where, name, f"{v!r} is not in the {OBJECTIVE_SUITE} suite (allowed: {list(allowed)})")


def _check_objective(where: str, objective: Mapping[str, Any]) -> None:
    suite = objective.get("suite", OBJECTIVE_SUITE)
    if suite in TEST_SUITES:
        raise schema.fail(
            where,
            "objective.suite",
            f"{suite!r} is a test suite and never enters tuning; a study is scored on {OBJECTIVE_SUITE!r} only",
        )
    if suite != OBJECTIVE_SUITE:
        raise schema.fail(
            where, "objective.suite", f"must be {OBJECTIVE_SUITE!r} (the only tuning suite), got {suite!r}"
        )
    from dhc_bench.eval.suite import get_suite

    s = get_suite(OBJECTIVE_SUITE)
    tasks = sorted({c.task for c in s.cells()})
    for prefix, block in (("objective", objective), ("objective.intermediate", objective.get("intermediate") or {})):
        _filter_values(where, f"{prefix}.tasks", block.get("tasks") or (), tasks)
        _filter_values(where, f"{prefix}.scenarios", block.get("scenarios") or (), s.scenarios)
        _filter_values(where, f"{prefix}.seeds", block.get("seeds") or (), s.random_seeds)
    final, inter = objective_cells(objective)
    if not final:
        raise schema.fail(where, "objective", "selects no validation cell that is not also an episode of a test suite")
    if not inter:
        raise schema.fail(where, "objective.intermediate", "selects no cell of the validation suite")


def _select(cells: Sequence[Any], block: Mapping[str, Any], seeded: Any) -> list[Any]:
    tasks, scens, seeds = block.get("tasks"), block.get("scenarios"), block.get("seeds")
    out = []
    for c in cells:
        if tasks and c.task not in tasks:
            continue
        if scens and c.scenario not in scens:
            continue
        if seeds and seeded(c.scenario) and c.seed not in seeds:
            continue
        out.append(c)
    return out


def objective_cells(objective: Mapping[str, Any], keep_shared: bool = False) -> tuple[list[Any], list[Any]]:
    """The cells of a study's objective and of its intermediate reports, in the suite's order.

    Parameters
    ----------
    objective : mapping
        The file's ``objective`` block: ``suite`` (must be ``validation``), and filters ``tasks``,
        ``scenarios`` and ``seeds`` (the seeds of the seeded scenarios; default: all), the same
        under ``intermediate`` (default :data:`DEFAULT_INTERMEDIATE`), which only narrows the
        objective's cells.
    keep_shared : bool
        Keep the cells that are episodes of a test suite too (only to count them: they are refused
        when run).

    Returns
    -------
    tuple of list of Cell
        ``(objective cells, intermediate cells)``, both checked by :func:`check_tuning_cells`.
        The validation cells that are also episodes of a test suite (:func:`shared_episodes`) are
        left out (unless ``keep_shared``).
    """
    from dhc_bench.eval.suite import get_suite

    suite = objective.get("suite", OBJECTIVE_SUITE)
    check_tuning_cells(suite, [])
    s = get_suite(OBJECTIVE_SUITE)

    def seeded(scen: str) -> bool:
        return len(s.seeds_for(scen)) > 1

    shared = set() if keep_shared else set(shared_episodes())
    final = [c for c in _select(s.cells(), objective, seeded) if c not in shared]
    inter = _select(final, objective.get("intermediate") or DEFAULT_INTERMEDIATE, seeded)
    if keep_shared:
        return final, inter
    check_tuning_cells(suite, final)
    check_tuning_cells(suite, inter)
    return final, inter


def shared_episodes() -> list[Any]:
    """The cells of ``validation`` that are also episodes of a test suite (same ID, env kwargs and seed).

    ``face_delay`` (2 periods of delay, no drift, seed 0) is the same episode as ``heldout``'s
    ``delay_2``, task by task: tuning leaves these cells out.

    Returns
    -------
    list of Cell
        Those cells, in the suite's order.
    """
    from dhc_bench.eval.suite import SUITES

    v = SUITES[OBJECTIVE_SUITE]
    tests = {_episode_key(SUITES[t], c) for t in TEST_SUITES for c in SUITES[t].cells()}
    return [c for c in v.cells() if _episode_key(v, c) in tests]


def _episode_key(suite: Any, cell: Any) -> tuple[str, str, int]:
    return (cell.env_id, json.dumps(suite.env_kwargs_for(cell), sort_keys=True, default=str), int(cell.seed))


def check_tuning_cells(suite: Any, cells: Sequence[Any]) -> None:
    """Refuse anything but cells of the ``validation`` suite (the hard check that keeps the test suites out).

    Parameters
    ----------
    suite : str or Suite
        The suite the cells are run on: must be ``validation`` (by name and definition hash).
    cells : sequence of Cell
        The cells: each must be a cell of ``validation`` and no episode of ``standard`` or
        ``heldout`` (same ID, env kwargs and seed).

    Raises
    ------
    ValueError
        One line: a test suite (``standard``, ``heldout``), another suite, or a cell not of
        ``validation`` or shared with a test suite.
    """
    from dhc_bench.eval.suite import SUITES, Suite, get_suite

    name = suite.name if isinstance(suite, Suite) else str(suite)
    if name in TEST_SUITES or (isinstance(suite, Suite) and suite.hash in {SUITES[t].hash for t in TEST_SUITES}):
        raise ValueError(
            f"tuning objective on suite {name!r}: {', '.join(TEST_SUITES)} are test suites and never enter tuning; "
            f"a study is scored on {OBJECTIVE_SUITE!r} only"
        )
    v = get_suite(OBJECTIVE_SUITE)
    if name != OBJECTIVE_SUITE or (isinstance(suite, Suite) and suite.hash != v.hash):
        raise ValueError(f"tuning objective on suite {name!r}: a study is scored on {OBJECTIVE_SUITE!r} only")
    mine = set(v.cells())
    tests = {_episode_key(SUITES[t], c) for t in TEST_SUITES for c in SUITES[t].cells()}
    for c in cells:
        if c not in mine:
            raise ValueError(f"tuning cell {c} is not a cell of the {OBJECTIVE_SUITE!r} suite")
        if _episode_key(v, c) in tests:
            raise ValueError(f"tuning cell {c} is an episode of a test suite ({', '.join(TEST_SUITES)})")


def load_space(path: str | Path) -> TuneSpec:
    """Read and check a space file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The YAML file.

    Returns
    -------
    TuneSpec
        The checked study. Every parameter is checked against the run configuration at its
        range's ends (and at every choice) by building the trial's configuration, so that an
        unknown key or a value the configuration refuses fails here, in one line naming it.

    Raises
    ------
    ValueError
        One line naming the file and the field (``SchemaError`` is a ``ValueError``).
    """
    p = Path(path)
    data = _config.load_yaml(p, "space file")
    where = p.name
    schema.validate(data, _space_file_schema(), where)
    space = {}
    for key, raw in (data.get("space") or {}).items():
        space[key] = _parse_param(where, key, raw)
    if not space:
        raise schema.fail(where, "space", "must name at least one parameter to search")
    recipe = dict(data["recipe"])
    fixed = set((recipe.get("set") or {}).keys())
    for key in space:
        if key in fixed:
            raise schema.fail(where, f"space.{key}", "is also fixed in recipe.set; keep one of them")
    objective = dict(data.get("objective") or {})
    objective.setdefault("suite", OBJECTIVE_SUITE)
    _check_objective(where, objective)
    spec = TuneSpec(
        name=data["name"],
        path=p,
        n_trials=data["budget"]["trials"],
        timesteps=data["budget"]["timesteps"],
        reports=data["budget"].get("reports", 4),
        recipe=recipe,
        seed=data.get("seed", 0),
        sampler=dict(data.get("sampler") or {}),
        pruner=dict(data.get("pruner") or {}),
        objective=objective,
        space=space,
        start=[dict(s) for s in data.get("start") or []],
        best=dict(data.get("best") or {}),
    )
    if spec.reports > 1 and spec.timesteps // spec.reports < 1:
        raise schema.fail(where, "budget.reports", f"leaves chunks of no agent step ({spec.timesteps} steps)")
    # every parameter at its ends (and every choice), alone, against the run configuration
    for key, prm in space.items():
        values = list(prm.choices) if prm.choices is not None else [prm.low, prm.high]
        for value in values:
            try:
                trial_config(spec, {key: value}, ".")
            except ValueError as exc:
                why = re.sub(r"^spec '[^']*': ", "", _one_line(exc))
                if "is not allowed here" in why:
                    raise schema.fail(
                        where, f"space.{key}", f"is not a parameter of the run configuration ({why})"
                    ) from None
                raise schema.fail(where, f"space.{key}", f"value {value!r} is refused ({why})") from None
    for i, point in enumerate(spec.start):
        for key, value in point.items():
            if key not in space:
                raise schema.fail(where, f"start[{i}].{key}", f"is not a parameter of the space ({sorted(space)})")
            _check_in(where, f"start[{i}].{key}", space[key], value)
        try:
            trial_config(spec, point, ".")
        except ValueError as exc:
            why = re.sub(r"^spec '[^']*': ", "", _one_line(exc))
            raise schema.fail(where, f"start[{i}]", f"is refused ({why})") from None
    return spec


def _check_in(where: str, name: str, prm: Param, value: Any) -> None:
    if prm.choices is not None:
        if json.dumps(value, sort_keys=True) not in {json.dumps(c, sort_keys=True) for c in prm.choices}:
            raise schema.fail(where, name, f"must be one of {list(prm.choices)}, got {value!r}")
        return
    ok = (_is_int(value) if prm.distribution == "int" else _is_num(value)) and prm.low <= value <= prm.high
    if not ok:
        raise schema.fail(where, name, f"must be in [{prm.low}, {prm.high}], got {value!r}")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:400]


# ----- configurations ----------------------------------------------------------------------------
def _spec_of(spec: TuneSpec, params: Mapping[str, Any], seeds: Any, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The sweep spec of a configuration: the recipe with ``params`` (and ``extra``) in its ``set``."""
    r = spec.recipe
    out: dict[str, Any] = {"algo": r["algo"], "seeds": seeds}
    for k in ("base", "task", "drift", "hyperparams"):
        if r.get(k) is not None:
            out[k] = r[k]
    out["set"] = {**copy.deepcopy(r.get("set") or {}), **copy.deepcopy(dict(params)), **copy.deepcopy(dict(extra))}
    return out


def trial_config(spec: TuneSpec, params: Mapping[str, Any], out: str | Path) -> dict[str, Any]:
    """The run configuration of a trial: the recipe, its parameters, the study's seed and budget.

    Built as :func:`dhc_bench.train.sweep_plan.plan_runs` builds a sweep's (the best
    configuration's sweep file trains the same configuration at its seeds), with
    :data:`TRIAL_SET` added (no held-out drift evaluation, checkpoints or progress bar: the same
    weights, less time).

    Parameters
    ----------
    spec : TuneSpec
        The study.
    params : mapping
        ``{dotted key: value}`` of the trial (configuration values, not Optuna's encoding).
    out : str or Path
        Root of the trial's run folder.

    Returns
    -------
    dict
        The validated configuration (raises ``ValueError`` naming the field otherwise).
    """
    sweep = {"specs": [{**_spec_of(spec, params, [spec.seed], TRIAL_SET), "timesteps": spec.timesteps}]}
    return _plan.plan_runs(sweep, out, max_runs=1)[0].cfg


def best_sweep(spec: TuneSpec, params: Mapping[str, Any], header: str = "") -> str:
    """The text of the sweep file that trains ``params`` at the file's ``best.seeds`` (default 10).

    Parameters
    ----------
    spec : TuneSpec
        The study.
    params : mapping
        The configuration's values (``{dotted key: value}``).
    header : str
        Comment lines put first (each without its ``#``).

    Returns
    -------
    str
        YAML that :func:`dhc_bench.train.sweep_plan.load_sweep` and ``plan_runs`` accept.
    """
    import yaml

    b = spec.best
    body = _spec_of(spec, params, int(b.get("seeds", MIN_BEST_SEEDS)), {})
    body = {"name": b.get("name") or f"{spec.name}-best", **body, "timesteps": int(b.get("timesteps", spec.timesteps))}
    doc = {"name": b.get("name") or f"{spec.name}-best", "out": b.get("out", "runs"), "specs": [body]}
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return lines + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


# ----- what a worker runs ------------------------------------------------------------------------
class _Pruned(Exception):
    """Raised by the report callback to stop a pruned trial's ``learn()``."""


def _mirror_trial(pruner: Mapping[str, Any], history: Sequence[Mapping[str, Any]]) -> Any:
    """A trial of an in-memory study holding the completed trials' values: the pruner's view of the study."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", pruner=optuna.pruners.MedianPruner(**pruner))
    for h in history:
        inter = {int(k): float(v) for k, v in h["intermediate"].items()}
        study.add_trial(optuna.trial.create_trial(value=float(h["value"]), intermediate_values=inter))
    return study.ask()


def _rows(agent: Any, cells: Sequence[Any]) -> list[dict[str, Any]]:
    from dhc_bench.eval.suite import get_suite, run_cell

    suite = get_suite(OBJECTIVE_SUITE)
    check_tuning_cells(suite, cells)
    return [run_cell(agent, suite, c).to_dict() for c in cells]


def _agent_factory(spec: Any, actor: Any) -> Any:
    """The policy being trained, as an agent factory of an evaluation cell (as the run's own evaluation)."""
    from dhc_bench.agents.residual import ResidualAgent, make_base

    return lambda env: ResidualAgent(make_base(spec.base, env, **spec.base_kwargs), actor, spec)


def _reporter(cfg: Mapping[str, Any], payload: Mapping[str, Any], judge: Any, values: dict[int, float]) -> Any:
    """The SB3 callback that scores the policy after each chunk, reports it and stops a pruned trial."""
    import numpy as np
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from dhc_bench.agents.loading import actor_of
    from dhc_bench.eval.suite import Cell
    from dhc_bench.eval.tuning import score_rows

    spec = _config._spec(cfg)
    cells = [Cell(*c) for c in payload["intermediate_cells"]]
    base = payload["base_rows"]
    steps = list(payload["report_steps"])

    class Reports(BaseCallback):
        def _on_step(self) -> bool:
            while steps and self.num_timesteps >= steps[0]:
                step = steps.pop(0)
                agent = _agent_factory(spec, actor_of(self.model))
                np_state = np.random.get_state()
                with torch.random.fork_rng(devices=[]):  # the evaluation leaves training's random state alone
                    rows = _rows(agent, cells)
                np.random.set_state(np_state)
                value = float(score_rows(rows, base)["score"])
                values[step] = value
                judge.report(value, step)
                if judge.should_prune():
                    raise _Pruned(step)
            return True

    return Reports()


def run_trial(payload: Mapping[str, Any]) -> dict[str, Any]:
    """Train and score one trial (the unit of work of a worker): plain data in, a small dict out.

    Parameters
    ----------
    payload : mapping
        ``number``, ``cfg`` (:func:`trial_config`), ``out`` (the trial's folder),
        ``report_steps``, ``intermediate_cells`` and ``cells`` (``[env_id, scenario, seed]``
        lists of ``validation``), ``base_rows`` (the zero's rows on those cells), ``pruner``
        (``MedianPruner`` keyword arguments), ``history`` (the completed trials' ``value`` and
        ``intermediate`` values when the batch started) and ``env`` (:func:`~dhc_bench.train.engines.thread_env`).

    Returns
    -------
    dict
        ``number``, ``state`` (``"complete"`` or ``"pruned"``), ``value`` (the objective, or the
        last intermediate value of a pruned trial), ``intermediate`` ({step: value}),
        ``per_task``, ``terminated``, ``run_dir`` (None when pruned), ``host``, ``pid`` and
        ``wall_time_s``. The folder of a pruned or failed trial is removed (a failure re-raises).
    """
    _engines._apply_env(payload.get("env") or _engines.thread_env(None))
    from dhc_bench.eval.suite import Cell
    from dhc_bench.eval.tuning import score_rows
    from dhc_bench.train import run as _run

    t0 = time.perf_counter()
    out = Path(payload["out"])
    values: dict[int, float] = {}
    info: dict[str, Any] = {"number": payload["number"], "host": socket.gethostname(), "pid": os.getpid()}
    try:
        judge = _mirror_trial(payload["pruner"], payload["history"])
        cfg = payload["cfg"]
        callbacks = [_reporter(cfg, payload, judge, values)] if payload["report_steps"] else []
        run_dir = _run.train(cfg, out, overwrite=True, callbacks=callbacks)
        rows = _rows(str(run_dir / "agent"), [Cell(*c) for c in payload["cells"]])
        scores = score_rows(rows, payload["base_rows"])
    except _Pruned:
        shutil.rmtree(out, ignore_errors=True)
        last = max(values)
        return {
            **info,
            "state": "pruned",
            "value": values[last],
            "intermediate": values,
            "per_task": {},
            "terminated": 0,
            "run_dir": None,
            "wall_time_s": round(time.perf_counter() - t0, 3),
        }
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    value = float(scores["score"])
    if not math.isfinite(value):
        shutil.rmtree(out, ignore_errors=True)
        raise ValueError(f"trial {payload['number']}: the objective is not finite ({value})")
    return {
        **info,
        "state": "complete",
        "value": value,
        "intermediate": values,
        "per_task": {k: float(v) for k, v in scores["per_task"].items()},
        "terminated": int(scores["terminated"]),
        "run_dir": str(run_dir),
        "wall_time_s": round(time.perf_counter() - t0, 3),
    }


# ----- the engines -------------------------------------------------------------------------------
class _Runner:
    """Runs a batch of trials on the sweep's engines and returns their outcomes in order."""

    def __init__(self, engine: str, workers: int, address: str | None, env: Mapping[str, str], client: Any) -> None:
        self.engine, self.workers, self.env = engine, workers, dict(env)
        self.pool: Any = None
        self.client, self.cluster, self.own = client, None, False
        if engine == "dask" and client is None:
            self.client, self.cluster = _engines._dask_client(workers, address, env)
            self.own = True

    def size(self) -> int:
        """The workers available (the default batch size)."""
        if self.engine == "dask":
            return max(1, len(self.client.scheduler_info().get("workers", {})))
        return self.workers

    def _local_pool(self) -> Any:
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        if self.pool is None:
            self.pool = ProcessPoolExecutor(
                self.workers, mp_context=get_context("spawn"), initializer=_engines._worker_init, initargs=(self.env,)
            )
        return self.pool

    def run(self, payloads: Sequence[Mapping[str, Any]]) -> list[Any]:
        """Each payload's :func:`run_trial` result, or the exception it raised, in order."""
        if self.engine == "dask":
            futs = [
                self.client.submit(run_trial, p, key=f"tune-{p['number']}-{time.time_ns()}", pure=False)
                for p in payloads
            ]
            out: list[Any] = []
            try:
                for f in futs:
                    try:
                        out.append(f.result())
                    except Exception as exc:
                        out.append(exc)
            finally:
                for f in futs:
                    with contextlib.suppress(Exception):
                        f.cancel()
                    f.release()
            return out
        from concurrent.futures.process import BrokenProcessPool

        pool = self._local_pool()
        futs = [pool.submit(run_trial, p) for p in payloads]
        out = []
        broken = False
        for f in futs:
            try:
                out.append(f.result())
            except BrokenProcessPool:
                broken = True
                out.append(RuntimeError("its worker process died"))
            except Exception as exc:
                out.append(exc)
        if broken:
            self.close_pool()
        return out

    def close_pool(self, kill: bool = False) -> None:
        if self.pool is None:
            return
        pool, self.pool = self.pool, None
        if kill:
            procs = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                with contextlib.suppress(Exception):
                    proc.terminate()
        else:
            pool.shutdown(wait=True)

    def close(self, kill: bool = False) -> None:
        self.close_pool(kill)
        if self.own:
            with contextlib.suppress(Exception):
                self.client.close()
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close()


# ----- the driver --------------------------------------------------------------------------------
@dataclass
class StudyResult:
    """What :func:`run_study` did.

    Attributes
    ----------
    name : str
        The study's name.
    storage : str
        Where it is stored (a journal file or an RDB URL).
    ran : list of int
        Numbers of the trials this call ran (finished, pruned or failed).
    complete, pruned, failed : int
        Trials of the study in each state (the study's, not only this call's).
    best : dict or None
        ``number``, ``value``, ``params`` (configuration values) of the best complete trial.
    best_sweep : Path or None
        The sweep file written for it.
    wall_time_s : float
        Wall time of the call [s].
    timings : dict
        Wall times [s] of its parts: ``warm`` (numba's cache), ``base`` (the zero's rows),
        ``cluster`` (the workers' start), ``trials`` (the batches).
    """

    name: str
    storage: str
    ran: list[int] = field(default_factory=list)
    complete: int = 0
    pruned: int = 0
    failed: int = 0
    best: dict[str, Any] | None = None
    best_sweep: Path | None = None
    wall_time_s: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)


def _require_optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise ValueError(NO_OPTUNA) from None
    return optuna


def _storage(optuna: Any, storage: str) -> Any:
    if "://" in storage:
        return optuna.storages.RDBStorage(storage)
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    p = Path(storage)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.exists() and not p.is_file():
        raise ValueError(f"--storage {storage}: exists and is not a file")
    return JournalStorage(JournalFileBackend(str(p)))


def _interrupted(t: Any) -> bool:
    return bool(t.user_attrs.get("interrupted"))


def _counts(trials: Sequence[Any], optuna: Any) -> tuple[int, int, int, int]:
    """(complete, pruned, failed but not interrupted, running) trials."""
    S = optuna.trial.TrialState
    n = dict.fromkeys(("c", "p", "f", "r"), 0)
    for t in trials:
        if t.state == S.COMPLETE:
            n["c"] += 1
        elif t.state == S.PRUNED:
            n["p"] += 1
        elif t.state == S.FAIL and not _interrupted(t):
            n["f"] += 1
        elif t.state == S.RUNNING:
            n["r"] += 1
    return n["c"], n["p"], n["f"], n["r"]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _trial_dir(study_dir: Path, number: int) -> Path:
    return study_dir / "trials" / f"{number:04d}"


def _requeue(study: Any, optuna: Any, trial_id: int, number: int, params: Mapping[str, Any], study_dir: Path) -> None:
    """Mark an interrupted trial failed (not counted), remove its folder, and queue its parameters again."""
    trial = optuna.trial.Trial(study, trial_id)
    trial.set_user_attr("interrupted", True)
    study.tell(number, state=optuna.trial.TrialState.FAIL, skip_if_finished=True)
    shutil.rmtree(_trial_dir(study_dir, number), ignore_errors=True)
    study.enqueue_trial(dict(params), user_attrs={"retry_of": number})


def _fmt_params(spec: TuneSpec, params: Mapping[str, Any]) -> str:
    def f(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else json.dumps(v, separators=(",", ":"))

    return " ".join(f"{k}={f(v)}" for k, v in params.items())


def _decode(spec: TuneSpec, params: Mapping[str, Any]) -> dict[str, Any]:
    return {k: spec.space[k].decode(v) for k, v in params.items() if k in spec.space}


def _sampler_seed(seed: int, place: int) -> int:
    import numpy as np

    return int(np.random.SeedSequence([int(seed), int(place)]).generate_state(1)[0])


def run_study(
    space: str | Path,
    out: str | Path = "runs/tune",
    storage: str | None = None,
    n_trials: int | None = None,
    resume: bool = False,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    batch: int | None = None,
    numba_cache: str | Path | None = None,
    best: str | Path | None = None,
    client: Any = None,
    progress: bool = True,
    warm: bool = True,
) -> StudyResult:
    """Run (or continue) the study of a space file (see the module docstring).

    Parameters
    ----------
    space : str or Path
        The space file (:func:`load_space`).
    out : str or Path
        Root of the study folders: the study's is ``{out}/{name}/`` (trials, journal, best sweep).
    storage : str, optional
        A journal file (default ``{out}/{name}/journal.log``) or an RDB URL (``sqlite:///...``).
    n_trials : int, optional
        Trials of the study (default: the file's ``budget.trials``); the study continues toward it.
    resume : bool
        Insist that the study exists already (otherwise it is created when missing).
    engine : {"local", "dask"}
        Local processes or Dask tasks (:mod:`dhc_bench.train.engines`).
    workers : int, optional
        Worker processes (default ``min(2, os.cpu_count())``); ignored with ``address``/``client``.
    address : str, optional
        Scheduler address of a running Dask cluster (``engine="dask"``).
    batch : int, optional
        Trials asked, run and told together (default: the number of workers). Trials depend on
        it: give the same batch to reproduce a study elsewhere.
    numba_cache : str or Path, optional
        ``NUMBA_CACHE_DIR`` of the workers (default :func:`~dhc_bench.train.engines.default_numba_cache`).
    best : str or Path, optional
        Where the best configuration's sweep file goes (default ``{out}/{name}/best_sweep.yml``).
    client : dask.distributed.Client, optional
        An existing client (``engine="dask"``; not closed).
    progress : bool
        Print the budget at the start and one line per finished trial.
    warm : bool
        Compile the env kernels into the workers' numba cache before the first batch
        (:func:`~dhc_bench.train.engines.warm_numba_cache`); skip it when the cache is known warm
        (e.g. trials on an in-process Dask cluster).

    Returns
    -------
    StudyResult
        The study's counts, its best trial and the sweep file written.
    """
    t_start = time.perf_counter()
    if engine not in _engines.ENGINES:
        raise ValueError(f"engine must be one of {list(_engines.ENGINES)}, got {engine!r}")
    if address and engine != "dask":
        raise ValueError("--address joins a Dask scheduler: use it with --engine dask")
    if n_trials is not None and (isinstance(n_trials, bool) or not 1 <= int(n_trials) <= MAX_TRIALS):
        raise ValueError(f"--n-trials must be an integer in [1, {MAX_TRIALS}], got {n_trials!r}")
    if batch is not None and not 1 <= int(batch) <= 256:
        raise ValueError(f"--batch must be an integer in [1, 256], got {batch!r}")
    optuna = _require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    spec = load_space(space)
    total = int(n_trials or spec.n_trials)
    if total != spec.n_trials:
        spec = dataclasses.replace(spec, n_trials=total)
    from dhc_bench.train.sweep import check_out_folder

    study_dir = Path(check_out_folder(out)) / spec.name
    study_dir.mkdir(parents=True, exist_ok=True)
    storage_str = storage or str(study_dir / "journal.log")
    store = _storage(optuna, storage_str)
    study = _open_study(optuna, spec, store, storage_str, resume)
    final, inter = objective_cells(spec.objective)
    _requeue_stale(study, optuna, study_dir, progress)
    S = optuna.trial.TrialState
    from dhc_bench.eval.scores import BASE_SPEC
    from dhc_bench.eval.suite import get_suite, run_suite

    cache = str(numba_cache or _engines.default_numba_cache())
    env = _engines.thread_env(cache)
    n_workers = max(1, int(workers or min(2, os.cpu_count() or 1)))
    res = StudyResult(spec.name, storage_str)
    c, p, f, r = _counts(study.get_trials(deepcopy=False), optuna)
    if progress:
        print(f"tune: study {spec.name} ({spec.path}), storage {storage_str}", flush=True)
        print(f"tune: {spec.budget_line()}", flush=True)
        print(f"tune: {c + p + f} trials finished already ({c} complete, {p} pruned, {f} failed)", flush=True)
    runner = None
    try:
        if c + p + f + r < total:
            first_cfg = trial_config(spec, {}, study_dir / "trials")
            plan = _plan.RunPlan("tune", spec.seed, first_cfg, _config.run_hash(first_cfg), Path(out))
            res.timings["warm"] = round(_engines.warm_numba_cache([plan], cache), 3) if warm else 0.0
            t0 = time.perf_counter()
            suite = get_suite(OBJECTIVE_SUITE)
            # the zero's rows on the objective's cells (the intermediate cells are a subset)
            base_rows = [
                row.to_dict() for row in run_suite(BASE_SPEC, suite, workers=n_workers, progress=False, cells=final)
            ]
            res.timings["base"] = round(time.perf_counter() - t0, 3)
            t0 = time.perf_counter()
            runner = _Runner(engine, n_workers, address, env, client)
            if address and warm:  # each host of a remote cluster warms its own cache, once
                _engines._warm_remote(runner.client, [plan])
            size = int(batch or runner.size())
            res.timings["cluster"] = round(time.perf_counter() - t0, 3)
            if progress:
                print(
                    f"tune: engine {engine}, batch {size}; numba cache warmed in {res.timings['warm']:.1f} s, "
                    f"{BASE_SPEC} run on the {len(final)} objective cells in {res.timings['base']:.1f} s",
                    flush=True,
                )
            t0 = time.perf_counter()
            _loop(spec, study, optuna, runner, size, total, study_dir, final, inter, base_rows, env, res, progress)
            res.timings["trials"] = round(time.perf_counter() - t0, 3)
    except BaseException:
        if runner is not None:
            runner.close(kill=True)
            runner = None
        raise
    finally:
        if runner is not None:
            runner.close()
    trials = study.get_trials(deepcopy=False)
    res.complete, res.pruned, res.failed, _ = _counts(trials, optuna)
    done = [t for t in trials if t.state == S.COMPLETE]
    if done:
        bt = max(done, key=lambda t: (t.value, -t.number))
        params = _decode(spec, bt.params)
        res.best = {"number": bt.number, "value": float(bt.value), "params": params}
        res.best_sweep = _write_best(spec, bt, params, len(final), Path(best) if best else study_dir / "best_sweep.yml")
    res.wall_time_s = round(time.perf_counter() - t_start, 3)
    if progress:
        _print_end(spec, res, total)
    return res


def _open_study(optuna: Any, spec: TuneSpec, store: Any, storage_str: str, resume: bool) -> Any:
    """Create or load the study; refuse one made from another version of the file."""
    names = {s.study_name for s in optuna.get_all_study_summaries(store, include_best_trial=False)}
    if resume and spec.name not in names:
        raise ValueError(f"--resume: no study {spec.name!r} in {storage_str} to resume")
    study = optuna.create_study(
        storage=store,
        study_name=spec.name,
        direction="maximize",
        load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=spec.sampler.get("seed", 0)),
    )
    fp = spec.fingerprint()
    if spec.name in names:
        old = study.user_attrs.get("fingerprint")
        if old != fp:
            raise ValueError(
                f"study {spec.name!r} in {storage_str} was made from another version of {spec.path.name} "
                f"(fingerprint {old} != {fp}); restore the file, or give the study a new name"
            )
        return study
    study.set_user_attr("fingerprint", fp)
    study.set_user_attr("space_file", spec.path.name)
    study.set_user_attr("budget", {"timesteps": spec.timesteps, "reports": spec.reports})
    for point in spec.start:
        study.enqueue_trial({k: spec.space[k].encode(v) for k, v in point.items()})
    return study


def _requeue_stale(study: Any, optuna: Any, study_dir: Path, progress: bool) -> None:
    """Fail and queue again the running trials of a driver of this host that died (killed, not interrupted)."""
    host = socket.gethostname()
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        drv_host, _, pid = str(t.user_attrs.get("driver", "")).rpartition(":")
        if drv_host == host and pid.isdigit() and not _pid_alive(int(pid)):
            _requeue(study, optuna, t._trial_id, t.number, t.params, study_dir)
            if progress:
                print(f"trial {t.number}: its driver died; queued again", flush=True)


def _print_end(spec: TuneSpec, res: StudyResult, total: int) -> None:
    print(
        f"tune: {res.complete} complete, {res.pruned} pruned, {res.failed} failed of {total} trials "
        f"({len(res.ran)} run now in {res.wall_time_s:.1f} s: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in res.timings.items())
        + ")",
        flush=True,
    )
    if res.best is not None:
        print(
            f"tune: best trial {res.best['number']}: {res.best['value']:.3f} on {OBJECTIVE_SUITE} "
            f"({_fmt_params(spec, res.best['params'])})",
            flush=True,
        )
        print(f"tune: best configuration: {res.best_sweep} (train it: dhc-bench sweep {res.best_sweep})", flush=True)


def _loop(
    spec: TuneSpec,
    study: Any,
    optuna: Any,
    runner: _Runner,
    size: int,
    total: int,
    study_dir: Path,
    final: Sequence[Any],
    inter: Sequence[Any],
    base_rows: list[dict[str, Any]],
    env: Mapping[str, str],
    res: StudyResult,
    progress: bool,
) -> None:
    """Ask a batch, run it, tell it in trial-number order; until the study has ``total`` trials."""
    S = optuna.trial.TrialState
    dists = {k: prm.to_optuna() for k, prm in spec.space.items()}
    driver = f"{socket.gethostname()}:{os.getpid()}"
    sampler_kw = {k: v for k, v in spec.sampler.items() if k != "seed"}
    seed = int(spec.sampler.get("seed", 0))
    while True:
        trials = study.get_trials(deepcopy=False)
        c, p, f, r = _counts(trials, optuna)
        room = total - (c + p + f + r)
        if room <= 0:
            return
        history = [
            {"value": t.value, "intermediate": {int(k): v for k, v in t.intermediate_values.items()}}
            for t in trials
            if t.state == S.COMPLETE
        ]
        asked = []
        for _ in range(min(size, room)):
            place = sum(1 for t in study.get_trials(deepcopy=False) if not _interrupted(t))
            study.sampler = optuna.samplers.TPESampler(seed=_sampler_seed(seed, place), **sampler_kw)
            trial = study.ask(dists)
            trial.set_user_attr("driver", driver)
            asked.append(trial)
        payloads = []
        for trial in asked:
            params = _decode(spec, trial.params)
            tdir = _trial_dir(study_dir, trial.number)
            payloads.append(
                {
                    "number": trial.number,
                    "cfg": trial_config(spec, params, tdir),
                    "out": str(tdir),
                    "report_steps": spec.report_steps,
                    "intermediate_cells": [[cl.env_id, cl.scenario, cl.seed] for cl in inter],
                    "cells": [[cl.env_id, cl.scenario, cl.seed] for cl in final],
                    "base_rows": base_rows,
                    "pruner": dict(spec.pruner),
                    "history": history,
                    "env": dict(env),
                }
            )
        try:
            outcomes = runner.run(payloads)
        except BaseException:  # Ctrl-C: stop the workers, then fail the batch's trials and queue them again
            runner.close(kill=True)
            for trial in asked:
                with contextlib.suppress(Exception):
                    _requeue(study, optuna, trial._trial_id, trial.number, trial.params, study_dir)
            raise
        for trial, outcome in zip(asked, outcomes, strict=True):  # trial-number order
            _tell(spec, study, optuna, trial, outcome, study_dir, len(final), res, total, progress)


def _tell(
    spec: TuneSpec,
    study: Any,
    optuna: Any,
    trial: Any,
    outcome: Any,
    study_dir: Path,
    n_cells: int,
    res: StudyResult,
    total: int,
    progress: bool,
) -> None:
    S = optuna.trial.TrialState
    res.ran.append(trial.number)
    params = _decode(spec, trial.params)
    if isinstance(outcome, BaseException):
        shutil.rmtree(_trial_dir(study_dir, trial.number), ignore_errors=True)
        err = f"{type(outcome).__name__}: {_one_line(outcome)}"
        trial.set_user_attr("error", err[:500])
        study.tell(trial, state=S.FAIL)
        line = f"failed ({err[:200]})"
    else:
        for step, value in sorted(outcome["intermediate"].items()):
            trial.report(float(value), int(step))
        for k in ("host", "wall_time_s", "run_dir", "per_task", "terminated"):
            trial.set_user_attr(k, outcome[k])
        if outcome["state"] == "pruned":
            shutil.rmtree(_trial_dir(study_dir, trial.number), ignore_errors=True)
            study.tell(trial, state=S.PRUNED)
            step = max(int(s) for s in outcome["intermediate"])
            line = f"pruned at {step:,} steps: {outcome['value']:8.3f} (intermediate)"
        else:
            study.tell(trial, float(outcome["value"]))
            line = f"complete: {outcome['value']:8.3f} on {n_cells} validation cells"
        line += f", {outcome['wall_time_s']:.1f} s"
    if progress:
        done = [t for t in study.get_trials(deepcopy=False, states=(S.COMPLETE,))]
        best = max(done, key=lambda t: (t.value, -t.number)) if done else None
        best_s = f"; best {best.value:.3f} (trial {best.number})" if best is not None else ""
        c, p, f, _ = _counts(study.get_trials(deepcopy=False), optuna)
        print(f"trial {trial.number} [{c + p + f}/{total}] {line}{best_s}; {_fmt_params(spec, params)}", flush=True)


def _write_best(spec: TuneSpec, trial: Any, params: Mapping[str, Any], n_cells: int, path: Path) -> Path:
    """Write the best trial's sweep file atomically, after checking that the sweep planner accepts it."""
    header = (
        f"The best configuration of study {spec.name} ({spec.path.name}), written by dhc-bench tune.\n"
        f"Trial {trial.number}: {trial.value:.4f}, the board's score (IQM against pid+ff) on {n_cells} cells\n"
        f"of the {OBJECTIVE_SUITE} suite, after {spec.timesteps:,} agent steps at training seed {spec.seed}.\n"
        f"Train it at every seed (and test it on standard and heldout, which tuning never saw) with\n"
        f"  dhc-bench sweep {path} --resume"
    )
    text = best_sweep(spec, params, header)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    try:
        sweep = _plan.load_sweep(tmp)
        _plan.plan_runs(sweep, sweep.get("out") or "runs")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# ----- command line ------------------------------------------------------------------------------
def add_tune_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench tune`` to ``parser`` (and set ``func``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("tune")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument("space", help="space file (YAML; see train/sweeps/tune_ppo_residual.yml)")
    parser.add_argument("--out", default="runs/tune", help="root of the study folders (default: runs/tune)")
    parser.add_argument(
        "--storage",
        default=None,
        help="journal file or RDB URL, e.g. sqlite:///tune.db (default: OUT/NAME/journal.log)",
    )
    parser.add_argument("--n-trials", type=int, default=None, help="trials of the study (default: the file's)")
    parser.add_argument("--resume", action="store_true", help="continue a study that must exist already")
    parser.add_argument(
        "--engine", choices=_engines.ENGINES, default="local", help="local processes or Dask (default: local)"
    )
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: 2)")
    parser.add_argument("--address", default=None, help="scheduler address of a running Dask cluster")
    parser.add_argument(
        "--batch", type=int, default=None, help="trials asked and told together (default: the number of workers)"
    )
    parser.add_argument(
        "--numba-cache", default=None, help="NUMBA_CACHE_DIR of the workers (default: ~/.cache/dhc-bench/numba)"
    )
    parser.add_argument(
        "--best", default=None, help="sweep file of the best configuration (default: OUT/NAME/best_sweep.yml)"
    )
    parser.add_argument(
        "--dry-run", action="store_true", help="check the file, print the budget and cells, train nothing"
    )
    parser.set_defaults(func=_cmd_tune)
    return parser


def _cmd_tune(args: argparse.Namespace) -> int:
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise ValueError(f"--workers must be in [1, 256], got {args.workers}")
    if args.dry_run:
        spec = load_space(args.space)
        if args.n_trials is not None:
            spec = dataclasses.replace(spec, n_trials=args.n_trials)
        final, inter = objective_cells(spec.objective)
        print(f"study {spec.name}: {len(spec.space)} parameters, fingerprint {spec.fingerprint()}")
        print(spec.budget_line())
        for k, prm in spec.space.items():
            print(f"  {k}: {json.dumps(prm.to_dict())}")
        print(f"objective cells ({len(final)}): " + ", ".join(f"{c.task}/{c.scenario}/{c.seed}" for c in final))
        print(f"intermediate cells ({len(inter)}): " + ", ".join(f"{c.task}/{c.scenario}/{c.seed}" for c in inter))
        return 0
    _require_optuna()
    res = run_study(
        args.space,
        out=args.out,
        storage=args.storage,
        n_trials=args.n_trials,
        resume=args.resume,
        engine=args.engine,
        workers=args.workers,
        address=args.address,
        batch=args.batch,
        numba_cache=args.numba_cache,
        best=args.best,
    )
    return 0 if res.complete else 1
