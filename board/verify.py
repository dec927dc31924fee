"""Verifying a submitted leaderboard entry: its coverage of the suite, its flags, and a re-run of every cell.

:func:`verify_entry` trusts nothing in the entry but its agent specs. It checks that

1. the file is a safe, valid entry (:func:`~dhc_bench.board.entries.read_entry_file`);
2. its suite exists and has the same hash today;
3. its results cover every cell of the suite exactly once per agent (no missing, duplicate or
   foreign cell: an entry cannot keep only its best cells);
4. its agent card (name of the kind, base, observations) is what its specs give, the specs are
   one agent or training seeds of one spec, and the model files hash as submitted;
5. a re-run of every cell of the suite for every agent reproduces every stored metric, the
   termination flag and the total reward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.board.entries import SCORED_METRICS, coverage_problems, read_entry_file
from dhc_bench.eval.suite import get_suite, run_suite

__all__ = ["VerifyReport", "verify_entry"]


@dataclass
class VerifyReport:
    """Outcome of :func:`verify_entry`.

    Attributes
    ----------
    ok : bool
        Every check passed and every metric reproduced.
    checked : int
        Number of values compared after the re-run.
    problems : list of str
        One line per problem.
    """

    ok: bool
    checked: int
    problems: list[str] = field(default_factory=list)


def _close(old: Any, new: Any, rtol: float, atol: float) -> bool:
    if old is None or new is None:
        return old is None and new is None
    return math.isclose(float(old), float(new), rel_tol=rtol, abs_tol=atol)


def _card_problems(entry: dict[str, Any]) -> list[str]:
    """The entry's kind, base, observations and model hashes against what its agent specs give."""
    from dhc_bench.agents.registry import agent_card
    from dhc_bench.board.submission import check_one_spec

    problems: list[str] = []
    specs = entry["agents"]
    try:
        cards = [agent_card(sp) for sp in specs]
    except ValueError as exc:
        return [f"agent spec cannot be built here: {exc}"]
    if len(specs) > 1:
        try:
            check_one_spec(specs)
        except ValueError as exc:
            problems.append(str(exc))
    card = cards[0]
    for k in ("kind", "base", "observes"):
        if entry.get(k) != card[k]:
            problems.append(f"{k} is {entry.get(k)!r} but the agent {specs[0]} gives {card[k]!r}")
    for i, c in enumerate(cards[1:], 1):
        if c["kind"] != card["kind"] or c["base"] != card["base"]:
            problems.append(f"agent {i} ({specs[i]}) is a {c['kind']} on {c['base']}, not a {card['kind']}")
    hashes = entry["provenance"].get("model_hashes") or [None] * len(specs)
    for spec, c, h in zip(specs, cards, hashes, strict=False):
        if c["model_hash"] != h:
            problems.append(f"model files of {spec} differ from the submitted ones (hash {h} != {c['model_hash']})")
    return problems


def verify_entry(
    path: str | Path, rtol: float = 1e-9, atol: float = 1e-15, workers: int | None = None, progress: bool = True
) -> VerifyReport:
    """Check an entry's coverage, suite, flags and agent card, then re-run every cell and compare.

    Parameters
    ----------
    path : str or Path
        The entry's JSON file.
    rtol : float
        Relative tolerance on each metric [-].
    atol : float
        Absolute tolerance on each metric [SI].
    workers : int, optional
        Worker processes.
    progress : bool
        Progress bars.

    Returns
    -------
    VerifyReport
        Whether every check passed, how many values were compared, and the problems.

    Raises
    ------
    EntryError
        For a file that is not a valid entry (nothing is run).
    """
    path = Path(path)
    entry = read_entry_file(path)
    problems: list[str] = []
    try:
        suite = get_suite(entry["suite"]["name"])
    except ValueError as exc:
        return VerifyReport(False, 0, [f"suite: {exc}"])
    if suite.hash != entry["suite"]["hash"]:
        problems.append(f"suite {suite.name!r} changed since the entry (hash {entry['suite']['hash']} != {suite.hash})")
    if entry["suite"]["version"] != suite.version:
        problems.append(f"suite version is {entry['suite']['version']}, the suite's is {suite.version}")
    problems += coverage_problems(entry, suite)
    problems += _card_problems(entry)
    if any(p.startswith("agent spec cannot be built") for p in problems):
        return VerifyReport(False, 0, problems)
    checked = 0
    for i, spec in enumerate(entry["agents"]):
        stored = {(r["env_id"], r["scenario"], r["seed"]): r for r in entry["results"] if r.get("agent_index", 0) == i}
        for f in run_suite(spec, suite, workers=workers, progress=progress):
            new = f.to_dict()
            key = (new["env_id"], new["scenario"], new["seed"])
            old = stored.get(key)
            if old is None:
                continue  # reported as a missing cell
            where = f"{spec} {key[0]} {key[1]} seed {key[2]}"
            checked += 1
            if old["terminated"] != new["terminated"]:
                problems.append(f"{where}: terminated {old['terminated']!r} -> {new['terminated']!r}")
            if "total_reward" in old:
                checked += 1
                if not _close(old["total_reward"], new["total_reward"], rtol, atol):
                    problems.append(f"{where}: total_reward {old['total_reward']!r} -> {new['total_reward']!r}")
            keys = set(old["metrics"]) | (set(SCORED_METRICS) & set(new["metrics"]))
            for k in sorted(keys):
                checked += 1
                if k not in old["metrics"]:
                    problems.append(f"{where}: metric {k} missing from the entry")
                    continue
                ov, nv = old["metrics"][k], new["metrics"].get(k)
                if not _close(ov, nv, rtol, atol):
                    problems.append(f"{where}: {k} {ov!r} -> {nv!r}")
    return VerifyReport(not problems, checked, problems)
