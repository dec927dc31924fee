"""Control effort metrics of dhc-bench episodes: total variation of the controller output and stepper pulses.

Re-exported by :mod:`dhc_bench.eval.metrics`, whose registry (:data:`~dhc_bench.eval.metrics.METRICS`)
reports them under the keys ``control_tv`` and ``stepper_pulses``.
"""

from __future__ import annotations

import math

import numpy as np

from dhc_bench.eval.trajectory import Trajectory

__all__ = ["control_total_variation", "stepper_pulses"]


def control_total_variation(traj: Trajectory, u_init: float = 0.0) -> float:
    r"""Total variation of the controller output.

    .. math:: TV(u) = |u_0 - u_{init}| + \sum_{k \ge 1} |u_k - u_{k-1}| \quad [u]

    with :math:`u_{init}` the output before the first sample (the env resets it to 0, so the
    result is the same whether or not the reset info, with u = 0, is part of the trajectory).

    Parameters
    ----------
    traj : Trajectory
    u_init : float
        Controller output before the first sample [u]; default 0.

    Returns
    -------
    float
        Total variation [u] (stepper angle travelled: ``k4 TV`` [rad]).
    """
    return float(np.sum(np.abs(np.diff(traj.u, prepend=u_init))))


def stepper_pulses(
    traj: Trajectory, steps_per_rev: int | None = None, k4: float | None = None, u_init: float = 0.0
) -> float:
    r"""Count the stepper pulses the controller output commands (quantized stepper).

    .. math::
        n_k = \left\lfloor \frac{k_4 u_k}{2\pi / N_{rev}} + \tfrac12 \right\rfloor, \qquad
        P = |n_0 - n_{init}| + \sum_{k \ge 1} |n_k - n_{k-1}| \quad [-]

    (the plant's quantization, rounding half up), with :math:`N_{rev}` = ``steps_per_rev`` and
    :math:`n_{init}` the step count of ``u_init``.

    Parameters
    ----------
    traj : Trajectory
    steps_per_rev : int or None
        Stepper resolution; default ``traj.steps_per_rev``. Required (one or the other).
    k4 : float or None
        Stepper gear [rad/u]; default ``traj.k4`` (the default cylinder's, 18000).
    u_init : float
        Controller output before the first sample [u]; default 0.

    Returns
    -------
    float
        Pulse count [-] (an integer value).
    """
    spr = traj.steps_per_rev if steps_per_rev is None else steps_per_rev
    if spr is None:
        raise ValueError("stepper_pulses: the stepper is continuous (steps_per_rev is None)")
    if isinstance(spr, bool) or not isinstance(spr, (int, np.integer)) or spr < 1:
        raise ValueError(f"steps_per_rev must be an integer >= 1, got {spr!r}")
    gear = traj.k4 if k4 is None else float(k4)
    q = 2.0 * math.pi / spr
    n = np.floor(gear * np.concatenate(([u_init], traj.u)) / q + 0.5)
    return float(np.sum(np.abs(np.diff(n))))
