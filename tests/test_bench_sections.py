"""The benchmark's section selection and the ``dhc-bench train`` timing of section 7 (no timing asserted)."""

from __future__ import annotations

import pytest

from dhc_bench.bench.report import SECTIONS, sections_named
from dhc_bench.bench.train import RECIPES, time_train
from dhc_bench.train.config import build_config


def test_sections_are_named_by_their_keys_in_report_order():
    assert sections_named(None) == SECTIONS
    assert sections_named(["train", "ppo"]) == [fn for fn in SECTIONS if fn.__name__ in ("bench_ppo", "bench_train")]
    keys = [fn.__name__.removeprefix("bench_") for fn in SECTIONS]
    assert keys == ["env_step", "kernel", "integrators", "vector_env", "predict", "ppo", "train", "board"]


def test_unknown_section_is_refused_naming_the_known_ones(capsys):
    with pytest.raises(ValueError, match=r"unknown benchmark section\(s\) \['trian'\].*'train'"):
        sections_named(["trian"])
    from dhc_bench.cli import main

    assert main(["bench", "--section", "trian"]) == 2  # before any section runs
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "choose from" in err[0] and err[0].startswith("dhc-bench bench: error:")


def test_the_default_recipe_is_what_section_7_calls_default():
    """Section 7's 'default' row is the shipped ppo.yml, and v1.0 differs only in the rollout layout."""
    default = build_config("ppo", "DHC-Tracking-v1", "pid", "randomized", 0)
    (label_old, old), (label_new, new) = RECIPES
    assert new == {} and "default" in label_new
    assert default["n_envs"] * default["model"]["n_steps"] == old["n_envs"] * old["model"]["n_steps"] == 4096
    assert f"{default['n_envs']} envs x {default['model']['n_steps']} steps" in label_new
    assert f"{old['n_envs']} envs x {old['model']['n_steps']} steps" in label_old


@pytest.mark.parametrize("vec", ["native", "dummy"])
def test_time_train_runs_dhc_bench_train_and_reports_its_steps(one_torch_thread, vec):
    out = time_train({"vec": vec, "n_envs": 2, "model": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}}, 256)
    assert out["steps"] == 256 and out["n_envs"] == 2
    assert out["wall"] >= out["learn"] > 0
    assert out["steps_per_s"] == pytest.approx(out["steps"] / out["learn"])
    # learn() = evaluations + rollouts + updates; the rollouts are clocked, the updates are the rest
    assert out["collect"] > 0 and out["update"] > 0 and out["eval"] > 0
    assert out["collect"] + out["eval"] < out["learn"]
    assert out["collect"] + out["update"] + out["eval"] == pytest.approx(out["learn"], abs=5e-3)
