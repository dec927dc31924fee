r"""Friction and sensing attribution: how much of an entry's gap to the perfect tracker friction and sensing cost.

For an agent scored on a suite (``standard``), its diagnostic suites
(:func:`dhc_bench.eval.suite.diagnostic_suite`) repeat the same cells on a changed plant:
``standard-frictionless`` (no Coulomb, Stribeck or bristle friction; every controller told that
frictionless catalogue) and ``standard-exact`` (exact signals, no actuation delay; the catalogue
saying so). Their rows are scored against the base's rows on the **original** suite (its zero,
``Suite.base``: pid+ff on ``standard``, pid+ff:tuned on ``standard-v2``; on the real plant, same
cells), so all three scores sit on one scale: what the agent would score if the plant had no
friction, or if it measured exactly and without delay. The shares divide the change by the
agent's gap to the perfect tracker (docs/scoring.md, "Friction and sensing attribution").

The rows are run here, never read from a submitted file, and cached in this process and on disk
(``$DHC_BENCH_CACHE``, else ``~/.cache/dhc-bench``) under the diagnostic suite's hash, a fingerprint
of the plant, agent and evaluation sources, and the agent's identity (a registered name, or
the SHA-256 of a saved agent's files). The board runs the diagnostics of registered specs (two
suites of 39 episodes each per entry, once per code version) and reads those of saved agents from
the cache only, where :func:`attribution` (or ``dhc-bench attribution FOLDER``)
has put them; otherwise they are shown as not measured.

    dhc-bench attribution pid:B pid+ff adaptive:v1 lqg   # the table, on standard
    dhc-bench attribution --entry leaderboard/entries/FILE.json   # a learned entry
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dhc_bench.eval.scores import BASE_SPEC, COST_COMPONENTS
from dhc_bench.eval.suite import SUITES, Suite, diagnostic_suite, get_suite, run_suite

__all__ = [
    "KINDS",
    "Attribution",
    "add_attribution_arguments",
    "agent_key",
    "attribution",
    "attribution_from_rows",
    "board_attributions",
    "diagnostic_rows",
    "diagnostics_of",
    "perfect_rows",
    "perfect_score",
    "share",
    "table_markdown",
]

#: The diagnostics attributed, in display order: the plant without friction, exact sensing without delay.
KINDS: tuple[str, ...] = ("frictionless", "exact")
#: How the board runs diagnostics: ``"registered"`` runs registered specs and reads the rest from the
#: cache; ``"all"`` runs every agent; ``"none"`` reads the cache only.
RUN_POLICIES: tuple[str, ...] = ("registered", "all", "none")


# ----- the numbers ------------------------------------------------------------------------------
def perfect_rows(base_rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows of the perfect tracker: every cost of every cell at its floor, no termination.

    Parameters
    ----------
    base_rows : sequence of mapping
        The base's rows on the suite (their cells are copied; their metrics are not used).

    Returns
    -------
    list of dict
        One row per base row, ``metrics`` = ``{cost key: floor}`` for the costs of its task
        (:data:`~dhc_bench.eval.scores.COST_COMPONENTS`) [SI], ``terminated`` false, ``agent_index`` 0.
    """
    out = []
    for r in base_rows:
        m = {c.key: float(c.floor) for c in COST_COMPONENTS[r["task"]]}
        m.setdefault("iae", 0.0)
        out.append({**{k: r[k] for k in ("env_id", "task", "scenario", "seed")}, "metrics": m, "terminated": False})
    return [{**r, "agent_index": 0} for r in out]


def _score(rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    from dhc_bench.board.submission import score_results

    return score_results(list(rows), {BASE_SPEC: list(base_rows)})


def perfect_score(base_rows: Sequence[Mapping[str, Any]]) -> float:
    """The perfect tracker's score on a suite: the IQM of :func:`perfect_rows` against the base [-].

    Below :data:`~dhc_bench.eval.scores.PERFECT_SCORE` (100) where the base is already within the
    headroom of the floor (capped costs); 86.5 on ``standard`` at package 0.1.0.

    Parameters
    ----------
    base_rows : sequence of mapping
        The base's rows on the suite.

    Returns
    -------
    float
        The overall IQM, as the board aggregates an entry [-].
    """
    return float(_score(perfect_rows(base_rows), base_rows)["overall"]["iqm"])


def share(score: float, diagnostic: float | None, perfect: float) -> float | None:
    r"""The share of an agent's gap to the perfect tracker that a diagnostic closes.

    .. math:: \text{share} = \frac{S_\text{diag} - S}{P - S}

    with :math:`S` the agent's score on the suite, :math:`S_\text{diag}` its score on the
    diagnostic suite against the base's rows on the *suite* (same cells), :math:`P` the perfect
    tracker's score. 1 (100 %): the diagnostic reaches the perfect tracker, the whole gap is that
    factor's; 0: no change; negative: the agent does worse without it (e.g. a law that relies on
    friction for damping). It is at most 1, since no cell scores above the perfect tracker.

    Parameters
    ----------
    score : float
        :math:`S` [-].
    diagnostic : float or None
        :math:`S_\text{diag}` [-]; ``None`` (not measured) gives ``None``.
    perfect : float
        :math:`P` [-].

    Returns
    -------
    float or None
        The share [-] (a fraction, not a percentage), or ``None`` when not measured or when the agent
        has no gap (:math:`P - S \le 10^{-9}`).
    """
    if diagnostic is None or not all(math.isfinite(v) for v in (score, diagnostic, perfect)):
        return None
    gap = perfect - score
    if gap <= 1e-9:
        return None
    return float((diagnostic - score) / gap)


@dataclass
class Attribution:
    """An agent's score on a suite, on its diagnostic suites (same scale), and the shares.

    Attributes
    ----------
    name : str
        The agent or entry name.
    suite : str
        The suite attributed (``standard``).
    score : dict
        ``{"iqm", "ci", "n"}`` on the suite, against the base on the suite [-].
    perfect : float
        The perfect tracker's score on the suite (:func:`perfect_score`) [-].
    diagnostics : dict
        ``{kind: {"iqm", "ci", "n", "terminated", "episodes"} or None}`` for each of :data:`KINDS`:
        the diagnostic rows scored against the base's rows on the suite; ``None`` not measured.
    shares : dict
        ``{kind: share or None}`` (:func:`share`) [-]; ``friction`` is ``frictionless``'s,
        ``sensing`` is ``exact``'s (:attr:`friction_share`, :attr:`sensing_share`).
    """

    name: str
    suite: str
    score: dict[str, Any]
    perfect: float
    diagnostics: dict[str, dict[str, Any] | None] = field(default_factory=dict)
    shares: dict[str, float | None] = field(default_factory=dict)

    @property
    def friction_share(self) -> float | None:
        """Share of the gap to the perfect tracker that removing friction closes [-]."""
        return self.shares.get("frictionless")

    @property
    def sensing_share(self) -> float | None:
        """Share of the gap that exact sensing without delay closes [-]."""
        return self.shares.get("exact")

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "name": self.name,
            "suite": self.suite,
            "score": self.score,
            "perfect": self.perfect,
            "diagnostics": self.diagnostics,
            "friction_share": self.friction_share,
            "sensing_share": self.sensing_share,
        }


def _agg(scores: Mapping[str, Any]) -> dict[str, Any]:
    o = scores["overall"]
    return {"iqm": float(o["iqm"]), "ci": [float(o["ci"][0]), float(o["ci"][1])], "n": int(o.get("n", 0))}


def attribution_from_rows(
    name: str,
    rows: Sequence[Mapping[str, Any]],
    diagnostic: Mapping[str, Sequence[Mapping[str, Any]] | None],
    base_rows: Sequence[Mapping[str, Any]],
    suite: str = "standard",
) -> Attribution:
    """The attribution of an agent from its rows on the suite and on each diagnostic suite.

    Parameters
    ----------
    name : str
        The agent or entry name.
    rows : sequence of mapping
        The agent's rows on the suite (``agent_index`` per training seed).
    diagnostic : mapping
        ``{kind: rows or None}``: its rows on each diagnostic suite of :data:`KINDS` (same cells;
        ``None`` or missing: not measured).
    base_rows : sequence of mapping
        The base's (pid+ff's) rows on the **suite**: every score, the diagnostic ones included, is
        against them.
    suite : str
        The suite's name.

    Returns
    -------
    Attribution
        Scores [-] and shares [-].
    """
    score = _agg(_score(rows, base_rows))
    perfect = perfect_score(base_rows)
    diags: dict[str, dict[str, Any] | None] = {}
    shares: dict[str, float | None] = {}
    for kind in KINDS:
        d = diagnostic.get(kind)
        if d is None:
            diags[kind], shares[kind] = None, None
            continue
        agg = _agg(_score(d, base_rows))
        agg.update(terminated=sum(bool(r.get("terminated")) for r in d), episodes=len(d))
        diags[kind] = agg
        shares[kind] = share(score["iqm"], agg["iqm"], perfect)
    return Attribution(name, suite, score, perfect, diags, shares)


# ----- running and caching the diagnostic rows --------------------------------------------------
def diagnostics_of(suite: str | Suite) -> dict[str, Suite]:
    """The diagnostic suites of ``suite``, by kind: the registered ones if present, else built.

    Parameters
    ----------
    suite : str or Suite
        A suite that is not itself diagnostic.

    Returns
    -------
    dict of str to Suite
        ``{kind: diagnostic suite}`` for each of :data:`KINDS`.
    """
    s = get_suite(suite)
    out = {}
    for kind in KINDS:
        reg = SUITES.get(f"{s.name}-{kind}")
        out[kind] = reg if reg is not None and reg.diagnostic_of == s.name else diagnostic_suite(s, kind)
    return out


def agent_key(spec: str) -> str | None:
    """What identifies an agent's results in the cache: its registered name or its files' hash.

    Parameters
    ----------
    spec : str
        A registered name or alias, or a saved agent's folder.

    Returns
    -------
    str or None
        ``"registered:<name>"``, ``"folder:<sha256 of its files>"``, or ``None`` for anything else
        (an outside ``module:Class``, whose source is not fingerprinted: never cached).
    """
    from dhc_bench.agents.registry import canonical, files_hash, is_registered

    if is_registered(spec):
        return f"registered:{canonical(spec)}"
    p = Path(spec)
    if p.is_dir() and (p / "agent.json").is_file():
        return f"folder:{files_hash(p)}"
    return None


_MEMO: dict[str, list[dict[str, Any]]] = {}


def _cache_file(suite: Suite, key: str) -> Path:
    from dhc_bench.board.submission import cache_dir, source_fingerprint

    digest = hashlib.sha256(f"{suite.name}|{suite.hash}|{source_fingerprint()}|{key}".encode()).hexdigest()[:24]
    return cache_dir() / f"diagnostic-{suite.name}-{digest}.json"


def diagnostic_rows(
    spec: str, suite: Suite, run: bool = True, workers: int | None = None, progress: bool = False
) -> list[dict[str, Any]] | None:
    """One agent's rows on a (diagnostic) suite: from the cache, else run (if ``run``) and cached.

    Parameters
    ----------
    spec : str
        A registered name or a saved agent's folder (anything :func:`~dhc_bench.agents.registry.make_agent`
        builds; only the first two are cached).
    suite : Suite
        The suite.
    run : bool
        Run the suite when the rows are not cached (default True); False returns ``None`` then.
    workers : int, optional
        Worker processes of the run.
    progress : bool
        Progress bar of the run.

    Returns
    -------
    list of dict or None
        Result rows as in an entry (SI units), or ``None`` when not cached and not run.
    """
    key = agent_key(spec)
    path = _cache_file(suite, key) if key is not None else None
    if path is not None:
        memo = f"{path.name}"
        if memo in _MEMO:
            return _MEMO[memo]
        try:
            data = json.loads(path.read_text())
            if isinstance(data, dict) and data.get("key") == key and isinstance(data.get("rows"), list):
                _MEMO[memo] = data["rows"]
                return data["rows"]
        except (OSError, ValueError):
            pass
    if not run:
        return None
    rows = [r.to_dict() for r in run_suite(spec, suite, workers=workers, progress=progress)]
    if path is not None:
        _MEMO[path.name] = rows
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps({"key": key, "suite": suite.name, "hash": suite.hash, "rows": rows}))
            os.replace(tmp, path)
        except OSError:  # a read-only home: the cache is only an optimization
            pass
    return rows


def _rows_of(
    specs: Sequence[str], suite: Suite, run: bool, workers: int | None, progress: bool
) -> list[dict[str, Any]] | None:
    """The rows of every agent of an entry on ``suite``, with ``agent_index``; ``None`` if one is missing."""
    out: list[dict[str, Any]] = []
    for i, spec in enumerate(specs):
        rows = diagnostic_rows(spec, suite, run=run, workers=workers, progress=progress)
        if rows is None:
            return None
        out += [{**r, "agent_index": i} for r in rows]
    return out


def attribution(
    agents: str | Sequence[str],
    suite: str = "standard",
    rows: Sequence[Mapping[str, Any]] | None = None,
    base_rows: Sequence[Mapping[str, Any]] | None = None,
    name: str | None = None,
    run: bool = True,
    workers: int | None = None,
    progress: bool = False,
) -> Attribution:
    """The friction and sensing attribution of a registered spec or saved agent(s) on a suite.

    Runs (or reads from the cache) the agent's rows on each diagnostic suite of ``suite``, and on
    the suite itself unless ``rows`` are given, and scores them all against the base's rows on the
    suite (:func:`~dhc_bench.board.submission.trusted_references`).

    Parameters
    ----------
    agents : str or sequence of str
        A registered name or saved-agent folder, or several folders (training seeds of one spec).
    suite : str
        The suite attributed (default ``standard``).
    rows : sequence of mapping, optional
        The agents' rows on the suite (an entry's ``results``); default run (and cached).
    base_rows : sequence of mapping, optional
        The base's rows on the suite; default the board's trusted ones.
    name : str, optional
        Display name (default the specs joined).
    run : bool
        Run what is not cached (default True); False leaves a missing diagnostic as not measured.
    workers : int, optional
        Worker processes.
    progress : bool
        Progress bars.

    Returns
    -------
    Attribution
        Scores and shares.

    Raises
    ------
    ValueError
        When ``rows`` are not given, ``run`` is False and the suite rows are not cached.
    """
    specs = [agents] if isinstance(agents, str) else list(agents)
    if not specs:
        raise ValueError("agents must name at least one agent")
    s = get_suite(suite)
    if base_rows is None:
        from dhc_bench.board.submission import trusted_references

        base_rows = trusted_references(s, workers=workers)[BASE_SPEC]
    if rows is None:
        rows = _rows_of(specs, s, run, workers, progress)
        if rows is None:
            raise ValueError(f"rows of {specs} on {s.name!r} are not cached; give rows or run=True")
    diags = {kind: _rows_of(specs, d, run, workers, progress) for kind, d in diagnostics_of(s).items()}
    return attribution_from_rows(name or ", ".join(specs), rows, diags, base_rows, s.name)


def board_attributions(
    scored: Iterable[Any],
    references: Callable[[str], Mapping[str, Sequence[Mapping[str, Any]]]] | None = None,
    run: str = "registered",
    workers: int | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[Path, Attribution]:
    """The attribution of every scored entry on a suite that has diagnostic suites (the board's section).

    Parameters
    ----------
    scored : iterable of ScoredEntry
        :func:`~dhc_bench.board.render.score_entries` of the board.
    references : callable, optional
        ``references(suite_name) -> {BASE_SPEC: rows}`` (default the trusted ones).
    run : str
        One of :data:`RUN_POLICIES`: ``"registered"`` (default) runs the diagnostics of entries made
        only of registered specs and reads the others' from the cache; ``"all"`` runs every entry's;
        ``"none"`` reads the cache only.
    workers : int, optional
        Worker processes of the runs.
    log : callable, optional
        Receives one progress line per entry (default: printed to stderr).

    Returns
    -------
    dict of Path to Attribution
        By entry file; an entry whose diagnostics are not measured has ``None`` diagnostics.
    """
    from dhc_bench.agents.registry import is_registered
    from dhc_bench.board.submission import resolve_spec, trusted_references

    if run not in RUN_POLICIES:
        raise ValueError(f"run must be one of {list(RUN_POLICIES)}, got {run!r}")
    get_refs = references or trusted_references
    say = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    todo = [s for s in scored if any(d.diagnostic_of == s.entry["suite"]["name"] for d in SUITES.values())]
    out: dict[Path, Attribution] = {}
    for i, s in enumerate(todo, 1):
        e = s.entry
        sname = e["suite"]["name"]
        specs = [resolve_spec(a, s.path.parent.parent) for a in e["agents"]]  # stored relative to the board
        may_run = run == "all" or (run == "registered" and all(is_registered(a) for a in specs))
        say(
            f"attribution: {sname}: entry {i}/{len(todo)} ({e['name']}): "
            + ("running or reading its diagnostic suites" if may_run else "cached diagnostics only")
        )
        base_rows = get_refs(sname)[BASE_SPEC]
        diags: dict[str, list[dict[str, Any]] | None] = {}
        for kind, d in diagnostics_of(sname).items():
            try:
                diags[kind] = _rows_of(specs, d, may_run, workers, False)
            except ValueError as exc:  # an agent that cannot be built here: not measured, said so
                say(f"attribution: {e['name']} on {d.name}: not measured ({exc})")
                diags[kind] = None
        out[s.path] = attribution_from_rows(e["name"], e["results"], diags, base_rows, sname)
    return out


# ----- command line -----------------------------------------------------------------------------
def _fmt(agg: Mapping[str, Any] | None) -> str:
    if agg is None:
        return "not measured"
    return f"{agg['iqm']:+.1f} [{agg['ci'][0]:+.1f}, {agg['ci'][1]:+.1f}]"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def table_markdown(attributions: Sequence[Attribution]) -> str:
    """The attributions as a Markdown table (score, frictionless, exact, shares, diagnostic terminations).

    Parameters
    ----------
    attributions : sequence of Attribution
        The rows.

    Returns
    -------
    str
        The table, preceded by the perfect tracker's score.
    """
    if not attributions:
        return ""
    lines = [
        f"perfect tracker on {attributions[0].suite}: {attributions[0].perfect:.1f}",
        "",
        "| agent | score | frictionless | exact sensing | friction share | sensing share | terminated (f / e) |",
        "|---|---|---|---|---|---|---|",
    ]
    for a in attributions:
        term = " / ".join(
            "–" if a.diagnostics.get(k) is None else f"{a.diagnostics[k]['terminated']}/{a.diagnostics[k]['episodes']}"  # type: ignore[index]
            for k in KINDS
        )
        lines.append(
            f"| {a.name} | {_fmt(a.score)} | {_fmt(a.diagnostics.get('frictionless'))} | "
            f"{_fmt(a.diagnostics.get('exact'))} | {_pct(a.friction_share)} | {_pct(a.sensing_share)} | {term} |"
        )
    return "\n".join(lines)


def add_attribution_arguments(parser: argparse.ArgumentParser, workers: Any = int) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench attribution`` to ``parser`` (and set ``func``).

    ``dhc-bench attribution [SPEC ...] [--suite S] [--entry FILE]`` prints the attribution table
    of agents (:func:`table_markdown`, or JSON with ``--json``): registered names or saved-agent
    folders (default every registered spec, unless ``--entry`` is given); ``--entry FILE`` takes an
    entry's agents with its stored rows (their diagnostic rows are cached for the board).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("attribution")``.
    workers : callable
        The argparse ``type`` of ``--workers`` (the command line passes its range check).

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    p = parser
    p.add_argument("agents", nargs="*", help="registered names or saved-agent folders (default: every registered)")
    p.add_argument("--suite", default="standard", help="suite attributed (default: standard)")
    p.add_argument("--workers", type=workers, default=None, help="worker processes (default 2)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument(
        "--entry",
        action="append",
        default=[],
        help="an entry file: its agents (e.g. every training seed) on its suite, with its stored rows (repeatable)",
    )
    p.set_defaults(func=_cmd_attribution)
    return p


def _cmd_attribution(a: argparse.Namespace) -> int:
    from dhc_bench.agents.registry import registered
    from dhc_bench.board.submission import resolve_spec

    out = []
    for path in a.entry:
        e = json.loads(Path(path).read_text())
        print(f"attribution: entry {e['name']} ({len(e['agents'])} agents)", file=sys.stderr, flush=True)
        specs = [resolve_spec(s, Path(path).resolve().parent.parent) for s in e["agents"]]  # relative to its board
        out.append(
            attribution(specs, e["suite"]["name"], rows=e["results"], name=e["name"], workers=a.workers, progress=True)
        )
    specs = a.agents or ([] if a.entry else registered())
    for i, spec in enumerate(specs, 1):
        print(f"attribution: {spec} ({i}/{len(specs)})", file=sys.stderr, flush=True)
        out.append(attribution(spec, a.suite, workers=a.workers, progress=True))
    print(json.dumps([x.to_dict() for x in out], indent=1) if a.json else table_markdown(out))
    return 0
