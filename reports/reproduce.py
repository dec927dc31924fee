"""Reproduce the paper's Figures 4-6 and the prototype's validation table with both baselines.

``dhc-bench reproduce --out DIR`` runs PID-A, PID-B and the adaptive controller on the three paper
tasks with drift ``none`` and ``warmup`` (plus the adaptive law with adaptation off, the ablation),
then writes to ``DIR``:

* ``fig4_step.png``: piston displacement, PID vs adaptive, with an enlarged view of the settled
  part around the load step;
* ``fig5_ramp.png``: displacement and tracking error of the ramp, and the velocity (creep);
* ``fig6_triangle.png``: displacement, error and velocity of the triangle, both controllers;
* ``fig7_estimates.png``: convergence of the adaptive controller's estimates on the step;
* ``metrics.md`` and ``metrics.json``: the validation table, with the prototype's figures beside
  ours (the table and its metrics: ``docs/scoring.md``);
* ``metrics_v1.md``: PID-B and the adaptive law on the v1 plant (realistic sensors, one period of
  actuation delay: ``DHC-*-v1``) next to the v0 plant, with the same rows plus the IAE.

The figures are drawn by :mod:`dhc_bench.reports.figures`; every number of the table is a metric of
:func:`dhc_bench.eval.metrics.task_metrics`, under its key and with its windows.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.pid import PIDController
from dhc_bench.eval.metrics import (
    SETTLE_TIME,
    STEP_POST_LOAD_WINDOW,
    STEP_PRE_LOAD_WINDOW,
    Trajectory,
    task_metrics,
)
from dhc_bench.eval.rollout import Episode, rollout
from dhc_bench.reports.figures import UM, plot_estimates, plot_ramp, plot_step, plot_triangle
from dhc_env import ENV_IDS, PAPER_IDS, V1_IDS

__all__ = [
    "CONTROLLERS",
    "REFERENCE_TABLE",
    "ROWS",
    "ReproResult",
    "plants_markdown",
    "reproduce",
    "run_all",
    "run_plants",
    "section5_metrics",
]

#: Controllers of the reproduction, by column name: factories called with the env.
CONTROLLERS: dict[str, Callable[[Any], Any]] = {
    "PID-A": lambda env: PIDController(env, tuning="A"),
    "PID-B": lambda env: PIDController(env, tuning="B"),
    "adaptive": lambda env: AdaptiveController(env),
    "adaptive (adaptation off)": lambda env: AdaptiveController(env, adapt=False),
}

#: The paper's tasks: task name -> registered ID.
TASK_IDS: dict[str, str] = {ENV_IDS[i]: i for i in PAPER_IDS}


def _window(w: tuple[float, float]) -> str:
    return f"[{w[0]:g},{w[1]:g}]"


_PRE, _POST = _window(STEP_PRE_LOAD_WINDOW), _window(STEP_POST_LOAD_WINDOW)
STEP_ERRORS = f"step: RMS (whole run) / max error after {SETTLE_TIME:g} s"
STEP_MEAN = f"step: mean error {_PRE} / {_POST} s"
STEP_P2P = f"step: limit cycle p-p {_PRE} / {_POST} s"
RAMP_ERRORS = f"ramp: RMS (whole run) / max error after {SETTLE_TIME:g} s"
RAMP_VELOCITY = "ramp: velocity range [mm/s]"
TRIANGLE_ERRORS = "triangle: RMS (whole run) / reversal peak error"

#: The table's rows per task: (label, keys of :func:`~dhc_bench.eval.metrics.task_metrics`, scale
#: from SI to the table's unit, whether the magnitude is shown). Positions in um, velocities in mm/s.
ROWS: dict[str, tuple[tuple[str, tuple[str, ...], float, bool], ...]] = {
    "step": (
        (STEP_ERRORS, ("rms_error_full", "max_error"), UM, False),
        (STEP_MEAN, ("mean_error_pre_load", "mean_error_post_load"), UM, True),
        (STEP_P2P, ("p2p_pre_load", "p2p_post_load"), UM, False),
    ),
    "ramp": (
        (RAMP_ERRORS, ("rms_error_full", "max_error"), UM, False),
        (RAMP_VELOCITY, ("v_min", "v_max"), 1e3, False),
    ),
    "triangle": ((TRIANGLE_ERRORS, ("rms_error_full", "reversal_peak_error"), UM, False),),
}

#: The prototype's figures (``docs/scoring.md``), um and mm/s; None where not given.
REFERENCE_TABLE: dict[tuple[str, str, str], tuple[float | None, ...] | None] = {
    (STEP_ERRORS, "PID-A", "none"): (17.8, 23.9),
    (STEP_ERRORS, "PID-B", "none"): (19.1, 19.5),
    (STEP_ERRORS, "adaptive", "none"): (6.6, 0.30),
    (STEP_ERRORS, "adaptive", "warmup"): (6.6, 0.29),
    (STEP_MEAN, "PID-A", "none"): (0.31, 0.27),
    (STEP_MEAN, "PID-B", "none"): (1.7, 1.1),
    (STEP_MEAN, "adaptive", "none"): (0.00, 0.00),
    (STEP_MEAN, "adaptive", "warmup"): (0.06, 0.00),
    (STEP_MEAN, "adaptive (adaptation off)", "none"): (4.6, None),
    (STEP_P2P, "PID-A", "none"): (1.4, 32.9),
    (STEP_P2P, "PID-B", "none"): (38.9, 38.9),
    (STEP_P2P, "adaptive", "none"): (0.01, 0.00),
    (STEP_P2P, "adaptive", "warmup"): (0.00, 0.12),
    (STEP_P2P, "PID-B", "warmup"): (None, 53.0),
    (RAMP_ERRORS, "PID-A", "none"): (9.5, 17.5),
    (RAMP_ERRORS, "PID-B", "none"): (16.3, 20.9),
    (RAMP_ERRORS, "adaptive", "none"): (0.46, 0.004),
    (RAMP_ERRORS, "adaptive", "warmup"): (0.47, 0.05),
    (RAMP_ERRORS, "PID-B", "warmup"): (None, 28.0),
    (RAMP_ERRORS, "adaptive (adaptation off)", "none"): (None, 11.0),
    (RAMP_VELOCITY, "PID-A", "none"): (-0.45, 3.0),
    (RAMP_VELOCITY, "PID-B", "none"): (-3.8, 4.2),
    (RAMP_VELOCITY, "adaptive", "none"): (0.05, 0.05),
    (TRIANGLE_ERRORS, "PID-A", "none"): (8.9, 20.0),
    (TRIANGLE_ERRORS, "PID-B", "none"): (16.4, 20.9),
    (TRIANGLE_ERRORS, "adaptive", "none"): (0.50, 0.74),
    (TRIANGLE_ERRORS, "adaptive", "warmup"): (1.01, 3.46),
    (TRIANGLE_ERRORS, "PID-B", "warmup"): (None, 28.0),
    (TRIANGLE_ERRORS, "adaptive (adaptation off)", "none"): (None, 8.7),
}


def section5_metrics(task: str, traj: Trajectory) -> dict[str, tuple[float, ...]]:
    """The validation table's rows for one run, in um (velocities in mm/s).

    Parameters
    ----------
    task : str
        ``"step"``, ``"ramp"`` or ``"triangle"``.
    traj : Trajectory
        The run's trajectory.

    Returns
    -------
    dict of str to tuple of float
        Row label -> values [um or mm/s], in the layout of :data:`REFERENCE_TABLE`.
    """
    m = task_metrics(task, traj)
    return {
        label: tuple((abs(m[k]) if magnitude else m[k]) * scale for k in keys)
        for label, keys, scale, magnitude in ROWS[task]
    }


@dataclass
class ReproResult:
    """Everything the reproduction measured.

    Attributes
    ----------
    episodes : dict
        ``(controller, task, drift) -> Episode``.
    table : dict
        ``(row, controller, drift) -> values`` in um (mm/s for velocities).
    wall_time : float
        Wall-clock time of the runs [s].
    """

    episodes: dict[tuple[str, str, str], Episode]
    table: dict[tuple[str, str, str], tuple[float, ...]]
    wall_time: float


def run_all(drifts: tuple[str, ...] = ("none", "warmup"), seed: int = 0) -> ReproResult:
    """Run every controller of :data:`CONTROLLERS` on the paper tasks under ``drifts``.

    Parameters
    ----------
    drifts : tuple of str
        Drift scenarios; the ablation (adaptation off) runs under ``none`` only.
    seed : int
        Reset seed [-].

    Returns
    -------
    ReproResult
        The episodes and the table [um, mm/s].
    """
    t0 = time.perf_counter()
    episodes: dict[tuple[str, str, str], Episode] = {}
    table: dict[tuple[str, str, str], tuple[float, ...]] = {}
    for name, factory in CONTROLLERS.items():
        for task, env_id in TASK_IDS.items():
            for drift in drifts:
                if name == "adaptive (adaptation off)" and drift != "none":
                    continue
                rec = (lambda c: c.estimates) if name.startswith("adaptive") else None
                ep = rollout(factory, env_id, seed=seed, env_kwargs={"drift": drift}, record=rec)
                episodes[(name, task, drift)] = ep
                for row, vals in section5_metrics(task, Trajectory.from_infos(ep.infos)).items():
                    table[(row, name, drift)] = vals
    return ReproResult(episodes, table, time.perf_counter() - t0)


def _fmt(vals: tuple[float | None, ...] | None) -> str:
    if vals is None:
        return ""
    return " / ".join("–" if v is None else f"{v:.3g}" if abs(v) < 0.01 else f"{v:.2f}" for v in vals)


def table_markdown(res: ReproResult) -> str:
    """The validation table in Markdown: ours and the prototype's, per row, controller and drift.

    Parameters
    ----------
    res : ReproResult
        The reproduction's results.

    Returns
    -------
    str
        The table [um, mm/s] and two lines of notes.
    """
    cols = [(c, d) for c in CONTROLLERS for d in ("none", "warmup") if any(k[1:] == (c, d) for k in res.table)]
    rows = list(dict.fromkeys(k[0] for k in res.table))
    head = "| metric (um) | " + " | ".join(f"{c}{'' if d == 'none' else f', {d}'}" for c, d in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for r in rows:
        cells = []
        for c, d in cols:
            ours = res.table.get((r, c, d))
            ref = REFERENCE_TABLE.get((r, c, d))
            cell = _fmt(ours)
            if ref is not None:
                cell += f" ({_fmt(ref)})"
            cells.append(cell)
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Ours, then the prototype's figure (docs/scoring.md) in parentheses (– where none was given).")
    lines.append(f"Estimates of the adaptive law start at 0.5x nominal. Wall time of the runs: {res.wall_time:.1f} s.")
    return "\n".join(lines) + "\n"


#: The controllers compared on both plants.
V1_CONTROLLERS: tuple[str, ...] = ("PID-B", "adaptive")


def run_plants(seed: int = 0) -> dict[tuple[str, str, str], tuple[float, ...]]:
    """The validation rows and the IAE of :data:`V1_CONTROLLERS` on the v0 and v1 plants (no drift).

    Parameters
    ----------
    seed : int
        Reset seed [-] (the v1 sensors' noise is drawn from it).

    Returns
    -------
    dict
        ``(row, controller, plant) -> values`` [um, mm/s, um s]; ``plant`` is ``"v0"`` or ``"v1"``.
    """
    out: dict[tuple[str, str, str], tuple[float, ...]] = {}
    for name in V1_CONTROLLERS:
        for plant, ids in (("v0", PAPER_IDS), ("v1", V1_IDS)):
            for env_id in ids:
                task = ENV_IDS[env_id]
                ep = rollout(CONTROLLERS[name], env_id, seed=seed)
                traj = Trajectory.from_infos(ep.infos)
                for row, vals in section5_metrics(task, traj).items():
                    out[(row, name, plant)] = vals
                out[(f"{task}: IAE [um s]", name, plant)] = (task_metrics(task, traj)["iae"] * UM,)
    return out


def plants_markdown(rows: dict[tuple[str, str, str], tuple[float, ...]]) -> str:
    """The table of :func:`run_plants` in Markdown, v0 and v1 side by side per controller.

    Parameters
    ----------
    rows : dict
        The output of :func:`run_plants`.

    Returns
    -------
    str
        The table and a note on the plants.
    """
    cols = [(c, p) for c in V1_CONTROLLERS for p in ("v0", "v1")]
    labels = list(dict.fromkeys(k[0] for k in rows))
    lines = ["| metric (um) | " + " | ".join(f"{c}, {p}" for c, p in cols) + " |", "|" + "---|" * (len(cols) + 1)]
    for r in labels:
        lines.append(f"| {r} | " + " | ".join(_fmt(rows.get((r, c, p))) for c, p in cols) + " |")
    lines.append("")
    lines.append(
        "v0: the paper's ideal plant (exact signals, no delay). v1: realistic sensors (0.1 um encoder, velocity "
        "from the drive's observer, pressure transducer, load cell) and one control period of actuation delay."
    )
    return "\n".join(lines) + "\n"


def reproduce(out: str | Path = "results/reproduce", progress: bool = True) -> ReproResult:
    """Run the reproduction and write its figures and tables to ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder (created).
    progress : bool
        Print the table and what is written.

    Returns
    -------
    ReproResult
        The reproduction's results.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res = run_all()
    plot_step(res, out / "fig4_step.png")
    plot_step(res, out / "fig4_step_warmup.png", drift="warmup")
    plot_ramp(res, out / "fig5_ramp.png")
    plot_triangle(res, out / "fig6_triangle.png")
    plot_triangle(res, out / "fig6_triangle_warmup.png", drift="warmup")
    plot_estimates(res, out / "fig7_estimates.png")
    md = table_markdown(res)
    (out / "metrics.md").write_text(md)
    payload = [
        {
            "metric": r,
            "controller": c,
            "drift": d,
            "ours": list(v),
            "prototype": list(REFERENCE_TABLE.get((r, c, d)) or []),
        }
        for (r, c, d), v in res.table.items()
    ]
    plants = run_plants()
    md_plants = plants_markdown(plants)
    (out / "metrics_v1.md").write_text(md_plants)
    v1_rows = [{"metric": r, "controller": c, "plant": p, "ours": list(v)} for (r, c, p), v in plants.items()]
    (out / "metrics.json").write_text(
        json.dumps({"unit": "um (velocity rows mm/s)", "rows": payload, "plants": v1_rows}, indent=1)
    )
    if progress:
        print(md)
        print("Both plants:\n")
        print(md_plants)
        print(f"figures and tables written to {out}/ (runs took {res.wall_time:.1f} s)")
    return res
