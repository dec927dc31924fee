"""Reward shaping of residual training (train/shaping.py): the prices, the log-cost reward, and that they train."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from dhc_bench.agents.residual import make_residual_env
from dhc_bench.train.run import build_config, train
from dhc_bench.train.shaping import LogCostReward, RelativeCostReward, ResidualPenalty


def _venv(n: int = 3, decision_period: int = 1) -> DummyVecEnv:
    return DummyVecEnv(
        [lambda: make_residual_env("DHC-Step-v0", "pid", decision_period=decision_period) for _ in range(n)]
    )


@pytest.mark.parametrize("d", [1, 3])
def test_penalty_charges_c_times_residual_squared_per_held_step(d: int) -> None:
    plain, shaped = _venv(decision_period=d), ResidualPenalty(_venv(decision_period=d), 0.5, d)
    plain.seed(0)
    shaped.seed(0)
    plain.reset()
    shaped.reset()
    a = np.array([[0.2], [-1.0], [3.0]], dtype=np.float32)  # the last is clipped to 1, as the env clips it
    for _ in range(4):
        _, r0, _, info = plain.step(a)
        _, r1, _, _ = shaped.step(a)
        steps = np.array([i["env_steps"] for i in info])
        held = np.clip(a.astype(np.float64)[:, 0], -1.0, 1.0)  # 0.2 as float32, -1, 1
        assert np.allclose(r0.astype(np.float64) - r1, 0.5 * held**2 * steps, rtol=0, atol=1e-12)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_penalty_must_be_finite_and_non_negative(bad: float) -> None:
    with pytest.raises(ValueError, match="action_penalty must be a finite number >= 0"):
        ResidualPenalty(_venv(1), bad)


def test_config_refuses_a_penalty_out_of_range() -> None:
    with pytest.raises(ValueError, match=r"residual\.action_penalty"):
        build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"action_penalty": -1}})


@pytest.mark.parametrize("key", ["action_penalty", "rate_penalty"])
def test_a_price_changes_the_run_and_stays_identical_across_vec_engines(
    tmp_path, one_torch_thread, tiny_run, key
) -> None:
    over = tiny_run
    runs = {}
    for vec, price in (("native", 0.05), ("dummy", 0.05), ("native", 0.0)):
        o = {**over, "vec": vec, "residual": {key: price}}
        cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides=o)
        runs[(vec, price)] = train(cfg, tmp_path / f"{vec}{price}") / "agent" / "policy.safetensors"
    assert runs[("native", 0.05)].read_bytes() == runs[("dummy", 0.05)].read_bytes()
    assert runs[("native", 0.05)].read_bytes() != runs[("native", 0.0)].read_bytes()


def test_rate_penalty_charges_the_squared_change_once_per_decision_from_zero_at_each_episode_start() -> None:
    d = 3
    plain, shaped = _venv(decision_period=d), ResidualPenalty(_venv(decision_period=d), 0.0, d, rate_penalty=0.7)
    plain.seed(0)
    shaped.seed(0)
    plain.reset()
    shaped.reset()
    sequence = [[0.5, -1.0, 2.0], [0.25, 1.0, -0.5], [0.25, 0.0, -0.5]]  # 2.0 is clipped to 1, as the env clips it
    previous = np.zeros(3)
    for row in sequence:
        a = np.array(row, dtype=np.float32).reshape(3, 1)
        _, r0, _, _ = plain.step(a)
        _, r1, _, _ = shaped.step(a)
        held = np.clip(a.astype(np.float64)[:, 0], -1.0, 1.0)
        assert np.allclose(r0.astype(np.float64) - r1, 0.7 * (held - previous) ** 2, rtol=0, atol=1e-12)
        previous = held


def test_rate_penalty_restarts_from_zero_after_an_episode_ends() -> None:
    env = ResidualPenalty(
        DummyVecEnv([lambda: make_residual_env("DHC-Step-v0", "pid", decision_period=500)]), 0.0, 500, 1.0
    )
    ref = DummyVecEnv([lambda: make_residual_env("DHC-Step-v0", "pid", decision_period=500)])
    env.seed(1)
    ref.seed(1)
    env.reset()
    ref.reset()
    a = np.array([[0.5]], dtype=np.float32)
    charged = []
    for _ in range(6):  # a 2-s episode is 4 decisions of 500 steps; the 5th decision starts a new one
        _, r0, done0, _ = ref.step(a)
        _, r1, done1, _ = env.step(a)
        assert done0[0] == done1[0]
        charged.append(float(r0[0]) - float(r1[0]))
    # the first decision of each episode is charged 1.0 * 0.5**2; a held residual costs nothing
    assert charged == pytest.approx([0.25, 0.0, 0.0, 0.0, 0.25, 0.0], abs=1e-9)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_rate_penalty_must_be_finite_and_non_negative(bad: float) -> None:
    with pytest.raises(ValueError, match="rate_penalty must be a finite number >= 0"):
        ResidualPenalty(_venv(1), 0.0, rate_penalty=bad)


def test_config_refuses_a_rate_penalty_out_of_range_and_drops_zero_from_the_hash() -> None:
    from dhc_bench.train.config import run_hash

    with pytest.raises(ValueError, match=r"residual\.rate_penalty"):
        build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"rate_penalty": -1}})
    plain = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0)
    zero = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"rate_penalty": 0.0}})
    priced = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"rate_penalty": 0.5}})
    assert run_hash(zero) == run_hash(plain) != run_hash(priced)


def test_log_cost_reward_telescopes_to_the_episodes_log_cost_and_restarts_at_each_episode() -> None:
    d, floor = 500, 1e-7
    ref = _venv(n=2, decision_period=d)
    env = LogCostReward(_venv(n=2, decision_period=d), floor)
    assert env.floor_units == pytest.approx(floor / (1e-3 * 1e-5))  # 10 reward units at dt = 1 ms
    ref.seed(3)
    env.seed(3)
    ref.reset()
    env.reset()
    a = np.array([[0.3], [-0.6]], dtype=np.float32)
    cost, log_return = np.zeros(2), np.zeros(2)
    ended = 0
    for _ in range(6):  # 4 decisions of 500 steps make a 2-s episode: the 5th starts a new one
        _, r0, done0, _ = ref.step(a)
        _, r1, done1, _ = env.step(a)
        assert (done0 == done1).all()
        cost += -r0.astype(np.float64)
        log_return += r1.astype(np.float64)
        # the return so far is the log of the episode's cost so far, from the floor
        assert log_return == pytest.approx(-np.log1p(cost / env.floor_units), rel=1e-5)
        assert (r1 <= 0).all()
        if done0.any():
            ended += 1
            cost[done0], log_return[done0] = 0.0, 0.0
    assert ended == 1


@pytest.mark.parametrize("bad", [0.0, -1e-7, float("nan"), float("inf")])
def test_log_cost_floor_must_be_finite_and_positive(bad: float) -> None:
    with pytest.raises(ValueError, match=r"log_cost_floor must be a finite number > 0 \[m s\]"):
        LogCostReward(_venv(1), bad)


def test_config_refuses_a_log_cost_floor_out_of_range_and_drops_zero_from_the_hash() -> None:
    from dhc_bench.train.config import run_hash

    for bad in (-1e-7, 1.0):
        with pytest.raises(ValueError, match=r"residual\.log_cost_floor"):
            build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"log_cost_floor": bad}})
    plain = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0)
    zero = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"log_cost_floor": 0.0}})
    on = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"log_cost_floor": 1e-7}})
    assert run_hash(zero) == run_hash(plain) != run_hash(on)


def test_log_cost_reward_changes_the_run_and_stays_identical_across_vec_engines(
    tmp_path, one_torch_thread, tiny_run
) -> None:
    runs = {}
    for vec, floor in (("native", 1e-7), ("dummy", 1e-7), ("native", 0.0)):
        o = {**tiny_run, "vec": vec, "residual": {"log_cost_floor": floor, "rate_penalty": 0.5}}
        cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides=o)
        runs[(vec, floor)] = train(cfg, tmp_path / f"{vec}{floor}") / "agent" / "policy.safetensors"
    assert runs[("native", 1e-7)].read_bytes() == runs[("dummy", 1e-7)].read_bytes()
    assert runs[("native", 1e-7)].read_bytes() != runs[("native", 0.0)].read_bytes()


def _native(n: int, twin: bool):
    from dhc_bench.agents.residual_vec import make_residual_vec_env

    kw = {"drift": "randomized", "delay": [1, 2]}
    return make_residual_vec_env("DHC-Tracking-v1", n, 5, base="pid+ff:tuned", env_kwargs=kw, twin=twin)


def test_the_twin_draws_each_episode_again_and_the_relative_return_is_the_cost_over_the_bases() -> None:
    plain, env = _native(3, twin=False), RelativeCostReward(_native(3, twin=True), 1e-7)
    plain.reset()
    env.reset()
    zero = np.zeros((3, 1), dtype=np.float32)  # the residual adds nothing: the agent is its base
    cost, ret, episodes = np.zeros(3), np.zeros(3), 0
    for _ in range(2 * 2000):
        base_cost = np.asarray(env.get_attr("base_episode_cost")[0]).copy()
        _, r0, d0, _ = plain.step(zero)
        _, r1, d1, _ = env.step(zero)
        assert (d0 == d1).all()
        cost -= r0.astype(np.float64)
        ret += r1.astype(np.float64)
        if d0.any():
            episodes += 1
            # the twin's base-alone run of the same episode cost what the agent's episode cost
            assert base_cost[d0] == pytest.approx(cost[d0], rel=1e-5)
            assert ret[d0] == pytest.approx(-cost[d0] / (env.floor_units + base_cost[d0]), rel=1e-4)
            cost[d0], ret[d0] = 0.0, 0.0
    assert episodes == 2


def test_relative_cost_needs_a_twin_a_positive_floor_and_the_native_env(tmp_path, tiny_run) -> None:
    with pytest.raises(ValueError, match="needs the native residual env with a twin"):
        RelativeCostReward(_native(1, twin=False), 1e-7)
    with pytest.raises(ValueError, match="needs the native residual env with a twin"):
        RelativeCostReward(_venv(1), 1e-7)
    for bad in (0.0, float("nan")):
        with pytest.raises(ValueError, match=r"relative_cost_floor must be a finite number > 0 \[m s\]"):
            RelativeCostReward(_native(1, twin=True), bad)
    o = {**tiny_run, "vec": "dummy", "residual": {"relative_cost_floor": 1e-7}}
    cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=64, overrides=o)
    with pytest.raises(ValueError, match=r"residual\.relative_cost_floor needs vec: native"):
        train(cfg, tmp_path / "dummy")


def test_relative_cost_floor_is_checked_drops_zero_from_the_hash_and_changes_the_run(
    tmp_path, one_torch_thread, tiny_run
) -> None:
    from dhc_bench.train.config import run_hash

    with pytest.raises(ValueError, match=r"residual\.relative_cost_floor"):
        build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides={"residual": {"relative_cost_floor": 1}})
    plain = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0)
    off = {"residual": {"relative_cost_floor": 0}}
    zero = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides=off)
    assert run_hash(zero) == run_hash(plain)
    runs = {}
    for floor in (1e-7, 0.0):
        o = {**tiny_run, "residual": {"relative_cost_floor": floor}}
        cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides=o)
        runs[floor] = train(cfg, tmp_path / f"r{floor}") / "agent" / "policy.safetensors"
    assert runs[1e-7].read_bytes() != runs[0.0].read_bytes()
