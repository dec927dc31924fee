"""Measure the delay-aware LQG servo: suite score against pid+ff, frictionless plant, delay margin, step time.

Needs the ``control`` extra (``pip install dhc-bench[control]``). Prints:

* the ``standard`` suite scored the leaderboard's way (scale v1, against the base pid+ff run
  here): overall IQM with its 95 % interval and per task, and the mean IAE per task of the LQG
  and pid+ff;
* the frictionless plant (``friction={"Fc": 0, "Fs": 0, "sigma0": 0, "sigma1": 0}``) with the
  controller told the frictionless catalogue: termination and IAE per task;
* the delay margin: IAE per task with 0, 1, 2, ... extra periods of actuation delay (env kwarg
  ``delay=``) on the nominal and frictionless plants, the controller designed for the catalogue's;
* the time of one ``predict`` call over an episode: median and 99th percentile of the wall clock, mean
  of the process's CPU time.

Run::

    python examples/lqg_measure.py                      # standard suite and the rest, about 5 min
    python examples/lqg_measure.py --suite              # no suite: frictionless, delay margin, step time
    python examples/lqg_measure.py --suite heldout --skip-rest
    python examples/lqg_measure.py --short              # a few seconds (the smoke test)
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import dhc_env
from dhc_bench.agents.lqg import LQGController
from dhc_env import PlantModel

#: The frictionless plant: no LuGre friction except the viscous term.
FRICTIONLESS = {"Fc": 0.0, "Fs": 0.0, "sigma0": 0.0, "sigma1": 0.0}


def episode_iae(
    factory: Callable[[gym.Env], Any], env_id: str, *, seed: int = 0, **env_kwargs: Any
) -> tuple[bool, float]:
    """IAE of one episode [m s] and whether it terminated.

    Parameters
    ----------
    factory : callable
        Builds the controller from the env.
    env_id : str
        Registered ID.
    seed : int
        Reset seed.
    **env_kwargs
        Options of ``gym.make``.

    Returns
    -------
    tuple
        ``(terminated, IAE)``.
    """
    env = gym.make(env_id, **env_kwargs)
    dt = float(env.get_wrapper_attr("dt"))
    ctrl = factory(env)
    obs, _ = env.reset(seed=seed)
    iae, start = 0.0, True
    for _ in range(2000):
        a, _ = ctrl.predict(obs, episode_start=start)
        start = False
        obs, _, term, _, info = env.step(a)
        iae += abs(info["x_ref"] - info["x"]) * dt
        if term:
            return True, iae
    return False, iae


def frictionless_lqg(env: gym.Env) -> LQGController:
    """An LQG told the frictionless catalogue (the nominal model with :data:`FRICTIONLESS` friction).

    Parameters
    ----------
    env : gymnasium.Env
        The environment.

    Returns
    -------
    LQGController
        The controller.
    """
    nominal: PlantModel = env.get_wrapper_attr("nominal")
    return LQGController(env, model=dataclasses.replace(nominal, friction=nominal.friction.replace(**FRICTIONLESS)))


def suite_scores(suite: str = "standard", compare: tuple[str, ...] = ()) -> None:
    """Score the LQG on a suite against pid+ff, the leaderboard's way, and print the scored costs.

    Parameters
    ----------
    suite : str
        Suite name.
    compare : tuple of str
        Other agent specs (e.g. ``"adaptive"``) whose scored costs are printed beside.
    """
    from dhc_bench.board.submission import score_results, trusted_references
    from dhc_bench.eval.scores import BASE_SPEC, COST_COMPONENTS
    from dhc_bench.eval.suite import run_suite

    t0 = time.perf_counter()
    made: list[LQGController] = []

    def factory(env: gym.Env) -> LQGController:
        made.append(LQGController(env))
        return made[-1]

    rows = [r.to_dict() for r in run_suite(factory, suite, progress=False)]
    refs = trusted_references(suite)
    sc = score_results(rows, refs)
    o = sc["overall"]
    took = time.perf_counter() - t0
    print(f"LQG on {suite}: score {o['iqm']:.1f} [{o['ci'][0]:.1f}, {o['ci'][1]:.1f}] ({took:.0f} s)")
    print(f"  saturated steps: {sum(c.saturated_steps for c in made)} of {2000 * len(made)}")
    for task, agg in sc["per_task"].items():
        print(
            f"  {task:9s} {agg['iqm']:6.1f} [{agg['ci'][0]:.1f}, {agg['ci'][1]:.1f}]; terminated "
            f"{sum(r['terminated'] for r in rows if r['task'] == task)}"
        )
    for key, agg in sc["per_scenario"].items():
        print(f"    {key:22s} {agg['iqm']:6.1f}")
    others = {"LQG": rows, BASE_SPEC: refs[BASE_SPEC]}
    for spec in compare:
        others[spec] = [r.to_dict() for r in run_suite(spec, suite, workers=1, progress=False)]
    print("  median over the cells of each scored cost [um, um s or um/s]: " + " | ".join(others))
    for task, costs in COST_COMPONENTS.items():
        for cost in costs:
            vals = []
            for r in others.values():
                got = [x["metrics"].get(cost.key) for x in r if x["task"] == task]
                got = [v for v in got if v is not None]
                vals.append(f"{np.median(got) * 1e6:.3f}" if got else "-")
            if any(v != "-" for v in vals):
                print(f"    {task:9s} {cost.key:24s} " + " | ".join(vals))


def main(argv: list[str] | None = None) -> None:
    """Run the measurements.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", nargs="*", default=["standard"], help="suites to score on (none: skip)")
    ap.add_argument("--skip-rest", action="store_true", help="only the suites")
    ap.add_argument("--compare", nargs="*", default=[], help="agent specs whose costs are printed beside")
    ap.add_argument("--max-extra-delay", type=int, default=6, help="largest extra delay tried [periods]")
    ap.add_argument("--short", action="store_true", help="a few seconds: no suite, the step task, one extra period")
    args = ap.parse_args(argv)
    if args.max_extra_delay < 0:
        ap.error(f"--max-extra-delay must be >= 0, got {args.max_extra_delay}")
    ids = dhc_env.V1_IDS[:1] if args.short else dhc_env.V1_IDS
    if args.short:
        args.suite, args.max_extra_delay = [], 1
    for suite in args.suite:
        suite_scores(suite, tuple(args.compare))
    if args.skip_rest:
        return
    print("frictionless plant, controller told the frictionless catalogue (terminated, IAE um s):")
    for env_id in ids:
        term, iae = episode_iae(frictionless_lqg, env_id, friction=FRICTIONLESS)
        print(f"  {env_id:18s} {term!s:5s} {iae * 1e6:.3f}")
    print("delay margin: IAE [um s] per task with extra periods of delay (T: terminated)")
    cases: tuple[tuple[str, Callable[[gym.Env], Any], dict[str, Any]], ...] = (
        ("nominal", LQGController, {}),
        ("frictionless", frictionless_lqg, {"friction": FRICTIONLESS}),
    )
    for label, factory, kw in cases:
        for extra in range(args.max_extra_delay + 1):
            cells = []
            for env_id in ids:
                term, iae = episode_iae(factory, env_id, delay=1 + extra, **kw)
                cells.append(f"{'T' if term else ''}{iae * 1e6:.3f}")
            print(f"  {label:12s} +{extra}: " + " / ".join(cells))
    env = gym.make("DHC-Triangle-v1")
    ctrl = LQGController(env)
    obs, _ = env.reset(seed=0)
    times, cpu = [], 0.0
    for k in range(200 if args.short else 2000):
        t, c = time.perf_counter(), time.process_time()
        a, _ = ctrl.predict(obs, episode_start=k == 0)
        cpu += time.process_time() - c
        times.append(time.perf_counter() - t)
        obs, *_ = env.step(a)
    us = np.array(times) * 1e6
    med, p99, mean_cpu = np.median(us), np.percentile(us, 99), cpu / len(times) * 1e6
    print(
        f"predict: median {med:.1f} us wall, 99th percentile {p99:.1f} us wall, mean {mean_cpu:.1f} us of CPU "
        "per step (budget 1000; wall-clock outliers are other processes on a loaded machine)"
    )


if __name__ == "__main__":
    main()
