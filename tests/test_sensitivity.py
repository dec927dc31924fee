"""Scale variants: the headline's log-ratio reproduced, the linear ratio's end points, flips found."""

from __future__ import annotations

import math

import pytest

from dhc_bench.eval import scores as S
from dhc_bench.eval.sensitivity import (
    VARIANTS,
    ScaleVariant,
    flips,
    variant_cell_scores,
    variant_component_score,
    variant_scores,
)

LOG, LINEAR, HALF, DOUBLE = VARIANTS
F = 1e-7


def _row(task, scenario, seed, metrics, terminated=False, run=0):
    return {
        "env_id": f"DHC-{task.title()}-v1", "task": task, "scenario": scenario, "seed": seed,
        "metrics": metrics, "terminated": terminated, "agent_index": run,
    }  # fmt: skip


def _cells(factor):
    """Rows of every task on 3 seeds, each cost ``factor`` x the base's."""
    base, rows = [], []
    for task, costs in S.COST_COMPONENTS.items():
        if task == "tracking":
            continue
        for seed in range(3):
            m0 = {c.key: 40 * c.floor * (1 + seed) for c in costs}
            base.append(_row(task, "none", seed, m0))
            rows.append(_row(task, "none", seed, {k: v * factor for k, v in m0.items()}))
    return rows, base


@pytest.mark.parametrize("factor", [0.01, 0.3, 1.0, 2.0, 30.0])
def test_the_log_variant_is_the_headline(factor):
    rows, base = _cells(factor)
    assert variant_cell_scores(rows, base, LOG) == S.score_cells(rows, base)


def test_linear_ratio_end_points_and_order():
    j0 = 40 * F
    assert variant_component_score(j0, j0, F, LINEAR) == 0.0
    assert variant_component_score(F / 2, j0, F, LINEAR) == 100.0
    assert variant_component_score(S.WORSE_RANGE * j0, j0, F, LINEAR) == pytest.approx(-100.0)
    assert variant_component_score(math.inf, j0, F, LINEAR) == S.WORST_SCORE
    js = [F, 5 * F, 20 * F, j0, 2 * j0, 10 * j0]
    ss = [variant_component_score(j, j0, F, LINEAR) for j in js]
    assert ss == sorted(ss, reverse=True) and len(set(ss)) == len(ss)
    # halfway in cost is halfway in score on the linear side, not on the log side
    mid = (j0 + F) / 2
    assert variant_component_score(mid, j0, F, LINEAR) == pytest.approx(50.0)
    assert variant_component_score(mid, j0, F, LOG) < 25.0


def test_floor_factors_move_the_floor():
    j0 = 40 * F
    assert variant_component_score(1.5 * F, j0, F, DOUBLE) == variant_component_score(2 * F, j0, F, DOUBLE) == 100.0
    assert variant_component_score(0.6 * F, j0, F, HALF) < 100.0
    with pytest.raises(ValueError, match="floor_factor"):
        ScaleVariant("bad", floor_factor=0.0)
    with pytest.raises(ValueError, match="form"):
        ScaleVariant("bad", form="sqrt")


def test_a_pair_that_the_log_and_the_linear_ratio_order_differently_is_a_flip():
    # A: 10x better on some cells, 30x worse on the others; B: 1.2x better everywhere. The log-ratio
    # weighs the 30x loss more than the linear ratio does, so the two scales order them differently
    rows_a, base = _cells(1.0)
    for i, r in enumerate(rows_a):
        r["metrics"] = {k: v * (0.1 if i % 2 else 30.0) for k, v in r["metrics"].items()}
    rows_b, _ = _cells(1 / 1.2)
    table = {"A": variant_scores(rows_a, base, n_resamples=50), "B": variant_scores(rows_b, base, n_resamples=50)}
    head = LOG.name
    got = flips(table)
    order_log = table["A"][head]["iqm"] > table["B"][head]["iqm"]
    order_lin = table["A"][LINEAR.name]["iqm"] > table["B"][LINEAR.name]["iqm"]
    assert order_log != order_lin  # the constructed case does flip
    assert any(f["variant"] == LINEAR.name and {f["a"], f["b"]} == {"A", "B"} for f in got)
    assert all(f["variant"] != head for f in got)
