r"""How much the ranking depends on the shape of the scale: the same entries under scale variants.

The headline scale (:func:`dhc_bench.eval.scores.component_score`) scores each cost by the log of
its ratio to the base's, between the base (0) and a stated floor (100), with a fixed range on the
worse side (100x worse is -100). Its choices are the log, the floors, and that range. This module
rescores the stored per-cell metrics of entries under variants of those choices and reports which
pairs of entries change order, so that a reader sees whether a ranking is the scale's or the
controllers'.

The variants (:data:`VARIANTS`):

* ``log``: the headline;
* ``linear``: the same end points with a linear cost ratio,

  .. math:: s = 100 \frac{b - \max(J, F)}{\max(J_0, H F) - F} \ (J \le b), \qquad
            s = -100 \frac{J - b}{(R - 1)\, b} \ (J > b), \qquad b = \max(J_0, F)

  (``R`` = :data:`~dhc_bench.eval.scores.WORSE_RANGE`: ``R`` times worse than the base is -100 on
  both scales), clipped to [-100, 100];
* ``floor x0.5`` and ``floor x2``: the log-ratio with every floor ``F`` halved or doubled.

Cell scores are the mean of their components, entries the IQM over runs x columns, as on the board
(:func:`dhc_bench.eval.stats.summarize`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dhc_bench.eval import stats
from dhc_bench.eval.scores import (
    COST_COMPONENTS,
    MIN_HEADROOM,
    PERFECT_SCORE,
    WORSE_RANGE,
    WORST_SCORE,
    component_score,
)

__all__ = [
    "VARIANTS",
    "ScaleVariant",
    "flips",
    "variant_cell_scores",
    "variant_component_score",
    "variant_scores",
]


@dataclass(frozen=True)
class ScaleVariant:
    """One variant of the scale.

    Attributes
    ----------
    name : str
        Label in tables.
    form : {"log", "linear"}
        The cost ratio's form.
    floor_factor : float
        Every floor is multiplied by this [-].
    """

    name: str
    form: str = "log"
    floor_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.form not in ("log", "linear"):
            raise ValueError(f"form must be 'log' or 'linear', got {self.form!r}")
        if not (math.isfinite(self.floor_factor) and self.floor_factor > 0):
            raise ValueError(f"floor_factor must be finite and > 0, got {self.floor_factor!r}")


#: The headline scale first, then the variants it is checked against.
VARIANTS: tuple[ScaleVariant, ...] = (
    ScaleVariant("log-ratio (headline)"),
    ScaleVariant("linear ratio", form="linear"),
    ScaleVariant("floor x0.5", floor_factor=0.5),
    ScaleVariant("floor x2", floor_factor=2.0),
)


def variant_component_score(
    j: float | None, j0: float, floor: float, variant: ScaleVariant, headroom: float = MIN_HEADROOM
) -> float:
    """Score of one cost under ``variant`` (the headline's :func:`component_score` for ``log``).

    Parameters
    ----------
    j : float or None
        The agent's cost (``None``, NaN or inf: the worst score).
    j0 : float
        The base's cost on the same cell (finite, >= 0).
    floor : float
        The headline floor ``F`` > 0 (multiplied by ``variant.floor_factor``).
    variant : ScaleVariant
        The variant.
    headroom : float
        ``H`` > 1.

    Returns
    -------
    float
        Score in [-100, 100] [-].
    """
    f = floor * variant.floor_factor
    if variant.form == "log":
        return component_score(j, j0, f, headroom)
    component_score(0.0, j0, f, headroom)  # the same checks of j0, floor and headroom
    if j is None or not math.isfinite(j):
        return WORST_SCORE
    if j < 0:
        raise ValueError(f"costs are >= 0, got {j!r}")
    b = max(j0, f)
    if j <= b:
        s = PERFECT_SCORE * (b - max(j, f)) / (max(j0, headroom * f) - f)
    else:
        s = WORST_SCORE * (j - b) / ((WORSE_RANGE - 1.0) * b)
    return float(min(PERFECT_SCORE, max(WORST_SCORE, s)))


def _key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    return (row["env_id"], row["scenario"], int(row["seed"]))


def variant_cell_scores(
    rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]], variant: ScaleVariant
) -> list[float]:
    """The score of every result row under ``variant``, against the base's row of the same cell.

    Parameters
    ----------
    rows : sequence of mapping
        Result rows (``env_id, task, scenario, seed, metrics, terminated``).
    base_rows : sequence of mapping
        The base's rows on the same suite.
    variant : ScaleVariant
        The variant.

    Returns
    -------
    list of float
        One score per row [-].

    Raises
    ------
    ValueError
        When a row's cell has no base row, or the base lacks a finite cost.
    """
    base = {_key(r): r for r in base_rows}
    out = []
    for r in rows:
        b = base.get(_key(r))
        if b is None:
            raise ValueError(f"cell {_key(r)} has no base result")
        comps = []
        for c in COST_COMPONENTS[r["task"]]:
            j0 = b["metrics"].get(c.key)
            if j0 is None or not math.isfinite(float(j0)):
                raise ValueError(f"the base has no finite {c.key!r} on cell {_key(r)}")
            j = r["metrics"].get(c.key)
            comps.append(
                WORST_SCORE
                if r.get("terminated")
                else variant_component_score(None if j is None else float(j), float(j0), c.floor, variant)
            )
        out.append(float(np.mean(comps)))
    return out


def variant_scores(
    rows: Sequence[Mapping[str, Any]],
    base_rows: Sequence[Mapping[str, Any]],
    variants: Sequence[ScaleVariant] = VARIANTS,
    n_resamples: int = 2000,
    seed: int = 0,
) -> dict[str, dict[str, Any]]:
    """An entry's overall score IQM and 95 % interval under each variant.

    Parameters
    ----------
    rows, base_rows : sequence of mapping
        The entry's result rows and the base's on the same suite.
    variants : sequence of ScaleVariant
        The variants (default :data:`VARIANTS`).
    n_resamples : int
        Bootstrap resamples of the interval.
    seed : int
        Bootstrap seed.

    Returns
    -------
    dict
        ``{variant name: {"iqm", "ci": [lo, hi]}}`` [-].
    """
    out = {}
    for v in variants:
        table = stats.ScoreTable.from_rows(rows, variant_cell_scores(rows, base_rows, v))
        lo, hi = stats.stratified_bootstrap_ci(table, stats.iqm, n_resamples=n_resamples, seed=seed)
        out[v.name] = {"iqm": stats.iqm(table.matrix()), "ci": [float(lo), float(hi)]}
    return out


def flips(scores: Mapping[str, Mapping[str, Mapping[str, Any]]], headline: str | None = None) -> list[dict[str, Any]]:
    """The pairs of entries whose order under some variant differs from their order under the headline.

    Parameters
    ----------
    scores : mapping
        ``{entry name: variant_scores(...)}``.
    headline : str, optional
        The headline variant's name (default the first of :data:`VARIANTS`).

    Returns
    -------
    list of dict
        One per flipped pair and variant: ``a`` (ahead on the headline), ``b``, ``variant``,
        ``disjoint`` (whether their headline intervals are disjoint: a flip of such a pair means
        the ranking is the scale's, not the data's), ``headline`` ([iqm of a, iqm of b]) and
        ``under`` ([iqm of a, iqm of b] under the variant).
    """
    head = headline or VARIANTS[0].name
    names = sorted(scores, key=lambda n: -scores[n][head]["iqm"])
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            sa, sb = scores[a], scores[b]
            if sa[head]["iqm"] == sb[head]["iqm"]:
                continue
            disjoint = sa[head]["ci"][0] > sb[head]["ci"][1]
            for v in sa:
                if v != head and v in sb and sa[v]["iqm"] < sb[v]["iqm"]:
                    out.append(
                        {
                            "a": a,
                            "b": b,
                            "variant": v,
                            "disjoint": bool(disjoint),
                            "headline": [sa[head]["iqm"], sb[head]["iqm"]],
                            "under": [sa[v]["iqm"], sb[v]["iqm"]],
                        }
                    )
    return out
