"""Every ``dhc-bench`` command is one row of :data:`dhc_bench.cli.COMMANDS`, registered the same way.

In process (no subprocess): each command's ``--help`` exits 0 and prints its usage, and a bad
argument is one line on stderr with exit status 2, before any work starts.
"""

from __future__ import annotations

import pytest

from dhc_bench import cli

HELP = [
    ["compare"],
    ["tuning"],
    ["tuning", "tune"],
    ["tuning", "score"],
    ["tuning", "zero"],
    ["attribution"],
    ["bench"],
    ["fuzz"],
]


def _exit(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exc:  # argparse's own exits (--help, a bad argument)
        return int(exc.code or 0)


@pytest.mark.parametrize("cmd", HELP, ids=" ".join)
def test_help_exits_0(cmd, capsys):
    assert _exit([*cmd, "--help"]) == 0
    assert capsys.readouterr().out.startswith(f"usage: dhc-bench {' '.join(cmd)} ")


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["compare"], ["dhc-bench compare: error:", "required: folder"]),
        (["compare", "run", "--seeds", "one"], ["--seeds", "invalid int value: 'one'"]),
        (["tuning"], ["dhc-bench tuning: error:", "required: ACTION"]),
        (["tuning", "tune", "nope", "--out", "x.json"], ["invalid choice: 'nope'", "pid+ff"]),
        (["tuning", "tune", "pid+ff"], ["required: --out"]),
        (["tuning", "tune", "pid+ff", "--out", "x.json", "--workers", "0"], ["--workers", "[1, 64]", "got 0"]),
        (["tuning", "score", "nope"], ["invalid choice: 'nope'"]),
        (["tuning", "zero", "--bogus"], ["unrecognized arguments: --bogus"]),
        (["attribution", "--workers", "0"], ["dhc-bench attribution: error:", "--workers", "[1, 64]"]),
        (["bench", "--section", "trian"], ["dhc-bench bench: error:", "unknown benchmark section(s) ['trian']"]),
        (["fuzz", "--cases", "0"], ["dhc-bench fuzz: error:", "--cases"]),
    ],
)
def test_a_bad_argument_is_one_line(argv, words, capsys):
    assert _exit(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for w in words:
        assert w in err[0], (w, err[0])


def test_every_command_is_a_row_and_parsing_one_registers_only_it():
    names = [name for name, _, _ in cli.COMMANDS]
    assert len(names) == len(set(names)) and {"compare", "tuning", "attribution", "bench", "fuzz"} <= set(names)
    full = cli.build_parser()
    assert full.parse_args(["tuning", "zero"]).func.__name__ == "_cmd_tuning"
    only = cli.build_parser("compare")
    assert only.parse_args(["compare", "run"]).func.__name__ == "_cmd_compare"
    assert not hasattr(only.parse_args(["tuning"]), "func")  # listed, not registered
