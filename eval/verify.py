"""Verifying a submitted leaderboard entry: re-run its agents on its cells and compare every metric."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from dhc_bench.eval.entries import validate_entry
from dhc_bench.eval.suite import Cell, get_suite, run_suite

__all__ = ["VerifyReport", "verify_entry"]


@dataclass
class VerifyReport:
    """Outcome of :func:`verify_entry`.

    Attributes
    ----------
    ok : bool
        Every metric reproduced and the suite and model files are unchanged.
    checked : int
        Number of metric values compared.
    problems : list of str
        One line per mismatch.
    """

    ok: bool
    checked: int
    problems: list[str] = field(default_factory=list)


def verify_entry(
    path: str | Path, rtol: float = 1e-9, atol: float = 1e-15, workers: int | None = None, progress: bool = True
) -> VerifyReport:
    """Re-run an entry's agents on its cells and check that every metric reproduces.

    Parameters
    ----------
    path : str or Path
        The entry's JSON file.
    rtol : float
        Relative tolerance on each metric [-].
    atol : float
        Absolute tolerance on each metric [SI].
    workers : int, optional
        Worker processes.
    progress : bool
        Progress bars.

    Returns
    -------
    VerifyReport
        Whether every metric reproduced, how many were checked, and the mismatches.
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
