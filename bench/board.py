"""Section 8: the leaderboard's cost, a cold ``dhc-bench leaderboard`` of the shipped entries, and the bootstrap.

Rows, each timed in wall-clock and CPU seconds (the CPU of worker processes included):

1. ``dhc-bench leaderboard`` of a copy of the shipped entries, **cold**: a new process and an
   empty reference-row cache (``DHC_BENCH_CACHE`` in a temporary folder), so the references run;
   the numba cache as this machine has it (the report says warm or cold);
2. the same, **warm**: the reference rows now cached;
3. in the full run only: row 1 again with an empty numba cache (``NUMBA_CACHE_DIR`` in a
   temporary folder), so every kernel compiles; and ``dhc-bench demo`` end to end (``make demo``),
   its reference cache empty, then with an empty numba cache too, as right after the install
   (goal: at most 5 CPU-minutes), each with the wall time of each of its steps;
4. the scoring alone, in this process: every shipped entry scored from its cells
   (:func:`dhc_bench.board.render.score_entries`, references cached, no memo);
5. one 10-seed entry's :func:`dhc_bench.eval.stats.summarize` (its six bootstrap intervals) with
   today's vectorized bootstrap and with the per-resample loop it replaced
   (:func:`loop_summarize`, kept here only to be timed against), and their ratio; the report
   says whether both gave the same numbers.

The goals (issue 18): a cold render within 30 s on 2 cores (:data:`COLD_RENDER_GOAL`), ``make demo``
within 5 CPU-minutes (:data:`DEMO_CPU_GOAL`); the notes say whether each is met, and every timed
command's row gives the machine's load average before and after it (other jobs inflate wall times).
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.bench.context import BenchContext, Section, platform_info

__all__ = ["COLD_RENDER_GOAL", "DEMO_CPU_GOAL", "SHIPPED", "bench_board", "demo_steps", "loop_summarize", "time_cli"]
__all__ += ["time_render"]

#: The shipped leaderboard (``leaderboard/`` of a checkout; ``dhc_bench/leaderboard/`` installed).
SHIPPED = Path(__file__).resolve().parent.parent / "leaderboard"
#: A render that runs longer than this is a hang [s] (the section then fails, naming it).
HANG_LIMIT = 3600.0
#: Goal of a cold ``dhc-bench leaderboard`` (empty reference cache) on 2 cores, wall time [s] (issue 18).
COLD_RENDER_GOAL = 30.0
#: Goal of ``make demo`` after the install, CPU time [s] (issue 18).
DEMO_CPU_GOAL = 300.0
_DEMO_STEP = re.compile(r"^demo step (\d+)/(\d+): (.*) \((\d+) s so far\)$")


def demo_steps(lines: Sequence[str], wall: float) -> list[tuple[str, float]]:
    """The wall time of each step of ``dhc-bench demo``, from its progress lines.

    Parameters
    ----------
    lines : sequence of str
        The demo's stderr lines (``demo step 2/4: the task overview, ... (12 s so far)``).
    wall : float
        The demo's whole wall time [s]; the last step ends there.

    Returns
    -------
    list of (str, float)
        ``(what the step does, its wall time [s])`` in step order (to the second: the progress
        lines give whole seconds).
    """
    starts = []
    for line in lines:
        m = _DEMO_STEP.match(line.strip())
        if m:
            starts.append((m.group(3), float(m.group(4))))
    if not starts:
        return []
    ends = [t for _, t in starts[1:]] + [wall]
    return [(what, max(end - t, 0.0)) for (what, t), end in zip(starts, ends, strict=True)]


def _load_text(r: dict[str, Any]) -> str:
    return f"load average (1 min) {r['load_before'][0]:.1f} before, {r['load_after'][0]:.1f} after"


# ----- the former bootstrap, only to be timed against ----------------------------------------------
def _loop_ci(table: Any, statistic: Any, columns: Any = None, n_resamples: int = 2000, seed: int = 0) -> tuple:
    """``stratified_bootstrap_ci`` as it was up to dhc-bench 1.x: one draw per resample and column."""
    cols = table.columns if columns is None else tuple(columns)
    rng = np.random.default_rng(seed)
    vals = []
    for _ in range(n_resamples):
        out = np.empty((table.n_runs, len(cols)))
        for j, c in enumerate(cols):
            a = table.cells[c]
            runs = rng.integers(0, table.n_runs, table.n_runs)
            seeds = rng.integers(0, a.shape[1], a.shape[1])
            out[:, j] = a[np.ix_(runs, seeds)].mean(axis=1)
        vals.append(statistic(out))
    alpha = (1.0 - 0.95) / 2.0
    lo, hi = np.quantile(np.array(vals), [alpha, 1.0 - alpha])
    point = statistic(table.matrix(cols))
    return float(min(lo, point)), float(max(hi, point))


def loop_summarize(table: Any, n_resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """:func:`dhc_bench.eval.stats.summarize` with the per-resample loop it used up to dhc-bench 1.x.

    Parameters
    ----------
    table : ScoreTable
        The entry's scores.
    n_resamples, seed : int
        Bootstrap resamples and seed.

    Returns
    -------
    dict
        The same keys and, at the same seed, the same numbers as ``summarize``.
    """
    from dhc_bench.eval import stats as st

    m = table.matrix()

    def p_base(mat: np.ndarray) -> float:
        return st.probability_of_improvement(mat, np.zeros((1, mat.shape[1])))

    def gap(mat: np.ndarray) -> float:
        return st.optimality_gap(mat, 100.0)

    per_task = {}
    for task in sorted({c[0] for c in table.columns}):
        cols = table.task_columns(task)
        per_task[task] = {
            "iqm": st.iqm(table.matrix(cols)),
            "ci": list(_loop_ci(table, st.iqm, cols, n_resamples, seed)),
        }
    per_seed = [st.iqm(m[i]) for i in range(table.n_runs)]
    worst = int(np.argmin(per_seed))
    return {
        "score": st.iqm(m),
        "ci": list(_loop_ci(table, st.iqm, None, n_resamples, seed)),
        "per_task": per_task,
        "per_seed": per_seed,
        "worst_seed": {"index": table.runs[worst], "score": per_seed[worst]},
        "optimality_gap": {"value": gap(m), "ci": list(_loop_ci(table, gap, None, n_resamples, seed))},
        "prob_improvement": {"value": p_base(m), "ci": list(_loop_ci(table, p_base, None, n_resamples, seed))},
        "n_seeds": table.n_runs,
    }


# ----- timing helpers --------------------------------------------------------------------------------
def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _cpu_self() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def time_cli(args: Sequence[str], env: dict[str, str]) -> dict[str, Any]:
    """Run ``dhc-bench ARGS`` in a new process (and process group); its wall and CPU time.

    Parameters
    ----------
    args : sequence of str
        The command's arguments, e.g. ``["leaderboard", "--root", "lb"]``.
    env : dict
        The process's environment (``DHC_BENCH_CACHE``, ``NUMBA_CACHE_DIR``...).

    Returns
    -------
    dict
        ``wall`` [s], ``cpu`` [s] (user + system, worker processes included), ``stderr_lines``
        (the progress lines), ``returncode``, and the machine's load averages (1, 5, 15 min)
        ``load_before`` and ``load_after`` the run; ``RuntimeError`` if it failed or ran past
        :data:`HANG_LIMIT` (its process group is then killed).
    """
    cmd = [sys.executable, "-m", "dhc_bench", *args]
    load0 = os.getloadavg()
    c0, t0 = _cpu_children(), time.perf_counter()
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        _, err = proc.communicate(timeout=HANG_LIMIT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise RuntimeError(f"{' '.join(cmd)} ran past {HANG_LIMIT:.0f} s") from None
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {err.strip()[-500:]}")
    return {
        "wall": wall,
        "cpu": cpu,
        "returncode": proc.returncode,
        "stderr_lines": err.strip().splitlines(),
        "load_before": list(load0),
        "load_after": list(os.getloadavg()),
    }


def time_render(root: Path, env: dict[str, str], args: Sequence[str] = ()) -> dict[str, Any]:
    """Time ``dhc-bench leaderboard --root ROOT [args]`` in a new process (:func:`time_cli`).

    Parameters
    ----------
    root : Path
        The leaderboard folder rendered.
    env : dict
        The process's environment.
    args : sequence of str
        More arguments (``--no-plots``).

    Returns
    -------
    dict
        As :func:`time_cli`.
    """
    return time_cli(["leaderboard", "--root", str(root), *args], env)


def _numba_cache_state() -> str:
    """``"warm"`` if the plant's numba cache holds compiled kernels, else ``"cold"``, with where."""
    import dhc_env

    where = Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else None
    where = where or Path(dhc_env.__file__).resolve().parent / "__pycache__"
    n = len(list(where.rglob("*.nbi"))) if where.is_dir() else 0
    return f"{'warm' if n else 'cold'} ({n} kernel indexes in {where})"


def _ten_seed_entry(root: Path) -> Path | None:
    best = None
    for p in sorted((root / "entries").glob("*.json")):
        e = json.loads(p.read_text())
        n = len({r.get("agent_index", 0) for r in e["results"]})
        if best is None or n > best[0]:
            best = (n, p)
    return None if best is None else best[1]


# ----- the section -----------------------------------------------------------------------------------
def bench_board(ctx: BenchContext) -> Section:
    """A cold and a warm ``dhc-bench leaderboard`` of the shipped entries, the scoring, and the old bootstrap.

    Parameters
    ----------
    ctx : BenchContext
        ``quick``: renders without plots, no cold-numba render, 500 bootstrap resamples in row 5.

    Returns
    -------
    Section
        One row per measurement: wall [s], CPU [s], what it covers; ``data`` holds the numbers and
        the progress lines of the cold render.
    """
    from dhc_bench.board import submission
    from dhc_bench.board.entries import load_entries
    from dhc_bench.board.render import score_entries
    from dhc_bench.eval import stats as st
    from dhc_bench.eval.scores import BASE_SPEC, score_cells

    if not (SHIPPED / "entries").is_dir():
        raise RuntimeError(f"no shipped leaderboard entries at {SHIPPED / 'entries'}")
    n_entries = len(list((SHIPPED / "entries").glob("*.json")))
    plot_args = ["--no-plots"] if ctx.quick else []
    numba_state = _numba_cache_state()
    rows: list[list[str]] = []
    data: dict[str, Any] = {"entries": n_entries, "plots": not ctx.quick, "numba_cache": numba_state}
    with tempfile.TemporaryDirectory(prefix="dhc-bench-board-") as tmp:
        tmp_path = Path(tmp)
        board = tmp_path / "leaderboard"
        shutil.copytree(SHIPPED / "entries", board / "entries")
        env = {**os.environ, "DHC_BENCH_CACHE": str(tmp_path / "cache")}
        env.pop("DHC_BENCH_PROGRESS", None)
        what = f"{n_entries} entries{'' if plot_args else ' + plots'}"
        runs = [("cold", env, f"new process, empty reference cache; numba cache {numba_state.split()[0]}")]
        runs.append(("warm", env, "new process, reference rows cached"))
        if not ctx.quick:
            cold_numba = {**env, "DHC_BENCH_CACHE": str(tmp_path / "cache2"), "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
            runs.append(("cold_numba", cold_numba, "new process, empty reference and numba caches"))
        key_before = submission.source_fingerprint()
        for key, run_env, cond in runs:
            ctx.log(f"board: {key} render of {what}")
            r = time_render(board, run_env, plot_args)
            data[f"render_{key}"] = r
            cond_load = f"{what}; {cond}; {_load_text(r)}"
            rows.append([f"dhc-bench leaderboard ({key})", f"{r['wall']:.1f}", f"{r['cpu']:.1f}", cond_load])
        # an edit of the plant, agent or evaluation sources between the renders re-runs the references
        data["sources_changed"] = submission.source_fingerprint() != key_before
        if not ctx.quick:  # make demo, end to end, with an empty reference cache; then as after the install
            demos = [("demo", {"DHC_BENCH_CACHE": str(tmp_path / "cache3")}, f"numba cache {numba_state.split()[0]}")]
            demos.append(
                (
                    "demo_cold_numba",
                    {"DHC_BENCH_CACHE": str(tmp_path / "cache4"), "NUMBA_CACHE_DIR": str(tmp_path / "nb2")},
                    "empty numba cache too (as after the install)",
                )
            )
            for key, extra, numba_cond in demos:
                ctx.log(f"board: dhc-bench demo ({key})")
                r = time_cli(["demo", "--out", str(tmp_path / key)], {**env, **extra})
                r["steps"] = demo_steps(r["stderr_lines"], r["wall"])
                data[key] = r
                cond = f"new process, empty reference cache; {numba_cond}; goal <= 300 CPU-s; {_load_text(r)}"
                rows.append([f"dhc-bench demo ({key})", f"{r['wall']:.1f}", f"{r['cpu']:.1f}", cond])
                for k, (label, wall) in enumerate(r["steps"], 1):
                    what = label.split(" into ")[0][:60]
                    rows.append([f"  demo step {k}: {what}", f"{wall:.0f}", "", "wall time of the step (progress)"])
        # the scoring alone, in this process, references cached (no memo of earlier scores)
        os.environ["DHC_BENCH_CACHE"], saved = str(tmp_path / "cache"), os.environ.get("DHC_BENCH_CACHE")
        try:
            entries = load_entries(board)[0]
            submission.clear_score_memo()
            refs = {s: submission.trusted_references(s) for s in sorted({e.entry["suite"]["name"] for e in entries})}
            c0, t0 = _cpu_self(), time.perf_counter()
            scored, errors = score_entries(entries, refs.__getitem__, progress=False)
            wall, cpu = time.perf_counter() - t0, _cpu_self() - c0
            data["scoring"] = {"wall": wall, "cpu": cpu, "scored": len(scored), "errors": len(errors)}
            rows.append(["scoring only (this process)", f"{wall:.1f}", f"{cpu:.1f}", f"{len(scored)} entries scored"])
            # one 10-seed entry: the vectorized bootstrap against the loop it replaced
            path = _ten_seed_entry(board)
            e = json.loads(path.read_text()) if path else None
        finally:
            if saved is None:
                os.environ.pop("DHC_BENCH_CACHE", None)
            else:
                os.environ["DHC_BENCH_CACHE"] = saved
    if e is not None:
        n_res = 500 if ctx.quick else 2000
        table = st.ScoreTable.from_rows(e["results"], score_cells(e["results"], refs[e["suite"]["name"]][BASE_SPEC]))
        ctx.log(f"board: bootstrap of {e['name']} ({table.n_runs} seeds), vectorized and loop")
        c0, t0 = _cpu_self(), time.perf_counter()
        new = st.summarize(table, n_resamples=n_res)
        w_new, c_new = time.perf_counter() - t0, _cpu_self() - c0
        c0, t0 = _cpu_self(), time.perf_counter()
        old = loop_summarize(table, n_resamples=n_res)
        w_old, c_old = time.perf_counter() - t0, _cpu_self() - c0
        same = new == old
        ratio = c_old / max(c_new, 1e-9)
        data["bootstrap"] = {
            "entry": e["name"],
            "suite": e["suite"]["name"],
            "n_seeds": table.n_runs,
            "cells": len(e["results"]),
            "n_resamples": n_res,
            "vectorized": {"wall": w_new, "cpu": c_new},
            "loop": {"wall": w_old, "cpu": c_old},
            "cpu_ratio": ratio,
            "same_numbers": same,
        }
        tag = f"{e['name']}, {table.n_runs} seeds, {len(e['results'])} cells, {n_res} resamples"
        rows.append(["bootstrap, vectorized (summarize)", f"{w_new:.2f}", f"{c_new:.2f}", tag])
        rows.append(["bootstrap, former loop", f"{w_old:.2f}", f"{c_old:.2f}", f"{tag}; same numbers: {same}"])
    cold = data["render_cold"]
    n_cpu = platform_info()["cpu_count"]
    data["goals"] = goals = {"cold_render_wall_le_30s": cold["wall"] <= COLD_RENDER_GOAL}
    notes = [
        f"cold render {cold['wall']:.1f} s wall, {cold['cpu']:.1f} CPU-s: goal <= {COLD_RENDER_GOAL:.0f} s on 2 "
        f"cores {'met' if goals['cold_render_wall_le_30s'] else 'NOT met'} here ({n_cpu} CPUs, {_load_text(cold)}).",
        "A loaded machine inflates the wall times; the CPU times are the better measure of the work "
        "(on 2 quiet cores a render's wall time is at least its CPU time / 2).",
    ]
    for key in ("demo", "demo_cold_numba"):
        if key in data:
            d = data[key]
            goals[f"{key}_cpu_le_300s"] = ok = d["cpu"] <= DEMO_CPU_GOAL
            notes.append(
                f"dhc-bench demo ({key}) {d['cpu']:.1f} CPU-s, {d['wall']:.1f} s wall: goal <= "
                f"{DEMO_CPU_GOAL:.0f} CPU-s {'met' if ok else 'NOT met'} ({_load_text(d)})."
            )
    if data["sources_changed"]:
        notes.append("WARNING: the sources changed during the measurement; the warm render ran the references again.")
    if "bootstrap" in data:
        b = data["bootstrap"]
        notes.append(
            f"bootstrap of one {b['n_seeds']}-seed entry: the former loop takes {b['cpu_ratio']:.0f}x the CPU."
        )
    return Section(
        key="board",
        title="8. Leaderboard render of the shipped entries, and the bootstrap",
        columns=["what", "wall [s]", "CPU [s]", "conditions"],
        rows=rows,
        data=data,
        notes=notes,
    )
