"""The contenders tuned by the one procedure: records, presets, registered names; the split of eval/tuning."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import pytest

import dhc_env  # noqa: F401
from dhc_bench.agents import registry as R
from dhc_bench.agents.adaptive import V1_GAINS
from dhc_bench.agents.adaptive_servo import SERVO_GAINS, SERVO_TUNED, SERVO_TUNED_RECORD, AdaptiveServoController
from dhc_bench.agents.arc import ARC_GAINS, ARC_TUNED, ARC_TUNED_RECORD, ARCController, tuned_gains
from dhc_bench.eval import tuning as T
from dhc_bench.eval import tuning_spaces as TS

ROOT = Path(__file__).resolve().parent.parent
pytest.importorskip("control")
from dhc_bench.agents.lqg import LQG_TUNED, LQG_TUNED_RECORD, LQGController, LQGDesign  # noqa: E402

#: The paper's law has a record and a preset in the tuning module, no registered name.
ADAPTIVE_RECORD = "agents/tuned/adaptive.json"
TUNED = {
    "adaptive:v1:tuned": ("adaptive:v1", SERVO_TUNED, SERVO_TUNED_RECORD),
    "lqg:tuned": ("lqg", LQG_TUNED, LQG_TUNED_RECORD),
    "arc:tuned": ("arc", ARC_TUNED, ARC_TUNED_RECORD),
}


@pytest.fixture(scope="module")
def env():
    e = gym.make("DHC-Step-v1")
    yield e
    e.close()


# ----- the records -------------------------------------------------------------------------------
@pytest.mark.parametrize(("space", "path"), [(v[0], v[2]) for v in TUNED.values()] + [("adaptive", ADAPTIVE_RECORD)])
def test_records_follow_the_one_procedure(space, path):
    rec = T.TuningRecord.load(ROOT / path)
    assert rec.controller == space and not rec.exact_sensing
    assert rec.space == {k: dataclasses.asdict(p) for k, p in T.parse_space(space).items()}
    assert rec.budget == T.DEFAULT_BUDGET and rec.seed == 0 and len(rec.trials) == rec.budget
    assert rec.cells == [[c.env_id, c.scenario, c.seed] for c in T.TUNING_CELLS]
    assert rec.suite_hash == T.TUNING_SUITE.hash and rec.base == "pid+ff"
    assert rec.trials[0].params == {k: p.default for k, p in T.parse_space(space).items()}
    assert rec.trials[rec.best].objective == max(t.objective for t in rec.trials)
    n_global = (rec.budget + 1) // 2
    glob = rec.trials[:n_global]
    assert [t.params for t in glob] == T.configurations(rec.space, n_global, rec.seed)
    centre = max(glob, key=lambda t: t.objective).params
    assert [t.params for t in rec.trials[n_global:]] == T.local_configurations(
        rec.space, centre, rec.budget - n_global, rec.seed
    )
    for t in rec.trials:
        assert set(t.per_task) == {"step", "ramp", "triangle"} and t.cpu_s > 0 and t.terminated >= 0
    assert rec.cpu_s >= sum(t.cpu_s for t in rec.trials)


@pytest.mark.parametrize("spec", sorted(TUNED))
def test_presets_are_the_chosen_points_of_their_records(spec):
    _, preset, path = TUNED[spec]
    assert T.TuningRecord.load(ROOT / path).chosen == preset


# ----- the spaces start at the registered configurations ------------------------------------------
def test_space_defaults_are_the_untuned_registered_configurations(env):
    d = {n: {k: p.default for k, p in T.parse_space(n).items()} for n in ("adaptive", "adaptive:v1", "lqg", "arc")}
    assert T.FACTORIES["adaptive:v1"](env, **d["adaptive:v1"]).gains == SERVO_GAINS
    assert T.FACTORIES["arc"](env, **d["arc"]).gains == ARC_GAINS
    assert T.FACTORIES["adaptive"](env, **d["adaptive"]).gains == V1_GAINS
    lqg, ref = T.FACTORIES["lqg"](env, **d["lqg"]), LQGController(env)
    assert (lqg.design, lqg.lam, lqg.v_band, lqg.reversal_hold) == (ref.design, ref.lam, ref.v_band, ref.reversal_hold)
    assert (lqg.K == ref.K).all() and (lqg.M == ref.M).all()


# ----- the tuned variants ------------------------------------------------------------------------
@pytest.mark.parametrize("spec", sorted(TUNED))
def test_tuned_variants_are_registered_and_loadable(spec, env):
    untuned, preset, path = TUNED[spec]
    assert R.is_registered(spec) and not R.is_reference(spec)
    agent = R.make_agent(spec, env)
    card = R.agent_card(spec)
    assert card["name"] == R.agent_card(untuned)["name"] + ", tuned"
    assert card["kind"] == "fixed" and card["base"] is None
    assert "tuning procedure" in card["knows"]
    tuning = agent.describe()["tuning"]
    assert tuning["record"] == path and tuning["procedure"] == "dhc_bench.eval.tuning.tune"
    assert tuning["budget"] == T.DEFAULT_BUDGET and tuning["chosen"] == preset
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    assert action.shape == env.action_space.shape


def test_tuned_presets_apply_and_explicit_arguments_win(env):
    a = AdaptiveServoController(env, tuned=True)
    assert {k: getattr(a.gains, k) for k in SERVO_TUNED} == SERVO_TUNED and a.name == "adaptive-servo(tuned)"
    assert AdaptiveServoController(env, tuned=True, e_gate=5e-6).gains.e_gate == 5e-6
    arc = ARCController(env, tuned=True)
    assert arc.gains == tuned_gains() and arc.gains.gamma == (ARC_TUNED["gamma_c"], 0.0, ARC_TUNED["gamma_d"])
    assert ARCController(env, tuned=True, k=80.0).gains.k == 80.0
    lqg = LQGController(env, tuned=True)
    assert (lqg.lam, lqg.v_band, lqg.reversal_hold) == (
        LQG_TUNED["lam"],
        LQG_TUNED["v_band"],
        LQG_TUNED["reversal_hold"],
    )
    assert lqg.design == LQGDesign(**{k: LQG_TUNED[k] for k in ("u_tol", "force_noise", "disturbance_rate")})
    assert LQGController(env, tuned=True, lam=10.0).lam == 10.0


def test_untuned_names_keep_their_configurations_and_cards(env):
    a = AdaptiveServoController(env)
    assert a.gains == SERVO_GAINS and a.name == "adaptive-servo" and "record" not in a.describe()["tuning"]
    arc = ARCController(env)
    assert arc.gains == ARC_GAINS and arc.name == "arc" and "tuning" not in arc.describe()
    lqg = LQGController(env)
    assert (lqg.lam, lqg.v_band, lqg.reversal_hold, lqg.design) == (10.0, 2e-5, 0.06, LQGDesign())
    assert lqg.name == "LQG" and "tuning" not in lqg.describe()
    for spec in ("adaptive:v1", "lqg", "arc"):
        assert "tuning procedure" not in R.agent_card(spec)["knows"]


# ----- the split keeps the API -------------------------------------------------------------------
OLD_API = [
    "DEFAULT_BUDGET",
    "FACTORIES",
    "LOCAL_WIDTH",
    "REFERENCES",
    "SPACES",
    "TUNING_CELLS",
    "TUNING_SCENARIOS",
    "TUNING_SEEDS_FIXED",
    "TUNING_SEEDS_RANDOM",
    "TUNING_SUITE",
    "Param",
    "Trial",
    "TuningRecord",
    "configurations",
    "evaluate_on_suite",
    "exact_variant",
    "local_configurations",
    "parse_space",
    "score_rows",
    "shared_cells",
    "tune",
]


def test_split_keeps_the_public_api():
    assert set(OLD_API) <= set(T.__all__)
    for name in OLD_API:
        assert getattr(T, name) is not None
    for name in TS.__all__:  # what moved is the same object under both modules
        assert getattr(T, name) is getattr(TS, name)
    assert T.EXACT_SENSING is TS.EXACT_SENSING and set(T.FACTORIES) == set(T.SPACES)
    assert T.parse_space("arc") == TS.parse_space("arc")


@pytest.mark.parametrize(
    ("spec", "entry", "cell"),
    [
        ("lqg", "lqg-delay-aware-kalman-filter-lqr-20261218T020751-8b43dbe6.json", ("DHC-Triangle-v1", "random", 2)),
        ("arc", "arc-adaptive-robust-control-20261218T020634-4d9dd02a.json", ("DHC-Step-v1", "wear", 0)),
        ("adaptive:v1", "adaptive-lugre-servo-v1-sensors-20261218T020543-ffc00b44.json", ("DHC-Ramp-v1", "none", 0)),
    ],
)
def test_untuned_names_reproduce_their_stored_entries_exactly(spec, entry, cell):
    import json

    from dhc_bench.eval.suite import SUITES, Cell, run_cell

    stored = json.loads((ROOT / "leaderboard" / "entries" / entry).read_text())
    assert stored["agents"] == [spec]
    row = next(r for r in stored["results"] if (r["env_id"], r["scenario"], r["seed"]) == cell)
    got = run_cell(spec, SUITES["standard"], Cell(*cell)).to_dict()
    assert got["metrics"] == row["metrics"] and got["total_reward"] == row["total_reward"]


def test_the_paper_laws_retune_is_its_records_chosen_point(env):
    assert T.TuningRecord.load(ROOT / ADAPTIVE_RECORD).chosen == T.ADAPTIVE_TUNED
    factory, exact = T.REFERENCES["adaptive:tuned"]
    ctrl = factory(env)
    assert not exact and {k: getattr(ctrl.gains, k) for k in T.ADAPTIVE_TUNED} == T.ADAPTIVE_TUNED
