"""The residual's error gate (ResidualSpec.error_gate): the base alone near the target, the same law everywhere.

The training wrapper, the native vector env and the deployed agent apply the same gated law; off
by default, so every shipped agent and configuration hash is what it was.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

import dhc_env  # noqa: F401  (registers the IDs)
from dhc_bench.agents.pid import PIDController
from dhc_bench.agents.residual import ResidualAgent, ResidualSpec, ResidualWrapper, make_residual_env
from dhc_bench.agents.residual_spec import error_gate_factor, residual_action
from dhc_bench.agents.residual_vec import make_residual_vec_env
from dhc_bench.train.config import build_config, run_hash

V1 = {"drift": "randomized", "delay": 2}
GATE = 1e-6  # 1 um: closed below, full above 2 um


def _obs_with_error(e: np.ndarray) -> np.ndarray:
    obs = np.zeros((len(e), 8), dtype=np.float32)
    obs[:, 0] = np.asarray(e) / 1e-5
    return obs


def test_gate_is_closed_below_open_above_twice_and_linear_between() -> None:
    e = np.array([0.0, 0.5e-6, -1.0e-6, 1.5e-6, -1.5e-6, 2.0e-6, 5e-6])
    g = error_gate_factor(_obs_with_error(e), GATE)
    np.testing.assert_allclose(g[:, 0], [0.0, 0.0, 0.0, 0.5, 0.5, 1.0, 1.0], atol=1e-6)
    assert error_gate_factor(_obs_with_error(e), 0.0) == 1.0


def test_ungated_law_is_unchanged_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    a_base = rng.uniform(-1, 1, (50, 1)).astype(np.float32)
    a_res = rng.uniform(-1, 1, (50, 1))
    old = np.clip(np.asarray(a_base, dtype=np.float64) + 0.02 * a_res, -1.0, 1.0).astype(np.float32)
    assert np.array_equal(residual_action(a_base, 0.02, a_res), old)
    assert np.array_equal(residual_action(a_base, 0.02, a_res, 1.0), old)


def test_closed_gate_applies_the_base_exactly() -> None:
    a_base = np.array([[0.1], [-0.3]], dtype=np.float32)
    g = error_gate_factor(_obs_with_error(np.array([0.2e-6, -0.9e-6])), GATE)
    assert np.array_equal(residual_action(a_base, 0.02, np.array([[1.0], [-1.0]]), g), a_base)


def test_wrapper_applies_the_base_alone_where_the_error_is_below_the_gate() -> None:
    env = make_residual_env("DHC-Tracking-v1", "pid+ff:tuned", V1, 0.02, 1, False, None, 0, 1, GATE)
    obs, _ = env.reset(seed=0)
    closed = opened = 0
    for _ in range(2000):
        e = abs(float(obs[0])) * 1e-5
        obs, _, term, trunc, info = env.step(np.ones(1, dtype=np.float32))
        if e <= GATE:
            assert info["a_applied"] == np.float32(info["a_base"])
            closed += 1
        elif e >= 2 * GATE and abs(info["a_base"] + 0.02) < 1:
            assert info["a_applied"] == pytest.approx(info["a_base"] + 0.02, abs=1e-6)
            opened += 1
        if term or trunc:
            break
    assert closed > 0 and opened > 0  # both sides of the gate were exercised


def test_residual_agent_applies_what_the_wrapper_applies() -> None:
    spec = ResidualSpec("pid", 0.05, 2, False, error_gate=GATE)
    w = np.random.default_rng(1).normal(size=spec.obs_dim)

    def policy_fn(obs):
        return np.tanh(0.3 * obs @ w)[:, None].astype(np.float32)

    env = make_residual_env("DHC-Tracking-v1", "pid", V1, 0.05, 2, False, None, 0, 1, GATE)
    obs, _ = env.reset(seed=0)
    wrapper_applied = []
    for _ in range(400):
        obs, *_, info = env.step(policy_fn(obs[None])[0])
        wrapper_applied.append(info["a_applied"])
    raw = gym.make("DHC-Tracking-v1", **V1)
    agent = ResidualAgent(PIDController(raw), lambda o, d: policy_fn(o), spec)
    o, _ = raw.reset(seed=0)
    agent_applied = []
    for k in range(800):
        a, _ = agent.predict(o, episode_start=np.array([k == 0]))
        o, *_ = raw.step(a)
        agent_applied.append(float(a[0]))
    np.testing.assert_array_equal(np.array(agent_applied[1::2]), np.array(wrapper_applied))


@pytest.mark.parametrize(
    ("base", "d", "kw"), [("pid+ff:tuned", 1, V1), ("pid", 3, {"drift": "randomized", "delay": (1, 2)})]
)
def test_native_vector_env_equals_dummy_with_a_gate(base: str, d: int, kw: dict) -> None:
    n = 3

    def make():
        return ResidualWrapper(gym.make("DHC-Tracking-v1", **kw), base, None, d, False, None, 0, 1, GATE)

    dummy = make_vec_env(make, n_envs=n, seed=3)
    native = make_residual_vec_env("DHC-Tracking-v1", n, 3, base, kw, None, d, False, error_gate=GATE)
    assert np.array_equal(dummy.reset(), native.reset())
    rng = np.random.default_rng(0)
    differs = False
    for k in range(2100 // d):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = dummy.step(a)
        o2, r2, d2, i2 = native.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), k
        for x, y in zip(i1, i2, strict=True):
            assert x["a_applied"] == y["a_applied"]
            differs |= x["a_applied"] != np.float32(x["a_base"])
    assert differs  # the gate opened somewhere: the residual acted


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"error_gate": -1e-6}, r"error_gate must be a number with 0 <= error_gate <= 0\.001 m"),
        ({"error_gate": float("nan")}, "error_gate must be a number"),
        ({"error_gate": 2e-3}, "error_gate must be a number"),
        ({"error_gate": "1um"}, "error_gate must be a number"),
    ],
)
def test_bad_gate_raises_one_line_naming_the_field(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ResidualSpec("pid", **kw)


def test_gate_needs_a_base() -> None:
    with pytest.raises(ValueError, match="error_gate > 0 needs a base"):
        ResidualSpec("none", error_gate=GATE)


def test_gate_off_leaves_the_configuration_and_hash_unchanged_and_on_changes_them() -> None:
    plain = build_config("ppo", "DHC-Tracking-v1", "pid+ff:tuned", "randomized", 0)
    off = build_config(
        "ppo", "DHC-Tracking-v1", "pid+ff:tuned", "randomized", 0, overrides={"residual": {"error_gate": 0.0}}
    )
    on = build_config(
        "ppo", "DHC-Tracking-v1", "pid+ff:tuned", "randomized", 0, overrides={"residual": {"error_gate": GATE}}
    )
    assert off == plain and run_hash(off) == run_hash(plain) != run_hash(on)
    with pytest.raises(ValueError, match=r"residual\.error_gate"):
        build_config("ppo", "DHC-Tracking-v1", "pid", "randomized", 0, overrides={"residual": {"error_gate": 1.0}})
    assert ResidualSpec("pid").to_dict() == {k: v for k, v in ResidualSpec("pid", error_gate=0.0).to_dict().items()}
    assert "error_gate" not in ResidualSpec("pid").to_dict()
    assert ResidualSpec("pid", error_gate=GATE).to_dict()["error_gate"] == GATE


def test_a_gated_run_trains_native_equal_to_dummy_and_ships_its_gate(tmp_path, one_torch_thread, tiny_run) -> None:
    from dhc_bench.agents.loading import load_agent
    from dhc_bench.train.run import train

    over = tiny_run
    runs = {}
    for vec in ("native", "dummy"):
        o = {**over, "vec": vec, "residual": {"error_gate": GATE}}
        cfg = build_config("ppo", "DHC-Tracking-v1", "pid+ff:tuned", "randomized", 0, timesteps=256, overrides=o)
        runs[vec] = train(cfg, tmp_path / vec) / "agent"
    assert (runs["native"] / "policy.safetensors").read_bytes() == (runs["dummy"] / "policy.safetensors").read_bytes()
    agent = load_agent(runs["native"])
    assert agent.spec.error_gate == GATE
