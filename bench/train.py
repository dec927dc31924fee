"""Section 7: ``dhc-bench train`` (residual PPO on PID-B, DHC-Tracking-v1), native vector env vs ``DummyVecEnv``."""

from __future__ import annotations

import tempfile
import time
from typing import Any

from dhc_bench.bench.context import BenchContext, Section, summary

__all__ = ["RECIPES", "TRAIN_BUDGET", "bench_train", "time_train"]

#: The two recipes of section 7: (label, ``--set`` overrides). The same PPO update (4096 agent steps
#: per rollout, minibatch 256, 10 epochs); ``v1.0`` is the recipe of the first v1 agents (4 envs of
#: 1024 steps), ``default`` today's ``train/hyperparams/ppo.yml`` (32 envs of 128 steps).
RECIPES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("v1.0 recipe (4 envs x 1024 steps)", {"n_envs": 4, "model": {"n_steps": 1024}}),
    ("default recipe (32 envs x 128 steps)", {}),
)
#: Agent steps of each timed run: 16 PPO updates of 4096 steps, with the recipe's evaluations (at 0
#: and 50k steps, and the final one).
TRAIN_BUDGET: int = 16 * 4096

#: The training task of the shipped residual agents (train/sweeps/agents_v1.yml).
_TASK: dict[str, Any] = {"algo": "ppo", "task": "DHC-Tracking-v1", "base": "pid", "drift": "randomized", "seed": 0}
_COMMON = {"env_kwargs": {"delay": [1, 2]}, "progress_bar": False, "checkpoint_freq": 0}


def time_train(overrides: dict[str, Any], timesteps: int | None) -> dict[str, float]:
    """Wall time of one :func:`dhc_bench.train.run.train` (build, learn, final evaluation, export).

    Parameters
    ----------
    overrides : dict
        Nested ``--set`` overrides on top of the shipped agents' task (:data:`_COMMON`).
    timesteps : int or None
        Agent steps; ``None``: the recipe's ``n_timesteps``.

    Returns
    -------
    dict
        ``steps`` [agent steps], ``wall`` [s] of the whole call, ``learn`` [s] of ``learn()`` and its
        parts [s] (``eval``: the evaluations inside it, ``collect``: the rollouts without them, ``update``: the
        gradient phase), ``steps_per_s`` over ``learn()`` and ``n_envs``.
    """
    import json

    from dhc_bench.train.config import build_config, deep_merge
    from dhc_bench.train.run import train

    cfg = build_config(**_TASK, timesteps=timesteps, overrides=deep_merge(_COMMON, overrides))
    with tempfile.TemporaryDirectory(prefix="dhc-bench-train-") as tmp:
        t0 = time.perf_counter()
        run = train(cfg, out=tmp)
        wall = time.perf_counter() - t0
        info = json.loads((run / "run_info.json").read_text())
    return {
        "steps": info["agent_steps"],
        "wall": wall,
        "learn": info["learn_wall_time_s"],
        "eval": info["learn_eval_wall_time_s"],
        "collect": info["collect_wall_time_s"],
        "update": info["update_wall_time_s"],
        "steps_per_s": info["agent_steps"] / info["learn_wall_time_s"],
        "n_envs": info["n_envs"],
    }


def bench_train(ctx: BenchContext) -> Section:
    """``dhc-bench train`` env-steps/s: each recipe on the native vector env and on ``DummyVecEnv``.

    Every run trains PPO residual on PID-B on DHC-Tracking-v1 (randomized scenario, 1-2 periods of
    delay, seed 0, one torch thread) for :data:`TRAIN_BUDGET` agent steps, through the same
    :func:`~dhc_bench.train.run.train` that ``dhc-bench train`` calls, with ``vec: native``
    (:class:`~dhc_bench.agents.residual_vec.ResidualVecEnv`) or ``vec: dummy`` (SB3's ``DummyVecEnv``
    of :class:`~dhc_bench.agents.residual.ResidualWrapper` envs; the same results). The reference of
    the ratios is the v1.0 recipe on ``DummyVecEnv``. A full run (not ``quick``) also times the
    default recipe at its full budget, as ``dhc-bench train`` runs it.

    Parameters
    ----------
    ctx : BenchContext
        ``quick``: 1 repeat and no full-budget run; otherwise 2 repeats and the full run.

    Returns
    -------
    Section
        Rows per recipe and vectorization: steps/s over ``learn()`` and the ratio to the reference.
    """
    repeats = 1 if ctx.quick else 2
    data: dict[str, Any] = {"repeats": repeats, "budget": TRAIN_BUDGET, "cases": {}}
    rows = []
    ref = None
    for label, over in RECIPES:
        for vec in ("dummy", "native"):
            ctx.log(f"train: {label}, {vec}")
            runs = [time_train({**over, "vec": vec}, TRAIN_BUDGET) for _ in range(repeats)]
            rate = summary([r["steps_per_s"] for r in runs])
            ref = ref or rate["median"]
            data["cases"][f"{label}, {vec}"] = {"overrides": over, "vec": vec, "runs": runs, "steps_per_s": rate}
            part = {k: summary([r[k] for r in runs])["median"] for k in ("collect", "update", "eval")}
            rows.append(
                [
                    label,
                    vec,
                    f"{rate['median']:,.0f}",
                    f"{rate['min']:,.0f} - {rate['max']:,.0f}",
                    f"{rate['median'] / ref:.2f}",
                    f"{part['collect']:.1f}",
                    f"{part['update']:.1f}",
                    f"{part['eval']:.1f}",
                ]
            )
    cases = data["cases"]
    keys = list(cases)
    same = cases[keys[1]]["steps_per_s"]["median"] / cases[keys[0]]["steps_per_s"]["median"]
    same_new = cases[keys[3]]["steps_per_s"]["median"] / cases[keys[2]]["steps_per_s"]["median"]
    recipe = cases[keys[3]]["steps_per_s"]["median"] / cases[keys[0]]["steps_per_s"]["median"]
    best = cases[keys[3]]["runs"]
    ceiling = summary([r["steps"] / r["update"] for r in best])["median"] / cases[keys[0]]["steps_per_s"]["median"]
    notes = [
        f"goal >= 2x over learn() on DummyVecEnv: the default recipe on the native env is {recipe:.2f}x the v1.0 "
        f"recipe on DummyVecEnv; with the same recipe, native / dummy is {same:.2f}x (v1.0) and {same_new:.2f}x "
        "(default).",
        f"the gradient phase alone (PPO's 10 epochs of minibatch 256, which the env does not touch) bounds the "
        f"ratio: with free rollouts and no evaluations the default recipe would be {ceiling:.2f}x.",
        "learn() includes the recipe's evaluations (4 deterministic episodes at 0 and 50k steps).",
    ]
    if not ctx.quick:
        ctx.log("train: the default recipe, full budget")
        full = time_train({}, None)
        data["full_default"] = full
        notes.append(
            f"goal <= 60 s: the default recipe's full run ({full['steps']:,} agent steps, native) took "
            f"{full['wall']:.1f} s from configuration to exported agent (learn() {full['learn']:.1f} s)."
        )
    return Section(
        key="train",
        title=f"7. dhc-bench train: PPO residual on PID-B, DHC-Tracking-v1, {TRAIN_BUDGET:,} agent steps "
        f"({repeats} repeats)",
        columns=[
            "recipe",
            "vec",
            "agent steps/s (learn)",
            "spread",
            "x v1.0 on dummy",
            "rollouts [s]",
            "updates [s]",
            "evaluations [s]",
        ],
        rows=rows,
        data=data,
        notes=notes,
    )
