"""Tests of ``dhc-bench tune`` (dhc_bench.train.tune): resumption, engines, pruning, and the checks of a space file.

The studies here are tiny: PPO residual on PID-B, 512 agent steps per trial in 2 chunks, scored
on one validation cell. Trials run on the local engine (spawned processes) or on an in-process
Dask cluster of one thread (no worker start-up); the slow test runs a Dask ``LocalCluster`` of
worker processes through the command line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")
pytest.importorskip("dask.distributed")

from dhc_bench.eval.suite import SUITES, Cell  # noqa: E402
from dhc_bench.train import tune as T  # noqa: E402
from dhc_bench.train.sweep_plan import load_sweep, plan_runs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

TINY = """\
name: tiny
budget: {trials: 4, timesteps: 512, reports: 2}
recipe:
  algo: ppo
  base: pid
  task: DHC-Tracking-v1
  drift: randomized
  set: {n_envs: 2, model.n_steps: 128, model.batch_size: 128, model.n_epochs: 1, env_kwargs.delay: [1, 2]}
seed: 0
sampler: {seed: 3, n_startup_trials: 2}
pruner: {n_startup_trials: 1}
objective:
  suite: validation
  tasks: [step]
  scenarios: [box_stiff]
  intermediate: {scenarios: [box_stiff]}
space:
  model.learning_rate: {distribution: float, low: 1.0e-5, high: 1.0e-2, log: true}
  model.policy_kwargs.net_arch: {distribution: categorical, choices: [[16], [32, 32]]}
"""


def _write(tmp_path: Path, text: str, name: str = "space.yml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _trials(storage: Path, name: str = "tiny") -> list:
    study = optuna.load_study(
        study_name=name,
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage))),
    )
    return sorted(study.get_trials(), key=lambda t: t.number)


def _summary(trials: list) -> list:
    return [(t.number, t.state.name, t.params, t.value, dict(t.intermediate_values)) for t in trials]


@pytest.fixture(scope="module")
def client():
    """A Dask cluster of one worker thread in this process: the Dask engine without worker start-up."""
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        Client(cluster) as c,
    ):
        yield c


@pytest.fixture(scope="module")
def resumed(tmp_path_factory, client):
    """A 4-trial study run as 2 trials, stopped, then run again to 4 (Dask engine, batch 2)."""
    import torch

    torch.set_num_threads(1)
    tmp = tmp_path_factory.mktemp("resumed")
    space = _write(tmp, TINY)
    first = T.run_study(
        space, out=tmp / "runs", n_trials=2, engine="dask", client=client, batch=2, progress=False, warm=False
    )
    journal = tmp / "runs" / "tiny" / "journal.log"
    before = _trials(journal)
    folders = {t.number: Path(t.user_attrs["run_dir"]) for t in before}
    stamps = {n: (f / "agent" / "agent.json").stat().st_mtime_ns for n, f in folders.items()}
    second = T.run_study(space, out=tmp / "runs", engine="dask", client=client, batch=2, progress=False, warm=False)
    return {
        "space": space,
        "tmp": tmp,
        "first": first,
        "second": second,
        "before": before,
        "after": _trials(journal),
        "folders": folders,
        "stamps": stamps,
    }


# ----- (a) resumption ----------------------------------------------------------------------------
def test_a_study_resumes_from_its_storage_without_rerunning_trials(resumed):
    first, second, before, after = resumed["first"], resumed["second"], resumed["before"], resumed["after"]
    assert first.ran == [0, 1] and [t.state.name for t in before] == ["COMPLETE", "COMPLETE"]
    assert second.ran == [2, 3]  # only the missing trials ran
    assert len(after) == 4 and all(t.state.name == "COMPLETE" for t in after)
    for old, new in zip(before, after[:2], strict=True):  # the first two are untouched
        assert (old.params, old.value, old.datetime_start, old.datetime_complete) == (
            new.params,
            new.value,
            new.datetime_start,
            new.datetime_complete,
        )
    for n, folder in resumed["folders"].items():
        assert (folder / "agent" / "agent.json").stat().st_mtime_ns == resumed["stamps"][n]
    # the trials differ (the sampler explores) and their values are the board's scores, finite
    assert len({str(t.params) for t in after}) == 4
    assert all(-100.0 <= t.value <= 100.0 for t in after)
    # a third run has nothing left to do
    third = T.run_study(resumed["space"], out=resumed["tmp"] / "runs", batch=2, progress=False)
    assert third.ran == [] and third.complete == 4


def test_the_best_configuration_is_a_sweep_of_ten_seeds_of_the_best_trial(resumed):
    second = resumed["second"]
    best = max(resumed["after"], key=lambda t: t.value)
    assert second.best["number"] == best.number and second.best["value"] == best.value
    sweep = load_sweep(second.best_sweep)
    plans = plan_runs(sweep, resumed["tmp"] / "best")
    assert [p.seed for p in plans] == list(range(10))
    # seed 0 trains what the trial trained (the trial only skipped the run's own drift evaluation,
    # checkpoints and progress bar, which do not change the weights)
    trial_cfg = dict(__import__("yaml").safe_load((Path(best.user_attrs["run_dir"]) / "config.yml").read_text()))
    cfg = dict(plans[0].cfg)
    for key in ("eval", "checkpoint_freq", "progress_bar"):
        trial_cfg.pop(key), cfg.pop(key)
    assert cfg == trial_cfg
    # ... to the same weights: the trial's intermediate evaluation left training alone
    from dhc_bench.train.run import train

    quick = {**plans[0].cfg, "eval": {**plans[0].cfg["eval"], "scenarios": []}, "progress_bar": False}  # faster
    run = train(quick, resumed["tmp"] / "best")
    weights = "agent/policy.safetensors"
    assert (run / weights).read_bytes() == (Path(best.user_attrs["run_dir"]) / weights).read_bytes()


def test_resume_insists_on_an_existing_study_and_refuses_a_changed_file(tmp_path, resumed):
    space = _write(tmp_path, TINY)
    with pytest.raises(ValueError, match="--resume: no study 'tiny'"):
        T.run_study(space, out=tmp_path / "runs", resume=True, progress=False)
    changed = _write(tmp_path, TINY.replace("high: 1.0e-2", "high: 2.0e-2"), "changed.yml")
    with pytest.raises(ValueError, match="was made from another version"):
        T.run_study(changed, out=resumed["tmp"] / "runs", progress=False)


# ----- (b) local and Dask ------------------------------------------------------------------------
def test_local_and_dask_engines_give_the_same_trials(tmp_path, resumed):
    """The local engine (2 spawned processes) gives the Dask study's first batch (the slow test: all 4 trials)."""
    space = _write(tmp_path, TINY)
    res = T.run_study(space, out=tmp_path / "runs", n_trials=2, engine="local", workers=2, progress=False)
    assert res.ran == [0, 1]
    local = _summary(_trials(tmp_path / "runs" / "tiny" / "journal.log"))
    assert local == _summary(resumed["after"][:2])


@pytest.mark.slow
def test_dask_cluster_of_processes_gives_the_same_trials_from_the_command_line(tmp_path, resumed):
    """All 4 trials, uninterrupted, on a Dask LocalCluster of 2 worker processes: the resumed in-process study's."""
    space = _write(tmp_path, TINY)
    proc = subprocess.Popen(
        [sys.executable, "-m", "dhc_bench", "tune", str(space), "--out", str(tmp_path / "runs"),
         "--engine", "dask", "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True,
    )  # fmt: skip
    try:
        out, err = proc.communicate(timeout=1800)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    lines = [line for line in out.splitlines() if line.startswith("trial ")]
    assert len(lines) == 4 and all(" complete: " in line for line in lines)  # one line per trial
    assert _summary(_trials(tmp_path / "runs" / "tiny" / "journal.log")) == _summary(resumed["after"])


# ----- (c) pruned and failed trials leave no folder -----------------------------------------------
def _seed_study(space: Path, storage: Path, value: float) -> None:
    """The study as the driver makes it, with one complete trial of ``value`` at every report."""
    spec = T.load_space(space)
    storage.parent.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(
        study_name=spec.name,
        direction="maximize",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage))),
    )
    study.set_user_attr("fingerprint", spec.fingerprint())
    dists = {k: p.to_optuna() for k, p in spec.space.items()}
    params = {"model.learning_rate": 1e-3, "model.policy_kwargs.net_arch": "[16]"}
    study.add_trial(
        optuna.trial.create_trial(
            params=params,
            distributions=dists,
            value=value,
            intermediate_values={s: value for s in spec.report_steps},
        )
    )


def test_a_pruned_trial_leaves_no_run_folder(tmp_path, client, capsys):
    space = _write(tmp_path, TINY)
    journal = tmp_path / "runs" / "tiny" / "journal.log"
    _seed_study(space, journal, 100.0)  # a perfect trial: any real one falls below the median
    res = T.run_study(space, out=tmp_path / "runs", n_trials=2, engine="dask", client=client, progress=True, warm=False)
    trials = _trials(journal)
    assert res.ran == [1] and res.pruned == 1
    assert trials[1].state.name == "PRUNED"
    assert list(trials[1].intermediate_values) == [256] and trials[1].value < 100.0
    assert not (tmp_path / "runs" / "tiny" / "trials" / "0001").exists()
    assert "run_dir" in trials[1].user_attrs and trials[1].user_attrs["run_dir"] is None
    out = capsys.readouterr().out
    assert "trial 1 [2/2] pruned at 256 steps" in out
    assert "budget: 2 trials x 512 agent steps = 1,024 agent steps" in out


def test_a_failed_trial_leaves_no_run_folder(tmp_path, client, monkeypatch):
    import dhc_bench.eval.tuning as ET

    seen = []

    def broken(rows, base_rows):
        seen.extend(p for p in (tmp_path / "runs" / "tiny" / "trials").glob("*/ppo/*") if p.is_dir())
        raise RuntimeError("scoring broke")

    monkeypatch.setattr(ET, "score_rows", broken)  # the worker is a thread of this process
    space = _write(tmp_path, TINY)
    res = T.run_study(
        space, out=tmp_path / "runs", n_trials=1, engine="dask", client=client, progress=False, warm=False
    )
    trials = _trials(tmp_path / "runs" / "tiny" / "journal.log")
    assert res.failed == 1 and trials[0].state.name == "FAIL"
    assert "scoring broke" in trials[0].user_attrs["error"]
    assert seen, "the trial failed after its run folder was made"
    assert not any(p.exists() for p in seen)
    assert res.best is None and res.best_sweep is None


# ----- (d) the space file and the objective's suite ------------------------------------------------
@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "model.learning_rate:",
            "model.learnin_rate:",
            r"field 'space.model.learnin_rate' is not a parameter of the run configuration",
        ),
        ("low: 1.0e-5, high: 1.0e-2", "low: 1.0e-2, high: 1.0e-5", r"space.model.learning_rate.* must be below high"),
        ("distribution: float", "distribution: normal", r"space.model.learning_rate.distribution.* must be one of"),
        ("low: 1.0e-5,", "lo: 1.0e-5,", r"space.model.learning_rate.lo.* is not a field of a float distribution"),
        ("low: 1.0e-5, high: 1.0e-2, log: true", "low: 0.0, high: 1.0e-2, log: true", r"must be > 0 on a log scale"),
        ("choices: [[16], [32, 32]]", "choices: [[16]]", r"net_arch.choices.* at least two values"),
        ("model.learning_rate:", "seed:", r"space.seed.* is set by the study"),
        (
            "model.learning_rate: {distribution: float, low: 1.0e-5, high: 1.0e-2, log: true}",
            "model.gamma: {distribution: float, low: 0.9, high: 1.5}",
            r"field 'space.model.gamma' value 1.5 is refused \(config: field 'model.gamma' must be",
        ),
        ("  suite: validation", "  suite: standard", r"objective.suite.* 'standard' is a test suite and never enters"),
        ("  suite: validation", "  suite: heldout", r"objective.suite.* 'heldout' is a test suite and never enters"),
        ("  suite: validation", "  suite: quick", r"objective.suite.* must be 'validation'"),
        ("scenarios: [box_stiff]\n  intermediate", "scenarios: [delay_2]\n  intermediate", r"'delay_2' is not in"),
        ("trials: 4", "trials: 0", r"budget.trials"),
    ],
)
def test_bad_space_files_are_refused_in_one_line_naming_the_field(tmp_path, old, new, message):
    assert old in TINY
    space = _write(tmp_path, TINY.replace(old, new, 1))
    with pytest.raises(ValueError, match=message) as info:
        T.load_space(space)
    assert "\n" not in str(info.value) and "space.yml" in str(info.value)


def test_the_test_suites_never_enter_tuning():
    for name in T.TEST_SUITES:
        with pytest.raises(ValueError, match=f"suite '{name}'.* test suites and never enter tuning"):
            T.check_tuning_cells(name, [])
        with pytest.raises(ValueError, match="never enter tuning"):
            T.check_tuning_cells(SUITES[name], [])
        with pytest.raises(ValueError, match="never enter tuning"):
            T.objective_cells({"suite": name})
    # a cell of standard is no validation cell; validation's face_delay cells are heldout's delay_2 episodes
    with pytest.raises(ValueError, match="is not a cell of the 'validation' suite"):
        T.check_tuning_cells("validation", [Cell("DHC-Step-v1", "none", 0)])
    shared = T.shared_episodes()
    assert {c.scenario for c in shared} == {"face_delay"} and len(shared) == 3
    with pytest.raises(ValueError, match="is an episode of a test suite"):
        T.check_tuning_cells("validation", shared[:1])
    final, inter = T.objective_cells({"suite": "validation"})
    assert len(final) == len(SUITES["validation"].cells()) - 3 and not set(final) & set(shared)
    assert set(inter) <= set(final) and len(inter) == 6


def test_a_trial_refuses_cells_of_a_test_suite():
    with pytest.raises(ValueError, match="not a cell of the 'validation' suite"):
        T.score_cells("pid", [Cell("DHC-Step-v1", "delay_2", 0)])
    with pytest.raises(ValueError, match="is an episode of a test suite"):
        T.score_cells("pid", [Cell("DHC-Step-v1", "face_delay", 0)])


@pytest.mark.parametrize("name", ["tune_ppo_residual.yml", "tune_ppo_residual_pidff_gated.yml"])
def test_the_shipped_space_file_is_valid_and_states_its_budget(tmp_path, name):
    path = ROOT / "train" / "sweeps" / name
    spec = T.load_space(path)
    assert spec.n_trials * spec.timesteps == 3_200_000
    assert "32 trials x 100,000 agent steps = 3.2M agent steps" in path.read_text()
    assert "32 trials x 100,000 agent steps = 3,200,000 agent steps" in spec.budget_line()
    assert spec.best["seeds"] >= 10 and spec.objective["suite"] == "validation"
    p = _write(tmp_path, T.best_sweep(spec, spec.start[0]), "best.yml")
    assert len(plan_runs(load_sweep(p), "runs")) == 10


def test_the_command_line_reports_user_errors_and_a_missing_optuna_in_one_line(tmp_path, capsys, monkeypatch):
    from dhc_bench import cli

    space = _write(tmp_path, TINY.replace("  suite: validation", "  suite: heldout"))
    assert cli.main(["tune", str(space), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "never enters tuning" in err
    assert cli.main(["tune", str(_write(tmp_path, TINY, "ok.yml")), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "budget: 4 trials x 512 agent steps = 2,048 agent steps" in out
    monkeypatch.setitem(sys.modules, "optuna", None)  # as if not installed
    assert cli.main(["tune", str(tmp_path / "ok.yml"), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pip install -e .[tune]" in err


def test_a_trial_left_running_by_a_dead_driver_runs_again_and_is_not_counted(tmp_path, client):
    import socket

    space = _write(tmp_path, TINY)
    journal = tmp_path / "runs" / "tiny" / "journal.log"
    spec = T.load_space(space)
    journal.parent.mkdir(parents=True)
    study = optuna.create_study(
        study_name="tiny",
        direction="maximize",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal))),
    )
    study.set_user_attr("fingerprint", spec.fingerprint())
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a process id that no longer runs
    trial = study.ask({k: p.to_optuna() for k, p in spec.space.items()})
    trial.set_user_attr("driver", f"{socket.gethostname()}:{dead.pid}")
    stale_dir = tmp_path / "runs" / "tiny" / "trials" / "0000"
    (stale_dir / "partial").mkdir(parents=True)
    res = T.run_study(
        space, out=tmp_path / "runs", n_trials=1, engine="dask", client=client, progress=False, warm=False
    )
    trials = _trials(journal)
    assert [t.state.name for t in trials] == ["FAIL", "COMPLETE"]
    assert trials[0].user_attrs["interrupted"] is True and not stale_dir.exists()
    assert trials[1].params == trials[0].params and trials[1].user_attrs["retry_of"] == 0
    assert res.ran == [1] and (res.complete, res.failed) == (1, 0)
