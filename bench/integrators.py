"""Section 3: each integrator option against the Radau check simulator, accuracy and cost."""

from __future__ import annotations

import os
import statistics
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, fmt_us, summary
from dhc_bench.bench.kernel import time_kernel
from dhc_bench.bench.policies import CONTROLLERS, named_policy
from dhc_env import ENV_IDS, PAPER_IDS

__all__ = ["ACCURACY_BOUND", "INTEGRATOR_OPTIONS", "TASKS", "bench_integrators", "radau_references", "reference_worker"]


#: Integrator options compared in the accuracy/cost table: (integrator, substeps per 1 ms).
INTEGRATOR_OPTIONS: tuple[tuple[str, int], ...] = (
    ("rk4", 10),
    ("rk4", 20),
    ("rk4", 40),
    ("rk4_expz", 5),
    ("rk4_expz", 10),
    ("rk4_expz", 20),
    ("rk4_expz", 100),
    ("heun", 50),
    ("heun", 100),
    ("heun", 200),
    ("euler", 1000),
)


#: The paper's tasks.
TASKS: tuple[str, ...] = tuple(ENV_IDS[i] for i in PAPER_IDS)

#: Accuracy target of the default integrator against Radau [m].
ACCURACY_BOUND: float = 1e-8


def reference_worker(args: tuple[str, str, int]) -> tuple[str, str, dict[str, Any]]:
    """Radau reference of one (task, controller) closed loop (runs in a worker process).

    Parameters
    ----------
    args : tuple
        ``(task, controller, n_steps)``: a task name (``"step"``, ``"ramp"``, ...), a key of
        :data:`~dhc_bench.bench.policies.CONTROLLERS` (``"PID-B"``) and the number of control steps.

    Returns
    -------
    tuple
        ``(task, controller, result)``, ``result`` holding the closed loop's ``x`` [m], ``v`` [m/s]
        and ``u`` at the control instants, the solver's ``wall_time`` [s], ``nsteps`` and ``nfev``
        (:func:`dhc_env.validation.simulate_reference`).
    """
    from dhc_env.validation import simulate_reference

    task, ctrl, n_steps = args
    res = simulate_reference({"task": task}, named_policy(ctrl), n_steps)
    return task, ctrl, {k: res[k] for k in ("x", "v", "u", "wall_time", "nsteps", "nfev")}


def radau_references(ctx: BenchContext, cases: list[tuple[str, str]], n_steps: int) -> dict[tuple[str, str], dict]:
    """Radau references of ``cases`` (cached in ``ctx.cache["radau"]``), two worker processes.

    Parameters
    ----------
    ctx : BenchContext
        The run's context: its cache keeps the references for the other sections, its log reports
        the closed loops still to compute.
    cases : list of tuple
        ``(task, controller)`` pairs, as :func:`reference_worker` takes them.
    n_steps : int
        Control steps of each closed loop.

    Returns
    -------
    dict
        The result of :func:`reference_worker` of each case, keyed by ``(task, controller)``.
    """
    cache = ctx.cache.setdefault("radau", {})
    todo = [(t, c, n_steps) for t, c in cases if (t, c, n_steps) not in cache]
    if todo:
        ctx.log(f"Radau references: {len(todo)} closed loops of {n_steps} steps")
        workers = min(len(todo), max(1, min(2, os.cpu_count() or 1)))
        # by its importable name, so that it pickles also when this module runs as __main__
        from dhc_bench.bench.integrators import reference_worker as worker

        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            for task, ctrl, res in pool.map(worker, todo):
                cache[(task, ctrl, n_steps)] = res
    return {(t, c): cache[(t, c, n_steps)] for t, c in cases}


def bench_integrators(ctx: BenchContext) -> Section:
    """Worst position error against Radau and cost per control step of each integrator option.

    Every option of :data:`INTEGRATOR_OPTIONS` runs the closed loops of :data:`TASKS` x
    :data:`~dhc_bench.bench.policies.CONTROLLERS` (2 s each; 0.3 s and PID-B only when ``quick``)
    through :func:`dhc_env.validation.simulate_kernel`; its error is the largest ``|x - x_Radau|`` at the control
    instants. The cost is the median time of one ``step_batch`` call at batch 1.

    Parameters
    ----------
    ctx : BenchContext
        ``quick`` shortens the runs.

    Returns
    -------
    Section
        One row per option: substep [us], worst error [m] overall and per task, whether it meets
        :data:`ACCURACY_BOUND`, cost [us per 1 ms step] and cost relative to RK4 x 20.
    """
    from dhc_env.plant import METHODS
    from dhc_env.validation import simulate_kernel

    n_steps = 300 if ctx.quick else 2000
    ctrls = ["PID-B"] if ctx.quick else list(CONTROLLERS)
    cases = [(t, c) for t in TASKS for c in ctrls]
    refs = radau_references(ctx, cases, n_steps)

    errors: dict[str, dict[str, float]] = {}
    for integ, nsub in INTEGRATOR_OPTIONS:
        name = f"{integ} x {nsub}"
        ctx.log(f"integrators: {name}")
        errors[name] = {}
        for task, ctrl in cases:
            fix = simulate_kernel({"task": task}, named_policy(ctrl), n_steps, integ, nsub)
            errors[name][f"{task}/{ctrl}"] = float(np.max(np.abs(fix["x"] - refs[(task, ctrl)]["x"])))

    # round-robin repeats, so that load from other processes hits every option alike
    calls, repeats = (500, 3) if ctx.quick else (2000, 7)
    samples: dict[str, list[float]] = {f"{i} x {n}": [] for i, n in INTEGRATOR_OPTIONS}
    for _ in range(repeats):
        for integ, nsub in INTEGRATOR_OPTIONS:
            samples[f"{integ} x {nsub}"] += time_kernel(1, METHODS[integ], nsub, calls, 1)
    costs = {name: summary(v) for name, v in samples.items()}
    base = costs["rk4 x 20"]["median"]

    rows = []
    options: dict[str, dict[str, Any]] = {}
    for integ, nsub in INTEGRATOR_OPTIONS:
        name = f"{integ} x {nsub}"
        e = errors[name]
        worst_case = max(e, key=lambda k: e[k])
        per_task = {t: max(v for k, v in e.items() if k.startswith(t + "/")) for t in TASKS}
        c = costs[name]["median"]
        options[name] = {
            "integrator": integ,
            "substeps": nsub,
            "h": 1e-3 / nsub,
            "worst_error": e[worst_case],
            "worst_case": worst_case,
            "per_task": per_task,
            "per_case": e,
            "cost": costs[name],
        }
        rows.append(
            [
                integ,
                str(nsub),
                f"{1e3 / nsub:.1f}",
                f"{e[worst_case]:.2e}",
                worst_case,
                *[f"{per_task[t]:.2e}" for t in TASKS],
                "yes" if e[worst_case] <= ACCURACY_BOUND else "NO",
                fmt_us(c),
                fmt_us(costs[name]["min"]),
                f"{c / base:.2f}",
            ]
        )
    radau = {f"{t}/{c}": {k: refs[(t, c)][k] for k in ("wall_time", "nsteps", "nfev")} for t, c in cases}
    radau_cost = statistics.median(r["wall_time"] / n_steps for r in radau.values())
    rk4 = options["rk4 x 20"]["per_task"]
    return Section(
        key="integrators",
        title=f"3. Integrators vs Radau (rtol 1e-10), closed loop {n_steps * 1e-3:g} s, {'+'.join(ctrls)}",
        columns=[
            "integrator",
            "substeps",
            "h [us]",
            "worst |dx| [m]",
            "worst case",
            *[f"{t} [m]" for t in TASKS],
            f"<= {ACCURACY_BOUND:.0e}",
            "cost [us/step]",
            "best [us]",
            "x rk4x20",
        ],
        rows=rows,
        data={
            "n_steps": n_steps,
            "controllers": ctrls,
            "bound": ACCURACY_BOUND,
            "options": options,
            "radau": radau,
            "radau_cost_per_step": radau_cost,
        },
        notes=[
            "rk4 x 20 (the default) worst per task: " + ", ".join(f"{t} {rk4[t]:.2e} m" for t in TASKS) + ".",
            f"Radau reference: {radau_cost * 1e3:.1f} ms per control step (median over runs), "
            f"{statistics.median(r['nsteps'] for r in radau.values()) / n_steps:.0f} accepted steps per period.",
            f"cost: one step_batch call at batch 1 (includes ~1 us of Python dispatch), median and best of "
            f"{repeats} round-robin repeats of {calls} calls.",
        ],
    )
