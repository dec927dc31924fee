"""The engines of ``dhc-bench sweep``: what a worker runs, numba's cache, local processes and Dask.

:func:`run_task` is the unit of work of a worker (a configuration and paths in, a small dict out;
:func:`thread_env` gives its environment variables). :func:`warm_numba_cache` compiles the env
kernels once before any worker starts (:func:`default_numba_cache` is the folder the workers
share). The local engine runs the tasks in a ``ProcessPoolExecutor`` of spawned processes and
resubmits the runs of a broken pool; the Dask engine submits them to a ``LocalCluster`` or a
running scheduler (``pip install 'dhc-bench[dask]'``). Both count what happens in a
:class:`SweepResult` and log it to the driver's ``sweep.jsonl``; :mod:`dhc_bench.train.sweep`
drives them and re-exports the public names here.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.agents.schema import one_line
from dhc_bench.train import config as _config
from dhc_bench.train import run as _run
from dhc_bench.train.distributed import connect
from dhc_bench.train.sweep_plan import RunPlan

__all__ = [
    "ENGINES",
    "NO_DASK",
    "STATE_DIR",
    "SweepLog",
    "SweepResult",
    "apply_env",
    "dask_client",
    "default_numba_cache",
    "run_dask",
    "run_local",
    "run_task",
    "thread_env",
    "warm_numba_cache",
    "warm_remote",
    "worker_init",
]

#: ``--engine`` choices.
ENGINES: tuple[str, ...] = ("local", "dask")
#: Folder of the tasks' attempt counters, in the output folder.
STATE_DIR: str = ".sweep"
#: The one line printed when ``--engine dask`` is asked for without Dask installed.
NO_DASK: str = "--engine dask needs Dask distributed: pip install 'dhc-bench[dask]' (or use --engine local)"


# ----- what every worker does --------------------------------------------------------------------
def thread_env(numba_cache: str | Path | None) -> dict[str, str]:
    """Environment variables of a worker: one thread for OMP, MKL and numba; the pinned numba cache.

    Parameters
    ----------
    numba_cache : str or Path, optional
        The numba cache folder the workers share (``NUMBA_CACHE_DIR``); None leaves numba's own.

    Returns
    -------
    dict of str to str
        ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` and ``NUMBA_NUM_THREADS`` set to ``"1"``, and
        ``NUMBA_CACHE_DIR`` when ``numba_cache`` is given.
    """
    env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    return env


def apply_env(env: Mapping[str, str]) -> None:
    """Set a worker's environment variables (:func:`thread_env`) and one torch thread, in this process.

    ``NUMBA_CACHE_DIR`` is left alone once numba is imported (numba read it at import).

    Parameters
    ----------
    env : mapping of str to str
        The variables to set (e.g. ``OMP_NUM_THREADS``).
    """
    for k, v in env.items():
        if k == "NUMBA_CACHE_DIR" and "numba" in sys.modules:
            continue  # numba read its configuration at import; this process keeps the cache it has
        os.environ[k] = v
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def worker_init(env: Mapping[str, str]) -> None:
    """Initializer of a worker process: ignore Ctrl-C (the driver stops the pool), then :func:`apply_env`.

    Parameters
    ----------
    env : mapping of str to str
        The variables to set in the worker.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and stops the pool
    apply_env(env)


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
    apply_env(env or thread_env(None))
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
        code = "import json, sys; from dhc_bench.train.engines import _warm_envs; _warm_envs(json.loads(sys.argv[1]))"
        subprocess.run(
            [sys.executable, "-c", code, json.dumps(envs)],
            env={**os.environ, **thread_env(numba_cache)},
            check=True,
            timeout=900,
        )
    return time.perf_counter() - t0


# ----- the engines -------------------------------------------------------------------------------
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
    rejected : dict
        ``{spec: failures}`` of the residual specs not submitted because they fail the safety
        rule (:func:`dhc_bench.train.safety.deploy_spec`).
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
    rejected: dict[str, list[str]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)


def repair_torn_line(path: Path) -> str | None:
    """Make a JSON-lines log end with a newline before anything is appended to it.

    A writer killed mid-line leaves a last line without its newline, onto which the next event
    would be appended (both lines then unreadable). A last line that is whole JSON only lacks its
    newline, which is added; one that is not (torn) is cut off, back to the previous newline.

    Parameters
    ----------
    path : Path
        The log (``sweep.jsonl``); nothing is done if it does not exist or ends with a newline.

    Returns
    -------
    str or None
        ``"newline added"``, ``"torn line removed"`` or None (nothing to repair).
    """
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return None
    if size == 0:
        return None
    with open(path, "rb+") as fh:
        fh.seek(max(0, size - (1 << 20)))
        tail = fh.read()
        if tail.endswith(b"\n"):
            return None
        cut = tail.rfind(b"\n") + 1  # 0 when the (last MiB of the) file is one line
        last = tail[cut:]
        try:
            json.loads(last)
        except (UnicodeDecodeError, json.JSONDecodeError):
            fh.truncate(size - len(last))
            return "torn line removed"
        fh.seek(0, os.SEEK_END)
        fh.write(b"\n")
        return "newline added"


class SweepLog:
    """The driver's ``sweep.jsonl`` (append only, one flushed line per event); call it to log one.

    Parameters
    ----------
    path : Path
        The log file (its folder is made; a torn last line is repaired).
    sweep : str
        The sweep's name, written on every line.
    engine : str
        The engine (``"local"`` or ``"dask"``), written on every line.
    """

    def __init__(self, path: Path, sweep: str, engine: str) -> None:
        self.path, self.sweep, self.engine = path, sweep, engine
        path.parent.mkdir(parents=True, exist_ok=True)
        repair_torn_line(path)

    def __call__(self, plan: RunPlan, state: str, **extra: Any) -> None:
        """Append one event line (flushed).

        Parameters
        ----------
        plan : RunPlan
            The run the event is about.
        state : str
            What happened (``"finished"``, ``"failed"``, ``"retry"``, ...).
        **extra : Any
            More fields of the line (JSON-serializable).
        """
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


def _failure_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {one_line(exc)}"[:500]


def run_local(
    todo: list[RunPlan], out: str, env: Mapping[str, str], workers: int, retries: int, log: SweepLog, res: SweepResult
) -> None:
    """Train ``todo`` in a pool of spawned local processes, retrying a failed run, filling ``res``.

    Parameters
    ----------
    todo : list of RunPlan
        The runs to train.
    out : str
        The sweep's output folder.
    env : mapping of str to str
        The workers' environment variables (:func:`worker_init`).
    workers : int
        Worker processes, >= 1.
    retries : int
        Extra attempts of a failed run, >= 0.
    log : SweepLog
        The sweep's log.
    res : SweepResult
        Filled with the finished and failed runs.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing import get_context

    pending = list(todo)
    first = True
    while pending:
        n = max(1, min(workers, len(pending)))
        seen = {p.run_hash: _attempts(out, p.run_hash) for p in pending}
        pool = ProcessPoolExecutor(n, mp_context=get_context("spawn"), initializer=worker_init, initargs=(dict(env),))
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
                    res.errors[p.run_hash] = _failure_line(exc)
                    log(p, "failed", attempt=_attempts(out, p.run_hash), error=_failure_line(exc))
                    continue
                res.finished += 1
                log(p, "finished", **{k: info[k] for k in ("host", "attempt", "wall_time_s")})
        except BaseException:
            procs = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                with contextlib.suppress(Exception):
                    proc.terminate()
            raise
        else:
            pool.shutdown(wait=True)
        first = False


def dask_client(workers: int, address: str | None, env: Mapping[str, str]) -> tuple[Any, Any]:
    """A Dask client: connected to ``address``, else on a new local cluster of ``workers`` processes.

    Parameters
    ----------
    workers : int
        Worker processes of a local cluster, >= 1 (ignored with ``address``).
    address : str or None
        A running scheduler's address, or ``None`` for a local cluster.
    env : mapping of str to str
        The workers' environment variables (:func:`apply_env`).

    Returns
    -------
    tuple
        ``(client, cluster)``; ``cluster`` is ``None`` when connected to ``address``.

    Raises
    ------
    ValueError
        When Dask is not installed (:data:`NO_DASK`).
    """
    try:
        import logging

        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(NO_DASK) from None
    if address:
        return connect(address), None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
        env=dict(env),
    )
    return Client(cluster), cluster


def run_dask(
    client: Any, todo: list[RunPlan], out: str, env: Mapping[str, str], retries: int, log: SweepLog, res: SweepResult
) -> None:
    """Train ``todo`` on a Dask cluster, retrying a failed run, filling ``res``.

    Parameters
    ----------
    client : dask.distributed.Client
        The cluster's client (:func:`dask_client`).
    todo : list of RunPlan
        The runs to train.
    out : str
        The sweep's output folder (shared by the workers).
    env : mapping of str to str
        The workers' environment variables.
    retries : int
        Extra attempts of a failed run, >= 0.
    log : SweepLog
        The sweep's log.
    res : SweepResult
        Filled with the finished and failed runs.
    """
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
            res.errors[p.run_hash] = _failure_line(exc)
            log(p, "failed", attempt=_attempts(out, p.run_hash), error=_failure_line(exc))
        fut.release()


def warm_remote(client: Any, plans: Sequence[RunPlan]) -> None:
    """Warm each host's numba cache once, on one worker per host.

    Parameters
    ----------
    client : dask.distributed.Client
        The cluster's client.
    plans : sequence of RunPlan
        The runs whose environments are warmed.
    """
    per_host: dict[str, str] = {}
    for addr, info in client.scheduler_info()["workers"].items():
        per_host.setdefault(info.get("host", addr), addr)
    if per_host:
        client.run(_warm_envs, _warm_list(plans), workers=list(per_host.values()))
