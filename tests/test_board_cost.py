"""The board's cost: the reference-row cache (key, warm read), progress lines off a terminal, section 8."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dhc_bench.board.submission as submission
from dhc_bench.bench.board import demo_steps, loop_summarize, time_render
from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import score_entries
from dhc_bench.eval import progress
from dhc_bench.eval import stats as ST

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"


# ----- the reference-row cache -------------------------------------------------------------------
def test_the_cache_key_holds_the_suite_hash_the_sources_and_the_versions(monkeypatch, tmp_path):
    import dhc_env
    from dhc_bench.eval.suite import get_suite

    monkeypatch.setenv("DHC_BENCH_CACHE", str(tmp_path))
    path = submission.reference_cache_path("standard")
    assert path.parent == tmp_path and get_suite("standard").hash in path.name
    assert submission.reference_cache_path("standard") == path  # the same code: the same file
    assert path != submission.reference_cache_path("heldout")
    with monkeypatch.context() as mp:
        real = submission._version
        mp.setattr(submission, "_version", lambda p: "9.9" if p == "numba" else real(p))
        assert submission.reference_cache_path("standard") != path  # another numba: another file
    with monkeypatch.context() as mp:
        mp.setattr(dhc_env, "__version__", "0.0.0-other")
        assert submission.reference_cache_path("standard") != path  # another release: another file
    with monkeypatch.context() as mp:
        mp.setattr(submission, "_CACHE_FORMAT", submission._CACHE_FORMAT + 1)
        assert submission.reference_cache_path("standard") != path


def test_a_cached_suite_is_read_not_run(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DHC_BENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(submission, "_MEMO", {})
    calls = []

    def fake_run_suite(spec, s, workers=None, progress=True):
        calls.append(spec)
        return []

    monkeypatch.setattr(submission, "run_suite", fake_run_suite)
    lines: list[str] = []
    first = submission.trusted_references("quick", log=lines.append)
    assert calls == [submission.BASE_SPEC] and first == {submission.BASE_SPEC: []}
    assert "running the reference pid+ff on suite quick" in lines[0] and "cells in" in lines[1]
    assert json.loads(submission.reference_cache_path("quick").read_text()) == first
    monkeypatch.setattr(submission, "_MEMO", {})  # a new process: only the file is left
    lines.clear()
    assert submission.trusted_references("quick", log=lines.append) == first
    assert calls == [submission.BASE_SPEC] and lines == []  # read from the file, nothing run or said


# ----- progress ----------------------------------------------------------------------------------
def test_progress_off_a_terminal_is_one_line_per_step(capsys, monkeypatch):
    monkeypatch.delenv("DHC_BENCH_PROGRESS", raising=False)
    assert list(progress.steps(["a", "b", "c"], "doing", label=str.upper)) == ["a", "b", "c"]
    err = capsys.readouterr().err.splitlines()
    assert err[:3] == ["doing 1/3: A", "doing 2/3: B", "doing 3/3: C"] and err[3].startswith("doing: 3 done in ")
    monkeypatch.setenv("DHC_BENCH_PROGRESS", "0")
    assert list(progress.steps([1, 2], "quiet")) == [1, 2]
    progress.note("nothing")
    assert capsys.readouterr().err == ""


def test_scoring_the_board_says_which_entry_it_is_on(capsys, monkeypatch):
    monkeypatch.delenv("DHC_BENCH_PROGRESS", raising=False)
    base = next(json.loads(p.read_text()) for p in sorted(SHIPPED.glob("pid-b-static-feed-forward-*.json")))
    suite = base["suite"]["name"]
    entries = [e for e in load_entries(REPO / "leaderboard")[0] if e.entry["suite"]["name"] == suite and not e.stale]
    entries = [e for e in entries if e.entry["kind"] == "fixed"][:3]
    scored, errors = score_entries(entries, lambda s: {submission.BASE_SPEC: base["results"]})
    assert len(scored) == 3 and not errors
    err = capsys.readouterr().err.splitlines()
    assert all(ln.startswith(f"leaderboard: scoring entry {k}/3: ") for k, ln in zip((1, 2, 3), err, strict=False))
    assert f"suite {suite}" in err[0] and err[3].startswith("leaderboard: scoring entry: 3 done in")
    score_entries(entries, lambda s: {submission.BASE_SPEC: base["results"]}, progress=False)
    assert capsys.readouterr().err == ""


# ----- section 8 ---------------------------------------------------------------------------------
def test_section_8_times_the_loop_that_gave_todays_numbers():
    rng = np.random.default_rng(4)
    rows, sc = [], []
    for k, task in enumerate(("step", "ramp", "triangle", "step")):
        for run in range(6):
            for sd in range(3):
                rows.append({"task": task, "scenario": f"s{k}", "seed": sd, "agent_index": run})
                sc.append(float(rng.normal(-10.0, 30.0)))
    table = ST.ScoreTable.from_rows(rows, sc)
    assert loop_summarize(table, n_resamples=200, seed=2) == ST.summarize(table, n_resamples=200, seed=2)


def test_time_render_runs_the_command_and_reports_its_cost(tmp_path):
    import os

    board = tmp_path / "board"
    (board / "entries").mkdir(parents=True)
    env = {**os.environ, "DHC_BENCH_CACHE": str(tmp_path / "cache")}
    r = time_render(board, env, ["--no-plots"])
    assert r["returncode"] == 0 and r["wall"] > 0 and r["cpu"] > 0 and (board / "README.md").is_file()
    assert len(r["load_before"]) == len(r["load_after"]) == 3 and min(r["load_before"] + r["load_after"]) >= 0
    with pytest.raises(RuntimeError, match="failed"):
        time_render(tmp_path / "missing", env, ["--no-plots"])


def test_the_demos_steps_are_timed_from_its_progress_lines():
    lines = [
        "warning: something else",
        "demo step 1/4: the paper's reproduction into /tmp/x/reproduce (0 s so far)",
        "demo step 2/4: the task overview, 8 registered IDs (41 s so far)",
        "leaderboard: scoring entry 3/35: ...",
        "demo step 3/4: the leaderboard of leaderboard/entries (55 s so far)",
        "demo step 4/4: the headline figures (98 s so far)",
    ]
    got = demo_steps(lines, 130.0)
    assert [w for _, w in got] == [41.0, 14.0, 43.0, 32.0]
    assert got[1][0] == "the task overview, 8 registered IDs" and sum(w for _, w in got) == 130.0
    assert demo_steps(["no steps here"], 5.0) == []
