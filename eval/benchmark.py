"""Speed and accuracy benchmark of the environment and of its plant kernel.

``python -m dhc_bench.eval.benchmark [--quick] [--json PATH]`` prints the report; :func:`run_benchmark`
returns it as a dict. The report is a list of sections, :data:`SECTIONS`; each is a function
``section(ctx: BenchContext) -> Section`` that measures one thing and returns a table (formatted
rows for the report, raw numbers in ``data``). A later measurement (vector env, controller
``predict`` cost, PPO throughput, ...) is one more function appended to the list; sections may
share expensive intermediate results through ``ctx.cache``.

Sections
--------
1. ``env_step``: median time of one ``env.step`` of ``gym.make("DHC-Step-v0")`` and of
   ``gym.make("Pendulum-v1")`` in the same process (and of the unwrapped envs), with the spread over
   repeats of ``n`` steps, and their ratio.
2. ``kernel``: throughput of :func:`dhc_env.plant.step_batch` in cylinder-substeps per second at
   batch 1 and batch 1024 (RK4, 20 substeps).
3. ``integrators``: for each integrator option, the worst position error against Radau IIA
   (rtol 1e-10, :func:`dhc_bench.eval.radau.simulate_reference`) over closed-loop runs of the paper's tasks
   under PID-B and PID-A, and the kernel's cost per 1 ms control step at batch 1.
4. ``vector_env``: env-steps per second of the native vector env
   (``gym.make_vec("DHC-Step-v0", N, vectorization_mode="vector_entry_point")``) at N = 1, 64 and
   1024 (and 1024 on one thread), against Gymnasium's ``SyncVectorEnv`` of ``gym.make`` envs.
5. ``predict``: cost of one ``predict`` call of the PID and the adaptive controller, one
   observation and a batch of 64.
6. ``ppo``: SB3 PPO training steps per second on the vector env (:mod:`dhc_env.sb3`) against
   SB3's ``DummyVecEnv`` of single envs, same number of envs, one torch thread; total, and the
   rollout (collection) phase alone.

All times are wall-clock on this machine with one process; the Radau references of section 3 run
in two worker processes before that section's timings start.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

__all__ = [
    "SECTIONS",
    "BenchContext",
    "Section",
    "bench_env_step",
    "bench_integrators",
    "bench_kernel",
    "bench_ppo",
    "bench_predict",
    "bench_vector_env",
    "print_report",
    "run_benchmark",
]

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

#: Closed-loop controllers of the accuracy runs: PID gains on e = k3 (x_ref - x) [u/m, u/(m s), u s/m].
CONTROLLERS: dict[str, dict[str, float]] = {
    "PID-B": {"kp": 0.009, "ki": 3.75, "kd": 1e-4},
    "PID-A": {"kp": 0.004, "ki": 1.375, "kd": 5e-5},
}

#: The paper's tasks.
TASKS: tuple[str, ...] = ("step", "ramp", "triangle")

#: Accuracy target of the default integrator against Radau [m].
ACCURACY_BOUND: float = 1e-8


@dataclass
class BenchContext:
    """What every section receives.

    Attributes
    ----------
    quick : bool
        Short runs and fewer repeats (a smoke test of the benchmark, not for publication).
    cache : dict
        Results shared between sections (e.g. the Radau references, key ``"radau"``).
    log : callable
        Progress messages (``str -> None``); silent by default.
    """

    quick: bool = False
    cache: dict[str, Any] = field(default_factory=dict)
    log: Callable[[str], None] = lambda _msg: None


@dataclass
class Section:
    """One measured table of the report.

    Attributes
    ----------
    key : str
        Identifier in the result dict.
    title : str
        Table title.
    columns : list of str
        Column headers (with units).
    rows : list of list of str
        Formatted rows.
    data : dict
        The raw numbers [SI or as named].
    notes : list of str
        Lines printed under the table.
    """

    key: str
    title: str
    columns: list[str]
    rows: list[list[str]]
    data: dict[str, Any]
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.2f}"


def _summary(values: Sequence[float]) -> dict[str, float]:
    """Median, min, max, mean of ``values``."""
    v = list(values)
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "mean": statistics.fmean(v)}


def _platform() -> dict[str, Any]:
    import gymnasium
    import numba
    import scipy

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.get_num_threads(),
        "scipy": scipy.__version__,
        "gymnasium": gymnasium.__version__,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
    }


# ----------------------------------------------------------------------------------------------
# section 1: env.step
# ----------------------------------------------------------------------------------------------
def _time_env(env: Any, action: np.ndarray, n_steps: int, repeats: int) -> list[float]:
    """Median per-call ``env.step`` time [s] of each repeat of ``n_steps`` steps.

    Each call is timed alone; resets (at the start of a repeat and after an episode end) are not
    timed. A warm-up of 200 steps precedes the repeats.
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
        ("Pendulum-v1", "gym.make", np.array([0.5], dtype=np.float32)),
    ]
    data: dict[str, Any] = {"n_steps": n_steps, "repeats": repeats}
    for env_id, _, action in cases:
        for kind in ("gym.make", "unwrapped"):
            ctx.log(f"env.step: {env_id} ({kind})")
            env = gym.make(env_id)
            target = env if kind == "gym.make" else env.unwrapped
            data[f"{env_id} ({kind})"] = _summary(_time_env(target, action, n_steps, repeats))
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
                    _us(s["median"]),
                    f"{_us(s['min'])} - {_us(s['max'])}",
                    f"{1.0 / s['median']:,.0f}",
                    f"{s['median'] / ref:.2f}",
                ]
            )
    ratio = data["DHC-Step-v0 (gym.make)"]["median"] / data["Pendulum-v1 (gym.make)"]["median"]
    data["ratio_dhc_over_pendulum"] = ratio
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
        ],
    )


# ----------------------------------------------------------------------------------------------
# section 2: kernel throughput
# ----------------------------------------------------------------------------------------------
def _kernel_setup(batch: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States, outputs, loads, packed parameters and friction buffer of ``batch`` sliding cylinders."""
    from dhc_env.params import CylinderParams, LuGreParams
    from dhc_env.plant import pack_params

    rng = np.random.default_rng(seed)
    state = np.zeros((batch, 4))
    state[:, 0] = rng.uniform(-1e-5, 1e-5, batch)
    u = rng.uniform(-2e-6, 2e-6, batch)  # mechanical commands of up to +-0.1 mm: the pistons slide
    load = rng.uniform(-100.0, 100.0, batch)
    prm = pack_params(CylinderParams(), LuGreParams(), batch)
    return state, u, load, prm, np.zeros(batch)


def _time_kernel(batch: int, method: int, substeps: int, calls: int, repeats: int) -> list[float]:
    """Time per ``step_batch`` call [s] of each repeat of ``calls`` calls (after a warm-up)."""
    from dhc_env.plant import step_batch

    state, u, load, prm, ff = _kernel_setup(batch)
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
        s = _summary(_time_kernel(batch, METHODS["rk4"], substeps, calls, repeats))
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
                _us(s["median"]),
                f"{_us(s['min'])} - {_us(s['max'])}",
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
        notes=[f"numba threads: {_platform()['numba_threads']}; batches >= {PARALLEL_MIN_BATCH} run in parallel."],
    )


# ----------------------------------------------------------------------------------------------
# section 3: integrators against Radau
# ----------------------------------------------------------------------------------------------
def _reference_worker(args: tuple[str, str, int]) -> tuple[str, str, dict[str, Any]]:
    """Radau reference of one (task, controller) closed loop (runs in a worker process)."""
    from dhc_bench.eval.radau import pid_policy, simulate_reference

    task, ctrl, n_steps = args
    res = simulate_reference({"task": task}, pid_policy(**CONTROLLERS[ctrl]), n_steps)
    return task, ctrl, {k: res[k] for k in ("x", "v", "u", "wall_time", "nsteps", "nfev")}


def _radau_references(ctx: BenchContext, cases: list[tuple[str, str]], n_steps: int) -> dict[tuple[str, str], dict]:
    """Radau references of ``cases`` (cached in ``ctx.cache["radau"]``), two worker processes."""
    cache = ctx.cache.setdefault("radau", {})
    todo = [(t, c, n_steps) for t, c in cases if (t, c, n_steps) not in cache]
    if todo:
        ctx.log(f"Radau references: {len(todo)} closed loops of {n_steps} steps")
        workers = min(len(todo), max(1, min(2, os.cpu_count() or 1)))
        # by its importable name, so that it pickles also when this module runs as __main__
        from dhc_bench.eval.benchmark import _reference_worker as worker

        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            for task, ctrl, res in pool.map(worker, todo):
                cache[(task, ctrl, n_steps)] = res
    return {(t, c): cache[(t, c, n_steps)] for t, c in cases}


def bench_integrators(ctx: BenchContext) -> Section:
    """Worst position error against Radau and cost per control step of each integrator option.

    Every option of :data:`INTEGRATOR_OPTIONS` runs the closed loops of :data:`TASKS` x
    :data:`CONTROLLERS` (2 s each; 0.3 s and PID-B only when ``quick``) through
    :func:`dhc_bench.eval.radau.simulate_kernel`; its error is the largest ``|x - x_Radau|`` at the control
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
    from dhc_bench.eval.radau import pid_policy, simulate_kernel
    from dhc_env.plant import METHODS

    n_steps = 300 if ctx.quick else 2000
    ctrls = ["PID-B"] if ctx.quick else list(CONTROLLERS)
    cases = [(t, c) for t in TASKS for c in ctrls]
    refs = _radau_references(ctx, cases, n_steps)

    errors: dict[str, dict[str, float]] = {}
    for integ, nsub in INTEGRATOR_OPTIONS:
        name = f"{integ} x {nsub}"
        ctx.log(f"integrators: {name}")
        errors[name] = {}
        for task, ctrl in cases:
            fix = simulate_kernel({"task": task}, pid_policy(**CONTROLLERS[ctrl]), n_steps, integ, nsub)
            errors[name][f"{task}/{ctrl}"] = float(np.max(np.abs(fix["x"] - refs[(task, ctrl)]["x"])))

    # round-robin repeats, so that load from other processes hits every option alike
    calls, repeats = (500, 3) if ctx.quick else (2000, 7)
    samples: dict[str, list[float]] = {f"{i} x {n}": [] for i, n in INTEGRATOR_OPTIONS}
    for _ in range(repeats):
        for integ, nsub in INTEGRATOR_OPTIONS:
            samples[f"{integ} x {nsub}"] += _time_kernel(1, METHODS[integ], nsub, calls, 1)
    costs = {name: _summary(v) for name, v in samples.items()}
    base = costs["rk4 x 20"]["median"]

    rows = []
    options = {}
    for integ, nsub in INTEGRATOR_OPTIONS:
        name = f"{integ} x {nsub}"
        e = errors[name]
        worst_case = max(e, key=e.get)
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
                _us(c),
                _us(costs[name]["min"]),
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


# ----------------------------------------------------------------------------------------------
# section 4: vector env throughput
# ----------------------------------------------------------------------------------------------
#: Goal of the vector env at N = 1024 on this machine's 2 cores [env-steps/s].
VECTOR_GOAL: float = 1e6


def _vector_timer(env: Any, steps: int) -> Callable[[int], float]:
    """A function ``repeat -> time per env.step [s]`` over ``steps`` steps (constant action 0.01).

    Each repeat starts from ``reset(seed=repeat)``; a warm-up (and compilation) runs first.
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
        ("vector_entry_point", 1, None, 4000),
        ("vector_entry_point", 64, None, 1000),
        ("vector_entry_point", 1024, None, 200),
        ("vector_entry_point", 1024, 1, 200),
        ("sync", 64, None, 100),
    ]
    threads = num_threads()
    timers: dict[str, Callable[[int], float]] = {}
    envs = []
    for mode, n, nthreads, steps in cases:
        label = f"{mode} N={n}" + ("" if nthreads is None else f" threads={nthreads}")
        kwargs = {} if nthreads is None else {"num_threads": nthreads}
        env = gym.make_vec("DHC-Step-v0", num_envs=n, vectorization_mode=mode, **kwargs)
        envs.append(env)
        timers[label] = _vector_timer(env, max(20, int(steps * scale)))
    kernel_calls = max(20, int(100 * scale))

    def kernel_one_thread(_r: int) -> float:
        saved = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return _time_kernel(1024, METHODS["rk4"], 20, kernel_calls, 1)[0]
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
    for (mode, n, nthreads, _), label in zip(cases, timers, strict=False):
        s = _summary(times[label])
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
                "native DHCVectorEnv" if mode == "vector_entry_point" else "SyncVectorEnv (gym.make)",
                str(n),
                str((threads if nthreads is None else nthreads) if n >= 256 else 1),
                _us(s["median"]),
                f"{rate:,.0f}",
                f"{n / s['max']:,.0f} - {n / s['min']:,.0f}",
            ]
        )
    ks = _summary(times["kernel"])
    kernel_rate = 1024 * 20 / ks["median"]
    data["kernel_one_thread"] = {**ks, "batch": 1024, "substeps": 20, "substeps_per_s": kernel_rate}
    rows.append(
        [
            "kernel alone (step_batch, RK4 x 20)",
            "1024",
            "1",
            _us(ks["median"]),
            f"{1024 / ks['median']:,.0f}",
            f"{kernel_rate:.3g} substeps/s",
        ]
    )
    # one whole 2000-step episode of 1024 sub-envs, with the next-step autoreset of all of them
    n_ep = 1024
    env = gym.make_vec(
        "DHC-Step-v0",
        num_envs=n_ep,
        vectorization_mode="vector_entry_point",
        max_episode_steps=200 if ctx.quick else 2000,
    )
    action = np.full((n_ep, 1), 0.01, dtype=np.float32)
    env.reset(seed=0)
    steps = env.unwrapped.max_episode_steps + 1
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    wall = time.perf_counter() - t0
    env.close()
    ep_rate = n_ep * (steps - 1) / wall  # env-steps (the autoreset step is no env-step)
    data["episode_with_autoreset"] = {"num_envs": n_ep, "steps": steps, "wall_time": wall, "env_steps_per_s": ep_rate}
    rows.append(
        ["native, whole episode + autoreset", str(n_ep), str(threads), _us(wall / steps), f"{ep_rate:,.0f}", "1 run"]
    )
    best = data["cases"]["vector_entry_point N=1024"]["env_steps_per_s"]
    notes = [
        f"N = 1024: {best:,.0f} env-steps/s on {threads} threads; goal >= {VECTOR_GOAL:,.0f}: "
        f"{'met' if best >= VECTOR_GOAL else 'MISSED'}.",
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


# ----------------------------------------------------------------------------------------------
# section 5: controller predict cost
# ----------------------------------------------------------------------------------------------
def _recorded_observations(n: int) -> np.ndarray:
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
    obs = _recorded_observations(n_obs)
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
            s = _summary(res)
            data[f"{name} batch {batch}"] = {**s, "per_row": s["median"] / batch}
            rows.append(
                [
                    name,
                    str(batch),
                    _us(s["median"]),
                    f"{_us(s['min'])} - {_us(s['max'])}",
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


# ----------------------------------------------------------------------------------------------
# section 6: PPO training throughput
# ----------------------------------------------------------------------------------------------
#: Cases of section 6: (label, number of envs, PPO keyword arguments). The first is the headline:
#: PPO's defaults with a short rollout on 8 envs; the others are collection-bound (one epoch, one
#: minibatch per rollout), on 8 and on 64 envs.
PPO_CASES: tuple[tuple[str, int, dict[str, Any]], ...] = (
    ("defaults, n_steps 64", 8, {"n_steps": 64, "batch_size": 64}),
    ("n_steps 64, 1 epoch, batch 512", 8, {"n_steps": 64, "batch_size": 512, "n_epochs": 1}),
    ("n_steps 64, 1 epoch, batch 4096", 64, {"n_steps": 64, "batch_size": 4096, "n_epochs": 1}),
)


def _time_ppo(make_venv: Callable[[], Any], config: dict[str, Any], total: int) -> dict[str, float]:
    """Wall time of ``learn(total)`` and of its rollout phases, after one warm-up rollout and update.

    The model is built, and learns one rollout (torch's and the env's first calls), outside the timing.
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
            runs = [_time_ppo(make, config, total) for _ in range(repeats)]
            res[vname] = {
                "runs": runs,
                "steps_per_s": _summary([r["steps_per_s"] for r in runs]),
                "collect_steps_per_s": _summary([r["collect_steps_per_s"] for r in runs]),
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


#: The report, in order. Append a function ``(BenchContext) -> Section`` to add a section.
SECTIONS: list[Callable[[BenchContext], Section]] = [
    bench_env_step,
    bench_kernel,
    bench_integrators,
    bench_vector_env,
    bench_predict,
    bench_ppo,
]


# ----------------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------------
def print_report(result: dict[str, Any], console: Any = None) -> None:
    """Print the result of :func:`run_benchmark` as tables (rich).

    Parameters
    ----------
    result : dict
        The dict returned by :func:`run_benchmark`.
    console : rich.console.Console, optional
        Where to print; a new console on stdout by default.
    """
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = console or Console(width=max(200, Console().width))
    p = result["platform"]
    console.print(
        f"[bold]dhc-bench benchmark[/bold] ({'quick' if result['quick'] else 'full'}, {result['wall_time']:.0f} s): "
        f"Python {p['python']}, numpy {p['numpy']}, numba {p['numba']} ({p['numba_threads']} threads), "
        f"scipy {p['scipy']}, gymnasium {p['gymnasium']}, {p['cpu_count']} CPUs, "
        f"load average {p['load_average_1min']:.2f} at the start"
    )
    if p["load_average_1min"] > 0.5:
        console.print("  [yellow]other processes were running: timings may be inflated (see the spreads)[/yellow]")
    for sec in result["sections"].values():
        table = Table(title=escape(sec["title"]), title_justify="left")
        for i, col in enumerate(sec["columns"]):  # units in [brackets] are not markup
            table.add_column(escape(col), justify="left" if i == 0 else "right")
        for row in sec["rows"]:
            table.add_row(*(escape(cell) for cell in row))
        console.print(table)
        for note in sec["notes"]:
            console.print(f"  {escape(note)}")
        console.print()


def run_benchmark(
    quick: bool = False,
    *,
    sections: Sequence[Callable[[BenchContext], Section]] | None = None,
    show: bool = True,
    verbose: bool = False,
) -> dict[str, Any]:
    """Run the benchmark sections and (by default) print the report.

    Parameters
    ----------
    quick : bool
        Short runs and fewer repeats (~1 min instead of a few).
    sections : sequence of callables, optional
        Sections to run; default :data:`SECTIONS`.
    show : bool
        Print the report (:func:`print_report`).
    verbose : bool
        Print progress messages to stderr.

    Returns
    -------
    dict
        ``quick``, ``platform`` (versions, CPUs), ``wall_time`` [s] and ``sections``: per section
        key, its ``title``, ``columns``, ``rows``, ``data`` and ``notes`` (see :class:`Section`).
    """
    log = (lambda msg: print(f"[benchmark] {msg}", file=sys.stderr, flush=True)) if verbose else (lambda _m: None)
    ctx = BenchContext(quick=quick, log=log)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"quick": quick, "platform": _platform(), "sections": {}}
    for fn in SECTIONS if sections is None else sections:
        sec = fn(ctx)
        out["sections"][sec.key] = asdict(sec)
    out["wall_time"] = time.perf_counter() - t0
    if show:
        print_report(out)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m dhc_bench.eval.benchmark [--quick] [--json PATH] [-v]``."""
    parser = argparse.ArgumentParser(prog="python -m dhc_bench.eval.benchmark", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs, fewer repeats")
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON")
    parser.add_argument("-v", "--verbose", action="store_true", help="progress messages on stderr")
    args = parser.parse_args(argv)
    result = run_benchmark(quick=args.quick, verbose=args.verbose)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
