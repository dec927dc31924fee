"""Console script ``dhc-bench`` with subcommands (argument parsing only; the work lives below)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def _cmd_demo(args: argparse.Namespace) -> int:
    from eval.demo import run_demo

    run_demo(out=args.out)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from eval.reproduce import reproduce

    reproduce(out=args.out)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from eval.benchmark import run_benchmark

    run_benchmark(quick=args.quick)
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dhc-bench``."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))
