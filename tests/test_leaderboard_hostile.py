"""Regression tests of the leaderboard against hostile or careless entries: each reproducer of the issue."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dhc_bench.board.entries import (
    MAX_DEPTH,
    EntryError,
    LoadedEntry,
    load_entries,
    submit,
    validate_entry,
)
from dhc_bench.board.render import ScoredEntry, md_escape, render_html, score_entries
from dhc_bench.board.submission import check_one_spec
from dhc_bench.board.verify import verify_entry
from dhc_bench.eval.scores import rank_status
from dhc_bench.reports.leaderboard import plot_label, plot_tasks, render

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
ZOO = REPO / "agents" / "zoo"
CLI = (sys.executable, "-m", "dhc_bench")


def shipped(name: str, suite: str = "paper") -> dict:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(f"no shipped entry named {name!r} on suite {suite!r}")


def references(suite_name: str) -> dict:
    """The base's rows of the shipped entry (scale v1 scores against the base, pid+ff)."""
    return {"pid+ff": shipped("PID-B + static feed-forward", suite_name)["results"]}


@pytest.fixture
def board(tmp_path: Path) -> Path:
    """A leaderboard with the shipped PID-A, PID-B and adaptive entries."""
    (tmp_path / "entries").mkdir()
    for name, fname in (("PID-A", "pida.json"), ("PID-B", "pidb.json"), ("adaptive LuGre", "ada.json")):
        (tmp_path / "entries" / fname).write_text(json.dumps(shipped(name)))
    return tmp_path


def put(board: Path, name: str, data: dict | str | bytes) -> Path:
    p = board / "entries" / name
    if isinstance(data, dict):
        data = json.dumps(data)
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def ranks(board: Path) -> tuple[dict[str, int | None], dict[str, str]]:
    entries, errors = load_entries(board)
    scored, more = score_entries(entries, references)
    return {s.path.name: s.rank for s in scored}, {Path(e.file).name: e.field for e in errors + more}


def test_forged_iqm_is_ignored_scores_are_recomputed(board):
    e = shipped("PID-A")
    e["scores"]["overall"]["iqm"] = 999.0
    e["scores"]["overall"]["ci"] = "not a list"  # wrong types in stored aggregates cannot stop anything
    e["scores"]["per_task"] = [1, 2]
    put(board, "forged.json", e)
    r, errs = ranks(board)
    assert not errs
    assert r["ada.json"] == 1 and {r["forged.json"], r["pida.json"]} == {2, 3} and r["pidb.json"] == 4
    scored = {s.path.name: s for s in score_entries(load_entries(board)[0], references)[0]}
    assert scored["forged.json"].iqm == pytest.approx(scored["pida.json"].iqm)  # PID-A's own score


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('"iqm": Infinity', "scores.overall.iqm"),
        ('"iqm": -Infinity', "scores.overall.iqm"),
        ('"iqm": NaN', "scores.overall.iqm"),
        ('"iqm": 1e999', "scores.overall.iqm"),
    ],
)
def test_non_finite_numbers_anywhere_are_refused_with_the_field(board, text, field):
    raw = json.dumps(shipped("PID-A"))
    raw = raw.replace('"iqm": ' + json.dumps(shipped("PID-A")["scores"]["overall"]["iqm"]), text, 1)
    assert text in raw
    put(board, "inf.json", raw)
    r, errs = ranks(board)
    assert errs == {"inf.json": field} and "inf.json" not in r
    e = shipped("PID-A")
    e["training"] = {"lr": float("nan")}
    with pytest.raises(EntryError) as info:
        validate_entry(e)
    assert info.value.field == "training.lr"


def test_cherry_picked_cells_are_refused_and_do_not_verify(board, tmp_path):
    e = shipped("PID-A")
    pid = {(r["env_id"], r["scenario"], r["seed"]): r["metrics"]["iae"] for r in [*shipped("PID-B")["results"]]}
    best = sorted(e["results"], key=lambda r: r["metrics"]["iae"] / pid[(r["env_id"], r["scenario"], r["seed"])])
    e["results"] = best[:4]
    path = put(board, "best4.json", e)
    r, errs = ranks(board)
    assert errs == {"best4.json": "results"} and "best4.json" not in r
    rep = verify_entry(path, progress=False, workers=1)
    assert not rep.ok and any("35 missing cell(s)" in p for p in rep.problems)
    # a duplicated cell and a foreign cell are refused too
    e = shipped("PID-A")
    e["results"].append(dict(e["results"][0]))
    put(board, "dup.json", e)
    e = shipped("PID-A")
    e["results"][0] = {**e["results"][0], "seed": 77}
    put(board, "foreign.json", e)
    _, errs = load_entries(board)
    reasons = {Path(x.file).name: x.reason for x in errs}
    assert "duplicate" in reasons["dup.json"] and "foreign" in reasons["foreign.json"]


def test_verify_checks_flags_and_the_agent_card(tmp_path):
    e = shipped("PID-A")
    e["kind"] = "rl"  # a flag that feeds the ranking (provisional rule), not what the agent is
    p = tmp_path / "kind.json"
    p.write_text(json.dumps(e))
    rep = verify_entry(p, progress=False, workers=1)
    assert not rep.ok and any(x.startswith("kind is 'rl'") for x in rep.problems)
    e = shipped("PID-A")
    e["suite"]["hash"] = e["provenance"]["suite_hash"] = "0" * 16
    p.write_text(json.dumps(e))
    rep = verify_entry(p, progress=False, workers=1)
    assert not rep.ok and any("changed since the entry" in x for x in rep.problems)


def test_deep_nesting_is_refused_and_the_rest_renders(board):
    e = shipped("PID-A")
    e["training"] = {"x": "@"}
    raw = json.dumps(e).replace('"@"', "[" * 200_000 + "]" * 200_000)
    put(board, "deep.json", raw)
    e["training"] = {"x": "@"}
    put(board, "deep2.json", json.dumps(e).replace('"@"', "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)))
    readme, errors = render(board, plots=False, references=references)
    assert {Path(x.file).name: x.field for x in errors} == {"deep.json": "<file>", "deep2.json": "<file>"}
    assert "| PID-A |" in readme.read_text()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs symlinks and FIFOs")
def test_symlink_fifo_oversized_and_non_utf8_files_are_refused_by_name(board):
    entries = board / "entries"
    os.symlink("/dev/zero", entries / "zero.json")
    os.symlink(entries / "pida.json", entries / "link.json")
    os.mkfifo(entries / "fifo.json")
    with open(entries / "big.json", "wb") as fh:
        fh.truncate(17 * 1024 * 1024)
    (entries / "latin1.json").write_bytes(json.dumps(shipped("PID-A")).replace("PID-A", "PID-\xe9").encode("latin-1"))
    (entries / "folder.json").mkdir()
    readme, errors = render(board, plots=False, references=references)
    got = {Path(x.file).name: x.reason for x in errors}
    assert set(got) == {"zero.json", "link.json", "fifo.json", "big.json", "latin1.json", "folder.json"}
    assert "symbolic link" in got["zero.json"] and "symbolic link" in got["link.json"]
    assert "not a regular file" in got["fifo.json"] and "not a regular file" in got["folder.json"]
    assert "limit" in got["big.json"] and "UTF-8" in got["latin1.json"]
    assert "| PID-A |" in readme.read_text()


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda e: e.update(observes="error, v"), "observes"),
        (lambda e: e.update(observes=[1, 2]), "observes[0]"),
        (lambda e: e["provenance"].update(date=20261214), "provenance.date"),
        (lambda e: e["provenance"].update(date="yesterday"), "provenance.date"),
        (lambda e: e.update(name=["x"]), "name"),
        (lambda e: e.update(agents="pid:A"), "agents"),
        (lambda e: e["results"][2].update(metrics=[1.0]), "results[2].metrics"),
        (lambda e: e["results"][2].update(terminated="no"), "results[2].terminated"),
        (lambda e: e.update(extra_field=1), "extra_field"),
        (lambda e: e.update(ranked="yes"), "ranked"),
    ],
)
def test_wrong_types_are_refused_with_the_field_and_the_rest_renders(board, mutate, field):
    e = shipped("PID-A")
    mutate(e)
    put(board, "bad.json", e)
    readme, errors = render(board, plots=False, references=references)
    assert {Path(x.file).name: x.field for x in errors} == {"bad.json": field}
    assert "| PID-B |" in readme.read_text()


INJECT = "evil | 1 | <script>alert(1)</script> `code` [link](http://x) **b**\n| 1 | fake row |"


def test_markdown_and_html_injection_in_names_is_escaped(board):
    e = shipped("PID-A")
    e["name"] = INJECT
    e["knows"] = "<img src=x onerror=alert(1)>|"
    put(board, "evil-`name`|.json", e)
    readme, errors = render(board, plots=False, references=references)
    assert not errors
    text = readme.read_text()
    assert "<script>" not in text and "<img" not in text and "[link](http" not in text and "\\[link\\]" in text
    assert not any(line.startswith("| 1 | fake") for line in text.splitlines())
    table = [line for line in text.splitlines() if line.startswith("| ")]
    n_cols = table[0].count(" | ")
    assert all(line.replace("\\|", "").count(" | ") == n_cols for line in table)
    assert md_escape(INJECT).count("|") == md_escape(INJECT).count("\\|")
    page = (board / "index.html").read_text()
    assert "<script>alert" not in page and "<img src=x" not in page and "&lt;script&gt;alert(1)" in page
    assert 'href="entries/evil-%60name%60%7C.json"' in page


def test_mathtext_names_do_not_break_the_plots(tmp_path):
    assert plot_label("$\\frac{1}{0}$ x") == "\\$/frac{1}{0}\\$ x"
    e = shipped("PID-A")
    e["name"] = r"$\frac{1}{0$ \undefinedcommand $x^{$"
    e["agents"] = ["no/such/agent"]  # not run here: named in the legend, with its mathtext-looking name
    s = ScoredEntry(LoadedEntry(tmp_path / "x.json", e), {"overall": {"iqm": 0.0, "ci": [0, 0], "n": 1}})
    paths = plot_tasks([s], tmp_path / "plots")
    assert len(paths) == 3 and all(p.stat().st_size > 0 for p in paths)


def test_temporary_files_of_a_submit_are_never_entries(board):
    put(board, ".tmp-abc123.json", '{"schema_version": 1, "na')
    put(board, ".tmp-full.json", shipped("PID-A"))
    entries, errors = load_entries(board)
    assert not errors and sorted(e.path.name for e in entries) == ["ada.json", "pida.json", "pidb.json"]
    path = submit(shipped("PID-B"), board)
    assert not path.name.startswith(".")


def test_reference_rows_and_provisional_entries_are_not_ranked(board):
    e = shipped("PID-A")
    e["agents"] = ["oracle"]  # a reference row: the oracle's card is privileged (the file's flags decide nothing)
    e["name"] = "oracle"
    put(board, "oracle.json", e)
    ppo = shipped("PPO residual on PID-B")
    put(board, "ppo.json", ppo)
    r, errs = ranks(board)
    assert not errs and r["oracle.json"] is None and r["ppo.json"] is None
    assert sorted(v for v in r.values() if v is not None) == [1, 2, 3]
    assert rank_status(ppo) == (False, "provisional")
    # ten distinct agents (seeds) make a learned entry rankable
    ten = {**ppo, "agents": [f"a{i}" for i in range(10)], "training": {"seeds": list(range(10))}}
    ten["provenance"] = {**ppo["provenance"], "model_hashes": [f"{i:064x}" for i in range(10)]}
    assert rank_status(ten) == (True, "")
    same = {**ten, "provenance": {**ten["provenance"], "model_hashes": ["0" * 64] * 10}}
    assert rank_status(same) == (False, "provisional")
    readme, _ = render(board, plots=False, references=references)
    text = readme.read_text()
    assert "### reference rows (not ranked)" in text and "| reference | oracle |" in text
    assert "### provisional" in text and "| provisional | PPO residual on PID-B |" in text
    entries, _ = load_entries(board)
    scored, _ = score_entries(entries, references)
    page = render_html(entries, [], [], board, scored)
    assert page.count('<rect class="bar') == len(scored) == 5


def test_seeds_of_checks_one_spec():
    seeds = check_one_spec([ZOO / "ppo_pid_s0", ZOO / "ppo_pid_s1", ZOO / "ppo_pid_s2"])
    assert seeds == [0, 1, 2]
    with pytest.raises(ValueError, match="residual differs"):
        check_one_spec([ZOO / "ppo_pid_s0", ZOO / "ppo_adaptive_s1"])
    with pytest.raises(ValueError, match="same folder twice"):
        check_one_spec([ZOO / "ppo_pid_s0", ZOO / "ppo_pid_s0"])
    with pytest.raises(ValueError, match="not the built-in"):
        check_one_spec(["pid:A", ZOO / "ppo_pid_s0"])


def test_seeds_of_refuses_a_repeated_seed(tmp_path):
    for i in (0, 1):
        shutil.copytree(ZOO / "ppo_pid_s0", tmp_path / f"copy{i}")
    with pytest.raises(ValueError, match="repeat a training seed"):
        check_one_spec([tmp_path / "copy0", tmp_path / "copy1"])


def test_evaluate_gives_one_entry_per_agent(tmp_path):
    env = dict(os.environ, DHC_BENCH_CACHE=str(tmp_path / "cache"))
    out = subprocess.run(
        [
            *CLI,
            "evaluate",
            "pid:A",
            "adaptive:fixed",
            "--suite",
            "quick",
            "--submit",
            "--root",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    entries, errors = load_entries(tmp_path)
    assert not errors and sorted(e.entry["name"] for e in entries) == ["PID-A", "adaptive LuGre (adaptation off)"]
    assert all(e.entry["agents"] in (["pid:A"], ["adaptive:fixed"]) for e in entries)
    assert "PID-A on suite quick" in out.stdout and "adaptive LuGre (adaptation off) on suite quick" in out.stdout
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "dhc_bench",
            "evaluate",
            "--seeds-of",
            str(ZOO / "ppo_pid_s0"),
            str(ZOO / "ppo_none_s1"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=1800,  # a hang guard, not a speed bound
    )
    assert bad.returncode == 2 and "not a seed of the same spec" in bad.stderr


def test_a_killed_submits_temporary_file_is_swept_up_by_the_next_write(board):
    import time

    from dhc_bench.board.entries import TEMP_MAX_AGE, sweep_temp_files

    old = put(board, ".tmp-killed.json", '{"schema_version": 1, "na')
    fresh = put(board, ".tmp-inflight.json", "{")
    past = time.time() - TEMP_MAX_AGE - 60
    os.utime(old, (past, past))
    submit(shipped("PID-B"), board)
    assert not old.exists() and fresh.exists()  # a young one may be a write in flight
    # a writer that holds the lock is never swept, however old its file
    import fcntl

    held = put(board, ".tmp-held.json", "{")
    os.utime(held, (past, past))
    with open(held, "rb") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        assert sweep_temp_files(board / "entries") == []
    assert [p.name for p in sweep_temp_files(board / "entries")] == [".tmp-held.json"]


def test_a_failed_submit_leaves_no_temporary_file(board, monkeypatch):
    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        submit(shipped("PID-B"), board)
    assert not [p for p in (board / "entries").iterdir() if p.name.startswith(".")]


def test_every_page_and_plot_is_written_atomically(board, monkeypatch):
    readme, _ = render(board, plots=False, references=references)
    before = readme.read_bytes()
    real = os.replace

    def die_on_readme(src, dst):  # the process dies between writing README.md's bytes and the rename
        if str(dst).endswith("README.md"):
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(os, "replace", die_on_readme)
    monkeypatch.setattr(Path, "write_text", lambda *a, **k: pytest.fail("a page written in place"))
    with pytest.raises(KeyboardInterrupt):
        render(board, plots=False, references=references)
    assert readme.read_bytes() == before  # whole: the old page, not a torn new one
    assert not [p for p in board.iterdir() if p.name.startswith(".")]
