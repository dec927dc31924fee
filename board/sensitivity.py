"""The leaderboard under variants of the scale: ``dhc-bench leaderboard sensitivity``.

Every current entry of a suite is rescored from its stored per-cell metrics under each variant of
:data:`dhc_bench.eval.sensitivity.VARIANTS` (against the board's own reference rows), and every pair
of entries whose order differs from the headline's is listed, marked where their headline
intervals are disjoint (such a flip would make the ranking the scale's, not the data's).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import md_escape
from dhc_bench.eval.scores import BASE_SPEC, is_ranked
from dhc_bench.eval.sensitivity import VARIANTS, flips, variant_scores

__all__ = ["sensitivity_markdown", "sensitivity_report"]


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
        ``{suite: {"entries": {name: {"ranked": bool, "scores": {variant: {"iqm", "ci"}}}},
        "flips": [...]}}`` (:func:`dhc_bench.eval.sensitivity.flips`, over the ranked entries).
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
        table: dict[str, dict[str, Any]] = {}
        for i, le in enumerate(group, 1):
            print(f"sensitivity: {suite}: entry {i}/{len(group)} ({le.entry['name']})", file=sys.stderr, flush=True)
            name = le.entry["name"] if le.entry["name"] not in table else f"{le.entry['name']} ({le.path.name})"
            table[name] = {
                "ranked": is_ranked(le.entry),
                "scores": variant_scores(le.entry["results"], base, n_resamples=n_resamples),
            }
        ranked = {n: t["scores"] for n, t in table.items() if t["ranked"]}
        out[suite] = {"entries": table, "flips": flips(ranked)}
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
                mark = "**disjoint headline intervals**" if f["disjoint"] else "overlapping headline intervals"
                lines.append(
                    f"- {md_escape(f['a'])} ({f['headline'][0]:.1f}) is ahead of {md_escape(f['b'])} "
                    f"({f['headline'][1]:.1f}) on the headline, behind under {f['variant']} "
                    f"({f['under'][0]:.1f} vs {f['under'][1]:.1f}): {mark}"
                )
        else:
            lines.append("- no pair of ranked entries changes order under any variant")
        lines.append("")
    return "\n".join(lines)
