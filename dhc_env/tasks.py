"""The tasks of the benchmark, one record each: reference, registered IDs, ranking metric, scored costs.

Every list that names the tasks is a view of :data:`TASKS`: the reference of ``DHCEnv(task=...)``,
the registered Gymnasium IDs (:data:`dhc_env.ENV_IDS`), the metric each task is ranked by
(:data:`dhc_bench.eval.metrics.PRIMARY_METRICS`), the metric keys it reports
(:data:`dhc_bench.eval.metrics.TASK_METRIC_KEYS`: the generic metrics plus those defined for it),
its scored costs and their floors (:data:`dhc_bench.eval.scores.COST_COMPONENTS`) and the columns
of the leaderboard (:func:`board_tasks`). Adding a task is a :class:`~dhc_env.references.Reference`
subclass and one :func:`register_task` call; ``tests/test_tasks.py`` adds one in a fixture and sees it
registered, scored and rendered.

This module has no Gymnasium import at module level (:func:`register_task` registers the IDs).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

from .references import (
    MicroStepReference,
    RampReference,
    Reference,
    StepReference,
    TrackingReference,
    TriangleReference,
)

__all__ = [
    "ENCODER_HALF_COUNT",
    "ENV_IDS",
    "EPISODE_STEPS",
    "SETTLED_SPAN",
    "TASKS",
    "VERSIONS",
    "Cost",
    "Task",
    "TaskView",
    "board_tasks",
    "register_task",
    "unregister_task",
]

#: Half a count of the v1 linear encoder (0.1 um resolution) [m]: the floor of every error cost.
ENCODER_HALF_COUNT: float = 0.05e-6
#: Length of the window after the start transient, ``t >= 0.2 s`` of the 2-s episode [s].
SETTLED_SPAN: float = 1.8
#: Plant versions every task is registered on (``DHC-<Name>-v0``: the paper's ideal plant; v1: realistic).
VERSIONS: tuple[int, ...] = (0, 1)
#: Steps of every registered episode (2 s at the 1 kHz control rate).
EPISODE_STEPS: int = 2000


@dataclass(frozen=True)
class Cost:
    """One cost component of a task's score.

    Attributes
    ----------
    key : str
        A key of :data:`dhc_bench.eval.metrics.METRICS` (lower is better, >= 0).
    floor : float
        ``J_floor`` [the metric's unit]: the cost below which the scale does not distinguish.
    why : str
        What the floor is.
    """

    key: str
    floor: float
    why: str


@dataclass(frozen=True)
class Task:
    """One task of the benchmark.

    Attributes
    ----------
    name : str
        The task name of ``DHCEnv(task=...)`` and of results (``"step"``).
    id_name : str
        The name in its Gymnasium IDs, ``DHC-<id_name>-v<version>`` (``"Step"``).
    reference : Reference
        The reference trajectory and load profile.
    primary_metric : str
        The metric key it is ranked by, lower is better.
    costs : tuple of Cost
        The costs its cell score is made of (empty: not scored, e.g. a training task).
    board : bool
        Whether the leaderboard shows a column for it.
    description : str
        One line for tables.
    """

    name: str
    id_name: str
    reference: Reference
    primary_metric: str
    costs: tuple[Cost, ...] = ()
    board: bool = False
    description: str = ""

    def env_id(self, version: int) -> str:
        """The registered Gymnasium ID of this task on plant ``version``.

        Parameters
        ----------
        version : int
            Plant version, one of :data:`VERSIONS` (not checked here: an unknown version gives an
            ID that is not registered).

        Returns
        -------
        str
            ``"DHC-<id_name>-v<version>"``, e.g. ``"DHC-Step-v0"``.
        """
        return f"DHC-{self.id_name}-v{version}"

    @property
    def env_ids(self) -> tuple[str, ...]:
        """Its registered IDs, one per plant version (:data:`VERSIONS`)."""
        return tuple(self.env_id(v) for v in VERSIONS)


#: Every task, by name, in registration order.
TASKS: dict[str, Task] = {}
#: Registered IDs and their task names (kept up to date by :func:`register_task`).
ENV_IDS: dict[str, str] = {}

T = TypeVar("T")


class TaskView(Mapping[str, T], Generic[T]):
    """A read-only mapping ``task name -> f(task)`` over :data:`TASKS`, computed on access.

    Parameters
    ----------
    f : callable
        ``f(task) -> value``.
    only : callable, optional
        ``only(task) -> bool``: the tasks the view holds (default all).
    """

    def __init__(self, f: Callable[[Task], T], only: Callable[[Task], bool] | None = None) -> None:
        self._f, self._only = f, only

    def _names(self) -> list[str]:
        return [n for n, t in TASKS.items() if self._only is None or self._only(t)]

    def __getitem__(self, name: str) -> T:
        task = TASKS.get(name)
        if task is None or (self._only is not None and not self._only(task)):
            raise KeyError(name)
        return self._f(task)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def __repr__(self) -> str:
        return f"TaskView({dict(self.items())!r})"


def board_tasks() -> tuple[str, ...]:
    """The task names the leaderboard shows a column for, in registration order."""
    return tuple(n for n, t in TASKS.items() if t.board)


def register_task(task: Task, *, gym_register: bool = True) -> Task:
    """Add ``task`` to :data:`TASKS` and register its Gymnasium IDs (one per plant version).

    Parameters
    ----------
    task : Task
        The record.
    gym_register : bool
        Register ``DHC-<id_name>-v0`` and ``-v1`` with Gymnasium (entry point
        :class:`dhc_env.env.DHCEnv`, vector entry point :class:`dhc_env.vector.DHCVectorEnv`,
        2000 steps), skipping IDs already registered.

    Returns
    -------
    Task
        The record.

    Raises
    ------
    ValueError
        For a name or ID name already taken or not an identifier, a reference that is not a
        :class:`~dhc_env.references.Reference`, or a cost with a non-finite or non-positive floor.
    """
    if not isinstance(task, Task):
        raise ValueError(f"task must be a Task record, got {type(task).__name__}")
    if not task.name.isidentifier() or not task.id_name.isidentifier():
        raise ValueError(f"task name and id_name must be identifiers, got {task.name!r}, {task.id_name!r}")
    if task.name in TASKS or any(t.id_name == task.id_name for t in TASKS.values()):
        raise ValueError(f"task {task.name!r} (IDs DHC-{task.id_name}-v*) is already registered")
    if not isinstance(task.reference, Reference):
        raise ValueError(f"reference of task {task.name!r} must be a Reference, got {type(task.reference).__name__}")
    for c in task.costs:
        if not (isinstance(c, Cost) and math.isfinite(c.floor) and c.floor > 0):
            raise ValueError(f"cost of task {task.name!r} must be a Cost with a finite floor > 0, got {c!r}")
    TASKS[task.name] = task
    _index_ids()
    if gym_register:
        from gymnasium.envs.registration import register, registry

        for v in VERSIONS:
            if task.env_id(v) not in registry:
                register(
                    id=task.env_id(v),
                    entry_point="dhc_env.env:DHCEnv",
                    vector_entry_point="dhc_env.vector:DHCVectorEnv",
                    kwargs={"task": task.name, "version": v},
                    max_episode_steps=EPISODE_STEPS,
                )
    return task


def unregister_task(name: str) -> None:
    """Remove a task added by :func:`register_task` (and its Gymnasium IDs); for tests and plugins.

    Parameters
    ----------
    name : str
        The task name.
    """
    task = TASKS.pop(name)
    _index_ids()
    from gymnasium.envs.registration import registry

    for v in VERSIONS:
        registry.pop(task.env_id(v), None)


def _index_ids() -> None:
    """Rebuild :data:`ENV_IDS` in place: every task's v0 ID, then every task's v1 ID."""
    ENV_IDS.clear()
    ENV_IDS.update({t.env_id(v): t.name for v in VERSIONS for t in TASKS.values()})


_E = ENCODER_HALF_COUNT
_HALF = "half an encoder count (0.05 um)"
_SETTLED = Cost("iae_settled", _E * SETTLED_SPAN, f"{_HALF} over t >= 0.2 s")
_COUNT = "one encoder count (0.1 um) of limit cycle"

# The costs of each task and their floors (all after the start transient; reasons in docs/scoring.md).
register_task(
    Task(
        "step",
        "Step",
        StepReference(),
        "p2p_post_load",
        costs=(
            _SETTLED,
            Cost("p2p_pre_load", 2 * _E, _COUNT),
            Cost("p2p_post_load", 2 * _E, _COUNT),
            Cost("abs_mean_error_settled", _E, _HALF),
            Cost("load_recovery_iae", _E * 0.2, f"{_HALF} over [0.5, 0.7] s"),
        ),
        board=True,
        description="1e-4 m step, 100 N load step at 0.5 s (paper Fig. 4)",
    ),
    gym_register=False,
)
register_task(
    Task(
        "ramp",
        "Ramp",
        RampReference(),
        "max_error",
        costs=(
            _SETTLED,
            Cost("max_error", _E, _HALF),
            Cost("v_ripple", 0.5e-6, "1 % of the 5e-5 m/s ramp speed (0.5 um/s)"),
        ),
        board=True,
        description="5e-5 m/s low-speed ramp (paper Fig. 5)",
    ),
    gym_register=False,
)
register_task(
    Task(
        "triangle",
        "Triangle",
        TriangleReference(),
        "reversal_peak_error",
        costs=(_SETTLED, Cost("reversal_peak_error", _E, _HALF)),
        board=True,
        description="+-10 um triangle, period 0.8 s (paper Fig. 6)",
    ),
    gym_register=False,
)
register_task(
    Task(
        "tracking",
        "Tracking",
        TrackingReference(),
        "iae",
        costs=(_SETTLED,),
        description="randomized steps, ramps, triangles, sines and loads (for training)",
    ),
    gym_register=False,
)
# Benchmark v2's step (docs/scoring.md, "Benchmark v2"): micro-moves that start and stop at rest
# under a slowly swinging load. Only costs the base (pid+ff:tuned) leaves well above their floors
# (measured on the tuning cells: iae_settled 15 floors, max_error 49 floors): none is capped.
register_task(
    Task(
        "microstep",
        "MicroStep",
        MicroStepReference(),
        "iae_settled",
        costs=(_SETTLED, Cost("max_error", _E, _HALF)),
        board=True,
        description="1-5 um moves from rest, most reversing at standstill, under a 100 N, 2-s sine load (v2)",
    ),
    gym_register=False,
)
