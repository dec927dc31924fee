"""Hyperparameter studies of a training recipe: ``dhc-bench tune SPACE.yml`` on Optuna.

A *space file* (YAML, beside the sweep files: ``train/sweeps/tune_*.yml``) names a recipe (a sweep
spec without seeds), the hyperparameters to search with their ranges, the budget (trials x agent
steps) and the objective; ``dhc-bench tune`` runs the study and writes its best configuration as
a sweep file that ``dhc-bench sweep`` trains at 10 or more seeds.

The file's format and its checks are :mod:`dhc_bench.train.tune_space` (:func:`load_space`: one
line naming the field for an unknown parameter, a ``low`` above its ``high``, an unknown
distribution, an objective on another suite); the cells it is scored on are
:mod:`dhc_bench.train.tune_cells`; one trial is :mod:`dhc_bench.train.tune_trial`. This module
runs the study and the command line, and re-exports the public names of the three.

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
import dataclasses
import json
import os
import shutil
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.agents.schema import one_line
from dhc_bench.train import config as _config
from dhc_bench.train import engines as _engines
from dhc_bench.train import sweep_plan as _plan
from dhc_bench.train.tune_cells import (
    DEFAULT_INTERMEDIATE,
    OBJECTIVE_SUITE,
    TEST_SUITES,
    check_tuning_cells,
    objective_cells,
    shared_episodes,
)
from dhc_bench.train.tune_space import (
    DISTRIBUTIONS,
    MAX_TRIALS,
    Param,
    TuneSpec,
    best_sweep,
    load_space,
    trial_config,
)
from dhc_bench.train.tune_space import MAX_REPORTS as MAX_REPORTS
from dhc_bench.train.tune_space import MIN_BEST_SEEDS as MIN_BEST_SEEDS
from dhc_bench.train.tune_space import TRIAL_SET as TRIAL_SET
from dhc_bench.train.tune_trial import TrialRunner, run_trial, score_cells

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
    "score_cells",
    "shared_episodes",
    "trial_config",
]

#: The one line said when Optuna is missing.
NO_OPTUNA: str = "dhc-bench tune needs Optuna: pip install -e .[tune] (or pip install 'dhc-bench[tune]')"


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
            runner = TrialRunner(engine, n_workers, address, env, client)
            if address and warm:  # each host of a remote cluster warms its own cache, once
                _engines.warm_remote(runner.client, [plan])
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
    runner: TrialRunner,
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
        err = f"{type(outcome).__name__}: {one_line(outcome, 400)}"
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
