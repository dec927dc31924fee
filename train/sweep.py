"""Training sweeps: ``dhc-bench sweep SWEEP.yml`` runs a grid of training runs on local processes or Dask.

A sweep file lists *specs*; a spec is one agent configuration trained from several seeds (and,
with ``--submit``, one leaderboard entry with those seeds). Any key may also be swept with a
``grid`` (the cartesian product of its lists), each grid point becoming a spec of its own::

    name: lr-study                      # optional, recorded in sweep.jsonl
    out: runs                           # optional root of the run folders (--out overrides)
    defaults:                           # merged into every spec (``set`` key by key)
      task: DHC-Tracking-v1
      drift: randomized
      set:                              # any ``dhc-bench train --set`` key, dotted, values as YAML
        env_kwargs.delay: [1, 2]
        progress_bar: false
    specs:
      - name: ppo-residual-pid
        algo: ppo
        base: pid
        seeds: 10                       # 0..9; or a list [0, 1, 7]
        timesteps: 300000               # optional (default: the hyperparameters' n_timesteps)
        grid:                           # optional: one spec per combination
          set.model.learning_rate: [1.0e-4, 3.0e-4]
          base: [pid, adaptive]

Spec keys: ``name``, ``algo``, ``base``, ``task``, ``drift``, ``seeds``, ``timesteps``,
``hyperparams`` (a YAML file instead of ``train/hyperparams/{algo}.yml``), ``set`` and ``grid``
(keys: the others, or ``set.KEY``). Every run's configuration is built and validated by
:func:`dhc_bench.train.run.build_config` before anything starts, so a typo fails in a second,
not after an hour. Each run goes to its hashed folder ``{out}/{algo}/{task}_{base}_{seed}_{hash8}/``
(:func:`~dhc_bench.train.run.run_dir_for`).

Engines
-------
``--engine local`` (default) runs the runs in a ``concurrent.futures.ProcessPoolExecutor`` of
``--workers`` spawned processes (standard library only). ``--engine dask`` runs them as tasks of
Dask distributed (``pip install 'dhc-bench[dask]'``): a ``LocalCluster`` of ``--workers``
one-thread worker processes, or the scheduler at ``--address``. On a SLURM cluster, start the
workers with ``dask-jobqueue`` and join them::

    from dask_jobqueue import SLURMCluster
    cluster = SLURMCluster(cores=1, processes=1, memory="2GB", walltime="04:00:00",
                           job_script_prologue=["export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1",
                                                "export NUMBA_CACHE_DIR=$HOME/.cache/dhc-numba"])
    cluster.scale(jobs=32)
    print(cluster.scheduler_address)    # then: dhc-bench sweep SWEEP.yml --engine dask --address ADDR

(or ``dask scheduler`` / ``dask worker ADDR --nthreads 1`` in a batch script). The run folders
(``--out``) must be on a file system every worker sees.

What the sweep does for the engines: it warms numba's on-disk cache once before any worker
starts (once per host of a remote cluster) and pins ``NUMBA_CACHE_DIR`` for the workers (a cold
cache costs about a minute per worker when several compile at once); every task caps torch, OMP,
MKL and numba at one thread; tasks receive a configuration and paths only (never a model or an
env) and return a small dict; results are gathered as they complete and their futures released
(a dead Dask worker would otherwise make Dask recompute the results it held).

Bookkeeping
-----------
The driver alone appends ``{out}/sweep.jsonl``: one JSON line per event of a run (``submitted``,
``finished``, ``failed``, ``retry``, ``skipped``) with its run hash, spec, seed, folder, host,
attempt and wall time. A run whose worker dies is retried (``--retries``, default 2): Dask
reschedules it (and ``retries=`` covers errors), the local engine resubmits the runs of a broken
pool. ``--resume`` skips the finished runs: a run is finished when its ``agent/agent.json``
records the same run hash (:func:`~dhc_bench.train.run.is_finished`).

``--submit --root DIR`` then evaluates every spec's agents (one per seed) on ``--suite`` with
the same engine and submits one leaderboard entry per spec.

Modules: the sweep file (schema, loading, the planned runs) is :mod:`dhc_bench.train.sweep_plan`,
the engines (a worker's task, numba's cache, the local and Dask runners) are
:mod:`dhc_bench.train.engines`; this module drives them and re-exports their public names.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dhc_bench.train import config as _config
from dhc_bench.train.engines import (
    ENGINES,
    NO_DASK,
    STATE_DIR,  # noqa: F401  (public here before the split, as the names below)
    SweepLog,
    SweepResult,
    dask_client,
    default_numba_cache,
    run_dask,
    run_local,
    run_task,
    thread_env,
    warm_numba_cache,
    warm_remote,
)
from dhc_bench.train.sweep_plan import (
    GRID_KEYS,  # noqa: F401
    MAX_RUNS,
    MAX_RUNS_LIMIT,
    MAX_SEEDS,  # noqa: F401
    SPEC_KEYS,
    RunPlan,
    load_sweep,
    plan_runs,
    sweep_schema,  # noqa: F401
)

__all__ = [
    "ENGINES",
    "SPEC_KEYS",
    "RunPlan",
    "SweepResult",
    "add_sweep_arguments",
    "check_out_folder",
    "default_numba_cache",
    "load_sweep",
    "plan_runs",
    "run_sweep",
    "run_task",
    "sweep_lock",
    "thread_env",
    "warm_numba_cache",
]

#: Name of the driver's log in the output folder.
LOG_NAME: str = "sweep.jsonl"
#: The lock file a running sweep holds in its output folder (:func:`sweep_lock`).
LOCK_NAME: str = ".sweep.lock"
#: Folders no sweep writes under (kernel and device file systems).
_SYSTEM_ROOTS: tuple[str, ...] = ("/proc", "/sys", "/dev")


def check_out_folder(out: str | Path) -> Path:
    """Check that ``out`` can be a sweep's output folder: a writable folder, or one that can be made.

    Parameters
    ----------
    out : str or Path
        The root of the run folders (``--out``).

    Returns
    -------
    Path
        ``out`` as given.

    Raises
    ------
    ValueError
        One line naming ``--out``: under /proc, /sys or /dev; an existing file; a folder (or the
        nearest existing parent of a new one) that is not writable.
    """
    p = Path(out)
    resolved = p.resolve()
    for root in _SYSTEM_ROOTS:
        if resolved == Path(root) or Path(root) in resolved.parents:
            raise ValueError(f"--out {p}: under {root}, not a folder runs can be written to")
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out {p}: exists and is not a folder")
    probe = resolved
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"--out {p}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"--out {p}: {probe} is not writable")
    return p


@contextlib.contextmanager
def sweep_lock(out: str | Path) -> Any:
    """Hold the lock of a sweep's output folder (``{out}/.sweep.lock``) for the ``with`` block.

    One sweep at a time trains into a folder: a second one is refused at once (one line naming the
    folder and the holder's process id) instead of training the same runs again. The lock is an
    advisory ``flock`` on the file, released when the block ends or the process dies (a killed
    sweep leaves no stale lock); on a network file system without ``flock`` it still serializes
    sweeps started on one host.

    Parameters
    ----------
    out : str or Path
        The output folder (created if needed).

    Yields
    ------
    Path
        The lock file.
    """
    import fcntl

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
            raise ValueError(
                f"another sweep is running in {folder} (process {holder}); wait for it, or pass another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the flock


# ----- the driver --------------------------------------------------------------------------------
def run_sweep(
    path: str | Path,
    out: str | Path | None = None,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    retries: int = 2,
    numba_cache: str | Path | None = None,
    submit: bool = False,
    root: str | Path | None = None,
    suite: str | Sequence[str] = "standard",
    client: Any = None,
    progress: bool = True,
    safety: bool = True,
    deploy: str | Path | None = None,
    max_runs: int = MAX_RUNS,
) -> SweepResult:
    """Run a sweep file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The sweep file.
    out : str or Path, optional
        Root of the run folders (default: the file's ``out``, else ``runs``).
    engine : {"local", "dask"}
        Process pool or Dask distributed.
    workers : int, optional
        Worker processes (default ``min(2, os.cpu_count())``); ignored with ``address``/``client``.
    address : str, optional
        Scheduler address of a running Dask cluster (``engine="dask"``).
    resume : bool
        Skip the finished runs (:func:`~dhc_bench.train.run.is_finished`).
    overwrite : bool
        Rerun runs whose folders exist (otherwise an existing run folder is an error).
    retries : int
        Attempts after the first for a run whose task fails or whose worker dies.
    numba_cache : str or Path, optional
        ``NUMBA_CACHE_DIR`` of the workers (default: :func:`default_numba_cache`).
    submit : bool
        Evaluate each spec's agents on ``suite`` and submit one entry per spec to ``root``.
    root : str or Path, optional
        The leaderboard folder (``submit``).
    suite : str or sequence of str
        The evaluation suite(s) of ``submit``: one entry per spec and suite.
    client : dask.distributed.Client, optional
        An existing client (``engine="dask"``; not closed).
    progress : bool
        Print one line per finished run.
    safety : bool
        With ``submit``, deploy each residual spec first (:func:`dhc_bench.train.safety.deploy_spec`:
        its authority chosen on ``validation``, tested on ``heldout``) and submit only the specs
        that pass, with their deployed agents (``{out}/deployed/{spec}/``); the others are listed
        in :attr:`SweepResult.rejected`. Plain specs (base ``none``) are submitted as trained.
    deploy : str or Path, optional
        With ``submit``, where the submitted agents go, ``{deploy}/{spec}_s{seed}`` (default
        ``{out}/deployed``; ``agents/zoo`` ships them): the entries name these folders.
    max_runs : int
        The most runs the sweep may have (:func:`~dhc_bench.train.sweep_plan.plan_runs`).

    Returns
    -------
    SweepResult
        Counts, timings and the entries written.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    if engine == "dask" and client is None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise ValueError(NO_DASK) from None
    t_start = time.perf_counter()
    sweep = load_sweep(path)
    out_dir = str(check_out_folder(out or sweep.get("out") or "runs"))
    plans = plan_runs(sweep, out_dir, max_runs)
    if submit and root is None:
        raise ValueError("--submit needs --root DIR, the leaderboard folder")
    if submit and not Path(root).is_dir():  # type: ignore[arg-type]
        raise ValueError(f"--root {root}: no such leaderboard folder")
    with sweep_lock(out_dir):
        return _run_locked(
            path, sweep, plans, out_dir, engine, workers, address, resume, overwrite, retries, numba_cache,
            submit, root, suite, client, progress, safety, deploy, t_start,
        )  # fmt: skip


def _run_locked(
    path: str | Path,
    sweep: dict[str, Any],
    plans: list[RunPlan],
    out_dir: str,
    engine: str,
    workers: int | None,
    address: str | None,
    resume: bool,
    overwrite: bool,
    retries: int,
    numba_cache: str | Path | None,
    submit: bool,
    root: str | Path | None,
    suite: str | Sequence[str],
    client: Any,
    progress: bool,
    safety: bool,
    deploy: str | Path | None,
    t_start: float,
) -> SweepResult:
    """:func:`run_sweep` once its folder's lock is held: every run is decided and trained under it."""
    res = SweepResult(plans)
    todo: list[RunPlan] = []
    log = SweepLog(Path(out_dir) / LOG_NAME, str(sweep.get("name") or Path(path).stem), engine)
    for p in plans:
        if resume and _config.is_finished(p.cfg, out_dir):
            res.skipped += 1
            log(p, "skipped")
            continue
        if p.run_dir.exists() and any(p.run_dir.iterdir()) and not (resume or overwrite):
            raise FileExistsError(
                f"run folder {p.run_dir} exists; pass --resume to skip finished runs or --overwrite to rerun them"
            )
        todo.append(p)
    cache = str(numba_cache or default_numba_cache())
    env = thread_env(cache)
    n_workers = max(1, int(workers or min(2, os.cpu_count() or 1)))
    own_client = None
    cluster = None
    try:
        t0 = time.perf_counter()
        if engine == "dask" and (todo or submit) and client is None and address:
            own_client, _ = dask_client(n_workers, address, env)  # first: an unreachable address fails fast
            client = own_client
        if todo or (submit and engine == "dask"):
            res.timings["warm"] = round(warm_numba_cache(todo or plans, cache), 3)
        if engine == "dask" and (todo or submit):
            if client is None:
                own_client, cluster = dask_client(n_workers, address, env)
                client = own_client
            if address and own_client is not None:
                warm_remote(client, todo or plans)
            res.timings["cluster"] = round(time.perf_counter() - t0 - res.timings.get("warm", 0.0), 3)
        t0 = time.perf_counter()
        if todo:
            if progress:
                print(f"sweep: {len(todo)} runs to train ({res.skipped} finished already) on {engine}", flush=True)
            if engine == "local":
                run_local(todo, out_dir, env, n_workers, retries, log, res)
            else:
                run_dask(client, todo, out_dir, env, retries, log, res)
        res.timings["train"] = round(time.perf_counter() - t0, 3)
        if submit and not res.failed:
            t0 = time.perf_counter()
            suites = [suite] if isinstance(suite, str) else list(suite)
            res.entries, res.rejected = _submit(
                plans,
                suites,
                str(root),
                engine,
                client,
                n_workers,
                progress,
                Path(deploy) if deploy else Path(out_dir) / "deployed",
                safety,
            )
            res.timings["evaluate"] = round(time.perf_counter() - t0, 3)
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    res.timings["total"] = round(time.perf_counter() - t_start, 3)
    return res


def _submit(
    plans: Sequence[RunPlan],
    suites: Sequence[str],
    root: str,
    engine: str,
    client: Any,
    workers: int,
    progress: bool,
    deploy: Path,
    safety: bool,
) -> tuple[list[Path], dict[str, list[str]]]:
    """Deploy every spec's agents into ``deploy``; evaluate and submit one entry per spec and suite.

    With ``safety``, a residual spec is deployed by :func:`~dhc_bench.train.safety.deploy_spec`; a
    spec that fails is not submitted and is returned with its failures. Other specs are copied.
    """
    from dhc_bench.board.entries import submit
    from dhc_bench.board.submission import build_entry, reference_results
    from dhc_bench.eval.suite import get_suite, run_suite
    from dhc_bench.train.safety import copy_agent, deploy_spec

    specs: dict[str, list[RunPlan]] = {}
    for p in plans:
        specs.setdefault(p.spec, []).append(p)
    rejected: dict[str, list[str]] = {}
    agents_of: dict[str, list[str]] = {}
    heldout_of: dict[str, list[list[Any]]] = {}  # a deployment's held-out test, reused for its entry
    for name, runs in specs.items():
        folders = [str(p.run_dir / "agent") for p in runs]
        plain = runs[0].cfg["base"] == "none"
        if plain or not safety:
            agents_of[name] = [
                str(copy_agent(f, deploy / f"{name}_s{p.seed}")) for f, p in zip(folders, runs, strict=True)
            ]
            continue
        dep = deploy_spec(folders, deploy, name=name, workers=workers, log=print if progress else None)
        if dep.folders is None:
            rejected[name] = dep.failures if dep.heldout is not None else ["no authority passes validation"]
            if progress:
                why = f"{len(rejected[name])} failures on its tests" if dep.heldout is not None else rejected[name][0]
                print(f"not submitted: {name} fails the safety rule ({why})", flush=True)
        else:
            agents_of[name] = [str(f) for f in dep.folders]
            if dep.heldout_results is not None:
                heldout_of[name] = dep.heldout_results
    written = []
    for suite in suites:
        s = get_suite(suite)
        refs = reference_results(s, root=root, workers=workers)
        for name, agents in agents_of.items():
            if s.name == "heldout" and name in heldout_of:
                results = heldout_of[name]
            elif engine == "dask":
                from dhc_bench.train.distributed import run_suites_dask

                results = run_suites_dask(agents, s, client)
            else:
                results = [run_suite(a, s, workers=workers, progress=False) for a in agents]
            entry = build_entry(agents, suite=s, results=results, name=name, references=refs, progress=False, root=root)
            path = submit(entry, root)
            written.append(path)
            if progress:
                print(f"submitted {name} ({len(agents)} seeds) on {s.name}: {path}", flush=True)
    return written, rejected


# ----- command line ------------------------------------------------------------------------------
def add_sweep_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench sweep`` to ``parser`` (and set ``func``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("sweep")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument("sweep", help="sweep file (YAML; see train/sweeps/agents_v1.yml)")
    parser.add_argument("--engine", choices=ENGINES, default="local", help="local processes or Dask (default: local)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: 2)")
    parser.add_argument("--address", default=None, help="scheduler address of a running Dask cluster")
    parser.add_argument("--out", default=None, help="root of the run folders (default: the file's out, else runs)")
    parser.add_argument("--resume", action="store_true", help="skip the runs that have finished")
    parser.add_argument("--overwrite", action="store_true", help="rerun runs whose folders exist")
    parser.add_argument("--retries", type=int, default=2, help="retries of a failed or killed run (default: 2)")
    parser.add_argument(
        "--numba-cache", default=None, help="NUMBA_CACHE_DIR of the workers (default: ~/.cache/dhc-bench/numba)"
    )
    parser.add_argument("--submit", action="store_true", help="evaluate and submit one entry per spec (--root)")
    parser.add_argument("--root", default=None, help="leaderboard folder of --submit")
    parser.add_argument(
        "--suite", nargs="+", default=["standard"], help="evaluation suite(s) of --submit (default: standard)"
    )
    parser.add_argument(
        "--no-safety",
        action="store_true",
        help="submit residual specs as trained, without choosing their authority on validation and testing on heldout",
    )
    parser.add_argument(
        "--deploy",
        default=None,
        metavar="DIR",
        help="where --submit puts the agents it submits, DIR/<spec>_s<seed> (default: OUT/deployed; agents/zoo ships)",
    )
    parser.add_argument(
        "--max-runs",
        type=int,
        default=MAX_RUNS,
        help=f"refuse a sweep of more runs than this, counted before planning (default: {MAX_RUNS}, "
        f"at most {MAX_RUNS_LIMIT})",
    )
    parser.add_argument("--dry-run", action="store_true", help="list the runs and their folders, train nothing")
    parser.set_defaults(func=_cmd_sweep)
    return parser


def _cmd_sweep(args: argparse.Namespace) -> int:
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise ValueError(f"--workers must be in [1, 256], got {args.workers}")
    if not 0 <= args.retries <= 10:
        raise ValueError(f"--retries must be in [0, 10], got {args.retries}")
    if args.address and args.engine != "dask":
        raise ValueError("--address joins a Dask scheduler: use it with --engine dask")
    if args.dry_run:
        sweep = load_sweep(args.sweep)
        out = str(check_out_folder(args.out or sweep.get("out") or "runs"))
        plans = plan_runs(sweep, out, args.max_runs)
        for p in plans:
            state = "finished" if _config.is_finished(p.cfg, out) else "todo"
            print(f"{p.spec:32s} seed {p.seed:<4d} {state:8s} {p.run_dir}")
        print(f"{len(plans)} runs in {len({p.spec for p in plans})} specs")
        return 0
    res = run_sweep(
        args.sweep,
        out=args.out,
        engine=args.engine,
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        overwrite=args.overwrite,
        retries=args.retries,
        numba_cache=args.numba_cache,
        submit=args.submit,
        root=args.root,
        suite=args.suite,
        safety=not args.no_safety,
        deploy=args.deploy,
        max_runs=args.max_runs,
    )
    t = res.timings
    print(
        f"sweep: {res.finished} finished, {res.skipped} skipped, {res.failed} failed, {res.retried} retried "
        f"of {len(res.plans)} runs in {t.get('total', 0):.1f} s (warm {t.get('warm', 0):.1f} s, "
        f"cluster {t.get('cluster', 0):.1f} s, train {t.get('train', 0):.1f} s)"
    )
    for h, err in res.errors.items():
        print(f"  failed {h[:8]}: {err}")
    for spec, failures in res.rejected.items():
        print(f"  not submitted: {spec} ({'; '.join(failures[:3])})")
    return 1 if res.failed else 0
