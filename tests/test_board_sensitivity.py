"""The scale-sensitivity marks on the board: the flips of ``dhc-bench leaderboard sensitivity``, on both pages.

A fixture board holds two entries built from the shipped zero's rows of ``standard-v2``: one whose
first cost of every cell is 0.3x the zero's and its other costs 10x, one 1.2x better on every
cost. The log-ratio weighs the 10x losses more than the linear ratio does, so the two scales order
them differently (asserted first): both carry the mark and the pair is listed. A board whose
entries are uniformly better or worse has no flip.
"""

from __future__ import annotations

import copy
import html
import json
import re
from pathlib import Path

import pytest

import dhc_bench.board.submission as submission
from dhc_bench.board import sensitivity as bs
from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import (
    SCALE_VARIANTS_TEXT,
    flip_marks,
    flip_sentence,
    render_html,
    render_markdown,
    scale_marks,
    score_entries,
)
from dhc_bench.eval.scores import COST_COMPONENTS
from dhc_bench.eval.sensitivity import VARIANTS
from dhc_bench.reports.leaderboard import render

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
SUITE = "standard-v2"
LINEAR = VARIANTS[1].name


def _shipped(name: str, suite: str = SUITE) -> dict:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(f"no shipped entry {name!r} on {suite!r}")


ZERO = _shipped("PID-B + static feed-forward, tuned")


def references(suite: str) -> dict:
    """The suite's zero rows, under the key the board keeps them (no episode run)."""
    assert suite == SUITE
    return {"pid+ff": ZERO["results"]}


def _scaled(name: str, factor: float, first: float | None = None) -> dict:
    """A copy of the shipped PID-B entry whose metrics are ``factor`` x the zero's (its first cost ``first`` x)."""
    e = copy.deepcopy(_shipped("PID-B"))
    base = {(r["env_id"], r["scenario"], r["seed"]): r for r in ZERO["results"]}
    e["name"] = name
    for r in e["results"]:
        b = base[(r["env_id"], r["scenario"], r["seed"])]
        key = COST_COMPONENTS[r["task"]][0].key
        f = {k: first if k == key and first is not None else factor for k in b["metrics"]}
        r["metrics"] = {k: None if v is None else float(v) * f[k] for k, v in b["metrics"].items()}
        r["terminated"] = False
    return e


def _board(tmp_path: Path, entries: dict[str, dict]) -> Path:
    (tmp_path / "entries").mkdir(parents=True)
    for fname, e in entries.items():
        (tmp_path / "entries" / fname).write_text(json.dumps(e))
    return tmp_path


@pytest.fixture
def flipping(tmp_path: Path) -> Path:
    """A board where ``mixed`` and ``steady`` change order between the log-ratio and the linear ratio."""
    return _board(
        tmp_path / "flip",
        {
            "mixed.json": _scaled("mixed", 10.0, first=0.3),
            "steady.json": _scaled("steady", 1 / 1.2),
        },
    )


def test_a_pair_that_flips_under_the_linear_ratio_is_marked_on_both_and_listed(flipping, monkeypatch):
    render(flipping, plots=False, references=references, attribution="off")
    md, page = (flipping / "README.md").read_text(), (flipping / "index.html").read_text()
    # the same numbers as the command, which reads the board's trusted references (here the zero's rows)
    monkeypatch.setattr(submission, "trusted_references", references)
    report = bs.sensitivity_report(flipping, [SUITE], n_resamples=2000)
    fl = report[SUITE]["flips"]
    heads = {n: t["scores"][VARIANTS[0].name]["iqm"] for n, t in report[SUITE]["entries"].items()}
    lins = {n: t["scores"][LINEAR]["iqm"] for n, t in report[SUITE]["entries"].items()}
    assert (heads["mixed"] > heads["steady"]) != (lins["mixed"] > lins["steady"])  # the constructed case flips
    lin = [f for f in fl if f["variant"] == LINEAR]
    assert len(lin) == 1 and {lin[0]["a"], lin[0]["b"]} == {"mixed", "steady"}
    how = "disjoint" if lin[0]["disjoint"] else "overlapping"
    # the board computed exactly that report (same function, same entries, same references)
    scored, _ = score_entries(load_entries(flipping)[0], references, progress=False)
    assert bs.board_sensitivity(scored, references) == report
    # the mark, on both entries, in both pages
    for me, other in (("mixed", "steady"), ("steady", "mixed")):
        mark = f"\u21c5 {LINEAR}: flips with {other} ({how})"
        row = next(ln for ln in md.splitlines() if ln.startswith(f"| {1 if heads[me] > heads[other] else 2} | {me} |"))
        cell = row.rstrip(" |").split(" | ")[-1].split("; ")  # the last column: one item per flip
        assert mark in cell and all(c.startswith("\u21c5 ") and c.endswith(f"flips with {other} ({how})") for c in cell)
        tr = re.search(rf'<tr class="ranked" data-name="{me}">(.*?)</tr>', page, re.S)
        assert tr and f'<td class="flip">{html.escape(mark, quote=True)}' in tr.group(1)
    # the pair in the list under the table, once per variant it flips under, with both scores
    sentence = flip_sentence(lin[0])
    assert f"({lin[0]['headline'][0]:.1f})" in sentence and f"({lin[0]['under'][0]:.1f} vs" in sentence
    assert f"- {flip_sentence(lin[0], strong=lambda t: f'**{t}**')}" in md
    assert md.count("### scale sensitivity (ranked entries)") == 1
    items = re.search(r'<ul class="flips" data-suite="standard-v2">(.*?)</ul>', page, re.S).group(1)
    assert items.count("<li") == len(fl)
    assert f">{flip_sentence(lin[0], strong=lambda t: f'<strong>{t}</strong>')}</li>" in items
    # the sentence saying where the variants are defined
    assert "docs/scoring.md" in SCALE_VARIANTS_TEXT and all(v.name in SCALE_VARIANTS_TEXT for v in VARIANTS[1:])
    assert html.escape(SCALE_VARIANTS_TEXT, quote=True) in page


def test_a_board_without_a_flip_shows_no_mark(tmp_path):
    board = _board(
        tmp_path,
        {
            "better.json": _scaled("better", 0.5),
            "worse.json": _scaled("worse", 2.0),
            "oracle.json": {**_scaled("privileged row", 0.1), "agents": ["oracle"]},  # a reference row
        },
    )
    render(board, plots=False, references=references, attribution="off")
    md, page = (board / "README.md").read_text(), (board / "index.html").read_text()
    scored, _ = score_entries(load_entries(board)[0], references, progress=False)
    sens = bs.board_sensitivity(scored, references)
    assert sens[SUITE]["flips"] == [] and set(sens[SUITE]["entries"]) == {"better", "worse", "privileged row"}
    rows = [ln for ln in md.splitlines() if ln.startswith("| ")]
    assert len(rows) == 3 + 2 and not any("\u21c5" in ln for ln in rows)  # header and rows of 2 tables
    assert [ln.rstrip(" |").split(" | ")[-1] for ln in rows] == [
        "scale variants",
        "–",
        "–",
        "scale variants",
        "not ranked",
    ]
    cells = re.findall(r"<td[^>]*>(.*?)</td>", page, re.S)
    assert cells and not any("\u21c5" in c for c in cells) and 'class="flip"' not in page
    assert "- no pair of ranked entries changes order under any variant" in md
    marks = scale_marks(scored, sens)
    assert sorted(marks.values()) == ["not ranked", "–", "–"]
    # without the sensitivity, the pages have no such column nor list (the functions' old output)
    entries = load_entries(board)[0]
    assert "scale variants" not in render_markdown(entries, [], scored)
    assert "scale variants" not in render_html(entries, [], [], board, scored)
    assert "scale variants" in md and "scale variants" in page


def test_flip_marks_name_the_other_entry_and_the_variant():
    report = {
        "entries": {"A": {"file": "a.json"}, "B": {"file": "b.json"}, "C": {"file": "c.json"}},
        "flips": [
            {"a": "A", "b": "B", "variant": "linear ratio", "disjoint": True, "headline": [3, 1], "under": [1, 2]},
            {"a": "A", "b": "B", "variant": "floor x2", "disjoint": True, "headline": [3, 1], "under": [0, 2]},
        ],
    }
    assert flip_marks(report) == {
        "a.json": ["\u21c5 linear ratio: flips with B (disjoint)", "\u21c5 floor x2: flips with B (disjoint)"],
        "b.json": ["\u21c5 linear ratio: flips with A (disjoint)", "\u21c5 floor x2: flips with A (disjoint)"],
    }
    assert flip_sentence(report["flips"][0]) == (
        "A (3.0) is ahead of B (1.0) on the headline, behind under linear ratio (1.0 vs 2.0): "
        "disjoint headline intervals"
    )
