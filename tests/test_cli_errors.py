"""``dhc-bench`` user errors: one line on stderr, exit status 2, no traceback; Ctrl-C: one line, 130."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ZOO_AGENT = REPO / "agents" / "zoo" / "ppo_pid_s0"


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    env.pop("PYTHONPATH", None)
    return env


def run_cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dhc_bench", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(),
    )


def assert_user_error(res: subprocess.CompletedProcess, *words: str) -> str:
    """Exit status 2, one line on stderr naming the problem, no traceback; returns the line."""
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["evaluate", "nosuch"], ["unknown agent 'nosuch'", "pid:B"]),
        (["evaluate", "no/such/folder"], ["no such folder: no/such/folder"]),
        (["evaluate", "pid", "--suite", "bogus"], ["unknown suite 'bogus'", "standard"]),
        (["evaluate", "pid", "--workers", "0"], ["--workers", "[1, 64]", "got 0"]),
        (["evaluate", "pid", "--workers", "-3"], ["--workers", "[1, 64]", "got -3"]),
        (["evaluate", "pid", "--workers", "two"], ["--workers", "[1, 64]", "'two'"]),
        (["leaderboard", "verify", "x.json", "--workers", "0"], ["--workers", "[1, 64]"]),
        (["evaluate"], ["the following arguments are required: agent"]),
        (["frobnicate"], ["invalid choice: 'frobnicate'"]),
        (["train", "--set", "bogus=1"], ["field 'bogus' is not allowed", "allowed:"]),
        (["train", "--set", "residual.decision_period"], ["KEY=VALUE"]),
        (["train", "--set", "residual.decision_period=0"], ["residual.decision_period", "[1, 1000]"]),
        (["train", "--set", "model.seed=3"], ["model.seed", "is set by the run"]),
        (["train", "--task", "bogus"], ["field 'task'", "DHC-Step-v0"]),
        (["train", "--drift", "hot"], ["field 'drift'", "warmup"]),
        (["train", "--seed", "-1"], ["field 'seed'", "[0, 4294967295]", "got -1"]),
        (["train", "--timesteps", "0"], ["field 'n_timesteps'", "got 0"]),
        (["train", "--algo", "dqn"], ["invalid choice: 'dqn'"]),
        (["train", "--hyperparams", "no/such.yml"], ["no such hyperparameter file: no/such.yml"]),
        (["leaderboard", "--root", "missing"], ["--root missing", "no such leaderboard folder"]),
        (["leaderboard"], ["--root leaderboard", "no such leaderboard folder"]),
        (["leaderboard", "verify"], ["give the ENTRY file"]),
        (["leaderboard", "verify", "missing.json"], ["no such entry file: missing.json"]),
        (["evaluate", "pid", "--root", "missing"], ["--root missing", "no such leaderboard folder"]),
    ],
)
def test_user_errors_are_one_line(tmp_path: Path, args: list[str], words: list[str]) -> None:
    assert_user_error(run_cli(*args, cwd=tmp_path), *words)


def test_output_paths_are_checked_before_anything_runs(tmp_path: Path) -> None:
    # used to run the whole suite and then lose it on the bad path: the path is checked first of all
    # (before the suite name, the agents, the suite)
    res = run_cli("evaluate", "pid", "--suite", "bogus", "--json", "no/such/dir/entry.json", cwd=tmp_path)
    assert_user_error(res, "--json no/such/dir/entry.json", "no such folder: no/such/dir")
    res = run_cli("evaluate", "pid", "--suite", "bogus", "--json", str(tmp_path), cwd=tmp_path)
    assert_user_error(res, "is a folder")
    res = run_cli("evaluate", "pid", "--suite", "bogus", "--submit", "--json", "e.json", "--root", "nope", cwd=tmp_path)
    assert_user_error(res, "--root nope", "no such leaderboard folder")
    res = run_cli("evaluate", "pid", "--suite", "bogus", "--submit", "--json", "e.json", cwd=tmp_path)
    assert_user_error(res, "--root leaderboard", "no such leaderboard folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_invalid_agent_folder_is_one_line(tmp_path: Path) -> None:
    folder = tmp_path / "agent"
    shutil.copytree(ZOO_AGENT, folder)
    meta = json.loads((folder / "agent.json").read_text())
    meta["architecture"]["layer_sizes"] = [8, 60000, 60000, 1]
    (folder / "agent.json").write_text(json.dumps(meta))
    res = run_cli("evaluate", "pid", str(folder), "--suite", "quick", "--quiet", cwd=tmp_path)
    assert_user_error(res, "architecture.layer_sizes[1]", "[1, 1024]", "60000")


def test_rerun_of_a_finished_run_is_one_line(tmp_path: Path) -> None:
    from dhc_bench.train.run import build_config, run_dir_for

    run = run_dir_for(build_config("ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=10), tmp_path / "runs")
    run.mkdir(parents=True)
    (run / "run_info.json").write_text("{}")
    res = run_cli("train", "--out", "runs", "--timesteps", "10", cwd=tmp_path)
    assert_user_error(res, "exists and is not empty", "--overwrite")
    assert sorted(p.name for p in run.iterdir()) == ["run_info.json"]


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback(tmp_path: Path, where: str) -> None:
    args = ["--debug", "evaluate", "nosuch"] if where == "before" else ["evaluate", "nosuch", "--debug"]
    res = run_cli(*args, cwd=tmp_path)
    assert res.returncode == 1
    assert "Traceback" in res.stderr and "unknown agent 'nosuch'" in res.stderr


def test_version(tmp_path: Path) -> None:
    res = run_cli("--version", cwd=tmp_path)
    assert res.returncode == 0
    assert res.stdout.strip() == f"dhc-bench {version('dhc-bench')}"


def test_evaluate_writes_json_atomically(tmp_path: Path) -> None:
    out = tmp_path / "entry.json"
    out.write_text("old")
    res = run_cli("evaluate", "pid", "--suite", "quick", "--workers", "1", "--quiet", "--json", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(out.read_text())["agents"] == ["pid"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry.json"]  # no temporary file left


def test_shadowing_names_in_the_working_directory_do_not_break_the_cli(tmp_path: Path) -> None:
    (tmp_path / "eval.py").write_text("raise SystemExit('the working directory eval.py was imported')\n")
    for name in ("agents", "train"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(
            f"raise SystemExit('the working directory {name}/ was imported')\n"
        )
    res = run_cli("--help", cwd=tmp_path)
    assert res.returncode == 0 and "evaluate" in res.stdout, res.stderr
    res = run_cli("evaluate", "pid", "--suite", "quick", "--workers", "1", "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "PID-B on suite quick" in res.stdout


# ----- Ctrl-C ----------------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _interrupt_when(args: list[str], cwd: Path, ready, timeout: float = 120) -> tuple[subprocess.Popen, str, list[int]]:
    """Start the CLI in its own process group, wait for ``ready()``, send SIGINT to the group (as Ctrl-C does)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "dhc_bench", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        start_new_session=True,
    )
    t0 = time.monotonic()
    while not ready(proc):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the command never got going"
        time.sleep(0.1)
    children = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc, err, children


@pytest.mark.slow  # timing-dependent: with a cold numba cache (a fresh clone) the interrupted run took over 60 s once
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; the pool forks")
def test_ctrl_c_during_a_parallel_evaluation(tmp_path: Path) -> None:
    # used to print 4 KeyboardInterrupt tracebacks (one per process)
    out = tmp_path / "entry.json"
    args = ["evaluate", "pid", "--suite", "standard", "--workers", "2", "--quiet", "--json", str(out)]
    proc, err, children = _interrupt_when(args, tmp_path, lambda p: len(_children(p.pid)) >= 2)
    assert len(children) >= 2  # the workers were running
    assert proc.returncode == 130
    assert err.strip() == "dhc-bench evaluate: interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no partial entry, no temporary file
    time.sleep(0.5)
    alive = [
        c for c in children if Path(f"/proc/{c}").exists() and "Z" not in Path(f"/proc/{c}/stat").read_text().split()[2]
    ]
    assert alive == [], "worker processes outlived the interruption"


@pytest.mark.slow  # timing-dependent: on a fresh clone the short training once finished before the interrupt
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups")
def test_ctrl_c_during_training_leaves_no_run_folder(tmp_path: Path) -> None:
    from dhc_bench.train.run import build_config, run_dir_for

    cfg = build_config(
        "ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=100000, overrides={"progress_bar": False}
    )
    run = run_dir_for(cfg, tmp_path / "runs")
    args = ["train", "--out", "runs", "--timesteps", "100000", "--set", "progress_bar=false"]
    proc, err, _ = _interrupt_when(args, tmp_path, lambda p: (run / "evaluations.csv").is_file())
    assert proc.returncode == 130
    assert err.strip() == "dhc-bench train: interrupted"
    assert not run.exists()
