"""The versioned evaluation suites: tasks x conditions (drift scenarios, plant mismatch) x evaluation seeds.

A :class:`Suite` lists its cells ``(env ID, scenario, seed)`` and the env kwargs of each, and has a
hash of its whole definition (IDs, env kwargs, the full drift specs behind the scenario names,
the package version), stored with every result so that results of different suites are never
mixed. :func:`run_suite` runs an agent on every cell, in parallel across local processes, with a
progress bar; the result does not depend on the number of workers.

Deterministic scenarios (``none``, ``warmup``, ``wear``) on the deterministic paper tasks give the
same episode for every seed, so the suite runs them once (seed 0); the seeded ``random`` draws
(friction scales and drifts drawn from the seed) run on :attr:`Suite.random_seeds`. On v1 the
deterministic scenarios still carry one draw of sensor noise (that of seed 0).

The suites (:data:`SUITES`):

* ``paper`` - v0 (the paper's ideal plant), the friction scenarios, seeds 0-9: the cells of the
  former ``standard`` suite; it hashes under that name (:attr:`Suite.hash_name`), so the
  reproduction and the entries scored on it keep their meaning.
* ``standard`` - v1 (realistic sensing, one period of delay; the headline before benchmark v2,
  kept readable), the friction drift scenarios ``none``, ``warmup``, ``wear``, ``random``, seeds 0-9.
* ``heldout`` - v1 under plant mismatch, alone and combined (:data:`HELDOUT_CONDITIONS`); the
  controllers are told only the nominal model; never used for training.
* ``validation`` - v1 on the faces and corners of the training distribution's hydraulic box
  (each field at its soft end alone, the delay at 2 periods, all soft, all stiff) and on the
  training scenario itself (seeds 100-104, apart from every other suite's): where a learned
  recipe's choices (e.g. its deployed authority, :func:`dhc_bench.train.safety.select_authority`)
  are made, so that ``heldout`` stays a test the recipe never looked at.
* ``quick`` - smoke tests (v0).
* ``generalization`` - v1 on references outside the training distribution (:data:`GENERALIZATION_CONDITIONS`:
  3x and 5x load steps, ramps 4x and 8x faster, a triangle 4x faster, a 50 um triangle, an 8 Hz
  sine), each on its task's ID only (:attr:`Suite.scenario_ids`), seeds 300-303; never ranked.
  Safety rule v2 (:func:`dhc_bench.train.noninferiority.check_noninferiority`) tests a deployed
  residual on it after ``heldout``.
* ``standard-frictionless`` and ``standard-exact`` - the diagnostic variants of ``standard``
  (:func:`diagnostic_suite`, :data:`DIAGNOSTICS`): the same cells on the frictionless plant (its
  catalogue frictionless too), and with exact signals and no delay (the catalogue saying so).
  Never ranked (:attr:`Suite.ranked`); their rows are rescored against the base's rows on
  ``standard`` to attribute an entry's gap (:mod:`dhc_bench.board.attribution`).
* ``standard-v2`` and ``heldout-v2`` - benchmark v2 (:data:`V2_IDS`): the micro-step task
  (``DHC-MicroStep-v1``, where friction decides the top) with the v1 ramp and triangle, under
  ``standard``'s and ``heldout``'s conditions and seeds, scored against the zero
  ``pid+ff:tuned`` (:attr:`Suite.base`); with their diagnostics ``standard-v2-frictionless`` and
  ``standard-v2-exact``. New names, new hashes: the v1 suites and their entries are unchanged.

A *condition* (:attr:`Suite.conditions`) names a plant mismatch: env kwargs (``cylinder=``,
``delay=``, ``drift=``) given to the cells whose scenario is its name.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_all_start_methods, get_context
from typing import Any

import numpy as np

import dhc_env
from dhc_env.drift import HYDRAULIC_FIELDS, box_corner, box_face, make_drift
from dhc_env.references import RampReference, SineReference, StepReference, TriangleReference

__all__ = [
    "DIAGNOSTICS",
    "GENERALIZATION_CONDITIONS",
    "GENERALIZATION_IDS",
    "HELDOUT_CONDITIONS",
    "SUITES",
    "V2_BASE",
    "V2_IDS",
    "VALIDATION_CONDITIONS",
    "Cell",
    "CellResult",
    "Suite",
    "diagnostic_suite",
    "get_suite",
    "limit_threads",
    "run_cell",
    "run_suite",
]


@dataclass(frozen=True)
class Cell:
    """One episode of a suite: a registered ID, a drift scenario and a reset seed."""

    env_id: str
    scenario: str
    seed: int

    @property
    def task(self) -> str:
        """Task name of the ID (``"step"``, ``"ramp"``, ...)."""
        return dhc_env.ENV_IDS[self.env_id]


@dataclass(frozen=True)
class Suite:
    """An evaluation suite.

    Attributes
    ----------
    name : str
        Suite name.
    version : int
        Bumped whenever the definition changes.
    env_ids : tuple of str
        Registered IDs evaluated; default the paper's (:data:`dhc_env.PAPER_IDS`).
    scenarios : tuple of str
        Drift scenario names.
    random_seeds : tuple of int
        Reset seeds of the randomized scenarios (``random``).
    env_kwargs : mapping
        Extra kwargs given to every env (noise, quantization, ...).
    conditions : mapping
        Named plant conditions: ``{name: env kwargs}`` (``cylinder``, ``delay``, ``drift``, ...); a
        scenario with such a name runs with those kwargs (drift ``"none"`` unless they set one).
        Empty by default (every scenario is a drift scenario name).
    hash_name : str or None
        The name under which the suite is hashed (default its name): lets a renamed suite keep its
        hash, and the entries scored on it their meaning.
    diagnostic_of : str or None
        For a diagnostic suite (:func:`diagnostic_suite`): the suite whose cells it repeats on a
        changed plant; for ``generalization``, the suite whose tasks it runs on other references.
        A diagnostic suite is never ranked (:attr:`ranked`); ``None`` otherwise.
    base : str or None
        The registered spec of the scale's zero on this suite, whose rows on the same cells every
        entry is scored against (:func:`dhc_bench.eval.scores.base_spec`); ``None`` (default): the
        scale's own, :data:`dhc_bench.eval.scores.BASE_SPEC` (``pid+ff``). Hashed only when set.
    scenario_ids : mapping
        ``{scenario: env IDs}``: a scenario named here runs only on those of :attr:`env_ids` (e.g. a
        condition that replaces the triangle's reference runs on the triangle's ID only). Empty by
        default (every scenario on every ID).
    """

    name: str
    version: int
    env_ids: tuple[str, ...] = dhc_env.PAPER_IDS
    scenarios: tuple[str, ...] = ("none", "warmup", "wear", "random")
    random_seeds: tuple[int, ...] = tuple(range(10))
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    conditions: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    hash_name: str | None = None
    diagnostic_of: str | None = None
    base: str | None = None
    scenario_ids: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def ranked(self) -> bool:
        """Whether entries on this suite may be ranked: every suite but a diagnostic one."""
        return self.diagnostic_of is None

    def drift_of(self, scenario: str) -> Any:
        """The drift of a scenario: its condition's ``drift`` (default ``"none"``), or the scenario name.

        Parameters
        ----------
        scenario : str
            A scenario of the suite: a name of :attr:`conditions`, or a drift scenario name (not
            checked here: :func:`dhc_env.drift.make_drift` rejects an unknown one).

        Returns
        -------
        Any
            What the env gets as ``drift=``: the condition's ``drift`` entry (a scenario name, a
            :class:`~dhc_env.drift.DriftSpec` or its dict form), else ``scenario`` itself.
        """
        if scenario in self.conditions:
            return self.conditions[scenario].get("drift", "none")
        return scenario

    def seeds_for(self, scenario: str) -> tuple[int, ...]:
        """Seeds run for ``scenario``: all random seeds if it draws anything, else ``(0,)``.

        Parameters
        ----------
        scenario : str
            A scenario of the suite (a condition name or a drift scenario name, as in :meth:`drift_of`).

        Returns
        -------
        tuple of int
            :attr:`random_seeds` when a drift profile of the scenario has a random amplitude, scale,
            duration or start (a ``(low, high)`` range) or is a random walk; else ``(0,)``.

        Raises
        ------
        ValueError
            For a drift that :func:`dhc_env.drift.make_drift` does not resolve.
        """
        spec = make_drift(self.drift_of(scenario))
        randomized = any(
            isinstance(getattr(p, f), tuple) or p.kind == "random_walk"
            for p in spec.profiles.values()
            for f in ("amplitude", "scale", "duration", "start")
        )
        return self.random_seeds if randomized else (0,)

    def cells(self) -> list[Cell]:
        """Every cell, in a fixed order."""
        return [
            Cell(e, s, seed)
            for e in self.env_ids
            for s in self.scenarios
            if e in self.scenario_ids.get(s, (e,))
            for seed in self.seeds_for(s)
        ]

    def env_kwargs_for(self, cell: Cell) -> dict[str, Any]:
        """The kwargs of ``gym.make`` for a cell.

        Parameters
        ----------
        cell : Cell
            A cell of the suite (its ``env_id`` and ``seed`` are not used: only its scenario).

        Returns
        -------
        dict
            :attr:`env_kwargs` with, for a condition, ``drift="none"`` overridden by the condition's
            kwargs; for a drift scenario, ``drift=cell.scenario``. A new dict at each call.
        """
        if cell.scenario in self.conditions:
            return {**dict(self.env_kwargs), "drift": "none", **dict(self.conditions[cell.scenario])}
        return {**dict(self.env_kwargs), "drift": cell.scenario}

    def definition(self) -> dict[str, Any]:
        """Everything that determines the results, as plain JSON data."""
        out = {
            "name": self.hash_name or self.name,
            "version": self.version,
            "package_version": dhc_env.__version__,
            "env_ids": list(self.env_ids),
            "scenarios": {s: make_drift(self.drift_of(s)).to_dict() for s in self.scenarios},
            "random_seeds": list(self.random_seeds),
            "env_kwargs": dict(self.env_kwargs),
            "cells": [[c.env_id, c.scenario, c.seed] for c in self.cells()],
        }
        if self.conditions:  # only when set, so that the suites without conditions keep their hashes
            out["conditions"] = {k: dict(v) for k, v in self.conditions.items()}
        if self.diagnostic_of is not None:  # likewise: only the diagnostic suites hash it
            out["diagnostic_of"] = self.diagnostic_of
        if self.base is not None:  # likewise: only a suite with its own zero (the v2 suites) hashes it
            out["base"] = self.base
        if self.scenario_ids:  # likewise: only the suites that restrict a scenario's IDs hash it
            out["scenario_ids"] = {k: list(v) for k, v in self.scenario_ids.items()}
        return out

    @property
    def hash(self) -> str:
        """SHA-256 (first 16 hex digits) of :meth:`definition` in canonical JSON."""
        blob = json.dumps(self.definition(), sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


_BETA_LOW = {"beta": 4.9e8}  # bulk modulus -30 % (7e8 nominal)
_LEAK_X3 = {"ctp": 1.5e-11}  # cross-port leakage x3 (5e-12 nominal)
_MASS_UP = {"m": 750.0}  # moving mass +50 % (500 kg nominal)
_PS_LOW = {"ps": 5.6e6}  # supply pressure -20 % (7 MPa nominal)

#: The plant conditions of ``heldout`` (v1): each mismatch alone, then combined.
HELDOUT_CONDITIONS: dict[str, dict[str, Any]] = {
    "beta_-30%": {"cylinder": _BETA_LOW},
    "leakage_x3": {"cylinder": _LEAK_X3},
    "mass_+50%": {"cylinder": _MASS_UP},
    "ps_-20%": {"cylinder": _PS_LOW},
    "delay_2": {"delay": 2},
    "oil_warmup": {"drift": "oil_warmup"},
    "combined": {"cylinder": {**_BETA_LOW, **_LEAK_X3, **_MASS_UP, **_PS_LOW}, "delay": 2, "drift": "random"},
}

#: The conditions of ``validation``: the training box's soft face of every hydraulic field alone
#: and of the delay (the training range's largest, 2 periods), its two corners (the soft one with
#: 2 periods of delay), and the training scenario itself on validation seeds.
VALIDATION_CONDITIONS: dict[str, dict[str, Any]] = {
    **{f"face_{f}": {"drift": box_face(f)} for f in HYDRAULIC_FIELDS},
    "face_delay": {"delay": 2},
    "box_soft": {"drift": box_corner(True), "delay": 2},
    "box_stiff": {"drift": box_corner(False), "delay": 1},
    "randomized": {"drift": "randomized", "delay": (1, 2)},
}

#: The conditions of ``generalization`` (v1): references outside the training distribution
#: (``DHC-Tracking-v1``'s steps up to 1e-4 m, loads up to 200 N, ramp and triangle slopes up to
#: 2e-4 m/s, triangle amplitudes 5-30 um), each on the ID of its task only
#: (:data:`GENERALIZATION_IDS`), under the ``random`` friction drift.
GENERALIZATION_CONDITIONS: dict[str, dict[str, Any]] = {
    "step_load_x3": {"task": StepReference(load=300.0), "drift": "random"},  # 3x the task's 100 N load step
    "step_load_x5": {"task": StepReference(load=500.0), "drift": "random"},  # 5x, 2.5x the training's largest
    "ramp_x4": {"task": RampReference(slope=2e-4), "drift": "random"},  # 4x the task's 5e-5 m/s
    "ramp_x8": {"task": RampReference(slope=4e-4), "drift": "random"},  # 8x, twice the training's fastest
    "triangle_fast4": {"task": TriangleReference(period=0.2), "drift": "random"},  # 4x faster: 2e-4 m/s
    "triangle_large": {"task": TriangleReference(amplitude=5e-5, period=1.0), "drift": "random"},  # 50 um
    "sine_8hz": {"task": SineReference(amplitude=5e-6, frequency=8.0), "drift": "random"},  # smooth reversals
}
#: The ID each ``generalization`` condition runs on (its metrics are that task's).
GENERALIZATION_IDS: dict[str, tuple[str, ...]] = {
    k: (dhc_env.TASKS[k.split("_")[0] if not k.startswith("sine") else "triangle"].env_id(1),)
    for k in GENERALIZATION_CONDITIONS
}

#: The suites by name. ``standard-v2`` is the leaderboard's headline (benchmark v2, below); ``standard``
#: v1, kept readable; ``paper`` the v0 reproduction (the former ``standard``, same hash); ``heldout``
#: plant mismatch on v1; ``quick`` smoke tests.
SUITES: dict[str, Suite] = {
    "paper": Suite("paper", 1, hash_name="standard"),
    "standard": Suite("standard", 2, env_ids=dhc_env.V1_IDS),
    "heldout": Suite(
        "heldout",
        2,
        env_ids=dhc_env.V1_IDS,
        scenarios=tuple(HELDOUT_CONDITIONS),
        random_seeds=tuple(range(5)),
        conditions=HELDOUT_CONDITIONS,
    ),
    "validation": Suite(
        "validation",
        1,
        env_ids=dhc_env.V1_IDS,
        scenarios=tuple(VALIDATION_CONDITIONS),
        random_seeds=tuple(range(100, 105)),
        conditions=VALIDATION_CONDITIONS,
    ),
    "quick": Suite("quick", 1, scenarios=("none", "warmup", "random"), random_seeds=(0, 1)),
    # never ranked (diagnostic_of names the suite whose tasks it stretches)
    "generalization": Suite(
        "generalization",
        1,
        env_ids=dhc_env.V1_IDS,
        scenarios=tuple(GENERALIZATION_CONDITIONS),
        random_seeds=tuple(range(300, 304)),  # apart from every other suite's and the tuning cells'
        conditions=GENERALIZATION_CONDITIONS,
        diagnostic_of="standard",
        scenario_ids=GENERALIZATION_IDS,
    ),
}


def get_suite(name: str | Suite) -> Suite:
    """Resolve a suite name; raise ``ValueError`` naming the allowed ones.

    Parameters
    ----------
    name : str or Suite
        A key of :data:`SUITES` (e.g. ``"standard"``), or a suite, returned as it is.

    Returns
    -------
    Suite
        The suite.

    Raises
    ------
    ValueError
        For a name not in :data:`SUITES`, listing the allowed ones.
    """
    if isinstance(name, Suite):
        return name
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; allowed: {sorted(SUITES)}")
    return SUITES[name]


#: The diagnostic variants of a suite: the env kwargs each adds to every cell.
#:
#: * ``frictionless``: ``preset="frictionless"``: Fc = Fs = sigma0 = sigma1 = 0 on the plant *and*
#:   in its catalogue, so every controller is told the friction it meets (the nominal model follows
#:   the preset, :func:`dhc_env.config.preset_params`). The viscous sigma2 (2000 N s/m) is kept: it
#:   is linear damping of the axis, not the nonlinear friction the benchmark compensates, and
#:   removing it would change the loop's damping as well. The drift scenarios scale the zeroed fields
#:   to zero and still drift sigma2 (``wear`` x1.5, ``random`` x[0.7, 1.4]), drawn from the same seeds.
#: * ``exact``: exact signals (``sensing="ideal"``) and no actuation delay (``delay=0``), with
#:   ``version=0`` so that the catalogue controllers are told has the same exact sensors and no delay
#:   (a delay-aware controller is not told a delay that is not there); friction as on the suite.
DIAGNOSTICS: dict[str, dict[str, Any]] = {
    "frictionless": {"preset": "frictionless"},
    "exact": {"sensing": "ideal", "delay": 0, "version": 0},
}


def diagnostic_suite(base: str | Suite, kind: str) -> Suite:
    """The diagnostic variant ``kind`` of a suite: its cells, with the env kwargs of :data:`DIAGNOSTICS`.

    Parameters
    ----------
    base : str or Suite
        The suite (or its name) whose cells are repeated; not itself a diagnostic suite.
    kind : str
        A key of :data:`DIAGNOSTICS` (``"frictionless"``, ``"exact"``).

    Returns
    -------
    Suite
        ``"<base>-<kind>"``, version 1: the same env IDs, scenarios, seeds and conditions, every
        cell's env kwargs extended by ``DIAGNOSTICS[kind]``; :attr:`Suite.diagnostic_of` names the
        base (so it is never ranked, and hashes apart from it). A condition's own kwargs still win
        over the diagnostic's (none of ``standard``'s cells has one).

    Raises
    ------
    ValueError
        For an unknown kind or a base that is itself diagnostic.
    """
    b = get_suite(base)
    if kind not in DIAGNOSTICS:
        raise ValueError(f"unknown diagnostic kind {kind!r}; allowed: {sorted(DIAGNOSTICS)}")
    if b.diagnostic_of is not None:
        raise ValueError(f"suite {b.name!r} is already a diagnostic of {b.diagnostic_of!r}")
    return dataclasses.replace(
        b,
        name=f"{b.name}-{kind}",
        version=1,
        env_kwargs={**dict(b.env_kwargs), **DIAGNOSTICS[kind]},
        hash_name=None,
        diagnostic_of=b.name,
    )


for _kind in DIAGNOSTICS:
    SUITES[f"standard-{_kind}"] = diagnostic_suite("standard", _kind)

# ----- benchmark v2 ----------------------------------------------------------------------------------
#: The tasks of benchmark v2 on the v1 plant: the micro-step (v2's step: moves of 1-5 um from rest
#: under a swinging load, :class:`dhc_env.references.MicroStepReference`), the v1 ramp and triangle.
V2_IDS: tuple[str, ...] = tuple(dhc_env.TASKS[t].env_id(1) for t in ("microstep", "ramp", "triangle"))
#: The zero of the v2 suites: the tuned pid+ff (:data:`dhc_bench.agents.feedforward.TUNED`).
V2_BASE: str = "pid+ff:tuned"
SUITES["standard-v2"] = Suite("standard-v2", 1, env_ids=V2_IDS, base=V2_BASE)
SUITES["heldout-v2"] = Suite(
    "heldout-v2",
    1,
    env_ids=V2_IDS,
    scenarios=tuple(HELDOUT_CONDITIONS),
    random_seeds=tuple(range(5)),
    conditions=HELDOUT_CONDITIONS,
    base=V2_BASE,
)
for _kind in DIAGNOSTICS:
    SUITES[f"standard-v2-{_kind}"] = diagnostic_suite("standard-v2", _kind)


@dataclass
class CellResult:
    """Metrics of one cell (SI units, :data:`dhc_bench.eval.metrics.METRICS`, plus ``final_abs_error`` [m])."""

    env_id: str
    task: str
    scenario: str
    seed: int
    metrics: dict[str, float]
    total_reward: float
    terminated: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON form (NaN becomes ``None``)."""
        clean = {k: (None if (v is None or not np.isfinite(v)) else float(v)) for k, v in self.metrics.items()}
        return {
            "env_id": self.env_id,
            "task": self.task,
            "scenario": self.scenario,
            "seed": self.seed,
            "metrics": clean,
            "total_reward": self.total_reward,
            "terminated": self.terminated,
        }


def run_cell(agent_spec: Any, suite: Suite, cell: Cell) -> CellResult:
    """Run one cell with a freshly built agent (the unit of work of a worker process).

    Parameters
    ----------
    agent_spec : str, object with ``predict``, or callable
        Agent name or saved-agent folder (built afresh for the cell); or an object with SB3's
        ``predict`` (reset by ``episode_start`` at the episode's first step); or a factory called
        with the cell's env.
    suite : Suite
        The suite (its env kwargs).
    cell : Cell
        The cell.

    Returns
    -------
    CellResult
        The cell's metrics [SI], total reward and termination flag.
    """
    from dhc_bench.agents.registry import make_agent
    from dhc_bench.eval.metrics import Trajectory, task_metrics
    from dhc_bench.eval.rollout import rollout

    agent = (lambda env: make_agent(agent_spec, env)) if isinstance(agent_spec, str) else agent_spec
    ep = rollout(agent, cell.env_id, seed=cell.seed, env_kwargs=suite.env_kwargs_for(cell))
    traj = Trajectory.from_infos(ep.infos, steps_per_rev=suite.env_kwargs.get("steps_per_rev"))
    metrics = task_metrics(cell.task, traj)
    metrics["final_abs_error"] = float(abs(traj.error[-1])) if np.isfinite(traj.error[-1]) else math.nan
    return CellResult(cell.env_id, cell.task, cell.scenario, cell.seed, metrics, ep.total_reward, ep.terminated)


def limit_threads() -> None:
    """Cap this worker process at one thread: OMP and MKL (unless already set) and torch."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles Ctrl-C and stops the pool
    limit_threads()


def _run_chunk(args: tuple[str, Suite, list[Cell]]) -> list[CellResult]:
    spec, suite, cells = args
    return [run_cell(spec, suite, c) for c in cells]


def run_suite(
    agent_spec: Any,
    suite: str | Suite = "standard",
    workers: int | None = None,
    progress: bool = True,
    cells: Iterable[Cell] | None = None,
) -> list[CellResult]:
    """Evaluate an agent on every cell of a suite.

    Parameters
    ----------
    agent_spec : str, object with ``predict``, or callable
        Agent name or saved-agent folder (:func:`dhc_bench.agents.registry.make_agent`), run on
        ``workers`` processes; or any object with SB3's ``predict(obs, state, episode_start,
        deterministic)`` (a true ``episode_start`` at each episode's first step resets it), or a
        factory called with each cell's env: these run in this process, one cell after another.
    suite : str or Suite
        A suite or its name.
    workers : int, optional
        Worker processes; default ``min(2, os.cpu_count())``; 1 runs in this process (as does
        an agent that is not a name or folder).
    progress : bool
        Show a progress bar.
    cells : iterable of Cell, optional
        Restrict to these cells (default: all).

    Returns
    -------
    list of CellResult
        One result per cell, in the suite's cell order (metrics in SI units).
    """
    from tqdm.auto import tqdm

    s = get_suite(suite)
    todo = list(s.cells() if cells is None else cells)
    named = isinstance(agent_spec, str)
    n_workers = max(1, min(workers or min(2, os.cpu_count() or 1), len(todo))) if named else 1
    label = agent_spec if named else getattr(agent_spec, "name", type(agent_spec).__name__)
    bar = tqdm(total=len(todo), desc=f"{label} on {s.name}", unit="ep", disable=not progress, leave=False)
    results: list[CellResult] = []
    try:
        if n_workers == 1:
            for c in todo:
                results.append(run_cell(agent_spec, s, c))
                bar.update()
        else:
            chunks = [todo[i :: n_workers * 4] for i in range(n_workers * 4)]
            chunks = [c for c in chunks if c]
            # fork where the platform has it (no main-module guard needed, no re-import); spawn elsewhere
            method = "fork" if "fork" in get_all_start_methods() else "spawn"
            with ProcessPoolExecutor(n_workers, mp_context=get_context(method), initializer=_worker_init) as pool:
                for chunk_res in pool.map(_run_chunk, [(agent_spec, s, c) for c in chunks]):
                    results.extend(chunk_res)
                    bar.update(len(chunk_res))
    finally:  # an interrupt leaves the terminal on a fresh line
        bar.close()
    order = {c: i for i, c in enumerate(todo)}
    results.sort(key=lambda r: order[Cell(r.env_id, r.scenario, r.seed)])
    return results
