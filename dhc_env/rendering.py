"""Rendering of a recent trajectory as an RGB array (matplotlib, imported only when used)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["render_history"]

#: Number of most recent control steps drawn.
WINDOW = 1000


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is a core dependency
        raise ImportError("rendering needs matplotlib: pip install 'dhc-bench'") from exc
    return plt


def render_history(history: Sequence[tuple[float, float, float, float, float]], title: str = "") -> np.ndarray:
    """Draw position vs reference, tracking error and friction force of the last steps.

    Parameters
    ----------
    history : sequence of tuple
        Rows ``(t, x, x_ref, F_f, u)`` [s, m, m, N, u]; the last :data:`WINDOW` are drawn.
    title : str
        Figure title.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` uint8 image.
    """
    plt = _pyplot()
    rows = np.asarray(history[-WINDOW:], dtype=float).reshape(-1, 5)
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 4.8), dpi=80, sharex=True)
    t, x, xr, ff = rows[:, 0], rows[:, 1] * 1e6, rows[:, 2] * 1e6, rows[:, 3]
    axes[0].plot(t, xr, "k--", lw=1, label="reference")
    axes[0].plot(t, x, "C0", lw=1.2, label="piston")
    axes[0].set_ylabel("x [um]")
    axes[0].legend(loc="best", fontsize=7)
    axes[1].plot(t, xr - x, "C3", lw=1)
    axes[1].set_ylabel("error [um]")
    axes[2].plot(t, ff, "C2", lw=1)
    axes[2].set_ylabel("F_f [N]")
    axes[2].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img
