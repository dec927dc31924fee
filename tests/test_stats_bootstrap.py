"""The vectorized stratified bootstrap of ``eval/stats.py`` against the loop it replaced, bit for bit.

The reference below is the implementation of ``stratified_bootstrap_ci`` and ``summarize`` up to
dhc-bench 1.x (one ``Generator.integers`` call per resample and column), kept here and nowhere else.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sst

from dhc_bench.eval import stats as ST

ENTRIES = Path(__file__).resolve().parent.parent / "leaderboard" / "entries"


# ----- the old implementation (reference only) ---------------------------------------------------
def _old_resample(table: ST.ScoreTable, columns, rng: np.random.Generator) -> np.ndarray:
    n = table.n_runs
    out = np.empty((n, len(columns)))
    for j, c in enumerate(columns):
        a = table.cells[c]
        runs = rng.integers(0, n, n)
        seeds = rng.integers(0, a.shape[1], a.shape[1])
        out[:, j] = a[np.ix_(runs, seeds)].mean(axis=1)
    return out


def _old_ci(table, statistic=ST.iqm, columns=None, confidence=0.95, n_resamples=2000, seed=0):
    cols = table.columns if columns is None else tuple(columns)
    rng = np.random.default_rng(seed)
    vals = np.array([statistic(_old_resample(table, cols, rng)) for _ in range(n_resamples)])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(vals, [alpha, 1.0 - alpha])
    point = statistic(table.matrix(cols))
    return float(min(lo, point)), float(max(hi, point))


def _old_summarize(table, gamma=100.0, n_resamples=2000, seed=0):
    m = table.matrix()

    def p_base(mat):
        return ST.probability_of_improvement(mat, np.zeros((1, mat.shape[1])))

    per_task = {}
    for task in sorted({c[0] for c in table.columns}):
        cols = table.task_columns(task)
        per_task[task] = {
            "iqm": ST.iqm(table.matrix(cols)),
            "ci": list(_old_ci(table, ST.iqm, cols, n_resamples=n_resamples, seed=seed)),
        }
    per_seed = [ST.iqm(m[i]) for i in range(table.n_runs)]
    worst = int(np.argmin(per_seed))
    return {
        "score": ST.iqm(m),
        "ci": list(_old_ci(table, ST.iqm, n_resamples=n_resamples, seed=seed)),
        "per_task": per_task,
        "per_seed": per_seed,
        "worst_seed": {"index": table.runs[worst], "score": per_seed[worst]},
        "optimality_gap": {
            "value": ST.optimality_gap(m, gamma),
            "ci": list(_old_ci(table, lambda x: ST.optimality_gap(x, gamma), n_resamples=n_resamples, seed=seed)),
        },
        "prob_improvement": {
            "value": p_base(m),
            "ci": list(_old_ci(table, p_base, n_resamples=n_resamples, seed=seed)),
        },
        "n_seeds": table.n_runs,
    }


# ----- tables -------------------------------------------------------------------------------------
def _random_table(rng: np.random.Generator, n_runs: int, seeds: list[int], ties: bool = False) -> ST.ScoreTable:
    rows, sc = [], []
    for k, n_seeds in enumerate(seeds):
        task = ("step", "ramp", "triangle")[k % 3]
        for run in range(n_runs):
            for sd in range(n_seeds):
                rows.append({"task": task, "scenario": f"s{k}", "seed": sd, "agent_index": run})
                v = rng.normal(-20.0, 35.0)
                sc.append(float(np.round(v / 25.0) * 25.0) if ties else float(v))  # ties: many equal values and 0s
    return ST.ScoreTable.from_rows(rows, sc)


CASES = [
    (1, [3, 5, 2, 4], False),  # a fixed controller: one run
    (10, [3, 3, 3, 3, 3, 3], False),  # ten training seeds
    (7, [1, 4, 2], True),  # one evaluation seed in a column, tied values
    (2, [6], False),
]


@pytest.mark.parametrize(("n_runs", "seeds", "ties"), CASES)
def test_vectorized_equals_the_loop_bit_for_bit(n_runs, seeds, ties):
    table = _random_table(np.random.default_rng(n_runs), n_runs, seeds, ties)
    for seed in (0, 3):
        got = ST.stratified_bootstrap_ci(table, n_resamples=300, seed=seed)
        assert got == _old_ci(table, n_resamples=300, seed=seed)
    cols = table.columns[:2]
    got = ST.stratified_bootstrap_ci(table, columns=cols, n_resamples=300)
    assert got == _old_ci(table, columns=cols, n_resamples=300)
    gap = ST.stratified_bootstrap_ci(table, ST.optimality_gap, n_resamples=300)
    assert gap == _old_ci(table, ST.optimality_gap, n_resamples=300)
    # a statistic without a stacked form is called on each resample, from the same draws
    med = ST.stratified_bootstrap_ci(table, lambda x: float(np.median(x)), n_resamples=300)
    assert med == _old_ci(table, lambda x: float(np.median(x)), n_resamples=300)
    assert ST.summarize(table, n_resamples=300) == _old_summarize(table, n_resamples=300)
    # P(X > Y) against another entry's runs, stacked, equals it called on each resample
    y = np.random.default_rng(9).normal(-20.0, 35.0, (3, len(table.columns)))
    y[0, 0] = table.matrix()[0, 0]  # a tie

    def poi(x):
        return ST.probability_of_improvement(x, y)

    stacked = ST.stratified_bootstrap_ci(table, poi, n_resamples=300, stacked=lambda st: ST._improvement_stack(st, y))
    assert stacked == _old_ci(table, poi, n_resamples=300)


def test_resamples_equal_the_loop_and_chunks_do_not_change_them(monkeypatch):
    table = _random_table(np.random.default_rng(5), 4, [2, 5, 3])
    rng = np.random.default_rng(11)
    old = np.stack([_old_resample(table, table.columns, rng) for _ in range(64)])
    new = ST.bootstrap_matrices(table, n_resamples=64, seed=11)
    assert new.shape == (64, 4, 3) and np.array_equal(new, old)
    monkeypatch.setattr(ST, "_CHUNK_CELLS", 7)  # a few resamples per chunk: the same stream
    assert np.array_equal(ST.bootstrap_matrices(table, n_resamples=64, seed=11), old)


def _entry_table(path: Path) -> ST.ScoreTable:
    """A shipped entry's cell scores as stored in it (a realistic table; the board recomputes them)."""
    e = json.loads(path.read_text())
    return ST.ScoreTable.from_rows(e["results"], e["scores"]["rows"])


def test_a_shipped_ten_seed_entry_summarizes_as_before():
    """A 10-seed shipped entry: the full summary, old loop against new (500 resamples, to keep the test short)."""
    path = next(iter(sorted(ENTRIES.glob("ppo-residual-pid-v1-*.json"))), None)
    if path is None:
        pytest.skip("no shipped 10-seed entry")
    table = _entry_table(path)
    assert table.n_runs == 10
    assert ST.summarize(table, n_resamples=500) == _old_summarize(table, n_resamples=500)


def test_against_rliable_stratified_bootstrap():
    """With one evaluation seed per column the interval is rliable's stratified percentile bootstrap of the IQM."""
    pytest.importorskip("rliable")
    from rliable import library as rly
    from rliable import metrics as rm

    rng = np.random.default_rng(2)
    m = rng.normal(10.0, 30.0, size=(10, 6))
    rows = [{"task": "t", "scenario": f"c{j}", "seed": 0, "agent_index": i} for i in range(10) for j in range(6)]
    table = ST.ScoreTable.from_rows(rows, [float(m[i, j]) for i in range(10) for j in range(6)])
    lo, hi = ST.stratified_bootstrap_ci(table, n_resamples=4000, seed=0)
    _, cis = rly.get_interval_estimates({"a": m}, lambda x: np.array([rm.aggregate_iqm(x)]), reps=4000)
    rlo, rhi = float(cis["a"][0, 0]), float(cis["a"][1, 0])
    width = rhi - rlo
    assert width > 0 and abs(lo - rlo) < 0.1 * width and abs(hi - rhi) < 0.1 * width  # two independent generators


def test_flat_and_learning_curve_bootstraps():
    x = np.array([3.0, -1.0, 7.5, 2.0, 2.0, 10.0, -4.0])
    lo, hi = ST.bootstrap_ci(x, n_resamples=500)
    assert lo <= ST.iqm(x) <= hi and ST.bootstrap_ci(x, n_resamples=500) == (lo, hi)
    assert ST.bootstrap_ci([4.0, 4.0]) == (4.0, 4.0)
    rng, ref = np.random.default_rng(0), np.random.default_rng(0)
    got = ST.iqm_bootstrap_interval(x, rng, n_resamples=400)
    b = sst.trim_mean(x[ref.integers(0, x.size, (400, x.size))], 0.25, axis=1)
    np.testing.assert_allclose(got, np.quantile(b, [0.025, 0.975]), rtol=1e-12)  # the learning curves' old band
    assert rng.random() == ref.random()  # one draw of the shared generator, as before
    with pytest.raises(ValueError, match="confidence"):
        ST.percentile_interval([1.0, 2.0], confidence=1.5)
    with pytest.raises(ValueError, match="n_resamples"):
        ST.bootstrap_matrices(_random_table(np.random.default_rng(0), 2, [2]), n_resamples=0)
    assert math.isfinite(ST.percentile_interval([1.0, 2.0, 3.0])[0])
