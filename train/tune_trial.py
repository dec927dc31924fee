"""One trial of a study: train the recipe at the trial's parameters, report, prune, score.

:func:`run_trial` is the unit of work of a worker (plain data in, a small dict out): it trains the
trial's run configuration (:func:`dhc_bench.train.tune_space.trial_config`) in ``reports`` chunks,
scores the policy on the intermediate cells after each chunk but the last and asks the median
pruner (run on a copy of the completed trials' values, so that a batch's trials do not see each
other), then scores the exported agent on the objective's cells (:func:`score_cells`).
:class:`TrialRunner` runs a batch of them on the sweep's engines (:mod:`dhc_bench.train.engines`:
local processes or Dask). The study that asks and tells them is :mod:`dhc_bench.train.tune`.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import socket
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dhc_bench.train import config as _config
from dhc_bench.train import engines as _engines
from dhc_bench.train.tune_cells import OBJECTIVE_SUITE, check_tuning_cells

__all__ = ["TrialRunner", "run_trial", "score_cells"]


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


def score_cells(agent: Any, cells: Sequence[Any]) -> list[dict[str, Any]]:
    """Run an agent on cells of the ``validation`` suite (refusing any other, :func:`check_tuning_cells`).

    Parameters
    ----------
    agent : Any
        What :func:`dhc_bench.eval.suite.run_cell` runs: an agent name (``"pid"``) or an exported
        agent's folder (built afresh per cell), an object with SB3's ``predict``, or a factory
        called with the cell's env.
    cells : sequence of Cell
        Cells of ``validation``, none an episode of a test suite.

    Returns
    -------
    list of dict
        One row per cell (:meth:`dhc_bench.eval.suite.CellResult.to_dict`), in the cells' order.

    Raises
    ------
    ValueError
        One line, for a cell not of ``validation`` or shared with a test suite.
    """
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

    spec = _config.residual_spec_of(cfg)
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
                    rows = score_cells(agent, cells)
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
        ``number``, ``cfg`` (:func:`~dhc_bench.train.tune_space.trial_config`), ``out`` (the trial's folder),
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
    _engines.apply_env(payload.get("env") or _engines.thread_env(None))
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
        rows = score_cells(str(run_dir / "agent"), [Cell(*c) for c in payload["cells"]])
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
class TrialRunner:
    """Runs a batch of trials on the sweep's engines and returns their outcomes in order.

    Parameters
    ----------
    engine : {"local", "dask"}
        Local processes (a spawned ``ProcessPoolExecutor``, kept between batches) or Dask tasks.
    workers : int
        Worker processes of the local pool, or of the Dask cluster started when neither
        ``address`` nor ``client`` is given.
    address : str or None
        Scheduler address of a running Dask cluster.
    env : mapping of str to str
        Environment variables of the workers (:func:`~dhc_bench.train.engines.thread_env`).
    client : dask.distributed.Client or None
        An existing client (not closed by :meth:`close`).
    """

    def __init__(self, engine: str, workers: int, address: str | None, env: Mapping[str, str], client: Any) -> None:
        self.engine, self.workers, self.env = engine, workers, dict(env)
        self.pool: Any = None
        self.client, self.cluster, self.own = client, None, False
        if engine == "dask" and client is None:
            self.client, self.cluster = _engines.dask_client(workers, address, env)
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
                self.workers, mp_context=get_context("spawn"), initializer=_engines.worker_init, initargs=(self.env,)
            )
        return self.pool

    def run(self, payloads: Sequence[Mapping[str, Any]]) -> list[Any]:
        """Run a batch of trials and wait for all of them.

        Parameters
        ----------
        payloads : sequence of mapping
            The trials' :func:`run_trial` payloads.

        Returns
        -------
        list
            Each payload's :func:`run_trial` result, or the exception it raised, in order.
        """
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
        """Shut the local pool down (a new one starts with the next batch).

        Parameters
        ----------
        kill : bool
            Cancel the queued trials and terminate the worker processes (read before the
            shutdown, which forgets them) instead of waiting for them.
        """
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
        """Close the local pool (:meth:`close_pool`) and the Dask cluster this runner started.

        Parameters
        ----------
        kill : bool
            Terminate the local workers instead of waiting for them.
        """
        self.close_pool(kill)
        if self.own:
            with contextlib.suppress(Exception):
                self.client.close()
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close()
