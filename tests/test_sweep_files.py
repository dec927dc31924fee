"""Every sweep file shipped in train/sweeps/ loads and plans: its runs are valid configurations.

The tuning space files beside them (``tune_*.yml``, read by ``dhc-bench tune``) are tested in
tests/test_tune.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dhc_bench.train.sweep_plan import load_sweep, plan_runs

SWEEPS = sorted(
    p
    for p in (Path(__file__).resolve().parent.parent / "train" / "sweeps").glob("*.yml")
    if not p.name.startswith("tune_")
)


def test_there_are_sweep_files() -> None:
    assert len(SWEEPS) >= 3


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.name)
def test_shipped_sweep_file_plans(path: Path, tmp_path: Path) -> None:
    sweep = load_sweep(path)
    plans = plan_runs(sweep, tmp_path)
    assert plans, f"{path.name} plans no run"
    assert len({p.run_dir for p in plans}) == len(plans)  # no two runs share a folder


def test_the_gated_specs_carry_their_gate_and_rate_price(tmp_path: Path) -> None:
    path = next(p for p in SWEEPS if p.name == "agents_v2_gated.yml")
    plans = plan_runs(load_sweep(path), tmp_path)
    gates = {(p.spec, p.cfg["residual"]["error_gate"], p.cfg["residual"]["rate_penalty"]) for p in plans}
    assert gates == {
        ("ppo-residual-pidff-gated-v2", 1e-6, 30.0),
        ("ppo-residual-pidff-gated2-v2", 2e-6, 100.0),
        ("ppo-residual-servo-tuned-gated-v2", 1e-6, 30.0),
    }
    bases = {p.spec: p.cfg["base"] for p in plans}
    assert bases["ppo-residual-servo-tuned-gated-v2"] == "adaptive:v1:tuned" and len(plans) == 30
