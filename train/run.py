"""Training runs of residual agents: ``dhc-bench train`` (also ``python -m dhc_bench train``).

One run trains one SB3 agent (``--algo``) on the residual task of one base (``--base``) on one
task (``--task``, by default the randomized ``DHC-Tracking-v0``) under one drift scenario
(``--drift``, by default ``random``) from one seed, and writes everything to
``{out}/{algo}/{task}_{base}_{seed}_{hash8}/`` (``hash8``: the first 8 hex digits of
:func:`run_hash`, the configuration's hash without its execution-only keys, so that runs of
different hyperparameters never share a folder):

=========================  =====================================================================
``config.yml``             the exact configuration it ran with (CLI arguments + YAML + overrides)
``run_info.json``          wall time, steps/s, package versions, the config's SHA-256
``tb/``                    TensorBoard logs (when ``tensorboard`` is installed)
``evaluations.csv``        periodic evaluation on held-out drift scenarios (IAE per scenario/seed)
``eval_final.json``        the same evaluation of the final model
``checkpoints/``           SB3 checkpoints every ``checkpoint_freq`` agent steps
``model.zip``              SB3's final model (pickled; for resuming training only)
``vecnormalize.pkl``       the reward normalizer's statistics (resuming only; not used to act)
``agent/``                 the shipped agent: ``agent.json`` + ``policy.safetensors``, loaded with
                           :func:`dhc_bench.agents.loading.load_agent` without unpickling
=========================  =====================================================================

Hyperparameters live in ``train/hyperparams/{algo}.yml``, keyed by env ID with a ``default``
block; the env ID's block is merged over ``default`` (nested mappings key by key), then
``--set key.sub=value`` overrides (values parsed as YAML) are applied. All step counts
(``n_timesteps``, ``eval.freq``, ``checkpoint_freq``) are **agent** steps (SB3 ``total_timesteps``);
one agent step is ``residual.decision_period`` env steps of 1 ms. The configuration is built,
validated and hashed by :mod:`dhc_bench.train.config`, whose public names this module re-exports.

``env_kwargs`` are keyword arguments of the training env (e.g. ``{delay: [1, 2]}``: a delay of 1
or 2 control periods drawn per episode on the v1 plant); ``vec`` chooses how the ``n_envs``
training envs are stepped: ``native`` (default) steps them in one
:class:`~dhc_env.vector.DHCVectorEnv` through
:class:`~dhc_bench.agents.residual_vec.ResidualVecEnv`, ``dummy`` in SB3's ``DummyVecEnv`` of
:class:`~dhc_bench.agents.residual.ResidualWrapper` envs. Both give the same observations,
rewards and dones, hence the same trained weights for the same seed; ``vec`` and
``progress_bar`` are therefore left out of the run hash (:data:`EXECUTION_KEYS`).
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import platform
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from dhc_bench.train.config import (
    ALGOS,
    BASES,
    EXECUTION_KEYS,
    HYPERPARAMS_DIR,
    MAX_DECISION_PERIOD,  # noqa: F401  (the bounds, public here before the split)
    MAX_ENVS,  # noqa: F401
    MAX_SEED,  # noqa: F401
    VEC_ENGINES,
    build_config,
    config_schema,
    config_sha256,
    env_kwargs_of,
    is_finished,
    load_hyperparams,
    parse_overrides,
    residual_spec_of,
    run_dir_for,
    run_hash,
    validate_config,
)

__all__ = [
    "ALGOS",
    "BASES",
    "EXECUTION_KEYS",
    "HYPERPARAMS_DIR",
    "VEC_ENGINES",
    "add_train_arguments",
    "build_config",
    "config_schema",
    "config_sha256",
    "env_kwargs_of",
    "is_finished",
    "load_hyperparams",
    "parse_overrides",
    "run_dir_for",
    "run_hash",
    "run_train",
    "train",
]


# ----- the run -----------------------------------------------------------------------------------
def _model_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    from dhc_bench.agents.loading import activation_class

    kw = copy.deepcopy(dict(cfg["model"]))
    pk = dict(kw.pop("policy_kwargs", {}) or {})
    if "activation_fn" in pk:
        pk["activation_fn"] = activation_class(pk["activation_fn"])
    if cfg["algo"] in ("sac", "td3") and "action_noise_std" in kw:
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(kw.pop("action_noise_std"))
        kw["action_noise"] = NormalActionNoise(np.zeros(1), std * np.ones(1))
    if pk:
        kw["policy_kwargs"] = pk
    return kw


def _evaluate(model: Any, spec: Any, eval_cfg: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Deterministic episodes of the model as a :class:`ResidualAgent` on the raw eval envs.

    The policy is a snapshot of the model's actor (:func:`~dhc_bench.agents.loading.actor_of`),
    the network an exported agent runs, at a quarter of the cost of SB3's ``predict`` per step.
    """
    from dhc_bench.agents.loading import actor_of
    from dhc_bench.agents.residual import ResidualAgent, make_base
    from dhc_bench.eval.metrics import Trajectory, iae
    from dhc_bench.eval.rollout import rollout

    actor = actor_of(model)
    rows = []
    for scen in eval_cfg["scenarios"]:
        for s in eval_cfg["seeds"]:
            ep = rollout(
                lambda env: ResidualAgent(make_base(spec.base, env, **spec.base_kwargs), actor, spec),
                eval_cfg["env_id"],
                seed=s,
                env_kwargs={**env_kwargs_of({"env_kwargs": eval_cfg.get("env_kwargs")}), "drift": scen},
            )
            rows.append(
                {
                    "env_id": eval_cfg["env_id"],
                    "scenario": scen,
                    "seed": s,
                    "iae": iae(Trajectory.from_infos(ep.infos)),
                    "total_reward": ep.total_reward,
                    "terminated": int(ep.terminated),
                }
            )
    return rows


def _make_callbacks(cfg: Mapping[str, Any], spec: Any, run: Path) -> tuple[list[Any], Any]:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class HeldOutEval(BaseCallback):
        """Evaluate on held-out drift scenarios at the start, every ``freq`` agent steps, and at the end."""

        def __init__(self) -> None:
            super().__init__()
            self.freq = cfg["eval"]["freq"]
            self.next_eval: float = 0  # math.inf when evaluation is off
            self.eval_time = 0.0
            self.collect_time = 0.0  # rollout phases of learn(), without the evaluations inside them
            self._rollout_t0 = self._rollout_eval0 = 0.0
            self.path = run / "evaluations.csv"
            self.fields = ["timesteps", "env_id", "scenario", "seed", "iae", "total_reward", "terminated"]
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, self.fields).writeheader()

        def run_eval(self) -> list[dict[str, Any]]:
            t0 = time.perf_counter()
            rows = _evaluate(self.model, spec, cfg["eval"])
            self.eval_time += time.perf_counter() - t0
            with open(self.path, "a", newline="") as f:
                w = csv.DictWriter(f, self.fields)
                for r in rows:
                    w.writerow({"timesteps": self.num_timesteps, **r})
            for scen in cfg["eval"]["scenarios"]:
                vals = [r["iae"] for r in rows if r["scenario"] == scen]
                self.logger.record(f"eval/{scen}_iae_um_s", 1e6 * sum(vals) / len(vals))
            return rows

        def _on_rollout_start(self) -> None:
            self._rollout_t0, self._rollout_eval0 = time.perf_counter(), self.eval_time

        def _on_rollout_end(self) -> None:
            spent = time.perf_counter() - self._rollout_t0
            self.collect_time += spent - (self.eval_time - self._rollout_eval0)

        def _on_training_start(self) -> None:
            self.run_eval()
            self.logger.dump(self.num_timesteps)
            self.next_eval = self.freq if self.freq > 0 else math.inf

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.run_eval()
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += self.freq
            return True

    evaluator = HeldOutEval()
    callbacks: list[Any] = [evaluator]
    if cfg["checkpoint_freq"] > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, cfg["checkpoint_freq"] // cfg["n_envs"]),
                save_path=str(run / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=cfg["normalize_reward"],
            )
        )
    return callbacks, evaluator


def train(
    cfg: Mapping[str, Any], out: str | Path = "runs", overwrite: bool = False, callbacks: Sequence[Any] = ()
) -> Path:
    """Run one training from a validated configuration (:func:`build_config`).

    Parameters
    ----------
    cfg : mapping
        The configuration.
    out : str or Path
        Root folder of the runs; the run goes to :func:`run_dir_for`.
    overwrite : bool
        Replace an existing, non-empty run folder (otherwise ``FileExistsError``).
    callbacks : sequence of stable_baselines3 BaseCallback, optional
        Extra callbacks of ``learn()``, after the run's own (e.g. the intermediate evaluations of
        ``dhc-bench tune``); not part of the configuration or its hash.

    Returns
    -------
    Path
        The run folder. An interrupted run (``KeyboardInterrupt``) removes its folder.
    """
    import torch

    torch.set_num_threads(1)  # two threads are ~10x slower on small 2-core machines
    cfg = dict(cfg)
    validate_config(cfg)
    run = run_dir_for(cfg, out)
    if run.exists() and any(run.iterdir()):
        if not overwrite:
            raise FileExistsError(f"run folder {run} exists and is not empty; pass --overwrite to replace it")
        shutil.rmtree(run)
    run.mkdir(parents=True, exist_ok=True)
    try:
        return _train_in(cfg, run, callbacks)
    except KeyboardInterrupt:
        # an interrupted run has no agent and would block a rerun: leave no partial folder behind
        shutil.rmtree(run, ignore_errors=True)
        raise


def _train_in(cfg: dict[str, Any], run: Path, extra_callbacks: Sequence[Any] = ()) -> Path:
    import gymnasium
    import numpy as np
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import dhc_env
    from dhc_bench.agents.loading import export_agent
    from dhc_bench.agents.residual import ResidualWrapper, zero_init_residual
    from dhc_bench.agents.residual_vec import make_residual_vec_env

    (run / "config.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    digest = config_sha256(cfg)
    rhash = run_hash(cfg)
    spec = residual_spec_of(cfg)

    env_kwargs = {"drift": cfg["drift"], **env_kwargs_of(cfg)}

    def make_env() -> ResidualWrapper:
        return ResidualWrapper(gymnasium.make(cfg["task"], **env_kwargs), **spec.wrapper_kwargs())

    relative_floor = float(cfg["residual"].get("relative_cost_floor", 0.0))
    if relative_floor > 0.0 and cfg["vec"] != "native":
        raise ValueError("residual.relative_cost_floor needs vec: native (a twin env runs its episodes under the base)")
    if cfg["vec"] == "native":
        venv = make_residual_vec_env(
            cfg["task"],
            cfg["n_envs"],
            cfg["seed"],
            env_kwargs=env_kwargs,
            twin=relative_floor > 0.0,
            **spec.wrapper_kwargs(),
        )
    else:
        venv = make_vec_env(make_env, n_envs=cfg["n_envs"], seed=cfg["seed"])
    penalty = float(cfg["residual"].get("action_penalty", 0.0))
    rate_penalty = float(cfg["residual"].get("rate_penalty", 0.0))
    if penalty > 0.0 or rate_penalty > 0.0:
        from dhc_bench.train.shaping import ResidualPenalty

        venv = ResidualPenalty(venv, penalty, spec.decision_period, rate_penalty)
    log_floor = float(cfg["residual"].get("log_cost_floor", 0.0))
    if log_floor > 0.0:
        from dhc_bench.train.shaping import LogCostReward

        venv = LogCostReward(venv, log_floor)
    if relative_floor > 0.0:
        from dhc_bench.train.shaping import RelativeCostReward

        venv = RelativeCostReward(venv, relative_floor)
    if cfg["normalize_reward"]:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=cfg["model"].get("gamma", 0.99))
    try:
        import tensorboard  # noqa: F401

        tb_log: str | None = str(run / "tb")
    except ImportError:
        tb_log = None
    if cfg["algo"] == "recurrent-ppo":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError:
            raise ImportError("--algo recurrent-ppo needs sb3-contrib: pip install 'dhc-bench[contrib]'") from None
        algo_cls: Any = RecurrentPPO
    else:
        algo_cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[cfg["algo"]]
    model = algo_cls(
        cfg["policy"], venv, seed=cfg["seed"], device="cpu", tensorboard_log=tb_log, verbose=0, **_model_kwargs(cfg)
    )
    zero_init_residual(model)
    callbacks, evaluator = _make_callbacks(cfg, spec, run)
    callbacks.extend(extra_callbacks)
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=cfg["n_timesteps"], callback=callbacks, progress_bar=cfg["progress_bar"], tb_log_name="run"
    )
    learn_time = time.perf_counter() - t0
    learn_eval_time = evaluator.eval_time  # evaluations during learn(), not the final one below
    collect_time = evaluator.collect_time
    model.save(run / "model.zip")
    if cfg["normalize_reward"]:
        venv.save(str(run / "vecnormalize.pkl"))
    final = evaluator.run_eval()
    (run / "eval_final.json").write_text(json.dumps(final, indent=2) + "\n")
    training = {
        "env_id": cfg["task"],
        "drift": cfg["drift"],
        "seed": cfg["seed"],
        "timesteps": int(model.num_timesteps),
        "config_sha256": digest,
        "run_hash": rhash,
    }
    if cfg.get("env_kwargs"):
        training["env_kwargs"] = dict(cfg["env_kwargs"])
    export_agent(model, run / "agent", spec, cfg["algo"], training)
    venv.close()
    agent_steps = int(model.num_timesteps)
    train_time = max(learn_time - learn_eval_time, 1e-9)
    info = {
        "config_sha256": digest,
        "run_hash": rhash,
        "vec": cfg["vec"],
        "n_envs": cfg["n_envs"],
        "agent_steps": agent_steps,
        "env_steps_approx": agent_steps * spec.decision_period,
        "decision_period": spec.decision_period,
        "learn_wall_time_s": round(learn_time, 3),
        "eval_wall_time_s": round(evaluator.eval_time, 3),
        "learn_eval_wall_time_s": round(learn_eval_time, 3),
        "train_wall_time_s": round(train_time, 3),
        "collect_wall_time_s": round(collect_time, 3),
        "update_wall_time_s": round(max(train_time - collect_time, 0.0), 3),
        "total_wall_time_s": round(time.perf_counter() - t0, 3),
        "agent_steps_per_s": round(agent_steps / train_time, 1),
        "env_steps_per_s": round(agent_steps * spec.decision_period / train_time, 1),
        "final_eval_mean_iae": float(np.mean([r["iae"] for r in final])) if final else None,
        "torch_threads": torch.get_num_threads(),
        "versions": {
            "python": platform.python_version(),
            "dhc_env": dhc_env.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "gymnasium": gymnasium.__version__,
            "numpy": np.__version__,
        },
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    (run / "run_info.json").write_text(json.dumps(info, indent=2) + "\n")
    return run


# ----- command line ------------------------------------------------------------------------------
def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench train`` to ``parser`` (and set ``func`` to :func:`run_train`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("train")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="SB3 algorithm (default: ppo)")
    parser.add_argument(
        "--base", choices=BASES, default="pid", help="base controller; 'none' = plain RL (default: pid)"
    )
    parser.add_argument("--task", default="DHC-Tracking-v0", help="training env ID (default: DHC-Tracking-v0)")
    parser.add_argument("--drift", default="random", help="drift scenario of the training env (default: random)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--timesteps", type=int, default=None, help="agent steps (default: the YAML's n_timesteps)")
    parser.add_argument("--out", default="runs", help="root of the run folders (default: runs)")
    parser.add_argument("--hyperparams", default=None, help="YAML file instead of train/hyperparams/{algo}.yml")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a hyperparameter, e.g. --set residual.decision_period=2 --set model.learning_rate=1e-4",
    )
    parser.add_argument(
        "--vec",
        choices=VEC_ENGINES,
        default=None,
        help="training envs: native (one DHCVectorEnv, default) or dummy (SB3 DummyVecEnv); same results",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    parser.set_defaults(func=_cmd_train)
    return parser


def _cmd_train(args: argparse.Namespace) -> int:
    run_train(args)
    return 0


def run_train(args: argparse.Namespace) -> Path:
    """Build the configuration from parsed ``dhc-bench train`` arguments and run it.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser set up with :func:`add_train_arguments`.

    Returns
    -------
    Path
        The run folder.
    """
    overrides = parse_overrides(getattr(args, "overrides", []) or [])
    if getattr(args, "vec", None) is not None:
        overrides["vec"] = args.vec
    cfg = build_config(
        args.algo,
        args.task,
        args.base,
        args.drift,
        args.seed,
        timesteps=args.timesteps,
        overrides=overrides,
        hyperparams=getattr(args, "hyperparams", None),
    )
    run = train(cfg, args.out, overwrite=getattr(args, "overwrite", False))
    print(f"run folder: {run}")
    return run
