"""The one agent registry: registered names, outside ``module:Class`` specs, cards from describe()."""

from __future__ import annotations

import gymnasium as gym
import pytest

import dhc_env  # noqa: F401
from dhc_bench.agents import registry as R
from dhc_bench.eval.scores import is_ranked

# The cards of the v1 registry, as stored in the shipped leaderboard entries: unchanged by the registry v2.
V1_CARDS = {
    "pid:B": (
        "PID-B",
        ["error", "v_ref", "v"],
        "nothing of the plant (gains tuned on the frictionless linear model, Ms <= 1.4)",
    ),
    "pid:A": (
        "PID-A",
        ["error", "v_ref", "v"],
        "nothing of the plant (gains tuned on the frictionless linear model, Ms <= 1.2)",
    ),
    "adaptive": (
        "adaptive LuGre",
        ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
        "nominal hydraulic and LuGre parameters (estimates of sigma0..2 start at 0.5x and adapt)",
    ),
    "adaptive:fixed": (
        "adaptive LuGre (adaptation off)",
        ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
        "nominal hydraulic and LuGre parameters (estimates fixed at 0.5x)",
    ),
    "pid+ff": (
        "PID-B + static feed-forward",
        ["error", "x_ref", "v_ref", "v", "F_L"],
        "nominal hydraulic and static friction (Stribeck) parameters; no estimation (the 0 of scale v1)",
    ),
    "oracle": (
        "oracle (privileged, not ranked)",
        ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
        "nominal hydraulic model; PRIVILEGED: the true friction force and drifted LuGre parameters",
    ),
}


@pytest.mark.parametrize("spec", sorted(V1_CARDS))
def test_registered_cards_are_the_v1_cards(spec):
    card = R.agent_card(spec)
    name, observes, knows = V1_CARDS[spec]
    assert (card["name"], card["observes"], card["knows"]) == (name, observes, knows)
    assert card["kind"] == "fixed" and card["base"] is None and card["model_hash"] is None


def test_aliases_resolve_to_one_registration():
    assert R.canonical("pid") == R.canonical("PID-B") == "pid:B" and R.canonical("PID-A") == "pid:A"
    assert R.agent_card("pid") == R.agent_card("pid:B")
    assert set(V1_CARDS) <= set(R.registered())


def test_reference_rows_follow_the_registration():
    assert R.is_reference("oracle") and not is_ranked("oracle")
    assert not R.is_reference("pid+ff") and is_ranked("pid+ff")
    assert not is_ranked({"agents": ["oracle"]})  # no flag in the entry needed


def test_register_refuses_bad_input():
    with pytest.raises(ValueError, match="already registered"):
        R.register("pid", "x.y:Z", card={"name": "n", "kind": "fixed", "base": None})
    with pytest.raises(ValueError, match=r"package\.module:attribute"):
        R.register("new-one", "not a factory", card={"name": "n", "kind": "fixed", "base": None})
    with pytest.raises(ValueError, match="unknown field"):
        R.register("new-one", "x.y:Z", card={"name": "n", "kind": "fixed", "base": None, "privileged": True})
    with pytest.raises(ValueError, match="kind"):
        R.register("new-one", "x.y:Z", card={"name": "n", "kind": "magic", "base": None})
    assert "new-one" not in R.registered()


def test_outside_module_class_builds_and_gets_a_card():
    env = gym.make("DHC-Step-v1")
    agent = R.make_agent("outside_controller:HoldStill", env)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    assert action.shape == (1,) and float(action[0]) == 0.0
    card = R.agent_card("outside_controller:HoldStill")
    assert card["name"] == "hold still" and card["kind"] == "fixed" and card["spec"] == "outside_controller:HoldStill"
    assert isinstance(card["model_hash"], str) and len(card["model_hash"]) == 64


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("outside_controller:not_a_class", "not a class"),
        ("outside_controller:NoPredict", "no predict"),
        ("outside_controller:Missing", "has no attribute 'Missing'"),
        ("no_such_module_here:Thing", "cannot import module 'no_such_module_here'"),
        ("pid:C", "cannot import module 'pid'"),
        ("justaname", "unknown agent 'justaname'"),
    ],
)
def test_outside_specs_are_refused_in_one_line(spec, message):
    env = gym.make("DHC-Step-v1")
    with pytest.raises(ValueError, match=message) as info:
        R.make_agent(spec, env)
    assert "\n" not in str(info.value)
