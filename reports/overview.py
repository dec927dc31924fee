"""The README's leaderboard table: one row per entry, one column per suite, the board's own scores.

``dhc-bench leaderboard overview [--root leaderboard]`` scores every current entry of a
leaderboard folder as the board does (:func:`dhc_bench.board.render.score_entries`: recomputed from
the per-cell metrics against the trusted reference rows) and prints a Markdown table: the entries of
one name and agents on every suite in one row, the suites in board order
(:data:`~dhc_bench.board.render.SUITE_ORDER`, the headline first), each cell the overall IQM with its
95 % interval, "–" where the entry has no score on that suite. Rows: ranked entries first, then
provisional, then reference rows; within each, by the headline score, then by the next suite's.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import STATUSES, ScoredEntry, md_escape, score_entries, suite_order, zero_spec
from dhc_bench.board.submission import resolve_spec
from dhc_bench.eval.scores import training_seed_count

__all__ = ["overview_markdown", "overview_report", "overview_rows"]


def _fmt(s: ScoredEntry) -> str:
    lo, hi = s.scores["overall"]["ci"]
    return " ".join((f"{s.iqm:.1f}", f"[{lo:.1f}, {hi:.1f}]")).replace("-", "\u2212")


def _agents(s: ScoredEntry) -> tuple[str, ...]:
    """The entry's agents as the repository names them: a built-in spec, or its folder relative to the board's parent.

    Entries store a folder relative to their board (``../agents/zoo/x``) or, written earlier,
    relative to the repository (``agents/zoo/x``); both name the same agent here.
    """
    board = s.path.parent.parent
    out = []
    for spec in (str(a) for a in s.entry["agents"]):
        folder = Path(resolve_spec(spec, board))
        out.append(
            Path(os.path.relpath(folder.resolve(), board.parent.resolve())).as_posix() if folder.is_dir() else spec
        )
    return tuple(out)


def _who(s: ScoredEntry, agents: tuple[str, ...]) -> str:
    if len(agents) == 1:
        return f"`{agents[0]}`"
    return f"`{agents[0]}` … ({training_seed_count(s.entry)} seeds)"


def overview_rows(scored: Sequence[ScoredEntry]) -> tuple[list[str], list[dict[str, Any]]]:
    """The table's suites and rows.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.

    Returns
    -------
    tuple of (list of str, list of dict)
        The suites in board order, and one row per (entry name, agents): ``name``, ``agents`` (as
        printed; a folder relative to the repository), ``status`` (the last of its entries' statuses
        in the order ranked, provisional, reference), ``cells`` (``{suite: "IQM [lo, hi]"}``) and
        ``scores`` (``{suite: IQM}``). Where two entries of one row share a suite, the later file wins.
    """
    suites = suite_order(s.entry["suite"]["name"] for s in scored)
    rows: dict[tuple[str, tuple[str, ...]], dict[str, Any]] = {}
    for s in sorted(scored, key=lambda s: s.path.name):
        key = (str(s.entry["name"]), _agents(s))
        row = rows.setdefault(
            key, {"name": key[0], "agents": _who(s, key[1]), "status": s.status, "cells": {}, "scores": {}}
        )
        if STATUSES.index(s.status) > STATUSES.index(str(row["status"])):
            row["status"] = s.status
        row["cells"][s.entry["suite"]["name"]] = _fmt(s)
        row["scores"][s.entry["suite"]["name"]] = s.iqm

    def order(row: dict[str, Any]) -> tuple[float, ...]:
        got = row["scores"]
        return (STATUSES.index(str(row["status"])), *(-got.get(n, -math.inf) for n in suites))

    return suites, sorted(rows.values(), key=order)


def overview_markdown(scored: Sequence[ScoredEntry]) -> str:
    """The table as Markdown (:func:`overview_rows`), with a line naming each suite's zero.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.

    Returns
    -------
    str
        A Markdown table; a row's name carries "(provisional)" or "(not ranked)" when it is one.
    """
    suites, rows = overview_rows(scored)
    zeros = ", ".join(f"`{n}` {zero_spec(n)}" for n in suites)
    out = [
        f"IQM [95 % interval], as the board scores it; each suite's zero: {zeros}.",
        "",
        "| entry | agents | " + " | ".join(f"`{md_escape(n)}`" for n in suites) + " |",
        "|---|---|" + "---|" * len(suites),
    ]
    for r in rows:
        name = md_escape(r["name"])
        if r["status"] == "provisional":
            name += " (provisional)"
        elif r["status"] == "reference" and "not ranked" not in name:
            name += " (not ranked)"
        cells = [str(r["cells"].get(n, "–")) for n in suites]
        out.append(f"| {name} | {r['agents']} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def overview_report(root: str | Path) -> str:
    """Every current entry of ``root`` scored as the board does, as the table (``dhc-bench leaderboard overview``).

    Parameters
    ----------
    root : str or Path
        A leaderboard folder (with ``entries/``).

    Returns
    -------
    str
        The Markdown table; entries the board skips are named on stderr.

    Raises
    ------
    FileNotFoundError
        When ``root`` has no ``entries/`` folder, naming the field.
    """
    root = Path(root)
    if not (root / "entries").is_dir():
        raise FileNotFoundError(f"field 'root': {root} has no entries/ folder")
    entries, errors = load_entries(root)
    scored, more = score_entries([le for le in entries if not le.stale])
    for err in [*errors, *more]:
        print(f"overview: skipped {err}", file=sys.stderr)
    return overview_markdown(scored)
