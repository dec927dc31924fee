"""Train a residual PPO agent on top of the PID-B base, then load the exported agent and roll it out.

Uses the project's own training API, :mod:`dhc_bench.train.run`:

1. :func:`~dhc_bench.train.run.load_hyperparams` reads ``train/hyperparams/ppo.yml`` (its
   ``default`` block merged with the task's block);
2. :func:`~dhc_bench.train.run.build_config` turns it into the exact, validated run configuration
   (here with a few overrides for a small budget);
3. :func:`~dhc_bench.train.run.train` runs SB3 PPO and writes the run folder
   ``{out}/ppo/{task}_pid_{seed}_{hash8}/`` (``config.yml``, evaluations, ``agent/``);
4. :func:`dhc_bench.agents.loading.load_agent` rebuilds the agent from ``agent/`` (``agent.json`` +
   ``policy.safetensors``, no unpickling), and one episode of ``DHC-Step-v0`` is rolled out with it.

The residual network's last layer starts at zero, so an agent trained for only a few hundred steps
is still close to its PID-B base: ``--short`` checks the plumbing, not the learning. The
shipped agents were trained for 300k steps (``dhc-bench train``, about two minutes per run).

Run::

    python examples/train_residual.py --short              # 256 agent steps, in a temporary folder (deleted)
    python examples/train_residual.py --timesteps 50000 --out runs_example
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from dhc_bench.agents.loading import load_agent
from dhc_bench.eval.metrics import Trajectory, iae
from dhc_bench.eval.rollout import rollout
from dhc_bench.train.run import build_config, load_hyperparams, train


def small_budget_overrides(short: bool) -> dict[str, Any]:
    """Hyperparameter overrides that keep the run small.

    Parameters
    ----------
    short : bool
        A smoke-test budget: two envs, rollouts of 64 steps, one held-out evaluation seed.

    Returns
    -------
    dict
        Nested overrides for :func:`~dhc_bench.train.run.build_config` (what ``--set`` would give).
    """
    over: dict[str, Any] = {"progress_bar": False, "checkpoint_freq": 0}
    if short:
        over["n_envs"] = 2
        over["model"] = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}
        over["eval"] = {"scenarios": ["warmup"], "seeds": [1000], "freq": 0}
    return over


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python examples/train_residual.py [--short] [--out DIR] [--timesteps N]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few hundred agent steps, one eval seed (a smoke run)")
    parser.add_argument(
        "--out", default=None, help="root of the run folder, kept (default: a temporary folder, deleted at the end)"
    )
    parser.add_argument(
        "--timesteps", type=int, default=None, help="agent steps (default: 256 with --short, else 20000)"
    )
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # one torch thread: more are much slower on a small machine

    timesteps = args.timesteps or (256 if args.short else 20_000)
    if args.out is not None:
        run_and_load(Path(args.out), timesteps, args.seed, args.short)
    else:
        with tempfile.TemporaryDirectory(prefix="dhc-train-example-") as tmp:
            run_and_load(Path(tmp), timesteps, args.seed, args.short)
    return 0


def run_and_load(out: Path, timesteps: int, seed: int, short: bool) -> Path:
    """Train one residual PPO run under ``out``, load its exported agent and roll it out once.

    Parameters
    ----------
    out : Path
        Root of the run folder.
    timesteps : int
        Agent steps of the training.
    seed : int
        Training seed.
    short : bool
        Use the smoke-test budget of :func:`small_budget_overrides`.

    Returns
    -------
    Path
        The run folder.
    """
    task = "DHC-Tracking-v0"
    hp = load_hyperparams("ppo", task)
    net = hp["model"]["policy_kwargs"]["net_arch"]
    print(f"ppo.yml for {task}: n_timesteps {hp['n_timesteps']}, n_envs {hp['n_envs']}, net_arch {net}")
    cfg = build_config("ppo", task, "pid", "random", seed, timesteps=timesteps, overrides=small_budget_overrides(short))
    run = train(cfg, out, overwrite=True)
    print(f"trained {timesteps} agent steps; run folder: {run}")

    agent_dir = run / "agent"
    agent = load_agent(agent_dir)  # validated agent.json + safetensors weights, no pickle
    print(f"loaded agent from {agent_dir} (base {agent.spec.base}, scale {agent.spec.scale})")
    episode = rollout(lambda env: load_agent(agent_dir, env), "DHC-Step-v0", seed=0)
    j = iae(Trajectory.from_infos(episode.infos))
    print(f"DHC-Step-v0 rollout of the loaded agent: IAE = {j * 1e6:.3f} um*s, terminated = {episode.terminated}")
    return run


if __name__ == "__main__":
    raise SystemExit(main())
