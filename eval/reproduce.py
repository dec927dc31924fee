"""Reproduce the paper's Figures 4-6 and the design notes' section 5 table with both baselines.

``dhc-bench reproduce --out DIR`` runs PID-A, PID-B and the adaptive controller on the three paper
tasks with drift ``none`` and ``warmup`` (plus the adaptive law with adaptation off, the ablation),
then writes to ``DIR``:

* ``fig4_step.png``: piston displacement, PID vs adaptive, with an enlarged view of the settled
  part around the load step;
* ``fig5_ramp.png``: displacement and tracking error of the ramp, and the velocity (creep);
* ``fig6_triangle.png``: displacement, error and velocity of the triangle, both controllers;
* ``fig7_estimates.png``: convergence of the adaptive controller's estimates on the step;
* ``metrics.md`` and ``metrics.json``: the section 5 table, with the prototype's figures beside ours.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dhc_bench.agents.adaptive import AdaptiveController
from dhc_bench.agents.pid import PIDController
from dhc_bench.eval.metrics import (
    Trajectory,
    detect_reversals,
    limit_cycle_p2p,
    max_error,
    ramp_velocity_range,
    reversal_peak_error,
    rms_error,
    step_mean_error,
)
from dhc_bench.eval.rollout import Episode, rollout

__all__ = ["CONTROLLERS", "REFERENCE_TABLE", "ReproResult", "reproduce", "section5_metrics"]

#: Controllers of the reproduction, by column name: factories called with the env.
CONTROLLERS: dict[str, Callable[[Any], Any]] = {
    "PID-A": lambda env: PIDController(env, tuning="A"),
    "PID-B": lambda env: PIDController(env, tuning="B"),
    "adaptive": lambda env: AdaptiveController(env),
    "adaptive (adaptation off)": lambda env: AdaptiveController(env, adapt=False),
}

TASK_IDS = {"step": "DHC-Step-v0", "ramp": "DHC-Ramp-v0", "triangle": "DHC-Triangle-v0"}

#: The prototype's figures from the design notes (section 5), um and mm/s; None where not given.
REFERENCE_TABLE: dict[tuple[str, str, str], tuple[float, ...] | None] = {
    ("step: RMS (whole run) / max error after 0.2 s", "PID-A", "none"): (17.8, 23.9),
    ("step: RMS (whole run) / max error after 0.2 s", "PID-B", "none"): (19.1, 19.5),
    ("step: RMS (whole run) / max error after 0.2 s", "adaptive", "none"): (6.6, 0.30),
    ("step: RMS (whole run) / max error after 0.2 s", "adaptive", "warmup"): (6.6, 0.29),
    ("step: mean error [0.3,0.5] / [1.5,2] s", "PID-A", "none"): (0.31, 0.27),
    ("step: mean error [0.3,0.5] / [1.5,2] s", "PID-B", "none"): (1.7, 1.1),
    ("step: mean error [0.3,0.5] / [1.5,2] s", "adaptive", "none"): (0.00, 0.00),
    ("step: mean error [0.3,0.5] / [1.5,2] s", "adaptive", "warmup"): (0.06, 0.00),
    ("step: mean error [0.3,0.5] / [1.5,2] s", "adaptive (adaptation off)", "none"): (4.6, None),
    ("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "PID-A", "none"): (1.4, 32.9),
    ("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "PID-B", "none"): (38.9, 38.9),
    ("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "adaptive", "none"): (0.01, 0.00),
    ("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "adaptive", "warmup"): (0.00, 0.12),
    ("step: limit cycle p-p [0.3,0.5] / [1.5,2] s", "PID-B", "warmup"): (None, 53.0),
    ("ramp: RMS (whole run) / max error after 0.2 s", "PID-A", "none"): (9.5, 17.5),
    ("ramp: RMS (whole run) / max error after 0.2 s", "PID-B", "none"): (16.3, 20.9),
    ("ramp: RMS (whole run) / max error after 0.2 s", "adaptive", "none"): (0.46, 0.004),
    ("ramp: RMS (whole run) / max error after 0.2 s", "adaptive", "warmup"): (0.47, 0.05),
    ("ramp: RMS (whole run) / max error after 0.2 s", "PID-B", "warmup"): (None, 28.0),
    ("ramp: RMS (whole run) / max error after 0.2 s", "adaptive (adaptation off)", "none"): (None, 11.0),
    ("ramp: velocity range [mm/s]", "PID-A", "none"): (-0.45, 3.0),
    ("ramp: velocity range [mm/s]", "PID-B", "none"): (-3.8, 4.2),
    ("ramp: velocity range [mm/s]", "adaptive", "none"): (0.05, 0.05),
    ("triangle: RMS (whole run) / reversal peak error", "PID-A", "none"): (8.9, 20.0),
    ("triangle: RMS (whole run) / reversal peak error", "PID-B", "none"): (16.4, 20.9),
    ("triangle: RMS (whole run) / reversal peak error", "adaptive", "none"): (0.50, 0.74),
    ("triangle: RMS (whole run) / reversal peak error", "adaptive", "warmup"): (1.01, 3.46),
    ("triangle: RMS (whole run) / reversal peak error", "PID-B", "warmup"): (None, 28.0),
    ("triangle: RMS (whole run) / reversal peak error", "adaptive (adaptation off)", "none"): (None, 8.7),
}

UM = 1e6


def section5_metrics(task: str, traj: Trajectory) -> dict[str, tuple[float, ...]]:
    """The design notes' section 5 rows for one run, in um (velocities in mm/s).

    :param task: ``"step"``, ``"ramp"`` or ``"triangle"``.
    :param traj: the run's trajectory.
    :return: row name -> values, in the layout of :data:`REFERENCE_TABLE`.
    """
    if task == "step":
        return {
            "step: RMS (whole run) / max error after 0.2 s": (
                rms_error(traj, t_from=0.0) * UM,
                max_error(traj, t_from=0.2) * UM,
            ),
            "step: mean error [0.3,0.5] / [1.5,2] s": (
                abs(step_mean_error(traj, (0.3, 0.5))) * UM,
                abs(step_mean_error(traj, (1.5, 2.0))) * UM,
            ),
            "step: limit cycle p-p [0.3,0.5] / [1.5,2] s": (
                limit_cycle_p2p(traj, (0.3, 0.5)) * UM,
                limit_cycle_p2p(traj, (1.5, 2.0)) * UM,
            ),
        }
    if task == "ramp":
        vmin, vmax = ramp_velocity_range(traj, t_from=0.2)
        return {
            "ramp: RMS (whole run) / max error after 0.2 s": (
                rms_error(traj, t_from=0.0) * UM,
                max_error(traj, t_from=0.2) * UM,
            ),
            "ramp: velocity range [mm/s]": (vmin * 1e3, vmax * 1e3),
        }
    return {
        "triangle: RMS (whole run) / reversal peak error": (
            rms_error(traj, t_from=0.0) * UM,
            reversal_peak_error(traj, window=0.2) * UM,
        )
    }


@dataclass
class ReproResult:
    """Everything the reproduction measured.

    :param episodes: ``(controller, task, drift) -> Episode``.
    :param table: ``(row, controller, drift) -> values`` in um (mm/s for velocities).
    :param wall_time: wall-clock time of the runs [s].
    """

    episodes: dict[tuple[str, str, str], Episode]
    table: dict[tuple[str, str, str], tuple[float, ...]]
    wall_time: float


def run_all(drifts: tuple[str, ...] = ("none", "warmup"), seed: int = 0) -> ReproResult:
    """Run every controller of :data:`CONTROLLERS` on the paper tasks under ``drifts``."""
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
    """The section 5 table: ours and the prototype's, per row, controller and drift."""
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
    lines.append("Ours, then the prototype's figure from the design notes in parentheses (– where none was given).")
    lines.append(f"Estimates of the adaptive law start at 0.5x nominal. Wall time of the runs: {res.wall_time:.1f} s.")
    return "\n".join(lines) + "\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(ep: Episode) -> dict[str, np.ndarray]:
    return {k: ep.column(k) for k in ("t", "x", "x_ref", "v", "v_ref", "F_L", "F_f")}


def plot_step(res: ReproResult, path: Path, drift: str = "none") -> None:
    """Fig. 4: step response with the load step, PID-B and PID-A vs adaptive, and an enlarged view."""
    plt = _plt()
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.1, 1]})
    ref = _series(res.episodes[("adaptive", "step", drift)])
    for axis in (ax, zoom):
        axis.plot(ref["t"], ref["x_ref"] * UM, "k--", lw=1, label="reference")
        for name, style in (("PID-A", "C1"), ("PID-B", "C0"), ("adaptive", "C3")):
            s = _series(res.episodes[(name, "step", drift)])
            axis.plot(s["t"], s["x"] * UM, style, lw=1.1, label=name)
        axis.axvline(0.5, color="0.6", lw=0.8, ls=":")
        axis.set_xlabel("t [s]")
    ax.set_ylabel("piston displacement x [um]")
    ax.set_title(f"Fig. 4 - step of 100 um, 100 N load step at 0.5 s (drift: {drift})", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    zoom.set_xlim(0.3, 2.0)
    zoom.set_ylim(70, 130)
    zoom.set_title("enlarged: limit cycle of the PID, none under adaptive compensation", fontsize=9)
    zoom.annotate("load step", xy=(0.5, 126), fontsize=8, color="0.4")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _plot_tracking(
    res: ReproResult, path: Path, task: str, drift: str, title: str, legend: str, vlim: float | None = None
) -> None:
    """Displacement, tracking error and velocity of PID-A, PID-B and adaptive on one task."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    ref = _series(res.episodes[("adaptive", task, drift)])
    axes[0].plot(ref["t"], ref["x_ref"] * UM, "k--", lw=1, label="reference")
    axes[2].plot(ref["t"], ref["v_ref"] * 1e3, "k--", lw=1, label="reference")
    for name, style in (("PID-A", "C1"), ("PID-B", "C0"), ("adaptive", "C3")):
        s = _series(res.episodes[(name, task, drift)])
        axes[0].plot(s["t"], s["x"] * UM, style, lw=1.1, label=name)
        axes[1].plot(s["t"], (s["x_ref"] - s["x"]) * UM, style, lw=1.1, label=name)
        axes[2].plot(s["t"], s["v"] * 1e3, style, lw=0.9, label=name)
    if task == "triangle":
        for r in detect_reversals(ref["t"], ref["v_ref"]):
            for a in axes:
                a.axvline(r, color="0.75", lw=0.6, ls=":")
    axes[0].set_ylabel("x [um]")
    axes[1].set_ylabel("error x_ref - x [um]")
    axes[2].set_ylabel("velocity [mm/s]")
    if vlim is not None:
        axes[2].set_ylim(-vlim, vlim)
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(title, fontsize=9)
    for a in axes:
        a.legend(fontsize=8, loc=legend)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_ramp(res: ReproResult, path: Path, drift: str = "none") -> None:
    """Fig. 5: ramp displacement, tracking error and velocity (stick-slip creep under PID)."""
    title = f"Fig. 5 - low-speed ramp, 50 um/s (drift: {drift}): stick-slip creep under PID"
    _plot_tracking(res, path, "ramp", drift, title, legend="upper left")


def plot_triangle(res: ReproResult, path: Path, drift: str = "none") -> None:
    """Fig. 6: triangle displacement, error and velocity: truncation and dead zone at reversals."""
    title = f"Fig. 6 - triangle +-10 um (drift: {drift}): truncation at reversals under PID"
    _plot_tracking(res, path, "triangle", drift, title, legend="upper right", vlim=1.0)


def plot_estimates(res: ReproResult, path: Path) -> None:
    """Convergence of sigma0-hat, sigma1-hat, sigma2-hat on the step, with and without drift."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for drift, style in (("none", "C3"), ("warmup", "C2")):
        ep = res.episodes[("adaptive", "step", drift)]
        n_rec = len(ep.extras["sigma0"])  # recorded at each decision: the samples t_0 .. t_{n-1}
        t = ep.column("t")[:n_rec]
        true = {n: np.array([i["friction"][n] for i in ep.infos[:n_rec]]) for n in ("sigma0", "sigma1", "sigma2")}
        for ax, n in zip(axes, ("sigma0", "sigma1", "sigma2"), strict=True):
            ax.plot(t, ep.extras[n], style, lw=1.2, label=f"estimate ({drift})")
            ax.plot(t, true[n], style, lw=0.8, ls="--", label=f"true ({drift})")
    for ax, n, unit in zip(axes, ("sigma0", "sigma1", "sigma2"), ("N/m", "N s/m", "N s/m"), strict=True):
        ax.set_title(f"{n} [{unit}]", fontsize=9)
        ax.set_xscale("symlog", linthresh=0.01)
        ax.set_xlabel("t [s] (log beyond 10 ms)")
        ax.legend(fontsize=7)
    fig.suptitle("Adaptive LuGre compensation: estimates on the step task (start at 0.5x nominal)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def reproduce(out: str | Path = "results/reproduce", progress: bool = True) -> ReproResult:
    """Run the reproduction and write its figures and tables to ``out``.

    :param out: output folder (created).
    :param progress: print what is written.
    :return: the :class:`ReproResult`.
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
    (out / "metrics.json").write_text(json.dumps({"unit": "um (velocity rows mm/s)", "rows": payload}, indent=1))
    if progress:
        print(md)
        print(f"figures and tables written to {out}/ (runs took {res.wall_time:.1f} s)")
    return res
