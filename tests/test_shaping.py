"""The residual action penalty of training (train/shaping.py): what it charges, and that it trains."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from dhc_bench.agents.residual import make_residual_env
from dhc_bench.train.run import build_config, train
from dhc_bench.train.shaping import ResidualPenalty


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


def test_a_penalty_changes_the_run_and_stays_identical_across_vec_engines(tmp_path, one_torch_thread) -> None:
    over = {
        "eval": {"seeds": [0], "scenarios": ["wear"], "freq": 0},
        "progress_bar": False,
        "checkpoint_freq": 0,
        "n_envs": 2,
        "model": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    }
    runs = {}
    for vec, pen in (("native", 0.05), ("dummy", 0.05), ("native", 0.0)):
        o = {**over, "vec": vec, "residual": {"action_penalty": pen}}
        cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides=o)
        runs[(vec, pen)] = train(cfg, tmp_path / f"{vec}{pen}") / "agent" / "policy.safetensors"
    assert runs[("native", 0.05)].read_bytes() == runs[("dummy", 0.05)].read_bytes()
    assert runs[("native", 0.05)].read_bytes() != runs[("native", 0.0)].read_bytes()
