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
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import datetime as _dt
import itertools
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dhc_bench.agents import schema
from dhc_bench.train import config as _config
from dhc_bench.train import run as _run

__all__ = [
    "ENGINES",
    "SPEC_KEYS",
    "RunPlan",
    "SweepResult",
    "add_sweep_arguments",
    "default_numba_cache",
    "load_sweep",
    "plan_runs",
    "run_sweep",
    "run_task",
    "thread_env",
    "warm_numba_cache",
]

#: ``--engine`` choices.
ENGINES: tuple[str, ...] = ("local", "dask")
#: Keys of a spec (besides ``grid``).
SPEC_KEYS: tuple[str, ...] = ("name", "algo", "base", "task", "drift", "seeds", "timesteps", "hyperparams", "set")
#: Keys a grid may sweep directly (plus any ``set.KEY``).
GRID_KEYS: tuple[str, ...] = ("algo", "base", "task", "drift", "timesteps", "hyperparams")
#: Largest number of seeds of one spec and of runs of one sweep.
MAX_SEEDS: int = 1000
MAX_RUNS: int = 10000
#: Name of the driver's log in the output folder; folder of the tasks' attempt counters.
LOG_NAME: str = "sweep.jsonl"
STATE_DIR: str = ".sweep"
#: The one line printed when ``--engine dask`` is asked for without Dask installed.
NO_DASK: str = "--engine dask needs Dask distributed: pip install 'dhc-bench[dask]' (or use --engine local)"


# ----- the sweep file ----------------------------------------------------------------------------
@dataclass(frozen=True)
class RunPlan:
    """One training run of a sweep: its spec, seed, validated configuration and folder."""

    spec: str
    seed: int
    cfg: dict[str, Any] = field(repr=False)
    run_hash: str
    run_dir: Path


def _seeds_rule(value: Any) -> str | None:
    if isinstance(value, int) and not isinstance(value, bool):
        return None if 1 <= value <= MAX_SEEDS else f"must be a count in [1, {MAX_SEEDS}], got {value}"
    if isinstance(value, list) and 1 <= len(value) <= MAX_SEEDS:
        ok = all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= _config.MAX_SEED for s in value)
        if ok and len(set(value)) == len(value):
            return None
    return f"must be a count or a list of distinct seeds in [0, {_config.MAX_SEED}], got {value!r}"


def _grid_rule(value: Any) -> str | None:
    if not isinstance(value, dict) or not value:
        return f"must be a mapping of keys to lists, got {value!r}"
    for k, v in value.items():
        if not (k in GRID_KEYS or (isinstance(k, str) and k.startswith("set.") and len(k) > 4)):
            return f"key {k!r} is not one of {list(GRID_KEYS)} or set.KEY"
        if not isinstance(v, list) or not v:
            return f"key {k!r} must list at least one value, got {v!r}"
    return None


def _spec_schema(required: bool) -> schema.Field:
    return schema.mapping(
        {
            "name": schema.string(pattern=r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}", required=False),
            "algo": schema.string(choices=_config.ALGOS, required=required),
            "base": schema.string(choices=_config.BASES, required=False),
            "task": schema.string(required=False),
            "drift": schema.string(required=False),
            "seeds": schema.anything(check=_seeds_rule, required=required, nullable=False),
            "timesteps": schema.integer(1, required=False, nullable=True),
            "hyperparams": schema.string(required=False, nullable=True),
            "set": schema.mapping(extra=True, required=False),
            "grid": schema.anything(check=_grid_rule, required=False, nullable=False),
        }
    )


def sweep_schema() -> schema.Field:
    """The schema of a sweep file (:mod:`dhc_bench.agents.schema`)."""
    return schema.mapping(
        {
            "name": schema.string(pattern=r"[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}", required=False),
            "out": schema.string(required=False),
            "defaults": _spec_schema(required=False),
            "specs": schema.array(schema.anything(nullable=False), min_items=1),
        }
    )


def load_sweep(path: str | Path) -> dict[str, Any]:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : str or Path
        The YAML file.

    Returns
    -------
    dict
        Its content (``defaults`` filled in as ``{}`` if absent).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such sweep file: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"{p}: not valid YAML ({' '.join(str(exc).split())})") from None
    where = p.name
    schema.validate(data, sweep_schema(), where)
    defaults = data.get("defaults") or {}
    for i, spec in enumerate(data["specs"]):
        if not isinstance(spec, dict):
            raise schema.fail(where, f"specs[{i}]", f"must be a mapping, got {spec!r}")
        merged = {**defaults, **spec}
        schema.validate(merged, _spec_schema(required=True), f"{where} specs[{i}]")
    return {**data, "defaults": defaults}


def _nested(dotted: Mapping[str, Any]) -> dict[str, Any]:
    """``{"model.learning_rate": 1e-4}`` -> ``{"model": {"learning_rate": 1e-4}}`` (nested values merged)."""
    out: dict[str, Any] = {}
    for key, value in dotted.items():
        parts = str(key).split(".")
        if not all(parts):
            raise ValueError(f"set: bad key {key!r}")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"set: {key!r} conflicts with another key")
        if isinstance(value, Mapping) and isinstance(node.get(parts[-1]), dict):
            node[parts[-1]] = _config._deep_merge(node[parts[-1]], value)
        else:
            node[parts[-1]] = copy.deepcopy(value)
    return out


def _label(value: Any) -> str:
    return json.dumps(value, separators=(",", ":")) if not isinstance(value, str) else value


def _expand(spec: Mapping[str, Any], index: int) -> Iterator[tuple[str, dict[str, Any]]]:
    """The grid points of a (merged) spec: ``(name, spec without grid)``."""
    base_name = spec.get("name") or f"{spec['algo']}-{spec.get('base', 'pid')}-{index}"
    grid = spec.get("grid") or {}
    keys = sorted(grid)
    for values in itertools.product(*(grid[k] for k in keys)):
        point = {k: v for k, v in spec.items() if k != "grid"}
        point["set"] = dict(point.get("set") or {})
        for k, v in zip(keys, values, strict=True):
            if k.startswith("set."):
                point["set"][k[4:]] = v
            else:
                point[k] = v
        label = ",".join(f"{k.removeprefix('set.')}={_label(v)}" for k, v in zip(keys, values, strict=True))
        yield (f"{base_name}[{label}]" if keys else base_name), point


def plan_runs(sweep: Mapping[str, Any], out: str | Path) -> list[RunPlan]:
    """Every run of a sweep, its configuration built and validated, in file order.

    Parameters
    ----------
    sweep : mapping
        A sweep (:func:`load_sweep`).
    out : str or Path
        Root of the run folders.

    Returns
    -------
    list of RunPlan
        One per (spec, seed); raises ``ValueError`` naming the spec for a bad configuration, two
        specs of the same name, or two runs of the same configuration.
    """
    defaults = sweep.get("defaults") or {}
    plans: list[RunPlan] = []
    names: set[str] = set()
    hashes: dict[str, str] = {}
    for i, raw in enumerate(sweep["specs"]):
        merged = {**defaults, **raw, "set": {**(defaults.get("set") or {}), **(raw.get("set") or {})}}
        for name, point in _expand(merged, i):
            if name in names:
                raise ValueError(f"specs[{i}]: spec name {name!r} is used twice")
            names.add(name)
            seeds = point["seeds"]
            seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
            for seed in seeds:
                try:
                    cfg = _config.build_config(
                        point["algo"],
                        point.get("task", "DHC-Tracking-v0"),
                        point.get("base", "pid"),
                        point.get("drift", "random"),
                        seed,
                        timesteps=point.get("timesteps"),
                        overrides=_nested(point.get("set") or {}),
                        hyperparams=point.get("hyperparams"),
                    )
                except ValueError as exc:
                    raise ValueError(f"spec {name!r}: {' '.join(str(exc).split())}") from None
                h = _config.run_hash(cfg)
                if h in hashes:
                    raise ValueError(f"spec {name!r} seed {seed} is the same run as one of spec {hashes[h]!r}")
                hashes[h] = name
                plans.append(RunPlan(name, seed, cfg, h, _config.run_dir_for(cfg, out)))
    if len(plans) > MAX_RUNS:
        raise ValueError(f"the sweep has {len(plans)} runs, more than {MAX_RUNS}")
    return plans


# ----- what every worker does --------------------------------------------------------------------
def thread_env(numba_cache: str | Path | None) -> dict[str, str]:
    """Environment variables of a worker: one thread for OMP, MKL and numba; the pinned numba cache."""
    env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    return env


def _apply_env(env: Mapping[str, str]) -> None:
    for k, v in env.items():
        if k == "NUMBA_CACHE_DIR" and "numba" in sys.modules:
            continue  # numba read its configuration at import; this process keeps the cache it has
        os.environ[k] = v
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def _worker_init(env: Mapping[str, str]) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and stops the pool
    _apply_env(env)


def run_task(cfg: Mapping[str, Any], out: str, env: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Train one run (the unit of work of a worker): a configuration and paths in, a small dict out.

    Parameters
    ----------
    cfg : mapping
        A validated configuration (:func:`~dhc_bench.train.run.build_config`).
    out : str
        Root of the run folders (seen by every worker).
    env : mapping, optional
        Environment variables to set first (:func:`thread_env`).

    Returns
    -------
    dict
        ``run_hash``, ``run_dir``, ``host``, ``pid``, ``attempt`` (this task's start count, from
        a counter in ``{out}/.sweep/``) and ``wall_time_s``.
    """
    _apply_env(env or thread_env(None))
    h = _config.run_hash(cfg)
    counter = Path(out) / STATE_DIR / f"{h}.attempts"
    counter.parent.mkdir(parents=True, exist_ok=True)
    try:
        attempt = int(counter.read_text() or 0) + 1
    except (OSError, ValueError):
        attempt = 1
    counter.write_text(str(attempt))
    t0 = time.perf_counter()
    run_dir = _run.train(cfg, out, overwrite=True)
    return {
        "run_hash": h,
        "run_dir": str(run_dir),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "attempt": attempt,
        "wall_time_s": round(time.perf_counter() - t0, 3),
    }


def _attempts(out: str | Path, h: str) -> int:
    try:
        return int((Path(out) / STATE_DIR / f"{h}.attempts").read_text() or 0)
    except (OSError, ValueError):
        return 0


# ----- numba's cache -----------------------------------------------------------------------------
def default_numba_cache() -> Path:
    """The workers' ``NUMBA_CACHE_DIR``: ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/dhc-bench/numba``.

    (``~/.cache/dhc-bench/numba`` without ``XDG_CACHE_HOME``.) One folder per user and machine (or
    per shared home), kept between sweeps, so the kernels compile once, not once per sweep.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dhc-bench" / "numba"


def _warm_envs(envs: Sequence[tuple[str, Mapping[str, Any], int]]) -> None:
    import gymnasium as gym
    import numpy as np

    import dhc_env  # noqa: F401  (registers the IDs)

    for env_id, kwargs, n_envs in envs:
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        env.step(np.zeros(1, dtype=np.float32))
        env.close()
        venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
        venv.reset(seed=0)
        venv.step(np.zeros((n_envs, 1), dtype=np.float32))
        venv.close()


def _warm_list(plans: Sequence[RunPlan]) -> list[tuple[str, dict[str, Any], int]]:
    seen: dict[str, tuple[str, dict[str, Any], int]] = {}
    for p in plans:
        c = p.cfg
        for env_id, kw, n in (
            (c["task"], {"drift": c["drift"], **_config.env_kwargs_of(c)}, c["n_envs"]),
            (c["eval"]["env_id"], {"drift": (c["eval"]["scenarios"] or ["none"])[0]}, 1),
        ):
            key = json.dumps([env_id, kw, n], sort_keys=True, default=str)
            seen.setdefault(key, (env_id, kw, n))
    return list(seen.values())


def warm_numba_cache(plans: Sequence[RunPlan], numba_cache: str | Path) -> float:
    """Compile the env kernels the runs need into ``numba_cache`` once, before any worker starts.

    In this process if numba is not imported yet (``NUMBA_CACHE_DIR`` is then set here, as the
    workers get it), else in a subprocess.

    Parameters
    ----------
    plans : sequence of RunPlan
        The runs (their training and evaluation envs are built once).
    numba_cache : str or Path
        The cache folder (created).

    Returns
    -------
    float
        Wall time [s].
    """
    t0 = time.perf_counter()
    Path(numba_cache).mkdir(parents=True, exist_ok=True)
    envs = _warm_list(plans)
    if "numba" not in sys.modules:
        os.environ["NUMBA_CACHE_DIR"] = str(numba_cache)
        _warm_envs(envs)
    else:
        code = "import json, sys; from dhc_bench.train.sweep import _warm_envs; _warm_envs(json.loads(sys.argv[1]))"
        subprocess.run(
            [sys.executable, "-c", code, json.dumps(envs)],
            env={**os.environ, **thread_env(numba_cache)},
            check=True,
            timeout=900,
        )
    return time.perf_counter() - t0


# ----- the driver --------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    plans : list of RunPlan
        Every run of the sweep.
    submitted, finished, skipped, failed : int
        Runs sent to workers (first attempts), finished now, skipped as already finished
        (``--resume``), failed after their retries.
    retried : int
        Resubmissions (local engine) or attempts beyond the first (both engines).
    entries : list of Path
        Leaderboard entries written (``--submit``).
    timings : dict
        Wall times [s]: ``warm``, ``cluster`` (start), ``train``, ``evaluate``, ``total``.
    """

    plans: list[RunPlan]
    submitted: int = 0
    finished: int = 0
    skipped: int = 0
    failed: int = 0
    retried: int = 0
    entries: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)


class _Log:
    """The driver's ``sweep.jsonl`` (append only, one flushed line per event)."""

    def __init__(self, path: Path, sweep: str, engine: str) -> None:
        self.path, self.sweep, self.engine = path, sweep, engine
        path.parent.mkdir(parents=True, exist_ok=True)

    def __call__(self, plan: RunPlan, state: str, **extra: Any) -> None:
        row = {
            "time": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds"),
            "sweep": self.sweep,
            "engine": self.engine,
            "state": state,
            "run_hash": plan.run_hash,
            "spec": plan.spec,
            "seed": plan.seed,
            "run_dir": str(plan.run_dir),
            **extra,
        }
        with open(self.path, "a") as fh:
            fh.write(json.dumps(row, default=str) + "\n")


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:500]


def _run_local(
    todo: list[RunPlan], out: str, env: Mapping[str, str], workers: int, retries: int, log: _Log, res: SweepResult
) -> None:
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing import get_context

    pending = list(todo)
    first = True
    while pending:
        n = max(1, min(workers, len(pending)))
        seen = {p.run_hash: _attempts(out, p.run_hash) for p in pending}
        pool = ProcessPoolExecutor(n, mp_context=get_context("spawn"), initializer=_worker_init, initargs=(dict(env),))
        try:
            futures = {}
            for p in pending:
                futures[pool.submit(run_task, p.cfg, out, dict(env))] = p
                if first:
                    res.submitted += 1
                    log(p, "submitted")
            pending = []
            for fut in as_completed(futures):
                p = futures.pop(fut)
                try:
                    info = fut.result()
                except BrokenProcessPool:
                    started = _attempts(out, p.run_hash) > seen[p.run_hash]
                    tries = _attempts(out, p.run_hash)
                    if started and tries > retries:
                        res.failed += 1
                        res.errors[p.run_hash] = "its worker process died"
                        log(p, "failed", attempt=tries, error="its worker process died")
                    else:
                        res.retried += int(started)
                        log(p, "retry", attempt=tries, error="worker process died" if started else "pool broken")
                        pending.append(p)
                    continue
                except Exception as exc:
                    res.failed += 1
                    res.errors[p.run_hash] = _one_line(exc)
                    log(p, "failed", attempt=_attempts(out, p.run_hash), error=_one_line(exc))
                    continue
                res.finished += 1
                log(p, "finished", **{k: info[k] for k in ("host", "attempt", "wall_time_s")})
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in list(getattr(pool, "_processes", {}).values()):
                with contextlib.suppress(Exception):
                    proc.terminate()
            raise
        else:
            pool.shutdown(wait=True)
        first = False


def _dask_client(workers: int, address: str | None, env: Mapping[str, str]) -> tuple[Any, Any]:
    try:
        import logging

        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(NO_DASK) from None
    if address:
        return Client(address), None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
        env=dict(env),
    )
    return Client(cluster), cluster


def _run_dask(
    client: Any, todo: list[RunPlan], out: str, env: Mapping[str, str], retries: int, log: _Log, res: SweepResult
) -> None:
    from dask.distributed import as_completed

    ac = as_completed(with_results=False)
    by_key: dict[str, RunPlan] = {}
    for p in todo:
        fut = client.submit(
            run_task,
            p.cfg,
            out,
            dict(env),
            key=f"train-{p.run_hash[:16]}-{time.time_ns()}",
            pure=False,
            retries=retries,
        )
        by_key[fut.key] = p
        ac.add(fut)
        res.submitted += 1
        log(p, "submitted")
    for fut in ac:
        p = by_key.pop(fut.key)
        if fut.status == "finished":
            info = fut.result()
            res.finished += 1
            res.retried += max(0, int(info["attempt"]) - 1)
            log(p, "finished", **{k: info[k] for k in ("host", "attempt", "wall_time_s")})
        else:
            exc = fut.exception()
            res.failed += 1
            res.errors[p.run_hash] = _one_line(exc)
            log(p, "failed", attempt=_attempts(out, p.run_hash), error=_one_line(exc))
        fut.release()


def _warm_remote(client: Any, plans: Sequence[RunPlan]) -> None:
    """Warm each host's numba cache once, on one worker per host."""
    per_host: dict[str, str] = {}
    for addr, info in client.scheduler_info()["workers"].items():
        per_host.setdefault(info.get("host", addr), addr)
    if per_host:
        client.run(_warm_envs, _warm_list(plans), workers=list(per_host.values()))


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
    suite: str = "standard",
    client: Any = None,
    progress: bool = True,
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
    suite : str
        The evaluation suite (``submit``).
    client : dask.distributed.Client, optional
        An existing client (``engine="dask"``; not closed).
    progress : bool
        Print one line per finished run.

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
    out_dir = str(out or sweep.get("out") or "runs")
    plans = plan_runs(sweep, out_dir)
    res = SweepResult(plans)
    if submit and root is None:
        raise ValueError("--submit needs --root DIR, the leaderboard folder")
    if submit and not Path(root).is_dir():  # type: ignore[arg-type]
        raise ValueError(f"--root {root}: no such leaderboard folder")
    todo: list[RunPlan] = []
    log = _Log(Path(out_dir) / LOG_NAME, str(sweep.get("name") or Path(path).stem), engine)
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
        if todo or (submit and engine == "dask"):
            res.timings["warm"] = round(warm_numba_cache(todo or plans, cache), 3)
        if engine == "dask" and (todo or submit):
            t0 = time.perf_counter()
            if client is None:
                own_client, cluster = _dask_client(n_workers, address, env)
                client = own_client
                if address:
                    _warm_remote(client, todo or plans)
            res.timings["cluster"] = round(time.perf_counter() - t0, 3)
        t0 = time.perf_counter()
        if todo:
            if progress:
                print(f"sweep: {len(todo)} runs to train ({res.skipped} finished already) on {engine}", flush=True)
            if engine == "local":
                _run_local(todo, out_dir, env, n_workers, retries, log, res)
            else:
                _run_dask(client, todo, out_dir, env, retries, log, res)
        res.timings["train"] = round(time.perf_counter() - t0, 3)
        if submit and not res.failed:
            t0 = time.perf_counter()
            res.entries = _submit(plans, suite, str(root), engine, client, n_workers, progress)
            res.timings["evaluate"] = round(time.perf_counter() - t0, 3)
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    res.timings["total"] = round(time.perf_counter() - t_start, 3)
    return res


def _submit(
    plans: Sequence[RunPlan], suite: str, root: str, engine: str, client: Any, workers: int, progress: bool
) -> list[Path]:
    """Evaluate every spec's agents (one per seed) on ``suite``; submit one entry per spec."""
    from dhc_bench.board.entries import submit
    from dhc_bench.board.submission import build_entry, reference_results
    from dhc_bench.eval.suite import get_suite, run_suite

    s = get_suite(suite)
    specs: dict[str, list[str]] = {}
    for p in plans:
        specs.setdefault(p.spec, []).append(str(p.run_dir / "agent"))
    refs = reference_results(s, root=root, workers=workers)
    written = []
    for name, agents in specs.items():
        if engine == "dask":
            from dhc_bench.train.distributed import run_suites_dask

            results = run_suites_dask(agents, s, client)
        else:
            results = [run_suite(a, s, workers=workers, progress=False) for a in agents]
        entry = build_entry(agents, suite=s, results=results, name=name, references=refs, progress=False, root=root)
        path = submit(entry, root)
        written.append(path)
        if progress:
            print(f"submitted {name} ({len(agents)} seeds): {path}", flush=True)
    return written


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
    parser.add_argument("--suite", default="standard", help="evaluation suite of --submit (default: standard)")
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
        out = args.out or sweep.get("out") or "runs"
        plans = plan_runs(sweep, out)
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
    )
    t = res.timings
    print(
        f"sweep: {res.finished} finished, {res.skipped} skipped, {res.failed} failed, {res.retried} retried "
        f"of {len(res.plans)} runs in {t.get('total', 0):.1f} s (warm {t.get('warm', 0):.1f} s, "
        f"cluster {t.get('cluster', 0):.1f} s, train {t.get('train', 0):.1f} s)"
    )
    for h, err in res.errors.items():
        print(f"  failed {h[:8]}: {err}")
    return 1 if res.failed else 0
