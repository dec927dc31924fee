"""Verifying a submitted leaderboard entry: its coverage of the suite, its flags, and a re-run of every cell.

:func:`verify_entry` trusts nothing in the entry but its agent specs. It checks that

1. the file is a safe, valid entry (:func:`~dhc_bench.board.entries.read_entry_file`);
2. its suite exists and has the same hash today;
3. its results cover every cell of the suite exactly once per agent (no missing, duplicate or
   foreign cell: an entry cannot keep only its best cells);
4. every stored field is what its agents give here, each reported by name: the card's kind,
   base, observations and knowledge; ``ranked`` (false exactly for a privileged or reference card,
   so that dropping the flag from the oracle's entry is caught); the model and weight hashes; the
   training seeds, counted by distinct weights (a copied folder is one seed, whatever its
   ``agent.json`` says); and the stored ``scores``, against those the board computes from the
   re-run's results (from the stored results with ``rerun=False``);
5. a re-run of every cell of the suite for every agent reproduces every stored metric, the
   termination flag and the total reward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.board.entries import SCORED_METRICS, coverage_problems, read_entry_file
from dhc_bench.board.submission import resolve_spec, trusted_references
from dhc_bench.eval.scores import card_reference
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


def _card_problems(entry: dict[str, Any], specs: list[str]) -> list[str]:
    """Every stored field that disagrees with what the entry's agents give here, each by name.

    ``kind``, ``base``, ``observes``, ``knows`` and ``ranked`` against the agent's registered card
    (:func:`~dhc_bench.agents.registry.agent_card`; ``ranked`` is ``false`` exactly for a privileged
    or reference card); ``provenance.model_hashes`` and ``provenance.weight_hashes`` against the
    files; ``training.seeds`` against the agents' ``agent.json``; and the training seeds, counted by
    distinct weights.
    """
    from dhc_bench.agents.registry import agent_card
    from dhc_bench.board.submission import check_one_spec, weights_hash

    problems: list[str] = []
    try:
        cards = [agent_card(sp) for sp in specs]
        weights = [weights_hash(sp) for sp in specs]
    except ValueError as exc:
        return [f"agent spec cannot be built here: {exc}"]
    if len(specs) > 1:
        try:
            check_one_spec(specs)
        except ValueError as exc:
            problems.append(str(exc))
    card = cards[0]
    for k in ("kind", "base", "observes", "knows"):
        if entry.get(k) != card[k]:
            problems.append(f"{k} is {entry.get(k)!r} but the agent {specs[0]} gives {card[k]!r}")
    why = card_reference(specs)
    want_ranked, got_ranked = why is None, entry.get("ranked", True)
    if got_ranked != want_ranked:
        stored = "absent (ranked)" if "ranked" not in entry else repr(got_ranked)
        because = f"its card is {why} (never ranked)" if why else "its card is neither privileged nor a reference"
        problems.append(f"ranked is {stored} but the agent {specs[0]} gives {want_ranked!r}: {because}")
    for i, c in enumerate(cards[1:], 1):
        if c["kind"] != card["kind"] or c["base"] != card["base"]:
            problems.append(f"agent {i} ({specs[i]}) is a {c['kind']} on {c['base']}, not a {card['kind']}")
    problems += _hash_problems(entry["provenance"], specs, cards, weights)
    seeds = (entry.get("training") or {}).get("seeds")
    if seeds is not None and len(cards) > 1:
        actual = [(c.get("training") or {}).get("seed") for c in cards]
        if list(seeds) != actual:
            problems.append(f"training.seeds is {list(seeds)} but the agents' agent.json give {actual}")
    return problems


def _hash_problems(
    prov: dict[str, Any], specs: list[str], cards: list[dict[str, Any]], weights: list[str | None]
) -> list[str]:
    """The stored model and weight hashes against the files, and the training seeds counted by weights."""
    problems: list[str] = []
    hashes = prov.get("model_hashes") or [None] * len(specs)
    for spec, c, h in zip(specs, cards, hashes, strict=False):
        if c["model_hash"] != h:
            problems.append(
                f"provenance.model_hashes: model files of {spec} differ from the submitted ones (hash {h} != "
                f"{c['model_hash']})"
            )
    stored_w = prov.get("weight_hashes")
    if stored_w is not None:
        for i, (spec, w, h) in enumerate(zip(specs, weights, stored_w, strict=False)):
            if w != h:
                problems.append(f"provenance.weight_hashes[{i}] is {h} but the weights of {spec} hash to {w}")
    distinct = {w for w in weights if w is not None}
    if len(distinct) < sum(w is not None for w in weights):
        problems.append(
            f"training seeds: {len(specs)} agents but only {len(distinct)} distinct weights "
            "(seeds are counted by their weights' hashes, not by agent.json)"
        )
    return problems


def _leaves(data: Any, name: str = "") -> dict[str, Any]:
    """Every number, string, boolean and null of nested data by dotted path (without recursion)."""
    out: dict[str, Any] = {}
    stack = [(data, name)]
    while stack:
        value, path = stack.pop()
        if isinstance(value, dict):
            stack += [(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(v, f"{path}[{i}]") for i, v in enumerate(value)]
            if not value:
                out[path] = []
        else:
            out[path] = value
    return out


def _same(a: Any, b: Any, rtol: float) -> bool:
    num = (int, float)
    if isinstance(a, num) and isinstance(b, num) and not isinstance(a, bool) and not isinstance(b, bool):
        return math.isclose(float(a), float(b), rel_tol=rtol, abs_tol=1e-12)
    return bool(a == b)


def _score_problems(entry: dict[str, Any], references: Any, rtol: float = 1e-6, shown: int = 12) -> list[str]:
    """Every stored score (``scores.*``) that disagrees with the scores recomputed from the stored results."""
    from dhc_bench.board.submission import score_results

    if "scores" not in entry:
        return []
    try:
        new = score_results(entry["results"], references)
    except ValueError as exc:
        return [f"scores cannot be recomputed: {exc}"]
    old_l, new_l = _leaves(entry["scores"], "scores"), _leaves(new, "scores")
    bad = []
    for k in sorted(set(old_l) | set(new_l)):
        if k not in old_l:
            continue  # a score the entry does not store: nothing disagrees
        if k not in new_l:
            bad.append(f"{k} is {old_l[k]!r} but the board computes no such score")
        elif not _same(old_l[k], new_l[k], rtol):
            bad.append(f"{k} is {old_l[k]!r} but the board computes {new_l[k]!r}")
    if len(bad) > shown:
        bad = [*bad[:shown], f"... and {len(bad) - shown} more stored scores that disagree"]
    return bad


def _row_problems(
    where: str, old: dict[str, Any], new: dict[str, Any], rtol: float, atol: float
) -> tuple[int, list[str]]:
    """A stored result row against its re-run: ``(values compared, problems)``, each problem prefixed ``where``."""
    problems: list[str] = []
    checked = 1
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
    return checked, problems


def verify_entry(
    path: str | Path,
    rtol: float = 1e-9,
    atol: float = 1e-15,
    workers: int | None = None,
    progress: bool = True,
    rerun: bool = True,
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
    rerun : bool
        Re-run every cell (default). ``False`` runs only the checks that need no episode: the
        file, suite, coverage, stored fields, hashes, seeds and stored scores (seconds, not minutes).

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
    board = path.resolve().parent.parent  # an entry lives in BOARD/entries/
    specs = [resolve_spec(sp, board) for sp in entry["agents"]]
    problems += _card_problems(entry, specs)
    if any(p.startswith("agent spec cannot be built") for p in problems):
        return VerifyReport(False, 0, problems)
    complete = not coverage_problems(entry, suite)
    checked = 0
    if not rerun:
        if complete:  # the scores the board computes from the stored results
            problems += _score_problems(entry, trusted_references(suite, workers=workers))
        return VerifyReport(not problems, checked, problems)
    rerun_rows: dict[tuple[int, str, str, int], dict[str, Any]] = {}
    for i, spec in enumerate(specs):
        stored = {(r["env_id"], r["scenario"], r["seed"]): r for r in entry["results"] if r.get("agent_index", 0) == i}
        for f in run_suite(spec, suite, workers=workers, progress=progress):
            new = f.to_dict()
            key = (new["env_id"], new["scenario"], new["seed"])
            old = stored.get(key)
            if old is None:
                continue  # reported as a missing cell
            row_key = (i, *key)
            rerun_rows[row_key] = {**new, "agent_index": i}
            n, found = _row_problems(f"{spec} {key[0]} {key[1]} seed {key[2]}", old, new, rtol, atol)
            checked += n
            problems += found
    if complete:  # the stored scores against those of the re-run (a forged metric is reported once, above)
        rows = [
            rerun_rows.get((r.get("agent_index", 0), r["env_id"], r["scenario"], r["seed"]), r)
            for r in entry["results"]
        ]
        problems += _score_problems({**entry, "results": rows}, trusted_references(suite, workers=workers))
    return VerifyReport(not problems, checked, problems)
