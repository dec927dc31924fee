"""Ctrl-C on the local engine: the workers are terminated and the interrupt goes up as it is.

``ProcessPoolExecutor.shutdown()`` sets the pool's ``_processes`` to ``None`` on Python 3.11 (it
forgets its workers), so the worker processes must be read before the shutdown. A stub pool that
behaves that way stands in for the real one: no process is started, and the interrupt arrives at a
known point (the first ``submit``, or a trial's ``result``), so these tests cannot race.
"""

from __future__ import annotations

import concurrent.futures
from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import pytest

from dhc_bench.train import engines
from dhc_bench.train.tune_trial import TrialRunner


class _Proc:
    def __init__(self) -> None:
        self.terminated = False

    def terminate(self) -> None:
        self.terminated = True


class _InterruptedPool:
    """A pool whose ``submit`` is interrupted (Ctrl-C) and whose shutdown forgets its processes."""

    made: ClassVar[list[_InterruptedPool]] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._processes: dict[int, _Proc] | None = {1: _Proc(), 2: _Proc()}
        self.procs = list(self._processes.values())
        self.shutdowns: list[dict[str, Any]] = []
        _InterruptedPool.made.append(self)

    def submit(self, fn: Any, *args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.shutdowns.append({"wait": wait, "cancel_futures": cancel_futures})
        self._processes = None  # as CPython 3.11's ProcessPoolExecutor.shutdown does


def test_ctrl_c_on_a_local_sweep_terminates_its_workers_and_raises_the_interrupt(tmp_path, monkeypatch):
    _InterruptedPool.made.clear()
    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _InterruptedPool)
    plan = SimpleNamespace(run_hash="0123456789abcdef", cfg={})
    res = engines.SweepResult(plans=[plan])
    logged: list[str] = []
    with pytest.raises(KeyboardInterrupt):
        engines.run_local([plan], str(tmp_path), {}, 2, 0, lambda p, state, **kw: logged.append(state), res)
    (pool,) = _InterruptedPool.made
    assert pool.shutdowns == [{"wait": False, "cancel_futures": True}]
    assert all(proc.terminated for proc in pool.procs)
    assert logged == [] and res.submitted == 0


def test_ctrl_c_on_a_local_study_terminates_its_workers(tmp_path: Path) -> None:
    runner = TrialRunner("local", 2, None, {}, None)
    pool = _InterruptedPool()
    runner.pool = pool
    with pytest.raises(KeyboardInterrupt):
        runner.run([{"number": 0}])
    runner.close(kill=True)
    assert runner.pool is None
    assert pool.shutdowns == [{"wait": False, "cancel_futures": True}]
    assert all(proc.terminated for proc in pool.procs)
