"""Training sweeps: plans, the local and the Dask engine (bit-identical), retries, --resume, no extras."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from dhc_bench.train.run import run_hash
from dhc_bench.train.sweep import NO_DASK, default_numba_cache, load_sweep, plan_runs, run_sweep, thread_env

REPO = Path(__file__).resolve().parents[1]
TINY = {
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
HIDE_DASK = (
    "import sys; sys.modules['dask'] = None; sys.modules['distributed'] = None; "
    "from dhc_bench.cli import main; raise SystemExit(main(sys.argv[1:]))"
)


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("sweep") / "tiny.yml", TINY)


def _cli_without_dask(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-c", HIDE_DASK, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=1800
    )


@pytest.fixture(scope="module")
def local_out(sweep_file, tmp_path_factory) -> Path:
    """The 2-run sweep on the local engine, in a process where Dask cannot be imported."""
    out = tmp_path_factory.mktemp("local")
    res = _cli_without_dask("sweep", str(sweep_file), "--engine", "local", "--workers", "2", "--out", str(out), cwd=out)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "2 finished, 0 skipped, 0 failed" in res.stdout
    return out


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    import logging

    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
        env=thread_env(default_numba_cache()),
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _weights(out: Path) -> dict[str, bytes]:
    return {p.parent.parent.name: p.read_bytes() for p in sorted(out.glob("ppo/*/agent/policy.safetensors"))}


def _log(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]


def test_plan_expands_grids_and_names_bad_keys(tmp_path):
    grid = {
        **TINY,
        "specs": [
            {
                "name": "g",
                "algo": "ppo",
                "seeds": [0, 5],
                "grid": {"base": ["pid", "none"], "set.model.gamma": [0.9, 0.98]},
            }
        ],
    }
    plans = plan_runs(load_sweep(_write(tmp_path / "g.yml", grid)), tmp_path)
    assert len(plans) == 8 and len({p.run_hash for p in plans}) == 8 and len({p.run_dir for p in plans}) == 8
    assert {p.spec for p in plans} == {f"g[base={b},model.gamma={g}]" for b in ("pid", "none") for g in (0.9, 0.98)}
    assert all(p.run_dir.name.endswith(p.run_hash[:8]) and p.run_hash == run_hash(p.cfg) for p in plans)
    assert {p.cfg["env_kwargs"]["delay"] == [1, 2] for p in plans} == {True}
    bad = {
        **TINY,
        "specs": [{"name": "b", "algo": "ppo", "seeds": 1, "set": {"residual.colour": 2}}],
    }
    with pytest.raises(ValueError, match=r"spec .b.*residual\.colour"):
        plan_runs(load_sweep(_write(tmp_path / "b.yml", bad)), tmp_path)
    twice = {**TINY, "specs": [TINY["specs"][0], {**TINY["specs"][0], "name": "again"}]}
    with pytest.raises(ValueError, match="same run"):
        plan_runs(load_sweep(_write(tmp_path / "t.yml", twice)), tmp_path)


def test_shipped_sweep_file_builds(tmp_path):
    plans = plan_runs(load_sweep(REPO / "train" / "sweeps" / "agents_v1.yml"), tmp_path)
    by_spec: dict[str, int] = {}
    for p in plans:
        by_spec[p.spec] = by_spec.get(p.spec, 0) + 1
        assert p.cfg["task"] == "DHC-Tracking-v1" and p.cfg["drift"] == "randomized"
        assert p.cfg["env_kwargs"] == {"delay": [1, 2]}
    assert min(by_spec.values()) >= 5 and sum(v >= 10 for v in by_spec.values()) >= 3


def test_dask_without_dask_is_one_line(sweep_file, tmp_path):
    res = _cli_without_dask("sweep", str(sweep_file), "--engine", "dask", "--out", str(tmp_path), cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip() == f"dhc-bench sweep: error: {NO_DASK}"


def test_local_and_dask_give_bit_identical_weights(local_out, sweep_file, client, tmp_path):
    res = run_sweep(sweep_file, out=tmp_path, engine="dask", client=client, progress=False)
    assert (res.submitted, res.finished, res.failed) == (2, 2, 0)
    local, dask = _weights(local_out), _weights(tmp_path)
    assert len(local) == 2 and local == dask
    log = _log(tmp_path)
    assert [r["state"] for r in log].count("finished") == 2
    assert all(r["attempt"] == 1 and r["host"] and r["wall_time_s"] > 0 for r in log if r["state"] == "finished")


def test_resume_submits_nothing_and_a_rerun_needs_a_flag(local_out, sweep_file):
    res = run_sweep(sweep_file, out=local_out, engine="local", resume=True, progress=False)
    assert (res.submitted, res.skipped, res.finished) == (0, 2, 0)
    assert [r["state"] for r in _log(local_out)][-2:] == ["skipped", "skipped"]
    with pytest.raises(FileExistsError, match="--resume"):
        run_sweep(sweep_file, out=local_out, engine="local", progress=False)


def _kill_the_worker_running(client, out: Path, stop: threading.Event) -> None:
    """SIGKILL the Dask worker process that runs the training task, once it has started it."""
    pids = client.run(os.getpid)
    while not stop.is_set():
        if list((out / ".sweep").glob("*.attempts")):
            for addr, keys in client.processing().items():
                if any(str(k).startswith("train-") for k in keys):
                    os.kill(pids[addr], signal.SIGKILL)
                    return
        time.sleep(0.05)


def test_killed_dask_worker_run_completes_on_retry(local_out, client, tmp_path):
    one = {**TINY, "specs": [{**TINY["specs"][0], "seeds": [0]}]}
    path = _write(tmp_path / "one.yml", one)
    out = tmp_path / "runs"
    stop = threading.Event()
    killer = threading.Thread(target=_kill_the_worker_running, args=(client, out, stop), daemon=True)
    killer.start()
    try:
        res = run_sweep(path, out=out, engine="dask", client=client, progress=False)
    finally:
        stop.set()
        killer.join(10)
    assert (res.finished, res.failed) == (1, 0)
    finished = [r for r in _log(out) if r["state"] == "finished"]
    assert len(finished) == 1 and finished[0]["attempt"] == 2  # the first attempt died with its worker
    seed0 = {k: v for k, v in _weights(local_out).items() if "_pid_0_" in k}
    assert _weights(out) == seed0  # the retry trained from scratch, to the same weights
    client.wait_for_workers(2, timeout=60)


def test_dask_evaluation_equals_run_suite_cell_for_cell(local_out, client):
    from dhc_bench.eval.suite import run_suite
    from dhc_bench.train.distributed import run_suite_dask

    agent = str(next(local_out.glob("ppo/*/agent")))
    for spec in ("pid", agent):
        expected = [r.to_dict() for r in run_suite(spec, "quick", workers=1, progress=False)]
        got = [r.to_dict() for r in run_suite_dask(spec, "quick", client)]
        assert got == expected


def test_evaluate_on_dask_equals_local(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    out = {}
    for engine in ("local", "dask"):
        path = tmp_path / f"{engine}.json"
        args = [
            "evaluate",
            "pid",
            "--suite",
            "quick",
            "--workers",
            "1",
            "--quiet",
            "--engine",
            engine,
            "--json",
            str(path),
        ]
        res = subprocess.run([sys.executable, "-m", "dhc_bench", *args], capture_output=True, text=True, timeout=1800)
        assert res.returncode == 0, res.stderr
        out[engine] = json.loads(path.read_text())["results"]
    assert out["local"] == out["dask"]


def test_submit_ships_only_specs_that_pass_the_safety_rule(local_out, sweep_file, tmp_path, monkeypatch):
    """With --submit, a residual spec is deployed first; one that fails is not submitted, one that
    passes is submitted with its deployed folders, on every suite asked for."""
    from dhc_bench.train import safety
    from dhc_bench.train.safety import AuthorityChoice, Deployment, SafetyReport

    root = tmp_path / "board"
    (root / "entries").mkdir(parents=True)
    calls: list[tuple[list[str], Path]] = []
    verdict = {"ok": False}

    def fake_deploy(folders, out, name=None, workers=None, log=None):
        calls.append(([str(f) for f in folders], Path(out), name))
        choice = AuthorityChoice(0.5, {}, {"suite": "validation", "hash": "x"})
        if not verdict["ok"]:
            return Deployment(None, choice, SafetyReport(False, failures=["seed 1: step iae is 1.2x the base's"]))
        deployed = [
            safety.with_authority(f, Path(out) / f"{name}_s{i}", 0.5, choice.selected_on) for i, f in enumerate(folders)
        ]
        return Deployment(deployed, choice, SafetyReport(True))

    monkeypatch.setattr(safety, "deploy_spec", fake_deploy)
    res = run_sweep(sweep_file, out=local_out, resume=True, submit=True, root=root, suite=["quick"], progress=False)
    assert res.entries == [] and list(res.rejected) == ["tiny-ppo"]
    assert res.rejected["tiny-ppo"] == ["seed 1: step iae is 1.2x the base's"]
    assert calls[0][1:] == (local_out / "deployed", "tiny-ppo") and len(calls[0][0]) == 2
    assert not list((root / "entries").glob("*.json"))

    verdict["ok"] = True
    res = run_sweep(sweep_file, out=local_out, resume=True, submit=True, root=root, suite=["quick"], progress=False)
    assert res.rejected == {} and len(res.entries) == 1
    entry = json.loads(res.entries[0].read_text())
    assert len(entry["agents"]) == 2
    # stored relative to the board, never as absolute local paths
    assert not any(Path(s).is_absolute() for s in entry["agents"])
    folders = [(root / s).resolve() for s in entry["agents"]]
    assert folders == [(local_out / "deployed" / f"tiny-ppo_s{i}").resolve() for i in range(2)]
    assert all(json.loads((f / "agent.json").read_text())["deployment"]["authority"] == 0.5 for f in folders)
