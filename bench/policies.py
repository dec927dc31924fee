"""The PID baselines as policies of the check simulator :mod:`dhc_env.validation`.

:func:`dhc_env.validation.simulate_reference` and :func:`dhc_env.validation.simulate_kernel` take
a policy ``policy(meas, ref) -> u`` on the noise-free state (``meas = (x, v, p)``, ``ref = (x_ref,
v_ref, a_ref, F_L)``) and know no controller. This module gives the benchmark's PID in that form:
the law of :class:`dhc_bench.agents.pid.PIDController` with its gains (:data:`~dhc_bench.agents.pid.PID_B`
by default), in float64 throughout (``PIDController.predict`` works on float32 observations and
actions, which would put a rounding error of 1e-7 into a comparison at the 1e-9 m level).
"""

from __future__ import annotations

import numpy as np

from dhc_bench.agents.pid import PID_B, TUNINGS, PIDGains, pid_output
from dhc_env import ACTION_SCALE, CylinderParams
from dhc_env.validation import Policy

__all__ = ["CONTROLLERS", "named_policy", "pid_policy", "proportional_policy"]

#: The closed-loop controllers of the accuracy runs, by name (PID-B first, then PID-A).
CONTROLLERS: dict[str, PIDGains] = {f"PID-{k}": TUNINGS[k] for k in sorted(TUNINGS, reverse=True)}

_K3 = CylinderParams().k3


class _PID:
    """PID on the sensor error with conditional-integration anti-windup (see :func:`pid_policy`)."""

    def __init__(self, gains: PIDGains, k3: float, dt: float, u_max: float) -> None:
        self.gains, self.k3, self.dt, self.u_max = gains, k3, dt, u_max
        self.integral = 0.0

    def reset(self) -> None:
        """Clear the integral of the error [m s]."""
        self.integral = 0.0

    def __call__(self, meas: np.ndarray, ref: np.ndarray) -> float:
        e = self.k3 * (ref[0] - meas[0])
        de = self.k3 * (ref[1] - meas[1])
        u, self.integral = pid_output(self.gains, self.integral, e, de, self.dt, self.u_max)
        return float(u)


def pid_policy(
    kp: float = PID_B.Kp,
    ki: float = PID_B.Ki,
    kd: float = PID_B.Kd,
    *,
    k3: float = _K3,
    dt: float = 1e-3,
    u_max: float = ACTION_SCALE,
) -> Policy:
    """PID on the sensor error ``e = k3 (x_ref - x)``; the defaults are PID-B's gains.

    ``u = kp e + ki I + kd de/dt`` with ``I_k = I_{k-1} + e_k dt`` (frozen while ``|u| >= u_max``
    and ``e`` pushes further) and ``de/dt = k3 (v_ref - v)`` from the measured velocity: the law
    :func:`~dhc_bench.agents.pid.pid_output` of :class:`~dhc_bench.agents.pid.PIDController`.

    Parameters
    ----------
    kp : float
        Proportional gain [u/m]. Default PID-B's.
    ki : float
        Integral gain [u/(m s)]. Default PID-B's.
    kd : float
        Derivative gain [u s/m]. Default PID-B's.
    k3 : float
        Position-sensor gain [-]; default the default cylinder's.
    dt : float
        Control period [s]; default 1e-3.
    u_max : float
        Output bound for the anti-windup [u]; default ``ACTION_SCALE``.

    Returns
    -------
    Policy
        A callable ``policy(meas, ref) -> u`` with a ``reset()`` method.
    """
    return _PID(PIDGains(float(kp), float(ki), float(kd)), float(k3), float(dt), float(u_max))


def proportional_policy(kp: float = PID_B.Kp, ki: float = PID_B.Ki, *, k3: float = _K3, dt: float = 1e-3) -> Policy:
    """Proportional control on the sensor error ``e = k3 (x_ref - x)``, with integral action.

    ``u = kp e + ki integral(e dt)``. Proportional action alone leaves the piston far short of
    the reference (the loop gain ``kp k3 k4 / k2`` is 0.26 at PID-B's ``kp``) and mostly inside
    the friction deadband; the integral action (default PID-B's ``ki``) pushes it through
    stiction, so that stick-slip occurs. Pass ``ki=0`` for pure proportional control.

    Parameters
    ----------
    kp : float
        Proportional gain [u/m]. Default PID-B's Kp.
    ki : float
        Integral gain [u/(m s)]. Default PID-B's Ki.
    k3 : float
        Position-sensor gain [-]; default the default cylinder's.
    dt : float
        Control period [s]; default 1e-3.

    Returns
    -------
    Policy
        A callable ``policy(meas, ref) -> u`` with a ``reset()`` method.
    """
    return pid_policy(kp, ki, 0.0, k3=k3, dt=dt)


def named_policy(name: str) -> Policy:
    """The PID policy of a controller of :data:`CONTROLLERS` (``"PID-B"``, ``"PID-A"``).

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.

    Returns
    -------
    Policy
        :func:`pid_policy` with that controller's gains [u/m, u/(m s), u s/m].
    """
    g = CONTROLLERS[name]
    return pid_policy(g.Kp, g.Ki, g.Kd)
