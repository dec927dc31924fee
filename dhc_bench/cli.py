"""Console script ``dhc-bench`` with subcommands (argument parsing only; the work lives below).

Every user error (a bad argument, an unknown agent, a missing file or folder, an invalid
configuration) is reported as one line on stderr with exit status 2; ``--debug`` shows the
traceback instead. Ctrl-C stops the command with one line and exit status 130, leaving no
partial output file behind. Output files (``evaluate --json``, ``--submit``) are checked before
the suite runs and written atomically (a temporary file, then a rename).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from dhc_bench.agents.schema import one_line

__all__ = [
    "COMMANDS",
    "EXIT_BROKEN_PIPE",
    "EXIT_INTERRUPTED",
    "EXIT_USER_ERROR",
    "UserError",
    "build_parser",
    "main",
]

#: Exit status of a user error (as argparse's) and of an interruption (128 + SIGINT).
EXIT_USER_ERROR: int = 2
EXIT_INTERRUPTED: int = 130
#: Exit status when the reader of stdout closed the pipe early (128 + SIGPIPE, as a shell reports it).
EXIT_BROKEN_PIPE: int = 141
#: Largest ``--workers`` accepted.
MAX_WORKERS: int = 64
#: The leaderboard folder used when ``--root`` is not given.
DEFAULT_ROOT: str = "leaderboard"


class UserError(Exception):
    """A problem with what the user asked for; reported as one line, without a traceback."""


#: Exceptions reported as user errors: our code raises ``ValueError`` (``SchemaError``,
#: ``EntryError`` are ValueErrors) for bad inputs, and the file system raises these ``OSError``s.
_USER_ERRORS: tuple[type[BaseException], ...] = (
    UserError,
    ValueError,
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
)


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (with a pointer to ``--help``)."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on stderr and exit with status 2."""
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def _int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``[lo, hi]``, refused naming the range."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def _entry_name(text: str) -> str:
    """An argparse ``type``: an entry name, non-empty printable text of at most 120 characters."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    if not text.isprintable():
        raise argparse.ArgumentTypeError(f"must be printable text (no control characters or line breaks), got {text!r}")
    if len(text) > 120:
        raise argparse.ArgumentTypeError(f"must be at most 120 characters, got {len(text)}")
    return text


# ----- output files ------------------------------------------------------------------------------
def _check_output_file(path: str, flag: str) -> Path:
    """``path`` can be written: not a folder, its folder exists and is writable (checked before any work)."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{flag} {path}: is a folder; give a file name")
    parent = p.parent
    if not parent.is_dir():
        raise UserError(f"{flag} {path}: no such folder: {parent}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {path}: folder {parent} is not writable")
    return p


def _check_root(root: str, flag: str = "--root", write: bool = False) -> Path:
    """A leaderboard folder that exists (and, for ``write``, whose ``entries/`` can be written)."""
    p = Path(root)
    if not p.is_dir():
        raise UserError(
            f"{flag} {root}: no such leaderboard folder (create it, or give an existing folder with {flag} FOLDER)"
        )
    entries = p / "entries"
    if entries.exists() and not entries.is_dir():
        raise UserError(f"{flag} {root}: {entries} is not a folder")
    target = entries if entries.is_dir() else p
    if write and not os.access(target, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {root}: folder {target} is not writable")
    return p


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` atomically; :func:`dhc_bench.board.entries.write_json_atomic`.

    Parameters
    ----------
    path : str or Path
        The file; an existing one is replaced only once the new content is complete.
    data : Any
        JSON-serializable data (NaN and infinities allowed).

    Returns
    -------
    Path
        The file written.
    """
    from dhc_bench.board.entries import write_json_atomic as write

    return write(path, data)


# ----- subcommands -------------------------------------------------------------------------------
def _cmd_demo(args: argparse.Namespace) -> int:
    from dhc_bench.reports.demo import run_demo

    run_demo(out=args.out)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from dhc_bench.reports.reproduce import reproduce

    reproduce(out=args.out)
    return 0


def _expand_seeds_of(patterns: Sequence[str]) -> list[str]:
    """The folders of ``--seeds-of``: each argument an existing folder (taken literally) or a glob, without repeats."""
    import glob

    out: list[str] = []
    for pat in patterns:
        # a folder that exists is taken literally (its name may hold brackets or stars); else a glob
        hits = [pat] if os.path.exists(pat) or not glob.has_magic(pat) else sorted(glob.glob(pat))
        if not hits:
            raise UserError(f"--seeds-of {pat}: matches no folder")
        out += [h for h in hits if h not in out]
    return out


def _print_entry(entry: dict[str, Any]) -> None:
    sc = entry["scores"]
    print(
        f"{entry['name']} on suite {entry['suite']['name']} (hash {entry['suite']['hash']}): "
        f"score {sc['overall']['iqm']:.1f} [{sc['overall']['ci'][0]:.1f}, {sc['overall']['ci'][1]:.1f}]"
    )
    for task, agg in sc["per_task"].items():
        print(f"  {task:9s} {agg['iqm']:7.1f} [{agg['ci'][0]:.1f}, {agg['ci'][1]:.1f}]  (n={agg['n']})")


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from dhc_bench.agents.registry import agent_card
    from dhc_bench.board.entries import submit
    from dhc_bench.board.submission import build_entry, check_one_spec
    from dhc_bench.eval.suite import get_suite

    if not args.agent and not args.seeds_of:
        raise UserError("the following arguments are required: agent (or --seeds-of DIR DIR ...)")
    # everything that can be checked is checked before the suite runs (minutes), so nothing is lost:
    # the output paths first, then the suite, then the agents
    json_path = _check_output_file(args.json, "--json") if args.json else None
    root: str | None = None
    if args.root is not None or args.submit:
        root = str(_check_root(args.root or DEFAULT_ROOT, write=args.submit))
    get_suite(args.suite)
    # one result (and entry) per agent; several training seeds in one entry only with --seeds-of
    groups: list[list[str]] = [[a] for a in args.agent]
    if args.seeds_of:
        seeds = _expand_seeds_of(args.seeds_of)
        check_one_spec(seeds)
        groups.append(seeds)
    if len(groups) > 1 and (args.name or args.json):
        raise UserError("--name and --json take one entry: give one agent (or one --seeds-of group)")
    cards = {spec: agent_card(spec) for g in groups for spec in g}
    if args.submit and root is not None:  # a name taken by another entry is refused before the run
        from dhc_bench.board.entries import EntryError, name_collision
        from dhc_bench.board.submission import board_spec

        suite_name = get_suite(args.suite).name
        for g in groups:
            probe = {
                "name": args.name or cards[g[0]]["name"],
                "agents": [board_spec(sp, root) for sp in g],
                "suite": {"name": suite_name},
                "provenance": {"model_hashes": [cards[sp]["model_hash"] for sp in g]},
            }
            clash = name_collision(probe, root)
            if clash:
                raise EntryError("name", clash)
    for g in groups:
        results = None
        if args.engine == "dask":
            import importlib.util

            if importlib.util.find_spec("distributed") is None:
                raise UserError("--engine dask needs Dask distributed: pip install -e '.[dask]'")
            from dhc_bench.train.distributed import dask_client, run_suites_dask

            with dask_client(args.workers, args.address) as client:
                results = run_suites_dask(g, args.suite, client)
        entry = build_entry(
            g,
            suite=args.suite,
            results=results,
            name=args.name,
            workers=args.workers,
            progress=not args.quiet,
            root=root if args.submit else None,
        )
        _print_entry(entry)
        if json_path is not None:
            write_json_atomic(json_path, entry)
            print(f"entry written to {json_path}")
        if args.submit and root is not None:
            path = submit(entry, root)
            print(f"submitted: {path}")
    return 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from dhc_bench.board.verify import verify_entry
    from dhc_bench.reports.leaderboard import render

    if args.action == "sensitivity":
        from dhc_bench.board.sensitivity import sensitivity_markdown, sensitivity_report

        root = _check_root(args.root or DEFAULT_ROOT, write=False)
        print(sensitivity_markdown(sensitivity_report(root, args.suite)))
        return 0
    if args.action == "overview":
        from dhc_bench.reports.overview import overview_report

        root = _check_root(args.root or DEFAULT_ROOT, write=False)
        print(overview_report(root), end="")
        return 0
    if args.action == "comparison":
        from dhc_bench.board.comparison import comparison_markdown, comparison_report

        root = _check_root(args.root or DEFAULT_ROOT, write=False)
        print(comparison_markdown(comparison_report(root, args.suite)))
        return 0
    if args.action == "verify":
        if not args.entry:
            raise UserError("verify: give the ENTRY file to verify")
        if not Path(args.entry).is_file():
            raise UserError(f"verify: no such entry file: {args.entry}")
        rep = verify_entry(args.entry, workers=args.workers, rerun=not args.no_rerun)
        for p in rep.problems:
            print(f"  PROBLEM {p}")
        print(f"{'reproduced' if rep.ok else 'NOT reproduced'}: {args.entry} ({rep.checked} values checked)")
        return 0 if rep.ok else 1
    root = _check_root(args.root or DEFAULT_ROOT, write=True)
    readme, errors = render(root, plots=not args.no_plots, repo_url=args.repo_url, attribution=args.attribution)
    for err in errors:
        print(f"rejected: {one_line(err)}")
    print(f"rendered {readme} and {readme.parent / 'index.html'}")
    return 0


# ----- the subcommands ---------------------------------------------------------------------------
def _add_demo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.set_defaults(func=_cmd_demo)


def _add_reproduce_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="results/reproduce", help="output folder (default: results/reproduce)")
    p.set_defaults(func=_cmd_reproduce)


def _add_evaluate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "agent",
        nargs="*",
        help="pid, pid:A, adaptive, adaptive:fixed or saved-agent folders; one result (and entry) per agent",
    )
    p.add_argument(
        "--seeds-of",
        nargs="+",
        default=None,
        metavar="DIR",
        help="saved-agent folders (or a quoted glob) of training seeds of one spec, evaluated as ONE entry",
    )
    p.add_argument(
        "--suite",
        default="standard",
        help="suite: standard (v1), heldout (v1 mismatch), paper (v0), quick (default: standard)",
    )
    p.add_argument(
        "--name", type=_entry_name, default=None, help="entry name, printable and not taken (default: the agent's)"
    )
    p.add_argument("--submit", action="store_true", help="write the entry to the leaderboard (--root)")
    p.add_argument(
        "--root",
        default=None,
        help=f"leaderboard folder, must exist (default: {DEFAULT_ROOT}; without --submit only used if it exists)",
    )
    p.add_argument(
        "--workers",
        type=_int_in(1, MAX_WORKERS),
        default=None,
        help=f"worker processes, 1 to {MAX_WORKERS} (default: 2)",
    )
    p.add_argument("--json", default=None, help="also write the entry to this file (its folder must exist)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--engine", choices=["local", "dask"], default="local", help="local processes or Dask tasks, one per cell"
    )
    p.add_argument("--address", default=None, help="scheduler address of a running Dask cluster (--engine dask)")
    p.set_defaults(func=_cmd_evaluate)


def _add_leaderboard_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "action", nargs="?", choices=["render", "verify", "sensitivity", "comparison", "overview"], default="render"
    )
    p.add_argument("entry", nargs="?", help="entry file (for verify)")
    p.add_argument("--root", default=None, help=f"leaderboard folder, must exist (default: {DEFAULT_ROOT})")
    p.add_argument("--no-plots", action="store_true", help="no trajectory plots (tables and score chart only)")
    p.add_argument("--repo-url", default=None, help="web address of the repository, to link commits and agent files")
    p.add_argument(
        "--suite",
        nargs="+",
        default=None,
        help="suites of sensitivity (default: every current one) or comparison (default: the headline standard-v2)",
    )
    p.add_argument(
        "--attribution",
        choices=["none", "registered", "all", "off"],
        default="none",
        help="friction and sensing attribution: cached rows only (none, default), run the registered agents' "
        "diagnostic suites (registered) or every entry's (all), or no section (off)",
    )
    p.add_argument(
        "--workers", type=_int_in(1, MAX_WORKERS), default=None, help=f"worker processes for verify, 1 to {MAX_WORKERS}"
    )
    p.add_argument(
        "--no-rerun",
        action="store_true",
        help="verify: only the checks that need no episode (fields, hashes, seeds, stored scores), not the re-run",
    )
    p.set_defaults(func=_cmd_leaderboard)


def _below(module: str, adder: str, workers: bool = False) -> Callable[[argparse.ArgumentParser], Any]:
    """The registration ``module.adder(parser)`` of a command whose work lives below the command line.

    The module is imported only when its command is parsed (``dhc-bench --help`` and the other
    commands do not pay for it); ``workers`` passes the range check every ``--workers`` uses.
    """

    def register(p: argparse.ArgumentParser) -> Any:
        import importlib

        add = getattr(importlib.import_module(module), adder)
        return add(p, workers=_int_in(1, MAX_WORKERS)) if workers else add(p)

    return register


#: Every subcommand of ``dhc-bench``, in the order of ``--help``: ``(name, help, registration)``.
#: A registration adds the command's arguments to its subparser and sets ``func`` (``args -> exit
#: status``); the commands whose work lives below the command line are registered by an
#: ``add_*_arguments`` function of their module (:func:`_below`), never by a parser of their own.
COMMANDS: tuple[tuple[str, str, Callable[[argparse.ArgumentParser], Any]], ...] = (
    ("demo", "the main job: reproduction figures, metrics and a plot of every task", _add_demo_arguments),
    ("reproduce", "the paper's Figures 4-6 and the section 5 table, PID vs adaptive", _add_reproduce_arguments),
    (
        "bench",
        "speed and accuracy benchmark (step cost vs Pendulum-v1, kernel, integrators)",
        _below("dhc_bench.bench.report", "add_bench_arguments"),
    ),
    (
        "fuzz",
        "fuzz the environment's inputs (configs, reset states, actions) in worker processes",
        _below("dhc_bench.bench.fuzz", "add_fuzz_arguments"),
    ),
    (
        "train",
        "train a residual (or plain) RL agent with Stable-Baselines3",
        _below("dhc_bench.train.run", "add_train_arguments"),
    ),
    (
        "sweep",
        "train a grid of runs (local processes or Dask), then submit",
        _below("dhc_bench.train.sweep", "add_sweep_arguments"),
    ),
    (
        "tune",
        "tune a training recipe's hyperparameters on validation (Optuna: TPE, pruning)",
        _below("dhc_bench.train.tune", "add_tune_arguments"),
    ),
    (
        "safety",
        "check residual agents seed by seed against their base (held-out suite)",
        _below("dhc_bench.train.safety", "add_safety_arguments", workers=True),
    ),
    (
        "safety-null",
        "measure the paired null (a base against itself) behind safety rule v2",
        _below("dhc_bench.train.noninferiority", "add_null_arguments", workers=True),
    ),
    (
        "export",
        "turn your own SB3 model .zip into an agent folder",
        _below("dhc_bench.train.export", "add_export_arguments"),
    ),
    (
        "compare",
        "a trained agent's IAE against PID-B and the adaptive law on the paper's tasks",
        _below("dhc_bench.train.compare", "add_compare_arguments"),
    ),
    (
        "tuning",
        "tune a model-based controller's gains (tune), or score a reference against the zero (score, zero)",
        _below("dhc_bench.eval.tuning", "add_tuning_arguments", workers=True),
    ),
    (
        "attribution",
        "friction and sensing attribution of agents (their diagnostic suites)",
        _below("dhc_bench.board.attribution", "add_attribution_arguments", workers=True),
    ),
    ("evaluate", "score agents on an evaluation suite (and submit to the leaderboard)", _add_evaluate_arguments),
    (
        "leaderboard",
        "render the leaderboard, verify an entry, rank it under scale variants, "
        "compare learned and model-based entries, or print the overview table",
        _add_leaderboard_arguments,
    ),
)


# ----- parser ------------------------------------------------------------------------------------
def _version() -> str:
    from dhc_bench import __version__

    return __version__


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``dhc-bench``: one subparser per row of :data:`COMMANDS`.

    Parameters
    ----------
    command : str, optional
        Register only this command's arguments (the others are listed with their help, so that
        parsing one command imports only its module; ``""`` registers none, for ``--help`` and
        ``--version``); ``None`` (default) registers them all.

    Returns
    -------
    argparse.ArgumentParser
        The parser.
    """
    common = _Parser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an error"
    )
    parser = _Parser(
        prog="dhc-bench",
        description="Friction-compensation benchmark on a digital hydraulic cylinder.",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"dhc-bench {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text, register in COMMANDS:
        p = sub.add_parser(name, parents=[common], help=help_text)
        if command is None or command == name:
            register(p)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The command named in ``argv`` (its first argument that is not an option), if it is one."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in {name for name, _, _ in COMMANDS} else None


# ----- Ctrl-C ------------------------------------------------------------------------------------
def _install_sigint_handler() -> Any:
    """On SIGINT: worker processes forked from this one ignore it; this one terminates them and raises.

    Without it, a Ctrl-C during an evaluation prints one ``KeyboardInterrupt`` traceback per
    worker process (the terminal signals the whole process group) and the main process waits for
    the pool's remaining work. The workers must not stop by themselves: the pool would then report
    a broken pool before the main process sees the interruption.
    """
    import signal
    import threading

    main_pid = os.getpid()

    def on_sigint(signum: int, frame: Any) -> None:
        if os.getpid() != main_pid:  # a forked worker: ignore it, the main process stops the workers
            return
        import multiprocessing

        # the process pool's manager thread may trip over the futures cancelled by this interruption
        # (concurrent.futures on Python 3.11: InvalidStateError); the interruption is reported once, below
        threading.excepthook = lambda _args: None
        for child in multiprocessing.active_children():
            child.terminate()
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():  # only the main thread may set handlers
        return None
    return signal.signal(signal.SIGINT, on_sigint)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dhc-bench``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, 1 (``leaderboard verify`` did not reproduce), 2 (a user error) or
        130 (interrupted).
    """
    import signal

    previous = _install_sigint_handler()
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser(_command_of(sys.argv[1:] if argv is None else argv) or "").parse_args(argv)
    except KeyboardInterrupt:
        print("dhc-bench: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        return int(args.func(args))
    except BrokenPipeError:
        # the reader of our output went away (``dhc-bench sweep --dry-run | head``): stop quietly, and
        # point stdout at /dev/null so that the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        if getattr(args, "debug", False):
            raise
        print(f"dhc-bench {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _USER_ERRORS as exc:
        if getattr(args, "debug", False):
            raise
        print(f"dhc-bench {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
