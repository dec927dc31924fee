"""Section 1: median time of one ``env.step``, DHC-Step-v0 and -v1 against Pendulum-v1 in the same process."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, summary

__all__ = ["bench_env_step", "time_env"]


def time_env(env: Any, action: np.ndarray, n_steps: int, repeats: int) -> list[float]:
    """Median per-call ``env.step`` time [s] of each repeat of ``n_steps`` steps.

    Each call is timed alone; resets (at the start of a repeat and after an episode end) are not
    timed. A warm-up of 200 steps precedes the repeats.

    Parameters
    ----------
    env : gymnasium.Env
        The environment to time (any Gymnasium env; reset with ``seed=0`` for the warm-up and
        ``seed=r`` for repeat ``r``).
    action : numpy.ndarray
        The constant action of every step, in the env's action space.
    n_steps : int
        Timed steps per repeat, >= 1.
    repeats : int
        Number of repeats, >= 1.

    Returns
    -------
    list of float
        The median time of one ``step`` call [s], one per repeat.
    """
    clock = time.perf_counter
    env.reset(seed=0)
    for _ in range(200):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    out = []
    per_call = np.empty(n_steps)
    for r in range(repeats):
        env.reset(seed=r)
        for i in range(n_steps):
            t0 = clock()
            _, _, term, trunc, _ = env.step(action)
            per_call[i] = clock() - t0
            if term or trunc:
                env.reset()
        out.append(float(np.median(per_call)))
    return out


def bench_env_step(ctx: BenchContext) -> Section:
    """Median time of one ``env.step``: DHC-Step-v0 against Pendulum-v1, same process.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` selects 3 repeats of 1000 steps instead of 7 of 2000.

    Returns
    -------
    Section
        Rows per env (through ``gym.make`` and unwrapped): median, min and max over repeats of the
        per-repeat median step time [us], steps/s, and the ratio to Pendulum-v1.
    """
    import gymnasium as gym

    import dhc_env  # noqa: F401  (registers the DHC environments)

    n_steps, repeats = (1000, 3) if ctx.quick else (2000, 7)
    cases = [
        ("DHC-Step-v0", "gym.make", np.array([0.01], dtype=np.float32)),
        ("DHC-Step-v1", "gym.make", np.array([0.01], dtype=np.float32)),
        ("Pendulum-v1", "gym.make", np.array([0.5], dtype=np.float32)),
    ]
    data: dict[str, Any] = {"n_steps": n_steps, "repeats": repeats}
    for env_id, _, action in cases:
        for kind in ("gym.make", "unwrapped"):
            ctx.log(f"env.step: {env_id} ({kind})")
            env = gym.make(env_id)
            target = env if kind == "gym.make" else env.unwrapped
            data[f"{env_id} ({kind})"] = summary(time_env(target, action, n_steps, repeats))
            env.close()
    rows = []
    for env_id, _, _ in cases:
        for kind in ("gym.make", "unwrapped"):
            s = data[f"{env_id} ({kind})"]
            ref = data[f"Pendulum-v1 ({kind})"]["median"]
            rows.append(
                [
                    env_id,
                    kind,
                    fmt_us(s["median"]),
                    f"{fmt_us(s['min'])} - {fmt_us(s['max'])}",
                    f"{1.0 / s['median']:,.0f}",
                    f"{s['median'] / ref:.2f}",
                ]
            )
    ratio = data["DHC-Step-v0 (gym.make)"]["median"] / data["Pendulum-v1 (gym.make)"]["median"]
    data["ratio_dhc_over_pendulum"] = ratio
    ratio_v1 = data["DHC-Step-v1 (gym.make)"]["median"] / data["Pendulum-v1 (gym.make)"]["median"]
    data["ratio_dhc_v1_over_pendulum"] = ratio_v1
    ctx.cache["env_step_median"] = data["DHC-Step-v0 (gym.make)"]["median"]
    return Section(
        key="env_step",
        title=f"1. env.step time ({repeats} repeats x {n_steps} steps, median per call)",
        columns=["env", "wrapping", "median [us]", "spread over repeats [us]", "steps/s", "x Pendulum"],
        rows=rows,
        data=data,
        notes=[
            f"DHC-Step-v0 / Pendulum-v1 through gym.make: {ratio:.2f}x "
            "(DHC: RK4 x 20 substeps per 1 ms step, numba kernel; constant action 0.01).",
            f"DHC-Step-v1 (realistic sensors, 1 period of delay) / Pendulum-v1: {ratio_v1:.2f}x "
            f"(goal <= 1.0: {'met' if ratio_v1 <= 1.0 else 'MISSED'}).",
        ],
    )
