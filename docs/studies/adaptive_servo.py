r"""Study: the adaptive LuGre servo (:class:`dhc_bench.agents.adaptive_servo.AdaptiveServoController`).

A measurement script, not part of the package. Every score is the board's
(:func:`dhc_bench.board.submission.score_results` against pid+ff's rows on the same cells).

* ``tune CONFIGS_JSON``: configurations (a JSON list of dicts of gain overrides and the options
  ``adapt``, ``friction``, ``load``) on the tuning cells of
  :data:`~dhc_bench.agents.adaptive_servo.SERVO_TUNING` (seeds outside every suite); prints the
  IQM of the cell scores against pid+ff on the same cells, per task, terminations, median IAE.
* ``suite [--suite NAME] [--no-ablations]``: ``standard`` (default) for the servo, its
  ablations (adaptation off, friction compensation off, estimates starting at 0.5x), the paper's
  adaptive law and pid+ff; overall and per task with 95 % intervals.
* ``frictionless``: the ``standard`` cells on the frictionless plant (``Fc = Fs = sigma0 =
  sigma1 = 0``, viscous ``sigma2`` kept), every controller told the frictionless catalogue;
  scored against pid+ff on the frictionless plant, and against pid+ff on ``standard`` (the
  friction attribution: what removing friction would give the entry on the same scale).
* ``delay``: the tuning cells at 1-5 periods of actuation delay, nominal and frictionless plant:
  terminations and median IAE per task (the delay margin).
* ``timing``: the cost of one ``predict`` call on one observation (median over repeats).

    OMP_NUM_THREADS=1 python docs/studies/adaptive_servo.py suite      # about 4 CPU-minutes
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import dhc_env
from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.adaptive_servo import AdaptiveServoController
from dhc_bench.agents.base import plant_model
from dhc_bench.agents.feedforward import FeedforwardController
from dhc_bench.board.submission import score_results
from dhc_bench.eval.scores import iqm, score_cells
from dhc_bench.eval.suite import SUITES, Cell, Suite, run_suite

#: The tuning cells: the three v1 tasks under each friction scenario, on seeds no suite uses.
TUNING_CELLS = [
    Cell(e, s, seed)
    for e in dhc_env.V1_IDS
    for s, seed in [("none", 300), ("warmup", 301), ("wear", 302)] + [("random", k) for k in range(200, 204)]
]
FRICTIONLESS = {"Fc": 0.0, "Fs": 0.0, "sigma0": 0.0, "sigma1": 0.0}
TASKS = ("step", "ramp", "triangle")


def frictionless_factory(cls: Callable[..., Any], **kwargs: Any) -> Callable[[Any], Any]:
    """A factory building ``cls`` told the frictionless catalogue (the nominal one, friction zeroed).

    Parameters
    ----------
    cls : callable
        A controller class taking ``(env, model=..., **kwargs)``.
    **kwargs
        Passed on.

    Returns
    -------
    callable
        ``env -> controller``.
    """

    def make(env: Any) -> Any:
        nominal = plant_model(env)
        model = dataclasses.replace(nominal, friction=nominal.friction.replace(**FRICTIONLESS))
        return cls(env, model=model, **kwargs)

    return make


def rows_of(factory: Any, suite: Suite, cells: Sequence[Cell] | None = None) -> list[dict[str, Any]]:
    """Result rows of ``factory`` on ``suite`` (optionally only ``cells``).

    Parameters
    ----------
    factory : callable or object with predict
        The agent.
    suite : Suite
        The suite (its env kwargs).
    cells : sequence of Cell, optional
        Restrict to these cells.

    Returns
    -------
    list of dict
        Rows as an entry stores them.
    """
    return [r.to_dict() for r in run_suite(factory, suite, progress=False, cells=cells)]


def board_line(label: str, rows: list[dict[str, Any]], base: list[dict[str, Any]]) -> str:
    """One line: the board's overall and per-task IQM with 95 % intervals, and terminations.

    Parameters
    ----------
    label : str
        Row label.
    rows, base : list of dict
        The agent's and pid+ff's rows on the same cells.

    Returns
    -------
    str
        The formatted line.
    """
    s = score_results(rows, {"pid+ff": base})
    o = s["overall"]
    out = f"{label:34s} {o['iqm']:+6.1f} [{o['ci'][0]:+6.1f}, {o['ci'][1]:+6.1f}]"
    for t in TASKS:
        a = s["per_task"][t]
        out += f" | {t} {a['iqm']:+6.1f} [{a['ci'][0]:+6.1f}, {a['ci'][1]:+6.1f}]"
    return out + f" | terminated {sum(r['terminated'] for r in rows)}"


def iae_line(rows: list[dict[str, Any]]) -> str:
    """Median IAE per task [um s] and terminations.

    Parameters
    ----------
    rows : list of dict
        Result rows.

    Returns
    -------
    str
        The formatted text.
    """
    parts = []
    for t in TASKS:
        vals = [r["metrics"].get("iae") for r in rows if r["task"] == t]
        vals = [np.inf if v is None else v for v in vals]
        parts.append(f"{t} {np.median(vals) * 1e6:.3f}")
    return "IAE " + " / ".join(parts) + f" um s, terminated {sum(r['terminated'] for r in rows)}/{len(rows)}"


def cmd_tune(configs: list[dict[str, Any]]) -> None:
    """Score configurations on the tuning cells.

    Parameters
    ----------
    configs : list of dict
        Gain overrides and options per configuration.
    """
    suite = SUITES["standard"]
    base = rows_of(FeedforwardController, suite, TUNING_CELLS)
    for cfg in configs:
        opts = {k: v for k, v in cfg.items() if k in ("adapt", "friction", "load")}
        gains = {k: (tuple(v) if isinstance(v, list) else v) for k, v in cfg.items() if k not in opts}
        rows = rows_of(lambda env, o=opts, g=gains: AdaptiveServoController(env, **o, **g), suite, TUNING_CELLS)
        sc = np.array(score_cells(rows, base))
        per = {t: np.mean([x for x, r in zip(sc, rows, strict=True) if r["task"] == t]) for t in TASKS}
        print(
            f"{json.dumps(cfg):50s} iqm {iqm(sc):+6.1f} mean {sc.mean():+6.1f} | "
            + " ".join(f"{t} {v:+6.1f}" for t, v in per.items())
            + " | "
            + iae_line(rows),
            flush=True,
        )


def cmd_suite(name: str = "standard", ablations: bool = True) -> None:
    """The servo, its ablations, the paper's law and pid+ff on a suite.

    Parameters
    ----------
    name : str
        Suite name (default ``standard``).
    ablations : bool
        Also run the ablations (default True).
    """
    suite = SUITES[name]
    base = rows_of(FeedforwardController, suite)
    variants: list[tuple[str, Any]] = [
        ("pid+ff", FeedforwardController),
        ("adaptive (paper's law, V1_GAINS)", AdaptiveController),
        ("adaptive-servo", AdaptiveServoController),
        ("adaptive-servo, adaptation off", lambda env: AdaptiveServoController(env, adapt=False)),
        ("adaptive-servo, friction off", lambda env: AdaptiveServoController(env, friction=False)),
        ("adaptive-servo, init 0.5x", lambda env: AdaptiveServoController(env, init_scale=0.5)),
        ("adaptive-servo, init 0.5x, adapt off", lambda env: AdaptiveServoController(env, init_scale=0.5, adapt=False)),
    ]
    if not ablations:
        variants = variants[:3]
    for label, fac in variants:
        rows = base if label == "pid+ff" else rows_of(fac, suite)
        print(board_line(label, rows, base), flush=True)


def cmd_frictionless() -> None:
    """The ``standard`` cells on the frictionless plant, each controller told the frictionless catalogue."""
    std = SUITES["standard"]
    suite = dataclasses.replace(std, name="standard-frictionless", env_kwargs={"friction": FRICTIONLESS})
    base = rows_of(frictionless_factory(FeedforwardController), suite)
    std_base = rows_of(FeedforwardController, std)
    print("pid+ff (frictionless catalogue):", iae_line(base), flush=True)
    print(board_line("pid+ff vs pid+ff on standard", base, std_base), flush=True)
    for label, cls in (("adaptive-servo", AdaptiveServoController), ("adaptive (paper's law)", AdaptiveController)):
        rows = rows_of(frictionless_factory(cls), suite)
        print(board_line(label, rows, base), "|", iae_line(rows), flush=True)
        # friction attribution: the frictionless rows scored against pid+ff on the plant with friction
        print(board_line(f"{label} vs pid+ff on standard", rows, std_base), flush=True)


def cmd_delay(delays: Sequence[int]) -> None:
    """Terminations and median IAE on the tuning cells at several actuation delays.

    Parameters
    ----------
    delays : sequence of int
        Total actuation delays [control periods] (the catalogue's is 1).
    """
    std = SUITES["standard"]
    for plant, kwargs, fac in (
        ("nominal", {}, AdaptiveServoController),
        ("frictionless", {"friction": FRICTIONLESS}, frictionless_factory(AdaptiveServoController)),
    ):
        for d in delays:
            suite = dataclasses.replace(std, name=f"delay-{d}", env_kwargs={**kwargs, "delay": d})
            print(f"{plant:12s} delay {d}: {iae_line(rows_of(fac, suite, TUNING_CELLS))}", flush=True)


def cmd_timing(repeats: int = 7, n: int = 2000) -> None:
    """Median cost of one ``predict`` call on one observation of DHC-Triangle-v1.

    Parameters
    ----------
    repeats : int
        Repeats of the loop over the recorded observations.
    n : int
        Observations recorded (one episode of 2000 steps by default).
    """
    import gymnasium as gym

    env = gym.make("DHC-Triangle-v1")
    obs, _ = env.reset(seed=300)
    recorded = []
    ctrl = AdaptiveServoController(env)
    start = True
    for _ in range(n):
        recorded.append(obs)
        act, _ = ctrl.predict(obs, episode_start=np.array([start]))
        start = False
        obs, *_ = env.step(act)
    for label, fac in (
        ("adaptive-servo", AdaptiveServoController),
        ("adaptive (paper's law)", AdaptiveController),
        ("pid+ff", FeedforwardController),
    ):
        c = fac(env)
        c.predict(recorded[0], episode_start=np.array([True]))
        no = np.array([False])
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for o in recorded:
                c.predict(o, episode_start=no)
            times.append((time.perf_counter() - t0) / len(recorded))
        print(f"{label:24s} predict: median {np.median(times) * 1e6:.1f} us per step (min {min(times) * 1e6:.1f})")


def main(argv: Sequence[str] | None = None) -> None:
    """Command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("tune")
    t.add_argument("configs", help="JSON list of dicts of gain overrides")
    su = sub.add_parser("suite")
    su.add_argument("--suite", default="standard", choices=sorted(SUITES))
    su.add_argument("--no-ablations", action="store_true", help="only pid+ff, the paper's law and the servo")
    sub.add_parser("frictionless")
    d = sub.add_parser("delay")
    d.add_argument("--delays", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    sub.add_parser("timing")
    a = p.parse_args(argv)
    if a.cmd == "tune":
        cmd_tune(json.loads(a.configs))
    elif a.cmd == "suite":
        cmd_suite(a.suite, not a.no_ablations)
    elif a.cmd == "frictionless":
        cmd_frictionless()
    elif a.cmd == "delay":
        cmd_delay(a.delays)
    else:
        cmd_timing()


if __name__ == "__main__":
    main()
