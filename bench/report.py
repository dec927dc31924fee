"""The benchmark report: the sections in order, run and printed."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any

from dhc_bench.bench.board import bench_board
from dhc_bench.bench.context import BenchContext, Section, platform_info
from dhc_bench.bench.env_step import bench_env_step
from dhc_bench.bench.integrators import bench_integrators
from dhc_bench.bench.kernel import bench_kernel
from dhc_bench.bench.ppo import bench_ppo
from dhc_bench.bench.predict import bench_predict
from dhc_bench.bench.train import bench_train
from dhc_bench.bench.vector_env import bench_vector_env

__all__ = ["SECTIONS", "add_bench_arguments", "print_report", "run_benchmark", "sections_named"]


#: The report, in order. Append a function ``(BenchContext) -> Section`` to add a section.
SECTIONS: list[Callable[[BenchContext], Section]] = [
    bench_env_step,
    bench_kernel,
    bench_integrators,
    bench_vector_env,
    bench_predict,
    bench_ppo,
    bench_train,
    bench_board,
]


def sections_named(names: Sequence[str] | None) -> list[Callable[[BenchContext], Section]]:
    """The sections of :data:`SECTIONS` with these keys (``"ppo"``, ``"train"``...), in report order.

    Parameters
    ----------
    names : sequence of str or None
        Section keys (a function ``bench_<key>``); ``None`` or empty: all of them.

    Returns
    -------
    list of callables

    Raises
    ------
    ValueError
        An unknown key; the message lists the known ones.
    """
    known = {fn.__name__.removeprefix("bench_"): fn for fn in SECTIONS}
    if not names:
        return list(SECTIONS)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown benchmark section(s) {unknown}: choose from {list(known)}")
    return [fn for key, fn in known.items() if key in names]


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
    out: dict[str, Any] = {"quick": quick, "platform": platform_info(), "sections": {}}
    for fn in SECTIONS if sections is None else sections:
        sec = fn(ctx)
        out["sections"][sec.key] = asdict(sec)
    out["wall_time"] = time.perf_counter() - t0
    if show:
        print_report(out)
    return out


def add_bench_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench bench`` to ``parser`` (and set ``func``).

    ``dhc-bench bench [--quick] [--section KEY ...] [--json PATH] [--quiet]`` prints the report of
    :func:`run_benchmark` (progress messages on stderr unless ``--quiet``) and, with ``--json``,
    writes it as JSON.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("bench")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    keys = " ".join(fn.__name__.removeprefix("bench_") for fn in SECTIONS)
    parser.add_argument("--quick", action="store_true", help="short runs, fewer repeats")
    parser.add_argument("--section", nargs="+", metavar="KEY", help=f"run only these sections: {keys} (default: all)")
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    parser.set_defaults(func=_cmd_bench)
    return parser


def _cmd_bench(args: argparse.Namespace) -> int:
    sections = sections_named(args.section)  # an unknown key: a ValueError naming the known ones
    result = run_benchmark(quick=args.quick, sections=sections, verbose=not args.quiet)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2, default=float)
    return 0
