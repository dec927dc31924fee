"""The README's leaderboard table (reports/overview.py): the board's scores, one row per agent, suites in order."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import SUITE_ORDER, score_entries
from dhc_bench.reports import overview

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
ZERO = {"standard-v2": "PID-B + static feed-forward, tuned", "standard": "PID-B + static feed-forward"}


def _shipped(name: str, suite: str) -> Path:
    for p in sorted(SHIPPED.glob("*.json")):
        d = json.loads(p.read_text())
        if d["name"] == name and d["suite"]["name"] == suite:
            return p
    raise AssertionError(f"no shipped entry {name!r} on {suite!r}")


def references(suite: str) -> dict:
    return {"pid+ff": json.loads(_shipped(ZERO[suite], suite).read_text())["results"]}


def test_one_row_per_entry_the_headline_first_and_the_boards_numbers(tmp_path, capsys):
    (tmp_path / "entries").mkdir()
    picked = [
        ("PID-B", "standard"),
        ("PID-B", "standard-v2"),
        ("PID-B + static feed-forward", "standard"),
        ("PID-B + static feed-forward", "standard-v2"),
        ("PID-B + static feed-forward, tuned", "standard-v2"),
        ("oracle (privileged, not ranked)", "standard-v2"),
    ]
    for i, (name, suite) in enumerate(picked):
        shutil.copy(_shipped(name, suite), tmp_path / "entries" / f"e{i}.json")
    scored, errors = score_entries(load_entries(tmp_path)[0], references, progress=False)
    assert not errors
    suites, rows = overview.overview_rows(scored)
    assert suites == ["standard-v2", "standard"] == [s for s in SUITE_ORDER if s in suites]
    by = {r["name"]: r for r in rows}
    assert len(rows) == 4  # PID-B and pid+ff once each, on both suites
    assert by["PID-B + static feed-forward, tuned"]["cells"] == {"standard-v2": "0.0 [0.0, 0.0]"}
    assert by["PID-B + static feed-forward"]["cells"]["standard"] == "0.0 [0.0, 0.0]"
    for s in scored:  # every cell is the board's recomputed score
        lo, hi = s.scores["overall"]["ci"]
        want = f"{s.iqm:.1f} [{lo:.1f}, {hi:.1f}]".replace("-", "\u2212")
        assert by[s.entry["name"]]["cells"][s.entry["suite"]["name"]] == want
    # ranked rows by the headline score, the reference row last
    names = [r["name"] for r in rows]
    assert names[-1] == "oracle (privileged, not ranked)" and by[names[-1]]["status"] == "reference"
    head = [by[n]["scores"]["standard-v2"] for n in names[:-1]]
    assert head == sorted(head, reverse=True)
    md = overview.overview_markdown(scored)
    assert "| entry | agents | `standard-v2` | `standard` |" in md
    assert "`standard-v2` pid+ff:tuned, `standard` pid+ff" in md
    assert md.count("\n| ") == 1 + len(rows)
    oracle = next(ln for ln in md.splitlines() if ln.startswith("| oracle"))
    assert oracle.endswith(" | – |")  # no entry on standard
    with pytest.raises(FileNotFoundError, match="field 'root'"):
        overview.overview_report(tmp_path / "nowhere")
