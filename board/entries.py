"""Leaderboard entries: the schema of an entry file, its safe reading, its validation, and their folder.

Layout of a leaderboard folder (default ``leaderboard/``)::

    entries/*.json    one file per submission (schema :data:`SCHEMA_VERSION`)
    README.md         the rendered table (``dhc-bench leaderboard``, :mod:`dhc_bench.reports.leaderboard`)
    index.html        the page: sortable table, breakdowns, score chart, provenance, trajectory plots
    SUBMITTING.md     the rules of a submission

The leaderboard trusts nothing it is sent. An entry file is read by :func:`read_entry_file`, which
refuses symlinks, anything but a regular file, files over :data:`MAX_ENTRY_BYTES`, text that is not
UTF-8, JSON nested deeper than :data:`MAX_DEPTH`, and NaN or infinite numbers anywhere; the parsed
entry is checked against one declarative schema (:func:`entry_schema`, :mod:`dhc_bench.agents.schema`)
and the cross-field rules of :func:`validate_entry`. Every problem is an :class:`EntryError` naming
the file and the field at fault, and one bad file never stops the others from rendering.

Stored aggregates (an entry's ``scores``) are never read: the page recomputes every score from the
per-cell metrics (:func:`dhc_bench.board.submission.score_results`). Submissions never overwrite one
another: each is written to a hidden temporary file in ``entries/`` (never listed as an entry) and
renamed atomically to a unique name, so concurrent submits all land, whole. An entry evaluated on
a suite whose definition has changed since (its hash differs) is marked stale, never ranked.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import stat
import tempfile
import uuid
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dhc_bench.agents import schema as sc
from dhc_bench.eval.stats import LEARNED_KINDS as _LEARNED
from dhc_bench.eval.stats import MIN_RANKED_SEEDS
from dhc_bench.eval.suite import Suite, get_suite

__all__ = [
    "KINDS",
    "LEARNED_KINDS",
    "MAX_DEPTH",
    "MAX_ENTRY_BYTES",
    "MIN_TRAINING_SEEDS",
    "SCHEMA_VERSION",
    "SCORED_METRICS",
    "SCORE_METRIC",
    "TEMP_MAX_AGE",
    "TEMP_PREFIX",
    "EntryError",
    "LoadedEntry",
    "coverage_problems",
    "entry_schema",
    "load_entries",
    "name_collision",
    "new_name_problem",
    "parse_entry_text",
    "read_entry_file",
    "slug",
    "submit",
    "sweep_temp_files",
    "validate_entry",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
]

#: Version of the entry schema; bumped whenever it changes.
SCHEMA_VERSION = 1
#: Kinds of agent an entry may hold.
KINDS = ("fixed", "residual", "rl")
#: Kinds that are trained, and so need :data:`MIN_TRAINING_SEEDS` seeds to be ranked (the tuple of
#: :data:`dhc_bench.eval.stats.LEARNED_KINDS`, their one owner).
LEARNED_KINDS: tuple[str, ...] = tuple(sorted(_LEARNED))
#: Training seeds a learned entry needs to be ranked; with fewer it is listed as provisional
#: (:data:`dhc_bench.eval.stats.MIN_RANKED_SEEDS`, its one owner; the rule is
#: :func:`dhc_bench.eval.scores.rank_status`).
MIN_TRAINING_SEEDS: int = MIN_RANKED_SEEDS
#: The metric every result row must carry and every cell is scored on.
SCORE_METRIC = "iae"
#: The metrics that feed a cell's score (``t_end`` and ``final_abs_error`` extend a terminated episode).
SCORED_METRICS = (SCORE_METRIC, "t_end", "final_abs_error")
#: Largest entry file read [bytes].
MAX_ENTRY_BYTES = 16 * 1024 * 1024
#: Deepest nesting of arrays and objects accepted in an entry file (the schema needs 4).
MAX_DEPTH = 32
#: Prefix of the temporary files of an in-flight :func:`submit`; such files are never entries.
TEMP_PREFIX = ".tmp-"
_MAX_TEXT = 2000  # characters of a free-text field
_MAX_NAME = 120  # characters of a name
_MAX_AGENTS = 256
_MAX_ROWS = 200_000
_HASH16 = r"[0-9a-f]{16}"


class EntryError(ValueError):
    """An entry that does not validate: names the file and the field at fault.

    Parameters
    ----------
    field : str
        The dotted field at fault (``"results[3].metrics.iae"``), ``"<file>"`` for a file that could
        not be read or parsed, ``"<root>"`` for the whole document.
    reason : str
        What is wrong.
    file : str or Path, optional
        The entry's file.
    """

    def __init__(self, field: str, reason: str, file: str | Path | None = None) -> None:
        self.field, self.reason, self.file = field, reason, None if file is None else str(file)
        where = f"{self.file}: " if self.file else ""
        super().__init__(f"{where}field {field!r}: {reason}")


# ----- schema -------------------------------------------------------------------------------------
def _nonblank(value: Any) -> str | None:
    return "must not be empty" if not value.strip() else None


def _max_len(n: int) -> Any:
    def rule(value: str) -> str | None:
        return f"must be at most {n} characters, got {len(value)}" if len(value) > n else None

    return rule


def _name_rule(value: str) -> str | None:
    return _nonblank(value) or _max_len(_MAX_NAME)(value)


def new_name_problem(value: Any) -> str | None:
    """What is wrong with the name of a new entry (non-empty printable text, at most 120 characters), or ``None``.

    Entries on the board are read more leniently (any non-blank text, escaped on the pages); a new
    submission's name must be printable.

    Parameters
    ----------
    value : Any
        The name.

    Returns
    -------
    str or None
        The reason, e.g. ``"must not be empty"``.
    """
    if not isinstance(value, str):
        return f"must be a string, got {type(value).__name__}"
    if not value.isprintable():
        return f"must be printable text (no control characters or line breaks), got {value[:40]!r}"
    return _name_rule(value)


def _agent_rule(value: str) -> str | None:
    """An agent spec: a built-in name or a folder relative to the board, never an absolute local path."""
    problem = _name_rule(value)
    if problem:
        return problem
    if os.path.isabs(value) or re.match(r"^[A-Za-z]:[\\/]", value) or value.startswith(("~", "\\")):
        return f"must be a built-in name or a folder relative to the board, not an absolute local path, got {value!r}"
    return None


def _iso_date(value: str) -> str | None:
    try:
        _dt.datetime.fromisoformat(value)
    except ValueError:
        return f"must be an ISO 8601 date, got {value[:40]!r}"
    return None


def entry_schema() -> sc.Field:
    """The declarative schema of an entry (cross-field rules: :func:`validate_entry`)."""
    text = sc.string(check=_max_len(_MAX_TEXT))
    result = sc.mapping(
        {
            "env_id": sc.string(check=_max_len(_MAX_NAME)),
            "task": sc.string(check=_max_len(_MAX_NAME)),
            "scenario": sc.string(check=_max_len(_MAX_NAME)),
            "seed": sc.integer(0, 2**63 - 1),
            "metrics": sc.mapping(values=sc.number(nullable=True)),
            "total_reward": sc.number(required=False, nullable=True),
            "terminated": sc.boolean(),
            "agent_index": sc.integer(0, _MAX_AGENTS - 1, required=False),
        }
    )
    return sc.mapping(
        {
            "schema_version": sc.integer(choices=[SCHEMA_VERSION]),
            "name": sc.string(check=_name_rule),
            "kind": sc.string(choices=KINDS),
            "base": sc.string(check=_name_rule, nullable=True),
            "agents": sc.array(sc.string(check=_agent_rule), min_items=1, max_items=_MAX_AGENTS),
            "observes": sc.array(sc.string(check=_max_len(_MAX_NAME)), max_items=64),
            "knows": text,
            "training": sc.mapping(
                {"seeds": sc.array(sc.integer(nullable=True), required=False, max_items=_MAX_AGENTS)},
                extra=True,
                nullable=True,
            ),
            "ranked": sc.boolean(required=False),
            "note": sc.string(check=_max_len(_MAX_TEXT), required=False),
            "suite": sc.mapping(
                {"name": sc.string(check=_name_rule), "version": sc.integer(0), "hash": sc.string(pattern=_HASH16)}
            ),
            "results": sc.array(result, min_items=1, max_items=_MAX_ROWS),
            # stored aggregates are informative only: never read, always recomputed from the results
            "scores": sc.anything(required=False),
            "provenance": sc.mapping(
                {
                    "code_version": sc.string(check=_max_len(_MAX_NAME)),
                    "suite_hash": sc.string(pattern=_HASH16),
                    "packages": sc.mapping(values=sc.string(check=_max_len(_MAX_NAME))),
                    "python": sc.string(check=_max_len(_MAX_NAME), required=False),
                    "date": sc.string(check=_iso_date),
                    "model_hashes": sc.array(sc.string(pattern=r"[0-9a-f]{64}", nullable=True), required=False),
                    # SHA-256 of each agent's weights file: training seeds are counted by distinct weights
                    "weight_hashes": sc.array(sc.string(pattern=r"[0-9a-f]{64}", nullable=True), required=False),
                }
            ),
        }
    )


_SCHEMA = entry_schema()


# ----- safe reading -------------------------------------------------------------------------------
def _walk_problem(data: Any, max_depth: int) -> tuple[str, str] | None:
    """The first (field, reason) of a too-deep nesting or a non-finite number, walking without recursion."""
    stack: list[tuple[Any, str, int]] = [(data, "", 1)]
    while stack:
        value, name, depth = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            return name or "<root>", f"must be a finite number, got {value!r}"
        if isinstance(value, (dict, list)):
            if depth > max_depth:
                return name or "<root>", f"is nested deeper than {max_depth} levels"
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in items:
                sub = f"{name}[{k}]" if isinstance(value, list) else (f"{name}.{k}" if name else str(k))
                stack.append((v, sub, depth + 1))
    return None


def parse_entry_text(text: str, file: str | Path | None = None) -> Any:
    """Parse JSON text with a nesting cap and no non-finite numbers.

    Parameters
    ----------
    text : str
        The JSON text.
    file : str or Path, optional
        Its file, named in the error.

    Returns
    -------
    Any
        The parsed document.

    Raises
    ------
    EntryError
        ``<file>`` for text nested deeper than :data:`MAX_DEPTH` or not JSON; the dotted field of a
        NaN or infinite number.
    """
    deepest = sc.json_depth(text, MAX_DEPTH)
    if deepest > MAX_DEPTH:
        raise EntryError("<file>", f"JSON nested more than the limit of {MAX_DEPTH} levels", file)
    try:
        data = json.loads(text)
    except RecursionError:
        raise EntryError("<file>", f"JSON nested deeper than the limit of {MAX_DEPTH}", file) from None
    except ValueError as exc:  # JSONDecodeError, and integers too long to convert
        raise EntryError("<file>", f"not valid JSON ({exc})", file) from None
    problem = _walk_problem(data, MAX_DEPTH)
    if problem:
        raise EntryError(*problem, file)
    return data


def read_entry_file(path: str | Path, max_bytes: int = MAX_ENTRY_BYTES) -> dict[str, Any]:
    """Read, parse and validate one entry file, refusing anything but a small regular UTF-8 JSON file.

    Parameters
    ----------
    path : str or Path
        The file.
    max_bytes : int
        Size cap [bytes].

    Returns
    -------
    dict
        The validated entry.

    Raises
    ------
    EntryError
        ``<file>`` for a symlink, a FIFO, a device or folder, a file over ``max_bytes``, text that is
        not UTF-8 or not JSON, too deep a nesting; the field at fault for an entry that does not validate.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except OSError as exc:
        raise EntryError("<file>", f"cannot be read ({exc.strerror})", path) from None
    if stat.S_ISLNK(st.st_mode):
        raise EntryError("<file>", "is a symbolic link (entries must be regular files)", path)
    if not stat.S_ISREG(st.st_mode):
        raise EntryError("<file>", "is not a regular file", path)
    if st.st_size > max_bytes:
        raise EntryError("<file>", f"has {st.st_size} bytes, more than the limit of {max_bytes}", path)
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:  # swapped for a symlink since the lstat (ELOOP), or unreadable
        raise EntryError("<file>", f"cannot be opened ({exc.strerror})", path) from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise EntryError("<file>", "is not a regular file", path)
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise EntryError("<file>", f"has more than the limit of {max_bytes} bytes", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise EntryError("<file>", f"is not UTF-8 text ({exc.reason} at byte {exc.start})", path) from None
    data = parse_entry_text(text, path)
    validate_entry(data, path)
    return data


# ----- validation ---------------------------------------------------------------------------------
def validate_entry(entry: Any, file: str | Path | None = None) -> None:
    """Check an entry against the schema and the cross-field rules; raise naming the field at fault.

    Parameters
    ----------
    entry : object
        The parsed JSON of an entry.
    file : str or Path, optional
        Its file, named in the error.

    Raises
    ------
    EntryError
        For the first field at fault (missing, wrong type, a non-finite number anywhere, an
        inconsistent flag, ...).
    """
    if not isinstance(entry, Mapping):
        raise EntryError("<root>", f"an entry must be a JSON object, got {type(entry).__name__}", file)
    problem = _walk_problem(entry, MAX_DEPTH)
    if problem:
        raise EntryError(*problem, file)
    try:
        sc.validate(entry, _SCHEMA, "entry")
    except sc.SchemaError as exc:
        raise EntryError(exc.field or "<root>", exc.reason, file) from None
    # cross-field rules
    if entry["kind"] == "residual" and not entry.get("base"):
        raise EntryError("base", "a residual entry must name its base controller", file)
    n_agents = len(entry["agents"])
    for i, r in enumerate(entry["results"]):
        _check_result_row(r, f"results[{i}]", n_agents, file)
    train = entry.get("training") or {}
    seeds = train.get("seeds")
    if seeds is not None and len(seeds) != n_agents:
        raise EntryError("training.seeds", f"must give one seed per agent ({n_agents}), got {len(seeds)}", file)
    prov = entry["provenance"]
    if prov["suite_hash"] != entry["suite"]["hash"]:
        raise EntryError("provenance.suite_hash", "differs from suite.hash", file)
    for key in ("model_hashes", "weight_hashes"):
        hashes = prov.get(key)
        if hashes is not None and len(hashes) != n_agents:
            raise EntryError(f"provenance.{key}", f"must give one hash per agent ({n_agents})", file)


def _check_result_row(r: Mapping[str, Any], where: str, n_agents: int, file: str | Path | None) -> None:
    """The cross-field rules of one result row (already schema-valid); raise naming its field at fault."""
    import dhc_env

    if r.get("agent_index", 0) >= n_agents:
        raise EntryError(f"{where}.agent_index", f"must be an integer in [0, {n_agents - 1}]", file)
    task = dhc_env.ENV_IDS.get(r["env_id"])
    if task is None:
        raise EntryError(f"{where}.env_id", f"is not a registered ID, got {r['env_id']!r}", file)
    if r["task"] != task:
        raise EntryError(f"{where}.task", f"must be {task!r} (the task of {r['env_id']}), got {r['task']!r}", file)
    if r["metrics"].get(SCORE_METRIC) is None:
        raise EntryError(f"{where}.metrics.{SCORE_METRIC}", "missing (every cell is scored on it)", file)
    flag = r["metrics"].get("terminated")
    if flag is not None and bool(flag) != r["terminated"]:
        raise EntryError(f"{where}.terminated", f"is {r['terminated']} but metrics.terminated is {flag}", file)
    if r["terminated"]:
        for k in SCORED_METRICS[1:]:
            if r["metrics"].get(k) is None:
                raise EntryError(f"{where}.metrics.{k}", "missing (a terminated cell is scored with it)", file)


def coverage_problems(entry: Mapping[str, Any], suite: Suite) -> list[str]:
    """What keeps an entry's results from covering every cell of ``suite`` exactly once per agent.

    Parameters
    ----------
    entry : mapping
        A validated entry.
    suite : Suite
        Its suite.

    Returns
    -------
    list of str
        One line per agent with missing, duplicate or foreign cells (empty: complete).
    """
    want = {(c.env_id, c.scenario, c.seed) for c in suite.cells()}
    problems = []
    for i, spec in enumerate(entry["agents"]):
        got = Counter((r["env_id"], r["scenario"], r["seed"]) for r in entry["results"] if r.get("agent_index", 0) == i)
        missing = sorted(want - set(got))
        dup = sorted(k for k, n in got.items() if n > 1)
        foreign = sorted(set(got) - want)
        for label, cells in (("missing", missing), ("duplicate", dup), ("foreign", foreign)):
            if cells:
                shown = ", ".join(f"{e} {s} seed {d}" for e, s, d in cells[:3]) + (" ..." if len(cells) > 3 else "")
                problems.append(f"agent {i} ({spec}): {len(cells)} {label} cell(s) of suite {suite.name!r}: {shown}")
    return problems


# ----- the folder ---------------------------------------------------------------------------------
def slug(text: str, limit: int | None = 60) -> str:
    """``text`` as a file-name part: every run of other characters than ASCII letters and digits made ``-``.

    Parameters
    ----------
    text : str
        The text (an entry's name, a cache key).
    limit : int, optional
        Longest result [characters]; ``None`` for no cut. Default 60.

    Returns
    -------
    str
        The lower-cased slug, stripped of ``-`` at both ends, or ``"entry"`` when nothing is left.

    Examples
    --------
    >>> slug("PPO residual, PID-B (10 seeds)")
    'ppo-residual-pid-b-10-seeds'
    """
    s = re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()
    return (s if limit is None else s[:limit]) or "entry"


def _name_key(name: str) -> str:
    return " ".join(name.split()).casefold()


def name_collision(
    entry: Mapping[str, Any], root: str | Path = "leaderboard", *, ignore: str | Path | None = None
) -> str | None:
    """Why an entry's name collides with another entry of the board, or ``None``.

    Two entries collide when their names are equal (case and spacing aside) and they hold
    different agents (model hashes for saved agents, specs for built-in ones): a name stands for one
    agent. The same agent under its name again (on another suite, or re-evaluated) is no collision.

    Parameters
    ----------
    entry : mapping
        The entry (``name``, ``agents``; ``provenance.model_hashes`` if known).
    root : str or Path
        The leaderboard folder.
    ignore : str or Path, optional
        A file of the board not to compare with (the entry's own).

    Returns
    -------
    str or None
        One line naming the other entry's file, or ``None``.
    """
    key = _name_key(str(entry["name"]))
    agents = list(entry["agents"])
    hashes = list((entry.get("provenance") or {}).get("model_hashes") or [])
    good, _ = load_entries(root)
    for le in good:
        if ignore is not None and Path(le.path).resolve() == Path(ignore).resolve():
            continue
        other = le.entry
        if _name_key(other["name"]) != key:
            continue
        o_hashes = list(other["provenance"].get("model_hashes") or [])
        if any(h is not None for h in hashes) and any(h is not None for h in o_hashes):
            same_agents = o_hashes == hashes  # saved agents: the same files
        else:
            same_agents = other["agents"] == agents  # built-in agents: the same specs
        if not same_agents:
            return (
                f"name {entry['name']!r} is taken by {le.path.name}, an entry of other agents "
                f"({', '.join(other['agents'][:2])}{' ...' if len(other['agents']) > 2 else ''}): give another --name"
            )
    return None


#: Age after which a leftover temporary file of a killed write is removed [s].
TEMP_MAX_AGE: float = 600.0


def sweep_temp_files(folder: str | Path, prefix: str = TEMP_PREFIX, max_age: float = TEMP_MAX_AGE) -> list[Path]:
    """Remove leftover temporary files of killed writes (``prefix*``) from ``folder``.

    A file is removed only if it is older than ``max_age`` and no live writer holds its lock (a
    writer locks its temporary file while it writes, :func:`write_bytes_atomic`), so an in-flight
    write is never touched.

    Parameters
    ----------
    folder : str or Path
        The folder (``entries/``).
    prefix : str
        Name prefix of the temporary files.
    max_age : float
        Minimum age of a removed file [s].

    Returns
    -------
    list of Path
        The files removed.
    """
    import time

    removed: list[Path] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        if not name.startswith(prefix):
            continue
        p = Path(folder) / name
        try:
            st = os.lstat(p)
            if not stat.S_ISREG(st.st_mode) or now - st.st_mtime < max_age:
                continue
            if not _unlocked(p):
                continue
            p.unlink()
            removed.append(p)
        except OSError:
            continue
    return removed


def _unlocked(path: Path) -> bool:
    """Whether no process holds the write lock of a temporary file (always true without ``fcntl``)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: the age alone decides
        return True
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    finally:
        os.close(fd)
    return True


def submit(entry: Mapping[str, Any], root: str | Path = "leaderboard") -> Path:
    """Validate and write an entry under ``root/entries/`` atomically, under a unique name.

    The content goes first to a hidden temporary file (:data:`TEMP_PREFIX`), which
    :func:`load_entries` never lists, then is renamed; a failed write removes it, and the
    temporary files that killed submits left behind are swept up first (:func:`sweep_temp_files`).
    An entry whose name is not printable (:func:`new_name_problem`) or collides with another
    entry's (:func:`name_collision`) is refused.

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
    problem = new_name_problem(entry["name"])
    if problem:
        raise EntryError("name", problem)
    folder = Path(root) / "entries"
    folder.mkdir(parents=True, exist_ok=True)
    sweep_temp_files(folder)
    clash = name_collision(entry, root)
    if clash:
        raise EntryError("name", clash)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S")
    final = folder / f"{slug(entry['name'])}-{stamp}-{uuid.uuid4().hex[:8]}.json"
    return write_json_atomic(final, entry, temp_prefix=TEMP_PREFIX, temp_suffix=".json", allow_nan=False)


def write_bytes_atomic(
    path: str | Path, data: bytes, *, temp_prefix: str | None = None, temp_suffix: str = ".tmp"
) -> Path:
    """Write ``data`` to ``path`` through a locked temporary file in the same folder and a rename.

    The bytes are flushed to disk before the rename, so ``path`` holds either its old content or
    the new one, whole, even if the process is killed; on any error (or an interruption) the
    temporary file is removed. While it is written, the temporary file holds an exclusive
    ``flock`` (POSIX), which tells :func:`sweep_temp_files` that its writer is alive.

    Parameters
    ----------
    path : str or Path
        The file; an existing one is replaced only once the new content is complete.
    data : bytes
        The content.
    temp_prefix : str, optional
        Name prefix of the temporary file; default ``".<name>."``.
    temp_suffix : str
        Name suffix of the temporary file.

    Returns
    -------
    Path
        ``path``.
    """
    p = Path(path)
    prefix = f".{p.name}." if temp_prefix is None else temp_prefix
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=prefix, suffix=temp_suffix)
    try:
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX
            pass
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            os.replace(tmp, p)  # under the lock: a sweeper never sees an unlocked, unfinished file
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def write_text_atomic(path: str | Path, text: str, *, temp_prefix: str | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_bytes_atomic`).

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        The content.
    temp_prefix : str, optional
        Name prefix of the temporary file; default ``".<name>."``.

    Returns
    -------
    Path
        ``path``.
    """
    return write_bytes_atomic(path, text.encode("utf-8"), temp_prefix=temp_prefix)


def write_json_atomic(
    path: str | Path,
    data: Any,
    *,
    temp_prefix: str | None = None,
    temp_suffix: str = ".tmp",
    allow_nan: bool = True,
) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (:func:`write_bytes_atomic`).

    The text is ``json.dump(data, indent=1)`` and a newline; on any error (a value that does not
    serialize, an interruption) ``path`` is left as it was and no temporary file remains.

    Parameters
    ----------
    path : str or Path
        The file; an existing one is replaced only once the new content is complete.
    data : Any
        JSON-serializable data.
    temp_prefix : str, optional
        Name prefix of the temporary file; default ``".<name>."``.
    temp_suffix : str
        Name suffix of the temporary file.
    allow_nan : bool
        Whether NaN and infinities may be written (``json.dump``'s ``allow_nan``).

    Returns
    -------
    Path
        ``path``.
    """
    text = json.dumps(data, indent=1, allow_nan=allow_nan) + "\n"
    return write_bytes_atomic(path, text.encode("utf-8"), temp_prefix=temp_prefix, temp_suffix=temp_suffix)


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
        Whether it was evaluated on an earlier definition of its suite (a different hash), or on
        a suite that is not registered.
    """

    path: Path
    entry: dict[str, Any]
    stale: bool = False


def load_entries(root: str | Path = "leaderboard") -> tuple[list[LoadedEntry], list[EntryError]]:
    """Read every entry; return the valid ones and the errors of the others (nothing raises).

    Hidden files (among them the temporary files of an in-flight :func:`submit`) are skipped. An
    entry on a current suite must cover each of its cells exactly once per agent.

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
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return good, bad
    for fname in names:
        if fname.startswith(".") or not fname.endswith(".json"):
            continue
        path = folder / fname
        try:
            data = read_entry_file(path)
            try:
                suite = get_suite(data["suite"]["name"])
            except ValueError:
                suite = None
            stale = suite is None or suite.hash != data["suite"]["hash"]
            if not stale:
                problems = coverage_problems(data, suite)
                if problems:
                    raise EntryError("results", "; ".join(problems), path)
        except EntryError as exc:
            bad.append(exc)
            continue
        except Exception as exc:  # one bad file must never stop the render
            bad.append(EntryError("<file>", f"could not be read ({type(exc).__name__}: {exc})", path))
            continue
        good.append(LoadedEntry(path, data, stale=stale))
    return good, bad
