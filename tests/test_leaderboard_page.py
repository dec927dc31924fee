"""The leaderboard page in a real browser: headless Chromium sorts the table and shows the score chart.

The page has a self-test mode, ``index.html?selftest=sort&col=COLUMN&clicks=N``: its inline script
clicks the header of COLUMN N times and writes the resulting order of agent names into
``<pre id="selftest-result">`` (with the number of chart bars), which ``chromium --dump-dom`` returns.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from dhc_bench.board.entries import load_entries
from dhc_bench.board.render import score_entries
from dhc_bench.reports.leaderboard import render

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "leaderboard" / "entries"
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)

pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="needs Chromium (Debian: apt-get install chromium; .ci/run installs it)"
)


def _shipped(name: str, suite: str = "standard") -> dict:
    for p in sorted(SHIPPED.glob("*.json")):
        data = json.loads(p.read_text())
        if data["name"] == name and data["suite"]["name"] == suite:
            return data
    raise AssertionError(name)


def references(suite_name: str) -> dict:
    return {"pid+ff": _shipped("PID-B + static feed-forward", suite_name)["results"]}


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped entries of the headline suite and a reference row, rendered (without trajectory plots)."""
    root = tmp_path_factory.mktemp("board")
    (root / "entries").mkdir()
    for p in sorted(SHIPPED.glob("*.json")):  # the headline suite's ranked rows: one table, one chart
        data = json.loads(p.read_text())
        if data["suite"]["name"] == "standard" and data.get("ranked", True):
            shutil.copy(p, root / "entries" / p.name)
    oracle = {**_shipped("adaptive LuGre"), "name": "oracle <b>row</b>", "agents": ["oracle"], "ranked": False}
    (root / "entries" / "oracle.json").write_text(json.dumps(oracle))
    render(root, plots=False, references=references)
    return root / "index.html"


def chromium(*args: str, tmp: Path) -> str:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", f"--user-data-dir={tmp}"]
    env = dict(os.environ, HOME=str(tmp))
    # the limit is a hang guard, not a speed bound
    out = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=1800, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def selftest(page: Path, tmp: Path, col: str, clicks: int) -> tuple[list[str], int]:
    dom = chromium("--dump-dom", f"{page.as_uri()}?selftest=sort&col={col}&clicks={clicks}", tmp=tmp)
    m = re.search(r'<pre id="selftest-result" data-bars="(\d+)">(.*?)</pre>', dom, re.S)
    assert m, dom[-2000:]
    return json.loads(html.unescape(m.group(2))), int(m.group(1))


def test_clicking_headers_sorts_the_table(page, tmp_path):
    entries, _ = load_entries(page.parent)
    scored, errors = score_entries(entries, references)
    assert not errors
    iqm = {s.entry["name"]: round(s.iqm, 1) for s in scored if s.status != "reference"}  # the main table
    got, bars = selftest(page, tmp_path, "score", 1)
    assert sorted(got) == sorted(iqm) and [iqm[n] for n in got] == sorted(iqm.values())
    got, _ = selftest(page, tmp_path, "score", 2)
    assert sorted(got) == sorted(iqm) and [iqm[n] for n in got] == sorted(iqm.values(), reverse=True)
    got, _ = selftest(page, tmp_path, "name", 1)
    assert got == sorted(iqm, key=str.lower)
    # the chart: one bar per entry (ranked, provisional and reference rows)
    assert bars == len(scored) == len(entries) == len(iqm) + 1


def test_the_interval_column_sorts_by_its_lower_bound(page, tmp_path):
    """A click on the 95 % CI header orders rows by the interval's lower bound (not its width), as its tooltip says."""
    entries, _ = load_entries(page.parent)
    scored, _ = score_entries(entries, references)
    lo = {s.entry["name"]: s.scores["overall"]["ci"][0] for s in scored if s.status != "reference"}
    width = {s.entry["name"]: s.scores["overall"]["ci"][1] - s.scores["overall"]["ci"][0] for s in scored}
    got, _ = selftest(page, tmp_path, "ci", 1)
    assert sorted(got) == sorted(lo) and [lo[n] for n in got] == sorted(lo.values())
    assert [width[n] for n in got] != sorted(width[n] for n in got)  # the shipped rows tell the two orders apart
    got, _ = selftest(page, tmp_path, "ci", 2)
    assert [lo[n] for n in got] == sorted(lo.values(), reverse=True)
    assert re.search(r'<th data-col="ci" title="[^"]*sorts by its lower bound', page.read_text())


def test_page_renders_the_chart_and_a_screenshot(page, tmp_path):
    dom = chromium("--dump-dom", page.as_uri(), tmp=tmp_path)
    assert dom.count("<svg") == 1 and dom.count('<rect class="bar') == len(load_entries(page.parent)[0])
    assert "oracle &lt;b&gt;row&lt;/b&gt;" in dom and "<b>row</b>" not in dom
    assert "Reference rows (not ranked)" in dom and 'id="refs-0"' in dom
    shot = tmp_path / "page.png"
    chromium(f"--screenshot={shot}", "--window-size=1300,1600", page.as_uri(), tmp=tmp_path)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
