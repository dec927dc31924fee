"""Forged leaderboard entries against ``verify``: every stored field that disagrees is reported by name.

Built like the hostile leaderboard set (``tests/test_leaderboard_hostile.py``): a table of ways to
forge a shipped entry, each with the field ``verify`` must name. The checks run without the re-run
of the suite (``rerun=False``: fields, hashes, seeds and stored scores); the re-run itself is
covered by ``tests/test_leaderboard_hostile.py``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from dhc_bench.agents.registry import files_hash
from dhc_bench.board.entries import EntryError, load_entries
from dhc_bench.board.submission import check_one_spec
from dhc_bench.board.verify import verify_entry
from dhc_bench.eval.scores import rank_status

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
ZOO = REPO / "agents" / "zoo"


def shipped(name: str, suite: str = "paper") -> dict:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(f"no shipped entry named {name!r} on suite {suite!r}")


def _set(path: str, value) -> Callable[[dict], None]:
    def apply(e: dict) -> None:
        *head, last = path.split(".")
        d = e
        for k in head:
            d = d[k]
        d[last] = value

    return apply


def _drop(key: str) -> Callable[[dict], None]:
    return lambda e: e.pop(key)


#: (case, shipped entry, forge it, what verify must name)
CASES: list[tuple[str, str, Callable[[dict], None], str]] = [
    ("stored_score_150", "PID-A", _set("scores.overall.iqm", 150.0), "scores.overall.iqm is 150.0"),
    ("stored_ci_forged", "PID-A", _set("scores.overall.ci", [90.0, 99.0]), "scores.overall.ci[0]"),
    ("stored_task_score", "PID-A", _set("scores.per_task.step.iqm", -5.0), "scores.per_task.step.iqm"),
    ("oracle_ranked_dropped", "oracle (privileged, not ranked)", _drop("ranked"), "ranked is absent"),
    ("oracle_ranked_true", "oracle (privileged, not ranked)", _set("ranked", True), "ranked is True"),
    ("pid_marked_reference", "PID-A", _set("ranked", False), "ranked is False"),
    ("kind_forged", "PID-A", _set("kind", "rl"), "kind is 'rl'"),
    ("base_forged", "PPO residual on PID-B", _set("base", "adaptive LuGre"), "base is 'adaptive LuGre'"),
    ("observes_forged", "PID-A", _set("observes", ["error"]), "observes is"),
    ("knows_forged", "oracle (privileged, not ranked)", _set("knows", "nothing"), "knows is 'nothing'"),
    (
        "model_hash_forged",
        "PPO residual on PID-B",
        lambda e: e["provenance"].update(model_hashes=["a" * 64] * 3),
        "provenance.model_hashes",
    ),
    (
        "weight_hashes_forged",
        "PPO residual on PID-B",
        lambda e: e["provenance"].update(weight_hashes=[f"{i:064x}" for i in range(3)]),
        "provenance.weight_hashes[0]",
    ),
    (
        "training_seeds_forged",
        "PPO residual on PID-B",
        lambda e: e["training"].update(seeds=[7, 8, 9]),
        "training.seeds is [7, 8, 9]",
    ),
    (
        "suite_hash_forged",
        "PID-A",
        lambda e: (e["suite"].update(hash="0" * 16), e["provenance"].update(suite_hash="0" * 16)),
        "changed since the entry",
    ),
    ("cells_dropped", "PID-A", lambda e: e.update(results=e["results"][:5]), "missing cell(s)"),
]


@pytest.fixture
def board(tmp_path: Path) -> Path:
    (tmp_path / "entries").mkdir()
    return tmp_path


def put(board: Path, entry: dict, name: str = "forged.json") -> Path:
    p = board / "entries" / name
    p.write_text(json.dumps(entry))
    return p


@pytest.mark.parametrize(("case", "source", "forge", "needle"), CASES, ids=[c[0] for c in CASES])
def test_forged_field_is_named_by_verify(board, case, source, forge, needle) -> None:
    e = shipped(source)
    forge(e)
    rep = verify_entry(put(board, e), progress=False, workers=1, rerun=False)
    assert not rep.ok, f"{case}: passes verify"
    assert any(needle in p for p in rep.problems), rep.problems
    assert all("\n" not in p and "Traceback" not in p for p in rep.problems)


@pytest.mark.parametrize("source", ["PID-A", "oracle (privileged, not ranked)", "PPO residual on PID-B"])
def test_unforged_shipped_entries_pass_the_field_checks(board, source) -> None:
    rep = verify_entry(put(board, shipped(source)), progress=False, workers=1, rerun=False)
    assert rep.ok, rep.problems


def test_dropping_the_oracles_flag_never_makes_it_ranked(board) -> None:
    e = shipped("oracle (privileged, not ranked)")
    e.pop("ranked")
    put(board, e)
    (loaded,), errors = load_entries(board)
    assert not errors and rank_status(loaded.entry) == (False, "reference")
    e = shipped("PID-A")
    e["ranked"] = False  # the file's flag decides nothing: PID-A's card is not a reference
    assert rank_status(e) == (True, "")


def test_an_absolute_agent_path_is_refused_in_one_line(board) -> None:
    e = shipped("PPO residual on PID-B")
    e["agents"] = [str(ZOO / "ppo_pid_s0"), *e["agents"][1:]]
    with pytest.raises(EntryError, match="absolute local path") as info:
        verify_entry(put(board, e), progress=False, workers=1, rerun=False)
    assert "\n" not in str(info.value)


def test_one_agent_copied_to_ten_seeds_is_one_seed(board, tmp_path) -> None:
    copies = []
    for i in range(10):
        dst = board / "agents" / f"s{i}"
        shutil.copytree(ZOO / "ppo_pid_s0", dst)
        meta = json.loads((dst / "agent.json").read_text())
        meta["training"]["seed"] = i
        (dst / "agent.json").write_text(json.dumps(meta))
        copies.append(dst)
    with pytest.raises(ValueError, match="same weights") as info:
        check_one_spec(copies)
    assert "\n" not in str(info.value)
    # a hand-made entry over the copies (what submission used to accept) fails verify, naming the seeds
    e = shipped("PPO residual on PID-B")
    rows = [r for r in e["results"] if r["agent_index"] == 0]
    e["results"] = [{**r, "agent_index": i} for i in range(10) for r in rows]
    e["agents"] = [f"agents/s{i}" for i in range(10)]
    e["training"] = {**e["training"], "seeds": list(range(10))}
    e["provenance"] = {**e["provenance"], "model_hashes": [files_hash(c) for c in copies]}
    e.pop("scores")
    rep = verify_entry(put(board, e), progress=False, workers=1, rerun=False)
    assert not rep.ok
    assert any("10 agents but only 1 distinct weights" in p for p in rep.problems), rep.problems
    assert any("same weights" in p for p in rep.problems), rep.problems
