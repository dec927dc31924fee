"""Compare a trained residual agent with PID-B (and the adaptive law) on the paper's tasks.

``dhc-bench compare RUN_OR_AGENT_FOLDER [--drifts warmup wear] [--seeds 0 1 2 3 4]`` loads
the shipped agent (``agent/`` of a run folder, without unpickling), runs it and the references
with :func:`dhc_bench.eval.rollout.rollout` on ``DHC-Step-v0``, ``DHC-Ramp-v0`` and ``DHC-Triangle-v0``
under each drift and seed, and prints the IAE [um s] per task and drift (mean over seeds), the
relative change against PID-B and the normalized score ``100 (J_PID - J) / (J_PID - J_adaptive)``,
and the same for each task's primary metric (:func:`dhc_bench.eval.metrics.primary_metric`) [um].
The numbers are written to ``compare.json`` beside the agent folder.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import dhc_env
from dhc_env import PAPER_IDS

__all__ = ["add_compare_arguments", "compare"]


def _metrics_of(factory: Callable[[Any], Any], env_id: str, drift: str, seed: int) -> tuple[float, float]:
    """(IAE [m s], the task's primary metric [m]) of one episode; nan if it terminated."""
    from dhc_bench.eval.metrics import Trajectory, iae, primary_metric, task_metrics
    from dhc_bench.eval.rollout import rollout

    ep = rollout(factory, env_id, seed=seed, env_kwargs={"drift": drift})
    if ep.terminated:
        return float("nan"), float("nan")
    traj = Trajectory.from_infos(ep.infos)
    task = dhc_env.ENV_IDS[env_id]
    return iae(traj), task_metrics(task, traj)[primary_metric(task)]


def compare(
    folder: str | Path,
    env_ids: Sequence[str] = PAPER_IDS,
    drifts: Sequence[str] = ("warmup", "wear"),
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
) -> dict[str, Any]:
    """IAE of the agent in ``folder``, PID-B and the adaptive law per (task, drift, seed).

    Parameters
    ----------
    folder : str or Path
        A run folder (its ``agent/`` is used) or an agent folder.
    env_ids : sequence of str
        Tasks; default the paper's three.
    drifts : sequence of str
        Drift scenarios; default the held-out ``warmup`` and ``wear``.
    seeds : sequence of int
        Reset seeds; default 0..4.

    Returns
    -------
    dict
        ``{"rows": [...], "summary": {...}}`` with IAE in m s.
    """
    import torch

    torch.set_num_threads(1)
    from dhc_bench.agents.adaptive import AdaptiveController
    from dhc_bench.agents.loading import load_agent
    from dhc_bench.agents.pid import PIDController

    p = Path(folder)
    agent_dir = p / "agent" if (p / "agent" / "agent.json").is_file() else p
    rows = []
    for env_id in env_ids:
        for drift in drifts:
            for s in seeds:
                row: dict[str, Any] = {"env_id": env_id, "drift": drift, "seed": int(s)}
                for name, factory in (
                    ("agent", lambda env: load_agent(agent_dir, env)),
                    ("pid", PIDController),
                    ("adaptive", AdaptiveController),
                ):
                    row[name], row[f"{name}_primary"] = _metrics_of(factory, env_id, drift, s)
                rows.append(row)
    from dhc_bench.eval.scores import normalized_score

    def score(c: dict[str, float]) -> float:  # nan where a terminated episode left no reference cost
        try:
            return normalized_score(c["agent"], c["pid"], c["adaptive"])
        except ValueError:
            return float("nan")

    summary: dict[str, Any] = {}
    for env_id in env_ids:
        for drift in drifts:
            sel = [r for r in rows if r["env_id"] == env_id and r["drift"] == drift]
            j = {k: float(np.mean([r[k] for r in sel])) for k in ("agent", "pid", "adaptive")}
            pm = {k: float(np.mean([r[f"{k}_primary"] for r in sel])) for k in ("agent", "pid", "adaptive")}
            summary[f"{env_id}/{drift}"] = {
                **j,
                "change_vs_pid": j["agent"] / j["pid"] - 1.0,
                "score": score(j),
                "primary": pm,
                "primary_score": score(pm),
            }
    return {"agent": str(agent_dir), "rows": rows, "summary": summary}


def add_compare_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``dhc-bench compare`` to ``parser`` (and set ``func``).

    ``dhc-bench compare FOLDER`` prints the comparison of :func:`compare` and writes
    ``compare.json`` next to the agent folder.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        E.g. ``sub.add_parser("compare")``.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.
    """
    parser.add_argument("folder", help="run folder or agent folder")
    parser.add_argument(
        "--drifts", nargs="+", default=["warmup", "wear"], help="drift scenarios (default: warmup wear)"
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], help="reset seeds (default: 0-4)")
    parser.add_argument(
        "--tasks", nargs="+", default=list(PAPER_IDS), help="env IDs (default: the paper's three v0 tasks)"
    )
    parser.set_defaults(func=_cmd_compare)
    return parser


def _cmd_compare(a: argparse.Namespace) -> int:
    res = compare(a.folder, a.tasks, a.drifts, a.seeds)
    print(
        f"{'task/drift':24s} {'agent':>7s} {'PID-B':>7s} {'adapt':>7s} {'change':>7s} {'score':>6s}  [IAE um s]"
        f"   primary: {'agent':>6s} {'PID-B':>6s} {'adapt':>6s} {'score':>6s} [um]"
    )
    for key, v in res["summary"].items():
        pm = v["primary"]
        print(
            f"{key:24s} {1e6 * v['agent']:7.3f} {1e6 * v['pid']:7.3f} {1e6 * v['adaptive']:7.3f} "
            f"{100 * v['change_vs_pid']:+6.1f}% {v['score']:6.1f}              "
            f"{1e6 * pm['agent']:6.2f} {1e6 * pm['pid']:6.2f} {1e6 * pm['adaptive']:6.2f} {v['primary_score']:6.1f}"
        )
    out = Path(res["agent"]).parent / "compare.json"
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"written: {out}")
    return 0
