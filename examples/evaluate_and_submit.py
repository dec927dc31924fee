"""Evaluate the PID-B and adaptive baselines on a suite, build leaderboard entries and submit them.

Uses the evaluation API:

* :func:`dhc_bench.agents.registry.make_agent` builds an agent from its spec (``"pid"``,
  ``"adaptive"``, ``"adaptive:fixed"``, or a saved agent's folder) for a given env;
* :func:`dhc_bench.eval.suite.run_suite` runs a spec on every cell (task, drift scenario, seed) of
  a suite and returns the metrics of each cell;
* :func:`dhc_bench.board.submission.build_entry` scores the results against the two references
  (PID-B = 0, adaptive law = 100, per cell on the IAE) and adds provenance;
* :func:`dhc_bench.board.entries.submit` validates the entry and writes it atomically under
  ``{root}/entries/``.

The entries go to ``--root``, by default a temporary folder that is deleted at the end: this example
never writes into the repository's ``leaderboard/``.

Run::

    python examples/evaluate_and_submit.py --short   # one step-task cell, one process, a few seconds
    python examples/evaluate_and_submit.py           # the "quick" suite (12 cells)
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym

import dhc_env  # noqa: F401  (registers the IDs)
from dhc_bench.agents.registry import make_agent
from dhc_bench.board.entries import load_entries, submit
from dhc_bench.board.submission import build_entry
from dhc_bench.eval.scores import BASE_SPEC
from dhc_bench.eval.suite import Suite, get_suite, run_suite

#: The agents evaluated: the two references of the score.
SPECS: tuple[str, ...] = ("pid", "adaptive")

#: A one-cell suite for ``--short``: the step task, no drift. Its name is not a registered suite,
#: so a leaderboard shows its entries apart from the standard ones.
SHORT_SUITE = Suite("example-short", 1, env_ids=("DHC-Step-v0",), scenarios=("none",), random_seeds=(0,))


def show_one_action() -> None:
    """Build each agent with :func:`make_agent` and print its first action on ``DHC-Step-v0``."""
    env = gym.make("DHC-Step-v0")
    obs, _ = env.reset(seed=0)
    for spec in SPECS:
        agent = make_agent(spec, env)
        action, _ = agent.predict(obs, episode_start=True, deterministic=True)
        print(f"make_agent({spec!r}): {type(agent).__name__}, first action {float(action[0]):+.4f}")
    env.close()


def evaluate_and_submit(suite: Suite, root: Path, workers: int) -> list[Path]:
    """Evaluate :data:`SPECS` on ``suite`` and submit one entry each to the leaderboard at ``root``.

    Parameters
    ----------
    suite : Suite
        The evaluation suite.
    root : Path
        Leaderboard folder (entries go to ``root/entries/``).
    workers : int
        Worker processes of :func:`run_suite` (1: in this process).

    Returns
    -------
    list of Path
        The submitted entry files.
    """
    results = {spec: run_suite(spec, suite, workers=workers, progress=False) for spec in SPECS}
    # the score's reference is the base of scale v1 (PID-B with static friction feed-forward), run here
    refs = {BASE_SPEC: [r.to_dict() for r in run_suite(BASE_SPEC, suite, workers=workers, progress=False)]}
    paths = []
    for spec in SPECS:
        for r in results[spec]:
            print(f"  {spec:8s} {r.env_id} {r.scenario:6s} seed {r.seed}: IAE = {r.metrics['iae'] * 1e6:.3f} um*s")
        entry = build_entry([spec], suite=suite, results=[results[spec]], references=refs, progress=False)
        overall = entry["scores"]["overall"]
        path = submit(entry, root)
        lo, hi = overall["ci"]
        print(f"{entry['name']}: score {overall['iqm']:.1f} [{lo:.1f}, {hi:.1f}] over {overall['n']} cell(s)")
        print(f"submitted: {path}")
        paths.append(path)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python examples/evaluate_and_submit.py [--short] [--suite NAME] [--root DIR]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a one-cell suite in this process (a smoke run)")
    parser.add_argument("--suite", default="quick", help="suite name without --short (default: quick)")
    parser.add_argument(
        "--root", default=None, help="leaderboard folder, kept (default: a temporary folder, deleted at the end)"
    )
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: 1 with --short, else 2)")
    args = parser.parse_args(argv)
    suite = SHORT_SUITE if args.short else get_suite(args.suite)
    workers = args.workers or (1 if args.short else 2)
    repo_board = (Path(__file__).resolve().parent.parent / "leaderboard").resolve()

    show_one_action()
    print(f"suite {suite.name!r} (hash {suite.hash}): {len(suite.cells())} cell(s)")
    with tempfile.TemporaryDirectory(prefix="dhc-leaderboard-example-") as tmp:
        root = Path(args.root) if args.root is not None else Path(tmp)
        if root.resolve() == repo_board:
            parser.error("--root must not be the repository's leaderboard/ (use dhc-bench evaluate --submit for that)")
        evaluate_and_submit(suite, root, workers)
        entries, errors = load_entries(root)
        print(f"leaderboard at {root}: {len(entries)} valid entries, {len(errors)} invalid")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
