"""The headline comparison, learned against model-based: ``dhc-bench leaderboard comparison``.

For every base that has learned residual entries on a suite, the best of them (by the board's
IQM) is set against the best ranked model-based controller of the same suite:

- both scores with their 95 % stratified-bootstrap intervals, and whether the intervals are disjoint;
- the probability of improvement :math:`P(X > Y)` of the learned entry over the model-based one,
  with its 95 % interval (:func:`dhc_bench.eval.stats.probability_of_improvement_ci`, paired on
  the same cells; rliable's definition);
- the learned entry's training cost: the wall-clock hours of its training runs, summed over its
  seeds, from the ``run_info.json`` beside each seed's agent folder when it is there. Training runs
  are single-threaded (one torch thread, one env process), so this is an upper bound on their
  CPU-hours; it is "not recorded" for agents shipped without their run folders;
- the model-based entry's tuning cost, the number of closed-loop episodes its tuning record
  (``agents/tuned/``) ran, when it has one.

Every number is recomputed from the entries' stored per-cell metrics, as the board does.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dhc_bench.board.entries import LEARNED_KINDS, load_entries
from dhc_bench.board.render import HEADLINE_SUITE, ScoredEntry, md_escape, score_entries
from dhc_bench.eval import stats

__all__ = ["comparison_markdown", "comparison_report", "comparison_rows", "training_hours"]


def _table(s: ScoredEntry) -> stats.ScoreTable:
    """The entry's board-recomputed cell scores."""
    return stats.ScoreTable.from_rows(s.entry["results"], s.scores["rows"])


def training_hours(entry: Mapping[str, Any], repo_root: str | Path = ".") -> float | None:
    """Wall-clock hours of an entry's training runs, summed over its seeds, or ``None`` if unrecorded.

    Parameters
    ----------
    entry : mapping
        A leaderboard entry; its ``agents`` are agent folders (relative to ``repo_root``).
    repo_root : str or Path
        Where the entry's relative agent paths start.

    Returns
    -------
    float or None
        The sum of ``total_wall_time_s`` of the ``run_info.json`` found beside (or one level above)
        each agent folder, in hours; ``None`` when any seed has none.
    """
    total = 0.0
    for agent in entry.get("agents") or []:
        folder = Path(repo_root) / str(agent)
        for cand in (folder / "run_info.json", folder.parent / "run_info.json"):
            if cand.is_file():
                try:
                    total += float(json.loads(cand.read_text())["total_wall_time_s"])
                except (ValueError, KeyError, TypeError):
                    return None
                break
        else:
            return None
    return total / 3600.0


def _tuning_episodes(entry: Mapping[str, Any]) -> int | None:
    """Closed-loop episodes of the tuning record behind a model-based entry, if it has one."""
    card = entry.get("card") or {}
    tuning = card.get("tuning") if isinstance(card, Mapping) else None
    if isinstance(tuning, Mapping) and isinstance(tuning.get("episodes"), int):
        return int(tuning["episodes"])
    return None


def comparison_rows(
    scored: Sequence[ScoredEntry], suite: str, n_resamples: int = 2000, seed: int = 0
) -> list[dict[str, Any]]:
    """For every base of the suite's learned entries: its best learned entry against the best model-based one.

    Parameters
    ----------
    scored : sequence of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the entries.
    suite : str
        The suite.
    n_resamples, seed : int
        Bootstrap of the probability of improvement.

    Returns
    -------
    list of dict
        One row per base (by name): ``base``, ``learned`` and ``model_based`` (each ``name``,
        ``status``, ``iqm``, ``ci``), ``disjoint`` (the learned interval wholly above or below),
        ``p_improvement`` and ``p_ci`` (``P(learned > model-based)``, ``None`` when the two entries do
        not share their cells), ``training_hours`` and ``tuning_episodes``. Empty when the suite
        has no ranked model-based entry.
    """
    group = [s for s in scored if s.entry["suite"]["name"] == suite]
    model = [s for s in group if s.entry["kind"] not in LEARNED_KINDS and s.status == "ranked"]
    if not model:
        return []
    best_model = max(model, key=lambda s: s.iqm)
    learned: dict[str, ScoredEntry] = {}
    for s in group:
        base = s.entry.get("base")
        if s.entry["kind"] in LEARNED_KINDS and base and s.status != "reference":
            if base not in learned or s.iqm > learned[base].iqm:
                learned[base] = s
    rows = []
    for base in sorted(learned):
        s = learned[base]
        lo, hi = s.scores["overall"]["ci"]
        mlo, mhi = best_model.scores["overall"]["ci"]
        try:
            p, p_ci = stats.probability_of_improvement_ci(_table(s), _table(best_model), n_resamples, seed)
            p_value: float | None = float(p)
            p_interval: list[float] | None = [float(v) for v in p_ci]
        except ValueError:  # not the same cells
            p_value, p_interval = None, None
        rows.append(
            {
                "base": base,
                "learned": {"name": s.entry["name"], "status": s.status, "iqm": s.iqm, "ci": [lo, hi]},
                "model_based": {
                    "name": best_model.entry["name"],
                    "status": best_model.status,
                    "iqm": best_model.iqm,
                    "ci": [mlo, mhi],
                },
                "disjoint": bool(lo > mhi or hi < mlo),
                "p_improvement": p_value,
                "p_ci": p_interval,
                "training_hours": training_hours(s.entry),
                "tuning_episodes": _tuning_episodes(best_model.entry),
            }
        )
    return rows


def comparison_report(
    root: str | Path = "leaderboard", suites: Sequence[str] | None = None, n_resamples: int = 2000
) -> dict[str, list[dict[str, Any]]]:
    """:func:`comparison_rows` of every suite of a leaderboard folder.

    Parameters
    ----------
    root : str or Path
        The leaderboard folder.
    suites : sequence of str, optional
        The suites (default the headline suite alone,
        :data:`~dhc_bench.board.render.HEADLINE_SUITE`: ``standard-v2``).
    n_resamples : int
        Bootstrap resamples of each probability of improvement.

    Returns
    -------
    dict
        ``{suite: rows}``.
    """
    entries, _ = load_entries(root)
    current = [le for le in entries if not le.stale]
    names = [HEADLINE_SUITE] if suites is None else list(suites)
    scored, errors = score_entries([le for le in current if le.entry["suite"]["name"] in names])
    for err in errors:
        print(f"comparison: skipped {err}", file=sys.stderr)
    return {suite: comparison_rows(scored, suite, n_resamples) for suite in names}


def comparison_markdown(report: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    """The report as Markdown: one table per suite.

    Parameters
    ----------
    report : mapping
        :func:`comparison_report`'s result.

    Returns
    -------
    str
        Markdown text.
    """
    out: list[str] = []
    for suite, rows in report.items():
        out.append(f"### {md_escape(suite)}\n")
        if not rows:
            out.append("No learned residual entry, or no ranked model-based entry, on this suite.\n")
            continue
        out.append(
            "| base | best learned | score [95 % CI] | best model-based | score [95 % CI] | disjoint "
            "| P(learned > model-based) [95 % CI] | training (h, wall) |"
        )
        out.append("|---|---|---|---|---|---|---|---|")
        for r in rows:
            le, mb = r["learned"], r["model_based"]
            p = "not paired"
            if r["p_improvement"] is not None:
                p = f"{r['p_improvement']:.2f} [{r['p_ci'][0]:.2f}, {r['p_ci'][1]:.2f}]"
            hours = "not recorded" if r["training_hours"] is None else f"{r['training_hours']:.2f}"
            status = "" if le["status"] == "ranked" else f" ({le['status']})"
            out.append(
                f"| {md_escape(r['base'])} | {md_escape(le['name'])}{status} | {le['iqm']:+.1f} "
                f"[{le['ci'][0]:+.1f}, {le['ci'][1]:+.1f}] | {md_escape(mb['name'])} | {mb['iqm']:+.1f} "
                f"[{mb['ci'][0]:+.1f}, {mb['ci'][1]:+.1f}] | {'yes' if r['disjoint'] else 'no'} | {p} | {hours} |"
            )
        out.append("")
    return "\n".join(out)
