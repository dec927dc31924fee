"""Smoke tests of the scripts in examples/: each runs with --short in a subprocess and prints what it should."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import dhc_env

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Per-script limit [s]; each takes a few seconds with --short on a warm numba cache.
TIMEOUT = 1800  # a hang guard, not a speed bound


def run_example(name: str, *args: str) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--short", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env=env,
        cwd=EXAMPLES.parent,
    )
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    return proc.stdout


def test_make_env_prints_iae_of_each_way_to_make_the_env():
    out = run_example("make_env.py")
    for label in ("DHC-Step-v0 (gym.make)", "dhc_env:DHC-Ramp-v0 (module prefix)", "gym.make_vec, num_envs=8"):
        m = re.search(rf"{re.escape(label)}.*PID-B IAE = ([0-9.]+) um\*s", out)
        assert m, f"no IAE line for {label!r} in:\n{out}"
        assert float(m.group(1)) > 0


def test_check_env_passes_every_registered_id():
    out = run_example("check_env.py")
    for env_id in dhc_env.ENV_IDS:
        assert re.search(rf"^{re.escape(env_id)}: .* passed", out, flags=re.M), f"{env_id} not passed in:\n{out}"
    assert f"{len(dhc_env.ENV_IDS)} of {len(dhc_env.ENV_IDS)} IDs passed" in out


def test_train_residual_trains_exports_and_reloads(tmp_path):
    out = run_example("train_residual.py", "--out", str(tmp_path))
    (run,) = tmp_path.glob("ppo/DHC-Tracking-v0_pid_0_*")  # the folder carries the run hash
    assert (run / "config.yml").is_file()
    assert (run / "agent" / "agent.json").is_file() and (run / "agent" / "policy.safetensors").is_file()
    assert "loaded agent from" in out
    m = re.search(r"rollout of the loaded agent: IAE = ([0-9.]+) um\*s, terminated = False", out)
    assert m, out


def test_evaluate_and_submit_writes_only_into_the_given_root(tmp_path):
    repo_entries = EXAMPLES.parent / "leaderboard" / "entries"
    before = sorted(p.name for p in repo_entries.glob("*.json")) if repo_entries.is_dir() else []
    out = run_example("evaluate_and_submit.py", "--root", str(tmp_path))
    # scale v1 on the one-cell step suite (the base pid+ff scores 0): PID-B -93.1, the adaptive law +7.0
    assert "PID-B: score -93.1" in out and "adaptive LuGre: score 7.0" in out, out
    assert len(list((tmp_path / "entries").glob("*.json"))) == 2
    assert "2 valid entries, 0 invalid" in out
    after = sorted(p.name for p in repo_entries.glob("*.json")) if repo_entries.is_dir() else []
    assert after == before


@pytest.mark.parametrize("name", ["make_env.py", "check_env.py", "train_residual.py", "evaluate_and_submit.py"])
def test_every_example_has_a_docstring_and_a_short_flag(name):
    text = (EXAMPLES / name).read_text()
    assert text.startswith('"""'), f"{name}: no module docstring"
    assert "argparse" in text and '"--short"' in text, f"{name}: no argparse --short flag"
