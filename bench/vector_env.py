"""Section 4: env-steps per second of the native vector env against Gymnasium's ``SyncVectorEnv``."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, summary
from dhc_bench.bench.kernel import time_kernel

__all__ = ["VECTOR_GOAL", "bench_vector_env", "vector_timer"]


#: Goal of the vector env at N = 1024 on this machine's 2 cores [env-steps/s].
VECTOR_GOAL: float = 1e6


def vector_timer(env: Any, steps: int) -> Callable[[int], float]:
    """A function ``repeat -> time per env.step [s]`` over ``steps`` steps (constant action 0.01).

    Each repeat starts from ``reset(seed=repeat)``; a warm-up (and compilation) runs first.

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        The vector env to time (native or ``SyncVectorEnv``); warmed up here, before the timer is returned.
    steps : int
        Vector steps of each timed repeat, >= 1.

    Returns
    -------
    callable
        ``run(repeat) -> float``: the mean time of one vector ``step`` [s] over ``steps`` steps.
    """
    action = np.full(env.action_space.shape, 0.01, dtype=np.float32)
    env.reset(seed=0)
    for _ in range(max(3, steps // 10)):
        env.step(action)

    def run(r: int) -> float:
        env.reset(seed=r)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        return (time.perf_counter() - t0) / steps

    return run


def bench_vector_env(ctx: BenchContext) -> Section:
    """Env-steps per second of the native vector env at N = 1, 64, 1024 (and of ``SyncVectorEnv``).

    Each repeat steps ``DHC-Step-v0`` from rest with a constant action for a fixed number of vector
    steps (no episode end within a repeat); the cases run round-robin, so that load from other
    processes hits them alike. The kernel alone (:func:`dhc_env.plant.step_batch` on one thread,
    the cylinders of section 2) gives the RK4-substep rate of one core; a last row times one whole
    2000-step episode of 1024 sub-envs including their autoreset.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` selects 3 repeats of fewer steps (and a 200-step episode).

    Returns
    -------
    Section
        Rows per case: median time per vector step [us], env-steps/s (median and spread over
        repeats); for the kernel, cylinder-substeps/s.
    """
    import gymnasium as gym
    import numba

    import dhc_env  # noqa: F401  (registers the DHC environments)
    from dhc_env.plant import METHODS, num_threads

    repeats = 3 if ctx.quick else 7
    scale = 0.25 if ctx.quick else 1.0
    cases = [
        ("vector_entry_point", 1, None, 4000, "DHC-Step-v0"),
        ("vector_entry_point", 64, None, 1000, "DHC-Step-v0"),
        ("vector_entry_point", 1024, None, 200, "DHC-Step-v0"),
        ("vector_entry_point", 1024, 1, 200, "DHC-Step-v0"),
        ("vector_entry_point", 1024, None, 200, "DHC-Step-v1"),
        ("sync", 64, None, 100, "DHC-Step-v0"),
    ]
    threads = num_threads()
    timers: dict[str, Callable[[int], float]] = {}
    envs = []
    for mode, n, nthreads, steps, env_id in cases:
        label = f"{mode} N={n}" + ("" if nthreads is None else f" threads={nthreads}")
        label += "" if env_id == "DHC-Step-v0" else f" {env_id}"
        kwargs: dict[str, Any] = {} if nthreads is None else {"num_threads": nthreads}
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode, **kwargs)
        envs.append(env)
        timers[label] = vector_timer(env, max(20, int(steps * scale)))
    kernel_calls = max(20, int(100 * scale))

    def kernel_one_thread(_r: int) -> float:
        saved = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return time_kernel(1024, METHODS["rk4"], 20, kernel_calls, 1)[0]
        finally:
            numba.set_num_threads(saved)

    timers["kernel"] = kernel_one_thread
    times: dict[str, list[float]] = {label: [] for label in timers}
    for r in range(repeats):
        for label, run in timers.items():
            ctx.log(f"vector env: {label}, repeat {r}")
            times[label].append(run(r))
    for env in envs:
        env.close()

    data: dict[str, Any] = {"repeats": repeats, "threads": threads, "cases": {}}
    rows = []
    for (mode, n, nthreads, _, env_id), label in zip(cases, timers, strict=False):
        s = summary(times[label])
        rate = n / s["median"]
        data["cases"][label] = {
            **s,
            "num_envs": n,
            "env_steps_per_s": rate,
            "env_steps_per_s_min": n / s["max"],
            "env_steps_per_s_max": n / s["min"],
        }
        rows.append(
            [
                ("native DHCVectorEnv" if mode == "vector_entry_point" else "SyncVectorEnv (gym.make)")
                + ("" if env_id == "DHC-Step-v0" else f", {env_id}"),
                str(n),
                str((threads if nthreads is None else nthreads) if n >= 256 else 1),
                fmt_us(s["median"]),
                f"{rate:,.0f}",
                f"{n / s['max']:,.0f} - {n / s['min']:,.0f}",
            ]
        )
    ks = summary(times["kernel"])
    kernel_rate = 1024 * 20 / ks["median"]
    data["kernel_one_thread"] = {**ks, "batch": 1024, "substeps": 20, "substeps_per_s": kernel_rate}
    rows.append(
        [
            "kernel alone (step_batch, RK4 x 20)",
            "1024",
            "1",
            fmt_us(ks["median"]),
            f"{1024 / ks['median']:,.0f}",
            f"{kernel_rate:.3g} substeps/s",
        ]
    )
    # one whole 2000-step episode of 1024 sub-envs, with the next-step autoreset of all of them
    n_ep, limit = 1024, 200 if ctx.quick else 2000
    env = gym.make_vec(
        "DHC-Step-v0",
        num_envs=n_ep,
        vectorization_mode="vector_entry_point",
        max_episode_steps=limit,
    )
    action = np.full((n_ep, 1), 0.01, dtype=np.float32)
    env.reset(seed=0)
    steps = limit + 1
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    wall = time.perf_counter() - t0
    env.close()
    ep_rate = n_ep * (steps - 1) / wall  # env-steps (the autoreset step is no env-step)
    data["episode_with_autoreset"] = {"num_envs": n_ep, "steps": steps, "wall_time": wall, "env_steps_per_s": ep_rate}
    rows.append(
        ["native, whole episode + autoreset", str(n_ep), str(threads), fmt_us(wall / steps), f"{ep_rate:,.0f}", "1 run"]
    )
    best = data["cases"]["vector_entry_point N=1024"]["env_steps_per_s"]
    best_v1 = data["cases"]["vector_entry_point N=1024 DHC-Step-v1"]["env_steps_per_s"]
    notes = [
        f"N = 1024: {best:,.0f} env-steps/s on {threads} threads; goal >= {VECTOR_GOAL:,.0f}: "
        f"{'met' if best >= VECTOR_GOAL else 'MISSED'}.",
        f"N = 1024, DHC-Step-v1 (realistic sensors, delay): {best_v1:,.0f} env-steps/s; goal >= {VECTOR_GOAL:,.0f}: "
        f"{'met' if best_v1 >= VECTOR_GOAL else 'MISSED'}.",
        f"kernel on one core: {kernel_rate:.3g} RK4-substeps/s "
        f"(goal >= 1e7: {'met' if kernel_rate >= 1e7 else 'MISSED'}).",
        "one vector step = one kernel call (rows side by side, RK4 x 20) + action checks + info arrays; a loaded "
        "machine (see the load average) takes the second core away.",
    ]
    single = ctx.cache.get("env_step_median")
    if single:
        notes.append(f"single env through gym.make: {1.0 / single:,.0f} steps/s (section 1).")
    return Section(
        key="vector_env",
        title=f"4. Vector env throughput, DHC-Step-v0 from rest, constant action ({repeats} round-robin repeats)",
        columns=["vectorization", "N", "threads", "per vector step [us]", "env-steps/s", "spread [env-steps/s]"],
        rows=rows,
        data=data,
        notes=notes,
    )
