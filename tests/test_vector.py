"""The native vector env (dhc_env.vector) and its SB3 adapter (dhc_env.sb3), against single envs.

"Equal" means bit for bit: observations, rewards, terminations, truncations and the whole info
structure (Gymnasium's dict of arrays with masks), compared with Gymnasium's own SyncVectorEnv of
``gym.make(ID)`` sub-envs, or with SB3's DummyVecEnv for the adapter.
"""

from __future__ import annotations

import math
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import dhc_env
from dhc_env import CylinderParams, LuGreParams
from dhc_env.plant import FRICTION_COLS, LANES, PARALLEL_MIN_BATCH, integrate_rows, pack_params
from dhc_env.vector import DHCVectorEnv


# ----- helpers ----------------------------------------------------------------------------------------
def assert_same(a, b, path: str = "") -> None:
    """Recursive bit-for-bit equality of tuples, dicts, arrays (dtype and shape too) and scalars."""
    if isinstance(a, tuple | list):
        assert isinstance(b, tuple | list) and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{k}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (path, sorted(a), sorted(b))
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), (path, type(b))
        assert a.dtype == b.dtype and a.shape == b.shape, (path, a.dtype, b.dtype, a.shape, b.shape)
        if a.dtype == object:
            for k, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_same(x, y, f"{path}[{k}]")
        else:
            assert a.tobytes() == b.tobytes(), (path, a, b)
    else:
        assert type(a) is type(b), (path, type(a), type(b))
        if isinstance(a, float):
            assert np.float64(a).tobytes() == np.float64(b).tobytes(), (path, a, b)
        else:
            assert a == b, (path, a, b)


def _actions(seed: int, n_steps: int, n: int, amplitude: float) -> np.ndarray:
    a = amplitude * np.random.default_rng(seed).uniform(-1.2, 1.2, size=(n_steps, n, 1))
    a[::37, 0] = 1.0  # full pushes (clipped above 1 too)
    return a.astype(np.float32)


def _pair(env_id: str, n: int, mode: AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs):
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs)
    return native, sync


def _run_pair(native, sync, actions: np.ndarray, seed: int) -> int:
    """Step both with the same actions; assert equality at every step; return the number of episode ends."""
    assert_same(native.reset(seed=seed), sync.reset(seed=seed))
    ends = 0
    for k, a in enumerate(actions):
        out_native, out_sync = native.step(a), sync.step(a)
        assert_same(out_native, out_sync, f"step {k}")
        ended = out_native[2] | out_native[3]
        ends += int(ended.sum())
        if native.unwrapped.autoreset_mode is AutoresetMode.DISABLED and ended.any():
            assert_same(native.reset(options={"reset_mask": ended}), sync.reset(options={"reset_mask": ended}))
    return ends


# ----- registration and spaces ------------------------------------------------------------------------
def test_make_vec_gives_the_native_env(env_id: str) -> None:
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, DHCVectorEnv)
    assert isinstance(gym.make_vec(env_id, num_envs=2).unwrapped, DHCVectorEnv)  # the default mode, too
    assert envs.num_envs == 3 and envs.spec.id == env_id
    assert envs.unwrapped.max_episode_steps == 2000
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    single = gym.make(env_id)
    assert envs.single_action_space == single.action_space
    assert envs.single_observation_space == single.observation_space
    assert envs.action_space == gym.spaces.Box(-1.0, 1.0, shape=(3, 1), dtype=np.float32)
    assert envs.observation_space.shape == (3, 8) and envs.observation_space.dtype == np.float32
    obs, _ = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    obs, rewards, term, trunc, _ = envs.step(envs.action_space.sample())
    assert envs.observation_space.contains(obs)
    assert rewards.dtype == np.float64 and term.dtype == trunc.dtype == np.bool_
    envs.close()


# ----- equivalence with single envs -------------------------------------------------------------------
def test_equals_single_envs_across_autoresets(env_id: str) -> None:
    """N = 3, 330 steps with a 100-step limit: three truncations and autoresets per sub-env."""
    kwargs = (
        {"max_episode_steps": 100, "drift": "random"} if env_id == "DHC-Tracking-v0" else {"max_episode_steps": 100}
    )
    native, sync = _pair(env_id, 3, **kwargs)
    assert _run_pair(native, sync, _actions(1, 330, 3, 0.1), seed=11) == 9


def test_equals_single_envs_with_terminations_noise_and_random_drift() -> None:
    native, sync = _pair(
        "DHC-Tracking-v0",
        4,
        max_episode_steps=150,
        drift="random",
        random_init=True,
        sensor_noise={"x": 1e-7, "v": 1e-5, "p": 1e3},
        cylinder={"x_limit": 1e-4},
    )
    ends = _run_pair(native, sync, _actions(2, 320, 4, 1.0), seed=5)
    assert ends > 20  # mostly terminations (position limit) and their autoresets


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_other_autoreset_modes_equal_sync(mode: AutoresetMode) -> None:
    native, sync = _pair("DHC-Step-v0", 3, mode, max_episode_steps=60, drift="warmup", cylinder={"x_limit": 1e-4})
    assert native.metadata["autoreset_mode"] is mode
    assert _run_pair(native, sync, _actions(3, 200, 3, 1.0), seed=0) > 6


def test_equals_separately_stepped_single_envs() -> None:
    """Against N plain gym.make envs, reset as Gymnasium's next-step autoreset says."""
    n, seed = 3, 21
    native = gym.make_vec("DHC-Tracking-v0", num_envs=n, max_episode_steps=90, drift="random")
    singles = [gym.make("DHC-Tracking-v0", max_episode_steps=90, drift="random") for _ in range(n)]
    obs, infos = native.reset(seed=seed)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        assert_same(obs[i], o)
        for key in ("t", "x", "u", "F_f", "x_ref", "F_L"):
            assert_same(float(infos[key][i]), info[key], key)
    ended = [False] * n
    for a in _actions(4, 200, n, 0.2):
        obs, rewards, term, trunc, infos = native.step(a)
        for i, env in enumerate(singles):
            if ended[i]:
                o, info = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(a[i])
            ended[i] = te or tr
            assert_same((obs[i], float(rewards[i]), bool(term[i]), bool(trunc[i])), (o, r, te, tr))
            for key in ("t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L"):
                assert_same(float(infos[key][i]), info[key], key)
            for key, value in info["friction"].items():
                assert_same(float(infos["friction"][key][i]), value, key)


def test_past_the_tabulated_horizon() -> None:
    """A time limit beyond ``duration``: references are extended as the single env extends them."""
    for env_id in ("DHC-Ramp-v0", "DHC-Tracking-v0"):
        native, sync = _pair(env_id, 3, max_episode_steps=250, duration=0.1)
        assert _run_pair(native, sync, _actions(5, 300, 3, 0.05), seed=2) == 3


def test_threaded_path_equals_small_batch() -> None:
    """From PARALLEL_MIN_BATCH sub-envs the step runs in chunks on threads: rows are unchanged."""
    n = PARALLEL_MIN_BATCH + 3
    big = DHCVectorEnv(n, task="tracking", drift="random", num_threads=2, max_episode_steps=40)
    small = DHCVectorEnv(3, task="tracking", drift="random", max_episode_steps=40)
    big.reset(seed=9)
    small.reset(seed=9)
    acts = _actions(6, 60, n, 0.3)
    for a in acts:
        ob, rb, tb, trb, ib = big.step(a)
        os_, rs, ts, trs, is_ = small.step(a[:3])
        assert_same(
            (ob[:3], rb[:3], tb[:3], trb[:3], ib["x"][:3], ib["F_f"][:3]), (os_, rs, ts, trs, is_["x"], is_["F_f"])
        )


@pytest.mark.parametrize("n", [3, LANES - 1, LANES])
def test_lane_kernel_equals_scalar_kernel_bit_for_bit(n: int) -> None:
    """integrate_rows (rows side by side) against itself one row at a time (the scalar kernel), fast slips included."""
    rng = np.random.default_rng(n)
    for cyl in (CylinderParams(), CylinderParams(steps_per_rev=51200)):
        for amplitude in (2e-6, 3e-4):  # creep, and slips fast enough to split substeps
            prm = pack_params(cyl, LuGreParams(), n)
            fric = prm[:, FRICTION_COLS]  # per-row friction, as drift makes it
            fric *= rng.uniform(0.7, 1.4, size=(n, 6))
            fric[:, 1] = np.maximum(fric[:, 1], fric[:, 0])  # Fs >= Fc
            u = rng.uniform(-amplitude, amplitude, n)
            load = rng.uniform(-200.0, 200.0, n)
            lanes, scalar = np.zeros((n, 4)), np.zeros((n, 4))
            ff_l, ff_s = np.zeros(n), np.zeros(n)
            rows = np.arange(n, dtype=np.int64)
            for _ in range(40):
                integrate_rows(lanes, u, load, prm, rows, n, 1e-3, 20, 0, ff_l)
                for i in range(n):  # a batch of one row takes the scalar path
                    integrate_rows(scalar, u, load, prm, rows[i : i + 1], 1, 1e-3, 20, 0, ff_s)
            assert lanes.tobytes() == scalar.tobytes() and ff_l.tobytes() == ff_s.tobytes()
    assert np.abs(lanes[:, 1]).max() > 0.05  # the fast case did split (a(v) h > 2.5 above ~2.5 cm/s)


# ----- seeding and resets -----------------------------------------------------------------------------
def test_seeding_like_sync_vector_env() -> None:
    envs = gym.make_vec("DHC-Tracking-v0", num_envs=3, drift="random")
    obs, infos = envs.reset(seed=40)
    for i in range(3):
        o, info = gym.make("DHC-Tracking-v0", drift="random").reset(seed=40 + i)
        assert_same(obs[i], o)
        assert infos["friction"]["Fc"][i] == info["friction"]["Fc"]
    assert len({infos["friction"]["Fc"][i] for i in range(3)}) == 3  # independent drift draws
    assert envs.unwrapped.np_random_seed == (40, 41, 42)
    again, _ = envs.reset(seed=40)
    assert_same(again, obs)
    listed, _ = envs.reset(seed=[42, 41, 40])
    assert_same(listed, obs[::-1])
    _, fresh1 = gym.make_vec("DHC-Tracking-v0", num_envs=3, drift="random").reset()
    _, fresh2 = gym.make_vec("DHC-Tracking-v0", num_envs=3, drift="random").reset()
    assert not np.array_equal(fresh1["friction"]["Fc"], fresh2["friction"]["Fc"])  # no seed: entropy


def test_reset_mask_resets_only_those_sub_envs() -> None:
    native, sync = _pair("DHC-Step-v0", 3)
    assert_same(native.reset(seed=1), sync.reset(seed=1))
    a = np.full((3, 1), 0.05, dtype=np.float32)
    for _ in range(5):
        assert_same(native.step(a), sync.step(a))
    mask = np.array([False, True, False])
    assert_same(native.reset(options={"reset_mask": mask}), sync.reset(options={"reset_mask": mask.copy()}))
    assert_same(native.step(a), sync.step(a))
    state = (2e-6, 0.0, 1e5, 0.0)
    assert_same(native.reset(seed=3, options={"state": state}), sync.reset(seed=3, options={"state": state}))


def test_pickle_mid_episode() -> None:
    envs = DHCVectorEnv(3, task="tracking", drift="random", sensor_noise={"x": 1e-7})
    envs.reset(seed=4)
    acts = _actions(7, 40, 3, 0.1)
    for a in acts[:20]:
        envs.step(a)
    clone = pickle.loads(pickle.dumps(envs))
    for a in acts[20:]:
        assert_same(clone.step(a), envs.step(a))


def test_gymnasium_vector_wrappers() -> None:
    envs = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec("DHC-Step-v0", num_envs=2, max_episode_steps=30))
    envs.reset(seed=0)
    for _ in range(31):
        _, _, _, trunc, infos = envs.step(np.zeros((2, 1), dtype=np.float32))
        if trunc.any():
            break
    assert trunc.all() and np.all(infos["episode"]["l"] == 30)
    listed = gym.wrappers.vector.DictInfoToList(gym.make_vec("DHC-Step-v0", num_envs=2))
    _, infos = listed.reset(seed=0)
    assert (
        isinstance(infos, list) and infos[1]["x"] == 0.0 and set(infos[0]["friction"]) == set(dhc_env.FRICTION_FIELDS)
    )


# ----- bad input --------------------------------------------------------------------------------------
@pytest.fixture
def envs3() -> DHCVectorEnv:
    e = DHCVectorEnv(3)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("shape", [(3,), (3, 2), (1, 1), (2, 1)])
def test_wrong_action_shape(envs3: DHCVectorEnv, shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"^actions must have shape \(3, 1\), got shape"):
        envs3.step(np.zeros(shape, dtype=np.float32))


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_action(envs3: DHCVectorEnv, value: float) -> None:
    a = np.zeros((3, 1), dtype=np.float32)
    a[1, 0] = value
    with pytest.raises(ValueError, match=r"^actions must be finite, got .* for sub-env 1"):
        envs3.step(a)


def test_out_of_range_actions_are_clipped(envs3: DHCVectorEnv) -> None:
    _, _, _, _, infos = envs3.step(np.array([[3.0], [-3.0], [0.5]], dtype=np.float32))
    np.testing.assert_array_equal(infos["u"], [5e-5, -5e-5, 2.5e-5])


def test_step_before_reset() -> None:
    with pytest.raises(gym.error.ResetNeeded):
        DHCVectorEnv(2).step(np.zeros((2, 1), dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_envs": 0}, r"^num_envs must be"),
        ({"num_envs": 2.5}, r"^num_envs must be"),
        ({"max_episode_steps": 0}, r"^max_episode_steps must be"),
        ({"autoreset_mode": "sometimes"}, r"^autoreset_mode must be"),
        ({"num_threads": 0}, r"^num_threads must be"),
        ({"render_mode": "rgb_array"}, r"^render_mode must be None"),
        ({"cylinder": {"m": -1.0}}, r"^m must be"),
        ({"drift": "hot"}, r"^unknown drift scenario"),
        ({"integrator": "rk5"}, r"^unknown integrator"),
    ],
)
def test_bad_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DHCVectorEnv(**{"num_envs": 2, **kwargs})


def test_unknown_keyword_argument() -> None:
    with pytest.raises(TypeError, match=r"^DHCVectorEnv got unexpected keyword arguments \['tsak'\]"):
        DHCVectorEnv(2, tsak="step")


def test_adapter_api_equals_step_and_reset() -> None:
    """step_arrays / reset_rows / infos_list give what step / reset give, for the same seeds."""
    a, b = DHCVectorEnv(3, task="tracking", drift="random"), DHCVectorEnv(3, task="tracking", drift="random")
    obs_a, infos_a = a.reset(seed=5)
    assert_same(b.reset_rows([0, 1, 2], [5, 6, 7]), obs_a)
    for i, info in enumerate(b.infos_list()):
        assert_same(info, gym.make("DHC-Tracking-v0", drift="random").reset(seed=5 + i)[1])
    for act in _actions(1, 20, 3, 1.0):
        obs_a, rew_a, term_a, trunc_a, infos_a = a.step(act)
        obs_b, rew_b, term_b, trunc_b = b.step_arrays(act)
        assert_same((obs_a, rew_a, term_a, trunc_a), (obs_b, rew_b, term_b, trunc_b))
        assert [i["friction"]["Fc"] for i in b.infos_list([2, 0])] == infos_a["friction"]["Fc"][[2, 0]].tolist()
    mask = np.array([False, True, False])
    obs_a, infos_a = a.reset(seed=[None, 9, None], options={"reset_mask": mask})
    assert_same(obs_a[1], b.reset_rows([1], [9])[0])
    fc = [info["friction"]["Fc"] for info in b.infos_list([1, 0])]
    assert fc[0] == infos_a["friction"]["Fc"][1] != fc[1]
    with pytest.raises(ValueError, match=r"^rows must be distinct sub-env indices in \[0, 3\)"):
        b.reset_rows([0, 3])
    with pytest.raises(ValueError, match=r"^rows must be distinct"):
        b.reset_rows([1, 1])
    with pytest.raises(ValueError, match=r"^seeds must have one entry per row \(2\), got 1"):
        b.reset_rows([0, 1], [4])


def test_bad_reset_arguments(envs3: DHCVectorEnv) -> None:
    with pytest.raises(ValueError, match=r"^seed: a list of seeds must have num_envs = 3"):
        envs3.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"^options\['reset_mask'\] must be a bool array"):
        envs3.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match=r"^options\['state'\]"):
        envs3.reset(options={"state": (0.0, math.nan, 0.0, 0.0)})


# ----- Stable-Baselines3 adapter ----------------------------------------------------------------------
def test_package_import_does_not_import_sb3() -> None:
    code = (
        "import sys, dhc_env, gymnasium as gym; gym.make_vec('DHC-Step-v0', 2); "
        "print('stable_baselines3' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=1800)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_sb3_adapter_equals_dummy_vec_env(one_torch_thread: None) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from dhc_env.sb3 import make_sb3_vec_env

    n = 3
    kwargs = {"drift": "random", "cylinder": {"x_limit": 1e-4}}
    mine = make_sb3_vec_env("DHC-Tracking-v0", n, seed=3, monitor=False, max_episode_steps=50, **kwargs)
    ref = DummyVecEnv([lambda: gym.make("DHC-Tracking-v0", max_episode_steps=50, **kwargs)] * n)
    ref.seed(3)
    assert_same(mine.reset(), ref.reset())
    assert_same(mine.reset_infos, ref.reset_infos)
    ends = 0
    for a in _actions(8, 150, n, 1.0):
        mine.step_async(a)
        ref.step_async(a)
        out_mine, out_ref = mine.step_wait(), ref.step_wait()
        assert_same(out_mine, out_ref)
        assert_same(mine.reset_infos, ref.reset_infos)
        ends += int(out_mine[2].sum())
    assert ends > 10  # terminations and truncations, with terminal_observation and TimeLimit.truncated


def test_sb3_ppo_learns_on_the_adapter(one_torch_thread: None) -> None:
    import stable_baselines3

    from dhc_env.sb3 import SB3VecEnv, make_sb3_vec_env

    venv = make_sb3_vec_env("DHC-Step-v0", n_envs=2, seed=0)
    assert isinstance(venv.unwrapped, SB3VecEnv)
    model = stable_baselines3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0).learn(128)
    assert model.num_timesteps == 128
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 1)


def test_copy_generators_from_makes_a_twin_draw_the_same_episodes_and_checks_the_size() -> None:
    a, b = DHCVectorEnv(3, drift="randomized"), DHCVectorEnv(3, drift="randomized")
    a.reset(seed=11)
    b.reset(seed=99)

    def drawn(env: DHCVectorEnv, rows: list[int]) -> list[tuple]:  # what an episode draws at its reset
        return [(i["hydraulics"], i["friction"], i["x_ref"]) for i in env.infos_list(rows)]

    assert drawn(a, [0, 1, 2]) != drawn(b, [0, 1, 2])
    for _ in range(2):  # two episodes in a row
        b.copy_generators_from(a, [0, 2])
        a.reset_rows([0, 1, 2])
        b.reset_rows([0, 1, 2])
        assert drawn(a, [0, 2]) == drawn(b, [0, 2])
        assert drawn(a, [1]) != drawn(b, [1])  # row 1 kept its own generator
    with pytest.raises(ValueError, match="other must have num_envs = 3, got 2"):
        b.copy_generators_from(DHCVectorEnv(2), [0])
