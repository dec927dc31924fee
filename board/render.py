"""The leaderboard as text: scored and ranked entries, the Markdown table and the self-contained HTML page.

Every score shown is recomputed here from the entries' per-cell metrics against reference results
run by the leaderboard itself (:func:`dhc_bench.board.submission.score_results`,
:func:`~dhc_bench.board.submission.trusted_references`); no stored aggregate is ever read. Entries
are split into

* **ranked** entries, best overall IQM first;
* **provisional** entries: learned agents from fewer than
  :data:`~dhc_bench.board.entries.MIN_TRAINING_SEEDS` training seeds, scored but not ranked;
* **reference rows** (``"ranked": false``), shown apart, never ranked;
* **stale** entries (their suite changed) and **rejected** files, listed with the reason.

Every free text (names, descriptions, file names, error messages) is escaped for its target:
:func:`md_escape` for Markdown, :func:`html.escape` for HTML and SVG. The HTML page needs no
network: inline CSS and JavaScript, the score chart as inline SVG, plots as base64 PNG.
"""

from __future__ import annotations

import base64
import html
import re
import urllib.parse
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dhc_bench.board.entries import EntryError, LoadedEntry
from dhc_bench.board.verdicts import verdict_rows
from dhc_bench.eval.scores import rank_status, training_seed_count
from dhc_bench.eval.sensitivity import VARIANTS
from dhc_env.tasks import board_tasks

if TYPE_CHECKING:
    from dhc_bench.board.attribution import Attribution

__all__ = [
    "HEADLINE_SUITE",
    "SCALE_VARIANTS_TEXT",
    "SUITE_ORDER",
    "ScoredEntry",
    "attribution_rows",
    "columns",
    "flip_marks",
    "flip_sentence",
    "md_escape",
    "ranked",
    "render_html",
    "render_markdown",
    "reproduce_command",
    "scale_marks",
    "score_chart_svg",
    "score_entries",
    "suite_order",
    "table_rows",
    "zero_spec",
]

#: Ranking states of an entry.
STATUSES = ("ranked", "provisional", "reference")
#: Order of the suites on the board and in every figure: the headline suite first (benchmark v2's
#: ``standard-v2``), then its held-out plant mismatch, then the v1 suites and the paper's v0 plant,
#: kept readable; any other suite after them, by name.
SUITE_ORDER: tuple[str, ...] = ("standard-v2", "heldout-v2", "standard", "heldout", "paper")
#: The headline suite: the board's first, the comparison's default (``SUITE_ORDER[0]``).
HEADLINE_SUITE: str = SUITE_ORDER[0]
#: What each suite of :data:`SUITE_ORDER` is, as the pages say it.
SUITE_ROLES: Mapping[str, str] = {
    "standard-v2": "the headline ranking (benchmark v2): the micro-step, ramp and triangle on plant v1, "
    "zero the tuned pid+ff",
    "heldout-v2": "benchmark v2 under plant mismatch, never used for training",
    "standard": "v1, kept readable: the step, ramp and triangle on plant v1, zero pid+ff",
    "heldout": "v1, kept readable: plant v1 under plant mismatch, never used for training",
    "paper": "v0, kept readable: the paper's ideal plant v0",
}


def suite_order(names: Iterable[str]) -> list[str]:
    """The distinct suite names of ``names`` in board order: :data:`SUITE_ORDER` first, then any other by name.

    Parameters
    ----------
    names : iterable of str
        Suite names (repeats allowed).

    Returns
    -------
    list of str
        Each name once, the headline suite ``standard-v2`` first.
    """
    rank = {n: i for i, n in enumerate(SUITE_ORDER)}
    return sorted(set(names), key=lambda n: (rank.get(n, len(rank)), n))


@dataclass
class ScoredEntry:
    """An entry with the scores recomputed from its results, and its place on the board.

    Attributes
    ----------
    loaded : LoadedEntry
        The entry and its file.
    scores : dict
        :func:`~dhc_bench.board.submission.score_results` of its results.
    status : str
        ``"ranked"``, ``"provisional"`` (too few training seeds) or ``"reference"`` (``ranked: false``).
    rank : int or None
        1-based rank among the ranked entries of its suite.
    """

    loaded: LoadedEntry
    scores: dict[str, Any]
    status: str = "ranked"
    rank: int | None = None

    @property
    def entry(self) -> dict[str, Any]:
        """The entry's content."""
        return self.loaded.entry

    @property
    def path(self) -> Path:
        """The entry's file."""
        return self.loaded.path

    @property
    def iqm(self) -> float:
        """Overall score IQM [-]."""
        return float(self.scores["overall"]["iqm"])


def score_entries(
    entries: Iterable[LoadedEntry],
    references: Callable[[str], Mapping[str, Sequence[Mapping[str, Any]]]] | None = None,
    progress: bool = True,
) -> tuple[list[ScoredEntry], list[EntryError]]:
    """Score every current entry from its per-cell metrics and rank them per suite.

    Parameters
    ----------
    entries : iterable of LoadedEntry
        Valid entries; stale ones are skipped (they cannot be scored on today's references).
    references : callable, optional
        ``references(suite_name) -> {BASE_SPEC: rows}`` (the base of scale v1); default
        :func:`~dhc_bench.board.submission.trusted_references` (which says when it runs them).
    progress : bool
        One line per entry on stderr, ``"leaderboard: scoring entry 3/25: <name> ..."`` (a bar on a
        terminal; :func:`dhc_bench.eval.progress.steps`).

    Returns
    -------
    tuple of (list of ScoredEntry, list of EntryError)
        The scored entries, suite after suite in :func:`suite_order` (the headline ``standard-v2``
        first); per suite ranked ones first in rank order, then provisional and reference rows by
        score; and the entries that could not be scored.
    """
    from dhc_bench.board.submission import score_results, trusted_references
    from dhc_bench.eval.progress import note, steps

    get_refs = references or (lambda sname: trusted_references(sname, log=note))
    cache: dict[str, Any] = {}
    scored: list[ScoredEntry] = []
    errors: list[EntryError] = []
    current = [le for le in entries if not le.stale]

    def label(le: LoadedEntry) -> str:
        return f"{le.entry['name']} (suite {le.entry['suite']['name']}, {len(le.entry['results'])} cells)"

    for le in steps(current, "leaderboard: scoring entry", label=label, show=progress):
        sname = le.entry["suite"]["name"]
        try:
            if sname not in cache:
                cache[sname] = get_refs(sname)
            scores = score_results(le.entry["results"], cache[sname])
        except (ValueError, KeyError, TypeError) as exc:
            field_ = exc.field if isinstance(exc, EntryError) else "results"
            errors.append(EntryError(field_, f"cannot be scored ({exc})", le.path))
            continue
        ok, why = rank_status(le.entry)
        scored.append(ScoredEntry(le, scores, "ranked" if ok else why))
    out: list[ScoredEntry] = []
    for sname in suite_order(s.entry["suite"]["name"] for s in scored):
        group = [s for s in scored if s.entry["suite"]["name"] == sname]
        for status in STATUSES:
            part = sorted(
                (s for s in group if s.status == status), key=lambda s: (-s.iqm, s.entry["name"], s.path.name)
            )
            if status == "ranked":
                for i, s in enumerate(part, 1):
                    s.rank = i
            out += part
    return out, errors


def ranked(entries: Iterable[ScoredEntry]) -> list[ScoredEntry]:
    """The ranked entries among ``entries``, best overall score IQM [-] first.

    Parameters
    ----------
    entries : iterable of ScoredEntry
        Scored entries of one suite, of any status.

    Returns
    -------
    list of ScoredEntry
        Those of status ``"ranked"``, by rank, then by overall score IQM [-], higher first.
    """
    return sorted((s for s in entries if s.status == "ranked"), key=lambda s: (s.rank or 0, -s.iqm))


# ----- escaping ---------------------------------------------------------------------------------
_MD_SPECIAL = re.compile(r"([\\`*_\[\]|~])")
_CONTROL = re.compile(r"[\x00-\x1f\x7f\u2028\u2029]+")


def one_line(text: Any, limit: int = 300) -> str:
    """``text`` as one line: control characters and line breaks become spaces, cut at ``limit``.

    Parameters
    ----------
    text : Any
        The text (converted with ``str``).
    limit : int
        Longest result [characters], >= 1. Default 300.

    Returns
    -------
    str
        The text with every run of whitespace and control characters made one space, stripped,
        and cut to ``limit`` characters with a trailing ``…`` when longer.
    """
    s = " ".join(_CONTROL.sub(" ", str(text)).split())
    return s if len(s) <= limit else s[: limit - 1] + "…"


def md_escape(text: Any, limit: int = 300) -> str:
    """Free text made inert in Markdown (tables included): one line, HTML escaped, markup backslashed.

    Parameters
    ----------
    text : Any
        The text (a name, a description, a file name, an error message).
    limit : int
        Longest result before escaping [characters].

    Returns
    -------
    str
        Text that renders literally: ``|``, backticks, brackets, emphasis, HTML and line breaks
        cannot change the page's structure.
    """
    s = html.escape(one_line(text, limit), quote=True)
    return _MD_SPECIAL.sub(r"\\\1", s)


def _h(text: Any, limit: int = 2000) -> str:
    return html.escape(one_line(text, limit), quote=True)


# ----- table data -------------------------------------------------------------------------------
def _fmt_agg(agg: Mapping[str, Any] | None) -> str:
    if agg is None:
        return "–"
    lo, hi = agg["ci"]
    return f"{agg['iqm']:.1f} [{lo:.1f}, {hi:.1f}]"


def _seeds_text(e: Mapping[str, Any]) -> str:
    seeds = sorted({r["seed"] for r in e["results"]})
    n_train = training_seed_count(e)
    learned = e["kind"] != "fixed"
    return f"{len(seeds)} eval" + (f" x {n_train} train" if learned or len(e["agents"]) > 1 else "")


def table_rows(entries: Iterable[ScoredEntry]) -> list[dict[str, str]]:
    """One row of formatted cells per entry, in the given order, keyed as :func:`columns` (and ``file``).

    Parameters
    ----------
    entries : iterable of ScoredEntry
        The entries of one table.

    Returns
    -------
    list of dict of str to str
        Rank (or ``provisional`` / ``reference``), name, kind, score IQM [95 % CI] overall and per
        paper task, counts and provenance, as plain (unescaped) text.
    """
    rows = []
    for s in entries:
        e = s.entry
        pt = s.scores["per_task"]
        rows.append(
            {
                "rank": str(s.rank) if s.rank is not None else s.status,
                "name": e["name"],
                "kind": e["kind"] + (f" on {e['base']}" if e.get("base") else ""),
                "score": _fmt_agg(s.scores["overall"]),
                **{t: _fmt_agg(pt.get(t)) for t in board_tasks()},
                "episodes": str(len(e["results"])),
                "seeds": _seeds_text(e),
                "terminated": str(sum(bool(r["terminated"]) for r in e["results"])),
                "observes": ", ".join(e["observes"]),
                "knows": e["knows"],
                "date": e["provenance"]["date"][:10],
                "file": s.path.name,
            }
        )
    return rows


def columns() -> list[tuple[str, str]]:
    """The table's columns, ``(key of table_rows, header)``: one per board task (:func:`dhc_env.tasks.board_tasks`)."""
    return [
        ("rank", "#"),
        ("name", "agent"),
        ("kind", "kind"),
        ("score", "score IQM [95% CI]"),
        *((t, t) for t in board_tasks()),
        ("episodes", "episodes"),
        ("seeds", "seeds"),
        ("terminated", "terminated"),
        ("observes", "observes"),
        ("knows", "knows"),
        ("date", "date"),
    ]


# ----- friction and sensing attribution ------------------------------------------------------------
#: The attribution table's columns, ``(key of attribution_rows, header)``.
ATTRIBUTION_COLUMNS: tuple[tuple[str, str], ...] = (
    ("rank", "#"),
    ("name", "agent"),
    ("score", "score IQM [95% CI]"),
    ("frictionless", "frictionless"),
    ("exact", "exact sensing"),
    ("friction_share", "friction share"),
    ("sensing_share", "sensing share"),
    ("terminated", "terminated (frictionless / exact)"),
)


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100.0 * x:.0f} %"


def attribution_rows(entries: Iterable[ScoredEntry], attributions: Mapping[Path, Attribution]) -> list[dict[str, str]]:
    """One row of formatted cells per entry that has an attribution, keyed as :data:`ATTRIBUTION_COLUMNS`.

    Parameters
    ----------
    entries : iterable of ScoredEntry
        The entries of one suite, in board order.
    attributions : mapping
        :func:`~dhc_bench.board.attribution.board_attributions`: ``{entry file: Attribution}``.

    Returns
    -------
    list of dict of str to str
        Score IQM [95 % CI] on the suite, on each diagnostic suite (against the base's rows on the
        suite; ``not measured`` where its rows are not available), the friction and sensing shares
        of the gap to the perfect tracker (percent), and the diagnostic episodes that terminated.
    """
    rows = []
    for s in entries:
        a = attributions.get(s.path)
        if a is None:
            continue
        d = a.diagnostics
        rows.append(
            {
                "rank": str(s.rank) if s.rank is not None else s.status,
                "name": s.entry["name"],
                "score": _fmt_agg(a.score),
                "frictionless": "not measured" if d.get("frictionless") is None else _fmt_agg(d["frictionless"]),
                "exact": "not measured" if d.get("exact") is None else _fmt_agg(d["exact"]),
                "friction_share": _pct(a.friction_share),
                "sensing_share": _pct(a.sensing_share),
                "terminated": " / ".join(
                    "–" if d.get(k) is None else f"{d[k]['terminated']}/{d[k]['episodes']}"  # type: ignore[index]
                    for k in ("frictionless", "exact")
                ),
            }
        )
    return rows


def zero_spec(suite: str) -> str:
    """The registered spec of a suite's zero, the entry that scores 0 there.

    Parameters
    ----------
    suite : str
        A suite name.

    Returns
    -------
    str
        :func:`~dhc_bench.eval.scores.base_spec` of the suite (``"pid+ff:tuned"`` on the v2 suites,
        ``"pid+ff"`` on the v1 ones); ``"pid+ff"`` for a name no suite has.
    """
    from dhc_bench.eval.scores import BASE_SPEC, base_spec

    try:
        return base_spec(suite)
    except ValueError:
        return BASE_SPEC


# ----- scale sensitivity ------------------------------------------------------------------------------
#: Where the scale variants are defined (:data:`dhc_bench.eval.sensitivity.VARIANTS`), as the board pages say it.
SCALE_VARIANTS_TEXT = (
    "Scale sensitivity: every entry is rescored from its stored per-cell metrics under the variants of the "
    "headline log-ratio, " + ", ".join(v.name for v in VARIANTS[1:]) + " (defined in docs/scoring.md, section "
    "Sensitivity to the scale, and dhc_bench.eval.sensitivity.VARIANTS), against the same reference rows. "
    "A pair of ranked entries is listed here, and both are marked \u21c5 in the table, when their order under "
    "a variant differs from their order under the headline scale; disjoint: their headline 95 % intervals do "
    "not overlap, so that the order is decided by the scale, not by the data. "
    "dhc-bench leaderboard sensitivity prints the scores under every variant."
)


def flip_marks(report: Mapping[str, Any]) -> dict[str, list[str]]:
    """The mark of each ranked entry of one suite involved in a flip, by entry file name.

    Parameters
    ----------
    report : mapping
        :func:`~dhc_bench.board.sensitivity.suite_sensitivity`'s result for the suite.

    Returns
    -------
    dict of str to list of str
        ``{entry file name: ["⇅ linear ratio: flips with NAME (disjoint)", ...]}``, one item per
        flip the entry is in (``disjoint`` or ``overlapping`` headline intervals), in the order
        of :func:`~dhc_bench.eval.sensitivity.flips`; entries in no flip are absent.
    """
    files = {n: t["file"] for n, t in report["entries"].items()}
    out: dict[str, list[str]] = {}
    for f in report["flips"]:
        how = "disjoint" if f["disjoint"] else "overlapping"
        for me, other in ((f["a"], f["b"]), (f["b"], f["a"])):
            out.setdefault(files[me], []).append(f"\u21c5 {f['variant']}: flips with {other} ({how})")
    return out


def flip_sentence(f: Mapping[str, Any], name: Callable[[str], str] = str, strong: Callable[[str], str] = str) -> str:
    """One flip as a sentence: both entries' headline scores, the variant and their scores under it.

    Parameters
    ----------
    f : mapping
        One item of :func:`~dhc_bench.eval.sensitivity.flips`.
    name : callable
        Formats an entry name (e.g. :func:`~dhc_bench.board.render.md_escape`).
    strong : callable
        Formats the words "disjoint headline intervals" (e.g. bold).

    Returns
    -------
    str
        ``"A (12.6) is ahead of B (5.5) on the headline, behind under linear ratio (36.5 vs 40.1):
        disjoint headline intervals"`` (or ``overlapping headline intervals``).
    """
    mark = strong("disjoint headline intervals") if f["disjoint"] else "overlapping headline intervals"
    return (
        f"{name(f['a'])} ({f['headline'][0]:.1f}) is ahead of {name(f['b'])} "
        f"({f['headline'][1]:.1f}) on the headline, behind under {f['variant']} "
        f"({f['under'][0]:.1f} vs {f['under'][1]:.1f}): {mark}"
    )


#: Header of the scale-sensitivity column (shown when the board is given its sensitivity).
SCALE_HEADER = "scale variants"
#: Tooltip of that column.
SCALE_TIP = (
    "\u21c5: the order of this ranked entry and the one named flips under that variant of the scale "
    "(docs/scoring.md, section Sensitivity to the scale); –: no flip under any variant"
)


def scale_marks(group: Iterable[ScoredEntry], sensitivity: Mapping[str, Mapping[str, Any]] | None) -> dict[Path, str]:
    """The scale-sensitivity cell of each entry of one suite: its flips, ``–`` for none, or ``not ranked``.

    Parameters
    ----------
    group : iterable of ScoredEntry
        The entries of one suite.
    sensitivity : mapping, optional
        :func:`~dhc_bench.board.sensitivity.board_sensitivity`: ``{suite: report}``.

    Returns
    -------
    dict of Path to str
        By entry file: ``"⇅ linear ratio: flips with NAME (disjoint); ..."`` for a ranked entry in a
        flip (:func:`flip_marks`), ``"–"`` for a ranked entry in
        none, ``"not ranked"`` otherwise; empty when the suite has no report.
    """
    group = list(group)
    if not sensitivity or not group or group[0].entry["suite"]["name"] not in sensitivity:
        return {}
    marks = flip_marks(sensitivity[group[0].entry["suite"]["name"]])
    return {
        s.path: ("; ".join(marks.get(s.path.name, [])) or "–") if s.status == "ranked" else "not ranked" for s in group
    }


def _md_sensitivity(suite: str, sensitivity: Mapping[str, Mapping[str, Any]] | None) -> list[str]:
    if not sensitivity or suite not in sensitivity:
        return []
    fl = sensitivity[suite]["flips"]
    lines = ["### scale sensitivity (ranked entries)", "", md_escape(SCALE_VARIANTS_TEXT, 2000), ""]
    lines += [f"- {flip_sentence(f, md_escape, lambda t: f'**{t}**')}" for f in fl] or [
        "- no pair of ranked entries changes order under any variant"
    ]
    return [*lines, ""]


def _html_sensitivity(suite: str, sensitivity: Mapping[str, Mapping[str, Any]] | None) -> str:
    if not sensitivity or suite not in sensitivity:
        return ""
    fl = sensitivity[suite]["flips"]
    items = (
        "".join(
            f'<li class="{"disjoint" if f["disjoint"] else "overlapping"}">'
            f"{flip_sentence(f, lambda n: _h(n, 120), lambda t: f'<strong>{t}</strong>')}</li>"
            for f in fl
        )
        or "<li>no pair of ranked entries changes order under any variant</li>"
    )
    return (
        f"<h3>Scale sensitivity (ranked entries)</h3><p>{_h(SCALE_VARIANTS_TEXT, 2000)}</p>"
        f'<ul class="flips" data-suite="{_h(suite)}">{items}</ul>'
    )


_VERDICTS_TEXT = (
    "Residual specs trained but not deployed: their safety rule failed on the validation suite at every "
    "authority factor tried, so they have no entry above (docs/learned_agents.md, sections 9 and 11–13). "
    "Per factor: the number of failures of the rule, and the worst single cell's cost over its base's."
)


def _md_verdicts(verdicts: Sequence[Mapping[str, Any]] | None) -> list[str]:
    if not verdicts:
        return []
    lines = ["## learned specs not shipped (the safety rule failed)", "", _VERDICTS_TEXT, ""]
    lines += ["| spec | rule | failures per authority factor | worst single cell / base |", "|---|---|---|---|"]
    for spec, rule, fails, worst in verdict_rows(verdicts):
        lines.append(f"| {md_escape(spec)} | {md_escape(rule)} | {md_escape(fails)} | {md_escape(worst)} |")
    return [*lines, ""]


def _html_verdicts(verdicts: Sequence[Mapping[str, Any]] | None) -> str:
    if not verdicts:
        return ""
    rows = "".join(
        f"<tr><td><code>{_h(spec)}</code></td><td>{_h(rule)}</td><td>{_h(fails)}</td><td>{_h(worst)}</td></tr>"
        for spec, rule, fails, worst in verdict_rows(verdicts)
    )
    return (
        f"<h2>Learned specs not shipped (the safety rule failed)</h2><p>{_h(_VERDICTS_TEXT, 2000)}</p>"
        '<table id="not-shipped"><thead><tr><th>spec</th><th>rule</th><th>failures per authority factor</th>'
        f"<th>worst single cell / base</th></tr></thead><tbody>{rows}</tbody></table>"
    )


def _attribution_text(suite: str, perfect: float) -> str:
    return (
        f"What friction and sensing cost each entry: its rows on {suite}-frictionless (Fc = Fs = sigma0 = "
        f"sigma1 = 0, every controller told that catalogue) and on {suite}-exact (exact signals, no delay, "
        f"the catalogue saying so), scored against the base's rows on {suite} (the same cells, the suite's "
        f"zero {zero_spec(suite)} on the real plant). Share = (diagnostic score - score) / (perfect - score), "
        f"the perfect tracker scoring {perfect:.1f} here (docs/scoring.md). Diagnostic suites are never ranked; "
        "a saved agent's are 'not measured' unless the board's cache holds them "
        "(dhc-bench attribution FOLDER)."
    )


def _md_attribution(group: Sequence[ScoredEntry], attributions: Mapping[Path, Attribution] | None) -> list[str]:
    if not attributions:
        return []
    rows = attribution_rows(group, attributions)
    if not rows:
        return []
    first = attributions[next(s.path for s in group if s.path in attributions)]
    cols = ATTRIBUTION_COLUMNS
    lines = [
        "### friction and sensing attribution (diagnostic suites, not ranked)",
        "",
        md_escape(_attribution_text(first.suite, first.perfect), 2000),
        "",
        "| " + " | ".join(md_escape(h) for _, h in cols) + " |",
        "|" + "---|" * len(cols),
    ]
    lines += ["| " + " | ".join(md_escape(r[k]) for k, _ in cols) + " |" for r in rows]
    return [*lines, ""]


def _html_attribution(group: Sequence[ScoredEntry], attributions: Mapping[Path, Attribution] | None) -> str:
    if not attributions:
        return ""
    have = [s for s in group if s.path in attributions]
    if not have:
        return ""
    first = attributions[have[0].path]
    head = "".join(f'<th data-col="attr-{k}">{_h(h)}</th>' for k, h in ATTRIBUTION_COLUMNS)
    body = []
    for s, row in zip(have, attribution_rows(have, attributions), strict=True):
        a = attributions[s.path]
        d = a.diagnostics
        sort = {
            "rank": s.rank if s.rank is not None else 1e9,
            "score": a.score["iqm"],
            "frictionless": None if d.get("frictionless") is None else d["frictionless"]["iqm"],  # type: ignore[index]
            "exact": None if d.get("exact") is None else d["exact"]["iqm"],  # type: ignore[index]
            "friction_share": a.friction_share,
            "sensing_share": a.sensing_share,
        }
        cells = [
            _num_td(row[k], sort[k]) if k in sort else f"<td>{_h(row[k], 120)}</td>" for k, _ in ATTRIBUTION_COLUMNS
        ]
        body.append(f'<tr class="{s.status}" data-name="{_h(s.entry["name"])}">' + "".join(cells) + "</tr>")
    return (
        "<h3>Friction and sensing attribution (diagnostic suites, not ranked)</h3>"
        f"<p>{_h(_attribution_text(first.suite, first.perfect), 2000)}</p>"
        f'<table class="sortable attribution"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'
    )


# ----- Markdown -----------------------------------------------------------------------------------
def _md_table(group: Sequence[ScoredEntry], marks: Mapping[Path, str] | None = None) -> list[str]:
    cols = columns() + ([("scale", SCALE_HEADER)] if marks else [])
    lines = ["| " + " | ".join(md_escape(h) for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for s, row in zip(group, table_rows(group), strict=True):
        if marks:
            row["scale"] = marks.get(s.path, "")
        lines.append("| " + " | ".join(md_escape(row[k], 2000 if k == "scale" else 300) for k, _ in cols) + " |")
    return [*lines, ""]


def _md_reproduce(group: Sequence[ScoredEntry], repo_url: str | None, board: str) -> list[str]:
    """Per entry of one suite: the command that reproduces it, the one that verifies it, and its commit."""
    lines = [
        "<details><summary>reproduce each entry (commands run from the repository root, at the entry's commit)"
        "</summary>",
        "",
    ]
    for s in group:
        code, commit = _commit_of(s.entry)
        url = urllib.parse.quote(one_line(repo_url or "", 500), safe=":/@.-_~%")
        at = f"[{md_escape(code)}]({url}/commit/{commit})" if url and commit else md_escape(code)
        lines.append(
            f"- {md_escape(s.entry['name'])} (commit {at}): "
            f"<code>{md_escape(reproduce_command(s.entry), 4000)}</code>; "
            f"verify: <code>{md_escape(_verify_command(s, board), 400)}</code>"
        )
    return [*lines, "", "</details>", ""]


def render_markdown(
    entries: Sequence[LoadedEntry],
    errors: Sequence[EntryError],
    scored: Sequence[ScoredEntry] | None = None,
    attributions: Mapping[Path, Attribution] | None = None,
    repo_url: str | None = None,
    root: Path | None = None,
    sensitivity: Mapping[str, Mapping[str, Any]] | None = None,
    verdicts: Sequence[Mapping[str, Any]] | None = None,
) -> str:
    """The leaderboard as Markdown: ranked, provisional and reference tables per suite; stale and rejected apart.

    Parameters
    ----------
    entries : sequence of LoadedEntry
        The valid entries (their stale ones are listed apart).
    errors : sequence of EntryError
        The rejected entries, listed under the tables.
    scored : sequence of ScoredEntry, optional
        :func:`score_entries` of ``entries`` (default: computed, running the references if needed).
    attributions : mapping, optional
        :func:`~dhc_bench.board.attribution.board_attributions` (``{entry file: Attribution}``): with
        it, each suite with diagnostic suites gets its friction and sensing attribution table.
    repo_url : str, optional
        Web address of the repository; with it, each entry's commit links to it.
    root : Path, optional
        The folder the page is written to: ``SUBMITTING.md`` is linked only if it is there.
    sensitivity : mapping, optional
        :func:`~dhc_bench.board.sensitivity.board_sensitivity` (``{suite: report}``): with it, the
        tables get a scale-variants column (:func:`scale_marks`) and each suite the list of its
        ranked pairs that flip under a variant of the scale.
    verdicts : sequence of mapping, optional
        :func:`~dhc_bench.board.verdicts.unshipped_verdicts`: the learned specs trained but not shipped,
        listed with their safety reports' failures.

    Returns
    -------
    str
        The Markdown page: suites in :func:`suite_order`, each with its tables and, per entry, the
        command that reproduces it and its commit.
    """
    from dhc_bench.board.submission import SCORE_DESCRIPTION

    errors = list(errors)
    if scored is None:
        scored, more = score_entries(entries)
        errors += more
    stale = [e for e in entries if e.stale]
    lines = [
        "# dhc-bench leaderboard",
        "",
        f"{SCORE_DESCRIPTION} Scores are recomputed from each entry's per-cell metrics. "
        "Generated by `dhc-bench leaderboard`; do not edit by hand. "
        + (
            "How to submit: [SUBMITTING.md](SUBMITTING.md); "
            if root is None or (root / "SUBMITTING.md").is_file()
            else "How to submit: leaderboard/SUBMITTING.md of the repository; "
        )
        + "the full page with breakdowns: [index.html](index.html).",
        "",
    ]
    suites = suite_order(s.entry["suite"]["name"] for s in scored)
    if suites:
        lines += ["Suites, in this order (the headline first):", ""]
        lines += [f"{i}. {md_escape(n)}: {md_escape(r)}" for i, (n, r) in enumerate(_suite_roles(suites), 1)]
        lines.append("")
    for sname in suites:
        group = [s for s in scored if s.entry["suite"]["name"] == sname]
        lines += [f"## suite {md_escape(sname)} (hash {md_escape(group[0].entry['suite']['hash'])})", ""]
        parts = {st: [s for s in group if s.status == st] for st in STATUSES}
        marks = scale_marks(group, sensitivity)
        if parts["ranked"]:
            lines += _md_table(parts["ranked"], marks)
        lines += _md_sensitivity(sname, sensitivity)
        if parts["provisional"]:
            lines += [
                "### provisional (learned, fewer than 10 training seeds; not ranked)",
                "",
                *_md_table(parts["provisional"], marks),
            ]
        if parts["reference"]:
            lines += ["### reference rows (not ranked)", "", *_md_table(parts["reference"], marks)]
        lines += _md_attribution(group, attributions)
        lines += _md_reproduce(group, repo_url, root.name if root is not None else "leaderboard")
    lines += _md_verdicts(verdicts)
    if stale:
        lines += ["## stale entries (their suite's definition has changed; not ranked)", ""]
        for e in stale:
            lines.append(
                f"- {md_escape(e.path.name)}: {md_escape(e.entry['name'])} "
                f"(suite {md_escape(e.entry['suite']['name'])}, hash {md_escape(e.entry['suite']['hash'])})"
            )
        lines.append("")
    if errors:
        lines += ["## rejected entries", ""]
        for err in errors:
            fname = Path(err.file).name if err.file else "?"
            lines.append(f"- {md_escape(fname)}: field {md_escape(err.field)}: {md_escape(err.reason, 400)}")
        lines.append("")
    return "\n".join(lines)


# ----- SVG chart ----------------------------------------------------------------------------------
def score_chart_svg(entries: Sequence[ScoredEntry], lo: float = -150.0, hi: float = 150.0) -> str:
    """Horizontal bars of the overall score IQM with 95 % CI whiskers, one bar per entry, as inline SVG.

    Parameters
    ----------
    entries : sequence of ScoredEntry
        The entries, in display order.
    lo, hi : float
        Clip range of the axis [-]; a bar or whisker beyond it ends in an arrow mark.

    Returns
    -------
    str
        An ``<svg>`` element with one ``rect.bar`` per entry (``data-name``, ``data-iqm``).
    """
    left, width, row, top = 280, 520, 24, 28
    vals = [v for s in entries for v in (s.scores["overall"]["ci"][0], s.scores["overall"]["ci"][1], s.iqm)]
    a = max(lo, min([0.0, *vals]))
    b = min(hi, max([100.0, *vals]))
    a, b = 25.0 * (a // 25.0), 25.0 * -(-b // 25.0)

    def x(v: float) -> float:
        return left + width * (min(max(v, a), b) - a) / (b - a)

    height = top + row * len(entries) + 30
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="chart" width="{left + width + 40}" height="{height}" '
        f'role="img" aria-label="overall score IQM with 95% intervals">'
    ]
    step = 25.0 if b - a <= 200 else 50.0
    t = a
    while t <= b + 1e-9:
        out.append(
            f'<line x1="{x(t):.1f}" y1="{top - 6}" x2="{x(t):.1f}" y2="{height - 24}" class="grid"/>'
            f'<text x="{x(t):.1f}" y="{height - 10}" class="tick">{t:g}</text>'
        )
        t += step
    zero = zero_spec(entries[0].entry["suite"]["name"]) if entries else "pid+ff"
    for ref, label in ((0.0, f"base {zero}"), (100.0, "floor (perfect)")):
        out.append(
            f'<line x1="{x(ref):.1f}" y1="{top - 10}" x2="{x(ref):.1f}" y2="{height - 24}" class="ref"/>'
            f'<text x="{x(ref):.1f}" y="{top - 14}" class="tick">{label}</text>'
        )
    for i, s in enumerate(entries):
        y = top + i * row
        v, (clo, chi) = s.iqm, s.scores["overall"]["ci"]
        x0, x1 = sorted((x(0.0), x(v)))
        name = _h(s.entry["name"], 60)
        status = s.status
        tag = f"{s.rank}." if s.rank is not None else f"({status})"
        out.append(
            f'<text x="{left - 8}" y="{y + 15}" class="label">{_h(tag)} {name}</text>'
            f'<rect class="bar {status}" x="{x0:.1f}" y="{y + 4}" width="{max(x1 - x0, 1.0):.1f}" height="{row - 8}" '
            f'data-name="{name}" data-iqm="{v:.3f}"><title>{name}: {_h(_fmt_agg(s.scores["overall"]))}</title></rect>'
            f'<line class="whisker" x1="{x(clo):.1f}" y1="{y + 12}" x2="{x(chi):.1f}" y2="{y + 12}"/>'
            f'<line class="whisker" x1="{x(clo):.1f}" y1="{y + 7}" x2="{x(clo):.1f}" y2="{y + 17}"/>'
            f'<line class="whisker" x1="{x(chi):.1f}" y1="{y + 7}" x2="{x(chi):.1f}" y2="{y + 17}"/>'
        )
        for val, edge, sign in ((clo, a, -1), (chi, b, 1)):
            if (val < a and sign < 0) or (val > b and sign > 0):
                xe = x(edge)
                out.append(
                    f'<path class="clip" d="M{xe:.1f},{y + 12} l{-6 * sign},-5 l0,10 z"><title>beyond the axis: '
                    f"{val:.1f}</title></path>"
                )
    out.append("</svg>")
    return "".join(out)


# ----- HTML ---------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,sans-serif;max-width:1280px;margin:1.5em auto;padding:0 1em;color:#222}
h1{margin-bottom:.2em}h2{margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px}
th{background:#eef;text-align:left}table.sortable th{cursor:pointer;user-select:none}
table.sortable th.asc::after{content:" \\25B2"}table.sortable th.desc::after{content:" \\25BC"}
tr.provisional td{color:#666;font-style:italic}tr.reference td{background:#f6f6f6}
td.num{text-align:right;font-variant-numeric:tabular-nums}.muted{color:#777}
code{background:#f3f3f3;padding:0 3px}.warn{color:#a40}
svg.chart text{font-size:12px}svg.chart .label{text-anchor:end}svg.chart .tick{text-anchor:middle;fill:#555}
svg.chart .grid{stroke:#eee}svg.chart .ref{stroke:#999;stroke-dasharray:4 3}
svg.chart .bar{fill:#4a7bd0}svg.chart .bar.provisional{fill:#a9c0ea}svg.chart .bar.reference{fill:#bbb}
svg.chart .whisker{stroke:#222;stroke-width:1.5}svg.chart .clip{fill:#c33}
td.flip{color:#a40}ul.flips li.disjoint{color:#a40}
details{margin:.3em 0}.wide{overflow-x:auto}.wide td{white-space:nowrap}figure{margin:.6em 0}figure img{max-width:100%}
"""

_JS = r"""
(function(){
function key(td){var v=td.getAttribute('data-sort');if(v===null)v=td.textContent;
  var n=parseFloat(v);return isNaN(n)||!/^\s*-?[0-9.]/.test(v)?{t:1,v:v.toLowerCase()}:{t:0,v:n};}
function cmp(a,b){if(a.t!==b.t)return a.t-b.t;return a.v<b.v?-1:a.v>b.v?1:0;}
function sortBy(th,dir){var table=th.closest('table'),tb=table.tBodies[0],i=th.cellIndex;
  var rows=Array.prototype.slice.call(tb.rows);
  var keyed=rows.map(function(r,j){return {r:r,k:key(r.cells[i]),j:j};});
  keyed.sort(function(a,b){var c=cmp(a.k,b.k);return (dir==='desc'?-c:c)||a.j-b.j;});
  keyed.forEach(function(x){tb.appendChild(x.r);});
  Array.prototype.forEach.call(th.parentNode.cells,function(h){h.classList.remove('asc','desc');});
  th.classList.add(dir);}
document.querySelectorAll('table.sortable th').forEach(function(th){
  th.addEventListener('click',function(){sortBy(th,th.classList.contains('asc')?'desc':'asc');});});
function openHash(){var id=decodeURIComponent(location.hash.slice(1)),el=id&&document.getElementById(id);
  if(el&&el.tagName==='DETAILS')el.open=true;}
window.addEventListener('hashchange',openHash);openHash();
var q=new URLSearchParams(location.search);
if(q.get('selftest')==='sort'){
  var col=q.get('col')||'score',clicks=parseInt(q.get('clicks')||'1',10);
  var th=document.querySelector('table.sortable th[data-col="'+col+'"]'),out=[];
  if(th){for(var c=0;c<clicks;c++)th.click();
    Array.prototype.forEach.call(th.closest('table').tBodies[0].rows,function(r){out.push(r.getAttribute('data-name'));});}
  var pre=document.createElement('pre');pre.id='selftest-result';
  pre.setAttribute('data-bars',String(document.querySelectorAll('svg.chart rect.bar').length));
  pre.textContent=JSON.stringify(out);document.body.appendChild(pre);}
})();
"""


def _num_td(text: str, value: float | None) -> str:
    sort = "" if value is None else f' data-sort="{value:.6g}"'
    return f'<td class="num"{sort}>{_h(text)}</td>'


def _rel_href(path: str) -> str:
    return html.escape(urllib.parse.quote(path), quote=True)


_COMMIT = re.compile(r"[0-9a-f]{7,40}")
#: Tooltip of the 95 % CI column: what a click on it sorts by.
CI_SORT_TIP = (
    "95 % bootstrap interval of the overall score [-]; a click sorts by its lower bound (ties keep their "
    "order), not by its width"
)


def _commit_html(e: Mapping[str, Any], repo_url: str | None) -> str:
    """The entry's code version: a link to its commit when ``repo_url`` is given (and it is a hash), else plain."""
    code, commit = _commit_of(e)
    if repo_url and commit:
        return f'<a href="{_h(repo_url)}/commit/{_h(commit)}"><code>{_h(code)}</code></a>'
    return f"<code>{_h(code)}</code>"


def _html_board(
    group: Sequence[ScoredEntry], table_id: str, repo_url: str | None = None, marks: Mapping[Path, str] | None = None
) -> str:
    """The sortable main table of one suite: every scored entry, with its status, commit and scale marks."""
    cols = [("rank", "#"), ("name", "agent"), ("kind", "kind"), ("status", "status"), ("score", "score IQM")]
    tasks = board_tasks()
    cols += [("ci", "95% CI")] + [(t, t) for t in tasks]
    cols += [("episodes", "episodes"), ("seeds", "seeds"), ("terminated", "terminated"), ("date", "date")]
    cols += [("commit", "commit")] + ([("scale", SCALE_HEADER)] if marks else [])
    tips = {"ci": CI_SORT_TIP, "score": "overall score IQM [-]; sorts by it", "scale": SCALE_TIP}
    head = "".join(
        f'<th data-col="{k}"' + (f' title="{_h(tips[k])}"' if k in tips else "") + f">{_h(h)}</th>" for k, h in cols
    )
    body = []
    for s, row in zip(group, table_rows(group), strict=True):
        ov, pt = s.scores["overall"], s.scores["per_task"]
        cells = [
            _num_td(row["rank"] if s.rank is not None else "–", s.rank if s.rank is not None else 1e9),
            f'<td><a href="#prov-{_h(s.path.stem)}">{_h(row["name"], 120)}</a></td>',
            f"<td>{_h(row['kind'])}</td>",
            f"<td>{_h(s.status)}</td>",
            _num_td(f"{ov['iqm']:.1f}", ov["iqm"]),
            _num_td(f"[{ov['ci'][0]:.1f}, {ov['ci'][1]:.1f}]", ov["ci"][0]),  # by the lower bound (CI_SORT_TIP)
            *(_num_td(f"{pt[t]['iqm']:.1f}" if t in pt else "–", pt[t]["iqm"] if t in pt else None) for t in tasks),
            _num_td(row["episodes"], len(s.entry["results"])),
            f"<td>{_h(row['seeds'])}</td>",
            _num_td(row["terminated"], float(row["terminated"])),
            f"<td>{_h(row['date'])}</td>",
            f'<td data-sort="{_h(_commit_of(s.entry)[0])}">{_commit_html(s.entry, repo_url)}</td>',
        ]
        if marks:
            mark = marks.get(s.path, "")
            cls = ' class="flip"' if mark.startswith("\u21c5") else ""
            cells.append(f"<td{cls}>{_h(mark, 2000)}</td>")
        body.append(f'<tr class="{s.status}" data-name="{_h(s.entry["name"])}">' + "".join(cells) + "</tr>")
    return (
        f'<table class="sortable" id="{table_id}"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'
    )


def _html_breakdown(group: Sequence[ScoredEntry], key: str, title: str) -> str:
    cols = sorted({c for s in group for c in s.scores[key]})
    head = "<th data-col='name'>agent</th>" + "".join(f'<th data-col="{_h(c)}">{_h(c)}</th>' for c in cols)
    rows = []
    for s in group:
        aggs = s.scores[key]
        cells = "".join(
            f'<td class="num" data-sort="{aggs[c]["iqm"]:.6g}" title="n = {int(aggs[c]["n"])} cells">'
            f"{_h(_fmt_agg(aggs[c]))}</td>"
            if c in aggs
            else "<td>–</td>"
            for c in cols
        )
        name = _h(s.entry["name"])
        rows.append(f'<tr class="{s.status}" data-name="{name}"><td>{name}</td>{cells}</tr>')
    return (
        f"<details open><summary>{_h(title)} (IQM [95% CI]; hover a cell for its number of cells)</summary>"
        f"<div class='wide'><table class='sortable'><thead><tr>{head}</tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table></div></details>"
    )


def reproduce_command(entry: Mapping[str, Any]) -> str:
    """The shell command, run from the repository root, that evaluates ``entry``'s agents on its suite again.

    Parameters
    ----------
    entry : mapping
        A leaderboard entry (``agents``, ``suite.name``, ``name``).

    Returns
    -------
    str
        ``dhc-bench evaluate SPEC --suite SUITE --name NAME`` for one agent, ``dhc-bench evaluate
        --seeds-of SPEC SPEC ... --suite SUITE --name NAME`` for several training seeds (one entry);
        every argument quoted for a POSIX shell. Add ``--submit`` to write the entry to the board;
        ``dhc-bench leaderboard verify FILE`` re-runs a stored entry's cells and compares.
    """
    import shlex

    specs = [shlex.quote(one_line(a, 300)) for a in entry["agents"]]
    agents = " ".join(specs) if len(specs) == 1 else "--seeds-of " + " ".join(specs)
    suite, name = shlex.quote(one_line(entry["suite"]["name"], 80)), shlex.quote(one_line(entry["name"], 200))
    return f"dhc-bench evaluate {agents} --suite {suite} --name {name}"


def _commit_of(entry: Mapping[str, Any]) -> tuple[str, str | None]:
    """``(code version as stored, commit hash or None)`` of an entry's provenance."""
    code = one_line(entry["provenance"]["code_version"], 80)
    commit = code.removesuffix("-dirty")
    return code, commit if _COMMIT.fullmatch(commit) else None


def _verify_command(s: ScoredEntry, board: str) -> str:
    import shlex

    return f"dhc-bench leaderboard verify {shlex.quote(f'{board}/entries/{s.path.name}')}"


def _agent_href(spec: str, root: Path | None) -> str | None:
    """A relative link to a saved agent's folder from the page in ``root``, only if that folder exists there."""
    if root is None:
        return None
    for base, prefix in ((root, ""), (root.parent, "../")):
        if (base / spec).is_dir():
            return prefix + spec
    return None


def _html_provenance(s: ScoredEntry, repo_url: str | None, root: Path | None = None) -> str:
    e, prov = s.entry, s.entry["provenance"]
    board = root.name if root is not None else "leaderboard"
    code, commit = _commit_of(e)
    code_html = _commit_html(e, repo_url)
    if code.endswith("-dirty"):
        code_html += ' <span class="warn">(uncommitted changes)</span>'
    pkgs = ", ".join(f"{_h(k)} {_h(v)}" for k, v in sorted(prov["packages"].items()))
    hashes = prov.get("model_hashes") or [None] * len(e["agents"])
    agents = []
    for spec, h in zip(e["agents"], hashes, strict=False):
        safe_rel = not spec.startswith(("/", "\\")) and ".." not in spec and re.fullmatch(r"[\w./-]+", spec)
        href = None
        if h is not None and safe_rel:  # a saved agent: its folder in the repository, or here if it is here
            href = _h(f"{repo_url}/tree/{commit}/{spec}") if repo_url and commit else None
            local = _agent_href(spec, root) if href is None else None
            href = href or (_rel_href(local) if local else None)
        label = f'<a href="{href}"><code>{_h(spec)}</code></a>' if href else f"<code>{_h(spec)}</code>"
        agents.append(label + (f' <span class="muted">sha256 {_h(h[:12])}…</span>' if h else ""))
    train = e.get("training") or {}
    train_txt = ", ".join(
        f"{_h(k)}={_h(v, 80)}" for k, v in sorted(train.items()) if not isinstance(v, (dict, list)) or k == "seeds"
    )
    return (
        f'<details id="prov-{_h(s.path.stem)}"><summary>{_h(e["name"], 120)} '
        f'<span class="muted">({_h(s.status)})</span></summary><ul>'
        f'<li>entry file: <a href="entries/{_rel_href(s.path.name)}"><code>{_h(s.path.name)}</code></a></li>'
        f"<li>code version: {code_html}; python {_h(prov.get('python', '?'))}; date {_h(prov['date'])}</li>"
        f"<li>reproduce (from the repository root, at that commit): <code>{_h(reproduce_command(e), 4000)}</code>"
        f"; check the stored cells: <code>{_h(_verify_command(s, board), 400)}</code></li>"
        f"<li>packages: {pkgs}</li>"
        f"<li>agents: {'; '.join(agents)}</li>"
        f"<li>observes: {_h(', '.join(e['observes']))}</li>"
        f"<li>knows: {_h(e['knows'])}</li>"
        + (f"<li>training: {train_txt}</li>" if train_txt else "")
        + "</ul></details>"
    )


def _suite_roles(suites: Sequence[str]) -> list[tuple[str, str]]:
    """``(suite, what it is)`` in page order; a suite outside :data:`SUITE_ORDER` is "other"."""
    return [(n, SUITE_ROLES.get(n, "other suite, after the known ones by name")) for n in suites]


def _html_suite_list(suites: Sequence[str]) -> str:
    if not suites:
        return ""
    items = "".join(
        f'<li><a href="#suite-{_h(n)}"><code>{_h(n)}</code></a>: {_h(r)}</li>' for n, r in _suite_roles(suites)
    )
    return f'<p>Suites, in this order (the headline first):</p><ol id="suite-order">{items}</ol>'


def render_html(
    entries: Sequence[LoadedEntry],
    errors: Sequence[EntryError],
    plots: Sequence[Path],
    root: Path,
    scored: Sequence[ScoredEntry] | None = None,
    repo_url: str | None = None,
    attributions: Mapping[Path, Attribution] | None = None,
    sensitivity: Mapping[str, Mapping[str, Any]] | None = None,
    verdicts: Sequence[Mapping[str, Any]] | None = None,
) -> str:
    """The leaderboard as one self-contained HTML page (no network: inline CSS, JS, SVG and PNG).

    Parameters
    ----------
    entries : sequence of LoadedEntry
        The valid entries (stale ones are listed apart).
    errors : sequence of EntryError
        The rejected entries.
    plots : sequence of Path
        PNG images embedded (base64) under the tables.
    root : Path
        The leaderboard folder the page is written to: links are relative to it, and only to files
        that exist there (its ``entries/``, ``SUBMITTING.md``, saved-agent folders in it or its parent).
    scored : sequence of ScoredEntry, optional
        :func:`score_entries` of ``entries`` (default: computed).
    repo_url : str, optional
        Web address of the repository; with it, commits and agent files link to it.
    attributions : mapping, optional
        :func:`~dhc_bench.board.attribution.board_attributions`: with it, each suite with diagnostic
        suites gets its friction and sensing attribution table.
    sensitivity : mapping, optional
        :func:`~dhc_bench.board.sensitivity.board_sensitivity` (``{suite: report}``): with it, the
        tables get a scale-variants column (:func:`scale_marks`) and each suite, under its table,
        the list of its ranked pairs that flip under a variant of the scale.
    verdicts : sequence of mapping, optional
        :func:`~dhc_bench.board.verdicts.unshipped_verdicts`: the learned specs trained but not shipped,
        listed with their safety reports' failures.

    Returns
    -------
    str
        The page. ``index.html?selftest=sort&col=score&clicks=1`` sorts the first table by a column
        and writes the resulting order of names into ``<pre id="selftest-result">`` (for tests).
    """
    from dhc_bench.board.submission import SCORE_DESCRIPTION

    errors = list(errors)
    if scored is None:
        scored, more = score_entries(entries)
        errors += more
    parts: list[str] = []
    suites = suite_order(s.entry["suite"]["name"] for s in scored)
    for k, sname in enumerate(suites):
        group = [s for s in scored if s.entry["suite"]["name"] == sname]
        shash = group[0].entry["suite"]["hash"]
        n_rank = sum(s.status == "ranked" for s in group)
        marks = scale_marks(group, sensitivity)
        parts.append(
            f'<section class="suite" id="suite-{_h(sname)}" data-suite="{_h(sname)}">'
            f"<h2>suite <code>{_h(sname)}</code> "
            f'<span class="muted">hash <code>{_h(shash)}</code></span></h2>'
            f"<p>{n_rank} ranked, {sum(s.status == 'provisional' for s in group)} provisional, "
            f"{sum(s.status == 'reference' for s in group)} reference rows. Click a column header to sort.</p>"
            + _html_board([s for s in group if s.status != "reference"], f"board-{k}", repo_url, marks)
            + _html_sensitivity(sname, sensitivity)
            + (
                "<h3>Reference rows (not ranked)</h3>"
                + _html_board([s for s in group if s.status == "reference"], f"refs-{k}", repo_url, marks)
                if any(s.status == "reference" for s in group)
                else ""
            )
            + "<h3>Overall score (IQM, 95% bootstrap interval)</h3>"
            + score_chart_svg(group)
            + _html_attribution(group, attributions)
            + "<h3>Breakdowns</h3>"
            + _html_breakdown(group, "per_task", "per task")
            + _html_breakdown(group, "per_scenario", "per task and drift scenario")
            + "<h3>Provenance</h3>"
            + "".join(_html_provenance(s, repo_url, root) for s in group)
            + "</section>"
        )
    parts.append(_html_verdicts(verdicts))
    stale = [e for e in entries if e.stale]
    if stale:
        items = "".join(
            f'<li><a href="entries/{_rel_href(e.path.name)}"><code>{_h(e.path.name)}</code></a>: '
            f"{_h(e.entry['name'])} (suite {_h(e.entry['suite']['name'])}, hash {_h(e.entry['suite']['hash'])})</li>"
            for e in stale
        )
        parts.append(f"<h2>Stale entries (their suite changed; not ranked)</h2><ul>{items}</ul>")
    if errors:
        items = "".join(
            f"<li><code>{_h(Path(e.file).name if e.file else '?')}</code>: field <code>{_h(e.field)}</code>: "
            f"{_h(e.reason, 400)}</li>"
            for e in errors
        )
        parts.append(f'<h2>Rejected entries</h2><ul id="rejected">{items}</ul>')
    figs = []
    for p in plots:
        try:
            data = base64.b64encode(Path(p).read_bytes()).decode()
        except OSError:
            continue
        figs.append(f'<figure><img alt="{_h(Path(p).stem)}" src="data:image/png;base64,{data}"></figure>')
    if figs:
        parts.append(
            "<h2>Tracking error of the entries' first agents (drift none, seed 0)</h2><p>Each agent on the plant "
            "its suite runs (v1 IDs for the v1 suites, v0 for paper), with one colour and one name in every plot."
            "</p>" + "".join(figs)
        )
    submit = (
        'How to submit: <a href="SUBMITTING.md">SUBMITTING.md</a>.'
        if (Path(root) / "SUBMITTING.md").is_file()
        else "How to submit: leaderboard/SUBMITTING.md of the repository."
    )
    csp = "default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; img-src data:"
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{csp}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>dhc-bench leaderboard</title><style>{_CSS}</style></head>
<body><h1>dhc-bench leaderboard</h1>
<p>{_h(SCORE_DESCRIPTION)} Every score is recomputed from the entries' per-cell metrics against reference
runs made by the leaderboard. Learned entries from fewer than 10 training seeds are provisional (not ranked);
reference rows are never ranked. {submit}</p>
{_html_suite_list(suites)}
{"".join(parts) or "<p>No entries.</p>"}
<script>{_JS}</script>
</body></html>
"""
