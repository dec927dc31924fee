"""Section 2: throughput of the plant kernel :func:`dhc_env.plant.step_batch` at batch 1 and 1024."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, platform_info, summary

__all__ = ["bench_kernel", "kernel_setup", "time_kernel"]


def kernel_setup(batch: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States, outputs, loads, packed parameters and friction buffer of ``batch`` sliding cylinders.

    Parameters
    ----------
    batch : int
        Number of cylinders, >= 1.
    seed : int
        Seed of the draws. Default 0.

    Returns
    -------
    tuple of numpy.ndarray
        ``(state, u, load, prm, ff)``: states ``(batch, 4)`` at rest with positions in +-10 um,
        controller outputs ``(batch,)`` (mechanical commands of up to +-0.1 mm), loads ``(batch,)``
        in +-100 N, the default parameters packed ``(batch, NPARAM)`` and a zero friction buffer
        ``(batch,)`` [N], as :func:`dhc_env.plant.step_batch` takes them.
    """
    from dhc_env.params import CylinderParams, LuGreParams
    from dhc_env.plant import pack_params

    rng = np.random.default_rng(seed)
    state = np.zeros((batch, 4))
    state[:, 0] = rng.uniform(-1e-5, 1e-5, batch)
    u = rng.uniform(-2e-6, 2e-6, batch)  # mechanical commands of up to +-0.1 mm: the pistons slide
    load = rng.uniform(-100.0, 100.0, batch)
    prm = pack_params(CylinderParams(), LuGreParams(), batch)
    return state, u, load, prm, np.zeros(batch)


def time_kernel(batch: int, method: int, substeps: int, calls: int, repeats: int) -> list[float]:
    """Time per ``step_batch`` call [s] of each repeat of ``calls`` calls (after a warm-up).

    Parameters
    ----------
    batch : int
        Number of cylinders stepped by each call (:func:`kernel_setup`), >= 1.
    method : int
        Integrator code, a value of :data:`dhc_env.plant.METHODS`.
    substeps : int
        Integration substeps per 1 ms control period, >= 1.
    calls : int
        Timed calls per repeat, >= 1 (a tenth of them, at least 3, warm up first).
    repeats : int
        Number of repeats, >= 1.

    Returns
    -------
    list of float
        The mean time of one call [s], one per repeat.

    Raises
    ------
    RuntimeError
        If the states became non-finite (the timing would be of a broken integration).
    """
    from dhc_env.plant import step_batch

    state, u, load, prm, ff = kernel_setup(batch)
    for _ in range(max(3, calls // 10)):
        step_batch(state, u, load, prm, 1e-3, substeps, method, ff)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            step_batch(state, u, load, prm, 1e-3, substeps, method, ff)
        out.append((time.perf_counter() - t0) / calls)
    if not np.all(np.isfinite(state)):
        raise RuntimeError("kernel benchmark state became non-finite")
    return out


def bench_kernel(ctx: BenchContext) -> Section:
    """Throughput of :func:`dhc_env.plant.step_batch` (RK4, 20 substeps) at batch 1 and 1024.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` reduces the number of calls.

    Returns
    -------
    Section
        Rows per batch size: time per call [us], per cylinder-step [us], cylinder-substeps/s.
    """
    from dhc_env.plant import METHODS, PARALLEL_MIN_BATCH

    substeps = 20
    repeats = 3 if ctx.quick else 7
    data: dict[str, Any] = {
        "integrator": "rk4",
        "substeps": substeps,
        "repeats": repeats,
        "parallel_min_batch": PARALLEL_MIN_BATCH,
    }
    rows = []
    for batch, calls in ((1, 5000 if ctx.quick else 20000), (1024, 20 if ctx.quick else 100)):
        ctx.log(f"kernel: batch {batch}")
        s = summary(time_kernel(batch, METHODS["rk4"], substeps, calls, repeats))
        thr = batch * substeps / s["median"]
        data[f"batch_{batch}"] = {
            **s,
            "calls": calls,
            "substeps_per_s": thr,
            "cylinder_steps_per_s": batch / s["median"],
        }
        rows.append(
            [
                str(batch),
                "parallel" if batch >= PARALLEL_MIN_BATCH else "serial",
                fmt_us(s["median"]),
                f"{fmt_us(s['min'])} - {fmt_us(s['max'])}",
                f"{s['median'] / batch * 1e6:.3f}",
                f"{thr:.3e}",
            ]
        )
    return Section(
        key="kernel",
        title=f"2. Kernel throughput, step_batch, RK4 x {substeps} substeps per 1 ms period",
        columns=["batch", "loop", "per call [us]", "spread [us]", "per cylinder-step [us]", "cylinder-substeps/s"],
        rows=rows,
        data=data,
        notes=[f"numba threads: {platform_info()['numba_threads']}; batches >= {PARALLEL_MIN_BATCH} run in parallel."],
    )
