"""The training command: a few-hundred-step run through the CLI, its run folder, and determinism."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dhc_bench.train.run import (
    ALGOS,
    BASES,
    add_train_arguments,
    build_config,
    config_sha256,
    load_hyperparams,
    parse_overrides,
    run_dir_for,
    run_hash,
    train,
)

REPO = Path(__file__).resolve().parents[1]
CMD = ["-m", "dhc_bench", "train", "--algo", "ppo", "--base", "pid", "--task", "DHC-Tracking-v0", "--drift", "random"]
RUN = run_dir_for(build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256), "")


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same 256-step CLI run twice (in parallel), in two output folders."""
    outs = [tmp_path_factory.mktemp(f"runs{i}") for i in range(2)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = [
        subprocess.Popen(
            [sys.executable, *CMD, "--seed", "0", "--timesteps", "256", "--out", str(out)],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for out in outs
    ]
    for p in procs:
        stdout, stderr = p.communicate(timeout=1800)
        assert p.returncode == 0, stderr[-3000:]
        assert "run folder:" in stdout
    return [out / RUN for out in outs]


def test_cli_run_folder_contents(two_runs):
    run = two_runs[0]
    for name in ("config.yml", "run_info.json", "evaluations.csv", "eval_final.json", "model.zip", "vecnormalize.pkl"):
        assert (run / name).is_file(), name
    assert (run / "checkpoints").is_dir()
    assert sorted(p.name for p in (run / "agent").iterdir()) == ["agent.json", "policy.safetensors"]
    try:
        import tensorboard  # noqa: F401

        assert list((run / "tb").rglob("events.out.tfevents.*"))
    except ImportError:
        pass
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg == build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256)
    assert cfg["n_timesteps"] == 256
    info = json.loads((run / "run_info.json").read_text())
    assert info["config_sha256"] == config_sha256(cfg)
    assert info["torch_threads"] == 1
    assert info["agent_steps"] >= 256 and info["agent_steps_per_s"] > 0
    meta = json.loads((run / "agent" / "agent.json").read_text())
    assert meta["training"]["config_sha256"] == config_sha256(cfg)
    assert meta["residual"] == {
        "base": "pid",
        "base_kwargs": {},
        "scale": 0.05,
        "decision_period": cfg["residual"]["decision_period"],
        "include_base_action": cfg["residual"]["include_base_action"],
    }
    rows = (run / "evaluations.csv").read_text().strip().splitlines()
    header = rows[0].split(",")
    steps = sorted({int(r.split(",")[header.index("timesteps")]) for r in rows[1:]})
    assert steps[0] == 0 and steps[-1] == info["agent_steps"]  # at the start and of the final model
    per_eval = len(cfg["eval"]["scenarios"]) * len(cfg["eval"]["seeds"])
    assert len(rows) - 1 == per_eval * len(steps)
    final = json.loads((run / "eval_final.json").read_text())
    assert {r["scenario"] for r in final} == set(cfg["eval"]["scenarios"]) == {"warmup", "wear"}
    assert all(r["iae"] > 0 and not r["terminated"] for r in final)


def test_shipped_agent_acts_like_the_sb3_model(two_runs, one_torch_thread):
    from stable_baselines3 import PPO

    from dhc_bench.agents.loading import load_actor

    run = two_runs[0]
    model = PPO.load(run / "model.zip", device="cpu")
    actor, _ = load_actor(run / "agent")
    obs = np.random.default_rng(0).normal(0, 2, size=(500, actor.layer_sizes[0])).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actor(obs), expected)
    assert np.abs(expected).max() > 0  # training moved the zero-initialized mean


def test_same_seed_trains_identical_weights(two_runs, one_torch_thread):
    from stable_baselines3 import PPO

    a, b = two_runs
    assert (a / "agent" / "policy.safetensors").read_bytes() == (b / "agent" / "policy.safetensors").read_bytes()
    sa = PPO.load(a / "model.zip", device="cpu").policy.state_dict()
    sb = PPO.load(b / "model.zip", device="cpu").policy.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert np.array_equal(sa[k].numpy(), sb[k].numpy()), k
    assert (a / "evaluations.csv").read_text() == (b / "evaluations.csv").read_text()


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train_and_export(tmp_path, one_torch_thread, algo):
    from dhc_bench.agents.loading import load_agent

    overrides = {"eval": {"seeds": [0], "scenarios": ["wear"]}, "model": {"learning_starts": 16}, "progress_bar": False}
    cfg = build_config(algo, "DHC-Tracking-v0", "pid", "random", 1, timesteps=48, overrides=overrides)
    run = train(cfg, tmp_path)
    assert run == tmp_path / algo / f"DHC-Tracking-v0_pid_1_{run_hash(cfg)[:8]}"
    agent = load_agent(run / "agent")
    assert agent.metadata["algo"] == algo
    assert agent.spec.decision_period == cfg["residual"]["decision_period"]


def test_every_yaml_builds_a_valid_config():
    for algo in ALGOS:
        raw = yaml.safe_load((REPO / "train" / "hyperparams" / f"{algo}.yml").read_text())
        assert "default" in raw and "DHC-Tracking-v0" in raw
        hp = load_hyperparams(algo, "DHC-Tracking-v0")
        assert isinstance(hp["model"]["learning_rate"], float)  # 3.0e-4, not the string "3e-4"
        for base in BASES:
            cfg = build_config(algo, "DHC-Tracking-v0", base, "random", 0)
            assert cfg["algo"] == algo and cfg["base"] == base


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"bogus": 1}, "bogus"),
        ({"residual": {"decision_period": 0}}, "decision_period"),
        ({"residual": {"scale": 3.0}}, "scale"),
        ({"residual": {"colour": 1}}, "residual.colour"),
        ({"eval": {"scenarios": ["hot"]}}, "eval.scenarios"),
        ({"eval": {"freq": -1}}, "eval.freq"),
        ({"n_envs": 0}, "n_envs"),
        ({"model": {"seed": 3}}, "model.seed"),
        ({"model": {"policy_kwargs": {"activation_fn": "sigmoid"}}}, "activation_fn"),
    ],
)
def test_bad_config_raises_naming_the_field(overrides, field):
    with pytest.raises(ValueError, match=field):
        build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, overrides=overrides)


def test_bad_run_arguments():
    with pytest.raises(ValueError, match="task"):
        build_config("ppo", "CartPole-v1", "pid", "random", 0)
    with pytest.raises(ValueError, match="drift"):
        build_config("ppo", "DHC-Tracking-v0", "pid", "hot", 0)
    with pytest.raises(ValueError, match="n_timesteps"):
        build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=0)
    parser = add_train_arguments(argparse.ArgumentParser())
    with pytest.raises(SystemExit):
        parser.parse_args(["--algo", "dqn"])
    args = parser.parse_args(["--set", "residual.decision_period=3", "--set", "model.learning_rate=1.0e-4"])
    assert parse_overrides(args.overrides) == {"residual": {"decision_period": 3}, "model": {"learning_rate": 1e-4}}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_overrides(["residual.decision_period"])


def test_existing_run_folder_is_not_overwritten(tmp_path):
    cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=1)
    run = run_dir_for(cfg, tmp_path)
    run.mkdir(parents=True)
    (run / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="overwrite"):
        train(cfg, tmp_path)
    assert (run / "keep.txt").read_text() == "mine"


def test_run_folder_carries_the_run_hash_of_what_the_run_computes():
    cfg = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256)
    gamma = {"model": {"gamma": 0.9}}
    other = build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides=gamma)
    same = build_config(
        "ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=256, overrides={"vec": "dummy", "progress_bar": False}
    )
    assert run_dir_for(cfg, "r").name == f"DHC-Tracking-v0_pid_0_{run_hash(cfg)[:8]}"
    assert run_dir_for(other, "r") != run_dir_for(cfg, "r")  # a hyperparameter sweep never overwrites itself
    assert run_dir_for(same, "r") == run_dir_for(cfg, "r")  # how it runs is not what it computes


def test_env_kwargs_reach_the_config_and_are_checked():
    cfg = build_config("ppo", "DHC-Tracking-v1", "pid", "randomized", 0, overrides={"env_kwargs": {"delay": [1, 2]}})
    assert cfg["env_kwargs"] == {"delay": [1, 2]} and cfg["eval"]["env_id"] == "DHC-Tracking-v1"
    with pytest.raises(ValueError, match="env_kwargs"):
        build_config("ppo", "DHC-Tracking-v1", "pid", "randomized", 0, overrides={"env_kwargs": {"delay": [3, 1]}})
    with pytest.raises(ValueError, match=r"env_kwargs\.drift"):
        build_config("ppo", "DHC-Tracking-v1", "pid", "randomized", 0, overrides={"env_kwargs": {"drift": "none"}})


def test_export_of_an_outside_plain_model_has_full_authority(tmp_path, one_torch_thread):
    import gymnasium as gym
    from stable_baselines3 import PPO

    import dhc_env  # noqa: F401
    from dhc_bench.agents.loading import load_agent
    from dhc_bench.agents.residual import ResidualSpec
    from dhc_bench.cli import main

    assert ResidualSpec("none").scale == 1.0 and ResidualSpec("pid").scale == 0.05
    model = PPO("MlpPolicy", gym.make("DHC-Step-v0"), n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    model.save(tmp_path / "mine.zip")
    export = [
        "export",
        str(tmp_path / "mine.zip"),
        "--algo",
        "ppo",
        "--env",
        "DHC-Step-v0",
        "--out",
        str(tmp_path / "agent"),
    ]
    assert main(export) == 0
    agent = load_agent(tmp_path / "agent")
    assert agent.spec.base == "none" and agent.spec.scale == 1.0
    obs = np.random.default_rng(0).normal(0, 1, size=(50, 8)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(agent.predict(obs)[0], np.clip(expected, -1, 1), rtol=0, atol=1e-6)
    assert main(export) == 2
