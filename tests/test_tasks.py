"""One record per task: a task added in a fixture is registered, measured, scored and rendered."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.board.entries import LoadedEntry
from dhc_bench.board.render import ScoredEntry, columns, table_rows
from dhc_bench.eval.metrics import PRIMARY_METRICS, TASK_METRIC_KEYS, Trajectory, task_metrics
from dhc_bench.eval.scores import COST_COMPONENTS, score_cell
from dhc_env.references import Reference
from dhc_env.tasks import ENCODER_HALF_COUNT, TASKS, Cost, Task, board_tasks, register_task, unregister_task


@dataclass(frozen=True)
class SineReference(Reference):
    """A slow sine, 5 um amplitude at 1 Hz: the kind of task a user adds."""

    amplitude: float = 5e-6
    frequency: float = 1.0

    def table(self, t, rng=None):
        w = 2 * math.pi * self.frequency
        out = np.zeros((len(t), 4))
        out[:, 0] = self.amplitude * np.sin(w * t)
        out[:, 1] = self.amplitude * w * np.cos(w * t)
        out[:, 2] = -self.amplitude * w * w * np.sin(w * t)
        return out


@pytest.fixture
def sine_task():
    task = register_task(
        Task(
            "sine",
            "Sine",
            SineReference(),
            "max_error",
            costs=(Cost("max_error", ENCODER_HALF_COUNT, "half an encoder count"),),
            board=True,
        )
    )
    yield task
    unregister_task("sine")


def test_the_shipped_tasks_are_one_record_each():
    assert list(TASKS) == ["step", "ramp", "triangle", "tracking", "microstep"]
    assert dhc_env.PAPER_IDS == tuple(TASKS[t].env_id(0) for t in ("step", "ramp", "triangle"))
    assert set(dhc_env.ENV_IDS) == {i for t in TASKS.values() for i in t.env_ids}
    assert board_tasks() == ("step", "ramp", "triangle", "microstep")
    assert dict(PRIMARY_METRICS) == {t.name: t.primary_metric for t in TASKS.values()}
    assert {k: [c.key for c in v] for k, v in COST_COMPONENTS.items()} == {
        t.name: [c.key for c in t.costs] for t in TASKS.values()
    }


def test_a_new_task_is_registered_measured_scored_and_rendered(sine_task):
    assert "DHC-Sine-v1" in gym.registry and dhc_env.ENV_IDS["DHC-Sine-v1"] == "sine"
    env = gym.make("DHC-Sine-v1")
    _, info = env.reset(seed=0)
    infos = [info]
    for _ in range(300):
        _obs, _, term, _trunc, info = env.step(np.zeros(1, dtype=np.float32))
        infos.append(info)
        assert not term
    assert info["x_ref"] != 0.0  # the sine's reference reached the env
    m = task_metrics("sine", Trajectory.from_infos(infos))
    assert list(m) == list(TASK_METRIC_KEYS["sine"]) and "max_error" in m and "p2p_pre_load" not in m
    assert PRIMARY_METRICS["sine"] == "max_error"
    half = {**m, "max_error": m["max_error"] / 10}
    assert score_cell("sine", half, m, False).score > 0 > score_cell("sine", m, half, False).score
    assert ("sine", "sine") in columns() and "sine" in board_tasks()
    entry = {
        "name": "e", "kind": "fixed", "base": None, "results": [], "observes": [], "knows": "",
        "provenance": {"date": "2026-12-17"}, "agents": ["pid"],
    }  # fmt: skip
    per_task = {"sine": {"iqm": 12.5, "ci": [10.0, 15.0], "n": 1}}
    scored = ScoredEntry(LoadedEntry(Path("e.json"), entry), {"overall": per_task["sine"], "per_task": per_task})
    assert table_rows([scored])[0]["sine"].startswith("12.5")


def test_the_new_task_leaves_no_trace(sine_task):
    unregister_task("sine")
    assert "sine" not in TASKS and "DHC-Sine-v1" not in gym.registry and "DHC-Sine-v0" not in dhc_env.ENV_IDS
    register_task(sine_task)  # for the fixture's teardown


@pytest.mark.parametrize(
    ("task", "message"),
    [
        (Task("step", "Step2", SineReference(), "iae"), "already registered"),
        (Task("sine2", "Step", SineReference(), "iae"), "already registered"),
        (Task("sine 2", "Sine2", SineReference(), "iae"), "identifiers"),
        (Task("sine2", "Sine2", object(), "iae"), "must be a Reference"),  # type: ignore[arg-type]
        (Task("sine2", "Sine2", SineReference(), "iae", costs=(Cost("iae", 0.0, "zero"),)), "floor > 0"),
    ],
)
def test_register_task_refuses_bad_records(task, message):
    with pytest.raises(ValueError, match=message):
        register_task(task)
    assert "sine2" not in TASKS
