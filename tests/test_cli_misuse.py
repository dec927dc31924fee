"""CLI misuses: each is refused with one line on stderr naming the problem, exit status 2, no traceback.

Built like the hostile leaderboard set: a table of command lines (run in-process through
``dhc_bench.cli.main``), each with what the one-line error must name. Every case fails before any
suite runs.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import pytest

import dhc_env  # noqa: F401  (registers the envs)
from dhc_bench.cli import main

REPO = Path(__file__).resolve().parent.parent
ZOO = REPO / "agents" / "zoo"
SHIPPED = REPO / "leaderboard" / "entries"


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working folder with a board holding shipped paper entries, and agent folders with brackets in their names."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "board" / "entries").mkdir(parents=True)
    for p in sorted(SHIPPED.glob("*.json")):
        if json.loads(p.read_text())["suite"]["name"] == "paper":
            shutil.copy(p, tmp_path / "board" / "entries" / p.name)
    for i in (0, 1):
        shutil.copytree(ZOO / f"ppo_pid_s{i}", tmp_path / f"run[{i}]")
    shutil.copytree(ZOO / "ppo_pid_s0", tmp_path / "copy_s0")
    shutil.copytree(ZOO / "ppo_pid_s0", tmp_path / "copy_s1")
    meta = json.loads((tmp_path / "copy_s1" / "agent.json").read_text())
    meta["training"]["seed"] = 1
    (tmp_path / "copy_s1" / "agent.json").write_text(json.dumps(meta))
    shutil.copytree(ZOO / "ppo_pid_s0", tmp_path / "with_class")
    meta = json.loads((tmp_path / "with_class" / "agent.json").read_text())
    meta["class"] = "os.system"
    (tmp_path / "with_class" / "agent.json").write_text(json.dumps(meta))
    e = json.loads(next(SHIPPED.glob("pid-a-*.json")).read_text())
    e["agents"] = ["/home/someone/agent"]
    (tmp_path / "absolute.json").write_text(json.dumps(e))
    return tmp_path


#: (case, arguments, what the one-line error must contain)
CASES: list[tuple[str, list[str], str]] = [
    ("empty_name", ["evaluate", "pid", "--name", ""], "--name: must not be empty"),
    ("blank_name", ["evaluate", "pid", "--name", "   "], "--name: must not be empty"),
    ("name_with_a_line_break", ["evaluate", "pid", "--name", "a\nb"], "must be printable"),
    ("name_with_escape_codes", ["evaluate", "pid", "--name", "\x1b[31mred"], "must be printable"),
    ("name_too_long", ["evaluate", "pid", "--name", "x" * 121], "at most 120 characters"),
    (
        "name_taken_by_other_agents",
        ["evaluate", "pid:A", "--name", "PPO residual on PID-B", "--submit", "--root", "board", "--suite", "paper"],
        "is taken by",
    ),
    (
        "default_name_taken",
        ["evaluate", str(ZOO / "ppo_none_s0"), "--submit", "--root", "board", "--suite", "paper"],
        "name 'PPO (plain RL)' is taken",
    ),
    # literal folders with brackets are taken as folders (the run reaches the name check)
    (
        "seeds_of_literal_brackets",
        [
            "evaluate",
            "--seeds-of",
            "run[0]",
            "run[1]",
            "--name",
            "PID-A",
            "--submit",
            "--root",
            "board",
            "--suite",
            "paper",
        ],
        "name 'PID-A' is taken",
    ),
    ("seeds_of_copied_weights", ["evaluate", "--seeds-of", "copy_s0", "copy_s1"], "same weights"),
    ("seeds_of_no_match", ["evaluate", "--seeds-of", "nothing*here"], "matches no folder"),
    ("agent_json_names_a_class", ["evaluate", "with_class"], "field 'class' is not allowed"),
    ("workers_zero", ["evaluate", "pid", "--workers", "0"], "must be an integer in [1, 64]"),
    ("verify_absolute_agent_path", ["leaderboard", "verify", "absolute.json", "--no-rerun"], "absolute local path"),
    ("verify_missing_file", ["leaderboard", "verify", "nope.json"], "no such entry file"),
]


def run(argv: list[str]) -> int:
    """``main(argv)``'s exit status, whether it returns or argparse exits."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.mark.parametrize(("case", "argv", "needle"), CASES, ids=[c[0] for c in CASES])
def test_cli_misuse_is_one_line(work, capsys, case, argv, needle) -> None:
    code = run(argv)
    assert code == 2, f"{case}: exit {code}"
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert needle in err, err


def test_workers_zero_is_refused_alike_by_verify(work, capsys) -> None:
    assert run(["leaderboard", "verify", "absolute.json", "--workers", "0"]) == 2
    assert "must be an integer in [1, 64]" in capsys.readouterr().err


def test_verify_reports_a_forged_score_by_name(work, capsys) -> None:
    e = json.loads(next(SHIPPED.glob("pid-a-20261215T023929-*.json")).read_text())
    e["scores"]["overall"]["iqm"] = 150.0
    (work / "board" / "entries" / "forged.json").write_text(json.dumps(e))
    assert main(["leaderboard", "verify", "board/entries/forged.json", "--no-rerun"]) == 1
    out = capsys.readouterr().out
    assert "PROBLEM scores.overall.iqm is 150.0 but the board computes" in out and "NOT reproduced" in out


def test_an_unstable_cylinder_names_the_parameter_given() -> None:
    with pytest.raises(ValueError, match=r"beta=77000000\.0") as info:
        gym.make("DHC-Tracking-v0", cylinder={"beta": 7.7e7})
    assert "unstable" in str(info.value) and "\n" not in str(info.value)
