"""Delay-aware observations: the action history and the frame stack of ResidualSpec.

The training wrapper, the vector env and the deployed agent build the same observation; the
history holds the actions in flight of the env's actuation delay; the options are off by default,
so that every shipped agent and configuration hash is what it was.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.loading import export_agent, load_agent, read_agent_json
from dhc_bench.agents.pid import PIDController
from dhc_bench.agents.residual import (
    ResidualAgent,
    ResidualSpec,
    make_base,
    make_residual_env,
    residual_obs_names,
    zero_init_residual,
)
from dhc_bench.eval.rollout import rollout
from dhc_bench.train.config import build_config, run_hash

ZOO = Path(__file__).resolve().parent.parent / "agents" / "zoo"
V1 = {"drift": "randomized", "delay": 2}


# the vector env equals DummyVecEnv with these options: tests/test_vector_training.py (_DELAY_AWARE)


@pytest.mark.parametrize(("d", "hist", "stack", "iba"), [(1, 2, 1, False), (3, 0, 3, True), (2, 3, 2, True)])
def test_residual_agent_sees_what_the_wrapper_shows(d, hist, stack, iba):
    """The deployed agent on the raw env builds the wrapper's observation exactly, decision by decision."""
    spec = ResidualSpec("pid", 0.05, d, iba, action_history=hist, frame_stack=stack)
    w = np.random.default_rng(1).normal(size=spec.obs_dim)

    def policy_fn(obs):  # float32, as an actor's output (the history shows the applied action)
        return np.tanh(0.3 * obs @ w)[:, None].astype(np.float32)

    env = make_residual_env("DHC-Tracking-v1", "pid", V1, 0.05, d, iba, None, hist, stack)
    obs, _ = env.reset(seed=0)
    seen_w = []
    for _ in range(300):
        seen_w.append(obs.copy())
        obs, *_ = env.step(policy_fn(obs[None])[0])
    seen_a = []

    def policy(obs, deterministic):
        seen_a.append(obs.copy())
        return policy_fn(obs)

    raw = gym.make("DHC-Tracking-v1", **V1)
    agent = ResidualAgent(PIDController(raw), policy, spec)
    o, _ = raw.reset(seed=0)
    for k in range(300 * d):
        a, _ = agent.predict(o, episode_start=np.array([k == 0]))
        o, *_ = raw.step(a)
    assert len(seen_a) == 300
    np.testing.assert_array_equal(np.concatenate(seen_a), np.stack(seen_w))
    assert np.std(np.stack(seen_w)[:, -1]) > 0


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_action_history_holds_the_actions_in_flight(delay):
    """With action_history = delay, the oldest entry times the scale is the action the next step applies."""
    scale = 0.05
    env = make_residual_env(
        "DHC-Tracking-v1", "pid", {"drift": "randomized", "delay": delay}, scale, action_history=delay
    )
    obs, _ = env.reset(seed=4)
    assert np.all(obs[8:] == 0.0)  # nothing in flight after a reset (the env's queue is zeros)
    rng = np.random.default_rng(0)
    applied = []
    for _ in range(50):
        oldest = float(obs[-1]) * scale
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        applied.append(info["a_applied"])
        # the env applies u = ACTION_SCALE a of the action given `delay` steps ago: the oldest in flight
        assert info["u"] == pytest.approx(dhc_env.ACTION_SCALE * oldest, rel=1e-6, abs=1e-15)
        # most recent first, in residual units (applied / scale)
        recent = applied[::-1][:delay] + [0.0] * max(0, delay - len(applied))
        np.testing.assert_allclose(obs[8:] * scale, recent, rtol=1e-6, atol=1e-9)
    assert max(abs(a) for a in applied) > 0.01


def test_frame_stack_repeats_the_first_frame_at_reset_and_shifts():
    env = make_residual_env("DHC-Tracking-v1", "pid", V1, frame_stack=3)
    plain = make_residual_env("DHC-Tracking-v1", "pid", V1)
    obs, _ = env.reset(seed=2)
    first, _ = plain.reset(seed=2)
    np.testing.assert_array_equal(obs, np.tile(first, 3))
    frames = [first]
    for _ in range(5):
        a = np.array([0.4], dtype=np.float32)
        obs, *_ = env.step(a)
        o, *_ = plain.step(a)
        frames.insert(0, o)
        np.testing.assert_array_equal(obs, np.concatenate((frames + [frames[-1]] * 3)[:3]))
    obs, _ = env.reset(seed=3)
    first, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs, np.tile(first, 3))  # a reset forgets the last episode


@pytest.mark.parametrize(("hist", "stack", "iba"), [(3, 1, False), (0, 3, True), (2, 2, False)])
def test_zero_init_residual_with_options_equals_base_exactly(one_torch_thread, hist, stack, iba):
    from stable_baselines3 import PPO

    env = make_residual_env(
        "DHC-Tracking-v1", "pid", V1, include_base_action=iba, action_history=hist, frame_stack=stack
    )
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu")
    zero_init_residual(model)
    spec = ResidualSpec("pid", 0.05, 1, iba, action_history=hist, frame_stack=stack)
    kwargs = {"drift": "warmup", "delay": 2}
    ep_res = rollout(lambda e: ResidualAgent.from_sb3(model, make_base("pid", e), spec), "DHC-Tracking-v1", 3, kwargs)
    ep_base = rollout(PIDController, "DHC-Tracking-v1", 3, kwargs)
    assert len(ep_res.column("u")) >= 2000 and np.abs(ep_base.column("u")).max() > 0
    np.testing.assert_array_equal(ep_res.column("u"), ep_base.column("u"))
    np.testing.assert_array_equal(ep_res.column("x"), ep_base.column("x"))


def test_export_load_round_trip_with_options_equals_sb3(one_torch_thread, tmp_path):
    from stable_baselines3 import PPO

    spec = ResidualSpec("pid", 0.05, 2, True, action_history=2, frame_stack=3)
    env = make_residual_env("DHC-Tracking-v1", "pid", V1, 0.05, 2, True, None, 2, 3)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu")
    export_agent(model, tmp_path / "agent", spec, "ppo")
    meta = json.loads((tmp_path / "agent" / "agent.json").read_text())
    assert meta["obs_dim"] == 29 and meta["residual"]["action_history"] == 2 and meta["residual"]["frame_stack"] == 3
    assert meta["obs_names"][-3:] == ["base_action_t-2", "action_t-1", "action_t-2"]
    agent = load_agent(tmp_path / "agent")
    assert agent.spec == spec
    obs = np.random.default_rng(0).normal(size=(40, 29)).astype(np.float32)
    np.testing.assert_array_equal(agent.policy(obs), model.predict(obs, deterministic=True)[0])
    # a history that does not match the network is refused, naming the field
    meta["residual"]["action_history"] = 1
    (tmp_path / "agent" / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"obs_dim.*action_history=1"):
        read_agent_json(tmp_path / "agent")


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"action_history": -1}, r"0 <= action_history <= 50"),
        ({"action_history": 51}, r"0 <= action_history <= 50"),
        ({"action_history": 1.5}, r"action_history"),
        ({"frame_stack": 0}, r"1 <= frame_stack <= 16"),
        ({"frame_stack": True}, r"frame_stack"),
    ],
)
def test_bad_options_raise_one_line_naming_the_field(kw, match):
    with pytest.raises(ValueError, match=match) as err:
        ResidualSpec("pid", **kw)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("action_history", 60, r"field 'residual.action_history' must be an integer in \[0, 50\]"),
        ("frame_stack", 0, r"field 'residual.frame_stack' must be an integer in \[1, 16\]"),
        ("frame_stack", "3", r"field 'residual.frame_stack'"),
    ],
)
def test_config_schema_checks_the_options(key, value, match):
    with pytest.raises(ValueError, match=match) as err:
        build_config("ppo", "DHC-Tracking-v1", "pid", "random", 0, overrides={"residual": {key: value}})
    assert "\n" not in str(err.value)


def test_options_off_leave_configurations_and_hashes_unchanged():
    plain = build_config("ppo", "DHC-Tracking-v1", "pid", "random", 0)
    assert "action_history" not in plain["residual"] and "frame_stack" not in plain["residual"]
    assert run_hash(plain)[:8] == "b2e1a224"  # main's hash of the shipped configuration
    off = build_config(
        "ppo", "DHC-Tracking-v1", "pid", "random", 0, overrides={"residual": {"action_history": 0, "frame_stack": 1}}
    )
    assert run_hash(off) == run_hash(plain)  # "off" spelled out is the same run
    on = build_config("ppo", "DHC-Tracking-v1", "pid", "random", 0, overrides={"residual": {"action_history": 2}})
    assert run_hash(on) != run_hash(plain) and on["residual"]["action_history"] == 2


def test_shipped_agents_keep_their_run_hash_and_load_unchanged():
    """The zoo's v1 agents: their configuration rebuilt from the sweep file has the hash they record."""
    from dhc_bench.train.sweep_plan import load_sweep, plan_runs

    sweep = Path(__file__).resolve().parent.parent / "train" / "sweeps" / "agents_v1.yml"
    plans = {(p.spec, p.seed): p for p in plan_runs(load_sweep(sweep), "runs")}
    folders = sorted(ZOO.glob("ppo-residual-pid-v1_s*")) + sorted(ZOO.glob("ppo-plain-v1_s*"))
    assert len(folders) >= 10
    for folder in folders:
        meta = json.loads((folder / "agent.json").read_text())
        name, seed = folder.name.rsplit("_s", 1)
        assert plans[(name, int(seed))].run_hash == meta["training"]["run_hash"], folder.name
    for folder in sorted(p for p in ZOO.iterdir() if p.is_dir()):
        meta = json.loads((folder / "agent.json").read_text())
        agent = load_agent(folder)
        assert agent.spec.action_history == 0 and agent.spec.frame_stack == 1
        assert agent.spec.to_dict() == {"base_kwargs": {}, **meta["residual"]}  # a re-export writes the same block
        assert agent.spec.obs_dim == meta["obs_dim"] in (8, 9)
        assert list(residual_obs_names(agent.spec.include_base_action)) == meta.get("obs_names", meta["obs_names"])


# ----- the recurrent policy: RecurrentPPO exported pickle-free -----------------------------------
def _recurrent_model(env, seed=0):
    import torch
    from sb3_contrib import RecurrentPPO

    kw = {"net_arch": [16], "lstm_hidden_size": 8}
    model = RecurrentPPO("MlpLstmPolicy", env, n_steps=32, batch_size=32, policy_kwargs=kw, seed=seed, device="cpu")
    gen = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():  # actor weights of order 1: actions far from 0 and from each other
        for module in (model.policy.lstm_actor, model.policy.mlp_extractor.policy_net, model.policy.action_net):
            for p in module.parameters():
                p.copy_(0.5 * torch.randn(p.shape, generator=gen))
    return model


def test_recurrent_export_equals_sb3_on_a_rollout(one_torch_thread, tmp_path):
    pytest.importorskip("sb3_contrib")
    spec = ResidualSpec("pid", 0.05, 2, True, action_history=1)
    env = make_residual_env("DHC-Tracking-v1", "pid", V1, 0.05, 2, True, None, 1)
    model = _recurrent_model(env)
    export_agent(model, tmp_path / "agent", spec, "recurrent-ppo", {"env_id": "DHC-Tracking-v1"})
    meta = json.loads((tmp_path / "agent" / "agent.json").read_text())
    assert meta["architecture"] == {
        "type": "lstm",
        "lstm_hidden_size": 8,
        "lstm_layers": 1,
        "layer_sizes": [8, 16, 1],
        "activation": "tanh",
        "output": "clip",
    }
    kwargs = {"drift": "wear", "delay": 2}
    ep_sb3 = rollout(lambda e: ResidualAgent.from_sb3(model, make_base("pid", e), spec), "DHC-Tracking-v1", 5, kwargs)
    ep_exp = rollout(lambda e: load_agent(tmp_path / "agent", e), "DHC-Tracking-v1", 5, kwargs)
    u_sb3, u_exp = ep_sb3.column("u"), ep_exp.column("u")
    assert len(u_sb3) >= 2000
    np.testing.assert_array_equal(u_exp, u_sb3)
    # the residual is not zero: the comparison is not between two copies of the base
    ep_base = rollout(PIDController, "DHC-Tracking-v1", 5, kwargs)
    assert np.abs(u_sb3 - ep_base.column("u")).max() > 1e-7
    # the actor itself, step by step on a batch with episode starts, against SB3's predict
    actor = load_agent(tmp_path / "agent").policy
    rng = np.random.default_rng(0)
    state_sb3, state_exp = None, actor.initial_state(3)
    for k in range(30):
        obs = rng.normal(size=(3, spec.obs_dim)).astype(np.float32)
        starts = np.array([k == 0, k % 7 == 0, False])
        a_sb3, state_sb3 = model.predict(obs, state=state_sb3, episode_start=starts, deterministic=True)
        state_exp = tuple(np.where(starts[None, :, None], 0.0, s).astype(np.float32) for s in state_exp)
        a_exp, state_exp = actor.step(obs, state_exp)
        np.testing.assert_array_equal(a_exp, a_sb3)
        np.testing.assert_array_equal(state_exp[0], state_sb3[0])


def test_recurrent_agent_carries_its_state_in_predict(one_torch_thread, tmp_path):
    pytest.importorskip("sb3_contrib")
    spec = ResidualSpec("none", 0.2)  # no base: the action is the policy's alone (a base has a state of its own)
    model = _recurrent_model(make_residual_env("DHC-Tracking-v1", "none", V1, 0.2))
    export_agent(model, tmp_path / "agent", spec, "recurrent-ppo")
    agent = load_agent(tmp_path / "agent")
    obs = np.random.default_rng(0).normal(size=(2, 8)).astype(np.float32)
    a0, s0 = agent.predict(obs, episode_start=np.array([True, True]))
    assert s0[0].shape == (1, 2, 8) and np.abs(s0[0]).max() > 0
    a1, s1 = agent.predict(obs, episode_start=np.array([False, False]))
    assert not np.array_equal(s1[0], s0[0])  # the state advances
    # handing back an earlier state replays from it
    a1_again, _ = agent.predict(obs, state=s0, episode_start=np.array([False, False]))
    np.testing.assert_array_equal(a1_again, a1)
    # an episode start forgets it: the first action again
    a_start, _ = agent.predict(obs, episode_start=np.array([True, False]))
    assert a_start[0, 0] == a0[0, 0]
    # a recurrent agent.json that claims another algorithm is refused naming the field
    meta = json.loads((tmp_path / "agent" / "agent.json").read_text())
    meta["algo"] = "ppo"
    (tmp_path / "agent" / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"field 'architecture.type' is 'lstm', but algo is 'ppo'"):
        read_agent_json(tmp_path / "agent")


def test_recurrent_ppo_trains_and_ships(one_torch_thread, tmp_path):
    pytest.importorskip("sb3_contrib")
    from dhc_bench.train.run import train

    over = {
        "eval": {"seeds": [0], "scenarios": ["wear"], "freq": 0, "env_kwargs": {"delay": 2}},
        "env_kwargs": {"delay": 2},
        "residual": {"action_history": 2},
        "progress_bar": False,
        "checkpoint_freq": 0,
        "n_envs": 2,
        "model": {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"lstm_hidden_size": 4}},
    }
    cfg = build_config("recurrent-ppo", "DHC-Tracking-v1", "pid", "randomized", 0, timesteps=64, overrides=over)
    run = train(cfg, tmp_path)
    agent = load_agent(run / "agent")
    assert agent.recurrent and agent.metadata["algo"] == "recurrent-ppo" and agent.spec.action_history == 2
    rows = json.loads((run / "eval_final.json").read_text())
    assert len(rows) == 1 and rows[0]["iae"] > 0
    with pytest.raises(ValueError, match=r"field 'model.policy_kwargs.n_lstm_layers'"):
        build_config(
            "recurrent-ppo",
            "DHC-Tracking-v1",
            "pid",
            "random",
            0,
            overrides={"model": {"policy_kwargs": {"n_lstm_layers": 9}}},
        )
