"""Residual wrapper, residual agent, zero initialization and safe model files."""

from __future__ import annotations

import json
import math
import pickle
import shutil

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.adaptive_servo import AdaptiveServoController
from dhc_bench.agents.base import PlantModel
from dhc_bench.agents.feedforward import FeedforwardController
from dhc_bench.agents.loading import MLPActor, actor_of, export_agent, load_actor, load_agent, read_agent_json
from dhc_bench.agents.pid import PIDController
from dhc_bench.agents.residual import (
    DEFAULT_SCALES,
    ResidualAgent,
    ResidualSpec,
    ResidualWrapper,
    make_base,
    make_residual_env,
    zero_init_residual,
)
from dhc_bench.agents.safetensors import read_safetensors, write_safetensors
from dhc_bench.eval.rollout import rollout

BASE_CLASSES = {
    "pid": PIDController,
    "adaptive": AdaptiveController,
    "pid+ff:tuned": lambda env: FeedforwardController(env, tuned=True),
    "adaptive:v1": AdaptiveServoController,
    "adaptive:v1:tuned": lambda env: AdaptiveServoController(env, tuned=True),
}
NOMINAL = PlantModel(dhc_env.CylinderParams(), dhc_env.LuGreParams(), 1e-3)


def _model(algo: str, env: gym.Env, hidden: int = 16):
    from stable_baselines3 import PPO, SAC, TD3

    kw = {"policy_kwargs": {"net_arch": [hidden, hidden]}, "seed": 0, "device": "cpu"}
    if algo == "ppo":
        return PPO("MlpPolicy", env, n_steps=64, batch_size=64, **kw)
    if algo == "sac":
        return SAC("MlpPolicy", env, buffer_size=1000, **kw)
    return TD3("MlpPolicy", env, buffer_size=1000, **kw)


def _randomize_actor(model, seed: int = 1) -> None:
    """Give the actor weights of order 1 so that its actions are far from 0 and from each other."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    actor = model.policy if hasattr(model.policy, "action_net") else model.policy.actor
    with torch.no_grad():
        for p in actor.parameters():
            p.copy_(0.5 * torch.randn(p.shape, generator=gen))


class ConstantBase:
    """A stateless base with a fixed action; counts its calls and resets."""

    def __init__(self, value: float) -> None:
        self.value = value
        self.calls = 0
        self.resets = 0
        self.starts = 0

    def reset(self) -> None:
        self.resets += 1

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if episode_start is not None and np.any(episode_start):
            self.starts += 1
        return np.full(1, self.value, dtype=np.float32), None


# ----- zero initialization: the untrained agent is its base ------------------------------------
@pytest.mark.parametrize("base", ["pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned"])
def test_untrained_residual_agent_equals_base_exactly(one_torch_thread, env_id, base):
    model = _model("ppo", make_residual_env("DHC-Tracking-v0", base, {"drift": "random"}))
    zero_init_residual(model)
    spec = ResidualSpec(base, DEFAULT_SCALES[base])
    kwargs = {"drift": "warmup"}
    ep_res = rollout(lambda env: ResidualAgent.from_sb3(model, make_base(base, env), spec), env_id, 3, kwargs)
    ep_base = rollout(BASE_CLASSES[base], env_id, 3, kwargs)
    u_res, u_base = ep_res.column("u"), ep_base.column("u")
    assert len(u_res) >= 2000
    assert np.abs(u_base).max() > 0  # the comparison is not between two zero signals
    np.testing.assert_array_equal(u_res, u_base)
    np.testing.assert_array_equal(ep_res.column("x"), ep_base.column("x"))


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_zero_init_gives_exactly_zero_deterministic_action(one_torch_thread, algo):
    env = make_residual_env("DHC-Step-v0", "pid", include_base_action=True)
    model = _model(algo, env)
    obs = np.random.default_rng(0).normal(0, 3, size=(50, 9)).astype(np.float32)
    assert np.abs(model.predict(obs, deterministic=True)[0]).max() > 0  # SB3's own init is not zero
    zero_init_residual(model)
    a, _ = model.predict(obs, deterministic=True)
    assert np.all(a == 0.0)
    if algo == "td3":  # the target actor starts equal to the actor
        import torch

        with torch.no_grad():
            assert torch.all(model.policy.actor_target(torch.as_tensor(obs)) == 0)


@pytest.mark.parametrize("base", ["pid", "adaptive"])
def test_wrapper_with_zero_residual_reproduces_the_base(env_id, base):
    env = make_residual_env(env_id, base, {"drift": "wear"}, decision_period=3)
    env.reset(seed=5)
    ks, us = [], []
    while True:
        _, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        ks.append(round(info["t"] / 1e-3))
        us.append(info["u"])
        if term or trunc:
            break
    ep = rollout(BASE_CLASSES[base], env_id, 5, {"drift": "wear"})
    ref = dict(zip(np.round(ep.column("t") / 1e-3).astype(int).tolist(), ep.column("u").tolist(), strict=True))
    # the wrapper returns the info of the last env step of each period: k = 3, 6, ..., 1998, 2000
    assert ks == [*range(3, 2000, 3), 2000]
    assert us == [ref[k] for k in ks]


# ----- scale and clipping ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("a_base", "scale", "a_res", "applied"),
    [
        (0.02, 0.05, 1.0, 0.07),
        (0.02, 0.05, -1.0, -0.03),
        (0.02, 0.05, 3.0, 0.07),  # the residual is clipped to [-1, 1] before scaling
        (0.9, 0.5, 1.0, 1.0),  # the sum is clipped to the env's [-1, 1]
        (-0.9, 0.5, -1.0, -1.0),
        (0.9, 0.5, -1.0, 0.4),
    ],
)
def test_applied_action_is_clipped_sum(a_base, scale, a_res, applied):
    env = ResidualWrapper(gym.make("DHC-Step-v0"), base=lambda e: ConstantBase(a_base), scale=scale)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([a_res], dtype=np.float32))
    assert info["a_applied"] == pytest.approx(applied, abs=1e-7)
    assert info["u"] == pytest.approx(dhc_env.ACTION_SCALE * applied, rel=1e-6)
    assert info["a_base"] == pytest.approx(a_base, abs=1e-7)


def test_plain_rl_applies_scaled_residual():
    env = make_residual_env("DHC-Step-v0", "none")
    assert env.scale == DEFAULT_SCALES["none"]
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert info["a_base"] == 0.0
    assert info["u"] == pytest.approx(dhc_env.ACTION_SCALE * 0.5 * DEFAULT_SCALES["none"], rel=1e-6)
    env1 = make_residual_env("DHC-Step-v0", "none", scale=1.0)
    env1.reset(seed=0)
    assert env1.step(np.array([0.5], dtype=np.float32))[4]["u"] == pytest.approx(0.5 * dhc_env.ACTION_SCALE)


def test_default_scales_bound_the_residual_relative_to_the_bases():
    assert DEFAULT_SCALES["pid"] == 0.05 and DEFAULT_SCALES["adaptive"] == 0.005
    assert make_residual_env("DHC-Step-v0", "pid").scale == 0.05
    assert make_residual_env("DHC-Step-v0", "adaptive").scale == 0.005


@pytest.mark.parametrize("bad", [0, 0.0, -0.05, 1.5, math.nan, math.inf, "0.05", True, None])
def test_bad_scale_raises_naming_scale(bad):
    with pytest.raises(ValueError, match="scale"):
        ResidualSpec("pid", bad)
    if bad is not None:  # None means the default in the wrapper
        with pytest.raises(ValueError, match="scale"):
            make_residual_env("DHC-Step-v0", "pid", scale=bad)


@pytest.mark.parametrize("bad", [0, -1, 1.5, 2.0, True, "2"])
def test_bad_decision_period_raises_naming_it(bad):
    with pytest.raises(ValueError, match="decision_period"):
        make_residual_env("DHC-Step-v0", "pid", decision_period=bad)
    with pytest.raises(ValueError, match="decision_period"):
        ResidualSpec("pid", 0.05, bad)


@pytest.mark.parametrize("bad", ["lqr", "PID", "", 3])
def test_unknown_base_raises_naming_base(bad):
    with pytest.raises(ValueError, match="base"):
        make_residual_env("DHC-Step-v0", bad)
    with pytest.raises(ValueError, match="base"):
        ResidualSpec(bad)


def test_base_action_observation_needs_a_base():
    with pytest.raises(ValueError, match="include_base_action"):
        make_residual_env("DHC-Step-v0", "none", include_base_action=True)
    with pytest.raises(ValueError, match="include_base_action"):
        ResidualSpec("none", 0.2, 1, True)


# ----- decision period -------------------------------------------------------------------------
def test_decision_period_holds_residual_and_sums_rewards():
    d, scale = 4, 0.05
    res = [0.3, -0.7, 1.0]
    env = make_residual_env("DHC-Ramp-v0", "pid", {"drift": "warmup"}, scale=scale, decision_period=d)
    env.reset(seed=0)
    out = [env.step(np.array([a], dtype=np.float32)) for a in res]
    # the same by hand: PID every step, residual held for d steps, rewards summed
    raw = gym.make("DHC-Ramp-v0", drift="warmup")
    obs, _ = raw.reset(seed=0)
    pid = PIDController(raw)
    start = True
    for j, a in enumerate(res):
        total, a = 0.0, float(np.float32(a))  # the agent's action is float32
        for _ in range(d):
            a_base, _ = pid.predict(obs, episode_start=np.array([start]))
            start = False
            applied = np.float32(np.clip(float(a_base[0]) + scale * a, -1.0, 1.0))  # float64 sum, float32 action
            obs, r, _, _, info = raw.step(np.array([applied]))
            total += r
        assert out[j][1] == pytest.approx(total, rel=1e-12)
        np.testing.assert_array_equal(out[j][0], obs)
        assert out[j][4]["t"] == pytest.approx(info["t"]) == pytest.approx((j + 1) * d * 1e-3)
        assert out[j][4]["env_steps"] == d
        assert out[j][4]["u"] == info["u"]


def test_base_runs_every_step_and_resets_on_every_reset():
    box = {}

    def factory(env):
        box["base"] = ConstantBase(0.01)
        return box["base"]

    env = ResidualWrapper(gym.make("DHC-Step-v0"), base=factory, decision_period=5)
    for episode in range(2):
        env.reset(seed=episode)
        for _ in range(3):
            env.step(np.zeros(1, dtype=np.float32))
    base = box["base"]
    assert base.resets == 2 and base.starts == 2
    assert base.calls == 2 * (1 + 3 * 5)  # one call per env observation


def test_episode_ending_inside_a_decision_period_ends_the_step():
    env = make_residual_env("DHC-Step-v0", "pid", decision_period=3)
    env.reset(seed=0)
    n_steps, info, trunc = 0, {}, False
    while not trunc:
        _, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        assert not term
        n_steps += 1
    assert n_steps == math.ceil(2000 / 3)
    assert info["env_steps"] == 2000 - 3 * (n_steps - 1) == 2
    assert info["t"] == pytest.approx(2.0)


def test_residual_agent_matches_wrapper_with_decision_period_and_base_action():
    """The agent on the raw env sees and does exactly what the policy sees and does in the wrapper."""
    d, spec = 3, ResidualSpec("pid", 0.05, 3, True)

    def policy_fn(obs):  # a deterministic function of the observation, far from 0
        return np.tanh(obs[:, [0]] - 0.5 * obs[:, [8]] + 0.3)

    env = make_residual_env("DHC-Triangle-v0", "pid", {"drift": "wear"}, 0.05, d, True)
    obs, _ = env.reset(seed=0)
    seen_w, u_w = [], []
    for _ in range(40):
        seen_w.append(obs.copy())
        obs, _, _, _, _ = env.step(policy_fn(obs[None])[0].astype(np.float32))
    seen_a = []

    def policy(obs, deterministic):
        seen_a.append(obs.copy())
        return policy_fn(obs)

    raw = gym.make("DHC-Triangle-v0", drift="wear")
    agent = ResidualAgent(PIDController(raw), policy, spec)
    o, _ = raw.reset(seed=0)
    start = True
    for _ in range(40 * d):
        a, _ = agent.predict(o, episode_start=np.array([start]))
        start = False
        o, _, _, _, info = raw.step(a)
        u_w.append(info["u"])
    assert len(seen_a) == 40  # the policy is queried once per decision period
    np.testing.assert_array_equal(np.concatenate(seen_a), np.stack(seen_w))
    np.testing.assert_array_equal(o, obs[:8])
    # the base-action entry is the PID's action for that observation, over the scale
    pid = PIDController(raw)
    first, _ = pid.predict(seen_w[0][:8], episode_start=np.array([True]))
    assert seen_w[0][8] == pytest.approx(float(first[0]) / 0.05, rel=1e-6)
    assert abs(seen_w[-1][8]) > 0


def test_residual_agent_resets_on_episode_start_and_handles_batches():
    spec = ResidualSpec("pid", 0.05, 3)
    calls = []

    def policy(obs, deterministic):
        calls.append(len(obs))
        return np.full((len(obs), 1), 0.5)

    agent = ResidualAgent(PIDController(NOMINAL), policy, spec)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2, 8)).astype(np.float32)
    single = ResidualAgent(PIDController(NOMINAL), lambda o, d: np.full((len(o), 1), 0.5), spec)
    a_batch, _ = agent.predict(obs, episode_start=np.array([True, True]))
    a0, _ = single.predict(obs[0], episode_start=np.array([True]))
    assert a_batch.shape == (2, 1) and a_batch.dtype == np.float32
    assert a_batch[0, 0] == a0[0] != PIDController(NOMINAL).predict(obs[0])[0][0]
    agent.predict(obs, episode_start=np.array([False, True]))  # row 1 restarts its decision clock
    assert calls == [2, 1]
    agent.predict(obs, episode_start=np.array([False, False]))  # clocks at 2 and 1: nobody is due
    assert calls == [2, 1]
    agent.predict(obs, episode_start=np.array([False, False]))  # row 0 reaches its period (3)
    assert calls == [2, 1, 1]
    with pytest.raises(ValueError, match="observation"):
        agent.predict(np.zeros(9, dtype=np.float32))


# ----- safe export and load --------------------------------------------------------------------
@pytest.mark.parametrize(
    ("algo", "include_base_action"), [("ppo", False), ("ppo", True), ("sac", True), ("td3", False)]
)
def test_export_load_round_trip_equals_sb3(one_torch_thread, tmp_path, algo, include_base_action):
    spec = ResidualSpec("pid", 0.05, 2, include_base_action)
    env = make_residual_env("DHC-Tracking-v0", "pid", {"drift": "random"}, 0.05, 2, include_base_action)
    model = _model(algo, env)
    _randomize_actor(model)
    folder = export_agent(model, tmp_path / "agent", spec, algo, {"seed": 0})
    actor, meta = load_actor(folder)
    assert meta["spec"] == spec and meta["algo"] == algo
    obs = np.random.default_rng(1).normal(0, 2, size=(256, spec.obs_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    got = actor(obs)
    assert got.dtype == expected.dtype
    np.testing.assert_array_equal(got, expected)
    assert np.std(expected) > 0.1  # not a trivially constant or saturated actor
    # the loaded agent acts like the SB3 model behind the same base, step by step
    ep_loaded = rollout(lambda e: load_agent(folder, e), "DHC-Step-v0", 0, {"drift": "warmup"}, max_steps=300)
    ep_sb3 = rollout(
        lambda e: ResidualAgent.from_sb3(model, make_base("pid", e), spec),
        "DHC-Step-v0",
        0,
        {"drift": "warmup"},
        max_steps=300,
    )
    np.testing.assert_array_equal(ep_loaded.column("u"), ep_sb3.column("u"))


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_actor_snapshot_equals_sb3_and_leaves_torch_rng_alone(one_torch_thread, algo):
    """Training evaluates through ``actor_of``: it must act as SB3's predict and not perturb training's RNG."""
    import torch

    spec = ResidualSpec("pid", 0.05, 1, False)
    env = make_residual_env("DHC-Tracking-v0", "pid", {"drift": "random"}, 0.05, 1, False)
    model = _model(algo, env)
    _randomize_actor(model)
    state = torch.get_rng_state()
    actor = actor_of(model)
    assert torch.equal(torch.get_rng_state(), state)
    obs = np.random.default_rng(2).normal(0, 2, size=(128, spec.obs_dim)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actor(obs), expected)
    before = actor(obs)
    _randomize_actor(model, seed=3)  # a snapshot: later training does not reach it
    np.testing.assert_array_equal(actor(obs), before)
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], before)


@pytest.fixture
def exported(tmp_path, one_torch_thread):
    spec = ResidualSpec("adaptive", 0.02, 1, True)
    model = _model("ppo", make_residual_env("DHC-Step-v0", "adaptive", include_base_action=True))
    _randomize_actor(model)
    return export_agent(model, tmp_path / "agent", spec, "ppo"), model


def test_loading_never_unpickles(exported, monkeypatch):
    import torch

    folder, _ = exported

    def forbidden(*args, **kwargs):
        raise AssertionError("the loader must not unpickle")

    for name in ("load", "loads", "Unpickler"):
        monkeypatch.setattr(pickle, name, forbidden)
    monkeypatch.setattr(torch, "load", forbidden)
    agent = load_agent(folder)
    obs = np.zeros(8, dtype=np.float32)
    obs[0] = 1.0
    a, _ = agent.predict(obs, episode_start=np.array([True]))
    assert isinstance(agent.base, AdaptiveController)
    assert agent.metadata["residual"]["base"] == "adaptive"
    assert np.isfinite(a).all()
    # the folder holds no pickle: JSON and a safetensors file (length-prefixed JSON header + raw data)
    assert sorted(p.name for p in folder.iterdir()) == ["agent.json", "policy.safetensors"]
    raw = (folder / "policy.safetensors").read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8 : 8 + n])
    assert header["layers.0.weight"]["dtype"] == "F32"


def test_safetensors_round_trip_and_corruption(tmp_path):
    rng = np.random.default_rng(0)
    t = {"b": rng.normal(size=(3,)).astype(np.float32), "a": rng.normal(size=(2, 5)).astype(np.float32)}
    write_safetensors(tmp_path / "x.safetensors", t, {"k": "v"})
    got, meta = read_safetensors(tmp_path / "x.safetensors")
    assert meta == {"k": "v"}
    for k in t:
        np.testing.assert_array_equal(got[k], t[k])
    raw = (tmp_path / "x.safetensors").read_bytes()
    (tmp_path / "cut.safetensors").write_bytes(raw[:-4])
    with pytest.raises(ValueError, match="data_offsets"):
        read_safetensors(tmp_path / "cut.safetensors")
    (tmp_path / "short.safetensors").write_bytes(b"\x01\x02")
    with pytest.raises(ValueError, match="safetensors"):
        read_safetensors(tmp_path / "short.safetensors")


def _mutate(meta, path, value):
    node = meta
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("format",), "something-else", "format"),
        (("format_version",), 2, "format_version"),
        (("algo",), "dqn", "algo"),
        (("architecture", "activation"), "sigmoid", "architecture.activation"),
        (("architecture", "output"), "softmax", "architecture.output"),
        (("architecture", "type"), "cnn", "architecture.type"),
        (("architecture", "layer_sizes"), [9, 16, 1], "architecture.layer_sizes"),
        (("architecture", "layer_sizes"), [9, 16, 0, 1], "architecture.layer_sizes"),
        (("architecture", "layer_sizes"), "9,16,16,1", "architecture.layer_sizes"),
        (("architecture",), KeyError, "architecture"),
        (("obs_dim",), 8, "obs_dim"),
        (("action_dim",), 2, "action_dim"),
        (("residual", "base"), "lqr", "base"),
        (("residual", "scale"), 2.0, "scale"),
        (("residual", "scale"), KeyError, "residual.scale"),
        (("residual", "decision_period"), 0, "decision_period"),
        (("residual", "include_base_action"), "yes", "include_base_action"),
        (("residual", "base_kwargs"), {"tuning": "Z"}, "base_kwargs"),
        (("residual", "extra"), 1, "residual.extra"),
        (("weights",), KeyError, "weights"),
        (("weights", "file"), "../policy.safetensors", "weights.file"),
        (("weights", "file"), "other.safetensors", "weights.file"),
        (("weights", "sha256"), "0" * 64, "weights.sha256"),
    ],
)
def test_bad_agent_json_raises_naming_the_field(exported, path, value, field):
    folder, _ = exported
    meta = json.loads((folder / "agent.json").read_text())
    _mutate(meta, path, value)
    (folder / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=field.replace(".", r"\.").replace("[", r"\[")):
        load_agent(folder)


def test_weights_not_matching_the_architecture_raise(exported, tmp_path):
    folder, _ = exported
    tensors, _ = read_safetensors(folder / "policy.safetensors")
    tensors["layers.0.weight"] = tensors["layers.0.weight"][:, :5]
    write_safetensors(folder / "policy.safetensors", tensors)
    meta = json.loads((folder / "agent.json").read_text())
    import hashlib

    meta["weights"]["sha256"] = hashlib.sha256((folder / "policy.safetensors").read_bytes()).hexdigest()
    (folder / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"layers\.0\.weight"):
        load_agent(folder)
    shutil.rmtree(folder)
    with pytest.raises(ValueError, match=r"agent\.json"):
        read_agent_json(folder)


def test_mlp_actor_rejects_bad_input():
    w = {"layers.0.weight": np.zeros((1, 8), np.float32), "layers.0.bias": np.zeros(1, np.float32)}
    actor = MLPActor([8, 1], "tanh", "clip", w)
    assert actor(np.ones((3, 8), np.float32)).shape == (3, 1)
    with pytest.raises(ValueError, match="obs"):
        actor(np.ones((3, 9), np.float32))
    with pytest.raises(ValueError, match="activation"):
        MLPActor([8, 1], "sigmoid", "clip", w)
