"""Hostile sweep files and flags for ``dhc-bench sweep``: each case is one line of error (or a success), no traceback.

The set is a table, as the env fuzz set is: every case writes a sweep file (and maybe a
hyperparameter file) from a small valid sweep, runs ``dhc-bench sweep FILE --dry-run`` in-process
and checks the outcome: exit 0, or exit 2 with one line on stderr matching the case's pattern.
The grid cases are refused from the counts in the file, before any run is planned. The tests
after the table cover the folder lock (two sweeps never train the same run), the repair of a torn
``sweep.jsonl``, and the CLI leftovers of ``safety --workers`` and an unreachable ``--address``.
"""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from dhc_bench.train.config import MAX_YAML_BYTES, MAX_YAML_DEPTH

REPO = Path(__file__).resolve().parents[1]
TINY: dict = {
    "name": "tiny",
    "defaults": {
        "task": "DHC-Tracking-v1",
        "drift": "randomized",
        "timesteps": 128,
        "set": {
            "env_kwargs.delay": [1, 2],
            "progress_bar": False,
            "checkpoint_freq": 0,
            "n_envs": 2,
            "model.n_steps": 64,
            "model.batch_size": 64,
            "model.n_epochs": 1,
            "eval": {"scenarios": ["wear"], "seeds": [0], "freq": 0, "env_id": "DHC-Tracking-v1"},
        },
    },
    "specs": [{"name": "tiny-ppo", "algo": "ppo", "base": "pid", "seeds": 2}],
}


def tiny(change: Callable[[dict], object] | None = None) -> dict:
    data = copy.deepcopy(TINY)
    if change is not None:
        change(data)
    return data


def dump(data: object) -> str:
    return yaml.safe_dump(data, sort_keys=False)


@dataclass(frozen=True)
class SweepCase:
    """``text(tmp)``: the sweep file's content (or ``None``: ``build`` wrote it); ``args``: more flags."""

    name: str
    text: Callable[[Path], str | bytes | None]
    expect: str | None
    args: Callable[[Path], list[str]] = lambda t: []
    own_out: bool = False  # the file's ``out`` is used (no ``--out`` added)


def _set(key: str, value: object) -> Callable[[Path], str]:
    return lambda t: dump(tiny(lambda d: d["defaults"]["set"].__setitem__(key, value)))


def _spec(**kv: object) -> Callable[[Path], str]:
    return lambda t: dump(tiny(lambda d: d["specs"][0].update(kv)))


def _sparse(t: Path, size: int) -> None:
    with open(t / "sweep.yml", "wb") as f:
        f.truncate(size)


def _hyperparams(text: str) -> Callable[[Path], str]:
    def build(t: Path) -> str:
        (t / "hp.yml").write_text(text)
        return dump(tiny(lambda d: d["specs"][0].__setitem__("hyperparams", str(t / "hp.yml"))))

    return build


def _sparse_hyperparams(t: Path) -> str:
    with open(t / "hp.yml", "wb") as f:
        f.truncate(8 << 30)
    return dump(tiny(lambda d: d["specs"][0].__setitem__("hyperparams", str(t / "hp.yml"))))


NO_DEFAULTS = {
    "specs": [
        {
            "name": "solo",
            "algo": "ppo",
            "base": "pid",
            "task": "DHC-Tracking-v1",
            "drift": "randomized",
            "seeds": [0],
            "timesteps": 128,
        }
    ]
}
LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n" for i in range(8)
)
GRID_10K = {
    "set.model.learning_rate": [1e-4 + 1e-8 * i for i in range(100)],
    "set.model.gamma": [0.9 + 1e-4 * i for i in range(100)],
}

CASES: list[SweepCase] = [
    # ----- valid files
    SweepCase("the tiny sweep", lambda t: dump(tiny()), None),
    SweepCase("no defaults block", lambda t: dump(NO_DEFAULTS), None),
    SweepCase("a grid", _spec(grid={"set.model.learning_rate": [1e-4, 3e-4], "base": ["pid", "adaptive"]}), None),
    SweepCase("the shipped sweep file", lambda t: (REPO / "train" / "sweeps" / "agents_v1.yml").read_text(), None),
    # ----- size of the plan, refused before it is expanded
    SweepCase("grid of 10,000 points", _spec(seeds=1, grid=GRID_10K), r"10000 runs .* more than the cap of 1000"),
    SweepCase(
        "1,000 seeds x 11 specs",
        lambda t: dump(
            tiny(
                lambda d: d.__setitem__(
                    "specs", [{"name": f"s{i}", "algo": "ppo", "seeds": 1000, "timesteps": 128 + i} for i in range(11)]
                )
            )
        ),
        r"11000 runs .* --max-runs",
    ),
    SweepCase(
        "--max-runs 0",
        lambda t: dump(tiny()),
        r"--max-runs must be an integer in \[1, 100000\]",
        lambda t: ["--max-runs", "0"],
    ),
    SweepCase("--max-runs 10^9", lambda t: dump(tiny()), r"--max-runs must be", lambda t: ["--max-runs", "1000000000"]),
    SweepCase(
        "--max-runs 1 under 2 runs", lambda t: dump(tiny()), r"2 runs .* cap of 1", lambda t: ["--max-runs", "1"]
    ),
    # ----- --set validated by the config's schema
    SweepCase(
        "NaN learning rate", _set("model.learning_rate", float("nan")), r"model\.learning_rate' must be a finite number"
    ),
    SweepCase(
        "learning rate as text", _set("model.learning_rate", "fast"), r"model\.learning_rate' must be a finite number"
    ),
    SweepCase("negative learning rate", _set("model.learning_rate", -1e-3), r"model\.learning_rate"),
    SweepCase("unknown model key", _set("model.n_stepz", 5), r"model\.n_stepz' is not allowed here"),
    SweepCase("an off-policy key on PPO", _set("model.gradient_steps", 2), r"model\.gradient_steps' is not allowed"),
    SweepCase(
        "unknown nested key",
        _set("model.policy_kwargs.features_extractor_class", "x"),
        r"features_extractor_class' is not allowed",
    ),
    SweepCase("n_steps a float", _set("model.n_steps", 64.5), r"model\.n_steps' must be an integer"),
    SweepCase("gamma above 1", _set("model.gamma", 1.5), r"model\.gamma' must be a finite number in \[0\.0, 1\.0\]"),
    SweepCase("timesteps of 1e30", _spec(timesteps=10**30), r"timesteps' must be an integer in \[1, 1000000000\]"),
    SweepCase(
        "n_timesteps of 1e30 in set",
        lambda t: dump(
            tiny(lambda d: (d["defaults"].pop("timesteps"), d["defaults"]["set"].update(n_timesteps=10**30)))
        ),
        r"n_timesteps' must be an integer in \[1, 1000000000\]",
    ),
    SweepCase("timesteps infinite", _spec(timesteps=float("inf")), r"timesteps' must be an integer"),
    SweepCase("residual scale 2", _set("residual.scale", 2.0), r"residual\.scale"),
    SweepCase("unknown top-level set key", _set("nonsense", 1), r"nonsense' is not allowed here"),
    SweepCase("a bad delay", _set("env_kwargs.delay", [3, 1]), r"env_kwargs"),
    SweepCase("an empty key part", _set("model..gamma", 0.9), r"bad key"),
    # ----- structure
    SweepCase(
        "duplicate key in defaults",
        lambda t: dump(tiny()).replace("  task:", "  drift: none\n  task:", 1),
        r"key 'drift' is given twice",
    ),
    SweepCase("duplicate key in a spec", lambda t: dump(tiny()) + "  algo: sac\n", r"key 'algo' is given twice"),
    SweepCase("no specs", lambda t: dump(tiny(lambda d: d.__setitem__("specs", []))), r"specs"),
    SweepCase("a spec that is a list", lambda t: dump(tiny(lambda d: d["specs"].__setitem__(0, [1]))), r"specs\[0\]"),
    SweepCase("unknown spec key", _spec(sedes=3), r"sedes' is not allowed here"),
    SweepCase("unknown grid key", _spec(grid={"colour": ["red"]}), r"colour"),
    SweepCase("seeds -1", _spec(seeds=-1), r"seeds"),
    SweepCase("seeds 1001", _spec(seeds=1001), r"seeds"),
    SweepCase("repeated seeds", _spec(seeds=[1, 1]), r"seeds"),
    SweepCase(
        "two specs of one name", lambda t: dump(tiny(lambda d: d["specs"].append(dict(d["specs"][0])))), r"used twice"
    ),
    SweepCase("a YAML list", lambda t: "- 1\n- 2\n", r"the document must be an object"),
    SweepCase("an empty file", lambda t: "", r"the document must be an object"),
    SweepCase("a python tag", lambda t: "specs: !!python/object/apply:os.system ['true']\n", r"not valid YAML"),
    SweepCase("not UTF-8", lambda t: b"\xff\xfe\x00specs", r"not valid YAML \(not UTF-8"),
    SweepCase("not YAML", lambda t: "specs: [\n", r"not valid YAML"),
    # ----- size and depth caps before parsing
    SweepCase(
        "sparse 8 GB sweep file", lambda t: _sparse(t, 8 << 30), rf"larger than the limit of {MAX_YAML_BYTES} bytes"
    ),
    SweepCase(
        "flow nesting 100,000 deep",
        lambda t: "specs: " + "[" * 100_000 + "]" * 100_000,
        rf"nested deeper than {MAX_YAML_DEPTH}",
    ),
    SweepCase(
        "block nesting 200 deep",
        lambda t: "".join("  " * i + f"k{i}:\n" for i in range(200)) + "  " * 200 + "v\n",
        rf"nested deeper than {MAX_YAML_DEPTH}",
    ),
    SweepCase("billion laughs", lambda t: LAUGHS + "specs: *i\n", r"more than 100000 values"),
    SweepCase(
        "sparse 8 GB hyperparameter file", _sparse_hyperparams, r"hp\.yml: file of \d+ bytes is larger than the limit"
    ),
    SweepCase(
        "hyperparameter file with a duplicate key",
        _hyperparams("default:\n  n_envs: 2\n  n_envs: 3\n"),
        r"key 'n_envs' is given twice",
    ),
    SweepCase("hyperparameter file nested deep", _hyperparams("default: " + "[" * 5000 + "]" * 5000), r"nested deeper"),
    # ----- --out
    SweepCase(
        "--out under /proc",
        lambda t: dump(tiny()),
        r"--out /proc/dhc-runs: under /proc",
        lambda t: ["--out", "/proc/dhc-runs"],
    ),
    SweepCase("--out under /dev", lambda t: dump(tiny()), r"under /dev", lambda t: ["--out", "/dev/null/runs"]),
    SweepCase(
        "--out an existing file",
        lambda t: dump(tiny()),
        r"exists and is not a folder",
        lambda t: ["--out", str(t / "sweep.yml")],
    ),
    SweepCase(
        "--out below a file",
        lambda t: dump(tiny()),
        r"is not a folder",
        lambda t: ["--out", str(t / "sweep.yml" / "runs")],
    ),
    SweepCase(
        "out: in the file under /sys",
        lambda t: dump(tiny(lambda d: d.__setitem__("out", "/sys/runs"))),
        r"under /sys",
        own_out=True,
    ),
]


def write_case(case: SweepCase, t: Path) -> Path:
    """The case's sweep file in ``t`` (``t/sweep.yml``)."""
    text = case.text(t)
    if text is not None:
        p = t / "sweep.yml"
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return t / "sweep.yml"


def case_argv(case: SweepCase, t: Path) -> list[str]:
    """``sweep FILE --dry-run ...`` of a case (``--out`` in ``t`` unless the case gives its own)."""
    path = write_case(case, t)
    extra = case.args(t)
    out = [] if "--out" in extra or case.own_out else ["--out", str(t / "runs")]
    return ["sweep", str(path), "--dry-run", *out, *extra]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_sweep_is_one_line_or_a_success(case, tmp_path, capsys):
    from dhc_bench.cli import main

    code = main(case_argv(case, tmp_path))
    captured = capsys.readouterr()
    if case.expect is None:
        assert code == 0, captured.err
        assert re.search(r"^\d+ runs in \d+ specs$", captured.out.strip().splitlines()[-1])
    else:
        lines = captured.err.strip().splitlines()
        assert code == 2 and len(lines) == 1, captured.err
        assert "Traceback" not in captured.err
        assert re.search(case.expect, lines[0]), lines[0]


def test_a_plan_over_the_cap_passes_with_max_runs(tmp_path, capsys):
    from dhc_bench.cli import main

    (tmp_path / "s.yml").write_text(dump(tiny(lambda d: d["specs"][0].__setitem__("seeds", 3))))
    assert main(["sweep", str(tmp_path / "s.yml"), "--dry-run", "--out", str(tmp_path), "--max-runs", "2"]) == 2
    capsys.readouterr()
    assert main(["sweep", str(tmp_path / "s.yml"), "--dry-run", "--out", str(tmp_path), "--max-runs", "3"]) == 0
    assert capsys.readouterr().out.strip().endswith("3 runs in 1 specs")


def test_the_shipped_configurations_keep_their_hashes():
    """The stricter schema validates the shipped hyperparameters without changing a run hash (main's values)."""
    from dhc_bench.train.config import build_config, run_hash

    expected = {
        ("ppo", "DHC-Tracking-v0"): "2fa9ff6e",
        ("ppo", "DHC-Tracking-v1"): "b2e1a224",
        ("sac", "DHC-Tracking-v1"): "63727d92",
        ("td3", "DHC-Tracking-v1"): "009e1749",
    }
    for (algo, task), h in expected.items():
        assert run_hash(build_config(algo, task, "pid", "random", 0))[:8] == h


# ----- the folder lock and the log ---------------------------------------------------------------
def test_a_second_sweep_into_a_locked_folder_is_refused(tmp_path):
    from dhc_bench.train.sweep import run_sweep, sweep_lock

    (tmp_path / "s.yml").write_text(dump(tiny()))
    out = tmp_path / "runs"
    with sweep_lock(out), pytest.raises(ValueError, match=r"another sweep is running in .* \(process \d+\)"):
        run_sweep(tmp_path / "s.yml", out=out, progress=False)
    assert not (out / "ppo").exists() and not (out / "sweep.jsonl").exists()  # refused before anything ran
    with sweep_lock(out):  # released by the refused sweep and by the block above
        pass


def test_two_concurrent_sweeps_train_each_run_once(tmp_path):
    """The issue's reproducer: two ``dhc-bench sweep --resume`` into one folder at once."""
    (tmp_path / "s.yml").write_text(dump(tiny(lambda d: d["specs"][0].__setitem__("seeds", 1))))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "dhc_bench", "sweep", str(tmp_path / "s.yml"), "--out", str(tmp_path / "runs")]
    procs = [
        subprocess.Popen(
            [*cmd, "--resume", "--workers", "1"],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        for _ in range(2)
    ]
    try:
        outs = [p.communicate(timeout=1200) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, 9)
    codes = [p.returncode for p in procs]
    assert 0 in codes, outs
    for code, (_, err) in zip(codes, outs, strict=True):
        assert code == 0 or (code == 2 and "another sweep is running" in err and len(err.strip().splitlines()) == 1)
    events = [json.loads(line) for line in (tmp_path / "runs" / "sweep.jsonl").read_text().splitlines()]
    assert sum(e["state"] == "finished" for e in events) == 1, events


def test_a_torn_last_line_is_repaired_before_appending(tmp_path):
    from dhc_bench.train.engines import SweepLog, repair_torn_line
    from dhc_bench.train.sweep_plan import RunPlan

    log = tmp_path / "sweep.jsonl"
    whole = json.dumps({"state": "submitted"})
    log.write_text(whole + "\n" + whole[:10])  # killed mid-line
    plan = RunPlan("s", 0, {}, "0" * 64, tmp_path / "r")
    SweepLog(log, "tiny", "local")(plan, "finished")
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert [r["state"] for r in rows] == ["submitted", "finished"]
    log.write_text(whole)  # a whole line that lost only its newline is kept
    assert repair_torn_line(log) == "newline added" and log.read_text() == whole + "\n"
    assert repair_torn_line(log) is None


# ----- CLI leftovers -----------------------------------------------------------------------------
@pytest.mark.parametrize("workers", ["0", "-1", "65", "two"])
def test_safety_workers_are_range_checked_as_evaluate_does(workers, capsys):
    from dhc_bench.cli import main

    try:
        code = main(["safety", str(REPO / "agents" / "zoo" / "ppo-residual-pid-v1_s0"), "--workers", workers])
    except SystemExit as exc:  # argparse's one-line error, as for evaluate --workers 0
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--workers" in err[0] and "[1, 64]" in err[0], err


def test_an_unreachable_dask_address_is_one_line_after_the_timeout(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    from dhc_bench.cli import main
    from dhc_bench.train.distributed import CONNECT_TIMEOUT

    (tmp_path / "s.yml").write_text(dump(tiny()))
    argv = ["sweep", str(tmp_path / "s.yml"), "--out", str(tmp_path / "runs"), "--engine", "dask"]
    code = main([*argv, "--address", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"no Dask scheduler answered within {CONNECT_TIMEOUT:g} s" in err[0]
