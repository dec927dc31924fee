"""Tests of the headline comparison, learned against model-based (board/comparison.py)."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import pytest

import dhc_bench.board.submission as submission
from dhc_bench.board import comparison
from dhc_bench.board.entries import LEARNED_KINDS, load_entries
from dhc_bench.board.render import score_entries
from dhc_bench.eval import stats
from dhc_bench.eval.scores import aggregate_entry

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
N = 100


def references(suite: str) -> dict:
    """The base's rows, from the shipped pid+ff entry (the base scores 0 against itself)."""
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == "PID-B + static feed-forward" and data["suite"]["name"] == suite:
            return {"pid+ff": data["results"]}
    raise AssertionError(f"no shipped pid+ff entry on {suite!r}")


@pytest.fixture(scope="module")
def scored():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(submission, "aggregate_entry", functools.partial(aggregate_entry, n_resamples=N))
        mp.setattr(submission, "_SCORE_MEMO", {})
        entries, errors = load_entries(REPO / "leaderboard")
        assert not errors
        out, more = score_entries([e for e in entries if e.entry["suite"]["name"] == "standard"], references, False)
        assert not more
        yield out


def test_each_base_gets_its_best_learned_entry_against_the_best_ranked_model_based_one(scored):
    rows = comparison.comparison_rows(scored, "standard", n_resamples=N)
    group = [s for s in scored if s.entry["suite"]["name"] == "standard"]
    model = [s for s in group if s.entry["kind"] not in LEARNED_KINDS and s.status == "ranked"]
    best_model = max(model, key=lambda s: s.iqm)
    bases = {s.entry["base"] for s in group if s.entry["kind"] in LEARNED_KINDS and s.entry.get("base")}
    assert rows and [r["base"] for r in rows] == sorted(bases)
    for r in rows:
        assert r["model_based"]["name"] == best_model.entry["name"]
        mine = [s for s in group if s.entry["kind"] in LEARNED_KINDS and s.entry.get("base") == r["base"]]
        assert r["learned"]["iqm"] == max(s.iqm for s in mine)
        lo, hi = r["learned"]["ci"]
        mlo, mhi = r["model_based"]["ci"]
        assert r["disjoint"] == (lo > mhi or hi < mlo)
        # the probability of improvement is the paired one on the same cells, in [0, 1], inside its interval
        learned = next(s for s in mine if s.iqm == r["learned"]["iqm"])
        tab = lambda s: stats.ScoreTable.from_rows(s.entry["results"], s.scores["rows"])  # noqa: E731
        p = stats.probability_of_improvement(tab(learned).matrix(), tab(best_model).matrix())
        assert r["p_improvement"] == pytest.approx(p)
        assert r["p_ci"][0] <= r["p_improvement"] <= r["p_ci"][1]


def test_a_learned_entry_below_the_model_based_one_has_a_low_probability_of_improvement(scored):
    rows = comparison.comparison_rows(scored, "standard", n_resamples=N)
    below = [r for r in rows if r["disjoint"] and r["learned"]["ci"][1] < r["model_based"]["ci"][0]]
    assert below  # the shipped v1 residuals all score below the best model-based controller
    assert all(r["p_improvement"] < 0.5 for r in below)


def test_markdown_names_every_row_and_no_model_based_entry_gives_a_sentence(scored):
    rows = comparison.comparison_rows(scored, "standard", n_resamples=N)
    md = comparison.comparison_markdown({"standard": rows, "empty": []})
    for r in rows:
        assert r["learned"]["name"] in md and f"{r['learned']['iqm']:+.1f}" in md
    assert "No learned residual entry" in md.split("### empty")[1]


def test_training_hours_sum_the_run_info_of_every_seed_or_say_unrecorded(tmp_path):
    for i, wall in enumerate((1800.0, 3600.0)):
        d = tmp_path / f"run{i}" / "agent"
        d.mkdir(parents=True)
        (d.parent / "run_info.json").write_text(json.dumps({"total_wall_time_s": wall}))
    entry = {"agents": ["run0/agent", "run1/agent"]}
    assert comparison.training_hours(entry, tmp_path) == pytest.approx(1.5)
    assert comparison.training_hours({"agents": ["run0/agent", "missing/agent"]}, tmp_path) is None


def test_the_default_suite_is_the_headline_one(tmp_path):
    from dhc_bench.board.render import HEADLINE_SUITE, SUITE_ORDER

    (tmp_path / "entries").mkdir()
    v1 = next(p for p in sorted(SHIPPED.glob("*.json")) if json.loads(p.read_text())["suite"]["name"] == "standard")
    (tmp_path / "entries" / v1.name).write_text(v1.read_text())
    report = comparison.comparison_report(tmp_path, n_resamples=N)  # a v1 entry only: not the headline's
    assert list(report) == [HEADLINE_SUITE] == [SUITE_ORDER[0]] == ["standard-v2"]
    assert report["standard-v2"] == []
