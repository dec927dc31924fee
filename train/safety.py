"""Safety under mismatch: a learned agent, seed by seed, against its base on the held-out suite.

The acceptance rule of a shipped residual agent (README, "Learned agents"): on the ``heldout`` suite
(plant mismatch the training never saw), its **worst training seed** is no worse than its base on
**every task**, by the IAE and by the task's friction metric
(:func:`dhc_bench.eval.metrics.primary_metric`), and **no episode terminates**. Per seed and task,
the agent's cost is the mean over the task's held-out cells, compared with the base's mean over the
same cells.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dhc_bench.eval.metrics import primary_metric

__all__ = ["SafetyReport", "check_safety"]


@dataclass
class SafetyReport:
    """The outcome of :func:`check_safety`.

    Attributes
    ----------
    ok : bool
        Whether every seed passes on every task and metric, with no termination.
    ratios : dict
        ``{(seed, task, metric): agent cost / base cost}`` [-] (1 is the base; lower is better).
    terminated : list
        ``(seed, env_id, scenario, eval_seed)`` of every terminated episode of the agent.
    failures : list of str
        One line per failed comparison or termination.
    """

    ok: bool
    ratios: dict[tuple[int, str, str], float] = field(default_factory=dict)
    terminated: list[tuple[int, str, str, int]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def worst(self, task: str, metric: str) -> tuple[int, float]:
        """The worst seed and its ratio on ``task`` by ``metric``."""
        cand = [(s, r) for (s, t, m), r in self.ratios.items() if t == task and m == metric]
        return max(cand, key=lambda sr: sr[1])


def check_safety(
    rows: Sequence[Mapping[str, Any]], base_rows: Sequence[Mapping[str, Any]], tol: float = 0.0
) -> SafetyReport:
    """Compare an agent's held-out rows, seed by seed, with its base's.

    Parameters
    ----------
    rows : sequence of mapping
        The agent's result rows (``task, env_id, scenario, seed, metrics, terminated`` and
        ``agent_index``, the training seed), e.g. an entry's ``results``.
    base_rows : sequence of mapping
        The base's rows on the same cells.
    tol : float
        Relative tolerance [-]: a ratio up to ``1 + tol`` passes. Default 0 (no worse at all).

    Returns
    -------
    SafetyReport
        The ratios per seed, task and metric, the terminations and the failures.
    """
    base = {(r["env_id"], r["scenario"], r["seed"]): r for r in base_rows}
    report = SafetyReport(ok=True)
    seeds = sorted({int(r.get("agent_index", 0)) for r in rows})
    tasks = sorted({r["task"] for r in rows})
    for s in seeds:
        mine = [r for r in rows if int(r.get("agent_index", 0)) == s]
        for r in mine:
            if r.get("terminated"):
                report.terminated.append((s, r["env_id"], r["scenario"], int(r["seed"])))
                report.failures.append(f"seed {s}: {r['env_id']} {r['scenario']} seed {r['seed']} terminated")
        for t in tasks:
            cells = [r for r in mine if r["task"] == t and not r.get("terminated")]
            for metric in dict.fromkeys(("iae", primary_metric(t))):
                j = [float(r["metrics"][metric]) for r in cells]
                j0 = [float(base[(r["env_id"], r["scenario"], r["seed"])]["metrics"][metric]) for r in cells]
                if not cells:
                    continue
                ratio = float(np.mean(j) / np.mean(j0)) if np.mean(j0) > 0 else float("inf")
                report.ratios[(s, t, metric)] = ratio
                if not ratio <= 1.0 + tol:
                    report.failures.append(f"seed {s}: {t} {metric} is {ratio:.3g}x the base's")
    report.ok = not report.failures
    return report
