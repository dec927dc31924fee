"""Tests of the diagnostic suites (frictionless, exact sensing) and the friction and sensing attribution."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import gymnasium as gym
import pytest

import dhc_env
from dhc_bench.agents.registry import make_agent
from dhc_bench.board import attribution as A
from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import render_html, render_markdown, score_entries
from dhc_bench.board.submission import score_results
from dhc_bench.eval.scores import COST_COMPONENTS, rank_status
from dhc_bench.eval.suite import DIAGNOSTICS, SUITES, CellResult, diagnostic_suite, run_cell

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
#: ``standard``'s hash at package 0.1.0 (the diagnostic suites must not move it).
STANDARD_HASH = "8dbeea18da79f1ea"


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every test reads and writes a cache of its own."""
    monkeypatch.setenv("DHC_BENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(A, "_MEMO", {})


# ----- the suites ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(DIAGNOSTICS))
def test_diagnostic_suites_repeat_standard_and_differ_only_where_they_should(kind):
    std, diag = SUITES["standard"], SUITES[f"standard-{kind}"]
    assert std.hash == STANDARD_HASH and std.ranked
    assert diag.cells() == std.cells() and len(diag.cells()) == 39
    assert diag.hash != std.hash and not diag.ranked and diag.diagnostic_of == "standard"
    a, b = std.definition(), diag.definition()
    changed = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    assert changed == {"name", "version", "env_kwargs", "diagnostic_of"}
    assert b["env_kwargs"] == DIAGNOSTICS[kind] and b["name"] == f"standard-{kind}"
    for c in std.cells():
        assert diag.env_kwargs_for(c) == {**std.env_kwargs_for(c), **DIAGNOSTICS[kind]}
    assert diagnostic_suite("standard", kind).hash == diag.hash  # deterministic
    assert len({s.hash for s in SUITES.values()}) == len(SUITES)


def test_diagnostic_suite_refuses_bad_input():
    with pytest.raises(ValueError, match=r"unknown diagnostic kind 'dry'; allowed: \['exact', 'frictionless'\]"):
        diagnostic_suite("standard", "dry")
    with pytest.raises(ValueError, match="already a diagnostic of 'standard'"):
        diagnostic_suite("standard-exact", "frictionless")


def test_frictionless_cells_tell_controllers_the_frictionless_catalogue():
    std, fr = SUITES["standard"], SUITES["standard-frictionless"]
    for cell in (fr.cells()[0], next(c for c in fr.cells() if c.scenario == "random")):
        env = gym.make(cell.env_id, **fr.env_kwargs_for(cell))
        u = env.unwrapped
        for f in (u.friction, u.nominal.friction):
            assert (f.Fc, f.Fs, f.sigma0, f.sigma1) == (0.0, 0.0, 0.0, 0.0)
            assert f.sigma2 == dhc_env.LuGreParams().sigma2  # viscous friction kept
        assert u.nominal.friction == u.friction and u.nominal.delay == 1 and not u.nominal.sensing.is_ideal
        for spec in ("pid+ff", "adaptive:v1", "lqg", "arc", "oracle"):
            model = getattr(make_agent(spec, env), "model", None)
            if model is not None:
                assert model.friction == u.nominal.friction, spec
        ref = gym.make(cell.env_id, **std.env_kwargs_for(cell)).unwrapped
        assert ref.nominal.friction.Fc == 400.0 and ref.friction.Fc == 400.0  # standard unchanged
    # the drift scales the zeroed fields to zero and still drifts the viscous term
    wear = next(c for c in fr.cells() if c.scenario == "wear")
    env = gym.make(wear.env_id, **fr.env_kwargs_for(wear))
    env.reset(seed=wear.seed)
    _, _, _, _, info = env.step(env.action_space.sample() * 0)
    assert info["friction"]["Fc"] == info["friction"]["sigma0"] == 0.0
    assert info["friction"]["sigma2"] == pytest.approx(1.5 * 2000.0)


def test_exact_cells_are_exact_and_say_so():
    ex = SUITES["standard-exact"]
    cell = ex.cells()[0]
    assert cell.env_id == "DHC-Step-v1" and cell.scenario == "none"
    u = gym.make(cell.env_id, **ex.env_kwargs_for(cell)).unwrapped
    assert u.sensing.is_ideal and u.delay == (0, 0)
    assert u.nominal.sensing.is_ideal and u.nominal.delay == 0 and u.nominal.friction.Fc == 400.0
    # exact signals without delay on the v1 cell are the v0 plant: PID-B's regression number
    assert run_cell("pid:B", ex, cell).metrics["iae"] == 3.4529986063139135e-05


# ----- the numbers --------------------------------------------------------------------------------
#: (env ID, task, scenario, seed) of the constructed rows: a deterministic cell and three random ones per task.
CELLS = [
    (f"DHC-{t}-v1", t.lower(), s, seed)
    for t in ("Step", "Ramp", "Triangle")
    for s, seed in [("none", 0), ("random", 0), ("random", 1), ("random", 2)]
]


def _rows(factor: float, base: float, terminated: bool = False) -> list[dict]:
    """Rows whose every cost is ``factor`` x ``base`` x its floor."""
    return [
        {
            "env_id": e,
            "task": t,
            "scenario": s,
            "seed": seed,
            "metrics": {"iae": 1e-6, **{c.key: factor * base * c.floor for c in COST_COMPONENTS[t]}},
            "terminated": terminated,
            "agent_index": 0,
        }
        for e, t, s, seed in CELLS
    ]


def test_perfect_score_is_computed_from_the_floors():
    assert A.perfect_score(_rows(1.0, 16.0)) == pytest.approx(100.0)  # room everywhere: 100
    # the base at twice the floor everywhere: every cost capped, 100 log 2 / log 4 = 50
    assert A.perfect_score(_rows(1.0, 2.0)) == pytest.approx(50.0)
    rows = A.perfect_rows(_rows(1.0, 16.0))
    assert all(r["metrics"][c.key] == c.floor for r in rows for c in COST_COMPONENTS[r["task"]])


def test_shares_on_a_constructed_case():
    base = _rows(1.0, 16.0)  # 16 floors on every cost: P = 100
    agent = _rows(4.0, 16.0)  # 4x the base on every cost: S = -100 log 4 / log 100
    frictionless = _rows(1.0, 16.0)  # as the base: 0
    exact = _rows(1.0 / 16.0, 16.0)  # at the floor: 100
    a = A.attribution_from_rows("x", agent, {"frictionless": frictionless, "exact": exact}, base)
    s = -100.0 * math.log(4.0) / math.log(100.0)
    assert a.score["iqm"] == pytest.approx(s) == pytest.approx(score_results(agent, {"pid+ff": base})["overall"]["iqm"])
    assert a.perfect == pytest.approx(100.0)
    assert a.diagnostics["frictionless"]["iqm"] == pytest.approx(0.0)  # type: ignore[index]
    assert a.friction_share == pytest.approx((0.0 - s) / (100.0 - s))  # 23 %
    assert a.sensing_share == pytest.approx(1.0)
    assert a.diagnostics["exact"]["terminated"] == 0 and a.diagnostics["exact"]["episodes"] == len(CELLS)  # type: ignore[index]
    # a diagnostic that terminates everywhere scores -100: a negative share
    worse = A.attribution_from_rows("x", agent, {"frictionless": _rows(1.0, 16.0, True), "exact": None}, base)
    assert worse.friction_share == pytest.approx((-100.0 - s) / (100.0 - s)) and worse.friction_share < 0
    assert worse.sensing_share is None and worse.diagnostics["exact"] is None
    assert worse.diagnostics["frictionless"]["terminated"] == len(CELLS)  # type: ignore[index]
    # the definition itself
    assert A.share(-40.0, 10.0, 60.0) == pytest.approx(0.5)
    assert A.share(-40.0, None, 60.0) is None and A.share(60.0, 60.0, 60.0) is None


# ----- the cache ----------------------------------------------------------------------------------
def test_diagnostic_rows_run_once_and_are_read_back(monkeypatch):
    calls = []

    def fake_run_suite(spec, suite, workers=None, progress=True, cells=None):
        calls.append((spec, suite.name))
        return [CellResult(c.env_id, c.task, c.scenario, c.seed, {"iae": 1.0}, -1.0, False) for c in suite.cells()]

    monkeypatch.setattr(A, "run_suite", fake_run_suite)
    suite = SUITES["standard-frictionless"]
    assert A.diagnostic_rows("pid:B", suite, run=False) is None and not calls
    rows = A.diagnostic_rows("pid:B", suite)
    assert calls == [("pid:B", "standard-frictionless")] and len(rows) == 39
    monkeypatch.setattr(A, "_MEMO", {})  # a new process: from disk
    assert A.diagnostic_rows("pid:B", suite, run=False) == rows and len(calls) == 1
    assert A.diagnostic_rows("pid:A", suite, run=False) is None  # keyed by the agent
    assert A.diagnostic_rows("pid:B", SUITES["standard-exact"], run=False) is None  # and by the suite
    assert A.agent_key("pid:B") == "registered:pid:B" and A.agent_key("pkg.mod:Cls") is None


# ----- the board ----------------------------------------------------------------------------------
def _shipped(name: str, suite: str = "standard") -> Path:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return p
    raise AssertionError(name)


def _references(suite_name: str) -> dict:
    return {"pid+ff": json.loads(_shipped("PID-B + static feed-forward", suite_name).read_text())["results"]}


def test_entries_on_a_diagnostic_suite_are_never_ranked():
    e = json.loads(_shipped("PID-B").read_text())
    assert rank_status(e) == (True, "")
    for kind in DIAGNOSTICS:
        d = SUITES[f"standard-{kind}"]
        e["suite"] = {"name": d.name, "version": d.version, "hash": d.hash}
        assert rank_status(e) == (False, "reference")


def test_board_renders_the_attribution_section(tmp_path):
    (tmp_path / "entries").mkdir()
    for name in ("PID-B", "PID-B + static feed-forward"):
        shutil.copy(_shipped(name), tmp_path / "entries" / _shipped(name).name)
    shutil.copy(_shipped("PID-B", "paper"), tmp_path / "entries" / "paper.json")
    entries, errors = load_entries(tmp_path)
    scored, more = score_entries(entries, _references)
    assert not errors and not more and len(scored) == 3
    # nothing cached and nothing run: every diagnostic is "not measured"
    attr = A.board_attributions(scored, _references, run="none", log=lambda _msg: None)
    std = [s for s in scored if s.entry["suite"]["name"] == "standard"]
    assert set(attr) == {s.path for s in std}  # paper has no diagnostic suites
    for s in std:
        a = attr[s.path]
        assert a.score["iqm"] == pytest.approx(s.iqm) and a.diagnostics == {"frictionless": None, "exact": None}
    md = render_markdown(entries, [], scored, attributions=attr)
    assert md.count("### friction and sensing attribution") == 1 and "not measured" in md
    # with diagnostic rows: the base's own standard rows as its "frictionless" rows score 0, a share of 0 %
    pidff = next(s for s in std if s.entry["agents"] == ["pid+ff"])
    base = _references("standard")["pid+ff"]
    attr[pidff.path] = A.attribution_from_rows(pidff.entry["name"], base, {"frictionless": base}, base)
    assert attr[pidff.path].friction_share == pytest.approx(0.0)
    md = render_markdown(entries, [], scored, attributions=attr)
    section = md.split("### friction and sensing attribution")[1].splitlines()
    line = next(ln for ln in section if ln.startswith("| 1 |") and "static feed" in ln)
    assert "| 0 % |" in line and "not measured" in line and "| 0/39 / – |" in line
    assert f"perfect tracker scoring {A.perfect_score(base):.1f}" in md
    page = render_html(entries, [], [], tmp_path, scored, attributions=attr)
    assert page.count('class="sortable attribution"') == 1 and "Friction and sensing attribution" in page
    assert "friction and sensing attribution" not in render_markdown(entries, [], scored)  # only when given


def test_the_attribution_caption_names_each_suites_own_zero(tmp_path):
    """On ``standard-v2`` the rows are scored against ``pid+ff:tuned`` (``Suite.base``), and the text says so."""
    (tmp_path / "entries").mkdir()
    for suite in ("standard", "standard-v2"):
        shutil.copy(_shipped("PID-B", suite), tmp_path / "entries" / f"pid-b-{suite}.json")
    zero = {"standard": "PID-B + static feed-forward", "standard-v2": "PID-B + static feed-forward, tuned"}

    def refs(suite_name: str) -> dict:  # each suite's zero, kept under the key BASE_SPEC as the board keeps it
        return {"pid+ff": json.loads(_shipped(zero[suite_name], suite_name).read_text())["results"]}

    entries, errors = load_entries(tmp_path)
    scored, more = score_entries(entries, refs, progress=False)
    assert not errors and not more and len(scored) == 2
    attr = A.board_attributions(scored, refs, run="none", log=lambda _msg: None)
    md = render_markdown(entries, [], scored, attributions=attr)
    v2, v1 = md.split("## suite standard-v2 ")[1].split("## suite standard ")
    assert "zero pid+ff:tuned on the real plant" in v2 and "zero pid+ff on" not in v2
    assert "zero pid+ff on the real plant" in v1 and "pid+ff:tuned on the real plant" not in v1
    page = render_html(entries, [], [], tmp_path, scored, attributions=attr)
    assert page.count("the suite&#x27;s zero pid+ff:tuned on the real plant") == 1
    assert page.count("the suite&#x27;s zero pid+ff on the real plant") == 1
    assert page.count(">base pid+ff:tuned</text>") == 1 and page.count(">base pid+ff</text>") == 1  # the charts' 0 line


def test_the_board_reads_a_saved_agents_cached_rows_under_its_spec_relative_to_the_board(tmp_path, monkeypatch):
    """An entry stores saved agents relative to the board (``../agents/zoo/NAME_s0``): the board finds their rows."""
    folder = tmp_path / "repo" / "agents" / "zoo" / "fake_s0"
    shutil.copytree(REPO / "agents" / "zoo" / "ppo-plain-v1_s0", folder)  # a saved agent (32 kB), never run here
    board = tmp_path / "repo" / "leaderboard"
    (board / "entries").mkdir(parents=True)
    e = json.loads(_shipped("PID-B").read_text())
    e["name"], e["agents"], e["kind"] = "saved", ["../agents/zoo/fake_s0"], "rl"
    (board / "entries" / "saved.json").write_text(json.dumps(e))
    monkeypatch.chdir(REPO)  # where the spec does not resolve: only the board's folder makes it a folder
    assert A.agent_key(e["agents"][0]) is None
    key = A.agent_key(str(folder))
    assert key is not None and key.startswith("folder:")
    base = _references("standard")["pid+ff"]
    for suite in A.diagnostics_of("standard").values():  # what `dhc-bench attribution FOLDER` leaves
        path = A._cache_file(suite, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"key": key, "rows": [{**r, "agent_index": 0} for r in base]}))
    entries, errors = load_entries(board)
    scored, more = score_entries(entries, _references, progress=False)
    assert not errors and not more and len(scored) == 1
    attr = A.board_attributions(scored, _references, run="none", log=lambda _msg: None)
    a = attr[scored[0].path]
    assert a.diagnostics["frictionless"] is not None and a.diagnostics["exact"] is not None
    assert a.diagnostics["frictionless"]["iqm"] == pytest.approx(0.0) and a.diagnostics["exact"]["episodes"] == 39
