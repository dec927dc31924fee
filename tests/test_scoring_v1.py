"""Tests of scale v1: the log-ratio scale, the references (base, oracle), the suites and the statistics."""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.feedforward import FeedforwardController
from dhc_bench.agents.oracle import FrictionTruth, OracleController
from dhc_bench.agents.registry import BUILTIN_AGENTS, agent_card, make_agent
from dhc_bench.eval import scores as S
from dhc_bench.eval import stats as ST
from dhc_bench.eval.suite import HELDOUT_CONDITIONS, SUITES, Cell, get_suite

F = S.ENCODER_HALF_COUNT


# ----- the scale -------------------------------------------------------------------------------
def test_component_score_anchors_and_clipping():
    j0 = 1000 * F
    assert S.component_score(j0, j0, F) == 0.0  # the base
    assert S.component_score(0.0, j0, F) == 100.0  # a perfect tracker
    assert S.component_score(F, j0, F) == 100.0  # at the floor
    assert S.component_score(F / 10, j0, F) == 100.0  # below the floor: no better than the floor
    assert S.component_score(math.sqrt(j0 * F), j0, F) == pytest.approx(50.0)  # half-way in log
    assert S.component_score(10 * j0, j0, F) == pytest.approx(-50.0)  # one decade worse: -100 / 2
    assert S.component_score(100 * j0, j0, F) == pytest.approx(-100.0)
    assert S.component_score(1e6 * j0, j0, F) == -100.0  # clipped
    assert S.component_score(None, j0, F) == -100.0 and S.component_score(math.inf, j0, F) == -100.0
    with pytest.raises(ValueError):
        S.component_score(-1.0, j0, F)
    with pytest.raises(ValueError):
        S.component_score(1.0, j0, 0.0)


def test_component_score_is_monotone():
    j0 = 300 * F
    js = np.geomspace(F / 10, 1e4 * j0, 200)
    s = [S.component_score(j, j0, F) for j in js]
    assert all(a >= b for a, b in itertools.pairwise(s))
    assert s[0] == 100.0 and s[-1] == -100.0


def test_component_score_with_little_headroom():
    # the base at twice the floor: the improving side is scaled by log 4, so a perfect tracker gets 50
    assert S.component_score(0.0, 2 * F, F) == pytest.approx(100 * math.log(2) / math.log(4))
    assert S.component_score(2 * F, 2 * F, F) == 0.0
    assert S.component_score(0.0, 0.5 * F, F) == 0.0  # the base below the floor: nothing to gain
    assert S.component_score(50 * F, 0.5 * F, F) == pytest.approx(-100.0 * math.log(50) / math.log(100))


def _metrics(task: str, value: float) -> dict[str, float]:
    return {c.key: value * c.floor for c in S.COST_COMPONENTS[task]}


def test_score_cell_base_perfect_and_terminated():
    for task in ("step", "ramp", "triangle"):
        base = _metrics(task, 1000.0)
        assert S.score_cell(task, base, base).score == 0.0
        perfect = S.score_cell(task, dict.fromkeys(base, 0.0), base)
        assert perfect.score == S.PERFECT_SCORE == 100.0 and perfect.capped == ()
        assert set(perfect.components) == {c.key for c in S.COST_COMPONENTS[task]}
        assert S.score_cell(task, base, base, terminated=True).score == S.WORST_SCORE
    # one component halfway, the others at the base: the mean
    base = _metrics("triangle", 100.0)
    half = dict(base, reversal_peak_error=10.0 * F)
    assert S.score_cell("triangle", half, base).score == pytest.approx(25.0)
    with pytest.raises(ValueError, match="unknown task"):
        S.score_cell("sine", base, base)


def test_costs_are_registered_metrics_after_the_transient():
    from dhc_bench.eval.metrics import METRICS, TASK_METRIC_KEYS

    for task, costs in S.COST_COMPONENTS.items():
        for c in costs:
            assert c.key in TASK_METRIC_KEYS[task], (task, c.key)
            assert c.floor > 0 and c.why
            assert "whole episode" not in METRICS[c.key].description  # whole-run IAE is a column only
    assert "iae" not in {c.key for cs in S.COST_COMPONENTS.values() for c in cs}


def _row(task, scen, seed, metrics, run=0, env="DHC-Step-v1"):
    return {"env_id": env, "task": task, "scenario": scen, "seed": seed, "metrics": metrics, "agent_index": run}


def test_score_cells_and_aggregate_entry():
    base = [_row("triangle", s, k, _metrics("triangle", 100.0)) for s, k in (("none", 0), ("random", 0), ("random", 1))]
    rows = [_row("triangle", s, k, _metrics("triangle", 10.0)) for s, k in (("none", 0), ("random", 0), ("random", 1))]
    assert S.score_cells(rows, base) == pytest.approx([50.0] * 3)
    agg = S.aggregate_entry(rows, base, n_resamples=200)
    assert agg["scale"] == S.SCALE_VERSION
    assert agg["score"] == pytest.approx(50.0) and agg["ci"] == pytest.approx([50.0, 50.0])
    assert agg["per_seed"] == pytest.approx([50.0]) and agg["worst_seed"]["index"] == 0
    assert agg["optimality_gap"]["value"] == pytest.approx(50.0)
    assert agg["prob_improvement"]["value"] == 1.0
    assert agg["ranked"] and not agg["provisional"]
    with pytest.raises(ValueError, match="no base result"):
        S.score_cells([_row("triangle", "wear", 0, {})], base)
    assert not S.aggregate_entry(rows, base, kind="rl", agents=["a"] * 3, n_resamples=10)["ranked"]
    assert not S.aggregate_entry(rows, base, agents=[S.ORACLE_SPEC], n_resamples=10)["ranked"]


# ----- the references --------------------------------------------------------------------------
def test_oracle_is_privileged_and_never_ranked():
    card = agent_card(S.ORACLE_SPEC)
    assert card["privileged"] is True and "PRIVILEGED" in card["knows"]
    assert not S.is_ranked(S.ORACLE_SPEC) and S.is_ranked("adaptive") and S.is_ranked(S.BASE_SPEC)
    assert not S.is_ranked({"agents": ["oracle"]}) and not S.is_ranked({"agents": ["x"], "privileged": True})
    assert S.ORACLE_SPEC in S.REFERENCE_ROWS and S.BASE_SPEC in S.REFERENCE_ROWS


def test_one_ranking_rule_gives_the_reason():
    # one owner (eval.scores.rank_status); is_ranked is its bool view; the board has no copy
    import dhc_bench.board.entries as E

    assert not hasattr(E, "is_ranked") and E.MIN_TRAINING_SEEDS == ST.MIN_RANKED_SEEDS
    assert set(E.LEARNED_KINDS) == set(ST.LEARNED_KINDS)
    assert S.rank_status(S.ORACLE_SPEC) == (False, "reference") and S.rank_status("pid+ff") == (True, "")
    assert S.rank_status({"agents": ["x"], "privileged": True}) == (False, "reference")
    assert S.rank_status({"agents": ["pid+ff"], "suite": {"name": "standard-exact"}}) == (False, "reference")
    assert S.rank_status({"agents": ["pid+ff"], "suite": {"name": "standard"}}) == (True, "")
    nine = {"kind": "rl", "agents": [f"a{i}" for i in range(ST.MIN_RANKED_SEEDS - 1)]}
    ten = {"kind": "rl", "agents": [f"a{i}" for i in range(ST.MIN_RANKED_SEEDS)]}
    assert S.rank_status(nine) == (False, "provisional") and S.rank_status(ten) == (True, "")
    assert S.rank_status({**ten, "kind": "fixed", "agents": ["a"]}) == (True, "")
    for x in ("oracle", "pid+ff", nine, ten):
        assert S.is_ranked(x) is S.rank_status(x)[0]
    env = gym.make("DHC-Triangle-v1", drift="warmup")
    ctrl = make_agent("oracle", env)
    assert isinstance(ctrl, OracleController) and ctrl.privileged and FrictionTruth.privileged
    obs, info = env.reset(seed=0)
    for _ in range(50):
        a, _ = ctrl.predict(obs, episode_start=np.array([False]))
        obs, _, _, _, info = env.step(a)
    truth = ctrl.truth.read()  # the channel reads the simulator's truth of the current observation
    assert truth["F_f"] == info["F_f"] and truth["z"] == info["z"] and truth["friction"] == info["friction"]
    with pytest.raises(TypeError):
        OracleController(env.unwrapped.nominal)  # a model has no truth to read


def test_base_controller_is_told_the_nominal_model_and_holds_the_step():
    from dhc_bench.eval.metrics import Trajectory, task_metrics
    from dhc_bench.eval.rollout import rollout

    env = gym.make("DHC-Step-v1", cylinder={"m": 750.0})
    ctrl = make_agent(S.BASE_SPEC, env)
    assert isinstance(ctrl, FeedforwardController) and ctrl.model is env.unwrapped.nominal
    c = env.unwrapped.nominal.cylinder
    assert ctrl.gain == pytest.approx(c.Kce / (c.A * c.kq * c.k1 * c.k4))
    assert BUILTIN_AGENTS[S.BASE_SPEC]["kind"] == "fixed"
    ep = rollout(FeedforwardController, "DHC-Step-v1", seed=0)
    m = task_metrics("step", Trajectory.from_infos(ep.infos))
    assert m["p2p_post_load"] < 1e-6  # no hunting on the nominal plant (PID-B: 48 um)


# ----- the suites ------------------------------------------------------------------------------
def test_suite_hashes_are_stable():
    assert get_suite("paper").hash == "3380a335930d9c18"  # the former `standard`: old entries keep their meaning
    assert get_suite("quick").hash == "52169ddbff20a528"
    assert get_suite("standard").hash == "8dbeea18da79f1ea"
    assert get_suite("heldout").hash == "d74e68b01157a475"
    assert len({s.hash for s in SUITES.values()}) == len(SUITES)


def test_suite_cells():
    paper, std, held = get_suite("paper"), get_suite("standard"), get_suite("heldout")
    assert {c.env_id for c in paper.cells()} == set(dhc_env.PAPER_IDS)
    assert {c.env_id for c in std.cells()} == set(dhc_env.V1_IDS) and len(std.cells()) == 39
    assert [c.scenario for c in held.cells()].count("combined") == 3 * len(held.random_seeds)
    kw = held.env_kwargs_for(Cell("DHC-Step-v1", "beta_-30%", 0))
    assert kw == {"drift": "none", "cylinder": {"beta": 4.9e8}}
    kw = held.env_kwargs_for(Cell("DHC-Step-v1", "combined", 3))
    assert kw["delay"] == 2 and kw["drift"] == "random" and kw["cylinder"]["ctp"] == 1.5e-11
    assert held.env_kwargs_for(Cell("DHC-Ramp-v1", "oil_warmup", 0))["drift"] == "oil_warmup"
    assert set(HELDOUT_CONDITIONS) == set(held.scenarios)
    gym.make("DHC-Step-v1", **held.env_kwargs_for(Cell("DHC-Step-v1", "combined", 0))).reset(seed=0)


# ----- statistics against hand-computed values -------------------------------------------------
def test_iqm_gap_and_probability_by_hand():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])
    assert ST.iqm(x) == pytest.approx((2 + 3 + 4 + 5) / 4)  # the middle 50 %
    assert ST.optimality_gap([50.0, 120.0, 100.0, 90.0]) == pytest.approx(100 - (50 + 100 + 100 + 90) / 4)
    a = np.array([[1.0, 5.0], [2.0, 6.0]])
    b = np.array([[2.0, 0.0], [0.0, 7.0]])
    # column 0: pairs (1,2) (1,0) (2,2) (2,0) -> 0 + 1 + .5 + 1 = 2.5/4; column 1: (5,0) (5,7) (6,0) (6,7) -> 2/4
    assert ST.probability_of_improvement(a, b) == pytest.approx((2.5 / 4 + 2 / 4) / 2)


def _table(values: dict[tuple[str, str], list[list[float]]]) -> ST.ScoreTable:
    rows, sc = [], []
    for (task, scen), mat in values.items():
        for run, seeds in enumerate(mat):
            for k, v in enumerate(seeds):
                rows.append({"task": task, "scenario": scen, "seed": k, "agent_index": run})
                sc.append(v)
    return ST.ScoreTable.from_rows(rows, sc)


def test_score_table_and_bootstrap():
    t = _table({("ramp", "none"): [[10.0], [20.0]], ("ramp", "random"): [[0.0, 40.0], [10.0, 10.0]]})
    assert t.n_runs == 2 and t.columns == (("ramp", "none"), ("ramp", "random"))
    np.testing.assert_allclose(t.matrix(), [[10.0, 20.0], [20.0, 10.0]])
    lo, hi = ST.stratified_bootstrap_ci(t, n_resamples=500)
    assert lo <= ST.iqm(t.matrix()) <= hi and lo >= 0.0 and hi <= 40.0
    assert ST.stratified_bootstrap_ci(t, n_resamples=500) == (lo, hi)  # deterministic
    one = _table({("step", "none"): [[5.0]], ("step", "wear"): [[7.0]]})
    assert ST.stratified_bootstrap_ci(one, n_resamples=50) == (6.0, 6.0)  # nothing to resample
    s = ST.summarize(t, n_resamples=100)
    assert s["per_seed"] == pytest.approx([15.0, 15.0]) and s["n_seeds"] == 2
    assert s["worst_seed"] == {"index": 0, "score": 15.0}
    with pytest.raises(ValueError, match="seeds"):
        ST.ScoreTable.from_rows(
            [
                {"task": "a", "scenario": "b", "seed": 0, "agent_index": 0},
                {"task": "a", "scenario": "b", "seed": 1, "agent_index": 1},
            ],
            [1.0, 2.0],
        )
    with pytest.raises(ValueError, match="finite"):
        ST.ScoreTable.from_rows([{"task": "a", "scenario": "b", "seed": 0}], [math.nan])


def test_performance_profile_and_figure(tmp_path):
    t = _table({("ramp", "none"): [[-50.0], [0.0], [50.0], [100.0]]})
    np.testing.assert_allclose(ST.performance_profile(t, [-60, -50, 0, 99, 100]), [1.0, 0.75, 0.5, 0.25, 0.0])
    from dhc_bench.reports.figures import plot_performance_profiles

    out = plot_performance_profiles({"a": t}, tmp_path / "profiles.png")
    assert out.is_file() and out.stat().st_size > 1000


def test_is_provisional():
    assert ST.is_provisional({"kind": "rl", "agents": ["s0", "s1", "s2"]})
    assert not ST.is_provisional({"kind": "rl", "n_seeds": 10})
    assert not ST.is_provisional({"kind": "fixed", "agents": ["pid:B"]})
    assert ST.is_provisional({"kind": "residual", "n_seeds": 9})


def test_against_rliable():
    pytest.importorskip("rliable")
    from rliable import metrics as rm

    rng = np.random.default_rng(1)
    m = rng.normal(30.0, 40.0, size=(10, 6))
    assert ST.iqm(m) == pytest.approx(rm.aggregate_iqm(m))
    assert ST.optimality_gap(m, 100.0) == pytest.approx(rm.aggregate_optimality_gap(m, 100.0))
    other = rng.normal(20.0, 40.0, size=(8, 6))
    assert ST.probability_of_improvement(m, other) == pytest.approx(rm.probability_of_improvement(m, other))


# ----- safety under mismatch -------------------------------------------------------------------------------------
def _safety_row(task: str, seed: int, iae: float, primary: float, agent: int = 0, terminated: bool = False) -> dict:
    from dhc_bench.eval.metrics import primary_metric

    return {
        "env_id": f"DHC-{task.title()}-v1",
        "task": task,
        "scenario": "beta-30",
        "seed": seed,
        "agent_index": agent,
        "terminated": terminated,
        "metrics": {"iae": iae, primary_metric(task): primary},
    }


def test_safety_check_compares_every_seed_task_and_metric() -> None:
    from dhc_bench.train.safety import check_safety

    base = [_safety_row("ramp", 0, 2.0, 1.0), _safety_row("ramp", 1, 2.0, 1.0), _safety_row("step", 0, 4.0, 2.0)]
    good = [_safety_row("ramp", e, 1.0, 0.5, agent=a) for a in (0, 1) for e in (0, 1)] + [
        _safety_row("step", 0, 3.0, 2.0, agent=a) for a in (0, 1)
    ]
    rep = check_safety(good, base)
    assert rep.ok and rep.ratios[(1, "ramp", "iae")] == pytest.approx(0.5)
    # one seed worse on one task's friction metric fails, and says which
    bad = [*good[:-1], _safety_row("step", 0, 3.0, 2.2, agent=1)]
    rep = check_safety(bad, base)
    assert not rep.ok and rep.failures == ["seed 1: step p2p_post_load is 1.1x the base's"]
    assert rep.worst("step", "p2p_post_load") == (1, pytest.approx(1.1))
    # a termination fails whatever the costs
    rep = check_safety([*good, _safety_row("ramp", 1, 0.1, 0.1, agent=0, terminated=True)], base)
    assert not rep.ok and rep.terminated == [(0, "DHC-Ramp-v1", "beta-30", 1)]
