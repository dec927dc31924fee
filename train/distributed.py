"""Suite evaluation on Dask distributed: every cell of a suite is one Dask task.

:func:`run_suite_dask` returns exactly what :func:`dhc_bench.eval.suite.run_suite` returns (with
any number of workers): one :class:`~dhc_bench.eval.suite.CellResult` per cell, in the suite's
cell order, each computed by :func:`~dhc_bench.eval.suite.run_cell` in a worker. A task receives
the agent's name or folder, the suite and the cell (never an agent or an env) and caps torch and
OMP at one thread; results are gathered as they complete and their futures released, so that a
worker that dies later holds nothing Dask would recompute.

Dask is an optional extra: ``pip install 'dhc-bench[dask]'``. With ``client=None`` a
``LocalCluster`` of one-thread worker processes is started for the call.

Examples
--------
>>> from dask.distributed import Client, LocalCluster          # doctest: +SKIP
>>> client = Client(LocalCluster(n_workers=2, threads_per_worker=1))  # doctest: +SKIP
>>> results = run_suite_dask("pid", "quick", client)          # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

from dhc_bench.eval.suite import Cell, CellResult, Suite, get_suite, limit_threads, run_cell

__all__ = ["CONNECT_TIMEOUT", "NO_DASK", "connect", "dask_client", "run_cell_task", "run_suite_dask", "run_suites_dask"]


def run_cell_task(agent_spec: str, suite: Suite, cell: Cell) -> CellResult:
    """:func:`~dhc_bench.eval.suite.run_cell` in a worker capped at one thread (:func:`.limit_threads`).

    Parameters
    ----------
    agent_spec : str
        Agent name or saved-agent folder, built afresh in the worker.
    suite : Suite
        The suite (its env kwargs).
    cell : Cell
        The cell to run.

    Returns
    -------
    CellResult
        The cell's metrics [SI], total reward and termination flag.
    """
    limit_threads()
    return run_cell(agent_spec, suite, cell)


#: The one line said when Dask is asked for but not installed.
NO_DASK: str = "Dask evaluation needs Dask distributed: pip install 'dhc-bench[dask]'"
#: How long joining a running scheduler (``--address``) may take before it is an error [s].
CONNECT_TIMEOUT: float = 10.0


def connect(address: str, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A Dask client of the scheduler at ``address``, or a one-line ``ValueError`` after ``timeout``.

    Parameters
    ----------
    address : str
        The scheduler's address, e.g. ``tcp://10.0.0.5:8786``.
    timeout : float
        Seconds to wait for the scheduler to answer [s].

    Returns
    -------
    dask.distributed.Client
        The connected client (the caller closes it).
    """
    try:
        from dask.distributed import Client
    except ImportError:
        raise ValueError(NO_DASK) from None
    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ValueError(f"--address {address}: no Dask scheduler answered within {timeout:g} s ({reason})") from None


@contextlib.contextmanager
def dask_client(workers: int | None = None, address: str | None = None) -> Iterator[Any]:
    """A Dask client for the block: of the scheduler at ``address``, or of a local cluster; closed at the end.

    Parameters
    ----------
    workers : int, optional
        One-thread worker processes of the local cluster (default ``min(2, os.cpu_count())``).
    address : str, optional
        Scheduler address of a running cluster (then ``workers`` is ignored).

    Yields
    ------
    dask.distributed.Client
        The client. Raises ``ValueError`` (one line) when Dask is not installed.
    """
    try:
        import logging

        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(NO_DASK) from None
    if address:
        client = connect(address)
        try:
            yield client
        finally:
            client.close()
        return
    n = max(1, int(workers or min(2, os.cpu_count() or 1)))
    env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=env,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_suites_dask(
    agent_specs: Sequence[str],
    suite: str | Suite = "standard",
    client: Any = None,
    cells: Iterable[Cell] | None = None,
    workers: int | None = None,
) -> list[list[CellResult]]:
    """Evaluate several agents (e.g. one per training seed) on a suite, all cells of all agents at once.

    Parameters
    ----------
    agent_specs : sequence of str
        Agent names or saved-agent folders (seen by every worker).
    suite : str or Suite
        A suite or its name.
    client : dask.distributed.Client, optional
        The client (default: a ``LocalCluster`` of ``workers`` one-thread processes for this call).
    cells : iterable of Cell, optional
        Restrict to these cells (default: all).
    workers : int, optional
        Workers of the local cluster started when ``client`` is None (default 2).

    Returns
    -------
    list of list of CellResult
        Per agent, what ``run_suite(agent, suite, workers=1, cells=cells)`` returns.
    """
    if client is None:
        with dask_client(workers) as own:
            return run_suites_dask(agent_specs, suite, own, cells)
    from dask.distributed import as_completed

    s = get_suite(suite)
    todo = list(s.cells() if cells is None else cells)
    specs = list(agent_specs)
    ac = as_completed(with_results=False)
    where: dict[str, tuple[int, int]] = {}
    for a, spec in enumerate(specs):
        for c, cell in enumerate(todo):
            fut = client.submit(run_cell_task, spec, s, cell, pure=False)
            where[fut.key] = (a, c)
            ac.add(fut)
    out: list[list[CellResult | None]] = [[None] * len(todo) for _ in specs]
    for fut in ac:
        a, c = where.pop(fut.key)
        try:
            out[a][c] = fut.result()
        finally:
            fut.release()
    return [list(row) for row in out]  # type: ignore[arg-type]


def run_suite_dask(
    agent_spec: str,
    suite: str | Suite = "standard",
    client: Any = None,
    cells: Iterable[Cell] | None = None,
    workers: int | None = None,
) -> list[CellResult]:
    """Evaluate one agent on every cell of a suite, one Dask task per cell.

    Parameters
    ----------
    agent_spec : str
        Agent name or saved-agent folder (:func:`dhc_bench.agents.registry.make_agent`).
    suite : str or Suite
        A suite or its name.
    client : dask.distributed.Client, optional
        The client (default: a local cluster for this call).
    cells : iterable of Cell, optional
        Restrict to these cells (default: all).
    workers : int, optional
        Workers of the local cluster started when ``client`` is None.

    Returns
    -------
    list of CellResult
        Equal, cell for cell, to ``run_suite(agent_spec, suite, workers=1, cells=cells)``.
    """
    return run_suites_dask([agent_spec], suite, client, cells, workers)[0]
