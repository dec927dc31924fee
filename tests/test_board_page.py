"""The leaderboard pages as a new user reads them: suite order, the interval column, reproduce commands, links, plots.

Each test is a reproducer of a finding of the page's review: the headline suite came last, the
95 % CI column sorted by interval width, no entry showed its reproduce command or commit, the
demo's copy linked agent folders it does not hold, and the trajectory plots ran v1 agents on the
v0 plants with repeated names and reused colours.
"""

from __future__ import annotations

import html
import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import (
    CI_SORT_TIP,
    HEADLINE_SUITE,
    SUITE_ORDER,
    reproduce_command,
    score_entries,
    suite_order,
)
from dhc_bench.cli import build_parser
from dhc_bench.reports import leaderboard as lb
from dhc_bench.reports.demo import copy_board

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard"
URL = "https://example.org/dhc-bench"


def _shipped(name: str, suite: str) -> dict:
    for p in sorted((SHIPPED / "entries").glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(f"no shipped entry {name!r} on {suite!r}")


def references(suite: str) -> dict:
    """The zero's rows, from the suite's shipped entry of it (pid+ff; pid+ff:tuned on v2), as the board keys them."""
    zero = "PID-B + static feed-forward, tuned" if suite.endswith("-v2") else "PID-B + static feed-forward"
    return {"pid+ff": _shipped(zero, suite)["results"]}


#: A few shipped entries on every suite: built-in controllers and a learned entry of 10 saved agents.
PICKED = [
    ("PID-B + static feed-forward, tuned", "standard-v2"),
    ("PID-B", "standard-v2"),
    ("PID-B + static feed-forward", "standard"),
    ("PID-B + static feed-forward", "heldout"),
    ("PID-B + static feed-forward", "paper"),
    ("PID-B", "standard"),
    ("PID-B", "heldout"),
    ("PID-B", "paper"),
    ("ppo-residual-pid-v1", "standard"),
    ("PPO residual on PID-B", "paper"),
]


@pytest.fixture(scope="module")
def copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo's copy of the shipped board (entries and SUBMITTING.md, no agent folders), picked entries only."""
    src = tmp_path_factory.mktemp("src") / "leaderboard"
    (src / "entries").mkdir(parents=True)
    shutil.copy(SHIPPED / "SUBMITTING.md", src / "SUBMITTING.md")
    for i, (name, suite) in enumerate(PICKED):
        (src / "entries" / f"e{i}.json").write_text(json.dumps(_shipped(name, suite)))
    board = copy_board(src, tmp_path_factory.mktemp("out") / "leaderboard")
    lb.render(board, plots=False, references=references, attribution="off")
    return board


def _order_in(text: str, needles: list[str]) -> list[int]:
    return [text.index(n) for n in needles]


def test_the_headline_suite_comes_first_then_the_stated_order(copy):
    assert SUITE_ORDER == ("standard-v2", "heldout-v2", "standard", "heldout", "paper")
    assert HEADLINE_SUITE == "standard-v2"
    everything = [*SUITE_ORDER, "paper", "zeta", "heldout", "alpha", "standard"]
    assert suite_order(everything) == [*SUITE_ORDER, "alpha", "zeta"]
    assert suite_order(["paper", "zeta", "heldout", "standard"]) == ["standard", "heldout", "paper", "zeta"]
    scored, _ = score_entries(load_entries(copy)[0], references, progress=False)
    shown = ["standard-v2", "standard", "heldout", "paper"]  # the suites of the picked entries, in SUITE_ORDER
    assert list(dict.fromkeys(s.entry["suite"]["name"] for s in scored)) == shown
    md = (copy / "README.md").read_text()
    heads = re.findall(r"^## suite (\S+)", md, re.M)
    assert heads == shown
    assert "Suites, in this order (the headline first):" in md
    assert "1. standard-v2: the headline ranking (benchmark v2)" in md
    for i, v1 in enumerate(("standard", "heldout", "paper"), 2):
        assert f"{i}. {v1}: v{0 if v1 == 'paper' else 1}, kept readable" in md
    page = (copy / "index.html").read_text()
    assert re.findall(r'<section class="suite" id="suite-([\w-]+)"', page) == shown
    listed = re.search(r'<ol id="suite-order">(.*?)</ol>', page, re.S)
    assert listed and re.findall(r'href="#suite-([\w-]+)"', listed.group(1)) == shown


def test_the_interval_column_sorts_by_its_lower_bound_and_says_so(copy):
    page = (copy / "index.html").read_text()
    scored, _ = score_entries(load_entries(copy)[0], references, progress=False)
    head = re.search(r'<th data-col="ci" title="([^"]*)">', page)
    assert head and "lower bound" in head.group(1) and "not by its width" in head.group(1)
    assert head.group(1) == html.escape(CI_SORT_TIP, quote=True)
    table = re.search(r'<table class="sortable" id="board-0">(.*?)</table>', page, re.S).group(1)
    cols = re.findall(r'<th data-col="(\w+)"', table)
    k = cols.index("ci")
    standard = {  # the first table is the headline suite's
        s.entry["name"]: s for s in scored if s.entry["suite"]["name"] == HEADLINE_SUITE and s.status != "reference"
    }
    rows = re.findall(r'<tr class="\w+" data-name="([^"]*)">(.*?)</tr>', table, re.S)
    assert len(rows) == len(standard) >= 2
    for name, cells in rows:
        td = re.findall(r"<td[^>]*>", cells)[k]
        lo = standard[name].scores["overall"]["ci"][0]
        assert float(re.search(r'data-sort="([^"]+)"', td).group(1)) == pytest.approx(lo, rel=1e-5, abs=1e-9)


def test_every_entry_shows_its_reproduce_command_and_commit(copy, tmp_path):
    entries = load_entries(copy)[0]
    md, page = (copy / "README.md").read_text(), (copy / "index.html").read_text()
    parser = build_parser()
    for le in entries:
        e = le.entry
        cmd = reproduce_command(e)
        args = parser.parse_args(shlex.split(cmd)[1:])  # the command is one dhc-bench understands
        agents = args.agent if not args.seeds_of else args.seeds_of
        assert (args.command, agents, args.suite, args.name) == ("evaluate", e["agents"], e["suite"]["name"], e["name"])
        assert bool(args.seeds_of) == (len(e["agents"]) > 1)
        assert "<code>" + html.escape(cmd, quote=True) + "</code>" in page
        verify = f"dhc-bench leaderboard verify leaderboard/entries/{le.path.name}"
        assert verify in page and verify in md
        assert e["provenance"]["code_version"] in md
    assert md.count("<code>dhc-bench evaluate ") == len(entries)
    assert "/commit/" not in page and "/commit/" not in md  # no repository configured: plain hashes
    # with a repository URL, every entry's commit is a link, in the table and in the Markdown
    board = copy_board(copy, tmp_path / "leaderboard")
    lb.render(board, plots=False, references=references, attribution="off", repo_url=URL)
    md, page = (board / "README.md").read_text(), (board / "index.html").read_text()
    for le in entries:
        commit = le.entry["provenance"]["code_version"].removesuffix("-dirty")
        assert f'<a href="{URL}/commit/{commit}">' in page
        assert f"]({URL}/commit/{commit})" in md
    table = re.search(r'<table class="sortable" id="board-0">(.*?)</table>', page, re.S).group(1)
    assert table.count(f'href="{URL}/commit/') == table.count("<tr class=")


def _relative_links(text: str, markdown: bool) -> list[str]:
    links = re.findall(r'(?:href|src)="([^"]+)"', text)
    if markdown:
        links += re.findall(r"\]\(([^)\s]+)\)", text)
    return [u for u in links if not re.match(r"^(?:[a-z]+:|#)", u)]


def test_the_copy_links_only_what_it_holds(copy, tmp_path):
    from urllib.parse import unquote

    for name, md in (("index.html", False), ("README.md", True)):
        links = _relative_links((copy / name).read_text(), md)
        assert links, name
        missing = [u for u in links if not (copy / unquote(u)).exists()]
        assert not missing, f"{name} links to what the copy does not hold: {missing}"
    page = (copy / "index.html").read_text()
    assert "<code>agents/zoo/ppo-residual-pid-v1_s0</code>" in page  # named, not linked
    assert 'href="../agents/' not in page
    # where the agent folders are beside the board (the repository's layout), they are linked
    repo = tmp_path / "repo"
    (repo / "agents" / "zoo" / "ppo-residual-pid-v1_s0").mkdir(parents=True)
    board = copy_board(copy, repo / "leaderboard")
    lb.render(board, plots=False, references=references, attribution="off")
    page = (board / "index.html").read_text()
    assert '<a href="../agents/zoo/ppo-residual-pid-v1_s0"><code>agents/zoo/ppo-residual-pid-v1_s0</code></a>' in page
    assert 'href="../agents/zoo/ppo-residual-pid-v1_s1"' not in page  # not there: not linked


def test_trajectory_plots_run_each_agent_on_its_suites_plant(copy, monkeypatch, tmp_path):
    scored, _ = score_entries(load_entries(copy)[0], references, progress=False)
    groups = lb.plot_groups(scored)
    v2 = ["DHC-Ramp-v1", "DHC-Triangle-v1", "DHC-MicroStep-v1"]  # the headline's tasks, in task order
    v1 = ["DHC-Step-v1"]  # the v1 ramp and triangle are standard-v2's IDs too
    v0 = ["DHC-Step-v0", "DHC-Ramp-v0", "DHC-Triangle-v0"]
    assert list(groups) == v2 + v1 + v0  # the headline suite's tasks first
    for env_id, group in groups.items():
        keys = [k for k, _, _ in group]
        names = [n for _, n, _ in group]
        assert len(set(keys)) == len(keys) and len(set(names)) == len(names)  # each agent once, one name
        for _, _, s in group:
            assert env_id in {r["env_id"] for r in s.entry["results"]}  # the plant of the entry's suite
    assert "agents/zoo/ppo-residual-pid-v1_s0" in [k for k, _, _ in groups["DHC-Step-v1"]]
    assert "agents/zoo/ppo-residual-pid-v1_s0" not in [k for k, _, _ in groups["DHC-Step-v0"]]
    assert "agents/zoo/ppo_pid_s0" in [k for k, _, _ in groups["DHC-Step-v0"]]
    # an agent on two plants keeps its name and colour; two agents never share a colour
    name = {(k, n) for g in groups.values() for k, n, _ in g}
    assert len({k for k, _ in name}) == len(name)
    colours = lb.agent_colours([k for g in groups.values() for k, _, _ in g])
    assert len(set(colours.values())) == len(colours)
    # the episodes run: each agent on the IDs of its group, nothing else
    ran: list[tuple[str, str]] = []

    def fake_rollout(factory, env_id, seed=0, **kw):
        ran.append((factory.args[0], env_id))
        raise RuntimeError("not run in this test")

    monkeypatch.setattr(lb, "rollout", fake_rollout)
    paths = lb.plot_tasks(scored, tmp_path / "plots")
    assert [p.name for p in paths] == [f"{i}.png" for i in v2 + v1 + v0]
    expected = [(k, env_id) for env_id, g in groups.items() for k, _, _ in g]
    assert [(Path(spec).name, env_id) for spec, env_id in ran] == [(Path(k).name, e) for k, e in expected]
    (tmp_path / "plots" / "step.png").write_bytes(b"old layout")
    lb.plot_tasks(scored[:1], tmp_path / "plots")
    assert sorted(p.name for p in (tmp_path / "plots").glob("*.png")) == sorted(f"{i}.png" for i in v2)


def test_the_pages_mark_the_pairs_the_sensitivity_command_finds(tmp_path, monkeypatch):
    """Shipped ``standard-v2`` entries that flip under the linear ratio: marked and listed as the command says."""
    import dhc_bench.board.submission as submission
    from dhc_bench.board.render import SCALE_VARIANTS_TEXT, flip_sentence
    from dhc_bench.board.sensitivity import sensitivity_report

    picked = [("PID-B + static feed-forward, tuned", "standard-v2"), ("adaptive LuGre", "standard-v2")]
    picked += [("PID-B", "standard-v2"), ("PID-B + static feed-forward", "standard")]
    (tmp_path / "entries").mkdir()
    for i, (name, suite) in enumerate(picked):
        (tmp_path / "entries" / f"e{i}.json").write_text(json.dumps(_shipped(name, suite)))
    lb.render(tmp_path, plots=False, references=references, attribution="off")
    md, page = (tmp_path / "README.md").read_text(), (tmp_path / "index.html").read_text()
    monkeypatch.setattr(submission, "trusted_references", references)  # the command on the same reference rows
    report = sensitivity_report(tmp_path)
    v2 = report["standard-v2"]["flips"]
    assert [(f["a"], f["b"], f["variant"], f["disjoint"]) for f in v2] == [
        ("PID-B + static feed-forward, tuned", "adaptive LuGre", "linear ratio", True)
    ]
    assert report["standard"]["flips"] == []
    for suite, rep in report.items():
        section = md.split(f"## suite {suite} ")[1].split("\n## ")[0]
        listed = re.search(rf'<ul class="flips" data-suite="{suite}">(.*?)</ul>', page, re.S).group(1)
        assert "### scale sensitivity (ranked entries)" in section and SCALE_VARIANTS_TEXT in html.unescape(page)
        if not rep["flips"]:
            assert "- no pair of ranked entries changes order under any variant" in section
        assert listed.count("<li") == max(1, len(rep["flips"]))
        for f in rep["flips"]:
            assert f"- {flip_sentence(f, strong=lambda t: f'**{t}**')}" in section
            assert f"{flip_sentence(f, strong=lambda t: f'<strong>{t}</strong>')}</li>" in listed
            for me, other in ((f["a"], f["b"]), (f["b"], f["a"])):
                mark = f"\u21c5 linear ratio: flips with {other} (disjoint)"
                assert re.search(rf"^\| \d+ \| {re.escape(me)} \|.*\| {re.escape(mark)} \|$", section, re.M)
                tr = re.search(rf'<tr class="ranked" data-name="{re.escape(me)}">(.*?)</tr>', page, re.S).group(1)
                assert f'<td class="flip">{html.escape(mark, quote=True)}</td>' in tr
    pidb = re.search(r'<tr class="ranked" data-name="PID-B">(.*?)</tr>', page, re.S).group(1)
    assert pidb.endswith("<td>–</td>")  # ranked, in no flip
