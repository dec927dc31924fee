"""Fuzzing of the environment's inputs: ``dhc-bench fuzz --cases 10000`` (``make fuzz``).

Each case is an environment ID, keyword arguments of ``gym.make`` (friction, cylinder and sensing
dicts, drift specs in the dict form, delay, dt, duration, substeps, integrator, ...), reset options
and a short sequence of actions, drawn from a generator seeded by ``(seed, case index)``: a run is
deterministic and any case can be replayed alone (``--case N``). Most values are plausible (near
the defaults or anywhere in the fields' physical ranges), some at or just beyond a range end, and
some malformed (NaN, infinities, ``10**400``, strings, complex numbers, nested lists, objects).

Cases run in a pool of worker processes (two by default). Each worker caps its address space
(``resource.setrlimit(RLIMIT_AS, ...)``) and every case has a time limit; a worker that exceeds it
is killed and replaced. Every case ends in one outcome class (:data:`OUTCOMES`):

``ok``
    The episode ran: every observation is a finite float32 array of shape ``(8,)``, every reward
    a finite float, and every refused action was refused with a clear error.
``clear error``
    A ``ValueError`` whose message names a field (:func:`names_a_field`).
``unclear error``
    Any other exception, or a ``ValueError`` whose message names no field.
``hang``
    The case exceeded its time limit, or one step took longer than :data:`STEP_LIMIT`.
``memory``
    A ``MemoryError`` (the address-space cap), or the worker killed by the system.
``non-finite observation``
    An observation or reward that is not finite (or an observation that is not float32 of shape (8,)).
``crash``
    The worker died otherwise (a signal such as SIGSEGV).

The run prints a table of the classes, the first reproducer of each bad class, and exits with
status 1 when any bad class occurred.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import re
import signal
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from dhc_bench.bench.fuzz_cases import DEFAULT_STEPS, Case, case_repr, make_case

__all__ = [
    "BAD_OUTCOMES",
    "OUTCOMES",
    "Case",
    "Result",
    "add_fuzz_arguments",
    "make_case",
    "names_a_field",
    "run_case",
    "run_fuzz",
]

#: Outcome classes, in the order of the table.
OUTCOMES: tuple[str, ...] = (
    "ok",
    "clear error",
    "unclear error",
    "hang",
    "memory",
    "non-finite observation",
    "crash",
)
#: The classes that are bugs.
BAD_OUTCOMES: tuple[str, ...] = OUTCOMES[2:]

#: Time limit of one case [s] (a case takes milliseconds; the limit allows for a busy machine).
DEFAULT_TIMEOUT = 120.0
#: Longest wall time of one step [s]; a step is at most ``MAX_SPLIT`` (256) times a normal one, a few
#: milliseconds at 1000 substeps, and a slower one is a ``hang`` (unbounded work per step).
STEP_LIMIT = 5.0
#: Address-space cap of a worker [MiB] (a worker peaks at about 0.5 GiB of address space).
DEFAULT_MEMORY_MB = 2048
#: Time limit of a worker's start (imports, loading the compiled kernels) [s].
START_TIMEOUT = 600.0


# ----------------------------------------------------------------------------------------------
# messages
# ----------------------------------------------------------------------------------------------
_VOCABULARY: tuple[re.Pattern[str], ...] | None = None


def _vocabulary() -> tuple[re.Pattern[str], ...]:
    """Patterns of every name a user can give: keyword arguments, dataclass fields, options, the action."""
    global _VOCABULARY
    if _VOCABULARY is None:
        import dataclasses
        import inspect

        from dhc_env import CylinderParams, DHCEnv, LuGreParams, SensingParams
        from dhc_env.drift import DRIFT_FIELDS, Profile

        names = set(inspect.signature(DHCEnv.__init__).parameters) - {"self"}
        for cls in (CylinderParams, LuGreParams, SensingParams, Profile):
            names |= {f.name for f in dataclasses.fields(cls)}
        names |= set(DRIFT_FIELDS) | {"action", "options", "profiles", "drift", "CylinderParams", "LuGreParams"}
        names |= {"SensingParams", "Profile"}
        names -= {"kind", "name"}  # generic words: a message naming them names "drift" or "Profile" too
        patterns = []
        for n in sorted(names):
            if len(n) == 1:  # A, m, w: only as the subject of "... must"
                patterns.append(re.compile(rf"(?<![\w.]){re.escape(n)} must\b"))
            else:
                patterns.append(re.compile(rf"(?<![\w]){re.escape(n)}(?![\w])"))
        _VOCABULARY = tuple(patterns)
    return _VOCABULARY


def names_a_field(message: str) -> bool:
    """Whether an error message names a field a user can set (a keyword argument, a parameter, the action).

    Parameters
    ----------
    message : str
        The message of a ``ValueError``.

    Returns
    -------
    bool
        True when one of the environment's argument, parameter, option or action names appears
        in it as a word.
    """
    return any(p.search(message) for p in _vocabulary())


# ----------------------------------------------------------------------------------------------
# running one case
# ----------------------------------------------------------------------------------------------
@dataclass
class Result:
    """What one case gave.

    Attributes
    ----------
    index : int
        Case number.
    outcome : str
        One of :data:`OUTCOMES`.
    detail : str
        The error, or what was not finite (empty for ``ok``).
    phase : str
        Where it happened: ``"make"``, ``"reset"``, ``"step"`` or ``""``.
    steps : int
        Steps taken.
    slowest_step : float
        Wall time of the slowest step [s].
    termination : str
        ``info["termination_reason"]`` if the episode terminated, else ``""``.
    """

    index: int
    outcome: str
    detail: str = ""
    phase: str = ""
    steps: int = 0
    slowest_step: float = 0.0
    termination: str = ""


def _classify_error(err: BaseException) -> tuple[str, str]:
    """``(outcome, detail)`` of an exception raised by the environment."""
    detail = f"{type(err).__name__}: {case_repr(str(err), 500)}"
    if isinstance(err, MemoryError):
        return "memory", detail
    if type(err) is ValueError and names_a_field(str(err)):
        return "clear error", detail
    return "unclear error", detail


def _bad_observation(obs: Any) -> str:
    import numpy as np

    if not isinstance(obs, np.ndarray) or obs.dtype != np.float32 or obs.shape != (8,):
        return f"observation is not float32 of shape (8,): {case_repr(obs, 200)}"
    if not np.all(np.isfinite(obs)):
        return f"observation is not finite: {obs.tolist()}"
    return ""


def run_case(case: Case, step_limit: float = STEP_LIMIT) -> Result:
    """Run one case in this process and classify it.

    Parameters
    ----------
    case : Case
        The case.
    step_limit : float
        Longest wall time of one step [s]; a slower step makes the case a ``hang``.

    Returns
    -------
    Result
        Its outcome. Refused actions do not end the episode (the next action is given); the
        outcome is the worst event: non-finite > unclear > clear error > ok.
    """
    import warnings

    import gymnasium as gym

    res = Result(case.index, "ok")
    clear: tuple[str, str] | None = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            env = gym.make(case.env_id, **case.kwargs)
        except Exception as err:
            res.outcome, res.detail = _classify_error(err)
            res.phase = "make"
            return res
        try:
            obs, _ = env.reset(seed=case.reset_seed, options=case.options)
        except Exception as err:
            res.outcome, res.detail = _classify_error(err)
            res.phase = "reset"
            return res
        bad = _bad_observation(obs)
        if bad:
            res.outcome, res.detail, res.phase = "non-finite observation", bad, "reset"
            return res
        for a in case.actions:
            t0 = time.perf_counter()
            try:
                obs, reward, terminated, truncated, info = env.step(a)
            except Exception as err:
                res.slowest_step = max(res.slowest_step, time.perf_counter() - t0)
                outcome, detail = _classify_error(err)
                if outcome != "clear error":
                    res.outcome, res.detail, res.phase = outcome, detail, "step"
                    return res
                clear = clear or (detail, "step")
                continue
            took = time.perf_counter() - t0
            res.slowest_step = max(res.slowest_step, took)
            res.steps += 1
            if took > step_limit:
                res.outcome, res.phase = "hang", "step"
                res.detail = f"step {res.steps} took {took:.2f} s (limit {step_limit:g} s)"
                return res
            bad = _bad_observation(obs)
            if not bad and not (isinstance(reward, float) and math.isfinite(reward)):
                bad = f"reward is not a finite float: {reward!r}"
            if bad:
                res.outcome, res.detail, res.phase = "non-finite observation", bad, "step"
                return res
            if terminated or truncated:
                res.termination = str(info.get("termination_reason", "truncated"))
                break
    if clear is not None:
        res.outcome, (res.detail, res.phase) = "clear error", clear
    return res


# ----------------------------------------------------------------------------------------------
# worker processes
# ----------------------------------------------------------------------------------------------
def _worker(conn: Connection, seed: int, steps: int, memory_mb: int, runner: Callable[[Case], Result]) -> None:
    """A worker: cap the address space, load the environment, then run the cases it is sent with ``runner``."""
    import resource

    cap = memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    import numpy as np

    # load the compiled kernels before the first timed case
    run_case(Case(-1, seed, "DHC-Step-v1", {}, None, 0, [np.zeros(1, dtype=np.float32)]))
    conn.send("ready")
    while True:
        try:
            index = conn.recv()
        except EOFError:
            return
        if index is None:
            return
        try:
            result = runner(make_case(seed, index, steps))
        except MemoryError:
            result = Result(index, "memory", "MemoryError outside the environment")
        except Exception as err:  # the generator itself failed: report it, never hide it
            result = Result(index, "unclear error", f"fuzz harness: {type(err).__name__}: {err}", "harness")
        conn.send(result)


class _Worker:
    """A worker process and the case it runs."""

    def __init__(self, ctx: Any, seed: int, steps: int, memory_mb: int, runner: Callable[[Case], Result]) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, seed, steps, memory_mb, runner), daemon=True)
        self.proc.start()
        child.close()
        if not self.conn.poll(START_TIMEOUT):
            self.stop()
            raise RuntimeError(f"a fuzz worker did not start within {START_TIMEOUT:g} s")
        msg = self.conn.recv()
        if msg != "ready":
            raise RuntimeError(f"a fuzz worker failed to start: {msg!r}")
        self.index: int | None = None
        self.deadline = 0.0

    def submit(self, index: int, timeout: float) -> None:
        self.index = index
        self.deadline = time.monotonic() + timeout
        self.conn.send(index)

    def stop(self) -> None:
        """Kill the process (this worker's own, by its handle)."""
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5.0)
        self.conn.close()


def run_fuzz(
    cases: int,
    seed: int = 0,
    workers: int = 2,
    timeout: float = DEFAULT_TIMEOUT,
    memory_mb: int = DEFAULT_MEMORY_MB,
    steps: int = DEFAULT_STEPS,
    progress: bool = True,
    runner: Callable[[Case], Result] = run_case,
) -> list[Result]:
    """Run cases ``0 .. cases - 1`` of the run seeded ``seed`` in a pool of worker processes.

    Parameters
    ----------
    cases : int
        Number of cases.
    seed : int
        Seed of the case generator.
    workers : int
        Worker processes.
    timeout : float
        Time limit of one case [s]; past it the case is a ``hang`` and its worker is replaced.
    memory_mb : int
        Address-space cap of each worker [MiB].
    steps : int
        Most actions of an episode.
    progress : bool
        Print a progress line to stderr every 500 cases.
    runner : callable, optional
        What a worker does with a case (default :func:`run_case`): a module-level function (the
        workers are spawned, so it must be importable there) taking a :class:`Case` and returning
        its :class:`Result`, e.g. to check another property of the cases in the same sandbox.

    Returns
    -------
    list of Result
        One per case, in case order.
    """
    ctx = mp.get_context("spawn")
    pool = [_Worker(ctx, seed, steps, memory_mb, runner) for _ in range(max(1, min(workers, cases)))]
    todo = iter(range(cases))
    results: dict[int, Result] = {}
    reported = 0

    def feed(w: _Worker) -> None:
        index = next(todo, None)
        w.index = None
        if index is not None:
            w.submit(index, timeout)

    try:
        for w in pool:
            feed(w)
        while any(w.index is not None for w in pool):
            busy = [w for w in pool if w.index is not None]
            now = time.monotonic()
            ready = wait([w.conn for w in busy], timeout=max(0.0, min(w.deadline for w in busy) - now))
            for i, w in enumerate(pool):
                if w.index is None:
                    continue
                index = w.index
                died = ""
                if w.conn in ready:
                    try:
                        results[index] = w.conn.recv()
                        feed(w)
                        continue
                    except (EOFError, OSError):
                        died = "the worker died"
                elif time.monotonic() < w.deadline:
                    continue
                # a hang or a dead worker: record it, replace the worker
                w.proc.join(2.0 if died else 0.0)
                code = w.proc.exitcode
                if died and code is not None and code < 0:
                    sig = -code
                    outcome = "memory" if sig == signal.SIGKILL else "crash"
                    results[index] = Result(index, outcome, f"worker killed by signal {signal.Signals(sig).name}")
                elif died:
                    results[index] = Result(index, "crash", f"worker exited with status {code}")
                else:
                    results[index] = Result(index, "hang", f"no result within {timeout:g} s")
                w.stop()
                pool[i] = _Worker(ctx, seed, steps, memory_mb, runner)
                feed(pool[i])
            if progress and len(results) >= reported + 500 and len(results) < cases:
                reported = len(results) // 500 * 500
                print(f"fuzz: {reported}/{cases} cases", file=sys.stderr, flush=True)
    finally:
        for w in pool:
            try:
                w.conn.send(None)
            except OSError:
                pass
            w.proc.join(2.0)
            w.stop()
    return [results[i] for i in range(cases)]


# ----------------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------------
def format_report(results: Sequence[Result], seed: int, wall: float, workers: int, steps: int) -> str:
    """The table by outcome class, the episodes' ends, and the first reproducer of each bad class.

    Parameters
    ----------
    results : sequence of Result
        The results of :func:`run_fuzz`.
    seed : int
        Seed of the run.
    wall : float
        Wall time of the run [s].
    workers : int
        Worker processes.
    steps : int
        Most actions of an episode.

    Returns
    -------
    str
        The report.
    """
    n = len(results)
    counts = Counter(r.outcome for r in results)
    lines = [
        f"fuzz: {n} cases, seed {seed}, {workers} workers, episodes of at most {steps} steps, "
        f"wall time {wall:.1f} s ({1e3 * wall / max(n, 1):.1f} ms per case)",
        "",
        f"{'outcome':<24}{'cases':>8}{'share':>9}",
    ]
    for o in OUTCOMES:
        lines.append(f"{o:<24}{counts.get(o, 0):>8}{100.0 * counts.get(o, 0) / max(n, 1):>8.1f}%")
    lines.append(f"{'total':<24}{n:>8}")
    phases = Counter(r.phase for r in results if r.outcome == "clear error")
    ends = Counter(r.termination or "ran all its actions" for r in results if r.outcome == "ok")
    slow = max(results, key=lambda r: r.slowest_step, default=None)
    lines += [
        "",
        "clear errors by phase: " + ", ".join(f"{k} {v}" for k, v in sorted(phases.items())),
        "ok episodes by end: " + ", ".join(f"{k} {v}" for k, v in sorted(ends.items())),
    ]
    if slow is not None:
        lines.append(f"slowest step: {1e3 * slow.slowest_step:.2f} ms (case {slow.index})")
    for o in BAD_OUTCOMES:
        first = next((r for r in results if r.outcome == o), None)
        if first is None:
            continue
        every = [r.index for r in results if r.outcome == o]
        more = f" (of {len(every)}: {', '.join(map(str, every[:20]))}{', ...' if len(every) > 20 else ''})"
        lines += ["", f"first '{o}': case {first.index}{more} ({first.phase or '-'}): {first.detail}"]
        try:
            lines.append(make_case(seed, first.index, steps).describe())
        except Exception as err:  # the reproducer's text is a courtesy; the case number is enough
            lines.append(f"(could not describe the case: {err})")
    return "\n".join(lines)


def add_fuzz_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench fuzz`` to ``parser`` (and set ``func``).

    ``dhc-bench fuzz [--cases N] [--seed S] [--workers W] [--case I]`` runs the fuzz set and prints
    its table (exit status 0 when no case fell in a bad class, else 1); ``--case I`` replays one
    case in this process, with its traceback.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("fuzz")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    ap = parser
    ap.add_argument("--cases", type=int, default=1000, help="number of cases (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the case generator (default 0)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="time limit of a case [s]")
    ap.add_argument("--memory-mb", type=int, default=DEFAULT_MEMORY_MB, help="address-space cap of a worker [MiB]")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="most actions of an episode")
    ap.add_argument("--case", type=int, default=None, help="replay one case in this process, with its traceback")
    ap.set_defaults(func=_cmd_fuzz)
    return ap


def _cmd_fuzz(args: argparse.Namespace) -> int:
    if args.cases < 1 or args.workers < 1 or args.steps < 1 or args.timeout <= 0 or args.memory_mb < 256:
        raise ValueError("--cases, --workers and --steps must be >= 1, --timeout > 0, --memory-mb >= 256")
    if args.case is not None:
        case = make_case(args.seed, args.case, args.steps)
        print(case.describe())
        import gymnasium as gym

        try:  # the raw calls, so that the traceback shows where an error comes from
            env = gym.make(case.env_id, **case.kwargs)
            env.reset(seed=case.reset_seed, options=case.options)
            for a in case.actions:
                try:
                    env.step(a)
                except ValueError as err:
                    print(f"refused action {case_repr(a, 100)}: {err}")
        except Exception:
            traceback.print_exc()
        res = run_case(case)
        print(f"outcome: {res.outcome} ({res.phase or '-'}) {res.detail}")
        return 0 if res.outcome not in BAD_OUTCOMES else 1
    t0 = time.perf_counter()
    results = run_fuzz(args.cases, args.seed, args.workers, args.timeout, args.memory_mb, args.steps)
    wall = time.perf_counter() - t0
    print(format_report(results, args.seed, wall, args.workers, args.steps))
    return 1 if any(r.outcome in BAD_OUTCOMES for r in results) else 0
