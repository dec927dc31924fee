"""``dhc-bench`` user errors: one line on stderr, exit status 2, no traceback; Ctrl-C: one line, 130."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
ZOO_AGENT = REPO / "agents" / "zoo" / "ppo_pid_s0"


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    env.pop("PYTHONPATH", None)
    return env


#: A subprocess's limit [s]: protection against a hang, not a speed assertion (a busy 2-core machine
#: with a cold numba cache takes minutes where a quiet one takes seconds).
HANG_TIMEOUT: float = 1800.0


def run_cli(*args: str, cwd: Path, timeout: float = HANG_TIMEOUT) -> subprocess.CompletedProcess:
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
        (["bench", "--section", "trian"], ["unknown benchmark section(s) ['trian']", "'train'"]),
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


def test_a_closed_pipe_stops_quietly(tmp_path: Path) -> None:
    """``dhc-bench ... | head``: the reader leaves early; no traceback, exit status 141 (128 + SIGPIPE)."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # the first write fails with EPIPE
    try:
        res = subprocess.run(
            [sys.executable, "-m", "dhc_bench", "sweep", str(REPO / "train/sweeps/agents_v1.yml"), "--dry-run"],
            cwd=tmp_path,
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=HANG_TIMEOUT,
            env=_env(),
        )
    finally:
        os.close(write_end)
    assert res.returncode == 141, res.stderr
    assert res.stderr == ""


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


#: Longest wait for an interrupted command to get going [s]: with a cold numba cache its first env
#: compiles the kernels (about a minute here), and a busy machine may take several times that.
READY_TIMEOUT = HANG_TIMEOUT
#: Longest wait for an interrupted command to exit [s].
EXIT_TIMEOUT = 300.0


class _Output:
    """What a process writes to one pipe, read as it comes (a progress bar ends its lines with ``\\r``)."""

    def __init__(self, pipe: Any) -> None:
        self._chunks: list[bytes] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, args=(pipe,), daemon=True)
        self._thread.start()

    def _read(self, pipe: Any) -> None:
        with pipe:
            while chunk := os.read(pipe.fileno(), 65536):
                with self._lock:
                    self._chunks.append(chunk)

    def text(self) -> str:
        with self._lock:
            return b"".join(self._chunks).decode(errors="replace")

    def close(self, timeout: float = 10.0) -> str:
        """The whole output, once the pipe is closed (every process holding it has exited)."""
        self._thread.join(timeout)
        return self.text()


def _die_with_parent() -> None:
    """In the child, before exec: SIGKILL it when the test process dies (Linux ``PR_SET_PDEATHSIG``).

    The ``finally`` of :func:`_interrupt_when` kills the group when the test ends, but not when the
    test process itself is killed; then the kernel ends the command.
    """
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _interrupt_when(
    args: list[str], cwd: Path, ready: Callable[[str], bool], timeout: float = READY_TIMEOUT
) -> tuple[int, str, list[int], list[int]]:
    """Run the CLI in its own process group; once ``ready(stderr so far)``, send SIGINT to the group (as Ctrl-C does).

    Returns the exit status, the whole stderr, the child processes at the interruption and those
    of them still running 5 s after the command exited. Then (whatever happened) the group is
    killed, so that no process outlives the test.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "dhc_bench", *args],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_env(),
        start_new_session=True,
        preexec_fn=_die_with_parent,
    )
    out, err = _Output(proc.stdout), _Output(proc.stderr)
    try:
        deadline = time.monotonic() + timeout
        while not ready(err.text()):
            if proc.poll() is not None:
                pytest.fail(f"the command ended (status {proc.returncode}) before it got going:\n{err.close()}")
            if time.monotonic() > deadline:
                pytest.fail(f"the command did not get going within {timeout:g} s:\n{err.text()}")
            time.sleep(0.05)
        children = _children(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)
        try:
            code = proc.wait(EXIT_TIMEOUT)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the command did not exit within {EXIT_TIMEOUT:g} s of the interrupt:\n{err.text()}")
        out.close()
        deadline = time.monotonic() + 5.0
        while _alive(children) and time.monotonic() < deadline:
            time.sleep(0.1)
        return code, err.close(), children, _alive(children)
    finally:
        _kill_group(proc.pid)
        proc.wait()


def _alive(pids: list[int]) -> list[int]:
    """Those of ``pids`` still running (neither gone nor zombies)."""
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


#: A frame of the evaluation's progress bar (tqdm), e.g. ``pid on standard:  13%|█▎   | 5/39 [00:02<00:19,  1.76ep/s]``.
_PROGRESS = re.compile(r"pid on standard: +\d+%\|[^|]*\| (\d+)/(\d+) \[[^\]\r\n]*\]")


def _progress(stderr: str) -> tuple[int, int]:
    """``(done, total)`` of the last frame of the evaluation's progress bar, ``(0, 0)`` before the first."""
    frames = _PROGRESS.findall(stderr)
    return (int(frames[-1][0]), int(frames[-1][1])) if frames else (0, 0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; the pool forks")
def test_ctrl_c_during_a_parallel_evaluation(tmp_path: Path) -> None:
    # used to print 4 KeyboardInterrupt tracebacks (one per process). The interrupt comes once the
    # progress bar shows the first episodes done, not after a fixed time: the workers are then running
    # episodes (a cold numba cache makes their start a minute long), and most of the suite is left.
    out = tmp_path / "entry.json"
    args = ["evaluate", "pid", "--suite", "standard", "--workers", "2", "--json", str(out)]
    code, err, children, survivors = _interrupt_when(args, tmp_path, lambda e: _progress(e)[0] > 0)
    done, total = _progress(err)
    assert 0 < done < total, err  # interrupted during the evaluation
    assert len(children) >= 2  # the workers were running
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    # besides the progress bar's frames, one line
    lines = [line for line in re.split(r"[\r\n]", _PROGRESS.sub("", err)) if line.strip()]
    assert lines == ["dhc-bench evaluate: interrupted"], err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no partial entry, no temporary file
    assert survivors == [], "worker processes outlived the interruption"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups")
def test_ctrl_c_during_training_leaves_no_run_folder(tmp_path: Path) -> None:
    from dhc_bench.train.run import build_config, run_dir_for

    # a budget far beyond what runs before the interrupt (the training cannot end first), yet one
    # that ends on its own within minutes should the interrupt never come
    timesteps = 2_000_000
    cfg = build_config(
        "ppo", "DHC-Tracking-v0", "pid", "random", 0, timesteps=timesteps, overrides={"progress_bar": False}
    )
    run = run_dir_for(cfg, tmp_path / "runs")
    evaluations = run / "evaluations.csv"

    def learning(_stderr: str) -> bool:
        # the held-out evaluation at the start of the training wrote its rows (its header is written
        # before the training starts): the environments are built, their kernels loaded, learn() runs
        try:
            return evaluations.read_text().count("\n") >= 2
        except OSError:
            return False

    args = ["train", "--out", "runs", "--timesteps", str(timesteps), "--set", "progress_bar=false"]
    code, err, _, survivors = _interrupt_when(args, tmp_path, learning)
    assert code == 130, err
    assert survivors == []
    assert err.strip() == "dhc-bench train: interrupted"
    assert not run.exists()
    assert sorted(p.name for p in run.parent.iterdir()) == []  # nor any other partial run folder
