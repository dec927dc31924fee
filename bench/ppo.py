"""Section 6: SB3 PPO training steps per second on the native vector env against ``DummyVecEnv``."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from dhc_bench.bench.context import BenchContext, Section, summary

__all__ = ["PPO_CASES", "bench_ppo", "time_ppo"]


#: Cases of section 6: (label, number of envs, PPO keyword arguments). The first is the headline:
#: PPO's defaults with a short rollout on 8 envs; the others are collection-bound (one epoch, one
#: minibatch per rollout), on 8 and on 64 envs.
PPO_CASES: tuple[tuple[str, int, dict[str, Any]], ...] = (
    ("defaults, n_steps 64", 8, {"n_steps": 64, "batch_size": 64}),
    ("n_steps 64, 1 epoch, batch 512", 8, {"n_steps": 64, "batch_size": 512, "n_epochs": 1}),
    ("n_steps 64, 1 epoch, batch 4096", 64, {"n_steps": 64, "batch_size": 4096, "n_epochs": 1}),
)


def time_ppo(make_venv: Callable[[], Any], config: dict[str, Any], total: int) -> dict[str, float]:
    """Wall time of ``learn(total)`` and of its rollout phases, after one warm-up rollout and update.

    The model is built, and learns one rollout (torch's and the env's first calls), outside the timing.

    Parameters
    ----------
    make_venv : callable
        Builds the SB3 vector env to train on (closed after the run).
    config : dict
        Keyword arguments of ``stable_baselines3.PPO`` (``n_steps`` required: the warm-up learns
        ``n_steps * num_envs`` steps).
    total : int
        Timesteps of the timed ``learn`` call, >= 1.

    Returns
    -------
    dict
        ``steps`` (timesteps learned), ``wall`` [s], ``collect`` (the rollout phases' time) [s],
        ``steps_per_s`` and ``collect_steps_per_s`` [1/s].
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    class _RolloutClock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.collect = 0.0
            self._t0 = 0.0

        def _on_rollout_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.collect += time.perf_counter() - self._t0

        def _on_step(self) -> bool:
            return True

    venv = make_venv()
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **config)
    model.learn(config["n_steps"] * venv.num_envs)  # warm-up
    start = model.num_timesteps
    clock = _RolloutClock()
    t0 = time.perf_counter()
    model.learn(total, callback=clock, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    venv.close()
    steps = model.num_timesteps - start
    return {
        "steps": steps,
        "wall": wall,
        "collect": clock.collect,
        "steps_per_s": steps / wall,
        "collect_steps_per_s": steps / clock.collect,
    }


def bench_ppo(ctx: BenchContext) -> Section:
    """SB3 PPO training steps per second: native vector env (SB3 adapter) vs ``DummyVecEnv``.

    Both train ``MlpPolicy`` on DHC-Step-v0, seed 0, one torch thread, in each case of
    :data:`PPO_CASES` (the same number of envs for both); ``DummyVecEnv`` holds ``gym.make`` envs
    in SB3's ``Monitor`` (``make_vec_env``), the adapter is wrapped in ``VecMonitor``
    (:func:`dhc_env.sb3.make_sb3_vec_env`). A callback clocks the rollout (collection) phases.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` selects 1 repeat of 8 rollouts (1 on 64 envs) instead of 3 of 8 (2 on 64 envs).

    Returns
    -------
    Section
        Rows per case and vectorization: training steps/s over ``learn`` (total) and over the
        rollout phases only, with the ratio native / DummyVecEnv.
    """
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    import dhc_env  # noqa: F401  (registers the DHC environments)
    from dhc_env.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    repeats = 1 if ctx.quick else 3
    data: dict[str, Any] = {"repeats": repeats, "cases": {}}
    rows = []
    for label, n, config in PPO_CASES:
        rollout = config["n_steps"] * n
        total = rollout * (8 if n <= 8 else (1 if ctx.quick else 2))
        makers = {
            "DummyVecEnv": lambda n=n: make_vec_env("DHC-Step-v0", n_envs=n, seed=0),
            "native (dhc_env.sb3)": lambda n=n: make_sb3_vec_env("DHC-Step-v0", n_envs=n, seed=0),
        }
        res: dict[str, dict[str, Any]] = {}
        for vname, make in makers.items():
            ctx.log(f"ppo: {label}, {n} envs, {vname}")
            runs = [time_ppo(make, config, total) for _ in range(repeats)]
            res[vname] = {
                "runs": runs,
                "steps_per_s": summary([r["steps_per_s"] for r in runs]),
                "collect_steps_per_s": summary([r["collect_steps_per_s"] for r in runs]),
            }
        base = res["DummyVecEnv"]
        for vname, r in res.items():
            tot, col = r["steps_per_s"], r["collect_steps_per_s"]
            rows.append(
                [
                    label,
                    str(n),
                    vname,
                    f"{tot['median']:,.0f}",
                    f"{tot['min']:,.0f} - {tot['max']:,.0f}",
                    f"{tot['median'] / base['steps_per_s']['median']:.2f}",
                    f"{col['median']:,.0f}",
                    f"{col['median'] / base['collect_steps_per_s']['median']:.2f}",
                ]
            )
        data["cases"][f"{label}, {n} envs"] = {"n_envs": n, "config": config, "total_timesteps": total, **res}

    def ratio(case: dict[str, Any], key: str) -> float:
        return case["native (dhc_env.sb3)"][key]["median"] / case["DummyVecEnv"][key]["median"]

    cases = list(data["cases"].values())
    return Section(
        key="ppo",
        title=f"6. PPO training throughput on DHC-Step-v0, torch 1 thread ({repeats} repeats)",
        columns=[
            "PPO config",
            "envs",
            "vectorization",
            "steps/s (learn)",
            "spread",
            "x Dummy",
            "steps/s (rollouts)",
            "x Dummy (rollouts)",
        ],
        rows=rows,
        data=data,
        notes=[
            f"goal >= 2x: PPO defaults, 8 envs: {ratio(cases[0], 'steps_per_s'):.2f}x over learn(); "
            f"collection-bound: {ratio(cases[1], 'steps_per_s'):.2f}x on 8 envs, "
            f"{ratio(cases[2], 'steps_per_s'):.2f}x on 64 envs.",
            "rollouts: policy forward, env steps, buffer; the rest of learn() is the gradient phase, which the "
            "env does not touch. DummyVecEnv also deep-copies every info dict each step.",
        ],
    )
