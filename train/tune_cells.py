"""The cells a study is scored on: the ``validation`` suite only, never an episode of a test suite.

A study's objective and its intermediate reports are scores on cells of :data:`OBJECTIVE_SUITE`
(chosen by the space file's ``objective`` block, :func:`objective_cells`). The test suites
(:data:`TEST_SUITES`) never enter tuning: :func:`check_tuning_cells` refuses them, and any cell of
``validation`` that is the same episode as one of theirs (:func:`shared_episodes`), wherever cells
are chosen (:func:`dhc_bench.train.tune_space.load_space`) or run
(:func:`dhc_bench.train.tune_trial.score_cells`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "DEFAULT_INTERMEDIATE",
    "OBJECTIVE_SUITE",
    "TEST_SUITES",
    "check_tuning_cells",
    "objective_cells",
    "shared_episodes",
]

#: The one suite a study may be scored on.
OBJECTIVE_SUITE: str = "validation"
#: The test suites: never part of tuning (:func:`check_tuning_cells`).
TEST_SUITES: tuple[str, ...] = ("standard", "heldout")
#: The intermediate cells when the file does not choose them: per task, the soft corner of the
#: training box (every hydraulic field at its soft end, 2 periods of delay) and the training
#: scenario on the first validation seed (6 of the 39 cells).
DEFAULT_INTERMEDIATE: dict[str, Any] = {"scenarios": ["box_soft", "randomized"], "seeds": [100]}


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
