"""Acceptance of the baselines against the paper's phenomena (measured on info's SI truth)."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.base import PlantModel, plant_model
from dhc_bench.agents.pid import PIDController
from dhc_bench.eval.metrics import Trajectory, limit_cycle_p2p, max_error, reversal_peak_error, step_mean_error
from dhc_bench.eval.rollout import rollout
from dhc_bench.reports.reproduce import run_all

UM = 1e-6


@pytest.fixture(scope="module")
def repro():
    return run_all()


def traj(repro, name, task, drift="none") -> Trajectory:
    return Trajectory.from_infos(repro.episodes[(name, task, drift)].infos)


def test_step_pid_limit_cycle_and_adaptive_holds(repro):
    pid = traj(repro, "PID-B", "step")
    assert limit_cycle_p2p(pid, (1.5, 2.0)) >= 20 * UM
    ada = traj(repro, "adaptive", "step")
    for window in ((0.3, 0.5), (1.5, 2.0)):
        assert abs(step_mean_error(ada, window)) <= 0.1 * UM
        assert limit_cycle_p2p(ada, window) <= 0.5 * UM


def test_ramp_creep(repro):
    ada = traj(repro, "adaptive", "ramp")
    pid = traj(repro, "PID-B", "ramp")
    assert max_error(ada, t_from=0.2) <= 0.5 * UM
    assert max_error(pid, t_from=0.2) >= 10 * UM
    v_ref = 5e-5
    assert pid.v[pid.t >= 0.2].max() > 20 * v_ref  # surging creep


def test_triangle_reversals(repro):
    assert reversal_peak_error(traj(repro, "adaptive", "triangle"), window=0.2) <= 2 * UM
    assert reversal_peak_error(traj(repro, "PID-B", "triangle"), window=0.2) >= 10 * UM


@pytest.mark.parametrize(
    ("task", "metric"),
    [
        ("step", lambda tr: limit_cycle_p2p(tr, (1.5, 2.0))),
        ("ramp", lambda tr: max_error(tr, t_from=0.2)),
        ("triangle", lambda tr: reversal_peak_error(tr, window=0.2)),
    ],
)
def test_adaptive_beats_pid_under_warmup(repro, task, metric):
    j_pid = metric(traj(repro, "PID-B", task, "warmup"))
    j_ada = metric(traj(repro, "adaptive", task, "warmup"))
    assert j_pid >= 5 * j_ada, (task, j_pid, j_ada)


def test_adaptation_matters(repro):
    on, off = traj(repro, "adaptive", "step"), traj(repro, "adaptive (adaptation off)", "step")
    assert abs(step_mean_error(off, (0.3, 0.5))) > 1 * UM > 10 * abs(step_mean_error(on, (0.3, 0.5)))
    on, off = traj(repro, "adaptive", "ramp"), traj(repro, "adaptive (adaptation off)", "ramp")
    assert max_error(off, t_from=0.2) > 5 * UM > 10 * max_error(on, t_from=0.2)
    on, off = traj(repro, "adaptive", "triangle"), traj(repro, "adaptive (adaptation off)", "triangle")
    assert reversal_peak_error(off) > 4 * reversal_peak_error(on)


def test_sigma0_estimate_converges_within_100ms(repro):
    ep = repro.episodes[("adaptive", "step", "none")]
    s0_hat = ep.extras["sigma0"]
    t = ep.column("t")[: len(s0_hat)]
    s0 = np.array([i["friction"]["sigma0"] for i in ep.infos[: len(s0_hat)]])
    assert s0_hat[0] == pytest.approx(0.5 * s0[0], rel=1e-3)  # starts 50 % wrong
    late = t >= 0.1
    assert np.all(np.abs(s0_hat[late] / s0[late] - 1) <= 0.1)


@pytest.mark.parametrize("env_id", list(dhc_env.ENV_IDS))
@pytest.mark.parametrize("drift", ["none", "warmup", "random"])
@pytest.mark.parametrize("factory", [PIDController, AdaptiveController], ids=["pid", "adaptive"])
def test_commands_fit_action_space(env_id, drift, factory):
    for seed in (0, 1):
        ep = rollout(factory, env_id, seed=seed, env_kwargs={"drift": drift})
        assert not ep.terminated
        u = ep.column("u")
        assert np.all(np.abs(u) < 0.5 * dhc_env.ACTION_SCALE), np.abs(u).max() / dhc_env.ACTION_SCALE


@pytest.mark.parametrize("factory", [PIDController, AdaptiveController], ids=["pid", "adaptive"])
def test_predict_batch_matches_single_and_resets(factory):
    envs = [gym.make("DHC-Tracking-v0") for _ in range(3)]
    obs = np.stack([e.reset(seed=i)[0] for i, e in enumerate(envs)])
    batch = factory(envs[0])
    singles = [factory(e) for e in envs]
    starts = np.ones(3, dtype=bool)
    for _ in range(300):
        a_batch, state = batch.predict(obs, episode_start=starts)
        assert state is None and a_batch.shape == (3, 1) and a_batch.dtype == np.float32
        a_single = np.stack([c.predict(o, episode_start=bool(starts[0]))[0] for c, o in zip(singles, obs, strict=True)])
        np.testing.assert_array_equal(a_batch, a_single)
        starts[:] = False
        obs = np.stack([e.step(a)[0] for e, a in zip(envs, a_batch, strict=True)])
    # episode_start resets the internal state: a second episode repeats the first exactly
    env = gym.make("DHC-Step-v0")
    ctrl = factory(env)
    runs = []
    for _ in range(2):
        o, _ = env.reset(seed=0)
        acts = []
        for k in range(200):
            a, _ = ctrl.predict(o, episode_start=np.array([k == 0]))
            acts.append(a.copy())
            o, *_ = env.step(a)
        runs.append(np.array(acts))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_controllers_through_wrappers_and_sb3_evaluate_policy():
    venv = make_vec_env("DHC-Step-v0", n_envs=2, seed=0)
    for ctrl in (PIDController(venv.envs[0]), AdaptiveController(venv.envs[0])):
        mean, _ = evaluate_policy(ctrl, venv, n_eval_episodes=2, deterministic=True)
        assert np.isfinite(mean)
    # the adaptive law tracks far better than PID-B in SB3's own harness
    mean_pid, _ = evaluate_policy(PIDController(venv.envs[0]), venv, n_eval_episodes=2)
    mean_ada, _ = evaluate_policy(AdaptiveController(venv.envs[0]), venv, n_eval_episodes=2)
    assert mean_ada > mean_pid


def test_controllers_see_nominal_model_only():
    env = gym.make("DHC-Step-v0", drift="wear")
    model = plant_model(env)
    assert model.friction == env.unwrapped.friction == dhc_env.LuGreParams()
    assert isinstance(PIDController(model).model, PlantModel)
    with pytest.raises(TypeError, match="DHC environment"):
        plant_model(gym.make("Pendulum-v1"))


def test_bad_controller_arguments():
    env = gym.make("DHC-Step-v0")
    with pytest.raises(ValueError, match="tuning"):
        PIDController(env, tuning="C")
    with pytest.raises(ValueError, match="Kp"):
        PIDController(env, Kp=-1.0)
    with pytest.raises(ValueError, match="bogus"):
        AdaptiveController(env, bogus=1.0)
    with pytest.raises(ValueError, match="init_scale"):
        AdaptiveController(env, init_scale=float("nan"))
    with pytest.raises(ValueError, match="observation"):
        PIDController(env).predict(np.zeros(3, dtype=np.float32))


def test_reproduce_cli_writes_figures_and_table(tmp_path):
    out = tmp_path / "repro"
    subprocess.run([sys.executable, "-m", "dhc_bench", "reproduce", "--out", str(out)], check=True, capture_output=True)
    for name in ("fig4_step.png", "fig5_ramp.png", "fig6_triangle.png", "fig7_estimates.png", "metrics.md"):
        assert (out / name).stat().st_size > 1000
    rows = json.loads((out / "metrics.json").read_text())["rows"]
    pidb = {(r["metric"], r["drift"]): r["ours"] for r in rows if r["controller"] == "PID-B"}
    assert pidb[("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "none")][1] >= 20
