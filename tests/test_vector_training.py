"""Training on the native vector env: ResidualVecEnv equals DummyVecEnv of ResidualWrapper, and trains the same."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

import dhc_env  # noqa: F401
from dhc_bench.agents.residual import ResidualWrapper
from dhc_bench.agents.residual_vec import make_residual_vec_env
from dhc_bench.train.run import build_config, train


def _pair(env_id, base, d, iba, n, scale=None, kw=None, seed=3, hist=0, stack=1):
    kw = kw or {}

    def make():
        return ResidualWrapper(gym.make(env_id, **kw), base, scale, d, iba, None, hist, stack)

    dummy = make_vec_env(make, n_envs=n, seed=seed)
    native = make_residual_vec_env(env_id, n, seed, base, kw, scale, d, iba, action_history=hist, frame_stack=stack)
    return dummy, native


_DELAY_AWARE = [  # (..., action_history, frame_stack): the delay-aware observations, per-row memory
    # through the time limit, the actions in flight at delay 2
    ("DHC-Tracking-v1", "pid", 1, False, 2, 2050, None, {"drift": "randomized", "delay": 2}, 2, 1),
    # a frame stack with the base action, a decision period, a delay range
    ("DHC-Tracking-v1", "pid+ff:tuned", 2, True, 3, 1030, None, {"drift": "randomized", "delay": (1, 3)}, 0, 3),
    # both options; decision period 3 (the time limit inside a period)
    ("DHC-Tracking-v1", "adaptive:v1", 3, False, 2, 700, None, {"drift": "randomized", "delay": 3}, 3, 2),
    # plain RL at full authority: terminations inside decision periods, rows ending at different steps
    ("DHC-Step-v0", "none", 3, False, 2, 400, 1.0, {}, 4, 3),
]


_PLAIN = [
    # through a time limit (2000 steps), v1 plant with a delay range and randomized drift
    ("DHC-Tracking-v1", "pid", 1, False, 2, 2050, None, {"drift": "randomized", "delay": (1, 2)}),
    # decision period 3 (2000 is not a multiple: the time limit falls inside a period), base action observed
    ("DHC-Tracking-v0", "adaptive", 3, True, 3, 700, None, {"drift": "random"}),
    # the strong bases (per-row controller states through predict_rows), v1 plant and delay range
    ("DHC-Tracking-v1", "pid+ff:tuned", 1, False, 3, 2050, None, {"drift": "randomized", "delay": (1, 2)}),
    ("DHC-Tracking-v1", "adaptive:v1", 2, True, 2, 1030, None, {"drift": "randomized", "delay": (1, 2)}),
    # plain RL at full authority: terminations inside decision periods, sub-envs ending at different steps
    ("DHC-Step-v0", "none", 3, False, 2, 400, 1.0, {}),
]


@pytest.mark.parametrize(
    ("env_id", "base", "d", "iba", "n", "steps", "scale", "kw", "hist", "stack"),
    [(*case, 0, 1) for case in _PLAIN] + _DELAY_AWARE,
)
def test_native_rollout_equals_dummy_vec_env(env_id, base, d, iba, n, steps, scale, kw, hist, stack):
    dummy, native = _pair(env_id, base, d, iba, n, scale, kw, hist=hist, stack=stack)
    first = dummy.reset()
    assert np.array_equal(first, native.reset())
    assert first.shape == (n, stack * (8 + iba) + hist)
    rng = np.random.default_rng(0)
    ends = 0
    for k in range(steps):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = dummy.step(a)
        o2, r2, d2, i2 = native.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), k
        for x, y in zip(i1, i2, strict=True):
            assert x["env_steps"] == y["env_steps"] and x["a_base"] == y["a_base"] and x["t"] == y["t"]
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in x:
                ends += 1
                assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                assert x["episode"]["l"] == y["episode"]["l"]
    assert ends >= n  # every sub-env ended at least one episode (and was reset: its memory refilled)
    if hist:
        assert np.abs(o1[:, -hist:]).max() > 0  # the history is not a column of zeros


def test_native_and_dummy_training_give_identical_weights(tmp_path, one_torch_thread):
    over = {
        "eval": {"seeds": [0], "scenarios": ["wear"], "freq": 0},
        "progress_bar": False,
        "checkpoint_freq": 0,
        "n_envs": 4,
        "model": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
    }
    runs = []
    for vec in ("native", "dummy"):
        cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=512, overrides={**over, "vec": vec})
        runs.append(train(cfg, tmp_path / vec))
    assert runs[0].relative_to(tmp_path / "native") == runs[1].relative_to(tmp_path / "dummy")  # vec not hashed
    a, b = (r / "agent" / "policy.safetensors" for r in runs)
    assert a.read_bytes() == b.read_bytes()
    assert (runs[0] / "evaluations.csv").read_text() == (runs[1] / "evaluations.csv").read_text()
