"""Leaderboard entries: the schema of an entry file, its validation, and the folder they are stored in.

Layout of a leaderboard folder (default ``leaderboard/``)::

    entries/*.json    one file per submission (schema :data:`SCHEMA_VERSION`)
    README.md         the rendered table (``dhc-bench leaderboard``, :mod:`dhc_bench.reports.leaderboard`)
    index.html        the same table with per-task trajectory plots
    plots/*.png       the plots of index.html

Submissions never overwrite one another: each is written to a temporary file in ``entries/`` and
renamed atomically to a unique name, so concurrent submits all land, whole. An entry that fails
validation is reported with its file and the field at fault, and the others still render; an
entry evaluated on a suite whose definition has changed since (its hash differs) is marked stale,
never mixed into the ranking. Entries are built by :mod:`dhc_bench.eval.submission` and checked
by :mod:`dhc_bench.eval.verify`; the scoring rules are in ``docs/scoring.md``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import tempfile
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dhc_bench.eval.suite import get_suite

__all__ = [
    "KINDS",
    "SCHEMA_VERSION",
    "SCORE_METRIC",
    "EntryError",
    "LoadedEntry",
    "load_entries",
    "submit",
    "validate_entry",
]

#: Version of the entry schema; bumped whenever it changes.
SCHEMA_VERSION = 1
#: Kinds of agent an entry may hold.
KINDS = ("fixed", "residual", "rl")
#: The metric every result row must carry and every cell is scored on.
SCORE_METRIC = "iae"


class EntryError(ValueError):
    """An entry that does not validate: names the file and the field at fault."""

    def __init__(self, field: str, message: str, file: str | Path | None = None) -> None:
        self.field, self.file = field, None if file is None else str(file)
        where = f"{self.file}: " if self.file else ""
        super().__init__(f"{where}field {field!r}: {message}")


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
    """Check an entry against the schema; raise :class:`EntryError` naming the field at fault.

    Parameters
    ----------
    entry : object
        The parsed JSON of an entry.
    file : str or Path, optional
        Its file, named in the error.

    Raises
    ------
    EntryError
        For the first field at fault (missing, wrong type, a non-finite metric, ...).
    """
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


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-").lower() or "entry"


def submit(entry: Mapping[str, Any], root: str | Path = "leaderboard") -> Path:
    """Validate and write an entry under ``root/entries/`` atomically, under a unique name.

    Parameters
    ----------
    entry : mapping
        The entry (validated first: :class:`EntryError` if it does not).
    root : str or Path
        The leaderboard folder.

    Returns
    -------
    Path
        The path of the new file.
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
    """An entry read from disk, with its path and whether its suite is the current one.

    Attributes
    ----------
    path : Path
        The entry's file.
    entry : dict
        Its parsed, validated content.
    stale : bool
        Whether it was evaluated on an earlier definition of its suite (a different hash).
    """

    path: Path
    entry: dict[str, Any]
    stale: bool = False


def load_entries(root: str | Path = "leaderboard") -> tuple[list[LoadedEntry], list[EntryError]]:
    """Read every entry; return the valid ones and the errors of the others (nothing raises).

    Parameters
    ----------
    root : str or Path
        The leaderboard folder (its ``entries/*.json`` are read).

    Returns
    -------
    tuple of (list of LoadedEntry, list of EntryError)
        The valid entries (``stale`` where their suite's hash is not the current one) and the
        errors of the others.
    """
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
