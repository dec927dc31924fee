"""Tests of the one tuning procedure (dhc_bench.eval.tuning) and the tuned preset of the zero."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.feedforward import TUNED, TUNED_RECORD, FeedforwardController
from dhc_bench.agents.privileged import (
    FULL_INFORMATION_TUNED,
    FULL_INFORMATION_TUNED_RECORD,
    PRIVILEGED_TUNED,
    PRIVILEGED_TUNED_RECORD,
)
from dhc_bench.eval import tuning as T
from dhc_bench.eval.suite import SUITES, Cell

ROOT = Path(__file__).resolve().parent.parent


# ----- the cells ---------------------------------------------------------------------------------
def test_tuning_cells_are_disjoint_from_every_suite():
    assert len(T.TUNING_CELLS) == 27 and len(set(T.TUNING_CELLS)) == 27
    assert T.shared_cells(T.TUNING_CELLS, SUITES.values()) == []
    # stronger: no suite runs a v1 task on any tuning seed at all, whatever its condition
    seeds = set(T.TUNING_SEEDS_FIXED) | set(T.TUNING_SEEDS_RANDOM)
    for suite in SUITES.values():
        for c in suite.cells():
            assert not (c.env_id in dhc_env.V1_IDS and c.seed in seeds), (suite.name, c)


def test_shared_cells_finds_an_overlap():
    std = SUITES["standard"]
    first = std.cells()[0]  # (DHC-Step-v1, none, 0): the same env kwargs as the tuning suite's
    assert T.shared_cells([first, *T.TUNING_CELLS[:2]], [std]) == [first]
    # a heldout cell with the same ID and seed but another condition is a different episode
    assert T.shared_cells([Cell("DHC-Step-v1", "beta_-30%", 0)], [std]) == []


def test_tuning_cells_run_the_scenarios_of_standard_on_v1():
    assert {c.scenario for c in T.TUNING_CELLS} == set(SUITES["standard"].scenarios)
    assert {c.env_id for c in T.TUNING_CELLS} == set(dhc_env.V1_IDS)
    for c in T.TUNING_CELLS:
        assert T.TUNING_SUITE.env_kwargs_for(c) == {"drift": c.scenario}


# ----- the space and the search ------------------------------------------------------------------
def test_configurations_are_deterministic_start_at_the_default_and_stay_in_range():
    space = T.parse_space("pid+ff")
    a = T.configurations("pid+ff", 16, seed=0)
    assert a == T.configurations("pid+ff", 16, seed=0)
    assert a != T.configurations("pid+ff", 16, seed=1)
    assert len(a) == 16 and a[0] == {k: p.default for k, p in space.items()}
    for cfg in a:
        for k, v in cfg.items():
            assert space[k].low <= v <= space[k].high
    # the points fill the range: each parameter spans most of its (log) range
    for k, p in space.items():
        u = [math.log(c[k] / p.low) / math.log(p.high / p.low) for c in a[1:]]
        assert min(u) < 0.15 and max(u) > 0.85


def test_param_at_maps_the_unit_interval():
    p = T.Param(1e-6, 1e-4, 1e-5, log=True)
    assert p.at(0.0) == pytest.approx(1e-6) and p.at(0.5) == pytest.approx(1e-5)
    q = T.Param(0.0, 10.0, 2.0, log=False)
    assert q.at(0.25) == pytest.approx(2.5)


@pytest.mark.parametrize(
    ("space", "match"),
    [
        ("nope", "unknown search space"),
        ({}, "at least one parameter"),
        ({"a": {"low": 2.0, "high": 1.0, "default": 1.5}}, "'a'.*low < high"),
        ({"a": {"low": 0.0, "high": 1.0, "default": 0.5}}, "'a'.*log-scale"),
        ({"a": {"low": 1.0, "high": 2.0, "default": 3.0}}, "'a'.*outside"),
        ({"a": {"low": 1.0, "high": 2.0}}, "'a' needs low, high and default"),
    ],
)
def test_bad_spaces_are_refused_with_one_line(space, match):
    with pytest.raises(ValueError, match=match):
        T.parse_space(space)


def test_bad_budget_is_refused():
    with pytest.raises(ValueError, match="budget must be an integer >= 1"):
        T.configurations("pid+ff", 0)


def test_local_stage_stays_in_its_box_around_the_centre():
    space = T.parse_space("pid+ff")
    centre = T.configurations("pid+ff", 5)[4]
    local = T.local_configurations("pid+ff", centre, 12)
    assert local == T.local_configurations("pid+ff", centre, 12)
    for cfg in local:
        for k, p in space.items():
            assert abs(p.to_unit(cfg[k]) - p.to_unit(centre[k])) <= T.LOCAL_WIDTH / 2 + 1e-12
            assert p.low <= cfg[k] <= p.high
    with pytest.raises(ValueError, match="width must be in"):
        T.local_configurations("pid+ff", centre, 2, width=0.0)


# ----- a tuning run ------------------------------------------------------------------------------
def test_tune_scores_the_default_zero_at_zero_chooses_the_best_and_is_deterministic(tmp_path):
    cells = [Cell("DHC-Ramp-v1", "none", 200), Cell("DHC-Triangle-v1", "random", 201)]
    kw = {"budget": 4, "seed": 0, "cells": cells, "progress": False}
    rec = T.tune(FeedforwardController, "pid+ff", name="pid+ff", **kw)
    assert rec.trials[0].params == {k: p.default for k, p in T.parse_space("pid+ff").items()}
    assert rec.trials[0].objective == 0.0  # the zero against itself, by construction of the scale
    objs = [t.objective for t in rec.trials]
    assert rec.best == int(np.argmax(objs)) and rec.chosen == rec.trials[rec.best].params
    assert rec.cpu_s > 0 and all(t.cpu_s > 0 for t in rec.trials)
    assert rec.cells == [[c.env_id, c.scenario, c.seed] for c in cells] and rec.budget == 4
    assert [t.stage for t in rec.trials] == ["global", "global", "local", "local"]
    again = T.tune(FeedforwardController, "pid+ff", name="pid+ff", **kw)
    assert [t.objective for t in again.trials] == objs
    path = rec.save(tmp_path / "rec.json")
    back = T.TuningRecord.load(path)
    assert back.chosen == rec.chosen and [t.objective for t in back.trials] == objs
    assert json.loads(path.read_text())["chosen_objective"] == max(objs)


def test_score_rows_is_the_board_score_point():
    from dhc_bench.eval.scores import aggregate_entry

    cells = [Cell("DHC-Step-v1", "none", 200), Cell("DHC-Ramp-v1", "none", 200)]
    base = T._rows("pid+ff", cells)
    rows = T._rows("pid:B", cells)
    got = T.score_rows(rows, base)
    assert got["score"] == pytest.approx(aggregate_entry(rows, base, n_resamples=10)["score"])
    assert got["score"] < -20  # PID-B hunts where the zero does not


# ----- the tuned preset --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("preset", "path", "exact"),
    [
        (TUNED, TUNED_RECORD, False),
        (PRIVILEGED_TUNED, PRIVILEGED_TUNED_RECORD, False),
        (FULL_INFORMATION_TUNED, FULL_INFORMATION_TUNED_RECORD, True),
    ],
)
def test_tuned_presets_are_the_chosen_points_of_their_records(preset, path, exact):
    rec = T.TuningRecord.load(ROOT / path)
    assert rec.chosen == preset and rec.exact_sensing is exact
    assert rec.budget == T.DEFAULT_BUDGET and rec.seed == 0
    assert rec.cells == [[c.env_id, c.scenario, c.seed] for c in T.TUNING_CELLS]
    assert rec.suite_hash == T.TUNING_SUITE.hash
    assert rec.trials[rec.best].objective == max(t.objective for t in rec.trials)
    n_global = (rec.budget + 1) // 2
    glob = rec.trials[:n_global]
    assert [t.params for t in glob] == T.configurations(rec.space, n_global, rec.seed)
    centre = max(glob, key=lambda t: t.objective).params  # the earliest best: max keeps the first
    local = T.local_configurations(rec.space, centre, rec.budget - n_global, rec.seed)
    assert [t.params for t in rec.trials[n_global:]] == local
    assert [t.stage for t in rec.trials] == ["global"] * n_global + ["local"] * (rec.budget - n_global)


def test_tuned_option_uses_the_preset_and_default_is_unchanged():
    env = gym.make("DHC-Step-v1")
    ff = FeedforwardController(env)
    assert (ff.lam, ff.v_band, ff.gains.Kp, ff.gains.Ki, ff.gains.Kd) == (30.0, 2e-5, 0.009, 3.75, 1e-4)
    assert "tuned" not in ff.describe() and ff.name == "PID-B+FF"
    tuned = FeedforwardController(env, tuned=True)
    assert {"v_band": tuned.v_band, "lam": tuned.lam, **vars(tuned.gains)} == TUNED
    assert tuned.describe()["tuned"]["record"] == TUNED_RECORD
    assert FeedforwardController(env, tuned=True, lam=7.0).lam == 7.0  # an explicit argument wins


def test_default_zero_reproduces_its_stored_entry():
    from dhc_bench.eval.suite import run_cell

    stored = json.loads(
        (ROOT / "leaderboard/entries/pid-b-static-feed-forward-20261215T023732-9a01edcc.json").read_text()
    )
    row = stored["results"][0]
    assert (row["env_id"], row["scenario"], row["seed"]) == ("DHC-Step-v1", "none", 0)
    got = run_cell(FeedforwardController, SUITES["standard"], Cell("DHC-Step-v1", "none", 0))
    assert got.metrics["iae"] == row["metrics"]["iae"]


def test_exact_variant_removes_sensing_and_every_delay_and_keeps_the_other_mismatches():
    held = SUITES["heldout"]
    ex = T.exact_variant(held)
    assert ex.cells() == held.cells()
    for c in held.cells():
        kw = ex.env_kwargs_for(c)
        assert kw["sensing"] == "ideal" and kw["delay"] == 0
        orig = held.env_kwargs_for(c)
        assert {k: v for k, v in kw.items() if k not in ("sensing", "delay")} == {
            k: v for k, v in orig.items() if k not in ("sensing", "delay")
        }
    assert held.conditions["delay_2"]["delay"] == 2  # the suite itself is untouched
