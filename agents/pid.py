"""PID position controller on the sensor error, the benchmark's learned-free reference (score 0)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from .base import Controller, PlantModel, Signals

__all__ = ["PID_A", "PID_B", "PIDController", "PIDGains"]


@dataclass(frozen=True)
class PIDGains:
    """PID gains on the sensor error ``e = k3 (x_ref - x)`` [m] with output the paper's u.

    :param Kp: proportional gain [u/m].
    :param Ki: integral gain [u/(m s)].
    :param Kd: derivative gain [u s/m].
    """

    Kp: float
    Ki: float
    Kd: float


#: Tuned on the frictionless linear model for a sensitivity peak Ms <= 1.4 and gain margin >= 2
#: (phase margin 51 deg): the default, and the leaderboard's 0 reference.
PID_B = PIDGains(Kp=0.009, Ki=3.75, Kd=1e-4)
#: The more cautious tuning, Ms <= 1.2.
PID_A = PIDGains(Kp=0.004, Ki=1.375, Kd=5e-5)

TUNINGS = {"A": PID_A, "B": PID_B}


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
    env : gymnasium.Env or PlantModel
        The environment (through any wrappers) or its nominal model.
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
        env: gym.Env | PlantModel,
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
        dt = self.model.dt
        umax = self.model.action_scale
        g = self.gains
        e = k3 * s.error
        de = k3 * (s.v_ref - s.v)
        integ = state[0] + e * dt
        u = g.Kp * e + g.Ki * integ + g.Kd * de
        if abs(u) >= umax and u * e > 0:  # anti-windup: do not integrate further into saturation
            u = g.Kp * e + g.Ki * state[0] + g.Kd * de
        else:
            state[0] = integ
        return u

    def describe(self) -> dict[str, Any]:
        """Gains and knowledge, for results and the leaderboard."""
        return {
            "name": self.name,
            "gains": vars(self.gains),
            "observes": ["x", "v", "x_ref", "v_ref"],
            "knows": self.knowledge,
        }
