r"""The paper's adaptive LuGre friction compensation engineered for the v1 sensors: an adaptive servo.

:class:`AdaptiveServoController` keeps what the paper's law is about, the LuGre friction model
with its dual observer (paper eqs. 11, 15) and the online estimation of sigma0, sigma1, sigma2
with projection (paper eqs. 18-20, ``DESIGN.md`` section 4), and replaces what the v1 sensors
cannot carry: the estimated friction force is fed forward into a position servo (PID-B with the
reference, load and friction feed-forward of :class:`~dhc_bench.agents.feedforward.FeedforwardController`)
instead of being realized by backstepping on the noisy, delayed pressure reading; the friction
model is driven at the desired velocity (desired compensation); and the hydraulic mode is damped
through a pressure *observer* on the nominal continuity equation, not the transducer. The v0 design
(:class:`~dhc_bench.agents.adaptive.AdaptiveController`) stays the law of the ``paper`` suite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from .base import Controller, PlantModel, Signals

__all__ = [
    "SERVO_DELAY_MARGIN",
    "SERVO_GAINS",
    "SERVO_TUNED",
    "SERVO_TUNED_DELAY_MARGIN",
    "SERVO_TUNED_RECORD",
    "SERVO_TUNING",
    "AdaptiveServoController",
    "AdaptiveServoGains",
    "AdaptiveServoState",
]


@dataclass(frozen=True)
class AdaptiveServoGains:
    """Gains of :class:`AdaptiveServoController` (frozen: a tuning procedure replaces the whole set).

    Parameters
    ----------
    lam : float
        Error gain of the desired velocity ``v_d = v_ref + v_e tanh(lam e / v_e)`` [1/s] (the
        paper's k of ``v_eq = dx_d/dt - k e1``). Default 60 (tuned, :data:`SERVO_TUNING`).
    v_e : float
        Saturation of the error part of ``v_d`` [m/s]. Default 1e-4 (tuned).
    Kp : float
        Proportional gain on the sensor error ``k3 e`` [u/m]. Default 0.009 (PID-B).
    Ki : float
        Integral gain [u/(m s)]; the integral runs only while ``v_ref != 0``. Default 3.75 (PID-B).
    Kd : float
        Derivative gain on ``k3 (v_ref - v)`` [u s/m]. Default 1e-4 (PID-B).
    k0 : float
        Gain of the z0 observer (paper eq. 11) [-]. Default 0.01 (``DESIGN.md`` section 4).
    k1 : float
        Gain of the z1 observer (paper eq. 15) [-]. Default 1e-5 (``DESIGN.md`` section 4).
    gamma0 : float
        Adaptation gain of sigma0, ``d s0h/dt = -gamma0 z0h e2`` [N/m^3]. Default 2.5e19
        (``DESIGN.md`` section 4).
    gamma1 : float
        Adaptation gain of sigma1, ``d s1h/dt = -gamma1 (v_d - a z1h) e2`` [N s^2/m^3]. Default
        1.4e11 (``DESIGN.md`` section 4).
    gamma2 : float
        Adaptation gain of sigma2, ``d s2h/dt = -gamma2 v_d e2`` [N s^2/m^3]. Default 2e9
        (``DESIGN.md`` section 4).
    bounds : tuple of float
        Projection range of every estimate as multiples of its nominal value [-]. Default (0.2, 3)
        (as the paper's law).
    init_scale : float
        Initial estimates as a multiple of the nominal parameters [-]. Default 1 (the catalogue
        values: the best prior a deployed controller has).
    e_gate : float
        Adaptation runs only while ``|e| < e_gate`` [m]: a large error is a transient of the
        reference (the step's 100 um), not friction. Default 5e-6.
    lead : float
        Weight of the compressibility term ``(V0/beta) dF/dt`` of the friction feed-forward [-];
        0 gives the static hydraulic inverse only. Default 1.
    preview : float
        Reference preview [control periods] that offsets the actuation delay. Default 1 (the v1
        delay).
    k_pf : float
        Pressure-deviation feedback ``-k_pf (p_hat - p_d)`` expressed as an equivalent leakage
        [m^3/(s Pa)] (damps the hydraulic mode); 0 turns it and the observer off. Default 2e-10
        (tuned; the plant's own ``Kce`` is 1e-10).
    L_p : float
        Correction gain of the pressure observer by the transducer [1/s]. Default 0: the observer
        runs on the nominal model alone and the transducer is not read.
    w_pf : float
        High-pass corner of the pressure-deviation feedback [rad/s]: the feedback acts on the
        deviation minus its low-passed part, so that it leaves the static stiffness alone.
        Default 0: the whole deviation is fed back (measured: 5 rad/s scored 18.2 against 19.8
        on the tuning cells, not adopted).
    """

    lam: float = 60.0
    v_e: float = 1e-4
    Kp: float = 0.009
    Ki: float = 3.75
    Kd: float = 1e-4
    k0: float = 0.01
    k1: float = 1e-5
    gamma0: float = 2.5e19
    gamma1: float = 1.4e11
    gamma2: float = 2e9
    bounds: tuple[float, float] = (0.2, 3.0)
    init_scale: float = 1.0
    e_gate: float = 5e-6
    lead: float = 1.0
    preview: float = 1.0
    k_pf: float = 2e-10
    L_p: float = 0.0
    w_pf: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lam", "v_e", "init_scale", "e_gate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"AdaptiveServoGains.{name} must be a finite number > 0, got {v!r}")
        for name in (
            "Kp",
            "Ki",
            "Kd",
            "k0",
            "k1",
            "gamma0",
            "gamma1",
            "gamma2",
            "lead",
            "preview",
            "k_pf",
            "L_p",
            "w_pf",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"AdaptiveServoGains.{name} must be a finite number >= 0, got {v!r}")
        lo, hi = self.bounds
        if not (0 < lo <= 1 <= hi and math.isfinite(hi)):
            raise ValueError(f"AdaptiveServoGains.bounds must satisfy 0 < low <= 1 <= high < inf, got {self.bounds!r}")


#: The gains of the v1 catalogue (the defaults of :class:`AdaptiveServoGains`).
SERVO_GAINS = AdaptiveServoGains()

#: How :data:`SERVO_GAINS` were chosen (the tuning record).
SERVO_TUNING: dict[str, Any] = {
    "cells": (
        "DHC-Step-v1, DHC-Ramp-v1, DHC-Triangle-v1 x {none seed 300, warmup seed 301, wear seed 302, "
        "random seeds 200-203}: 21 episodes, seeds outside every suite of eval/suite.py "
        "(standard 0-9, heldout 0-4, validation 100-104, quick 0-1)"
    ),
    "criterion": "IQM of the scale-v1 cell scores against pid+ff on the same cells",
    "grid": {"k_pf": [1.5e-10, 2e-10, 3e-10], "lam": [60, 100], "v_e": [5e-5, 1e-4]},
    "budget": (
        "32 configurations in all: 19 while choosing the structure (class Notes), 12 in the final grid, "
        "1 check of w_pf = 5 rad/s (18.2, not adopted); a 33rd, e_gate = 2e-5 m, was measured after the budget "
        "was spent (21.5, step +23.4) and is not adopted: a candidate for the shared re-tune"
    ),
    "chosen": {"lam": 60.0, "v_e": 1e-4, "k_pf": 2e-10, "tuning_iqm": 19.8},
}

#: The tuned preset (``AdaptiveServoController(env, tuned=True)``, registered as ``adaptive:v1:tuned``):
#: the configuration chosen by the benchmark's one tuning procedure (:func:`dhc_bench.eval.tuning.tune`,
#: space ``adaptive:v1`` of :data:`dhc_bench.eval.tuning.SPACES`, budget 32, seed 0, on the 27 tuning
#: cells no suite uses), over :data:`SERVO_GAINS`; its record, with every configuration tried, is
#: :data:`SERVO_TUNED_RECORD`. The procedure chose the adaptation gate ``e_gate`` too (9.4 um; the
#: hand tuning's 5 um held the step loosely, see the class Notes).
SERVO_TUNED: dict[str, float] = {
    "lam": 51.45681338078434,
    "v_e": 0.0001424284102270721,
    "e_gate": 9.362458210612068e-06,
    "k_pf": 1.4445902604029624e-10,
    "gamma0": 1.382290842120988e19,
    "Kp": 0.007828679391266717,
    "Ki": 2.7652894872967915,
}
#: The tuning record of :data:`SERVO_TUNED` (repository path, from the repository root).
SERVO_TUNED_RECORD: str = "agents/tuned/adaptive_servo.json"

#: The measured delay margin of :data:`SERVO_GAINS` (``docs/studies/adaptive_servo.py delay``): the
#: largest total actuation delay [control periods] (the catalogue's is 1) at which none of the 21
#: tuning episodes terminates and every task's median IAE stays within 2x of its value at the
#: catalogue's delay, on the nominal plant and on the frictionless plant (controller told the
#: frictionless catalogue).
SERVO_DELAY_MARGIN: dict[str, Any] = {
    "criterion": "no termination in the 21 tuning episodes and median IAE of every task <= 2x its value at delay 1",
    "nominal": {"max_delay": 6, "extra_periods": 5, "first_termination": "none up to delay 10"},
    "frictionless": {"max_delay": 4, "extra_periods": 3, "first_termination": "delay 8 (2 of 21 episodes)"},
    "measured_delays": [1, 2, 3, 4, 5, 6, 8, 10],
}

#: The delay margin of the tuned preset :data:`SERVO_TUNED`, measured as :data:`SERVO_DELAY_MARGIN`
#: (the same 21 episodes, delays 1-10, the same criterion; ``AdaptiveServoController(env,
#: tuned=True)`` in ``cmd_delay`` of ``docs/studies/adaptive_servo.py``). Median IAE step / ramp /
#: triangle [um s] at delay 1: 2.01 / 0.24 / 0.62 nominal, 2.38 / 0.063 / 0.20 frictionless. The
#: nominal plant exceeds 2x first at delay 6 (step 5.91) and is back within it at 8 and 10; the
#: frictionless plant first at delay 4 (triangle 0.42 against 0.40), with the step at 17.6 at delay 8.
SERVO_TUNED_DELAY_MARGIN: dict[str, Any] = {
    "criterion": SERVO_DELAY_MARGIN["criterion"],
    "nominal": {"max_delay": 5, "extra_periods": 4, "first_termination": "none up to delay 10"},
    "frictionless": {"max_delay": 3, "extra_periods": 2, "first_termination": "delay 10 (7 of 21 episodes)"},
    "measured_delays": [1, 2, 3, 4, 5, 6, 8, 10],
}


@dataclass
class AdaptiveServoState:
    """Internal state of one loop.

    Parameters
    ----------
    z0, z1 : float
        Dual bristle observers z0-hat, z1-hat [m] (paper eqs. 11, 15).
    integral : float
        Integral of the sensor error ``k3 e`` [m s].
    theta : tuple of float
        Estimates ``(sigma2, sigma0, sigma1)`` [N s/m, N/m, N s/m].
    p_hat : float
        Observed load pressure, one period ahead [Pa].
    p_dc : float
        Low-passed pressure deviation [Pa] (only with ``w_pf > 0``).
    u_past : list of float
        Outputs of the last ``delay`` steps, oldest first [u] (the actions in flight).
    f_hat : float
        The last friction estimate [N] (diagnostics).
    """

    z0: float = 0.0
    z1: float = 0.0
    integral: float = 0.0
    theta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p_hat: float = 0.0
    p_dc: float = 0.0
    u_past: list[float] = field(default_factory=list)
    f_hat: float = 0.0


class AdaptiveServoController(Controller):
    r"""Adaptive LuGre friction compensation fed forward into a position servo (v1 sensors).

    Notes
    -----
    Signals: ``e = x_ref - x_m`` (encoder), ``v`` (the drive's velocity estimate), ``F_m`` (load
    cell); nominal parameters only. With ``d = preview`` periods of reference preview
    (``dt`` the period), the delay-compensated reference is::

        x_r = x_ref + d dt v_ref,   v_r = v_ref + d dt a_ref

    **Desired velocity and tracking error** (the paper's ``v_eq`` and ``e2``, DESIGN section 4,
    with its error term saturated)::

        v_d = v_r + v_e tanh(lam e / v_e)          (paper: v_eq = dx_d/dt - k e1, e1 = -e)
        e2  = v - v_d

    **Friction model at the desired velocity** (desired compensation, after Sadegh and Horowitz
    1990): the paper's LuGre form linear in its parameters (paper eq. 2 rewritten, DESIGN section
    4), with ``a = |v_d| / g(v_d)`` from the nominal ``g`` (Stribeck exponent ``(v/vs)^2``)::

        F_hat = s2h v_d + s0h z0h + s1h (v_d - a z1h)

    **Dual observer** (paper eqs. 11 and 15), discretized exactly for ``v_d, e2`` held over a
    period, and **adaptation** (paper eqs. 18-20), Euler with projection onto
    ``bounds x nominal``, run only while ``|e| < e_gate``::

        dz0h/dt = v_d - a z0h - k0 e2              dz1h/dt = v_d - a z1h + k1 a e2
        ds2h/dt = -gamma2 v_d e2    ds0h/dt = -gamma0 z0h e2    ds1h/dt = -gamma1 (v_d - a z1h) e2

    **Force feed-forward** through the nominal hydraulic inverse (continuity eq. 4, valve eq. 3,
    screw feedback eq. 1): the force ``F`` needs the pressure ``F/A``, held against the leakage by
    the static gain ``G = Kce / (A kq k1 k4)`` [u/N] and built against the oil's compliance by
    ``G_d = (V0/beta) / (A kq k1 k4)`` [u s/N]::

        F_ff = F_hat + F_m + m a_ref
        u_ff = (k2/k4) x_r + A v_r / (kq k1 k4) + G F_ff + lead G_d s0h dz0h/dt

    **Servo and damping**: PID-B on ``k3 e`` (integral only while ``v_ref != 0``, as pid+ff) and a
    feedback of the pressure's deviation from the one the feed-forward asks for, with the
    pressure from an observer of the nominal continuity equation driven by the output applied
    ``delay`` periods ago (``u_{k-delay}``), not from the transducer (``L_p = 0``)::

        dp_hat/dt = (beta/V0) (kq k1 (k4 u_{k-delay} - k2 x_m) - Kce p_hat - A v) + L_p (p_m - p_hat)
        u = Kp k3 e + Ki I + Kd k3 (v_ref - v) + u_ff - k_pf (p_hat - F_ff / A) / (kq k1 k4)

    ``k_pf`` acts as added leakage (``zeta_h = (Kce / 2A) sqrt(beta m / V0)``, 0.27 nominal), on
    the deviation only, so it damps the hydraulic mode (42 Hz) without resisting the pressure the
    friction and load feed-forward build. At standstill it also softens the screw's position loop
    against the forces the feed-forward misses, by ``(Kce + k_pf) / Kce`` (3x at the default).

    **Changes from the paper's law and why** (measured on the tuning cells of
    :data:`SERVO_TUNING`: IQM of the scale-v1 score against pid+ff; 21 episodes):

    * *No backstepping on the measured pressure.* The transducer's 1e4 Pa noise is 50 N of force
      noise and arrives one period late; the paper's law on v1 scores -11.8 on ``standard`` and
      is unstable on the frictionless plant. The screw feedback already closes a mechanical
      position loop, so the friction estimate is a force feed-forward into it, as in pid+ff.
    * *Desired compensation*: the friction model, its observers and the regressor run on
      ``v_d``, never on the drive's velocity estimate (which lags at reversals and is noisy);
      ``v`` enters only ``e2`` (the adaptation and observer corrections) and the PID's D term.
      At standstill ``v_d = lam e`` makes the bristle observer an integrator of the error bounded
      by the breakaway force, which holds the step where pid+ff holds it with its static curve.
    * *The error part of v_d is saturated* (``v_e``): unsaturated, the step's 100 um error asks
      for 3-6 mm/s, and the compressibility term of the feed-forward then drives a limit cycle:
      7 of 21 tuning episodes (every step) hit the pressure limit. With lam 30 and no damping,
      v_e 5e-6 / 2e-5 / 1e-4 / 3e-4 m/s gave IQM -19.7 / -3.7 / +5.7 / +2.2; lam 60 gave +9.8.
    * *Adaptation gated by* ``|e| < e_gate``: a large error is the reference's transient, not a
      friction error (introduced with ``v_e``, not measured apart).
    * *Pressure observer damping* (``k_pf``): the ramp's 50 um/s creep excites the hydraulic mode
      in a limit cycle (velocity ripple 33 um/s for pid+ff and for this law without damping, also
      with exact sensing and no delay). Feedback of the high-passed observed pressure cut the
      ripple to 5.8 um/s but slowed the friction force at reversals (IQM +5.4, triangle -16.7);
      feedback of its deviation from the feed-forward pressure keeps the reversals (k_pf 1e-10:
      +13.5, 2e-10: +19.8). Correcting the observer with the transducer (``L_p`` = 20 1/s) made
      it worse (+1.9 against +5.4 with the high-passed variant).
    * *Compressibility lead* (``lead``): without it, +6.3 against +9.9 (k_pf 1e-10, lam 60).
    * Estimates start at the catalogue values (``init_scale`` 1), not 0.5x: a deployed
      controller starts from its best prior; ``init_scale=0.5`` reproduces the paper's premise.
    * No robust term (paper eq. 23): its nonlinear damping acts on ``e2``, i.e. on the velocity
      estimate's noise, and the servo's own feedback is PID-B's.

    Knowledge: the encoder, the drive's velocity estimate, the load cell, the reference and its
    derivatives, and the nominal hydraulic and friction parameters (never the drifted ones); the
    pressure transducer only if ``L_p > 0`` (not by default). On a catalogue without bristles
    (``sigma0 = 0``, the frictionless plant) the friction model reduces to ``s2h v_d``. Told the
    catalogue *with* friction on the frictionless plant (a mismatch), it does not terminate in
    the 21 tuning episodes (median IAE 8.2 / 7.7 / 8.2 um s): the projection's floor, 0.2 sigma0,
    leaves about 160 N of feed-forward against a friction that is not there.

    **Delay margin** (:data:`SERVO_DELAY_MARGIN`; ``docs/studies/adaptive_servo.py delay``: the
    21 tuning episodes with ``delay=`` 1-10 periods, the catalogue's being 1). Median IAE step /
    ramp / triangle [um s] and terminations:

    ============  ==========================  ==========================
    delay         nominal plant               frictionless plant
    ============  ==========================  ==========================
    1 (catalogue) 2.28 / 0.25 / 0.45, 0/21    2.69 / 0.10 / 0.38, 0/21
    2             2.59 / 0.26 / 0.46, 0/21    2.88 / 0.11 / 0.43, 0/21
    3             3.05 / 0.24 / 0.52, 0/21    3.08 / 0.12 / 0.52, 0/21
    4             2.92 / 0.26 / 0.56, 0/21    3.27 / 0.17 / 0.74, 0/21
    5             3.09 / 0.33 / 0.63, 0/21    3.48 / 0.21 / 1.27, 0/21
    6             3.24 / 0.48 / 0.65, 0/21    3.85 / 0.29 / 2.25, 0/21
    8             6.10 / 0.62 / 0.81, 0/21    187 / 0.91 / 2.36, 2/21
    10            6.68 / 0.74 / 0.96, 0/21    74 / 107 / 125, 13/21
    ============  ==========================  ==========================

    On the frictionless plant (told the frictionless catalogue, where the law reduces to PID-B,
    the reference, load and viscous feed-forward and the observer damping) it stays within 2x
    up to 4 periods (**3 extra**) and terminates first at 8; on the nominal plant within 2x up to
    6 periods (**5 extra**), with no termination up to 10. The paper's law with
    :data:`~dhc_bench.agents.adaptive.V1_GAINS` terminates in all 39 frictionless episodes at the
    catalogue's delay.

    **Measured on** ``standard`` (39 cells, the board's score against pid+ff, IQM [95 %]):
    +20.9 [+18.5, +22.9] overall; step -26.0 [-35.7, -16.6], ramp +9.4 [+6.8, +12.0], triangle
    +41.4 [+41.4, +44.1] (the paper's law: -11.8 [-13.4, -9.8]). Ablations: adaptation off +11.5
    [+8.2, +14.6] (step +7.3, ramp +25.5, triangle -8.7); friction compensation off -64.4
    [-68.2, -61.0]; estimates starting at 0.5x -27.4 [-32.8, -21.3], and fixed there -57.9
    [-62.0, -55.3]. On the frictionless plant (same cells, everything told the frictionless
    catalogue): no termination, +3.1 [+2.7, +3.4] against pid+ff on that plant; scored against
    pid+ff on the plant with friction, +30.7 [+29.0, +34.3] (pid+ff itself: +37.5), so friction
    costs this law 9.8 points, 15 % of its gap to the perfect tracker's 86.5 (pid+ff: 43 %).
    On ``heldout`` (33 cells of plant mismatch, told the nominal model): +14.2 [+10.9, +17.5];
    step -15.2, ramp +6.5, triangle +36.4; no termination (the paper's law: -8.7 [-10.0, -8.2]).

    **Cost**: one ``predict`` call on one observation, median 110 us (pid+ff 174 us, the paper's
    law 235 us in the same run; ``docs/studies/adaptive_servo.py timing``, one core of the shared
    2-core machine under a load of about 17), within the 1 ms control period.

    **Known limit: the step's hold.** In 6 of the 13 ``standard`` step cells (and 2 of the 7
    tuning ones) the piston overshoots the 100 um step by a few um and sticks 5-27 um off target:
    the saturated desired velocity caps the friction feed-forward at about
    ``s0h g(v_e) ~ Fs s0h/sigma0``, the drifted breakaway force is higher, and with
    ``|e| > e_gate`` the adaptation that would raise ``s0h`` is off (the load step at 0.5 s
    shakes it loose in some cells). A wider gate (``e_gate`` 2e-5 m) scored +21.5 on the tuning
    cells (step +23.4 against +3.5), measured after the tuning budget was spent and not adopted
    (:data:`SERVO_TUNING`). The benchmark's one tuning procedure, with ``e_gate`` in its space,
    chose 9.4 um together with the other gains (:data:`SERVO_TUNED`, ``tuned=True``, registered
    as ``adaptive:v1:tuned``): +35.3 [+33.9, +37.1] on ``standard`` (step +30.0, ramp +38.6,
    triangle +37.3) and +37.7 [+35.6, +40.6] on ``heldout``; the defaults stay as they are.

    **No delay** (``delay=0``, e.g. the exact-sensing diagnostic ``standard-exact``): the output
    acts during the period it is computed in, so the damping uses the observed pressure of now
    and the observer then advances under that whole output. (Advancing it under the output
    without the damping term, as before, fed the damping's own flow back into ``p_hat``: a drift
    of millimetres, -91.5 on ``standard-exact``; now +57.3 [+53.3, +61.1].) With a delay the law
    is unchanged.

    Parameters
    ----------
    env : gymnasium.Env or PlantModel
        The environment (through any wrappers) or its nominal model; the controller is told the
        nominal (catalogue) model only.
    gains : AdaptiveServoGains, optional
        Gains; default :data:`SERVO_GAINS`. Keyword overrides below take precedence.
    adapt : bool
        Adapt the estimates (``False``: fixed at ``init_scale x`` nominal, the ablation). Default True.
    friction : bool
        Friction feed-forward (``False``: no friction model at all, the ablation). Default True.
    load : bool
        Load-cell feed-forward. Default True.
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one (recorded in the card).
    tuned : bool
        Start from the tuned preset :data:`SERVO_TUNED` over :data:`SERVO_GAINS` instead of
        :data:`SERVO_GAINS` (``gains`` and keyword overrides still win). Default False.
    **overrides
        Any field of :class:`AdaptiveServoGains`.
    """

    def __init__(
        self,
        env: gym.Env | VectorEnv | PlantModel,
        gains: AdaptiveServoGains | None = None,
        adapt: bool = True,
        friction: bool = True,
        load: bool = True,
        model: PlantModel | None = None,
        tuned: bool = False,
        **overrides: Any,
    ) -> None:
        super().__init__(env, model)
        self.tuned = bool(tuned)
        if gains is None and self.tuned:
            gains = AdaptiveServoGains(**{**vars(SERVO_GAINS), **SERVO_TUNED})
        if gains is not None and not isinstance(gains, AdaptiveServoGains):
            raise TypeError(f"gains must be an AdaptiveServoGains or None, got {type(gains).__name__}")
        unknown = sorted(set(overrides) - set(AdaptiveServoGains.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown AdaptiveServoController gain(s) {unknown}; "
                f"allowed: {sorted(AdaptiveServoGains.__dataclass_fields__)}"
            )
        self.gains = AdaptiveServoGains(**{**vars(gains or SERVO_GAINS), **overrides})
        self.adapt, self.use_friction, self.use_load = bool(adapt), bool(friction), bool(load)
        f, c = self.model.friction, self.model.cylinder
        self.theta_nominal = (f.sigma2, f.sigma0, f.sigma1)
        lo, hi = self.gains.bounds
        self.theta_min = tuple(lo * t for t in self.theta_nominal)
        self.theta_max = tuple(hi * t for t in self.theta_nominal)
        #: Whether the catalogue has bristles (sigma0 > 0, Fs > 0): else only the viscous term.
        self.bristles = f.sigma0 > 0.0 and f.Fs > 0.0
        self._kqk = c.kq * c.k1 * c.k4
        self._G = c.Kce / (c.A * self._kqk)  # static hydraulic gain [u/N]
        self._Gd = (c.V0 / c.beta) / (c.A * self._kqk)  # compressibility gain [u s/N]
        self._kx = c.k2 / c.k4
        self._kv = c.A / self._kqk
        self._tp = self.gains.preview * self.model.dt
        self._delay = int(self.model.delay)
        preset = vars(AdaptiveServoGains(**{**vars(SERVO_GAINS), **SERVO_TUNED})) if self.tuned else vars(SERVO_GAINS)
        default = vars(self.gains) == preset and self.adapt and self.use_friction and self.use_load and model is None
        if default:
            self.name = "adaptive-servo(tuned)" if self.tuned else "adaptive-servo"
        else:
            self.name = "adaptive-servo(custom)"

    def _new_state(self) -> AdaptiveServoState:
        s = self.gains.init_scale
        th = self.theta_nominal
        return AdaptiveServoState(theta=(s * th[0], s * th[1], s * th[2]), u_past=[0.0] * self._delay)

    @property
    def estimates(self) -> dict[str, float]:
        """Current estimates of the most recent row: sigma0, sigma1, sigma2 [SI], z0, z1 [m], p_hat [Pa]."""
        st = self._states[-1] if self._states else self._new_state()
        th = st.theta
        return {"sigma0": th[1], "sigma1": th[2], "sigma2": th[0], "z0": st.z0, "z1": st.z1, "p_hat": st.p_hat}

    def _control(self, st: AdaptiveServoState, s: Signals) -> float:
        g, c, f = self.gains, self.model.cylinder, self.model.friction
        dt, k3 = self.model.dt, c.k3
        x_r = s.x_ref + self._tp * s.v_ref
        v_r = s.v_ref + self._tp * s.a_ref
        e = s.error
        # PID-B, integral frozen at standstill (pid+ff's remedy for integral hunting)
        if s.v_ref != 0.0:
            st.integral += k3 * e * dt
        u = g.Kp * k3 * e + g.Ki * st.integral + g.Kd * k3 * (s.v_ref - s.v)
        u += self._kx * x_r + self._kv * v_r
        force = c.m * s.a_ref + (s.F_L if self.use_load else 0.0)
        if self.use_friction:
            vd = v_r + g.v_e * math.tanh(g.lam * e / g.v_e)
            e2 = s.v - vd
            th2, th0, th1 = st.theta
            if self.bristles:
                gnum = f.Fc + (f.Fs - f.Fc) * math.exp(-((vd / f.vs) ** 2))
                a = abs(vd) * f.sigma0 / gnum
                phi0, phi1 = st.z0, vd - a * st.z1
                zdot0 = vd - a * st.z0 - g.k0 * e2
            else:
                a = phi0 = phi1 = zdot0 = 0.0
            f_hat = th2 * vd + th0 * phi0 + th1 * phi1
            st.f_hat = f_hat
            force += f_hat
            u += g.lead * self._Gd * th0 * zdot0
            if self.bristles:  # exact solution of dz/dt = b - a z over one period
                b0 = vd - g.k0 * e2
                b1 = vd + g.k1 * a * e2
                if a > 0.0:
                    ea = math.exp(-a * dt)
                    st.z0 = b0 / a + (st.z0 - b0 / a) * ea
                    st.z1 = b1 / a + (st.z1 - b1 / a) * ea
                else:
                    st.z0 += b0 * dt
                    st.z1 += b1 * dt
            if self.adapt and abs(e) < g.e_gate:
                lo, hi = self.theta_min, self.theta_max
                st.theta = (
                    min(hi[0], max(lo[0], th2 - g.gamma2 * vd * e2 * dt)),
                    min(hi[1], max(lo[1], th0 - g.gamma0 * phi0 * e2 * dt)),
                    min(hi[2], max(lo[2], th1 - g.gamma1 * phi1 * e2 * dt)),
                )
        u += self._G * force
        if g.k_pf > 0.0 and self._delay > 0:
            xv = c.k1 * (c.k4 * st.u_past[0] - c.k2 * s.x)
            dp = (c.beta / c.V0) * (c.kq * xv - c.Kce * st.p_hat - c.A * s.v) + g.L_p * (s.p - st.p_hat)
            st.p_hat += dt * dp  # the pressure one period ahead, under the output in flight
            dev = st.p_hat - force / c.A
            st.p_dc += dt * g.w_pf * (dev - st.p_dc)  # the slow part of the deviation (high-pass corner w_pf)
            u -= g.k_pf * (dev - st.p_dc) / self._kqk
        elif g.k_pf > 0.0:
            # no delay: this output acts during this period, at the pressure p_hat observed for now
            # (propagated last period); the observer then advances under the whole output, damping term
            # included (under the output without it, the observer would integrate the damping's own
            # flow, k_pf dev, into p_hat: a positive feedback that drifted it by millimetres)
            dev = st.p_hat - force / c.A
            st.p_dc += dt * g.w_pf * (dev - st.p_dc)
            u -= g.k_pf * (dev - st.p_dc) / self._kqk
            xv = c.k1 * (c.k4 * u - c.k2 * s.x)
            dp = (c.beta / c.V0) * (c.kq * xv - c.Kce * st.p_hat - c.A * s.v) + g.L_p * (s.p - st.p_hat)
            st.p_hat += dt * dp  # the pressure at the next period, under this output
        if self._delay > 0:
            st.u_past.pop(0)
            st.u_past.append(u)
        return u

    def describe(self) -> dict[str, Any]:
        """Name, what it observes and knows, gains and options, the tuning record and the delay margin."""
        observes = ["error", "x_ref", "v_ref", "a_ref", "x", "v", "F_L"] + (["p"] if self.gains.L_p > 0 else [])
        told = "nominal" if self.knowledge.startswith("nominal") else "designer-supplied"
        scale = f"{self.gains.init_scale:g}x"
        estimates = f"sigma0..2 start at {scale} and adapt" if self.adapt else f"sigma0..2 fixed at {scale}"
        margin = SERVO_DELAY_MARGIN
        if self.tuned:
            margin = SERVO_TUNED_DELAY_MARGIN
        knows = (
            f"{told} hydraulic and LuGre parameters ({estimates}); delay margin "
            f"{margin['nominal']['extra_periods']} extra periods, "
            f"{margin['frictionless']['extra_periods']} on the frictionless plant"
        )
        if self.tuned:
            knows += "; gains from the benchmark's tuning procedure (dhc_bench.eval.tuning.tune, budget 32)"
        card = {
            "name": self.name,
            "observes": observes,
            "knows": knows,
            "told": self.knowledge,
            "gains": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self.gains).items()},
            "adapt": self.adapt,
            "friction": self.use_friction,
            "load": self.use_load,
            "tuning": SERVO_TUNING,
            "delay_margin": margin,
            "step_time": "110 us median per predict call on one core (docs/studies/adaptive_servo.py timing)",
        }
        if self.tuned:
            card["tuning"] = {
                "record": SERVO_TUNED_RECORD,
                "procedure": "dhc_bench.eval.tuning.tune",
                "space": "adaptive:v1",
                "budget": 32,
                "seed": 0,
                "chosen": dict(SERVO_TUNED),
                "hand_tuning_of_the_defaults": SERVO_TUNING,
            }
        return card
