"""The leaderboard under variants of the scale: ``dhc-bench leaderboard sensitivity`` and the board's marks.

Every current entry of a suite is rescored from its stored per-cell metrics under each variant of
:data:`dhc_bench.eval.sensitivity.VARIANTS` (against the board's own reference rows), and every pair
of entries whose order differs from the headline's is listed, marked where their headline
intervals are disjoint (such a flip would make the ranking the scale's, not the data's).

The command (:func:`sensitivity_report`) and the rendered board (:func:`board_sensitivity`, whose
result :func:`dhc_bench.board.render.render_html` and ``render_markdown`` show as marks next to the
ranked entries, :func:`~dhc_bench.board.render.flip_marks`, and a list of the flipping pairs under
each suite's table, :func:`~dhc_bench.board.render.flip_sentence`) compute it with one function,
:func:`suite_sensitivity`; neither runs an episode.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import flip_sentence, md_escape
from dhc_bench.eval.scores import BASE_SPEC, is_ranked
from dhc_bench.eval.sensitivity import VARIANTS, flips, variant_scores

__all__ = [
    "board_sensitivity",
    "sensitivity_markdown",
    "sensitivity_report",
    "suite_sensitivity",
]


class _Entry(Protocol):
    """What :func:`suite_sensitivity` reads of an entry: a loaded or a scored one."""

    @property
    def entry(self) -> dict[str, Any]: ...

    @property
    def path(self) -> Path: ...


def suite_sensitivity(
    group: Sequence[_Entry],
    base_rows: Sequence[Mapping[str, Any]],
    n_resamples: int = 2000,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The entries of one suite under every scale variant, and the pairs of ranked entries that flip.

    Parameters
    ----------
    group : sequence of LoadedEntry or ScoredEntry
        The current entries of one suite, in file order (a repeated name gets its file name added,
        the first one keeping its name).
    base_rows : sequence of mapping
        The base's rows on the suite (the board's reference rows, ``trusted_references(suite)[BASE_SPEC]``).
    n_resamples : int
        Bootstrap resamples of each interval.
    log : callable, optional
        Receives one progress line per entry (default: none).

    Returns
    -------
    dict
        ``{"entries": {name: {"ranked": bool, "file": entry file name, "scores": {variant: {"iqm",
        "ci"}}}}, "flips": [...]}`` (:func:`dhc_bench.eval.sensitivity.flips`, over the ranked entries).
    """
    table: dict[str, dict[str, Any]] = {}
    for i, le in enumerate(group, 1):
        if log is not None:
            log(f"sensitivity: {le.entry['suite']['name']}: entry {i}/{len(group)} ({le.entry['name']})")
        name = le.entry["name"] if le.entry["name"] not in table else f"{le.entry['name']} ({le.path.name})"
        table[name] = {
            "ranked": is_ranked(le.entry),
            "file": le.path.name,
            "scores": variant_scores(le.entry["results"], base_rows, n_resamples=n_resamples),
        }
    ranked = {n: t["scores"] for n, t in table.items() if t["ranked"]}
    return {"entries": table, "flips": flips(ranked)}


def sensitivity_report(
    root: str | Path = "leaderboard", suites: Sequence[str] | None = None, n_resamples: int = 2000
) -> dict[str, dict[str, Any]]:
    """Every current entry of each suite under every scale variant, and the pairs that flip.

    Parameters
    ----------
    root : str or Path
        The leaderboard folder.
    suites : sequence of str, optional
        The suites (default every suite with a current entry).
    n_resamples : int
        Bootstrap resamples of each interval.

    Returns
    -------
    dict
        ``{suite: suite_sensitivity(...)}`` (:func:`suite_sensitivity`).
    """
    from dhc_bench.board.submission import trusted_references

    entries, _ = load_entries(root)
    current = [le for le in entries if not le.stale]
    names = sorted({le.entry["suite"]["name"] for le in current}) if suites is None else list(suites)
    out: dict[str, dict[str, Any]] = {}
    for suite in names:
        group = [le for le in current if le.entry["suite"]["name"] == suite]
        if not group:
            continue
        base = trusted_references(suite)[BASE_SPEC]
        out[suite] = suite_sensitivity(
            group, base, n_resamples, log=lambda msg: print(msg, file=sys.stderr, flush=True)
        )
    return out


def board_sensitivity(
    scored: Iterable[Any],
    references: Callable[[str], Mapping[str, Sequence[Mapping[str, Any]]]] | None = None,
    n_resamples: int = 2000,
    log: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """The board's scale sensitivity: :func:`suite_sensitivity` of every suite's scored entries.

    The same computation as ``dhc-bench leaderboard sensitivity`` (:func:`sensitivity_report`) on
    the entries the board could score, from their stored per-cell metrics (no episode).

    Parameters
    ----------
    scored : iterable of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the board.
    references : callable, optional
        ``references(suite_name) -> {BASE_SPEC: rows}`` (default the trusted ones, cached).
    n_resamples : int
        Bootstrap resamples of each interval.
    log : callable, optional
        Receives one progress line per suite (default: none).

    Returns
    -------
    dict
        ``{suite: suite_sensitivity(...)}``, the entries of each suite in file order (as the
        command reads them).
    """
    from dhc_bench.board.submission import trusted_references

    get_refs = references or trusted_references
    by_suite: dict[str, list[Any]] = {}
    for s in scored:
        by_suite.setdefault(s.entry["suite"]["name"], []).append(s)
    out: dict[str, dict[str, Any]] = {}
    for suite, group in by_suite.items():
        group = sorted(group, key=lambda s: s.path.name)
        if log is not None:
            log(f"leaderboard: scale sensitivity of {suite}: {len(group)} entries under {len(VARIANTS) - 1} variants")
        out[suite] = suite_sensitivity(group, get_refs(suite)[BASE_SPEC], n_resamples)
    return out


def sensitivity_markdown(report: dict[str, dict[str, Any]]) -> str:
    """The report as Markdown: per suite, a table of scores under each variant, then the flips.

    Parameters
    ----------
    report : dict
        :func:`sensitivity_report`'s result.

    Returns
    -------
    str
        Markdown text.
    """
    lines: list[str] = []
    heads = [v.name for v in VARIANTS]
    for suite, rep in report.items():
        lines += [f"### `{suite}`", "", "| entry | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
        order = sorted(rep["entries"], key=lambda n: -rep["entries"][n]["scores"][heads[0]]["iqm"])
        for n in order:
            t = rep["entries"][n]
            cells = [
                f"{t['scores'][h]['iqm']:.1f} [{t['scores'][h]['ci'][0]:.1f}, {t['scores'][h]['ci'][1]:.1f}]"
                for h in heads
            ]
            label = md_escape(n) + ("" if t["ranked"] or "not ranked" in n else " (not ranked)")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
        if rep["flips"]:
            for f in rep["flips"]:
                lines.append("- " + flip_sentence(f, md_escape, lambda s: f"**{s}**"))
        else:
            lines.append("- no pair of ranked entries changes order under any variant")
        lines.append("")
    return "\n".join(lines)
