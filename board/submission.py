"""Building a leaderboard entry: evaluate agents on a suite, score them against the references, record provenance.

Every (task, scenario, seed) cell is scored on its IAE, normalized between the references PID-B
(0) and the adaptive law (100) on the same cell (the rules in ``docs/scoring.md``). All scoring
goes through one function, :func:`score_results`, the only caller of :mod:`dhc_bench.eval.scores`
in the leaderboard: the page, the ranking and the entries' informative ``scores`` all come from it.
The references the leaderboard scores with are run here (:func:`trusted_references`, cached per
suite hash and source version), never read from submitted files.

One entry holds one agent, or several training seeds of one agent spec (:func:`check_one_spec`:
same algorithm, base, scale and architecture, different seeds).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.board.entries import (
    SCHEMA_VERSION,
    SCORE_METRIC,
    EntryError,
    new_name_problem,
    slug,
    validate_entry,
)
from dhc_bench.eval.scores import (
    BASE_SPEC,
    COST_COMPONENTS,
    SCALE_VERSION,
    aggregate,
    aggregate_entry,
    base_spec,
    card_reference,
)
from dhc_bench.eval.suite import CellResult, Suite, get_suite, run_suite

__all__ = [
    "EPISODE_TIME",
    "REFERENCE_SPECS",
    "SCORE_DESCRIPTION",
    "board_spec",
    "build_entry",
    "check_one_spec",
    "clear_score_memo",
    "code_version",
    "compute_scores",
    "provenance",
    "reference_cache_path",
    "reference_results",
    "resolve_spec",
    "score_results",
    "scored_cost",
    "trusted_references",
    "weights_hash",
]

#: The reference agents of the normalized score: 0 and 100.
REFERENCE_SPECS = (BASE_SPEC,)
#: The score's definition in words, shown on the leaderboard pages (changes with :func:`score_results`).
SCORE_DESCRIPTION = (
    "Scale v1 (docs/scoring.md): each (task, scenario, seed) cell is scored on its task's friction costs after the "
    "start transient, as 100 log(J_base / J) / log(J_base / J_floor) against the suite's zero, pid+ff (PID-B with "
    "static friction and load feed-forward on the nominal model; its tuned preset pid+ff:tuned on the v2 suites: 0) "
    "and a stated floor (half an encoder count: 100), and "
    "-100 at 100x worse than the base or on a termination; IQM over cells with a stratified bootstrap 95 % interval "
    "over training seeds and evaluation seeds. Higher is better."
)
#: Length of the suite's episodes [s] (2000 steps of 1 ms).
EPISODE_TIME = 2.0
_PACKAGES = ("dhc-bench", "numpy", "numba", "scipy", "gymnasium", "stable-baselines3", "torch")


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
    """Code version, suite hash, package versions, date and model hashes of a submission.

    Parameters
    ----------
    model_hashes : sequence of str or None
        Hash of each agent's model files (``None`` for a fixed controller).
    suite : Suite
        The suite evaluated.

    Returns
    -------
    dict
        The entry's ``provenance`` field.
    """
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

    Parameters
    ----------
    row : mapping
        A result row: ``metrics`` (``iae`` [m s], ``final_abs_error`` [m], ``t_end`` [s]) and
        ``terminated``.

    Returns
    -------
    float
        The cost J [m s], >= 0.

    Raises
    ------
    EntryError
        When the row's ``metrics.iae`` is null.
    """
    m = row["metrics"]
    j = m[SCORE_METRIC]
    if j is None:
        raise EntryError("metrics.iae", f"is null in cell {_cell_key(row)}")
    if row.get("terminated"):
        j += abs(m.get("final_abs_error") or 0.0) * max(0.0, EPISODE_TIME - (m.get("t_end") or 0.0))
    return float(j)


def score_results(
    results: Sequence[Mapping[str, Any]], references: Mapping[str, Sequence[Mapping[str, Any]]]
) -> dict[str, Any]:
    """Every score of an entry, from its per-cell metrics: per row, per task, per scenario, overall.

    The one place the leaderboard scores anything (:mod:`dhc_bench.eval.scores`, scale v1): a
    change of the score's scale changes only this function.

    Parameters
    ----------
    results : sequence of mapping
        Result rows of the entry (``env_id, task, scenario, seed, metrics, terminated`` and
        ``agent_index``, the training seed of the row).
    references : mapping
        ``{BASE_SPEC: rows}``, the base's rows on the same suite.

    Returns
    -------
    dict
        ``{"metric", "scale", "rows": [score per row], "per_task": {task: agg}, "per_scenario":
        {"task/scenario": agg}, "overall": agg, "per_seed", "worst_seed", "optimality_gap",
        "prob_improvement", "n_seeds"}``, each ``agg`` ``{"iqm", "ci": [lo, hi], "n"}`` [-].

    Raises
    ------
    EntryError
        For a cell without a base result, a row lacking a metric the scale needs, or a score that is
        not finite.
    """
    base = references.get(BASE_SPEC)
    if not base:
        raise EntryError("results", f"no result of the base {BASE_SPEC!r} on this suite")
    key = hashlib.sha256(json.dumps([results, base], sort_keys=True, default=str).encode()).hexdigest()
    if key in _SCORE_MEMO:  # the bootstrap costs ~1 s an entry; a render scores the same entries again
        return json.loads(_SCORE_MEMO[key])
    out = _score_results(results, base)
    _SCORE_MEMO[key] = json.dumps(out)
    return out


#: Scores already computed in this process, by the digest of the rows they come from (JSON, so each
#: caller gets its own copy).
_SCORE_MEMO: dict[str, str] = {}


def clear_score_memo() -> None:
    """Forget the scores :func:`score_results` computed in this process (a benchmark times a cold scoring)."""
    _SCORE_MEMO.clear()


def _score_results(results: Sequence[Mapping[str, Any]], base: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """:func:`score_results` without the memo."""
    base_keys = {_cell_key(r) for r in base}
    for i, r in enumerate(results):
        if _cell_key(r) not in base_keys:
            raise EntryError(f"results[{i}]", f"cell {_cell_key(r)} has no base result")
        if not r.get("terminated"):
            missing = sorted(k for k in _task_costs(r["task"]) if k not in r["metrics"])
            if missing:
                raise EntryError(f"results[{i}].metrics", f"lacks {missing} of scale {SCALE_VERSION}; re-evaluate")
    try:
        agg = aggregate_entry(list(results), list(base))
    except (KeyError, ValueError) as exc:
        raise EntryError("results", f"cannot be scored on scale {SCALE_VERSION}: {exc}") from None
    per_row = [float(v) for v in agg["rows"]]
    sc = np.array(per_row, dtype=float)
    if not np.all(np.isfinite(sc)):
        raise EntryError("results", "gives a score that is not finite")
    tasks = sorted({r["task"] for r in results})
    scen = sorted({(r["task"], r["scenario"]) for r in results})

    def group(mask: list[bool], est: Mapping[str, Any] | None = None) -> dict[str, Any]:
        if est is not None:  # the stratified bootstrap of the stats module, where it gives one
            return {"iqm": float(est["iqm"]), "ci": [float(x) for x in est["ci"]], "n": int(np.sum(mask))}
        return aggregate(sc[mask]).to_dict()

    overall = group([True] * len(per_row), {"iqm": agg["score"], "ci": agg["ci"]})
    return {
        "metric": SCORE_METRIC,
        "scale": SCALE_VERSION,
        "rows": per_row,
        "per_task": {t: group([r["task"] == t for r in results], agg["per_task"].get(t)) for t in tasks},
        "per_scenario": {
            f"{t}/{s_}": group([(r["task"], r["scenario"]) == (t, s_) for r in results]) for t, s_ in scen
        },
        "overall": overall,
        "per_seed": [float(x) for x in agg["per_seed"]],
        "worst_seed": agg["worst_seed"],
        "optimality_gap": agg["optimality_gap"],
        "prob_improvement": agg["prob_improvement"],
        "n_seeds": agg["n_seeds"],
    }


def _task_costs(task: str) -> set[str]:
    """The metric keys scale v1 scores a task on."""
    return {c.key for c in COST_COMPONENTS.get(task, ())}


#: Former name of :func:`score_results`.
compute_scores = score_results


#: Version of the reference-row cache's file format and key (bump to orphan every cached file).
_CACHE_FORMAT = 2
#: Packages whose numerics decide a reference row bit for bit (with the Python version).
_NUMERIC_PACKAGES = ("numpy", "numba", "scipy", "gymnasium")


def source_fingerprint() -> str:
    """SHA-256 (16 hex digits) of what decides a reference row: sources, versions, cache format.

    The sources are every ``*.py`` of the plant (``dhc_env``), the agents and the evaluation
    (``eval``), with their relative paths; the versions those of dhc-bench (``dhc_env.__version__``),
    Python and :data:`_NUMERIC_PACKAGES`.
    """
    import dhc_env

    h = hashlib.sha256(f"format {_CACHE_FORMAT}\n".encode())
    h.update(f"dhc-bench {dhc_env.__version__}; python {platform.python_version()}\n".encode())
    for p in _NUMERIC_PACKAGES:
        h.update(f"{p} {_version(p)}\n".encode())
    pkg = Path(__file__).resolve().parent.parent
    for folder in (Path(dhc_env.__file__).resolve().parent, pkg / "agents", pkg / "eval"):
        for f in sorted(folder.rglob("*.py")):
            h.update(f"{folder.name}/{f.relative_to(folder).as_posix()}\n".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


_MEMO: dict[str, dict[str, list]] = {}


def cache_dir() -> Path:
    """The reference-row cache: ``$DHC_BENCH_CACHE``, else ``$XDG_CACHE_HOME/dhc-bench`` or ``~/.cache/dhc-bench``."""
    env = os.environ.get("DHC_BENCH_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "dhc-bench"


def reference_cache_path(suite: str | Suite) -> Path:
    """The file that caches the reference rows of ``suite`` (it may not exist yet).

    Parameters
    ----------
    suite : str or Suite
        The suite.

    Returns
    -------
    Path
        ``<cache dir>/references-<suite>-<suite hash>-<code fingerprint>.json``: a changed suite
        definition, source file of the plant, agents or evaluation, package version or Python
        version gives another file (:func:`source_fingerprint`).
    """
    s = get_suite(suite)
    return cache_dir() / f"references-{slug(f'{s.name}-{s.hash}-{source_fingerprint()}', limit=None)}.json"


def trusted_references(suite: str | Suite, workers: int | None = None, log: Any = None) -> dict[str, list]:
    """Reference rows (the base, :data:`REFERENCE_SPECS`) on ``suite``, run here, never taken from a submitted file.

    Cached in this process and on disk (:func:`reference_cache_path`: ``$DHC_BENCH_CACHE``, else
    ``~/.cache/dhc-bench``) under the suite's name and hash and a fingerprint of the plant, agent
    and evaluation sources and of the versions that decide the numbers; a cold cache runs them once.

    Parameters
    ----------
    suite : str or Suite
        The suite.
    workers : int, optional
        Worker processes for a run.
    log : callable, optional
        ``log(line)`` is told when the references are run (not when they are read from the cache).

    Returns
    -------
    dict of str to list
        ``{"pid+ff": rows}``, result rows as in an entry (SI units): under the key :data:`BASE_SPEC`,
        the rows of the suite's zero (:func:`~dhc_bench.eval.scores.base_spec`: ``pid+ff:tuned`` on
        the v2 suites).
    """
    s = get_suite(suite)
    cache = reference_cache_path(s)
    key = cache.name
    if key in _MEMO:
        return _MEMO[key]
    refs: dict[str, list] | None = None
    try:
        data = json.loads(cache.read_text())
        if isinstance(data, dict) and sorted(data) == sorted(REFERENCE_SPECS):
            refs = data
    except (OSError, ValueError):
        refs = None
    if refs is None:
        from dhc_bench.eval.progress import enabled

        refs = {}
        bar = log is not None and enabled() and sys.stderr.isatty()  # else one line before and one after
        for key in REFERENCE_SPECS:
            spec = base_spec(s) if key == BASE_SPEC else key  # the suite's zero (pid+ff:tuned on v2), as "base"
            t0 = time.perf_counter()
            if log is not None:
                log(f"running the reference {spec} on suite {s.name}, {len(s.cells())} cells (cache: {cache.parent})")
            refs[key] = [r.to_dict() for r in run_suite(spec, s, workers=workers, progress=bar)]
            if log is not None:
                log(f"reference {spec} on suite {s.name}: {len(refs[key])} cells in {time.perf_counter() - t0:.1f} s")
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache.with_name(f".{cache.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(refs))
            os.replace(tmp, cache)
        except OSError:  # a read-only home: the cache is only an optimization
            pass
    _MEMO[key] = refs
    return refs


def reference_results(suite: Suite, root: str | Path | None = None, workers: int | None = None) -> dict[str, list]:
    """Reference rows (PID-B, adaptive) on ``suite``: :func:`trusted_references` (``root`` is ignored).

    Reference rows are never taken from entries: a submitted file could carry forged ones.

    Parameters
    ----------
    suite : Suite
        The suite.
    root : str or Path, optional
        Ignored (a leaderboard folder: the references are run, never read from entries).
    workers : int, optional
        Worker processes for a run of the references (a cold cache).

    Returns
    -------
    dict of str to list
        ``{spec: rows}``, the reference result rows as in an entry (SI units).
    """
    del root
    return trusted_references(suite, workers=workers)


_SPEC_KEYS = ("algo", "residual", "architecture", "obs_names", "obs_dim", "action_dim")


def check_one_spec(folders: Sequence[str | Path]) -> list[int | None]:
    """Check that saved agents are training seeds of one spec; return their seeds.

    Parameters
    ----------
    folders : sequence of str or Path
        Saved-agent folders.

    Returns
    -------
    list of int or None
        The training seed of each.

    Raises
    ------
    ValueError
        For a built-in agent, fewer than two folders, a folder repeated, agents of different specs
        (algorithm, base, scale, architecture, observations) or repeated seeds, naming the difference.
    """
    from dhc_bench.agents.loading import load_actor
    from dhc_bench.agents.registry import agent_folder, is_registered

    if len(folders) < 2:
        raise ValueError(f"--seeds-of needs two or more saved-agent folders, got {len(folders)}")
    paths = []
    for f in folders:
        if is_registered(str(f)):
            raise ValueError(f"--seeds-of takes saved-agent folders, not the built-in {str(f)!r}")
        paths.append(agent_folder(f).resolve())
    if len(set(paths)) != len(paths):
        raise ValueError("--seeds-of names the same folder twice")
    metas = [load_actor(p)[1] for p in paths]  # weights checked against their sha256
    first = metas[0]
    for p, m in zip(paths[1:], metas[1:], strict=True):
        for k in _SPEC_KEYS:
            a, b = first.get(k), m.get(k)
            if json.dumps(a, sort_keys=True, default=str) != json.dumps(b, sort_keys=True, default=str):
                raise ValueError(
                    f"--seeds-of: {p} is not a seed of the same spec as {paths[0]}: {k} differs ({b!r} != {a!r})"
                )
    seeds = [(m.get("training") or {}).get("seed") for m in metas]
    known = [s for s in seeds if s is not None]
    if len(set(known)) != len(known):
        raise ValueError(f"--seeds-of: the agents repeat a training seed ({seeds})")
    seen: dict[str, Path] = {}
    for p, m in zip(paths, metas, strict=True):
        digest = m["weights"]["sha256"]
        if digest in seen:
            raise ValueError(
                f"--seeds-of: {p} has the same weights as {seen[digest]} ({m['weights']['file']} sha256 "
                f"{digest[:16]}...): identical weights are one training seed, whatever agent.json says"
            )
        seen[digest] = p
    return seeds


def _is_folder_spec(spec: str) -> bool:
    return "/" in spec or "\\" in spec or spec.startswith(".") or Path(spec).is_dir()


def weights_hash(spec: str) -> str | None:
    """SHA-256 of a saved agent's weights file (as its ``agent.json`` records it), ``None`` for a built-in agent.

    Parameters
    ----------
    spec : str
        A built-in name or a saved agent's folder (validated by
        :func:`~dhc_bench.agents.registry.agent_card`, which checks the hash against the file).

    Returns
    -------
    str or None
        64 hexadecimal digits.
    """
    from dhc_bench.agents.loading import read_agent_json
    from dhc_bench.agents.registry import is_registered

    if is_registered(spec) or not _is_folder_spec(spec):
        return None
    return str(read_agent_json(spec)["weights"]["sha256"])


def board_spec(spec: str, root: str | Path | None = None) -> str:
    """An agent spec as an entry stores it: a built-in name, or the folder relative to the board.

    Parameters
    ----------
    spec : str
        A built-in name or a saved agent's folder (absolute or relative to the working folder).
    root : str or Path, optional
        The leaderboard folder; without one, the folder is stored relative to the working folder.

    Returns
    -------
    str
        The spec, with ``/`` separators; never an absolute path.

    Raises
    ------
    ValueError
        For a folder that has no relative path from the board (another drive).
    """
    if not _is_folder_spec(spec):
        return spec
    base = Path(root) if root is not None else Path.cwd()
    try:
        rel = os.path.relpath(Path(spec).resolve(), base.resolve())
    except ValueError:
        raise ValueError(f"agent folder {spec} has no path relative to the board {base}") from None
    return Path(rel).as_posix()


def resolve_spec(spec: str, board: str | Path | None = None) -> str:
    """The folder an entry's agent spec names on this machine (a built-in name is returned as it is).

    A relative folder is looked up relative to the board, then to the board's parent (entries
    written before specs were stored relative to the board name folders relative to the
    repository, e.g. ``agents/zoo/ppo_pid_s0``), then to the working folder.

    Parameters
    ----------
    spec : str
        The stored spec.
    board : str or Path, optional
        The leaderboard folder of the entry.

    Returns
    -------
    str
        The first candidate folder that exists, else ``spec``.
    """
    if not _is_folder_spec(spec) or os.path.isabs(spec):
        return spec
    bases = [Path(board), Path(board).parent] if board is not None else []
    for base in [*bases, Path.cwd()]:
        cand = base / spec
        if cand.is_dir():
            return str(cand)
    return spec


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

    Parameters
    ----------
    agent_specs : sequence of str
        One agent name or saved-agent folder; several only as training seeds of one spec
        (checked by :func:`check_one_spec`), reported together.
    suite : str or Suite
        The suite.
    results : sequence of sequence of CellResult, optional
        Precomputed results per agent (default: run the suite).
    name : str, optional
        Entry name (default: the agent card's).
    training : mapping, optional
        Training budget and config summary, if any.
    references : mapping, optional
        Reference rows (default: :func:`trusted_references`).
    workers : int, optional
        Worker processes.
    progress : bool
        Progress bars.
    root : str or Path, optional
        The leaderboard folder the entry is for: saved-agent folders are stored relative to it
        (:func:`board_spec`; default relative to the working folder), never as absolute paths.
        Reference rows are never taken from entries.

    Returns
    -------
    dict
        The validated entry (metrics in SI units, scores normalized [-]).
    """
    from dhc_bench.agents.registry import agent_card

    s = get_suite(suite)
    specs = list(agent_specs)
    if name is not None and new_name_problem(name):
        raise EntryError("name", f"{new_name_problem(name)}")
    if not specs:
        raise ValueError("agent_specs must name at least one agent")
    if len(specs) > 1:
        check_one_spec(specs)
    cards = [agent_card(sp) for sp in specs]
    stored = [board_spec(sp, root) for sp in specs]
    if results is None:
        results = [run_suite(sp, s, workers=workers, progress=progress) for sp in specs]
    rows = []
    for i, res in enumerate(results):
        for r in res:
            rows.append({**r.to_dict(), "agent_index": i})
    refs = references if references is not None else trusted_references(s, workers=workers)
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
        "agents": stored,
        "observes": card["observes"],
        "knows": card["knows"],
        "training": train,
        "suite": {"name": s.name, "version": s.version, "hash": s.hash},
        "results": rows,
        "scores": score_results(rows, refs),
        "provenance": {
            **provenance([c["model_hash"] for c in cards], s),
            "weight_hashes": [weights_hash(sp) for sp in specs],
        },
    }
    if card_reference(specs) is not None:  # a privileged or reference card (the oracle): shown, never ranked
        entry["ranked"] = False
    validate_entry(entry)
    return entry
