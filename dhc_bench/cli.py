"""Console script ``dhc-bench`` with subcommands (argument parsing only; the work lives below)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def _cmd_demo(args: argparse.Namespace) -> int:
    from dhc_bench.reports.demo import run_demo

    run_demo(out=args.out)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from dhc_bench.reports.reproduce import reproduce

    reproduce(out=args.out)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from dhc_bench.bench import run_benchmark

    run_benchmark(quick=args.quick)
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import json

    from dhc_bench.eval.entries import submit
    from dhc_bench.eval.submission import build_entry

    entry = build_entry(
        args.agent, suite=args.suite, name=args.name, workers=args.workers, progress=not args.quiet, root=args.root
    )
    sc = entry["scores"]
    print(
        f"{entry['name']} on suite {entry['suite']['name']} (hash {entry['suite']['hash']}): "
        f"score {sc['overall']['iqm']:.1f} [{sc['overall']['ci'][0]:.1f}, {sc['overall']['ci'][1]:.1f}]"
    )
    for task, agg in sc["per_task"].items():
        print(f"  {task:9s} {agg['iqm']:7.1f} [{agg['ci'][0]:.1f}, {agg['ci'][1]:.1f}]  (n={agg['n']})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(entry, fh, indent=1)
    if args.submit:
        path = submit(entry, args.root)
        print(f"submitted: {path}")
    return 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from dhc_bench.eval.verify import verify_entry
    from dhc_bench.reports.leaderboard import render

    if args.action == "verify":
        if not args.entry:
            raise SystemExit("dhc-bench leaderboard verify: give the ENTRY file to verify")
        rep = verify_entry(args.entry, workers=args.workers)
        for p in rep.problems:
            print(f"  MISMATCH {p}")
        print(f"{'reproduced' if rep.ok else 'NOT reproduced'}: {args.entry} ({rep.checked} metrics checked)")
        return 0 if rep.ok else 1
    readme, errors = render(args.root, plots=not args.no_plots)
    for err in errors:
        print(f"rejected: {err}")
    print(f"rendered {readme} and {readme.parent / 'index.html'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dhc-bench``."""
    parser = argparse.ArgumentParser(
        prog="dhc-bench", description="Friction-compensation benchmark on a digital hydraulic cylinder."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="the main job: reproduction figures, metrics and a plot of every task")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("reproduce", help="the paper's Figures 4-6 and the section 5 table, PID vs adaptive")
    p.add_argument("--out", default="results/reproduce", help="output folder (default: results/reproduce)")
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser("bench", help="speed and accuracy benchmark (step cost vs Pendulum-v1, kernel, integrators)")
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    p.set_defaults(func=_cmd_bench)

    from dhc_bench.train.run import add_train_arguments

    p = sub.add_parser("train", help="train a residual (or plain) RL agent with Stable-Baselines3")
    add_train_arguments(p)

    p = sub.add_parser("evaluate", help="score agents on an evaluation suite (and submit to the leaderboard)")
    p.add_argument(
        "agent", nargs="+", help="pid, pid:A, adaptive, adaptive:fixed or saved-agent folders (one per training seed)"
    )
    p.add_argument("--suite", default="standard", help="suite name: standard, heldout, quick (default: standard)")
    p.add_argument("--name", default=None, help="entry name (default: the agent's)")
    p.add_argument("--submit", action="store_true", help="write the entry to the leaderboard")
    p.add_argument("--root", default="leaderboard", help="leaderboard folder (default: leaderboard)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: 2)")
    p.add_argument("--json", default=None, help="also write the entry to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("leaderboard", help="render the leaderboard, or verify an entry")
    p.add_argument("action", nargs="?", choices=["render", "verify"], default="render")
    p.add_argument("entry", nargs="?", help="entry file (for verify)")
    p.add_argument("--root", default="leaderboard", help="leaderboard folder (default: leaderboard)")
    p.add_argument("--no-plots", action="store_true", help="Markdown table only, no trajectory plots")
    p.add_argument("--workers", type=int, default=None, help="worker processes for verify")
    p.set_defaults(func=_cmd_leaderboard)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dhc-bench``."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))
