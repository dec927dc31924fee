"""The deployed authority of a residual agent: chosen on the validation suite, never on heldout."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dhc_bench.agents.loading import load_agent, write_safetensors
from dhc_bench.agents.registry import ZOO_DIR, agent_card, base_spec
from dhc_bench.eval.suite import SUITES, Cell, Suite, get_suite
from dhc_bench.train.safety import select_authority, with_authority
from dhc_env.drift import box_corner, box_face, make_drift

#: One short cell: a choice made on it runs in seconds.
ONE_CELL = Suite("one-cell", 1, env_ids=("DHC-Step-v1",), scenarios=("none",))


def _constant_agent(tmp_path: Path, name: str, residual: float, seed: int = 0) -> Path:
    """A residual-on-PID agent whose residual is the constant ``residual`` (a one-layer net, zero weights)."""
    folder = tmp_path / name
    shutil.copytree(ZOO_DIR / "ppo_pid_s0", folder)
    write_safetensors(
        folder / "policy.safetensors",
        {"layers.0.weight": np.zeros((1, 8), np.float32), "layers.0.bias": np.full(1, residual, np.float32)},
    )
    meta = json.loads((folder / "agent.json").read_text())
    meta["architecture"].update(layer_sizes=[8, 1])
    meta["training"]["seed"] = seed
    meta["weights"]["sha256"] = hashlib.sha256((folder / "policy.safetensors").read_bytes()).hexdigest()
    (folder / "agent.json").write_text(json.dumps(meta))
    return folder


def test_validation_suite_is_the_training_box_and_apart_from_heldout() -> None:
    val, held = get_suite("validation"), get_suite("heldout")
    box = make_drift("randomized").profiles
    soft = box_corner(True)["profiles"]
    stiff = box_corner(False)["profiles"]
    for f, soft_end in (("beta", 0), ("kc", 1), ("ctp", 1), ("ps", 0), ("m", 1)):
        assert soft[f]["scale"] == box[f].scale[soft_end]
        assert stiff[f]["scale"] == box[f].scale[1 - soft_end]
    for f in ("beta", "kc", "ctp", "ps", "m"):
        assert box_face(f)["profiles"] == {f: soft[f]}
        assert val.env_kwargs_for(Cell("DHC-Step-v1", f"face_{f}", 0))["drift"] == box_face(f)
    assert val.env_kwargs_for(Cell("DHC-Step-v1", "face_delay", 0)) == {"drift": "none", "delay": 2}
    with pytest.raises(ValueError, match="unknown box field 'x'"):
        box_face("x")
    assert {c.seed for c in val.cells() if c.scenario == "randomized"}.isdisjoint(
        {c.seed for s in ("standard", "heldout") for c in SUITES[s].cells()}
    )
    assert set(val.scenarios).isdisjoint(held.scenarios)
    assert val.hash != held.hash


def test_with_authority_scales_the_residual_and_records_the_choice(tmp_path: Path) -> None:
    src = ZOO_DIR / "ppo_pid_s0"
    out = with_authority(src, tmp_path / "deployed", 0.5, {"suite": "validation", "hash": "abc"})
    meta = json.loads((out / "agent.json").read_text())
    trained = json.loads((src / "agent.json").read_text())["residual"]["scale"]
    assert meta["residual"]["scale"] == pytest.approx(trained * 0.5, rel=0, abs=0)
    assert meta["deployment"] == {
        "authority": 0.5,
        "trained_scale": trained,
        "selected_on": {"suite": "validation", "hash": "abc"},
    }
    again = with_authority(out, tmp_path / "twice", 0.25, {"suite": "validation", "hash": "abc"})
    assert (
        json.loads((again / "agent.json").read_text())["residual"]["scale"] == trained * 0.25
    )  # of the training scale
    agent = load_agent(out)
    assert agent.spec.scale == trained * 0.5
    assert agent.metadata["deployment"]["authority"] == 0.5
    assert "deployed at 0.5x its training authority" in agent_card(str(out))["knows"]


@pytest.mark.parametrize("factor", [0.0, -0.5, 1.5, float("nan")])
def test_with_authority_refuses_a_factor_outside_0_1(tmp_path: Path, factor: float) -> None:
    with pytest.raises(ValueError, match=r"factor must be in \(0, 1\]"):
        with_authority(ZOO_DIR / "ppo_pid_s0", tmp_path / "d", factor, {})


def test_with_authority_refuses_a_plain_agent(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="plain agent"):
        with_authority(ZOO_DIR / "ppo_none_s0", tmp_path / "d", 0.5, {})


def test_deployment_block_is_validated(tmp_path: Path) -> None:
    out = with_authority(ZOO_DIR / "ppo_pid_s0", tmp_path / "d", 0.5, {})
    meta = json.loads((out / "agent.json").read_text())
    meta["deployment"]["authority"] = 3.0
    (out / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"deployment\.authority"):
        load_agent(out)


def test_selection_refuses_the_heldout_suite(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="must not be 'heldout'"):
        select_authority([ZOO_DIR / "ppo_pid_s0"], tmp_path, suite="heldout")


def test_a_zero_residual_keeps_full_authority(tmp_path: Path) -> None:
    """A residual of exactly 0 is its base: no worse anywhere, so the first factor (1) is taken."""
    agents = [_constant_agent(tmp_path, f"zero{i}", 0.0) for i in range(2)]
    choice = select_authority(agents, tmp_path / "work", suite=ONE_CELL, factors=(1.0, 0.5), workers=1)
    assert choice.factor == 1.0
    assert list(choice.reports) == [1.0]
    assert all(r == pytest.approx(1.0, rel=0, abs=0) for r in choice.reports[1.0].ratios.values())


def test_a_biased_residual_finds_no_safe_authority(tmp_path: Path) -> None:
    """A constant push off the reference is worse than the base at every factor: nothing is deployed."""
    agents = [_constant_agent(tmp_path, "bias", 1.0)]
    choice = select_authority(agents, tmp_path / "work", suite=ONE_CELL, factors=(1.0, 0.25), workers=1)
    assert choice.factor is None
    assert list(choice.reports) == [1.0, 0.25]
    assert not any(r.ok for r in choice.reports.values())


@pytest.mark.parametrize(
    ("residual", "spec"),
    [
        ({"base": "pid"}, "pid:B"),
        ({"base": "pid", "base_kwargs": {"tuning": "A"}}, "pid:A"),
        ({"base": "adaptive"}, "adaptive"),
    ],
)
def test_base_spec_names_the_configured_base(residual: dict, spec: str) -> None:
    assert base_spec(residual) == spec


@pytest.mark.parametrize("residual", [{"base": "none"}, {"base": "pid", "base_kwargs": {"tuning": "C"}}])
def test_base_spec_refuses_what_no_builtin_names(residual: dict) -> None:
    with pytest.raises(ValueError, match="no built-in spec"):
        base_spec(residual)


def test_safety_command_reports_the_worst_seed_per_task_and_metric(capsys) -> None:
    """``dhc-bench safety`` on two training seeds: one row per task and metric, and the verdict as exit code."""
    from dhc_bench.cli import main
    from dhc_bench.train.safety import base_rows, check_safety, seed_rows

    agents = [str(ZOO_DIR / "ppo_pid_s0"), str(ZOO_DIR / "ppo_pid_s1")]
    rc = main(["safety", *agents, "--suite", "quick", "--workers", "1", "--rule", "v1"])
    out = capsys.readouterr().out
    quick = get_suite("quick")
    report = check_safety(seed_rows(agents, quick, workers=1), base_rows(agents[0], quick, workers=1))
    assert rc == (0 if report.ok else 1)
    assert "2 seeds against their base on quick" in out
    for (task, metric), line in (((t, m), f"{t} {m}") for (_, t, m) in report.ratios):
        seed, ratio = report.worst(task, metric)
        assert any(row.split()[:4] == [task, metric, str(seed), f"{ratio:.3f}"] for row in out.splitlines()), line


def test_deploy_spec_ships_a_safe_spec_with_its_report_and_heldout_results(tmp_path, monkeypatch) -> None:
    """The real deployment path on one-cell stand-ins for validation and heldout: a zero residual ships."""
    from dhc_bench.train.safety import deploy_spec

    monkeypatch.setitem(SUITES, "validation", Suite("validation", 1, env_ids=("DHC-Step-v1",), scenarios=("none",)))
    monkeypatch.setitem(SUITES, "heldout", Suite("heldout", 1, env_ids=("DHC-Ramp-v1",), scenarios=("none",)))
    gen = Suite("generalization", 1, env_ids=("DHC-Triangle-v1",), scenarios=("none",))
    monkeypatch.setitem(SUITES, "generalization", gen)
    agents = [_constant_agent(tmp_path, f"zero{i}", 0.0, seed=i) for i in range(2)]
    dep = deploy_spec(agents, tmp_path / "zoo", name="zero")
    assert dep.choice.factor == 1.0 and dep.heldout is not None and dep.heldout.ok
    assert [p.name for p in dep.folders] == ["zero_s0", "zero_s1"]
    assert dep.heldout_results is not None and [len(r) for r in dep.heldout_results] == [1, 1]
    assert all(r[0].env_id == "DHC-Ramp-v1" for r in dep.heldout_results)
    report = json.loads((tmp_path / "zoo" / "zero.safety.json").read_text())
    assert report["shipped"] and report["authority"] == 1.0 and report["heldout"]["ok"]
    assert report["rule"] == "v2" and report["generalization"]["ok"] and dep.generalization is not None


def test_deploy_spec_refuses_repeated_training_seeds(tmp_path) -> None:
    from dhc_bench.train.safety import deploy_spec

    agents = [_constant_agent(tmp_path, f"same{i}", 0.0, seed=3) for i in range(2)]
    with pytest.raises(ValueError, match=r"training seeds repeat \(\[3, 3\]\)"):
        deploy_spec(agents, tmp_path / "zoo")
