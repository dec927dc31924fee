"""Section 5: cost of one ``predict`` call of the PID and the adaptive controller."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, summary

__all__ = ["bench_predict", "recorded_observations"]


def recorded_observations(n: int) -> np.ndarray:
    """``n`` observations of DHC-Step-v0 under PID-B (realistic inputs for the controllers)."""
    import gymnasium as gym

    from dhc_bench.agents.pid import PIDController

    env = gym.make("DHC-Step-v0")
    ctrl = PIDController(env)
    obs, _ = env.reset(seed=0)
    out = np.empty((n, obs.shape[0]), dtype=np.float32)
    start = True
    for k in range(n):
        out[k] = obs
        action, _ = ctrl.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            obs, _ = env.reset()
            start = True
    return out


def bench_predict(ctx: BenchContext) -> Section:
    """Cost of one ``predict`` call of the PID (:class:`~dhc_bench.agents.pid.PIDController`) and the adaptive law.

    The inputs are observations recorded on DHC-Step-v0 under PID-B; each call passes one
    observation ``(8,)`` (or a batch ``(64, 8)``) with ``episode_start`` false.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` selects 3 repeats instead of 7.

    Returns
    -------
    Section
        Rows per controller and batch: median time per call and per row [us], calls/s.
    """
    import gymnasium as gym

    import dhc_env  # noqa: F401  (registers the DHC environments)
    from dhc_bench.agents.adaptive import AdaptiveController
    from dhc_bench.agents.pid import PIDController

    repeats = 3 if ctx.quick else 7
    n_obs = 500 if ctx.quick else 2000
    obs = recorded_observations(n_obs)
    env = gym.make("DHC-Step-v0")
    data: dict[str, Any] = {"repeats": repeats, "observations": n_obs}
    rows = []
    for name, factory in (("PID-B", lambda: PIDController(env)), ("adaptive", lambda: AdaptiveController(env))):
        for batch in (1, 64):
            ctrl = factory()
            no_start = np.zeros(batch, dtype=bool)
            inputs = (
                [obs[k] for k in range(n_obs)]
                if batch == 1
                else [obs[(np.arange(batch) + k) % n_obs] for k in range(0, n_obs, 8)]
            )
            ctrl.predict(inputs[0], episode_start=np.ones(batch, dtype=bool))
            res = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for x in inputs:
                    ctrl.predict(x, episode_start=no_start)
                res.append((time.perf_counter() - t0) / len(inputs))
            s = summary(res)
            data[f"{name} batch {batch}"] = {**s, "per_row": s["median"] / batch}
            rows.append(
                [
                    name,
                    str(batch),
                    fmt_us(s["median"]),
                    f"{fmt_us(s['min'])} - {fmt_us(s['max'])}",
                    f"{s['median'] / batch * 1e6:.2f}",
                    f"{1.0 / s['median']:,.0f}",
                ]
            )
    env.close()
    notes = ["predict() loops over rows in Python (one internal state per row); the env step is in section 1."]
    single = ctx.cache.get("env_step_median")
    if single:
        notes.append(f"for scale: one DHC-Step-v0 step through gym.make is {single * 1e6:.2f} us (section 1).")
    return Section(
        key="predict",
        title=f"5. Controller predict() cost ({repeats} repeats over {n_obs} recorded observations)",
        columns=["controller", "batch", "per call [us]", "spread [us]", "per row [us]", "calls/s"],
        rows=rows,
        data=data,
        notes=notes,
    )
