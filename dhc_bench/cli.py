"""Console script ``dhc-bench`` with subcommands (argument parsing only)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def _cmd_demo(args: argparse.Namespace) -> int:
    from eval.demo import run_demo

    run_demo(out=args.out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dhc-bench``."""
    parser = argparse.ArgumentParser(prog="dhc-bench", description="Friction-compensation benchmark on a digital hydraulic cylinder.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="run the registered tasks and write plots")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dhc-bench``."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))
