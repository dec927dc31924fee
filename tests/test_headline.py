"""Tests of the headline figures (reports/headline.py): the board's own scores, forged and hostile entries, curves."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

import dhc_bench.board.submission as submission
from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import score_entries
from dhc_bench.eval import stats
from dhc_bench.eval.scores import BASE_SPEC, aggregate_entry, base_spec, score_cells
from dhc_bench.reports import headline

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
#: Bootstrap resamples in these tests: the IQM does not depend on them, and 2000 cost ~5 s an entry.
N = 100
HOSTILE = "$\\frac{}{}$ **bold** [link](http://x) _under `code` | \\undefined $x^{$\nline"


def shipped_entry(name: str, suite: str) -> dict:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(f"no shipped entry {name!r} on {suite!r}")


#: The shipped entry of each suite zero (``dhc_bench.eval.scores.base_spec``).
ZERO_ENTRY = {"pid+ff": "PID-B + static feed-forward", "pid+ff:tuned": "PID-B + static feed-forward, tuned"}


def references(suite: str) -> dict:
    """The zero's rows, from the suite zero's shipped entry (the zero scores 0 against itself).

    Stored under ``BASE_SPEC``'s key, as :func:`~dhc_bench.board.submission.trusted_references` does.
    """
    return {BASE_SPEC: shipped_entry(ZERO_ENTRY[base_spec(suite)], suite)["results"]}


@pytest.fixture(scope="module", autouse=True)
def fast_scoring():
    """The board's scoring with fewer bootstrap resamples, and a memo of its own."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(submission, "aggregate_entry", functools.partial(aggregate_entry, n_resamples=N))
        mp.setattr(submission, "_SCORE_MEMO", {})
        yield


def scored(root: Path) -> list:
    entries, errors = load_entries(root)
    assert not errors
    out, more = score_entries(entries, references)
    assert not more
    return out


@pytest.fixture(scope="module")
def board(tmp_path_factory) -> tuple[list, dict]:
    """The shipped entries scored by the board, and the headline figures written from them."""
    sc = scored(REPO / "leaderboard")
    return sc, headline.write_headline(sc, tmp_path_factory.mktemp("headline"), n_resamples=N)


def board_with(tmp_path: Path, entries: dict[str, dict]) -> Path:
    (tmp_path / "entries").mkdir(parents=True)
    for fname, e in entries.items():
        (tmp_path / "entries" / fname).write_text(json.dumps(e))
    return tmp_path


def test_figures_are_written_for_every_suite_of_the_shipped_entries(board):
    sc, out = board
    suites = ["standard-v2", "heldout-v2", "standard", "heldout", "paper"]  # the headline first (SUITE_ORDER)
    assert list(out["suites"]) == suites
    names = {p.name for p in out["paths"]}
    for suite in suites:
        assert {f"iqm_{suite}.png", f"profiles_{suite}.png", f"improvement_{suite}.png"} <= names
    assert len(out["paths"]) == 3 * len(suites) and out["curves"] is None  # no training folders given
    assert all(p.stat().st_size > 10_000 for p in out["paths"])
    for suite, data in out["suites"].items():
        group = [s for s in sc if s.entry["suite"]["name"] == suite]
        assert len(data["iqm"]) == len(data["profiles"]["profiles"]) == len(group)


def test_plotted_iqm_is_the_boards_recomputed_score(board):
    sc, out = board
    by_file = {s.path.name: s for s in sc}
    for suite, data in out["suites"].items():
        base = references(suite)[BASE_SPEC]
        for row in data["iqm"]:
            s = by_file[row["file"]]
            assert row["iqm"] == s.iqm and row["ci"] == s.scores["overall"]["ci"]
            # and independently, from the cell scores of eval.scores
            table = stats.ScoreTable.from_rows(s.entry["results"], score_cells(s.entry["results"], base))
            assert row["iqm"] == pytest.approx(stats.iqm(table.matrix()), abs=1e-12)
            assert row["ci"][0] <= row["iqm"] <= row["ci"][1]
            ref = s.status == "reference"
            assert ref == ("not ranked" in row["label"]) == (row["style"][0] == "0.55")
            assert (s.status == "provisional") == ("provisional" in row["label"]) == (not row["style"][2])
    paper = {r["name"]: r["iqm"] for r in out["suites"]["paper"]["iqm"]}
    assert paper["adaptive LuGre"] == pytest.approx(39.4, abs=0.05)  # docs/scoring.md
    assert paper["PID-B + static feed-forward"] == 0.0


def test_improvement_of_learned_entries_is_over_their_base(board):
    sc, out = board
    rows = {r["name"]: r for r in out["suites"]["paper"]["improvement"]}
    assert "PID-B + static feed-forward" not in rows
    assert rows["PPO residual on PID-B"]["against"] == "PID-B"
    assert rows["PPO residual on adaptive LuGre"]["against"] == "adaptive LuGre"
    assert rows["PPO (plain RL)"]["against"] == rows["PID-B"]["against"] == "pid+ff"
    by = {(s.entry["suite"]["name"], s.entry["name"]): s for s in sc}

    def table(name):
        s = by[("paper", name)]
        return stats.ScoreTable.from_rows(s.entry["results"], s.scores["rows"])

    p = stats.probability_of_improvement(table("PPO residual on PID-B").matrix(), table("PID-B").matrix())
    r = rows["PPO residual on PID-B"]
    assert r["value"] == pytest.approx(p) and r["ci"][0] <= p <= r["ci"][1] and 0 <= r["ci"][0] < r["ci"][1] <= 1
    v2 = {r["name"]: r for r in out["suites"]["standard-v2"]["improvement"]}  # its zero is the tuned pid+ff
    assert "PID-B + static feed-forward, tuned" not in v2
    assert v2["PID-B + static feed-forward"]["against"] == v2["PID-B"]["against"] == "pid+ff:tuned"
    for suite, data in out["suites"].items():
        for r in data["improvement"]:
            if r["against"] == base_spec(suite):  # the board's own probability of improvement over the zero
                assert r["value"] == by[(suite, r["name"])].scores["prob_improvement"]["value"]


def test_a_forged_stored_iqm_changes_nothing(tmp_path):
    real = shipped_entry("PID-A", "paper")
    forged = json.loads(json.dumps(real))
    forged["scores"]["overall"]["iqm"] = 999
    forged["scores"]["overall"]["ci"] = [998, 1000]
    root = board_with(tmp_path, {"real.json": real, "forged.json": forged, "base.json": shipped_entry(
        "PID-B + static feed-forward", "paper")})  # fmt: skip
    rows = {r["file"]: r for r in headline.iqm_rows(scored(root), "paper")}
    assert rows["forged.json"]["iqm"] == rows["real.json"]["iqm"] == pytest.approx(-64.71, abs=0.01)
    assert rows["forged.json"]["ci"] == rows["real.json"]["ci"]


def test_hostile_names_are_plotted_literally(tmp_path):
    pida, ppo = shipped_entry("PID-A", "paper"), shipped_entry("PPO residual on PID-B", "paper")
    pidb = shipped_entry("PID-B", "paper")
    root = board_with(
        tmp_path / "board",
        {"a.json": {**pida, "name": HOSTILE}, "b.json": {**pida, "name": "_" + HOSTILE}, "p.json": pidb,
         "r.json": {**ppo, "name": HOSTILE}, "base.json": shipped_entry("PID-B + static feed-forward", "paper")},
    )  # fmt: skip
    out = headline.write_headline(scored(root), tmp_path / "out", n_resamples=N)
    assert len(out["paths"]) == 3 and all(p.stat().st_size > 10_000 for p in out["paths"])
    labels = [r["label"] for r in out["suites"]["paper"]["iqm"]]
    assert all("\n" not in lab and "$" not in lab.replace("\\$", "") for lab in labels)
    assert sum(lab.startswith("\\$/frac{}{}\\$ **bold**") for lab in labels) == 2
    imp = {r["name"]: r for r in out["suites"]["paper"]["improvement"] if r["kind"] == "residual"}
    assert imp[HOSTILE]["against"] == "PID-B"


def write_run(folder: Path, meta: dict[str, str], values: dict[int, tuple[float, float]]) -> Path:
    """A training folder with ``meta`` files and an evaluations.csv of IAE (warmup, wear) per step."""
    folder.mkdir(parents=True)
    for fname, text in meta.items():
        (folder / fname).write_text(text)
    lines = ["timesteps,env_id,scenario,seed,iae,total_reward,terminated"]
    for t, (a, b) in values.items():
        lines += [f"{t},DHC-Tracking-v1,warmup,1000,{a},-1.0,0", f"{t},DHC-Tracking-v1,wear,1000,{b},-1.0,0"]
    (folder / "evaluations.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_learning_curves_give_the_iqm_over_seeds_per_step(tmp_path):
    j0 = {("DHC-Tracking-v1", "warmup", 1000): 2.0, ("DHC-Tracking-v1", "wear", 1000): 4.0}
    agent = json.dumps({"algo": "ppo", "residual": {"base": "pid", "decision_period": 1}})
    ratios = [(1.0, 4.0), (2.0, 3.0), (3.0, 9.0), (40.0, 0.5)]  # run values at step 100: 2.5, 2.5, 6, 20.25
    folders = [
        write_run(tmp_path / f"ppo{i}", {"agent.json": agent} if i == 0 else {"config.yml": "algo: ppo\nbase: pid\n"},
                  {0: (2.0, 4.0), 100: (2.0 * r[0], 4.0 * r[1])})
        for i, r in enumerate(ratios)
    ]  # fmt: skip
    sac = {"run_info.json": json.dumps({"algo": "sac", "base": "none", "decision_period": 2})}
    folders.append(write_run(tmp_path / "sac0", sac, {0: (1.0, 1.0), 50: (1.0, 2.0)}))
    curves = headline.learning_curves(folders, j0, n_resamples=200)
    assert list(curves) == [("ppo", "pid"), ("sac", "none")]
    ppo = curves[("ppo", "pid")]
    assert list(ppo["steps"]) == [0, 100] and list(ppo["n_runs"]) == [4, 4]
    np.testing.assert_allclose(ppo["per_run"][:, 1], [2.5, 2.5, 6.0, 20.25])
    np.testing.assert_allclose(ppo["iqm"], [1.0, st.trim_mean([2.5, 2.5, 6.0, 20.25], 0.25)])
    assert ppo["iqm"][1] == pytest.approx(4.25)
    assert (ppo["ci"][:, 0] <= ppo["iqm"] + 1e-12).all() and (ppo["iqm"] <= ppo["ci"][:, 1] + 1e-12).all()
    sac_c = curves[("sac", "none")]
    assert list(sac_c["steps"]) == [0, 100] and list(sac_c["iqm"]) == [0.375, 0.5]  # decision period 2
    path = headline.plot_learning_curves(curves, tmp_path / "curves.png")
    assert path.stat().st_size > 10_000
    (tmp_path / "nocsv").mkdir()
    (tmp_path / "nocsv" / "config.yml").write_text("algo: ppo\nbase: pid\n")
    with pytest.raises(OSError):
        headline.learning_curves([tmp_path / "sac0", tmp_path / "nocsv"], j0)
    (tmp_path / "bare").mkdir()
    (tmp_path / "bare" / "evaluations.csv").write_text((folders[0] / "evaluations.csv").read_text())
    with pytest.raises(ValueError, match="algorithm and the base"):
        headline.learning_curves([tmp_path / "bare"], j0)


def test_learning_curves_figure_and_board_tell_the_same_story(board, monkeypatch, tmp_path):
    """The curves' line at 1 is pid+ff's IAE on the training cells, labelled so; the zero line drawn is the board's."""
    sc, _ = board
    zoo = REPO / "agents" / "zoo"
    folders = sorted(p for p in zoo.glob("ppo-residual-pid-v1_s*") if (p / "evaluations.csv").is_file())
    assert len(folders) == 10
    curves = headline.learning_curves(folders, lambda env_id, scenario, seed: 4e-5, n_resamples=50)
    points = headline.board_points(curves, sc)
    by_file = {s.path.name: s for s in sc}
    assert [p["suite"] for p in points] == ["standard-v2", "heldout-v2", "standard", "heldout"]  # the headline first
    for p in points:
        s = by_file[p["file"]]
        assert s.entry["name"] == p["name"] == "ppo-residual-pid-v1"
        assert p["iqm"] == s.iqm and p["ci"] == s.scores["overall"]["ci"]
        assert p["zero_spec"] == base_spec(p["suite"])  # pid+ff:tuned on the v2 suites
        base = next(b for b in sc if b.entry["suite"]["name"] == p["suite"] and b.entry["agents"] == [p["zero_spec"]])
        assert p["zero"] == headline.board_zero(sc, p["suite"]) == base.iqm == 0.0
        assert p["iqm"] < p["zero"]  # the board ranks it below its zero on both suites
    figs = []
    save = headline._save
    monkeypatch.setattr(headline, "_save", lambda fig, path: (figs.append(fig), save(fig, path))[1])
    path = headline.plot_learning_curves(curves, tmp_path / "curves.png", points)
    assert path.stat().st_size > 10_000
    curve_ax, board_ax = figs[0].axes
    zero_lines = [ln for ax in (curve_ax, board_ax) for ln in ax.get_lines() if "zero" in ln.get_label()]
    said_zero = [ln for ln in zero_lines if "not the board's zero" not in ln.get_label()]
    assert len(said_zero) == 1 and said_zero[0] in board_ax.get_lines()  # one zero line, on the board's scale
    assert list(said_zero[0].get_xdata()) == [0.0, 0.0]
    assert said_zero[0].get_label() == "pid+ff:tuned / pid+ff = the board's zero (0)"  # v2's zero, then v1's
    one = [ln for ln in curve_ax.get_lines() if list(ln.get_ydata()) == [1.0, 1.0]]
    assert len(one) == 1 and "pid+ff's IAE on these cells" in one[0].get_label()
    assert "IAE only" in curve_ax.get_title() and "DHC-Tracking-v1" in curve_ax.get_title()
    # the board panel draws the board's numbers: each point at the entry's recomputed IQM
    drawn = sorted(float(ln.get_xdata()[0]) for ln in board_ax.get_lines() if ln.get_marker() == "o")
    assert drawn == sorted(p["iqm"] for p in points)
