"""PID position controller on the sensor error, the benchmark's learned-free reference (score 0)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from .base import Controller, PlantModel, Signals

__all__ = ["PID_A", "PID_B", "TUNINGS", "PIDController", "PIDGains", "pid_output"]


@dataclass(frozen=True)
class PIDGains:
    """PID gains on the sensor error ``e = k3 (x_ref - x)`` [m] with output the paper's u.

    Parameters
    ----------
    Kp : float
        Proportional gain [u/m].
    Ki : float
        Integral gain [u/(m s)].
    Kd : float
        Derivative gain [u s/m].
    """

    Kp: float
    Ki: float
    Kd: float


#: Tuned on the frictionless linear model for a sensitivity peak Ms <= 1.4 and gain margin >= 2
#: (phase margin 51 deg): the default, and the leaderboard's 0 reference.
PID_B = PIDGains(Kp=0.009, Ki=3.75, Kd=1e-4)
#: The more cautious tuning, Ms <= 1.2.
PID_A = PIDGains(Kp=0.004, Ki=1.375, Kd=5e-5)

#: The named tunings, by the letter of :class:`PIDController`'s ``tuning``.
TUNINGS: dict[str, PIDGains] = {"A": PID_A, "B": PID_B}


def pid_output(gains: PIDGains, integral: float, e: float, de: float, dt: float, umax: float) -> tuple[float, float]:
    r"""One step of the PID law with conditional-integration anti-windup, in float64.

    The one implementation of the law: :class:`PIDController` and the check simulator's policies
    (:mod:`dhc_bench.bench.policies`) both call it.

    Parameters
    ----------
    gains : PIDGains
        ``Kp, Ki, Kd`` [u/m, u/(m s), u s/m].
    integral : float
        Integral of the error before this step, ``I_{k-1}`` [m s].
    e : float
        Sensor error ``k3 (x_ref - x)`` [m].
    de : float
        Its derivative ``k3 (v_ref - v)`` from the measured velocity [m/s].
    dt : float
        Control period [s].
    umax : float
        Output magnitude at which the integral freezes [u].

    Returns
    -------
    u : float
        Controller output [u].
    integral : float
        Integral of the error after this step, ``I_k`` [m s].

    Notes
    -----
    .. math::

        I_k = I_{k-1} + e_k\,dt, \qquad u_k = K_p e_k + K_i I_k + K_d \dot e_k

    unless ``|u_k| >= umax`` and ``u_k e_k > 0`` (the output saturated and the error pushing
    further): then ``I_k = I_{k-1}`` and ``u_k = K_p e_k + K_i I_{k-1} + K_d de_k``.
    """
    integ = integral + e * dt
    u = gains.Kp * e + gains.Ki * integ + gains.Kd * de
    if abs(u) >= umax and u * e > 0:  # anti-windup: do not integrate further into saturation
        return gains.Kp * e + gains.Ki * integral + gains.Kd * de, integral
    return u, integ


class PIDController(Controller):
    r"""PID on the position-sensor error with conditional-integration anti-windup.

    Notes
    -----
    With the sensor gain k3 (paper: ``y = k3 x`` compared with ``r = k3 x_ref``)::

        e     = k3 (x_ref - x)
        de/dt = k3 (v_ref - v)                 (measured velocity: no differentiation noise)
        I_k   = I_{k-1} + e_k dt               (frozen while the output is saturated and e pushes further)
        u     = Kp e + Ki I + Kd de/dt

    The PID uses the measured position and velocity only (no model, no load, no pressure).

    Parameters
    ----------
    env : gymnasium.Env, gymnasium.vector.VectorEnv or PlantModel
        The environment (through any wrappers), a vector environment, or its nominal model.
    tuning : {"B", "A"}
        Named gains: PID-B (default, Ms <= 1.4) or PID-A (Ms <= 1.2).
    Kp, Ki, Kd : float, optional
        Override the tuning's gains [u/m, u/(m s), u s/m].
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one (the PID uses only ``k3``,
        ``dt`` and the action scale).
    """

    def __init__(
        self,
        env: gym.Env | VectorEnv | PlantModel,
        tuning: str = "B",
        Kp: float | None = None,
        Ki: float | None = None,
        Kd: float | None = None,
        model: PlantModel | None = None,
    ) -> None:
        super().__init__(env, model)
        if tuning not in TUNINGS:
            raise ValueError(f"unknown PID tuning {tuning!r}; allowed: {sorted(TUNINGS)}")
        g = TUNINGS[tuning]
        self.gains = PIDGains(g.Kp if Kp is None else Kp, g.Ki if Ki is None else Ki, g.Kd if Kd is None else Kd)
        for k, v in vars(self.gains).items():
            if not v >= 0:
                raise ValueError(f"PID gain {k} must be >= 0, got {v}")
        self.name = f"PID-{tuning}" if (Kp, Ki, Kd) == (None, None, None) else "PID-custom"

    def _new_state(self) -> list[float]:
        return [0.0]  # integral of e [m s]

    def _control(self, state: list[float], s: Signals) -> float:
        k3 = self.model.cylinder.k3
        u, state[0] = pid_output(
            self.gains, state[0], k3 * s.error, k3 * (s.v_ref - s.v), self.model.dt, self.model.action_scale
        )
        return u

    def describe(self) -> dict[str, Any]:
        """Gains and knowledge, for results and the leaderboard."""
        ms = {"PID-A": "1.2", "PID-B": "1.4"}.get(self.name)
        tuned = f"gains tuned on the frictionless linear model, Ms <= {ms}" if ms else "custom gains"
        return {
            "name": self.name,
            "gains": vars(self.gains),
            "observes": ["error", "v_ref", "v"],
            "knows": f"nothing of the plant ({tuned})",
            "told": self.knowledge,
        }
