"""The board lists the learned specs trained but not shipped, with their safety reports' numbers."""

from __future__ import annotations

import json
from pathlib import Path

from dhc_bench.board.render import render_html, render_markdown
from dhc_bench.board.verdicts import unshipped_verdicts, verdict_rows

ZOO = Path(__file__).resolve().parent.parent / "agents" / "zoo"


def _report(shipped: bool, failures: dict[str, list[str]]) -> dict:
    val = {"suite": {"suite": "validation", "hash": "x"}}
    val.update(
        {k: {"rule": "v2", "ok": not f, "failures": f, "worst": {}, "terminated": 0} for k, f in failures.items()}
    )
    return {"shipped": shipped, "rule": "v2", "authority": None, "validation": val, "heldout": None}


def test_unshipped_reports_are_read_with_their_counts_and_worst_cells(tmp_path: Path) -> None:
    (tmp_path / "bad-v2.safety.json").write_text(
        json.dumps(
            _report(
                False,
                {
                    "1": [
                        "seed 0: ramp iae on face_ps seed 0 is 5.08x the base's (hard limit 1.5)",
                        "seed 3: triangle iae is 1.02x the base's (limit 1.011)",
                        "seed 1: step iae on box_stiff seed 0 is 36x the base's (hard limit 1.5)",
                    ],
                    "0.25": ["seed 9: triangle iae is 1.02x the base's (limit 1.011)"],
                },
            )
        )
    )
    (tmp_path / "good-v2.safety.json").write_text(json.dumps(_report(True, {"1": []})))
    (tmp_path / "broken.safety.json").write_text("{not json")
    (v,) = unshipped_verdicts(tmp_path)
    assert v["spec"] == "bad-v2" and v["rule"] == "v2" and v["suite"] == "validation"
    assert [(f["factor"], f["failures"], f["cells"], f["worst_cell"]) for f in v["factors"]] == [
        ("1", 3, 2, 36.0),
        ("0.25", 1, 0, None),
    ]
    assert verdict_rows([v]) == [("bad-v2", "v2", "1: 3 · 0.25: 1", "1: 36x · 0.25: –")]
    assert unshipped_verdicts(tmp_path / "missing") == []


def test_the_shipped_zoo_lists_the_v2_residuals_that_failed() -> None:
    specs = {v["spec"]: v for v in unshipped_verdicts(ZOO)}
    assert {"ppo-residual-pidff-v2", "ppo-residual-pidff-gated-v2", "ppo-residual-servo-tuned-v2"} <= set(specs)
    assert {"sac-residual-pidff-gated-v2", "ppo-residual-pidff-gated-tuned"} <= set(specs)  # docs section 13
    assert "ppo-residual-pid-v1" not in specs  # shipped: it has entries instead
    gated = {f["factor"]: f["failures"] for f in specs["ppo-residual-pidff-gated-v2"]["factors"]}
    report = json.loads((ZOO / "ppo-residual-pidff-gated-v2.safety.json").read_text())
    assert gated == {k: len(r["failures"]) for k, r in report["validation"].items() if k != "suite"}


def test_both_pages_carry_the_section_only_when_there_are_verdicts(tmp_path: Path) -> None:
    verdicts = unshipped_verdicts(ZOO)
    md = render_markdown([], [], [], verdicts=verdicts)
    assert "## learned specs not shipped (the safety rule failed)" in md
    assert "| ppo-residual-pidff-gated-v2 | v2 |" in md
    html = render_html([], [], [], tmp_path, [], verdicts=verdicts)
    assert 'id="not-shipped"' in html and "ppo-residual-pidff-gated-v2" in html
    assert "not shipped" not in render_markdown([], [], [])
    assert 'id="not-shipped"' not in render_html([], [], [], tmp_path, [])
