"""Figures: the reproduction (the paper's Figs. 4-6, the adaptive law's estimates), performance profiles.

:func:`pyplot` gives matplotlib's ``pyplot`` on the non-interactive Agg back end; every report
draws through it. The ``plot_*`` functions draw the episodes of a
:class:`~dhc_bench.reports.reproduce.ReproResult`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dhc_bench.eval.metrics import detect_reversals
from dhc_bench.eval.rollout import Episode

if TYPE_CHECKING:
    from dhc_bench.eval.stats import ScoreTable
    from dhc_bench.reports.reproduce import ReproResult

__all__ = ["UM", "plot_estimates", "plot_performance_profiles", "plot_ramp", "plot_step", "plot_triangle", "pyplot"]

#: Micrometres per metre [um/m].
UM = 1e6


def pyplot() -> Any:
    """Matplotlib's ``pyplot`` on the Agg back end (files only, no display) [-]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(ep: Episode) -> dict[str, np.ndarray]:
    return {k: ep.column(k) for k in ("t", "x", "x_ref", "v", "v_ref", "F_L", "F_f")}


def plot_step(res: ReproResult, path: Path, drift: str = "none") -> None:
    """Fig. 4: step response with the load step, PID-B and PID-A vs adaptive, and an enlarged view.

    Displacement [um] against time [s]; the enlarged view spans 0.3-2.0 s and 70-130 um.

    Parameters
    ----------
    res : ReproResult
        The reproduction's episodes (:func:`~dhc_bench.reports.reproduce.run_all`); it must hold the
        ``("PID-A" | "PID-B" | "adaptive", "step", drift)`` episodes (``KeyError`` otherwise).
    path : pathlib.Path
        Image file to write (format from its suffix, 130 dpi); its folder must exist.
    drift : str
        Drift scenario of the episodes drawn (a scenario ``res`` was run under). Default ``"none"``.
    """
    plt = pyplot()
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
    plt = pyplot()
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
    """Fig. 5: ramp displacement, tracking error and velocity (stick-slip creep under PID).

    Three panels against time [s]: displacement [um], error ``x_ref - x`` [um], velocity [mm/s].

    Parameters
    ----------
    res : ReproResult
        The reproduction's episodes (:func:`~dhc_bench.reports.reproduce.run_all`); it must hold the
        ``("PID-A" | "PID-B" | "adaptive", "ramp", drift)`` episodes (``KeyError`` otherwise).
    path : pathlib.Path
        Image file to write (format from its suffix, 130 dpi); its folder must exist.
    drift : str
        Drift scenario of the episodes drawn (a scenario ``res`` was run under). Default ``"none"``.
    """
    title = f"Fig. 5 - low-speed ramp, 50 um/s (drift: {drift}): stick-slip creep under PID"
    _plot_tracking(res, path, "ramp", drift, title, legend="upper left")


def plot_triangle(res: ReproResult, path: Path, drift: str = "none") -> None:
    """Fig. 6: triangle displacement, error and velocity: truncation and dead zone at reversals.

    Three panels against time [s]: displacement [um], error ``x_ref - x`` [um], velocity [mm/s]
    (shown within +-1 mm/s), with the reference's reversals marked.

    Parameters
    ----------
    res : ReproResult
        The reproduction's episodes (:func:`~dhc_bench.reports.reproduce.run_all`); it must hold the
        ``("PID-A" | "PID-B" | "adaptive", "triangle", drift)`` episodes (``KeyError`` otherwise).
    path : pathlib.Path
        Image file to write (format from its suffix, 130 dpi); its folder must exist.
    drift : str
        Drift scenario of the episodes drawn (a scenario ``res`` was run under). Default ``"none"``.
    """
    title = f"Fig. 6 - triangle +-10 um (drift: {drift}): truncation at reversals under PID"
    _plot_tracking(res, path, "triangle", drift, title, legend="upper right", vlim=1.0)


def plot_estimates(res: ReproResult, path: Path) -> None:
    """Convergence of sigma0-hat, sigma1-hat, sigma2-hat on the step, with and without drift.

    One panel per parameter (sigma0 [N/m], sigma1 and sigma2 [N s/m]): the adaptive law's estimates
    and the plant's true values against time [s] (linear to 10 ms, logarithmic beyond).

    Parameters
    ----------
    res : ReproResult
        The reproduction's episodes (:func:`~dhc_bench.reports.reproduce.run_all`); it must hold
        ``("adaptive", "step", "none")`` and ``("adaptive", "step", "warmup")`` (``KeyError``
        otherwise), with the estimates recorded in their ``extras``.
    path : pathlib.Path
        Image file to write (format from its suffix, 130 dpi); its folder must exist.
    """
    plt = pyplot()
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


def plot_performance_profiles(
    tables: Mapping[str, ScoreTable],
    path: str | Path,
    taus: np.ndarray | Sequence[float] | None = None,
    title: str = "Performance profiles (scale v1)",
) -> Path:
    """Draw the performance profiles of several agents in one figure (matplotlib, Agg) and save it.

    Parameters
    ----------
    tables : mapping of str to ScoreTable
        Agent name -> its scores.
    path : str or Path
        Output image (PNG, SVG, ... by suffix).
    taus : array_like, optional
        Thresholds; default -100 .. 100 in steps of 2.
    title : str
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    from dhc_bench.eval.stats import performance_profile

    plt = pyplot()
    t = np.arange(-100.0, 100.0 + 1e-9, 2.0) if taus is None else np.asarray(taus, dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, tab in tables.items():
        ax.plot(t, performance_profile(tab, t), label=name)
    ax.set_xlabel("score threshold tau [-]")
    ax.set_ylabel("fraction of runs x columns with score > tau")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
