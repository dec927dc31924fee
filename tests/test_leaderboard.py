"""The evaluation suite, the scores and the shared leaderboard."""

from __future__ import annotations

import itertools
import json
import multiprocessing as mp
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dhc_bench.board.entries import EntryError, load_entries, submit, validate_entry
from dhc_bench.board.render import md_escape, score_entries
from dhc_bench.board.verify import verify_entry
from dhc_bench.eval.scores import aggregate, bootstrap_ci, iqm, normalized_score
from dhc_bench.eval.suite import SUITES, Cell, Suite, get_suite, run_suite
from dhc_bench.reports.leaderboard import render

ROOT = Path(__file__).resolve().parent.parent / "leaderboard"


def shipped_references(suite_name: str) -> dict:
    """The base's rows of the shipped base entry of the suite (themselves verified by a test below)."""
    return {"pid+ff": json.loads(shipped("PID-B + static feed-forward", suite_name).read_text())["results"]}


#: The neighbours on ``standard`` (ranked entries ordered by interval) whose intervals overlap; every
#: other pair of neighbours is separated. The untuned adaptive servo and LQG (README "The leaderboard
#: today"), and two pairs of a tuned contender with a neighbour (docs/scoring.md, the contenders tuned).
OVERLAPPING = {
    frozenset({"adaptive LuGre servo (v1 sensors)", "LQG (delay-aware Kalman filter + LQR)"}),
    frozenset({"LQG (delay-aware Kalman filter + LQR)", "LQG (delay-aware Kalman filter + LQR), tuned"}),
    frozenset({"ARC (adaptive robust control), tuned", "PID-B + static feed-forward, tuned"}),
}
#: The best ranked entry on ``standard``, separated from every other.
TOP = "adaptive LuGre servo (v1 sensors), tuned"


def shipped(name: str, suite: str = "paper") -> Path:
    for p in sorted((ROOT / "entries").glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return p
    raise AssertionError(f"no shipped entry named {name!r} on suite {suite!r}")


@pytest.mark.parametrize("suite", ["paper", "standard", "heldout"])
def test_shipped_base_scores_0_and_the_references_rank(suite):
    entries, errors = load_entries(ROOT)
    assert not errors
    assert not any(e.stale for e in entries)
    entries = [e for e in entries if e.entry["suite"]["name"] == suite]  # scoring costs a bootstrap an entry
    scored, errors = score_entries(entries, shipped_references)
    assert not errors and len(scored) == len(entries)
    by_name = {s.entry["name"]: s for s in scored}
    base, pid, ada = (by_name[n].scores for n in ("PID-B + static feed-forward", "PID-B", "adaptive LuGre"))
    for task in ("step", "ramp", "triangle"):
        assert base["per_task"][task]["iqm"] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(base["rows"], 0.0)
    # the oscillating PID-B is far below the base, the adaptive law above PID-B on every task
    assert pid["overall"]["ci"][1] < -50.0
    for task in ("step", "ramp", "triangle"):
        assert ada["per_task"][task]["iqm"] > pid["per_task"][task]["iqm"]
    # the oracle is shown, never ranked
    oracle = by_name["oracle (privileged, not ranked)"]
    assert oracle.rank is None
    if suite == "standard":  # the headline separates every ranked neighbour but the stated pairs
        cis = sorted((s.scores["overall"]["ci"], s.entry["name"]) for s in scored if s.status == "ranked")
        assert len(cis) >= 13
        seen = set()
        for (lo_ci, lo_name), (hi_ci, hi_name) in itertools.pairwise(cis):
            if frozenset({lo_name, hi_name}) in OVERLAPPING:  # stated to overlap
                assert lo_ci[1] >= hi_ci[0]
                seen.add(frozenset({lo_name, hi_name}))
                continue
            assert lo_ci[1] < hi_ci[0], f"{lo_name} {lo_ci} overlaps {hi_name} {hi_ci}"
        assert seen == OVERLAPPING  # every stated pair is a pair of neighbours
        assert cis[-1][1] == TOP  # above every other ranked entry, separated from the next
    # on the paper's ideal plant the adaptive law's cost is far below the PID's on every cell
    pid_e, ada_e = by_name["PID-B"].entry, by_name["adaptive LuGre"].entry
    j_pid = {(r["env_id"], r["scenario"], r["seed"]): r["metrics"]["iae"] for r in pid_e["results"]}
    for r in ada_e["results"]:
        if suite == "paper":
            assert r["metrics"]["iae"] < 0.5 * j_pid[(r["env_id"], r["scenario"], r["seed"])]
        else:  # on v1 the settled cost (the start transient excluded) still is
            assert r["metrics"]["iae_settled"] < 0.5 * j_pid[(r["env_id"], r["scenario"], r["seed"])]


def test_normalized_score_and_iqm():
    assert normalized_score(3.0, 3.0, 1.0) == 0.0
    assert normalized_score(1.0, 3.0, 1.0) == 100.0
    assert normalized_score(2.0, 3.0, 1.0) == 50.0
    with pytest.raises(ValueError, match="differ"):
        normalized_score(1.0, 2.0, 2.0)
    # IQM drops the outer quartiles
    assert iqm([0, 1, 2, 3, 4, 5, 6, 1000]) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_bootstrap_contains_point_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(0)
    widths = []
    for n in (10, 40, 160, 640):
        x = rng.normal(50.0, 10.0, size=n)
        lo, hi = bootstrap_ci(x)
        assert lo <= iqm(x) <= hi
        widths.append(hi - lo)
    assert widths[0] > widths[1] > widths[2] > widths[3]
    assert bootstrap_ci([7.0]) == (7.0, 7.0)
    agg = aggregate([1.0, 2.0, 3.0])
    assert agg.n == 3 and agg.ci[0] <= agg.iqm <= agg.ci[1]


def test_suite_definition_and_hash():
    s = get_suite("paper")
    cells = s.cells()
    # deterministic scenarios once, the seeded random draws on every seed
    assert sum(c.scenario == "random" for c in cells) == 3 * len(s.random_seeds)
    assert sum(c.scenario == "none" for c in cells) == 3
    assert s.hash == get_suite("paper").hash
    changed = Suite("paper", 1, hash_name="standard", env_kwargs={"sensor_noise": {"x": 1e-7}})
    assert changed.hash != s.hash
    with pytest.raises(ValueError, match="unknown suite"):
        get_suite("bogus")


def test_suite_results_do_not_depend_on_workers():
    cells = [Cell("DHC-Step-v0", "random", 3), Cell("DHC-Ramp-v0", "warmup", 0), Cell("DHC-Triangle-v0", "random", 1)]
    one = [r.to_dict() for r in run_suite("pid:B", "paper", workers=1, progress=False, cells=cells)]
    two = [r.to_dict() for r in run_suite("pid:B", "paper", workers=2, progress=False, cells=cells)]
    assert one == two
    assert [(r["env_id"], r["scenario"], r["seed"]) for r in one] == [(c.env_id, c.scenario, c.seed) for c in cells]


def test_run_suite_takes_any_object_with_predict_and_factories():
    """The README's promise: an object with SB3's predict (or a factory of one) is scored like a name."""
    import gymnasium as gym

    from dhc_bench.agents.pid import PIDController

    cells = [Cell("DHC-Step-v0", "random", 3), Cell("DHC-Ramp-v0", "warmup", 0)]
    by_name = [r.to_dict() for r in run_suite("pid:B", "paper", workers=1, progress=False, cells=cells)]
    pid = PIDController(gym.make("DHC-Step-v0"))  # one object for every cell: episode_start resets it
    by_object = [r.to_dict() for r in run_suite(pid, "paper", workers=2, progress=False, cells=cells)]
    by_factory = [r.to_dict() for r in run_suite(PIDController, "paper", progress=False, cells=cells)]
    assert by_object == by_name and by_factory == by_name


def _submit_copy(args):
    entry, root = args
    return str(submit(entry, root))


def test_concurrent_submits_all_land(tmp_path):
    entry = json.loads(shipped("PID-B").read_text())
    with mp.get_context("fork").Pool(8) as pool:
        paths = pool.map(_submit_copy, [(entry, str(tmp_path))] * 8)
    assert len(set(paths)) == 8
    entries, errors = load_entries(tmp_path)
    assert len(entries) == 8 and not errors
    assert not list((tmp_path / "entries").glob(".tmp-*"))


def test_corrupt_entries_are_reported_and_the_rest_renders(tmp_path):
    (tmp_path / "entries").mkdir()
    for name in ("PID-B", "adaptive LuGre"):
        shutil.copy(shipped(name), tmp_path / "entries" / shipped(name).name)
    (tmp_path / "entries" / "torn.json").write_text('{"schema_version": 1, "name": "x"')
    bad = json.loads(shipped("PID-B").read_text())
    bad["results"][3]["metrics"]["iae"] = "lots"
    (tmp_path / "entries" / "bad-metric.json").write_text(json.dumps(bad))
    bad2 = json.loads(shipped("PID-B").read_text())
    bad2["kind"] = "magic"
    (tmp_path / "entries" / "bad-kind.json").write_text(json.dumps(bad2))
    readme, errors = render(tmp_path, plots=False, references=shipped_references)
    fields = {Path(e.file).name: e.field for e in errors}
    assert fields == {"torn.json": "<file>", "bad-metric.json": "results[3].metrics.iae", "bad-kind.json": "kind"}
    text = readme.read_text()
    assert "| PID-B |" in text and "| adaptive LuGre |" in text
    assert "bad-metric.json" in text and md_escape("results[3].metrics.iae") in text


def test_validation_names_the_field():
    entry = json.loads(shipped("PID-B").read_text())
    validate_entry(entry)
    for mutate, field in [
        (lambda e: e.pop("provenance"), "provenance"),
        (lambda e: e["suite"].update(hash=5), "suite.hash"),
        (lambda e: e["results"][0].update(seed="zero"), "results[0].seed"),
        (lambda e: e["results"][0].update(task="ramp"), "results[0].task"),
        (lambda e: e["results"][0].update(terminated=True), "results[0].terminated"),
        (lambda e: e.update(kind="residual", base=None), "base"),
    ]:
        e = json.loads(json.dumps(entry))
        mutate(e)
        with pytest.raises(EntryError) as info:
            validate_entry(e)
        assert info.value.field == field
    e = json.loads(json.dumps(entry))
    e["results"][0]["metrics"]["iae"] = float("nan")
    with pytest.raises(EntryError, match=r"results\[0\]\.metrics\.iae.*must be a finite number"):
        submit(e, "never-written")
    assert not Path("never-written").exists()


def test_stale_suite_is_flagged_not_ranked(tmp_path):
    (tmp_path / "entries").mkdir()
    e = json.loads(shipped("PID-A").read_text())
    e["suite"]["hash"] = e["provenance"]["suite_hash"] = "0" * 16
    (tmp_path / "entries" / "old.json").write_text(json.dumps(e))
    shutil.copy(shipped("PID-B"), tmp_path / "entries" / "pidb.json")
    entries, errors = load_entries(tmp_path)
    assert not errors and {x.path.name: x.stale for x in entries} == {"old.json": True, "pidb.json": False}
    text = render(tmp_path, plots=False, references=shipped_references)[0].read_text()
    assert "stale entries" in text and "old.json" in text and "| PID-A |" not in text


def test_verify_passes_on_shipped_and_fails_on_tampered(tmp_path):
    path = shipped("PID-B")
    rep = verify_entry(path, progress=False, workers=2)
    assert rep.ok and rep.checked > 100
    e = json.loads(path.read_text())
    e["results"][5]["metrics"]["iae"] *= 0.9
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(e))
    rep = verify_entry(tampered, progress=False, workers=2)
    assert not rep.ok and len(rep.problems) == 1 and "iae" in rep.problems[0]
    # the CLI exits non-zero on a tampered entry
    out = subprocess.run(
        [sys.executable, "-m", "dhc_bench", "leaderboard", "verify", str(tampered)], capture_output=True, text=True
    )
    assert out.returncode == 1 and "NOT reproduced" in out.stdout


def test_evaluate_cli_quick_suite(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "dhc_bench",
            "evaluate",
            "pid:A",
            "--suite",
            "quick",
            "--submit",
            "--root",
            str(tmp_path),
            "--quiet",
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "PID-A on suite quick" in out.stdout
    entries, errors = load_entries(tmp_path)
    assert len(entries) == 1 and not errors
    e = entries[0].entry
    assert e["suite"]["hash"] == SUITES["quick"].hash
    assert len(e["results"]) == len(SUITES["quick"].cells())
    assert e["provenance"]["packages"]["numpy"] == np.__version__


def test_shipped_residual_agents_pass_the_safety_rule_on_heldout():
    """Every shipped learned residual entry on heldout: worst seed no worse than its base, no termination."""
    from dhc_bench.train.safety import check_safety

    entries, _ = load_entries(ROOT)
    held = [e.entry for e in entries if e.entry["suite"]["name"] == "heldout"]
    residual = [e for e in held if e["kind"] == "residual"]
    assert {e["name"] for e in residual} >= {"ppo-residual-pid-v1", "sac-residual-pid-v1"}
    for e in residual:
        base = next(b for b in held if b["name"] == e["base"])
        report = check_safety(e["results"], base["results"])
        assert report.ok, (e["name"], report.failures)
        assert len({r["agent_index"] for r in e["results"]}) == len(e["agents"]) >= 5
