r"""PID-B with static feed-forward on the nominal model: the benchmark's 0 (what a competent engineer ships).

:class:`FeedforwardController` adds to PID-B (:data:`~dhc_bench.agents.pid.PID_B`) the feed-forward
terms an engineer derives from the catalogue alone, with no estimation and no learning:

* the **reference**: the stepper command that puts the piston on ``x_ref`` through the screw
  feedback, ``k2 x_ref / k4``, and the valve opening that feeds the flow of ``v_ref``,
  ``A v_ref / (kq k1 k4)``;
* the **static friction curve** of the nominal LuGre parameters (Stribeck + viscous), as a force
  ``F_s(v_d) = (Fc + (Fs - Fc) exp(-(v_d/vs)^2)) tanh(v_d / v_b) + sigma2 v_ref`` at the *desired*
  velocity ``v_d = v_ref + lambda e`` (the reference velocity plus a correction towards the target,
  so that the compensation also acts at standstill, smoothed over ``v_b``);
* the **measured load** ``F_L`` (v1: the load cell);

each force converted to controller output through the nominal static hydraulic gain
``G = Kce / (A kq k1 k4)`` [u/N] (the valve opening that holds the pressure ``F / A`` against the
leakage). The integrator runs only while the reference moves (frozen at standstill: the classic
remedy for integral hunting against stiction).

Notes
-----
::

    e   = x_ref - x_m
    v_d = v_ref + lambda e
    u   = u_PID-B + k2 x_ref / k4 + A v_ref / (kq k1 k4) + G (F_s(v_d) + F_L)

Defaults ``lambda = 30`` 1/s and ``v_b = 2e-5`` m/s. Told the nominal model only.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from dhc_env.params import stribeck

from .base import PlantModel, Signals
from .pid import PIDController

__all__ = ["TUNED", "TUNED_RECORD", "FeedforwardController"]

#: The tuned preset (``FeedforwardController(env, tuned=True)``): the configuration chosen by the
#: benchmark's one tuning procedure (:func:`dhc_bench.eval.tuning.tune`, budget 32, seed 0, on the
#: tuning cells no suite uses); its record, with every configuration tried, is :data:`TUNED_RECORD`.
TUNED: dict[str, float] = {
    "v_band": 8.874670609540102e-06,
    "lam": 13.668451231827863,
    "Kp": 0.0063362691342760055,
    "Ki": 1.8917348924293407,
    "Kd": 5.3955106335218396e-05,
}
#: The tuning record of :data:`TUNED` (repository path, from the repository root).
TUNED_RECORD: str = "agents/tuned/pid_ff.json"


class FeedforwardController(PIDController):
    """PID-B plus reference, static-friction (Stribeck) and load feed-forward on the nominal model.

    Parameters
    ----------
    env : gymnasium.Env or PlantModel
        The environment (through any wrappers) or its nominal model.
    lam : float, optional
        Error gain of the desired velocity ``v_d = v_ref + lam e`` [1/s]; default 30 (tuned preset:
        :data:`TUNED`).
    v_band : float, optional
        Smoothing band of the friction sign, ``tanh(v_d / v_band)`` [m/s]; default 2e-5 (tuned
        preset: :data:`TUNED`).
    friction : bool
        Static friction feed-forward; default True.
    load : bool
        Measured-load feed-forward; default True.
    reference : bool
        Position and velocity feed-forward of the reference; default True.
    hold_integrator : bool
        Keep integrating at standstill (``False``, default: integrate only while ``v_ref != 0``).
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one.
    Kp, Ki, Kd : float, optional
        PID gains [u/m, u/(m s), u s/m]; default PID-B's (tuned preset: :data:`TUNED`).
    tuned : bool
        Take the defaults of ``lam``, ``v_band``, ``Kp``, ``Ki``, ``Kd`` from the tuned preset
        :data:`TUNED` (arguments given explicitly still win); default False (today's zero).
    """

    def __init__(
        self,
        env: gym.Env | VectorEnv | PlantModel,
        lam: float | None = None,
        v_band: float | None = None,
        friction: bool = True,
        load: bool = True,
        reference: bool = True,
        hold_integrator: bool = False,
        model: PlantModel | None = None,
        Kp: float | None = None,
        Ki: float | None = None,
        Kd: float | None = None,
        tuned: bool = False,
    ) -> None:
        if tuned:
            lam = TUNED["lam"] if lam is None else lam
            v_band = TUNED["v_band"] if v_band is None else v_band
            Kp = TUNED["Kp"] if Kp is None else Kp
            Ki = TUNED["Ki"] if Ki is None else Ki
            Kd = TUNED["Kd"] if Kd is None else Kd
        lam = 30.0 if lam is None else lam
        v_band = 2e-5 if v_band is None else v_band
        super().__init__(env, tuning="B", Kp=Kp, Ki=Ki, Kd=Kd, model=model)
        self.tuned = bool(tuned)
        if not (math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam must be finite and >= 0 [1/s], got {lam!r}")
        if not (math.isfinite(v_band) and v_band > 0):
            raise ValueError(f"v_band must be finite and > 0 [m/s], got {v_band!r}")
        self.lam, self.v_band = float(lam), float(v_band)
        self.use_friction, self.use_load, self.use_reference = bool(friction), bool(load), bool(reference)
        self.hold_integrator = bool(hold_integrator)
        c = self.model.cylinder
        #: Nominal static hydraulic gain force -> controller output [u/N].
        self.gain = c.Kce / (c.A * c.kq * c.k1 * c.k4)
        self._kx = c.k2 / c.k4
        self._kv = c.A / (c.kq * c.k1 * c.k4)
        self.name = "PID-B+FF (tuned)" if tuned else "PID-B+FF"

    def static_friction(self, v_d: float, v_ref: float) -> float:
        """Nominal static friction force [N] at the desired velocity ``v_d`` (viscous part on ``v_ref``).

        Parameters
        ----------
        v_d : float
            Desired velocity [m/s], whose sign (smoothed over ``v_band``) sets the Stribeck term's.
        v_ref : float
            Reference velocity [m/s], on which the viscous part ``sigma2 v_ref`` acts.

        Returns
        -------
        float
            ``stribeck(v_d) tanh(v_d / v_band) + sigma2 v_ref`` [N] with the nominal (catalogue)
            friction parameters.
        """
        f = self.model.friction
        return stribeck(v_d, f.Fc, f.Fs, f.vs) * math.tanh(v_d / self.v_band) + f.sigma2 * v_ref

    def _control(self, state: list[float], s: Signals) -> float:
        k3, dt, g = self.model.cylinder.k3, self.model.dt, self.gains
        e = k3 * s.error
        de = k3 * (s.v_ref - s.v)
        if self.hold_integrator or s.v_ref != 0.0:
            state[0] += e * dt
        u = g.Kp * e + g.Ki * state[0] + g.Kd * de
        if self.use_reference:
            u += self._kx * s.x_ref + self._kv * s.v_ref
        force = 0.0
        if self.use_friction:
            force += self.static_friction(s.v_ref + self.lam * s.error, s.v_ref)
        if self.use_load:
            force += s.F_L
        return u + self.gain * force

    def describe(self) -> dict[str, Any]:
        """Gains, options and knowledge, for results and the leaderboard (the card's observes and knows)."""
        told = "nominal" if self.knowledge.startswith("nominal") else "designer-supplied"
        card = {
            "name": self.name,
            "gains": {**vars(self.gains), "lam": self.lam, "v_band": self.v_band},
            "friction": self.use_friction,
            "load": self.use_load,
            "reference": self.use_reference,
            "hold_integrator": self.hold_integrator,
            "observes": ["error", "x_ref", "v_ref", "v", "F_L"],
            "knows": f"{told} hydraulic and static friction (Stribeck) parameters; no estimation"
            + ("; gains and bands from the benchmark's tuning procedure" if self.tuned else " (the 0 of scale v1)"),
            "told": self.knowledge,
        }
        if self.tuned:
            card["tuned"] = {"record": TUNED_RECORD, "procedure": "dhc_bench.eval.tuning.tune"}
        return card
