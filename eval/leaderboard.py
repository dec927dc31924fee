"""The shared leaderboard: one validated JSON file per entry, rendered as Markdown and HTML.

Layout of a leaderboard folder (default ``leaderboard/``)::

    entries/*.json    one file per submission (schema :data:`SCHEMA_VERSION`)
    README.md         the rendered table (``dhc-bench leaderboard``)
    index.html        the same table with per-task trajectory plots
    plots/*.png       the plots of index.html

Submissions never overwrite one another: each is written to a temporary file in ``entries/`` and
renamed atomically to a unique name, so concurrent submits all land, whole. An entry that fails
validation is reported with its file and the field at fault, and the others still render; an
entry evaluated on a suite whose definition has changed since (its hash differs) is shown apart,
never mixed into the ranking.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import os
import platform
import re
import subprocess
import tempfile
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.eval.scores import aggregate, normalized_score
from dhc_bench.eval.suite import Cell, CellResult, Suite, get_suite, run_suite

__all__ = [
    "SCHEMA_VERSION",
    "EntryError",
    "LoadedEntry",
    "build_entry",
    "load_entries",
    "render",
    "render_markdown",
    "submit",
    "validate_entry",
    "verify_entry",
]

SCHEMA_VERSION = 1
KINDS = ("fixed", "residual", "rl")
SCORE_METRIC = "iae"
REFERENCE_SPECS = ("pid:B", "adaptive")
#: Length of the suite's episodes [s] (2000 steps of 1 ms).
EPISODE_TIME = 2.0
_PACKAGES = ("dhc-bench", "numpy", "numba", "scipy", "gymnasium", "stable-baselines3", "torch")


class EntryError(ValueError):
    """An entry that does not validate: names the file and the field at fault."""

    def __init__(self, field: str, message: str, file: str | Path | None = None) -> None:
        self.field, self.file = field, None if file is None else str(file)
        where = f"{self.file}: " if self.file else ""
        super().__init__(f"{where}field {field!r}: {message}")


# ----- provenance ---------------------------------------------------------------------------------
def code_version() -> str:
    """``git describe --always --dirty`` of the source tree, or the package version outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty"], cwd=root, capture_output=True, text=True, timeout=10, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return f"dhc-bench {_version('dhc-bench')}"


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "not installed"


def provenance(model_hashes: Sequence[str | None], suite: Suite) -> dict[str, Any]:
    """Code version, suite hash, package versions, date and model hashes of a submission."""
    return {
        "code_version": code_version(),
        "suite_hash": suite.hash,
        "packages": {p: _version(p) for p in _PACKAGES},
        "python": platform.python_version(),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "model_hashes": list(model_hashes),
    }


# ----- building an entry --------------------------------------------------------------------------
def _cell_key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    return (row["env_id"], row["scenario"], int(row["seed"]))


def scored_cost(row: Mapping[str, Any]) -> float:
    """The cost J a cell is scored on: its IAE [m s], extended past a termination.

    A terminated episode's IAE covers only the time it lasted, which would reward leaving the safe
    range early; it is scored as if the piston stayed where it left, ``J = IAE + |e_end| (T - t_end)``
    with ``T`` = :data:`EPISODE_TIME`.
    """
    m = row["metrics"]
    j = m[SCORE_METRIC]
    if j is None:
        raise EntryError("metrics.iae", f"is null in cell {_cell_key(row)}")
    if row.get("terminated"):
        j += abs(m.get("final_abs_error") or 0.0) * max(0.0, EPISODE_TIME - (m.get("t_end") or 0.0))
    return float(j)


def compute_scores(
    results: Sequence[Mapping[str, Any]], references: Mapping[str, Sequence[Mapping[str, Any]]]
) -> dict[str, Any]:
    """Per-row normalized IAE scores and their per-task and overall aggregates.

    :param results: result rows of the entry (``env_id, task, scenario, seed, metrics``).
    :param references: ``{"pid:B": rows, "adaptive": rows}`` on the same suite.
    :return: ``{"metric", "rows": [score per row], "per_task": {task: agg}, "per_scenario": ...,
        "overall": agg}``.
    """
    ref = {spec: {_cell_key(r): scored_cost(r) for r in rows} for spec, rows in references.items()}
    per_row: list[float] = []
    for r in results:
        key = _cell_key(r)
        if key not in ref["pid:B"] or key not in ref["adaptive"]:
            raise EntryError("results", f"cell {key} has no reference result")
        per_row.append(normalized_score(scored_cost(r), ref["pid:B"][key], ref["adaptive"][key]))
    tasks = sorted({r["task"] for r in results})
    scen = sorted({(r["task"], r["scenario"]) for r in results})
    sc = np.array(per_row)
    return {
        "metric": SCORE_METRIC,
        "rows": per_row,
        "per_task": {t: aggregate(sc[[r["task"] == t for r in results]]).to_dict() for t in tasks},
        "per_scenario": {
            f"{t}/{s}": aggregate(sc[[(r["task"], r["scenario"]) == (t, s) for r in results]]).to_dict()
            for t, s in scen
        },
        "overall": aggregate(sc).to_dict(),
    }


def reference_results(suite: Suite, root: str | Path | None = None, workers: int | None = None) -> dict[str, list]:
    """Reference rows (PID-B, adaptive) on ``suite``: from shipped entries if they match, else run."""
    found: dict[str, list] = {}
    if root is not None:
        for le in load_entries(root)[0]:
            e = le.entry
            if e["suite"]["hash"] == suite.hash and e["agents"] in (["pid:B"], ["adaptive"]):
                found.setdefault(e["agents"][0], e["results"])
    for spec in REFERENCE_SPECS:
        if spec not in found:
            found[spec] = [r.to_dict() for r in run_suite(spec, suite, workers=workers, progress=False)]
    return found


def build_entry(
    agent_specs: Sequence[str],
    suite: str | Suite = "standard",
    results: Sequence[Sequence[CellResult]] | None = None,
    name: str | None = None,
    training: Mapping[str, Any] | None = None,
    references: Mapping[str, Sequence[Mapping[str, Any]]] | None = None,
    workers: int | None = None,
    progress: bool = True,
    root: str | Path | None = None,
) -> dict[str, Any]:
    """Evaluate agents (e.g. one per training seed) on a suite and build their leaderboard entry.

    :param agent_specs: agent names or saved-agent folders; several = one submission of several
        training seeds, reported together.
    :param suite: the suite.
    :param results: precomputed results per agent (default: run the suite).
    :param name: entry name (default: the agent card's).
    :param training: training budget and config summary, if any.
    :param references: reference rows (default: :func:`reference_results`).
    :param workers: worker processes.
    :param progress: progress bars.
    :param root: leaderboard folder whose reference entries (PID-B, adaptive) may be reused.
    """
    from dhc_bench.agents.registry import agent_card

    s = get_suite(suite)
    specs = list(agent_specs)
    if not specs:
        raise ValueError("agent_specs must name at least one agent")
    cards = [agent_card(sp) for sp in specs]
    if results is None:
        results = [run_suite(sp, s, workers=workers, progress=progress) for sp in specs]
    rows = []
    for i, res in enumerate(results):
        for r in res:
            rows.append({**r.to_dict(), "agent_index": i})
    refs = references if references is not None else reference_results(s, root=root, workers=workers)
    card = cards[0]
    train = dict(training) if training is not None else card.get("training")
    if training is None and train is not None and len(cards) > 1:
        train = {**train, "seeds": [(c.get("training") or {}).get("seed") for c in cards]}
        train.pop("seed", None)
    entry = {
        "schema_version": SCHEMA_VERSION,
        "name": name or card["name"],
        "kind": card["kind"],
        "base": card["base"],
        "agents": specs,
        "observes": card["observes"],
        "knows": card["knows"],
        "training": train,
        "suite": {"name": s.name, "version": s.version, "hash": s.hash},
        "results": rows,
        "scores": compute_scores(rows, refs),
        "provenance": provenance([c["model_hash"] for c in cards], s),
    }
    validate_entry(entry)
    return entry


# ----- validation ---------------------------------------------------------------------------------
def _need(entry: Mapping[str, Any], key: str, types: type | tuple[type, ...], file: Any, where: str = "") -> Any:
    full = f"{where}{key}"
    if key not in entry:
        raise EntryError(full, "missing", file)
    val = entry[key]
    if not isinstance(val, types) or isinstance(val, bool):
        tn = types.__name__ if isinstance(types, type) else " or ".join(t.__name__ for t in types)
        raise EntryError(full, f"must be {tn}, got {type(val).__name__}", file)
    return val


def validate_entry(entry: Any, file: str | Path | None = None) -> None:
    """Check an entry against the schema; raise :class:`EntryError` naming the field at fault."""
    if not isinstance(entry, Mapping):
        raise EntryError("<root>", f"an entry must be a JSON object, got {type(entry).__name__}", file)
    ver = _need(entry, "schema_version", int, file)
    if ver != SCHEMA_VERSION:
        raise EntryError("schema_version", f"must be {SCHEMA_VERSION}, got {ver}", file)
    name = _need(entry, "name", str, file)
    if not name.strip():
        raise EntryError("name", "must not be empty", file)
    kind = _need(entry, "kind", str, file)
    if kind not in KINDS:
        raise EntryError("kind", f"must be one of {list(KINDS)}, got {kind!r}", file)
    if entry.get("base") is not None and not isinstance(entry["base"], str):
        raise EntryError("base", "must be a string or null", file)
    if kind == "residual" and not entry.get("base"):
        raise EntryError("base", "a residual entry must name its base controller", file)
    agents = _need(entry, "agents", list, file)
    if not agents or not all(isinstance(a, str) for a in agents):
        raise EntryError("agents", "must be a non-empty list of agent specs", file)
    _need(entry, "observes", list, file)
    _need(entry, "knows", str, file)
    if entry.get("training") is not None and not isinstance(entry["training"], Mapping):
        raise EntryError("training", "must be an object or null", file)
    suite = _need(entry, "suite", Mapping, file)
    for k, t in (("name", str), ("version", int), ("hash", str)):
        _need(suite, k, t, file, "suite.")
    results = _need(entry, "results", list, file)
    if not results:
        raise EntryError("results", "must not be empty", file)
    for i, r in enumerate(results):
        where = f"results[{i}]."
        if not isinstance(r, Mapping):
            raise EntryError(f"results[{i}]", "must be an object", file)
        for k, t in (("env_id", str), ("task", str), ("scenario", str), ("seed", int), ("metrics", Mapping)):
            _need(r, k, t, file, where)
        idx = r.get("agent_index", 0)
        if not isinstance(idx, int) or not 0 <= idx < len(agents):
            raise EntryError(f"{where}agent_index", f"must be an integer in [0, {len(agents) - 1}]", file)
        for mk, mv in r["metrics"].items():
            if mv is not None and (not isinstance(mv, (int, float)) or isinstance(mv, bool) or not math.isfinite(mv)):
                raise EntryError(f"{where}metrics.{mk}", f"must be a finite number or null, got {mv!r}", file)
        if SCORE_METRIC not in r["metrics"]:
            raise EntryError(f"{where}metrics.{SCORE_METRIC}", "missing", file)
    scores = _need(entry, "scores", Mapping, file)
    rows = _need(scores, "rows", list, file, "scores.")
    if len(rows) != len(results):
        raise EntryError("scores.rows", f"must have one score per result ({len(results)}), got {len(rows)}", file)
    overall = _need(scores, "overall", Mapping, file, "scores.")
    for k in ("iqm", "ci", "n"):
        _need(overall, k, (int, float, list), file, "scores.overall.")
    _need(scores, "per_task", Mapping, file, "scores.")
    prov = _need(entry, "provenance", Mapping, file)
    for k in ("code_version", "suite_hash", "packages", "date"):
        if k not in prov:
            raise EntryError(f"provenance.{k}", "missing", file)
    if prov["suite_hash"] != suite["hash"]:
        raise EntryError("provenance.suite_hash", "differs from suite.hash", file)


# ----- storage ------------------------------------------------------------------------------------
def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-").lower() or "entry"


def submit(entry: Mapping[str, Any], root: str | Path = "leaderboard") -> Path:
    """Validate and write an entry under ``root/entries/`` atomically, under a unique name.

    :return: the path of the new file.
    """
    validate_entry(entry)
    folder = Path(root) / "entries"
    folder.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S")
    final = folder / f"{_slug(entry['name'])}-{stamp}-{uuid.uuid4().hex[:8]}.json"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(entry, fh, indent=1, sort_keys=False, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return final


@dataclass
class LoadedEntry:
    """An entry read from disk, with its path and whether its suite is the current one."""

    path: Path
    entry: dict[str, Any]
    stale: bool = False


def load_entries(root: str | Path = "leaderboard") -> tuple[list[LoadedEntry], list[EntryError]]:
    """Read every entry; return the valid ones and the errors of the others (nothing raises)."""
    folder = Path(root) / "entries"
    good: list[LoadedEntry] = []
    bad: list[EntryError] = []
    for path in sorted(folder.glob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            bad.append(EntryError("<file>", f"not valid JSON ({exc})", path))
            continue
        try:
            validate_entry(data, path)
        except EntryError as exc:
            bad.append(exc)
            continue
        try:
            current = get_suite(data["suite"]["name"]).hash
        except ValueError:
            current = None
        good.append(LoadedEntry(path, data, stale=current != data["suite"]["hash"]))
    return good, bad


# ----- verification -------------------------------------------------------------------------------
@dataclass
class VerifyReport:
    """Outcome of :func:`verify_entry`."""

    ok: bool
    checked: int
    problems: list[str] = field(default_factory=list)


def verify_entry(
    path: str | Path, rtol: float = 1e-9, atol: float = 1e-15, workers: int | None = None, progress: bool = True
) -> VerifyReport:
    """Re-run an entry's agents on its cells and check that every metric reproduces.

    :param path: the entry's JSON file.
    :param rtol: relative tolerance on each metric.
    :param atol: absolute tolerance on each metric [SI].
    """
    from dhc_bench.agents.registry import files_hash

    path = Path(path)
    entry = json.loads(path.read_text())
    validate_entry(entry, path)
    problems: list[str] = []
    suite = get_suite(entry["suite"]["name"])
    if suite.hash != entry["suite"]["hash"]:
        problems.append(f"suite {suite.name!r} changed since the entry (hash {entry['suite']['hash']} != {suite.hash})")
    for spec, h in zip(entry["agents"], entry["provenance"].get("model_hashes", []), strict=False):
        if h is not None and Path(spec).is_dir() and files_hash(spec) != h:
            problems.append(f"model files of {spec} differ from the submitted ones (hash mismatch)")
    checked = 0
    for i, spec in enumerate(entry["agents"]):
        rows = [r for r in entry["results"] if r.get("agent_index", 0) == i]
        cells = [Cell(r["env_id"], r["scenario"], r["seed"]) for r in rows]
        fresh = run_suite(spec, suite, workers=workers, progress=progress, cells=cells)
        for r, f in zip(rows, fresh, strict=True):
            new = f.to_dict()["metrics"]
            for k, old in r["metrics"].items():
                checked += 1
                nv = new.get(k)
                if (old is None) != (nv is None) or (
                    old is not None and not math.isclose(old, nv, rel_tol=rtol, abs_tol=atol)
                ):
                    problems.append(f"{spec} {r['env_id']} {r['scenario']} seed {r['seed']}: {k} {old!r} -> {nv!r}")
    return VerifyReport(not problems, checked, problems)


# ----- rendering ----------------------------------------------------------------------------------
def _fmt_agg(agg: Mapping[str, Any]) -> str:
    lo, hi = agg["ci"]
    return f"{agg['iqm']:.1f} [{lo:.1f}, {hi:.1f}]"


def _table_rows(entries: Iterable[LoadedEntry]) -> list[dict[str, str]]:
    rows = []
    ranked = sorted(entries, key=lambda le: -le.entry["scores"]["overall"]["iqm"])
    for rank, le in enumerate(ranked, 1):
        e = le.entry
        pt = e["scores"]["per_task"]
        seeds = sorted({r["seed"] for r in e["results"]})
        n_agents = len(e["agents"])
        rows.append(
            {
                "rank": str(rank),
                "name": e["name"],
                "kind": e["kind"] + (f" on {e['base']}" if e.get("base") else ""),
                "score": _fmt_agg(e["scores"]["overall"]),
                **{t: _fmt_agg(pt[t]) if t in pt else "–" for t in ("step", "ramp", "triangle")},
                "episodes": str(len(e["results"])),
                "seeds": f"{len(seeds)} eval" + (f" x {n_agents} train" if n_agents > 1 else ""),
                "terminated": str(sum(bool(r.get("terminated")) for r in e["results"])),
                "observes": ", ".join(e["observes"]),
                "knows": e["knows"],
                "date": e["provenance"]["date"][:10],
                "file": le.path.name,
            }
        )
    return rows


COLUMNS = [
    ("rank", "#"),
    ("name", "agent"),
    ("kind", "kind"),
    ("score", "score IQM [95% CI]"),
    ("step", "step"),
    ("ramp", "ramp"),
    ("triangle", "triangle"),
    ("episodes", "episodes"),
    ("seeds", "seeds"),
    ("terminated", "terminated"),
    ("observes", "observes"),
    ("knows", "knows"),
    ("date", "date"),
]


def render_markdown(entries: Sequence[LoadedEntry], errors: Sequence[EntryError]) -> str:
    """The leaderboard table as Markdown, with stale and rejected entries listed apart."""
    current = [e for e in entries if not e.stale]
    stale = [e for e in entries if e.stale]
    lines = [
        "# dhc-bench leaderboard",
        "",
        "Normalized score on the IAE of each (task, scenario, seed) cell: "
        "`100 (J_PID-B - J) / (J_PID-B - J_adaptive)` (PID-B 0, adaptive LuGre compensation 100); "
        "IQM over cells with a 95 % bootstrap interval. Higher is better. "
        "Generated by `dhc-bench leaderboard`; do not edit by hand.",
        "",
    ]
    suites = sorted({(e.entry["suite"]["name"], e.entry["suite"]["hash"]) for e in current})
    for sname, shash in suites:
        group = [e for e in current if e.entry["suite"]["name"] == sname]
        lines += [f"## suite `{sname}` (hash `{shash}`)", ""]
        lines.append("| " + " | ".join(h for _, h in COLUMNS) + " |")
        lines.append("|" + "---|" * len(COLUMNS))
        for row in _table_rows(group):
            lines.append("| " + " | ".join(row[k].replace("|", "/") for k, _ in COLUMNS) + " |")
        lines.append("")
    if stale:
        lines += ["## stale entries (their suite's definition has changed; not ranked)", ""]
        for e in stale:
            lines.append(f"- `{e.path.name}`: {e.entry['name']} (suite hash {e.entry['suite']['hash']})")
        lines.append("")
    if errors:
        lines += ["## rejected entries (failed validation)", ""]
        for err in errors:
            lines.append(f"- `{Path(err.file).name if err.file else '?'}`: field `{err.field}`: {err}")
        lines.append("")
    return "\n".join(lines)


def _plot_tasks(entries: Sequence[LoadedEntry], out: Path) -> list[Path]:
    """Per-task tracking-error plots of the entries' first agents (drift none, seed 0)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dhc_bench.agents.registry import make_agent
    from dhc_bench.eval.rollout import rollout

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for env_id, task in (("DHC-Step-v0", "step"), ("DHC-Ramp-v0", "ramp"), ("DHC-Triangle-v0", "triangle")):
        fig, ax = plt.subplots(figsize=(8, 3.2))
        for i, le in enumerate(sorted(entries, key=lambda le: -le.entry["scores"]["overall"]["iqm"])):
            spec = le.entry["agents"][0]
            try:
                ep = rollout(lambda env, s=spec: make_agent(s, env), env_id, seed=0)
            except (ValueError, OSError) as exc:  # an agent that cannot be built here is skipped, named
                ax.plot([], [], label=f"{le.entry['name']} (not run: {exc})")
                continue
            t = ep.column("t")
            ax.plot(t, (ep.column("x_ref") - ep.column("x")) * 1e6, lw=1, color=f"C{i % 10}", label=le.entry["name"])
        ax.set_xlabel("t [s]")
        ax.set_ylabel("error x_ref - x [um]")
        ax.set_title(f"{env_id}, drift none, seed 0", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        p = out / f"{task}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def render_html(entries: Sequence[LoadedEntry], errors: Sequence[EntryError], plots: Sequence[Path], root: Path) -> str:
    """The leaderboard as a self-contained HTML page (plots referenced relative to ``root``)."""
    current = [e for e in entries if not e.stale]
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in COLUMNS)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(row[k])}</td>" for k, _ in COLUMNS) + "</tr>"
        for row in _table_rows(current)
    )
    errs = "".join(f"<li><code>{html.escape(str(e))}</code></li>" for e in errors)
    imgs = "".join(f'<figure><img src="{html.escape(str(p.relative_to(root)))}" width="800"></figure>' for p in plots)
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>dhc-bench leaderboard</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:4px 8px;font-size:13px}}th{{background:#eee}}</style></head>
<body><h1>dhc-bench leaderboard</h1>
<p>Normalized score on IAE per (task, scenario, seed) cell: 100 (J<sub>PID-B</sub> - J) / (J<sub>PID-B</sub> -
J<sub>adaptive</sub>); IQM with 95 % bootstrap interval. Higher is better.</p>
<table><tr>{head}</tr>{body}</table>
{"<h2>Rejected entries</h2><ul>" + errs + "</ul>" if errors else ""}
<h2>Tracking error of each entry (drift none, seed 0)</h2>{imgs}
</body></html>
"""


def render(root: str | Path = "leaderboard", plots: bool = True) -> tuple[Path, list[EntryError]]:
    """Render ``README.md`` (and ``index.html`` with plots) of a leaderboard folder.

    :return: the README's path and the validation errors found (also listed in the README).
    """
    root = Path(root)
    entries, errors = load_entries(root)
    md = render_markdown(entries, errors)
    readme = root / "README.md"
    readme.write_text(md)
    plot_paths = _plot_tasks([e for e in entries if not e.stale], root / "plots") if plots and entries else []
    (root / "index.html").write_text(render_html(entries, errors, plot_paths, root))
    return readme, errors
