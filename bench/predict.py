"""Section 5: cost of one ``predict`` call of every registered controller (real time is <= 1 ms a step)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, summary

__all__ = ["bench_predict", "recorded_observations"]


#: The control period [s]: a controller runs in real time when one ``predict`` call takes at most this.
REAL_TIME: float = 1e-3
#: The env the controllers are built on and whose observations they are given.
ENV_ID: str = "DHC-Step-v1"


def recorded_observations(n: int) -> np.ndarray:
    """``n`` observations of :data:`ENV_ID` under PID-B (realistic inputs for the controllers).

    Parameters
    ----------
    n : int
        Number of observations (control steps), >= 0; episodes restart as they end.

    Returns
    -------
    numpy.ndarray
        The observations, shape ``(n, 8)``, float32, in the order they were seen (from seed 0).
    """
    import gymnasium as gym

    from dhc_bench.agents.pid import PIDController

    env = gym.make(ENV_ID)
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
    """Cost of one ``predict`` call of every registered agent (:func:`dhc_bench.agents.registry.registered`).

    Each is built on ``DHC-Step-v1`` by its spec; the inputs are observations recorded there under
    PID-B; each call passes one observation ``(8,)`` (or, where the controller takes batches, a batch
    ``(64, 8)``) with ``episode_start`` false. A controller runs in real time when one call of batch 1
    takes at most :data:`REAL_TIME` (the 1 ms control period), on one core.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` selects 3 repeats instead of 7.

    Returns
    -------
    Section
        Rows per controller and batch: median time per call and per row [us], calls/s.
    """
    import dhc_env  # noqa: F401  (registers the DHC environments)
    from dhc_bench.agents.registry import card_env, make_agent, registered

    repeats = 3 if ctx.quick else 7
    n_obs = 500 if ctx.quick else 2000
    obs = recorded_observations(n_obs)
    data: dict[str, Any] = {"repeats": repeats, "observations": n_obs, "env_id": ENV_ID}
    rows = []
    single_only = []
    for name in registered():
        own = card_env(name)  # the plant it is built on (exact sensing for the full-information reference)
        for batch in (1, 64):
            ctrl = make_agent(name, own)
            no_start = np.zeros(batch, dtype=bool)
            inputs = (
                [obs[k] for k in range(n_obs)]
                if batch == 1
                else [obs[(np.arange(batch) + k) % n_obs] for k in range(0, n_obs, 8)]
            )
            try:
                ctrl.predict(inputs[0], episode_start=np.ones(batch, dtype=bool))
            except ValueError:  # a controller of one env (the oracle reads one env's truth)
                single_only.append(name)
                continue
            res = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for x in inputs:
                    ctrl.predict(x, episode_start=no_start)
                res.append((time.perf_counter() - t0) / len(inputs))
            s = summary(res)
            data[f"{name} batch {batch}"] = {**s, "per_row": s["median"] / batch, "real_time": s["median"] <= REAL_TIME}
            rows.append(
                [
                    name,
                    str(batch),
                    ("yes" if s["median"] <= REAL_TIME else "NO") if batch == 1 else "",
                    fmt_us(s["median"]),
                    f"{fmt_us(s['min'])} - {fmt_us(s['max'])}",
                    f"{s['median'] / batch * 1e6:.2f}",
                    f"{1.0 / s['median']:,.0f}",
                ]
            )
        own.close()
    notes = ["predict() loops over rows in Python (one internal state per row); the env step is in section 1."]
    if single_only:
        notes.append(f"batch 64 not run for {', '.join(single_only)}: it controls one env (batch 1 only).")
    single = ctx.cache.get("env_step_median")
    if single:
        notes.append(f"for scale: one DHC-Step-v0 step through gym.make is {single * 1e6:.2f} us (section 1).")
    return Section(
        key="predict",
        title=f"5. Controller predict() cost ({repeats} repeats over {n_obs} recorded observations)",
        columns=["controller", "batch", "<= 1 ms", "per call [us]", "spread [us]", "per row [us]", "calls/s"],
        rows=rows,
        data=data,
        notes=notes,
    )
