"""Safety rule v2: non-inferiority within the measured paired null, hard limits, the generalization suite."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dhc_env
from dhc_bench.eval.metrics import primary_metric
from dhc_bench.eval.suite import SUITES, Cell, Suite, get_suite, run_suite
from dhc_bench.train import noninferiority as NI
from dhc_env.references import SineReference, StepReference, TriangleReference

REPO = Path(__file__).resolve().parents[1]

#: Every suite's hash before the generalization suite was added: none may change.
HASHES = {
    "paper": "3380a335930d9c18",
    "standard": "8dbeea18da79f1ea",
    "heldout": "d74e68b01157a475",
    "validation": "908cea1288f7434b",
    "quick": "52169ddbff20a528",
    "standard-frictionless": "812ec414a375a983",
    "standard-exact": "ff66b8cbc6698f74",
}

DELTA = {"step/iae": 0.05, "step/p2p_post_load": 0.05, "ramp/iae": 0.05, "ramp/max_error": 0.05}


# ----- synthetic result tables -------------------------------------------------------------------
def _rows(ratios: dict[int, float], cells: int = 3, cell_ratios: dict[int, list[float]] | None = None):
    """Agent rows (seeds ``ratios``) and base rows on ``cells`` cells per task (step, ramp); base cost 1.

    A seed's cost on every cell is its ratio, or ``cell_ratios[seed]`` cell by cell when given.
    """
    agent, base = [], []
    for task, env_id in (("step", "DHC-Step-v1"), ("ramp", "DHC-Ramp-v1")):
        keys = dict.fromkeys(("iae", primary_metric(task)))
        for c in range(cells):
            cell = {"task": task, "env_id": env_id, "scenario": f"c{c}", "seed": c}
            base.append({**cell, "metrics": dict.fromkeys(keys, 1.0), "terminated": False})
            for s, r in ratios.items():
                v = (cell_ratios or {}).get(s, [r] * cells)[c]
                agent.append({**cell, "metrics": dict.fromkeys(keys, v), "terminated": False, "agent_index": s})
    return agent, base


GOOD = {s: r for s, r in enumerate([0.85, 0.9, 0.88, 0.92, 0.95, 0.8, 0.9, 0.87, 0.93, 0.91])}


def test_rule_passes_seeds_that_are_better_with_confidence() -> None:
    rows, base = _rows(GOOD)
    rep = NI.check_noninferiority(rows, base, delta=DELTA)
    assert rep.ok, rep.failures
    assert rep.worst("step", "iae") == (4, pytest.approx(0.95))
    logs = np.log(list(GOOD.values()))
    expect = logs.mean() + 1.8331129326536335 * logs.std(ddof=1) / math.sqrt(10)  # t(0.95, 9)
    assert rep.bounds[("ramp", "max_error")] == pytest.approx(expect, rel=1e-12)
    assert rep.to_dict()["worst"]["step/iae"]["delta"] == 0.05


def test_rule_fails_one_seed_over_delta_only() -> None:
    seeds = {s: 0.8 for s in range(9)} | {9: 1.06}  # 1.06 > 1 + 0.05, the mean log ratio still well below 0
    rows, base = _rows(seeds)
    rep = NI.check_noninferiority(rows, base, delta=DELTA)
    assert not rep.ok
    assert len(rep.failures) == 4  # seed 9, on both tasks and both metrics, and nothing else
    assert all(f.startswith("seed 9: ") and "limit 1.05" in f for f in rep.failures)
    assert all(b < 0 for b in rep.bounds.values())
    # the same seed at 1.05 passes: the limit is inclusive
    rows, base = _rows({s: 0.8 for s in range(9)} | {9: 1.05})
    assert NI.check_noninferiority(rows, base, delta=DELTA).ok


def test_rule_fails_on_the_bound_with_every_seed_within_delta() -> None:
    seeds = {s: r for s, r in enumerate([1.01, 0.99, 1.02, 1.0, 1.01, 0.995, 1.015, 1.0, 1.005, 1.01])}
    rows, base = _rows(seeds)
    rep = NI.check_noninferiority(rows, base, delta=DELTA)
    assert not rep.ok and all(r <= 1.05 for r in rep.ratios.values())
    assert len(rep.failures) == 4 and all("upper bound of the mean log ratio" in f for f in rep.failures)


def test_rule_fails_on_a_cell_above_the_hard_limit() -> None:
    # seed 3: one cell at 1.6x, the other two at 0.5x: its mean (0.87x) is fine, the cell is not
    rows, base = _rows(GOOD, cell_ratios={3: [1.6, 0.5, 0.5]})
    rep = NI.check_noninferiority(rows, base, delta=DELTA)
    assert not rep.ok
    assert len(rep.failures) == 4 and all("seed 3:" in f and "hard limit 1.5" in f and "c0" in f for f in rep.failures)
    assert rep.worst_cell("step", "iae") == (3, pytest.approx(1.6), "c0", 0)
    # 1.5x exactly is within the limit
    rows, base = _rows(GOOD, cell_ratios={3: [1.5, 0.5, 0.5]})
    assert NI.check_noninferiority(rows, base, delta=DELTA).ok


def test_rule_fails_on_a_termination() -> None:
    rows, base = _rows(GOOD)
    rows[5]["terminated"] = True
    rep = NI.check_noninferiority(rows, base, delta=DELTA)
    assert not rep.ok and len(rep.terminated) == 1
    assert rep.failures == ["seed 5: DHC-Step-v1 c0 seed 0 terminated"]


def test_rule_refuses_unpaired_cells_and_a_missing_delta() -> None:
    rows, base = _rows(GOOD)
    with pytest.raises(ValueError, match="base_rows has no row for cell"):
        NI.check_noninferiority(rows, base[1:], delta=DELTA)
    with pytest.raises(ValueError, match="delta has no entry ramp/max_error"):
        NI.check_noninferiority(rows, base, delta={k: v for k, v in DELTA.items() if k != "ramp/max_error"})


def test_t_upper_bound_matches_the_t_table() -> None:
    # x = (-0.1, 0, 0.1): mean 0, s = 0.1, t(0.95, 2) = 2.919986 (any t table)
    assert NI.t_upper_bound([-0.1, 0.0, 0.1]) == pytest.approx(2.919986 * 0.1 / math.sqrt(3), rel=1e-6)
    assert NI.t_upper_bound([0.2, 0.2]) == pytest.approx(0.2)  # no spread: the mean
    assert NI.t_upper_bound([0.1]) == math.inf
    with pytest.raises(ValueError, match="level must lie in"):
        NI.t_upper_bound([0.0, 1.0], level=1.0)


def test_the_committed_delta_covers_the_suites_and_was_measured_on_them() -> None:
    data = json.loads(NI.NULL_FILE.read_text())
    delta = NI.load_delta()
    assert not data.get("partial")
    # measured on validation (never on heldout); a changed suite must be measured again
    assert data["suites"] == {"validation": get_suite("validation").hash}
    for name in ("validation", "heldout", "generalization"):  # every task and metric the rule meets
        for t in {c.task for c in get_suite(name).cells()}:
            for m in ("iae", primary_metric(t)):
                assert math.isfinite(delta[f"{t}/{m}"]) and delta[f"{t}/{m}"] >= 0.0
    assert set(data["bases"]) == {"pid:B", "adaptive"} and data["n"] == 10
    # delta is the max over bases and suites of the measured 95th percentiles
    for k, v in delta.items():
        assert v == max(0.0, *(st[k]["delta"] for b in data["per_base"].values() for st in b.values()))


def test_the_v2_bases_null_is_a_measurement_of_its_own_that_the_rule_does_not_read() -> None:
    """The v2 bases' null (docs/learned_agents.md, section 9): measured on them, on ``validation``."""
    path = NI.NULL_FILE.parent / "safety_null_v2_bases.json"
    data = json.loads(path.read_text())
    assert not data.get("partial") and data["n"] == 10 and data["draws"] == 2
    assert data["suites"] == {"validation": get_suite("validation").hash}
    assert set(data["bases"]) == {"pid+ff:tuned", "adaptive:v1:tuned"}
    assert NI.load_delta(path).keys() == NI.load_delta().keys()
    assert NI.load_delta() != NI.load_delta(path)  # the rule reads NULL_FILE only
    # what section 9 says of the tuned zero: its own null is under the hard limit on every cell
    for stats in data["per_base"]["pid+ff:tuned"]["validation"].values():
        assert stats["max_cell_ratio"] < NI.CELL_LIMIT


# ----- the paired null ---------------------------------------------------------------------------
def test_null_statistics_on_a_known_grid() -> None:
    """n = 2 copies, one draw, two step cells: ratios 1.05 and 0.95, so delta = 0.05 exactly."""

    def row(iae: float) -> dict:
        return {"task": "step", "metrics": {"iae": iae, "p2p_post_load": 1.0}, "terminated": False}

    grid = np.empty((3, 1, 2), dtype=object)
    for k, (a, b) in enumerate(((1.0, 1.0), (1.1, 1.0), (0.9, 1.0))):
        grid[k, 0, 0], grid[k, 0, 1] = row(a), row(b)
    st = NI.null_statistics(grid, resamples=50)
    assert st["step/iae"]["delta"] == pytest.approx(0.05)
    assert st["step/iae"]["max_cell_ratio"] == pytest.approx(1.1)
    assert st["step/iae"]["v1_failures_draw0"] == 1
    assert st["step/p2p_post_load"]["delta"] == 0.0


def test_perturbed_agent_is_the_base_at_k0_and_a_negligible_change_above() -> None:
    s = Suite("one", 1, env_ids=("DHC-Step-v0",), scenarios=("none",))
    r0 = run_suite(NI.PerturbedAgent("pid:B", 0), s, progress=False)[0]
    assert r0.metrics["iae"] == 3.4529986063139135e-05
    r1 = run_suite(NI.PerturbedAgent("pid:B", 5), s, progress=False)[0]
    assert r1.metrics["iae"] != r0.metrics["iae"]
    assert r1.metrics["iae"] == pytest.approx(r0.metrics["iae"], rel=1e-3)


def test_measure_null_on_a_tiny_suite(tmp_path: Path) -> None:
    tiny = Suite("tiny", 1, env_ids=("DHC-Step-v1", "DHC-Ramp-v1"), scenarios=("none",))
    out = tmp_path / "null.json"
    res = NI.measure_null(["pid:B"], [tiny], n=2, draws=2, resamples=100, workers=1, progress=False, out=out)
    assert json.loads(out.read_text())["delta"] == res["delta"]
    assert res["episodes"] == 2 * 3 * 2 and res["suites"] == {"tiny": tiny.hash}
    assert sorted(res["delta"]) == ["ramp/iae", "ramp/max_error", "step/iae", "step/p2p_post_load"]
    st = res["per_base"]["pid:B"]["tiny"]
    for k, v in res["delta"].items():
        assert v == max(0.0, st[k]["delta"]) and len(st[k]["worst_of_n_per_draw"]) == 2
    assert NI.null_cells(tiny, 2)[1] == [Cell(c.env_id, c.scenario, c.seed + 1000) for c in tiny.cells()]
    with pytest.raises(ValueError, match="must not include 'heldout'"):
        NI.measure_null(["pid:B"], ["heldout"])


def test_null_command_writes_its_table(tmp_path: Path) -> None:
    out = tmp_path / "null.json"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "dhc_bench", "safety-null", "--base", "pid:B", "--suite", "quick"]
    cmd += ["--seeds", "2", "--draws", "1", "--resamples", "20", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    try:
        stdout, stderr = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["suites"] == {"quick": get_suite("quick").hash} and data["n"] == 2
    assert "safety-null --base pid:B --suite quick" in data["command"]
    assert data["episodes"] == 3 * len(get_suite("quick").cells())
    assert "step/p2p_post_load" in stdout and str(out) in stdout


# ----- the generalization suite ------------------------------------------------------------------
def test_generalization_suite_is_registered_apart_and_changes_no_other_hash() -> None:
    g = SUITES["generalization"]
    assert {k: SUITES[k].hash for k in HASHES} == HASHES
    assert g.hash not in HASHES.values() and not g.ranked
    # every condition runs on its own task's ID only, with references outside the training range
    by_id: dict[str, set[str]] = {}
    for c in g.cells():
        by_id.setdefault(c.env_id, set()).add(c.scenario)
    assert by_id == {
        "DHC-Step-v1": {"step_load_x3", "step_load_x5"},
        "DHC-Ramp-v1": {"ramp_x4", "ramp_x8"},
        "DHC-Triangle-v1": {"triangle_fast4", "triangle_large", "sine_8hz"},
    }
    assert len(g.cells()) == 7 * 4 and {c.seed for c in g.cells()} == {300, 301, 302, 303}
    fast = g.env_kwargs_for(Cell("DHC-Triangle-v1", "triangle_fast4", 300))
    assert fast["task"] == TriangleReference(period=0.2) and fast["drift"] == "random"
    assert isinstance(g.env_kwargs_for(Cell("DHC-Triangle-v1", "sine_8hz", 300))["task"], SineReference)
    assert g.env_kwargs_for(Cell("DHC-Step-v1", "step_load_x3", 300))["task"] == StepReference(load=300.0)
    # a suite without scenario_ids hashes as before the field existed
    assert "scenario_ids" not in SUITES["heldout"].definition() and "scenario_ids" in g.definition()


def test_sine_reference_table_and_checks() -> None:
    ref = SineReference(amplitude=5e-6, frequency=8.0)
    t = np.arange(0, 2.0005, 1e-3)
    tab = ref.table(t)
    w = 2 * np.pi * 8.0
    assert np.allclose(tab[:, 0], 5e-6 * np.sin(w * t)) and np.allclose(tab[:, 1], 5e-6 * w * np.cos(w * t))
    assert np.allclose(tab[:, 2], -5e-6 * w * w * np.sin(w * t)) and not tab[:, 3].any()
    with pytest.raises(ValueError, match="frequency must be a finite rate > 0 Hz"):
        SineReference(frequency=0.0)
    with pytest.raises(ValueError, match="amplitude must be a finite length > 0 m"):
        SineReference(amplitude=-1.0)
    # the paper's IDs are untouched by the new reference
    assert dhc_env.TASKS["triangle"].reference == TriangleReference()


def test_generalization_cell_runs_the_stretched_reference() -> None:
    g = get_suite("generalization")
    (r,) = run_suite("pid:B", g, progress=False, cells=[Cell("DHC-Triangle-v1", "triangle_fast4", 300)])
    assert r.task == "triangle" and not r.terminated
    # reversals every 0.1 s on the 4x faster triangle: its reversal metrics are defined
    assert np.isfinite(r.metrics["reversal_peak_error"]) and r.metrics["reversal_peak_error"] > 0
