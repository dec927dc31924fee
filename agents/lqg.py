r"""Delay-aware LQG servo on the nominal linearized plant, with friction and load feed-forward.

:class:`LQGController` is the linear-quadratic-Gaussian design a control engineer derives from the
catalogue: a steady-state Kalman filter on the encoder (and the pressure transducer) over the
linearized valve/nut/cylinder loop, the actuation delay as extra states, an integrating force
disturbance that the filter estimates (it removes the static error, as an integrator does), the
nominal static (Stribeck) friction at the desired velocity and the measured load as force
feed-forward, and an LQR on the augmented state; for a short time after a reversal of the
reference velocity the compensation leaves the disturbance estimate out (the breakaway). The gains
come from ``python-control`` (``control.dlqr``, ``control.dlqe``) at construction; one step is a
few small matrix-vector products.

python-control is an optional dependency: ``pip install dhc-bench[control]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from .base import Controller, PlantModel, Signals

__all__ = [
    "LQG_TUNED",
    "LQG_TUNED_RECORD",
    "TUNING",
    "LQGController",
    "LQGDesign",
    "LQGState",
    "import_control",
    "linear_model",
]

#: Design units of the scaled model: position [m], velocity [m/s], pressure [Pa] per unit.
X_UNIT, V_UNIT, P_UNIT = 1e-6, 1e-3, 1e5

_EXTRA = "pip install dhc-bench[control]"

#: The tuning record of the defaults (``u_tol`` and ``disturbance_rate`` of :class:`LQGDesign`, and the
#: controller's ``lam`` and ``reversal_hold``); every other weight follows from the catalogue by the
#: stated rules.
TUNING: dict[str, Any] = {
    "cells": "DHC-Step-v1, DHC-Ramp-v1, DHC-Triangle-v1; drift none; reset seeds 200, 201, 202 (no suite "
    "uses them: suites reset with 0-9 and 100-104)",
    "criterion": "least IAE summed over the three tasks among the points without a limit cycle "
    "(max error after 0.2 s below 1 um on the step and the ramp); a coordinate-wise search on seed 200, "
    "then its two best points (lam 5 and 10 at u_tol 5e-8, disturbance_rate 1000) on the three seeds: "
    "mean summed IAE 3.142 (lam 5) and 3.124 um s (lam 10)",
    "grid": {
        "u_tol [u]": [5e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 3e-8, 2e-8, 1e-8],
        "lam [1/s]": [0, 3, 5, 10, 30],
        "disturbance_rate [N/sqrt(s)]": [20, 200, 1000, 2000],
        "reversal_hold [s]": [0, 0.01, 0.02, 0.03, 0.04, 0.06, 0.1],
    },
    "budget": "about 45 points of the grid (searched coordinate-wise, not as a full product), one "
    "episode per task each, plus the three-seed comparison of lam; then reversal_hold on the three "
    "seeds at the chosen rest, and the hold variants on four tracking episodes each: about 240 episodes",
    "chosen": {"u_tol": 5e-8, "lam": 10.0, "disturbance_rate": 1000.0, "reversal_hold": 0.06},
    "reversal_hold": "first measured as holding the estimate from before the reversal: best at 0.06 s on "
    "the triangle (1.90 -> 0.63 um s), but on DHC-Tracking-v1 (seeds 0-3, in no suite; IAE um s) "
    "13.18 / 3.24 / 12.29 / 7.91 against 7.95 / 1.93 / 6.46 / 6.00 without any hold (pid+ff 12.34 / "
    "8.85 / 9.94 / 12.09): at the faster reversals of that task the held residual has the wrong sign. "
    "Leaving the estimate out instead (f_c = 0 during the hold): triangle mean over seeds 200-202 "
    "0.994 / 0.931 / 0.699 and tracking summed over seeds 0-3 20.32 / 19.19 / 21.69 for 0.03 / 0.06 / "
    "0.1 s (no hold: 1.898 and 22.34). Chosen: 0.06 s, the least tracking IAE among the holds that "
    "improve the triangle",
    "measured_iae_um_s": {
        "LQG (defaults), seeds 200, 201, 202 (step / ramp / triangle)": [
            [1.004, 0.221, 0.978],
            [1.006, 0.219, 0.895],
            [0.999, 0.227, 0.919],
        ],
        "LQG holding the estimate for 0.06 s, seeds 200, 201, 202 (step / ramp / triangle)": [
            [1.004, 0.221, 0.623],
            [1.006, 0.219, 0.635],
            [0.999, 0.227, 0.645],
        ],
        "triangle, mean over the three seeds, by the time the estimate is held": {
            "0": 1.898,
            "0.01 (seeds 200, 201)": 0.927,
            "0.02": 0.801,
            "0.03": 0.764,
            "0.04": 0.684,
            "0.06": 0.634,
            "0.1": 0.977,
        },
        "LQG without a hold, seed 200 (step / ramp / triangle)": [1.004, 0.221, 1.952],
        "LQG without the hold, seeds 201 and 202": [[1.006, 0.219, 1.796], [0.999, 0.227, 1.947]],
        "LQG with lam 5 without the hold, seeds 200, 201, 202": [
            [1.111, 0.218, 1.740],
            [1.111, 0.216, 1.912],
            [1.139, 0.222, 1.757],
        ],
        "pid+ff, seed 200": [1.374, 0.202, 0.397],
    },
}


#: The tuned preset (``LQGController(env, tuned=True)``, registered as ``lqg:tuned``): the configuration
#: chosen by the benchmark's one tuning procedure (:func:`dhc_bench.eval.tuning.tune`, space ``lqg``
#: of :data:`dhc_bench.eval.tuning.SPACES`, budget 32, seed 0, on the 27 tuning cells no suite uses);
#: ``u_tol``, ``force_noise`` and ``disturbance_rate`` are :class:`LQGDesign` fields, ``lam``,
#: ``v_band`` and ``reversal_hold`` the controller's. Its record is :data:`LQG_TUNED_RECORD`.
LQG_TUNED: dict[str, float] = {
    "u_tol": 2.184654882665762e-08,
    "force_noise": 44.20428879630305,
    "disturbance_rate": 1557.4707096099721,
    "lam": 8.34758778236386,
    "v_band": 1.353838295762147e-05,
    "reversal_hold": 0.05023874081957116,
}
#: The tuning record of :data:`LQG_TUNED` (repository path, from the repository root).
LQG_TUNED_RECORD: str = "agents/tuned/lqg.json"
#: The fields of :data:`LQG_TUNED` that are the controller's own arguments (the rest are the design's).
_OWN_ARGS: tuple[str, ...] = ("lam", "v_band", "reversal_hold")


def import_control() -> Any:
    """Import python-control, or raise an ImportError that names the optional extra.

    Returns
    -------
    module
        The ``control`` package.

    Raises
    ------
    ImportError
        When python-control is not installed.
    """
    try:
        import control
    except ImportError as exc:  # the optional extra is missing
        raise ImportError(f"LQGController needs python-control (the 'control' extra): {_EXTRA}") from exc
    return control


@dataclass(frozen=True)
class LQGDesign:
    """Design parameters of :class:`LQGController` (Bryson's rule and the noise model).

    Parameters
    ----------
    x_tol : float
        Acceptable position error of Bryson's rule, ``Q_x = 1 / x_tol^2`` [m]. Default 1e-6 (ten
        encoder counts, the error scale of the tasks: pid+ff's reversal peak is 0.75 um).
    v_tol : float
        Acceptable velocity error, ``Q_v = 1 / v_tol^2`` [m/s]; ``inf`` for no weight. Default
        1e-3 (twenty times the creep speed of the tasks; it damps the hydraulic mode).
    u_tol : float
        Acceptable deviation of the controller output from its feed-forward, ``R = 1 / u_tol^2``
        [u]. Default 5e-8 (1e-3 of the action scale; the one weight chosen on tuning cells, see
        :data:`TUNING`).
    force_noise : float
        Standard deviation of the unmodelled force acting on the piston, per control period, of
        the filter's process model [N]. Default 50 (the load step of the step task, 100 N, is
        then tracked within a few periods).
    disturbance_rate : float
        Standard deviation of the change per second of the integrating force disturbance (a
        random walk: ``sigma = disturbance_rate sqrt(dt)`` per period) [N/sqrt(s)]. Default 1000
        (chosen on tuning cells, :data:`TUNING`).
    min_x_noise : float
        Floor of the encoder's noise standard deviation used by the filter, so that ideal
        sensing still gives a well-posed filter [m]. Default 1e-9.
    min_p_noise : float
        Floor of the pressure reading's noise standard deviation [Pa]. Default 10.
    """

    x_tol: float = 1e-6
    v_tol: float = 1e-3
    u_tol: float = 5e-8
    force_noise: float = 50.0
    disturbance_rate: float = 1000.0
    min_x_noise: float = 1e-9
    min_p_noise: float = 10.0

    def __post_init__(self) -> None:
        for name in ("x_tol", "u_tol", "min_x_noise", "min_p_noise"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"LQGDesign.{name} must be a finite number > 0, got {v!r}")
        if not (isinstance(self.v_tol, (int, float)) and self.v_tol > 0):
            raise ValueError(f"LQGDesign.v_tol must be a number > 0 (inf: no weight), got {self.v_tol!r}")
        for name in ("force_noise", "disturbance_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"LQGDesign.{name} must be a finite number >= 0, got {v!r}")


@dataclass
class LQGState:
    """Internal state of one loop.

    Parameters
    ----------
    z : numpy.ndarray
        Prior (predicted) estimate of the filter state ``(x, v, p[, f])`` in design units.
    buf : numpy.ndarray
        Actions in flight ``(a_{k-d}, ..., a_{k-1})`` [-] (empty without delay).
    ff : numpy.ndarray
        Feed-forward actions ``a*`` computed with those actions, same order [-].
    sign : int
        Last nonzero sign of the reference velocity (0 before the first).
    hold : int
        Steps of the reversal hold still to run.
    """

    z: np.ndarray
    buf: np.ndarray
    ff: np.ndarray
    sign: int = 0
    hold: int = 0


def linear_model(model: PlantModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous linearized plant in design units: ``ds/dt = A s + B a + E f``.

    Parameters
    ----------
    model : PlantModel
        The nominal model.

    Returns
    -------
    A, B, E : numpy.ndarray
        ``(3, 3)``, ``(3, 1)`` and ``(3, 1)``: state ``s = (x / X_UNIT, v / V_UNIT, p / P_UNIT)``,
        action ``a = u / action_scale``, force ``f = F / (A P_UNIT)`` (load plus friction
        beyond viscous, opposing the motion).
    """
    c, fr = model.cylinder, model.friction
    kb = c.beta / c.V0
    U, fu = model.action_scale, c.A * P_UNIT
    A = np.array(
        [
            [0.0, V_UNIT / X_UNIT, 0.0],
            [0.0, -fr.sigma2 / c.m, c.A * P_UNIT / (c.m * V_UNIT)],
            [-kb * c.kq * c.k1 * c.k2 * X_UNIT / P_UNIT, -kb * c.A * V_UNIT / P_UNIT, -kb * c.Kce],
        ]
    )
    B = np.array([[0.0], [0.0], [kb * c.kq * c.k1 * c.k4 * U / P_UNIT]])
    E = np.array([[0.0], [-fu / (c.m * V_UNIT)], [0.0]])
    return A, B, E


class LQGController(Controller):
    r"""Delay-aware LQG position servo with an integrating force disturbance and friction feed-forward.

    Notes
    -----
    **Plant model** (DESIGN §1, paper eqs. 1 and 3-5, linearized; the nominal model only). With
    the screw feedback ``x_v = k1 (k4 u - k2 x)``, the linearized valve ``q = kq x_v - kc p``,
    continuity and the force balance, in design units (``X = 1e-6`` m, ``V = 1e-3`` m/s,
    ``P = 1e5`` Pa, action ``a = u / U``, ``U`` the action scale, force ``f = F / (A P)``)::

        dx/dt = v
        m dv/dt = A p - sigma2 v - F                 F = F_L + (friction beyond viscous)
        dp/dt = (beta/V0) (kq k1 k4 U a - kq k1 k2 x - Kce p - A v)

    discretized with a zero-order hold over the control period ``dt`` (``control.c2d``):
    ``s_{k+1} = Phi s_k + Gam a_(applied, k) + Gam_f f_k``.

    **Delay** (Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed., ch. 2, sampling a
    system with a time delay): with ``d`` periods of actuation delay the action given at step ``k``
    acts during period ``k + d``; the actions in flight ``b_k = (a_{k-d}, ..., a_{k-1})`` join the
    state, ``s_{k+1} = Phi s_k + Gam b_k[0]``, ``b_{k+1} = (b_k[1:], a_k)``, so that ``xi =
    (s, b)`` of dimension ``3 + d`` obeys ``xi_{k+1} = Phi_a xi_k + Gam_a a_k``.

    **LQR** (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., ch. 9;
    weights by Bryson's rule, Bryson & Ho, *Applied Optimal Control*, 1975: each weight is one over
    the square of the largest acceptable value of its variable): ``K = dlqr(Phi_a, Gam_a, Q, R)``
    minimizes ``sum xi~' Q xi~ + R a~^2`` over the deviations ``xi~`` from the reference state and
    ``a~`` from the feed-forward action, in design units::

        Q = diag((X/x_tol)^2, (V/v_tol)^2, 0, 0, ...)     (pressure and actions in flight free)
        R = (U/u_tol)^2

    With the defaults (``x_tol`` 1 um, ``v_tol`` 1 mm/s, ``u_tol`` 1e-3 of the action scale) the
    regulator's poles on the v1 catalogue are -168 and -86 +- 286j rad/s (the nominal loop alone:
    -75 and -34 +- 253j), and a deadbeat one (z = 0) for the action in flight. Only ``u_tol``, the
    filter's ``disturbance_rate`` and ``lam`` were chosen on tuning cells (:data:`TUNING`).

    **Kalman filter** (ibid. ch. 8 and 9: the *current estimator* with the steady-state Kalman
    gain; ``control.dlqe``). Estimator state
    ``z = (x, v, p, f)`` with the integrating disturbance ``f_{k+1} = f_k + w_f`` (it removes the
    static error); process noise ``w = (w_F, w_f)`` entering as force (``Gam_f``) and as the
    disturbance's random walk, ``QN = diag(force_noise^2, disturbance_rate^2 dt)`` (scaled);
    measurements ``y = (x_m, p_m)`` (``x_m`` only with ``use_pressure=False``), ``RN`` from the
    catalogue's data sheet: ``sigma_x^2 + q_x^2/12`` and ``sigma_p^2 + q_p^2/12`` (noise and
    quantization; floored by ``min_x_noise``, ``min_p_noise``). ``dlqe`` gives the prior
    covariance ``P`` and the current-estimator gain is ``M = P C' (C P C' + RN)^-1``.

    **One step** ``k`` (``z-`` the prediction from step ``k-1``)::

        z+   = z- + M (y_k - C z-)                                    measurement update
        v_d  = v_ref + lam (x_ref - x+)                               desired velocity
        F_ff = F_Lm + (Fc + (Fs - Fc) exp(-(v_d/vs)^2)) tanh(v_d / v_b)   load + Stribeck feed-forward
        F_c  = F_ff + A P f_c                                         force to hold
        tau  = (d + 1/2) dt                                           middle of the period a_k acts in
        x*   = x_ref + v_ref tau + a_ref tau^2/2,  v* = v_ref + a_ref tau
        p*   = (m a_ref + sigma2 v* + F_c) / A
        a*   = (kq k1 k2 x* + Kce p* + A v*) / (kq k1 k4 U)           steady flow of the nominal loop
        p0   = (m a_ref + sigma2 v_ref + F_c) / A                     reference pressure now
        a_k  = clip(a* - K [x+ - x_ref, v+ - v_ref, p+ - p0, b_k - b*_k], -1, 1)
        z-   = Phi_e z+ + Gam_e b_k[0] + Gam_fe F_ff / (A P)          time update (b_k[0] = a_k if d = 0)

    where ``b*_k`` are the feed-forward actions ``a*`` stored with the actions in flight. Without
    the disturbance state (``disturbance=False``) ``f`` is dropped and the static error remains.

    **Reversal hold.** ``f_c = f+``, except for ``reversal_hold`` seconds (``N_h = round(
    reversal_hold / dt)`` steps) from a step at which the sign of ``v_ref`` turns to the opposite
    of its last nonzero sign: there ``f_c = 0``, the compensation is the nominal feed-forward alone
    (the filter itself runs on). The reason: at a reversal the piston sticks while the
    feed-forward flips by about ``2 Fs``; the filter reads the unmoved piston as a disturbance and
    within a few milliseconds cancels the feed-forward, so the pressure does not swing and the
    piston stays stuck until the position error has grown. Leaving the estimate out through the
    breakaway keeps the feed-forward; and the estimate from before the reversal, a residual of the
    friction in the old direction, no longer applies (holding it instead was measured worse on
    the tracking task, :data:`TUNING`). A start from rest (sign from 0) is no reversal.

    With the defaults the filter's poles on the v1 catalogue are -140 (the disturbance), -605 and
    -850 +- 1053j rad/s.

    Knowledge: the nominal hydraulic and friction parameters, the catalogue's sensing and delay;
    it observes the measured position, pressure and load and the reference (not the drive's
    velocity estimate: the filter estimates the velocity from the encoder itself).

    Measured with the defaults (``examples/lqg_measure.py``; scale v1, IQM [95 % interval]):
    ``standard`` 19.9 [16.5, 23.9] (step 6.7, ramp 33.4, triangle 5.4), ``heldout`` 14.3 [12.3,
    17.3]; pid+ff is 0 and the adaptive law -11.8 on ``standard``. Without the reversal hold
    (``reversal_hold=0``): ``standard`` 15.9 [12.3, 18.8] (triangle -10.6), ``heldout`` 4.3 [2.4,
    7.9]. The action never saturates (0 of 78 000 steps on ``standard``, 0 of 66 000 on
    ``heldout``), so the bound ``|a| <= 1`` that a constrained MPC would add is not active. Delay
    margin (IAE step / ramp / triangle, um s, with extra periods of delay beyond the catalogue's
    one): nominal plant 1.00 / 0.22 / 0.79, +1 1.21 / 0.80 / 1.06, +2 2.31 / 0.91 / 0.96, +3 the
    step hunts (43), +4 it terminates; frictionless plant (told the frictionless catalogue) 1.02 /
    0.04 / 0.08, +1 1.24 / 0.05 / 0.10, +2 2.24 / 0.09 / 0.13, +3 the step terminates: a margin
    of two extra periods on both. What limits it is the velocity reversal and the breakaway: the
    piston sticks while the feed-forward flips sign (triangle reversal peak error, median over the
    ``standard`` cells, 2.13 um; pid+ff 3.19, the adaptive law 1.09), and the step's limit cycle
    and load recovery, where pid+ff is already within a few encoder counts (p-p before the load
    step 0.21 um against 0.14).

    Measured on the tuning cells and left out, each worse: the Stribeck feed-forward at
    ``lam = 30`` (pid+ff's; a +-10 um limit cycle through the regulator's pressure feedback), the
    friction model of the filter driven by its own velocity estimate (3 to 90 um s), a
    pressure-rate feed-forward ``(V0/beta) dp*/dt`` (step 8.5 um s), a high-pass of the friction
    feed-forward beside a filter that estimates all the friction (triangle 1.5 to 15 um s),
    freezing the filter's own disturbance update for 10-30 ms after a reversal (triangle 1.0 um s
    on one seed, excursions of 12 to 50 um on the others), and holding the compensation's
    estimate from before a reversal (best on the triangle, worse on the tracking task,
    :data:`TUNING`).

    Parameters
    ----------
    env : gymnasium.Env or PlantModel
        The environment (through any wrappers) or a model; the controller is told its nominal
        model (:func:`~dhc_bench.agents.base.plant_model`).
    design : LQGDesign, optional
        Weights and noise model; default :class:`LQGDesign`'s. Keyword overrides below win.
    friction : bool
        Nominal Stribeck friction feed-forward at the desired velocity. Default True.
    load : bool
        Measured-load feed-forward. Default True.
    disturbance : bool
        Integrating force disturbance estimated by the filter. Default True.
    use_pressure : bool
        Feed the pressure reading to the filter. Default True.
    lam : float
        Error gain of the desired velocity ``v_d`` [1/s]; default 10 (chosen on tuning cells,
        :data:`TUNING`; pid+ff's 30 makes a limit cycle here).
    v_band : float
        Smoothing band of the friction sign ``tanh(v_d / v_band)`` [m/s]; default 2e-5 (as pid+ff).
    delay : int, optional
        Actuation delay the design assumes [control periods]; default the model's.
    reversal_hold : float
        Time for which the compensation leaves out the disturbance estimate after a reversal of
        the reference velocity [s]; 0 turns it off. Default 0.06 (chosen on tuning cells,
        :data:`TUNING`).
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one (recorded in the card).
    tuned : bool
        Take the defaults of ``lam``, ``v_band``, ``reversal_hold`` and of the design's ``u_tol``,
        ``force_noise``, ``disturbance_rate`` from the tuned preset :data:`LQG_TUNED` (arguments,
        ``design`` and overrides given explicitly still win). Default False.
    **overrides
        Any field of :class:`LQGDesign`.

    References
    ----------
    G. F. Franklin, J. D. Powell, M. L. Workman, *Digital Control of Dynamic Systems*, 3rd ed.,
    Addison-Wesley, 1998, ch. 8 and 9. K. J. Åström, B. Wittenmark, *Computer-Controlled Systems:
    Theory and Design*, 3rd ed., Prentice Hall, 1997, ch. 2 and 11. A. E. Bryson, Y.-C. Ho,
    *Applied Optimal Control*, Hemisphere, 1975.
    """

    name = "LQG"

    def __init__(
        self,
        env: gym.Env | PlantModel,
        design: LQGDesign | None = None,
        friction: bool = True,
        load: bool = True,
        disturbance: bool = True,
        use_pressure: bool = True,
        lam: float | None = None,
        v_band: float | None = None,
        delay: int | None = None,
        reversal_hold: float | None = None,
        model: PlantModel | None = None,
        tuned: bool = False,
        **overrides: float,
    ) -> None:
        control = import_control()
        super().__init__(env, model)
        self.tuned = bool(tuned)
        preset: dict[str, float] = dict(LQG_TUNED) if self.tuned else {}
        lam = preset.get("lam", 10.0) if lam is None else lam
        v_band = preset.get("v_band", 2e-5) if v_band is None else v_band
        reversal_hold = preset.get("reversal_hold", 0.06) if reversal_hold is None else reversal_hold
        if design is None and self.tuned:
            design = LQGDesign(**{k: v for k, v in preset.items() if k not in _OWN_ARGS})
        base = design or LQGDesign()
        unknown = sorted(set(overrides) - set(LQGDesign.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown LQGController design field(s) {unknown}; allowed: {sorted(LQGDesign.__dataclass_fields__)}"
            )
        self.design = LQGDesign(**{**vars(base), **overrides})
        if not (math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam must be finite and >= 0 [1/s], got {lam!r}")
        if not (math.isfinite(v_band) and v_band > 0):
            raise ValueError(f"v_band must be finite and > 0 [m/s], got {v_band!r}")
        d = self.model.delay if delay is None else delay
        if not (isinstance(d, (int, np.integer)) and not isinstance(d, bool) and 0 <= d <= 50):
            raise ValueError(f"delay must be an integer in [0, 50] control periods, got {d!r}")
        self.delay = int(d)
        self.use_friction, self.use_load = bool(friction), bool(load)
        self.use_disturbance, self.use_pressure = bool(disturbance), bool(use_pressure)
        self.lam, self.v_band = float(lam), float(v_band)
        if not (math.isfinite(reversal_hold) and reversal_hold >= 0):
            raise ValueError(f"reversal_hold must be finite and >= 0 [s], got {reversal_hold!r}")
        self.reversal_hold = float(reversal_hold)
        self._n_hold = round(self.reversal_hold / self.model.dt)
        self._design(control)
        self.name = "LQG(tuned)" if self.tuned else "LQG"

    # ----- design (construction only) ------------------------------------------------------------
    def _design(self, control: Any) -> None:
        m, c, fr, des = self.model, self.model.cylinder, self.model.friction, self.design
        dt, d, U = m.dt, self.delay, m.action_scale
        Ac, Bc, Ec = linear_model(m)
        sysd = control.c2d(control.ss(Ac, np.hstack([Bc, Ec]), np.eye(3), np.zeros((3, 2))), dt, method="zoh")
        Phi, G2 = np.asarray(sysd.A), np.asarray(sysd.B)
        Gam, Gam_f = G2[:, :1], G2[:, 1:]
        self.Phi, self.Gam, self.Gam_f = Phi, Gam, Gam_f
        # LQR on xi = (s, a_{k-d}, ..., a_{k-1})
        n = 3 + d
        Pa = np.zeros((n, n))
        Ga = np.zeros((n, 1))
        Pa[:3, :3] = Phi
        if d == 0:
            Ga[:3] = Gam
        else:
            Pa[:3, 3:4] = Gam
            for i in range(d - 1):
                Pa[3 + i, 4 + i] = 1.0
            Ga[n - 1, 0] = 1.0
        Q = np.zeros((n, n))
        Q[0, 0] = (X_UNIT / des.x_tol) ** 2
        Q[1, 1] = 0.0 if math.isinf(des.v_tol) else (V_UNIT / des.v_tol) ** 2
        R = np.array([[(U / des.u_tol) ** 2]])
        K, _, cl = control.dlqr(Pa, Ga, Q, R)
        self.K = np.asarray(K, dtype=float).reshape(-1)
        self.closed_loop_poles = np.asarray(cl)
        self.Phi_a, self.Gam_a, self.Q, self.R = Pa, Ga, Q, R
        # Kalman filter on z = (x, v, p[, f])
        ne = 4 if self.use_disturbance else 3
        Pe = np.zeros((ne, ne))
        Pe[:3, :3] = Phi
        Ge = np.zeros((ne, 1))
        Ge[:3] = Gam
        Gf = np.zeros((ne, 1))
        Gf[:3] = Gam_f
        fu = c.A * P_UNIT
        if self.use_disturbance:
            Pe[:3, 3:4] = Gam_f
            Pe[3, 3] = 1.0
            Gw = np.zeros((ne, 2))
            Gw[:3, 0:1] = Gam_f
            Gw[3, 1] = 1.0
            QN = np.diag([(des.force_noise / fu) ** 2, (des.disturbance_rate * math.sqrt(dt) / fu) ** 2])
        else:
            Gw = Gf.copy()
            QN = np.array([[(des.force_noise / fu) ** 2]])
        s = m.sensing
        rx = max(s.x_noise**2 + s.x_resolution**2 / 12.0, des.min_x_noise**2) / X_UNIT**2
        rp = max(s.p_noise**2 + s.p_resolution**2 / 12.0, des.min_p_noise**2) / P_UNIT**2
        if self.use_pressure:
            C = np.zeros((2, ne))
            C[0, 0] = C[1, 2] = 1.0
            RN = np.diag([rx, rp])
        else:
            C = np.zeros((1, ne))
            C[0, 0] = 1.0
            RN = np.array([[rx]])
        _, P, est = control.dlqe(Pe, Gw, C, QN, RN)
        P = np.asarray(P)
        self.M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
        self.Phi_e, self.Gam_e, self.Gam_fe, self.C = Pe, Ge, Gf, C
        self.estimator_poles = np.asarray(est)
        self.QN, self.RN = QN, RN
        # feed-forward constants
        self._fu = fu
        self._den = c.kq * c.k1 * c.k4 * U
        self._kx, self._kce, self._A, self._m, self._s2 = c.kq * c.k1 * c.k2, c.Kce, c.A, c.m, fr.sigma2
        self._tau = (d + 0.5) * dt

    # ----- one step ------------------------------------------------------------------------------
    def _new_state(self) -> LQGState:
        ne = 4 if self.use_disturbance else 3
        return LQGState(np.zeros(ne), np.zeros(self.delay), np.zeros(self.delay))

    def static_friction(self, v_d: float) -> float:
        """Nominal Stribeck friction force beyond viscous at the desired velocity ``v_d`` [N].

        Parameters
        ----------
        v_d : float
            Desired velocity [m/s].

        Returns
        -------
        float
            ``(Fc + (Fs - Fc) exp(-(v_d/vs)^2)) tanh(v_d / v_band)`` [N].
        """
        f = self.model.friction
        return (f.Fc + (f.Fs - f.Fc) * math.exp(-((v_d / f.vs) ** 2))) * math.tanh(v_d / self.v_band)

    def _control(self, st: LQGState, s: Signals) -> float:
        z = st.z
        if self.use_pressure:
            r = np.array([s.x / X_UNIT - z[0], s.p / P_UNIT - z[2]])
        else:
            r = np.array([s.x / X_UNIT - z[0]])
        z = z + self.M @ r
        x_hat = z[0] * X_UNIT
        f_ff = s.F_L if self.use_load else 0.0
        if self.use_friction:
            f_ff += self.static_friction(s.v_ref + self.lam * (s.x_ref - x_hat))
        d_hat = z[3] * self._fu if self.use_disturbance else 0.0
        if self._n_hold:
            sgn = (s.v_ref > 0.0) - (s.v_ref < 0.0)
            if sgn != 0 and sgn != st.sign:
                if st.sign != 0:
                    st.hold = self._n_hold
                st.sign = sgn
            if st.hold > 0:  # the residual of the friction before the reversal no longer applies
                d_hat = 0.0
                st.hold -= 1
        f_c = f_ff + d_hat
        tau = self._tau
        x_s = s.x_ref + tau * (s.v_ref + 0.5 * tau * s.a_ref)
        v_s = s.v_ref + tau * s.a_ref
        p_s = (self._m * s.a_ref + self._s2 * v_s + f_c) / self._A
        a_ff = (self._kx * x_s + self._kce * p_s + self._A * v_s) / self._den
        p0 = (self._m * s.a_ref + self._s2 * s.v_ref + f_c) / self._A
        K = self.K
        fb = K[0] * (z[0] - s.x_ref / X_UNIT) + K[1] * (z[1] - s.v_ref / V_UNIT) + K[2] * (z[2] - p0 / P_UNIT)
        if self.delay:
            fb += float(K[3:] @ (st.buf - st.ff))
        a = a_ff - fb
        if a > 1.0 or a < -1.0:
            self.saturated_steps += 1
            a = 1.0 if a > 1.0 else -1.0
        applied = st.buf[0] if self.delay else a
        st.z = self.Phi_e @ z + self.Gam_e[:, 0] * applied + self.Gam_fe[:, 0] * (f_ff / self._fu)
        if self.delay:
            st.buf[:-1] = st.buf[1:]
            st.buf[-1] = a
            st.ff[:-1] = st.ff[1:]
            st.ff[-1] = a_ff
        return a * self.model.action_scale

    def describe(self) -> dict[str, Any]:
        """Gains, weights and knowledge, for results and the leaderboard."""
        return {
            "name": self.name,
            "gains": {
                "K": self.K.tolist(),
                "M": self.M.tolist(),
                "lam": self.lam,
                "v_band": self.v_band,
                "reversal_hold": self.reversal_hold,
                "design": vars(self.design),
                "delay": self.delay,
                "units": {"x": X_UNIT, "v": V_UNIT, "p": P_UNIT, "a": self.model.action_scale},
            },
            "weights": {
                "Q_diag": np.diag(self.Q).tolist(),
                "R": float(self.R[0, 0]),
                "QN_diag": np.diag(self.QN).tolist(),
                "RN_diag": np.diag(self.RN).tolist(),
            },
            "friction": self.use_friction,
            "load": self.use_load,
            "disturbance": self.use_disturbance,
            "use_pressure": self.use_pressure,
            "observes": ["x_ref", "v_ref", "a_ref", "x", *(["p"] if self.use_pressure else []), "F_L"],
            "knows": (
                f"{'nominal' if self.knowledge.startswith('nominal') else 'designer-supplied'} hydraulic model "
                f"(linearized, {self.delay} period(s) of delay), sensor noise levels and static friction (Stribeck); "
                "a force disturbance estimated online"
                + ("; weights and gains from the benchmark's tuning procedure (budget 32)" if self.tuned else "")
            ),
            "told": self.knowledge,
            **(
                {
                    "tuning": {
                        "record": LQG_TUNED_RECORD,
                        "procedure": "dhc_bench.eval.tuning.tune",
                        "space": "lqg",
                        "budget": 32,
                        "seed": 0,
                        "chosen": dict(LQG_TUNED),
                    }
                }
                if self.tuned
                else {}
            ),
        }
