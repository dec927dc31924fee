"""Building a leaderboard entry: evaluate agents on a suite, score them against the references, record provenance.

Every (task, scenario, seed) cell is scored on its IAE, normalized between the references PID-B
(0) and the adaptive law (100) on the same cell (:func:`dhc_bench.eval.scores.normalized_score`;
the rules in ``docs/scoring.md``); the entry carries the scores' IQM per task, per scenario and
overall, and the provenance of the run (code version, suite hash, package versions, model hashes).
"""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.eval.entries import SCHEMA_VERSION, SCORE_METRIC, EntryError, load_entries, validate_entry
from dhc_bench.eval.scores import aggregate, normalized_score
from dhc_bench.eval.suite import CellResult, Suite, get_suite, run_suite

__all__ = [
    "EPISODE_TIME",
    "REFERENCE_SPECS",
    "build_entry",
    "code_version",
    "compute_scores",
    "provenance",
    "reference_results",
    "scored_cost",
]

#: The reference agents of the normalized score: 0 and 100.
REFERENCE_SPECS = ("pid:B", "adaptive")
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

    Parameters
    ----------
    results : sequence of mapping
        Result rows of the entry (``env_id, task, scenario, seed, metrics``).
    references : mapping
        ``{"pid:B": rows, "adaptive": rows}`` on the same suite.

    Returns
    -------
    dict
        ``{"metric", "rows": [score per row], "per_task": {task: agg}, "per_scenario": ...,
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
    """Reference rows (PID-B, adaptive) on ``suite``: from shipped entries if they match, else run.

    Parameters
    ----------
    suite : Suite
        The suite.
    root : str or Path, optional
        Leaderboard folder whose entries of the references on the same suite hash are reused.
    workers : int, optional
        Worker processes for the references that must run.

    Returns
    -------
    dict of str to list
        ``{"pid:B": rows, "adaptive": rows}``, result rows as in an entry (SI units).
    """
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

    Parameters
    ----------
    agent_specs : sequence of str
        Agent names or saved-agent folders; several = one submission of several training seeds,
        reported together.
    suite : str or Suite
        The suite.
    results : sequence of sequence of CellResult, optional
        Precomputed results per agent (default: run the suite).
    name : str, optional
        Entry name (default: the agent card's).
    training : mapping, optional
        Training budget and config summary, if any.
    references : mapping, optional
        Reference rows (default: :func:`reference_results`).
    workers : int, optional
        Worker processes.
    progress : bool
        Progress bars.
    root : str or Path, optional
        Leaderboard folder whose reference entries (PID-B, adaptive) may be reused.

    Returns
    -------
    dict
        The validated entry (metrics in SI units, scores normalized [-]).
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
