"""The Gymnasium API of every registered environment (the interfaces of docs/model.md and the DHCEnv docstring).

Checkers run with warnings turned into errors; the only allowed warnings are listed with a reason.
"""

from __future__ import annotations

import os
import pickle
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import colorize

import dhc_env
from dhc_env import ACTION_SCALE, FRICTION_FIELDS, OBS_NAMES, OBS_SCALES

#: Keys documented in the class docstring's "Info" section.
INFO_KEYS = frozenset({"t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L", "friction", "hydraulics"})
#: Documented termination reasons ("Episode End").
TERMINATION_REASONS = frozenset({"position_limit", "pressure_limit", "non_finite", "integration_limit"})

#: Warnings of gymnasium's checker that are allowed, each with the reason.
ALLOWED_GYM_WARNINGS = (
    # The observation space is deliberately Box(-inf, inf) (documented in DHCEnv): velocity and
    # pressure of a diverging episode are not bounded before the termination check, so finite
    # bounds would be a false promise. The checker flags any infinite bound as "probably" wrong.
    "WARN: A Box observation space minimum value is -infinity. This is probably too low.",
    "WARN: A Box observation space maximum value is infinity. This is probably too high.",
)


def _small_actions(seed: int, n: int, amplitude: float = 0.1) -> np.ndarray:
    """Seeded random actions inside the envelope the default integrator handles (see test below)."""
    return (amplitude * np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 1))).astype(np.float32)


def _assert_info_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == b[k], f"info[{k!r}] differs: {a[k]!r} != {b[k]!r}"


# ----- checkers -----------------------------------------------------------------------------------
def test_gymnasium_check_env(env_id: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for msg in ALLOWED_GYM_WARNINGS:
            warnings.filterwarnings("ignore", message=re.escape(colorize(msg, "yellow")) + r"\Z")
        check_env(env.unwrapped)
    env.close()


def test_sb3_check_env(env_id: str, one_torch_thread: None) -> None:
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 raises nothing to allow on this env
        check_env(env.unwrapped, warn=True)
    env.close()


def test_make_without_import_in_fresh_subprocess() -> None:
    code = (
        "import sys\n"
        "import gymnasium as gym\n"
        "assert 'dhc_env' not in sys.modules\n"
        "env = gym.make('dhc_env:DHC-Step-v0')\n"
        "assert env.spec.id == 'DHC-Step-v0', env.spec.id\n"
        "assert env.spec.max_episode_steps == 2000, env.spec.max_episode_steps\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, r, term, trunc, info = env.step(env.action_space.sample())\n"
        "assert obs.shape == (8,) and not term and not trunc\n"
        "print('OK', type(env.unwrapped).__module__)\n"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # the limit is a hang guard, not a speed bound
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=1800, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "OK dhc_env.env"


def test_registered_ids(all_env_ids: tuple[str, ...]) -> None:
    assert set(all_env_ids) >= {"DHC-Step-v0", "DHC-Ramp-v0", "DHC-Triangle-v0", "DHC-Tracking-v0"}
    for env_id in all_env_ids:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == 2000
        assert spec.kwargs["task"] == dhc_env.ENV_IDS[env_id]


# ----- spaces, observations, info ----------------------------------------------------------------
def test_spaces(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    assert env.observation_space.shape == (len(OBS_NAMES),) == (len(OBS_SCALES),)
    assert env.observation_space.dtype == np.float32


def test_info_keys_and_si_truth(env_id: str) -> None:
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    sensing, delay = env.unwrapped.sensing, env.unwrapped.delay[1]
    assert INFO_KEYS <= info.keys()
    actions = _small_actions(3, 20)
    for k, a in enumerate(actions):
        obs, _, term, trunc, info = env.step(a)
        assert not term and not trunc
        assert INFO_KEYS <= info.keys()
        assert "termination_reason" not in info
        assert set(info["friction"]) == set(FRICTION_FIELDS)
        assert set(info["hydraulics"]) == set(dhc_env.drift.HYDRAULIC_FIELDS)
        for key in INFO_KEYS - {"friction", "hydraulics"}:
            assert isinstance(info[key], float), key
        named = dict(zip(OBS_NAMES, obs.astype(np.float64) * OBS_SCALES, strict=True))
        np.testing.assert_allclose(named["x_ref"], info["x_ref"], rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(named["error"], info["x_ref"] - named["x"], rtol=1e-5, atol=1e-11)
        if sensing.is_ideal:  # the observation is the SI truth divided by its documented scale
            np.testing.assert_allclose(named["x"], info["x"], rtol=1e-6, atol=1e-12)
            np.testing.assert_allclose(named["v"], info["v"], rtol=1e-6, atol=1e-12)
            np.testing.assert_allclose(named["p"], info["p"], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(named["F_L"], info["F_L"], rtol=1e-6, atol=1e-9)
        else:  # the sensor models: resolution plus 6 sigma of noise, the load cell's offset
            assert abs(named["x"] - info["x"]) <= sensing.x_resolution / 2 + 6 * sensing.x_noise + 1e-12
            assert abs(named["p"] - info["p"]) <= sensing.p_resolution / 2 + 6 * sensing.p_noise + 1.0
            assert abs(named["F_L"] - info["F_L"] - sensing.load_offset) <= 6 * sensing.load_noise + 1e-4
        applied = float(actions[k - delay][0]) if k >= delay else 0.0
        assert info["u"] == ACTION_SCALE * applied  # the action acts after the documented delay
    assert info["t"] == pytest.approx(20e-3)


def test_observations_finite_float32_over_episode(env_id: str) -> None:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=11)
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    for a in _small_actions(11, 2000, amplitude=0.2):
        obs, reward, term, trunc, _ = env.step(a)
        assert obs.dtype == np.float32 and obs.shape == (8,)
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert trunc and not term


def test_observation_finite_even_when_state_diverges(env_id: str) -> None:
    """Full-amplitude random actions drive fast slips; whatever happens, obs stays finite."""
    env = gym.make(env_id)
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for _ in range(2000):
                obs, reward, term, trunc, info = env.step(env.action_space.sample())
                assert obs.dtype == np.float32 and np.all(np.isfinite(obs)), (seed, info)
                assert np.isfinite(reward)
                if term or trunc:
                    break
        if term:
            assert info["termination_reason"] in TERMINATION_REASONS


# ----- episode end ----------------------------------------------------------------------------------
def test_truncation_at_2000_steps(env_id: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=5)
    actions = _small_actions(5, 2000, amplitude=0.05)
    for k, a in enumerate(actions, start=1):
        _, _, term, trunc, info = env.step(a)
        assert not term
        assert trunc == (k == 2000), k
    assert info["t"] == pytest.approx(2.0)


@pytest.mark.parametrize("integrator", ["rk4", "rk4_expz"])
def test_constant_full_action_terminates(env_id: str, integrator: str) -> None:
    """a = +1 commands 2.86 mm of piston at once; with a 1 mm safe range the episode must end.

    (With the default 1 cm range the true motion settles at 2.86 mm and never terminates; see
    tests/test_physics.py.) An independent Radau solution crosses 1 mm at t = 9.3 ms with the
    pressure peaking at 3.7 MPa < ps, so the physical reason is "position_limit".
    """
    env = gym.make(env_id, integrator=integrator, cylinder={"x_limit": 1e-3})
    env.reset(seed=0)
    steps = 0
    while steps < 2000:
        obs, reward, term, trunc, info = env.step(np.ones(1, dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert term and not trunc, steps
    assert info["termination_reason"] in TERMINATION_REASONS
    assert np.all(np.isfinite(obs)) and obs.dtype == np.float32
    assert reward == -dhc_env.env.TERMINATION_PENALTY
    # rk4 x20 (h = 50 us) ends instead with "pressure_limit" at step 12: its z-mode is unstable above
    # ~2.6 cm/s and the fake friction stalls the piston (test_physics.py::test_full_command_*).
    if integrator == "rk4_expz":
        assert info["termination_reason"] == "position_limit"
        assert steps == 10 + env.unwrapped.delay[1] and info["x"] > 1e-3  # the action acts after the delay


def test_position_limit_from_reset_state(env_id: str) -> None:
    env = gym.make(env_id)
    x_limit = env.unwrapped.cylinder.x_limit
    obs, info = env.reset(seed=0, options={"state": (1.05 * x_limit, 0.0, 0.0, 0.0)})
    assert info["x"] == 1.05 * x_limit
    obs, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
    assert term and not trunc
    assert info["termination_reason"] == "position_limit"
    assert np.all(np.isfinite(obs))
    # and just inside the limit, at rest, it does not terminate
    env.reset(seed=0, options={"state": (0.95 * x_limit, 0.0, 0.0, 0.0)})
    _, _, term, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert not term and "termination_reason" not in info


# ----- determinism and pickling -----------------------------------------------------------------------
DETERMINISM_KWARGS = [
    pytest.param({}, id="defaults"),
    pytest.param(
        {"drift": "random", "sensor_noise": {"x": 1e-7, "v": 1e-5, "p": 1e3}, "random_init": True, "version": 0},
        id="randomized-v0",
    ),
    pytest.param({"drift": "randomized", "random_init": True, "delay": (0, 2), "version": 1}, id="randomized-v1"),
]


def _rollout(env: gym.Env, actions: np.ndarray) -> list[tuple[np.ndarray, float, bool, bool, dict]]:
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        assert not term, info
    return out


def _assert_same_rollout(ra: list, rb: list) -> None:
    assert len(ra) == len(rb)
    for (oa, ra_, ta, tra, ia), (ob, rb_, tb, trb, ib) in zip(ra, rb, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra_ == rb_ and ta == tb and tra == trb
        _assert_info_equal(ia, ib)


@pytest.mark.parametrize("kwargs", DETERMINISM_KWARGS)
def test_same_seed_same_episode(env_id: str, kwargs: dict) -> None:
    actions = _small_actions(123, 200)
    envs = [gym.make(env_id, **kwargs) for _ in range(2)]
    resets = [e.reset(seed=42) for e in envs]
    np.testing.assert_array_equal(resets[0][0], resets[1][0])
    _assert_info_equal(resets[0][1], resets[1][1])
    _assert_same_rollout(_rollout(envs[0], actions), _rollout(envs[1], actions))


def test_different_seeds_differ_on_tracking() -> None:
    actions = _small_actions(0, 500)
    obs = []
    for seed in (1, 2):
        env = gym.make("DHC-Tracking-v0")
        o, _ = env.reset(seed=seed)
        traj = [o] + [r[0] for r in _rollout(env, actions)]
        obs.append(np.array(traj))
    assert not np.array_equal(obs[0], obs[1])
    # the references themselves differ, not only noise-free rounding
    assert np.max(np.abs(obs[0][:, 1] - obs[1][:, 1])) > 0.01  # x_ref, in units of 1e-4 m


@pytest.mark.parametrize("kwargs", DETERMINISM_KWARGS)
def test_pickle_mid_episode(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=7)
    _rollout(env, _small_actions(7, 100))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped is not env.unwrapped
    np.testing.assert_array_equal(clone.unwrapped.state, env.unwrapped.state)
    rest = _small_actions(8, 100)
    _assert_same_rollout(_rollout(env, rest), _rollout(clone, rest))


# ----- rendering ------------------------------------------------------------------------------------
def test_render_rgb_array(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for a in _small_actions(0, 30):
        env.step(a)
    img = env.render()
    assert isinstance(img, np.ndarray)
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 50 and img.shape[1] > 50
    assert img.dtype == np.uint8
    assert img.min() < img.max()  # something was drawn
    env.close()


# ----- known limitation of the default integrator ---------------------------------------------------
def test_uniform_random_actions_do_not_diverge() -> None:
    """SB3's off-policy agents explore with uniform random actions (``learning_starts``).

    Such an episode reaches fast slips of a few cm/s, where the LuGre z-mode is about
    ``-|v| sigma0 / Fc`` = -1e5 1/s; RK4 with h = 50 us is stable only down to -2.79/h = -5.6e4
    1/s (docs/model.md: "explicit schemes need h <= 20-50 us there"). The state must stay
    finite: an integrator failure is not a physical termination.
    """
    env = gym.make("DHC-Step-v0")
    reasons = []
    for seed in range(3):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(200):
            _, _, term, trunc, info = env.step(env.action_space.sample())
            if term or trunc:
                reasons.append(info.get("termination_reason"))
                break
    assert "non_finite" not in reasons, reasons
    assert all(np.isfinite(env.unwrapped.state))


@pytest.mark.parametrize("duration", [0.001, 0.05, 0.15])
def test_tracking_task_with_a_short_duration(duration):
    env = gym.make("DHC-Tracking-v0", duration=duration)
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    for _ in range(20):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        assert np.all(np.isfinite(obs))
