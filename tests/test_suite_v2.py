"""Benchmark v2: the micro-step task, the v2 suites, their hashes and their own zero (``pid+ff:tuned``)."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.registry import make_agent
from dhc_bench.board import submission
from dhc_bench.eval.metrics import Trajectory, iae
from dhc_bench.eval.rollout import rollout
from dhc_bench.eval.scores import BASE_SPEC, COST_COMPONENTS, base_spec, score_cell
from dhc_bench.eval.suite import HELDOUT_CONDITIONS, SUITES, V2_BASE, V2_IDS, Cell, get_suite, run_cell
from dhc_env.references import MicroStepReference
from dhc_env.tasks import ENCODER_HALF_COUNT, SETTLED_SPAN, TASKS

#: The hashes of every suite before benchmark v2 (package 0.1.0): old entries keep their meaning.
V1_HASHES = {
    "paper": "3380a335930d9c18",
    "standard": "8dbeea18da79f1ea",
    "heldout": "d74e68b01157a475",
    "validation": "908cea1288f7434b",
    "quick": "52169ddbff20a528",
    "standard-frictionless": "812ec414a375a983",
    "standard-exact": "ff66b8cbc6698f74",
}
#: The v2 suites' hashes (package 0.1.0).
V2_HASHES = {
    "standard-v2": "44b71c68ed5697e1",
    "heldout-v2": "998caf85e36e9f80",
    "standard-v2-frictionless": "596ae01caa4b7b18",
    "standard-v2-exact": "0bae0767298ae161",
}
T = np.arange(2001) * 1e-3


# ----- the task ------------------------------------------------------------------------------------
def test_the_microstep_is_one_record_registered_on_both_plants():
    task = TASKS["microstep"]
    assert isinstance(task.reference, MicroStepReference) and task.board
    assert task.env_ids == ("DHC-MicroStep-v0", "DHC-MicroStep-v1")
    for env_id in task.env_ids:
        assert env_id in gym.registry and dhc_env.ENV_IDS[env_id] == "microstep"
    # only costs the base leaves far above their floors; the v1 step's hold costs are gone
    assert [(c.key, c.floor) for c in COST_COMPONENTS["microstep"]] == [
        ("iae_settled", ENCODER_HALF_COUNT * SETTLED_SPAN),
        ("max_error", ENCODER_HALF_COUNT),
    ]
    # the paper's IDs and the v1 IDs are those of before
    assert dhc_env.PAPER_IDS == ("DHC-Step-v0", "DHC-Ramp-v0", "DHC-Triangle-v0")
    assert dhc_env.V1_IDS == ("DHC-Step-v1", "DHC-Ramp-v1", "DHC-Triangle-v1")


def test_the_microstep_reference_moves_from_rest_to_rest():
    ref = MicroStepReference()
    tab = ref.table(T)
    x, v, a, load = tab.T
    assert np.all(x[T < ref.start] == 0) and np.all(v[T < ref.start] == 0)
    # derivatives are the analytic ones: compare with finite differences of the table itself
    assert np.max(np.abs(np.gradient(x, T) - v)) < 0.05 * np.max(np.abs(v))
    assert np.max(np.abs(np.gradient(v, T) - a)) < 0.05 * np.max(np.abs(a))
    # each move reaches its level and holds it (v = 0) until the next starts
    level = 0.0
    for i, h in enumerate(ref.moves):
        t_i = ref.start + i * ref.interval
        level += h
        hold = (t_i + ref.duration + 1e-9 <= T) & (t_i + ref.interval > T + 1e-9)
        assert hold.any() and np.allclose(x[hold], level, rtol=0, atol=1e-15) and np.all(v[hold] == 0)
        assert 1e-6 <= abs(h) <= 5e-6
    reversals = sum(np.sign(p) != np.sign(q) for p, q in zip(ref.moves, ref.moves[1:], strict=False))
    assert reversals == 5
    assert load.max() == pytest.approx(100.0) and load.min() == pytest.approx(-100.0)
    assert np.all(ref.table(T) == tab)  # deterministic, no generator


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"duration": 0.3}, "duration must be in"),
        ({"duration": 0.0}, "duration must be in"),
        ({"start": -0.1}, "start must be >= 0"),
        ({"load_period": 0.0}, "load_period must be > 0"),
        ({"moves": (1e-6, math.nan)}, "moves must be finite"),
        ({"moves": (2e-3,)}, "moves must be finite"),
        ({"load_amplitude": math.inf}, "load_amplitude must be finite"),
    ],
)
def test_the_microstep_reference_refuses_bad_fields(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MicroStepReference(**kwargs)


def test_the_microstep_env_follows_its_reference():
    env = gym.make("DHC-MicroStep-v1")
    _, info = env.reset(seed=0)
    ref = MicroStepReference().table(T)
    for _ in range(1, 400):
        _, _, term, _, info = env.step(np.zeros(1, dtype=np.float32))
        assert not term
    assert info["x_ref"] == pytest.approx(ref[399, 0], rel=0, abs=1e-15)  # the first move (2 um) is done
    env.close()


# ----- the suites ----------------------------------------------------------------------------------
def test_v1_suite_hashes_are_unchanged():
    assert {n: get_suite(n).hash for n in V1_HASHES} == V1_HASHES
    for n in V1_HASHES:
        assert get_suite(n).base is None and base_spec(n) == BASE_SPEC == "pid+ff"
        assert "base" not in get_suite(n).definition()


def test_v2_suite_hashes_are_stable_and_distinct():
    assert {n: get_suite(n).hash for n in V2_HASHES} == V2_HASHES
    every = [s.hash for s in SUITES.values()]
    assert len(set(every)) == len(every)
    # the zero is part of the definition: the same cells with another zero hash apart
    other = dataclasses.replace(get_suite("standard-v2"), base="pid+ff")
    assert other.hash != V2_HASHES["standard-v2"]


def test_v2_suites_have_the_microstep_the_v1_ramp_and_triangle():
    assert V2_IDS == ("DHC-MicroStep-v1", "DHC-Ramp-v1", "DHC-Triangle-v1")
    std, held = get_suite("standard-v2"), get_suite("heldout-v2")
    v1 = get_suite("standard")
    assert std.env_ids == held.env_ids == V2_IDS and std.ranked and held.ranked
    assert std.scenarios == v1.scenarios and std.random_seeds == v1.random_seeds and len(std.cells()) == 39
    assert held.conditions == HELDOUT_CONDITIONS and held.random_seeds == get_suite("heldout").random_seeds
    assert len(held.cells()) == 33
    # the ramp and triangle cells are the v1 suites' cells, same kwargs
    for a, b in ((std, v1), (held, get_suite("heldout"))):
        shared = [c for c in a.cells() if c.env_id != "DHC-MicroStep-v1"]
        assert shared == [c for c in b.cells() if c.env_id != "DHC-Step-v1"]
        assert all(a.env_kwargs_for(c) == b.env_kwargs_for(c) for c in shared)
    for kind in ("frictionless", "exact"):
        d = get_suite(f"standard-v2-{kind}")
        assert d.diagnostic_of == "standard-v2" and not d.ranked and d.cells() == std.cells()


def test_the_v2_zero_is_the_tuned_pid_ff():
    assert V2_BASE == "pid+ff:tuned"
    for n in V2_HASHES:
        assert get_suite(n).base == "pid+ff:tuned" and base_spec(n) == "pid+ff:tuned"
        assert base_spec(get_suite(n)) == "pid+ff:tuned"
    with pytest.raises(ValueError, match="unknown suite"):
        base_spec("no-such-suite")


def test_trusted_references_run_the_suites_zero(monkeypatch, tmp_path):
    monkeypatch.setenv("DHC_BENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(submission, "_MEMO", {})
    calls = []

    def fake_run_suite(spec, s, workers=None, progress=True):
        calls.append((spec, s.name))
        return []

    monkeypatch.setattr(submission, "run_suite", fake_run_suite)
    assert submission.trusted_references("heldout-v2") == {BASE_SPEC: []}
    assert submission.trusted_references("quick") == {BASE_SPEC: []}
    assert calls == [("pid+ff:tuned", "heldout-v2"), ("pid+ff", "quick")]


def test_a_microstep_cell_leaves_the_base_headroom_on_every_cost():
    """The v2 zero on a v2 micro-step cell: no cost is capped, a perfect tracker scores 100, a worse one < 0."""
    s = get_suite("standard-v2")
    cell = Cell("DHC-MicroStep-v1", "none", 0)
    base = run_cell(base_spec(s), s, cell).metrics
    perfect = {c.key: 0.0 for c in COST_COMPONENTS["microstep"]}
    sc = score_cell("microstep", perfect, base)
    assert sc.capped == () and sc.score == 100.0
    assert score_cell("microstep", base, base).score == 0.0
    assert score_cell("microstep", {k: 2 * v for k, v in base.items()}, base).score < 0


def test_pid_b_on_the_paper_step_is_unchanged_bit_for_bit():
    ep = rollout(lambda env: make_agent("pid:B", env), "DHC-Step-v0", seed=0)
    assert iae(Trajectory.from_infos(ep.infos)) == 3.4529986063139135e-05


def test_a_cold_reference_cache_runs_the_v2_zero_and_logs_it(tmp_path, monkeypatch):
    """A fresh machine has no cached reference rows: the v2 suite's zero is run, logged and stored under BASE_SPEC."""
    import dhc_bench.board.submission as submission
    from dhc_bench.eval.scores import BASE_SPEC

    monkeypatch.setenv("DHC_BENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(submission, "_MEMO", {})
    ran: list[str] = []

    class Row:
        def __init__(self, spec: str) -> None:
            self.spec = spec

        def to_dict(self) -> dict:
            return {"spec": self.spec}

    def fake_run_suite(spec, suite, workers=None, progress=False):
        ran.append(spec)
        return [Row(spec) for _ in suite.cells()]

    monkeypatch.setattr(submission, "run_suite", fake_run_suite)
    lines: list[str] = []
    refs = submission.trusted_references("standard-v2", log=lines.append)
    assert ran[0] == "pid+ff:tuned" and refs[BASE_SPEC][0] == {"spec": "pid+ff:tuned"}
    assert any("reference pid+ff:tuned on suite standard-v2: 39 cells" in line for line in lines)
