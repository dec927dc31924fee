r"""Adaptive robust control (ARC) of the valve-controlled cylinder, after Yao et al.

:class:`ARCController` follows B. Yao's adaptive robust control framework as applied to
valve-controlled hydraulic cylinders by Yao, Bu, Reedy and Chiu (IEEE/ASME Trans. Mechatronics
5(1), 2000): a parameter adaptation with discontinuous projection onto stated bounds, and a control
law made of a model-compensation term, a linear stabilizing feedback and a smooth nonlinear robust
feedback, designed by backstepping. The friction is compensated by the nominal continuous static
(tanh-smoothed Stribeck) model evaluated at the *desired* velocity, as in Yao's desired
compensation ARC, with its level adapted online. The class docstring gives the equations; this page
records how the design meets the v1 sensors and how its gains were chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from .base import Controller, PlantModel, Signals

__all__ = [
    "ARC_GAINS",
    "ARC_TUNED",
    "ARC_TUNED_RECORD",
    "ARCController",
    "ARCGains",
    "ARCState",
    "project",
    "tuned_gains",
]


@dataclass(frozen=True)
class ARCGains:
    """Gains and bounds of :class:`ARCController`.

    Parameters
    ----------
    k : float
        Position-error gain of the desired velocity ``alpha = v_ref - k e1`` [1/s]. Default 80.
    ks : float
        Linear stabilizing feedback on ``z2 = v - alpha`` [N s/m]. Default 0 (see :data:`ARC_GAINS`:
        the linear feedback is the position gain ``k`` of step 1 and the slope ``h^2 / eps`` of
        the robust term).
    eps : float
        Robustness tolerance ``eps`` of the smooth robust feedback [W]: the guaranteed bound on
        ``z2 (u_s - theta_t . phi + Delta)`` is ``0.2785 eps``. Larger is softer. Default 300.
    delta : float
        Bound on the force not covered by the parametric model (unmodelled friction dynamics,
        load-cell offset, hydraulic mismatch) [N]. Default 100.
    v_band : float
        Smoothing band of the friction sign, ``tanh(alpha / v_band)`` [m/s]. Default 2e-5.
    gamma : tuple of float
        Diagonal of the adaptation rate matrix Gamma for ``(theta_c, theta_v, theta_d)``:
        [1/(N m/s s)], [N s/m per (N m^2/s^2) s], [N per (N m/s) s]. Default (10, 0, 3e6).
    scale_bounds : tuple of float
        Projection range of the friction-level scale ``theta_c`` [-] (multiple of the nominal
        static curve). Default (0, 2).
    viscous_bounds : tuple of float
        Projection range of the viscous coefficient ``theta_v``, as multiples of the nominal
        sigma2 [-]. Default (0, 3).
    offset_bounds : tuple of float
        Projection range of the lumped force offset ``theta_d`` [N]. Default (-300, 300).
    tau_f : float
        Time constant of the filtered derivative of the desired force used by the compressibility
        feed-forward [s]; 0 (default) turns that feed-forward off.
    lambda_p : float
        Pressure-error gain of the full backstepping step [1/s]; used only with
        ``pressure_step=True``. Default 100.
    k_f : float
        Position-error gain of the friction model's desired velocity ``alpha_f = v_ref - k_f e1``
        [1/s] (pid+ff's ``lam``). Default 50.
    v_adapt : float
        The estimates adapt while ``|v_ref| > v_adapt`` [m/s] (frozen at standstill, where the
        regressor carries no excitation and stiction makes the friction force indeterminate).
        Default 0.
    """

    k: float = 80.0
    ks: float = 0.0
    eps: float = 300.0
    delta: float = 100.0
    v_band: float = 2e-5
    gamma: tuple[float, float, float] = (10.0, 0.0, 3e6)
    scale_bounds: tuple[float, float] = (0.0, 2.0)
    viscous_bounds: tuple[float, float] = (0.0, 3.0)
    offset_bounds: tuple[float, float] = (-300.0, 300.0)
    tau_f: float = 0.0
    lambda_p: float = 100.0
    v_adapt: float = 0.0
    k_f: float = 50.0

    def __post_init__(self) -> None:
        for name in ("k", "ks", "eps", "delta", "v_band", "tau_f", "lambda_p", "v_adapt", "k_f"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= 0):
                raise ValueError(f"ARCGains.{name} must be a finite number >= 0, got {val!r}")
        for name in ("eps", "v_band"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ARCGains.{name} must be > 0, got {getattr(self, name)!r}")
        if len(self.gamma) != 3 or not all(math.isfinite(g) and g >= 0 for g in self.gamma):
            raise ValueError(f"ARCGains.gamma must be three finite numbers >= 0, got {self.gamma!r}")
        for name in ("scale_bounds", "viscous_bounds", "offset_bounds"):
            b = getattr(self, name)
            if len(b) != 2 or not (math.isfinite(b[0]) and math.isfinite(b[1]) and b[0] <= b[1]):
                raise ValueError(f"ARCGains.{name} must be (low, high) with finite low <= high, got {b!r}")
        if self.scale_bounds[0] < 0 or self.viscous_bounds[0] < 0:
            raise ValueError("ARCGains.scale_bounds and viscous_bounds must be >= 0 (friction is dissipative)")


#: The default gains, chosen on the v1 catalogue by a stated rule on tuning cells that no suite uses.
#:
#: * **Tuning cells**: the three v1 tasks x (``none`` seed 200, ``warmup`` seed 201, ``random``
#:   seeds 202 and 203): 12 episodes a set; the suites use seeds 0-9 (``standard``, ``paper``),
#:   0-4 (``heldout``), 100-104 (``validation``) and seed 0 for their deterministic scenarios.
#:   Each candidate ran two sets: the catalogue plant, and the same cells with one extra period
#:   of delay (``delay=2``). Scores as the board computes them (``score_results`` against pid+ff
#:   on the same cells), IQM over cells and costs.
#: * **Rule**: among the candidates with no terminated episode in either set, the largest
#:   nominal score.
#: * **Budget**: 21 candidates, 42 sets (504 episodes): three stages and the two variants left out.
#:
#:   1. Four structural probes (``k = k_f = 100``, robust term off): ``ks = 2e4`` neutral (-0.5
#:      against -0.6), ``k = 150`` loses the step (3 terminated), ``gamma_c = 50`` -2.3.
#:   2. A grid of 12: ``k`` in {100, 150} x ``k_f`` in {50, k} x ``gamma_d`` in {3e7, 1e8} x
#:      (robust term and level adaptation off, or ``eps = 300``, ``gamma_c = 10``), with ``ks = 0``,
#:      ``gamma_v = 0``, ``tau_f = 0``. Every ``k = 150`` point lost the step (3-4 terminated), so
#:      the quarter ``k = k_f = 150`` was not run; best ``k 100, k_f 50, gamma_d 3e7, eps 300``:
#:      +7.2 [6.4, 8.2], -13.5 with the extra delay (without the robust term and the level
#:      adaptation: -3.2; with ``k_f = 100``: 0.0; with ``gamma_d = 1e8``: 0.0).
#:   3. Since the best ``k`` sat on the grid's lower edge and ``gamma_d`` on its lower edge, both
#:      extended by one point: ``k 80`` +11.7 [5.8, 16.4] (-1.1 delayed), ``gamma_d 3e6`` at
#:      ``k 100`` +6.9 [6.0, 7.8] (-5.4), and ``k 80, gamma_d 3e6`` **+13.3 [7.4, 17.2]** (step
#:      +15.6, ramp -1.1, triangle +34.0; +2.4 with the extra delay): the rule's choice.
#:
#: * **Measured and left out**, each at ``k 100, k_f 50, gamma_d 3e7, eps 300`` on the same 12
#:   cells: the full pressure backstepping (``pressure_step=True``, ``lambda_p = 100``): -34.5
#:   (step -70.5) against +7.2, from the 1e4 Pa transducer noise and the stale pressure that the
#:   reduced design avoids; the compressibility feed-forward (``tau_f = 2e-3``): 10 of 12
#:   episodes terminate, since the derivative of the desired force carries the encoder noise
#:   through the steep friction sign. ``ks = 0``: the velocity feedback of step 2 reaches the
#:   valve through the leakage path, after the drive's 300 rad/s estimate and the delay; a
#:   first structural run with ``ks = 1e5`` lost every task. ``gamma_v = 0``: at the tasks'
#:   50 um/s the viscous force is 0.1 N, so sigma2 is neither identifiable nor worth adapting;
#:   it stays at its nominal value inside its bounds.
ARC_GAINS = ARCGains()


#: The tuned preset (``ARCController(env, tuned=True)``, registered as ``arc:tuned``): the configuration
#: chosen by the benchmark's one tuning procedure (:func:`dhc_bench.eval.tuning.tune`, space ``arc`` of
#: :data:`dhc_bench.eval.tuning.SPACES`, budget 32, seed 0, on the 27 tuning cells no suite uses), in
#: the space's terms: ``gamma_c`` and ``gamma_d`` are the first and last rates of ``gamma`` (the
#: viscous rate stays :data:`ARC_GAINS`'s 0). Its record is :data:`ARC_TUNED_RECORD`.
ARC_TUNED: dict[str, float] = {
    "k": 72.39064835828567,
    "k_f": 92.18675602986154,
    "eps": 55.206754329197096,
    "delta": 403.6221793884953,
    "v_band": 4.414066353667173e-05,
    "gamma_c": 5.998704500071405,
    "gamma_d": 30000000.0,
}
#: The tuning record of :data:`ARC_TUNED` (repository path, from the repository root).
ARC_TUNED_RECORD: str = "agents/tuned/arc.json"


def tuned_gains(params: dict[str, float] | None = None, base: ARCGains | None = None) -> ARCGains:
    """Gains from a configuration of the tuning space ``arc`` (``gamma_c``, ``gamma_d`` put into ``gamma``).

    Parameters
    ----------
    params : dict, optional
        A configuration: fields of :class:`ARCGains` and optionally ``gamma_c`` [1/(N m/s s)] and
        ``gamma_d`` [N per (N m/s) s]; default :data:`ARC_TUNED`.
    base : ARCGains, optional
        The gains the configuration changes; default :data:`ARC_GAINS`.

    Returns
    -------
    ARCGains
        ``base`` with the configuration's fields, its viscous rate kept.
    """
    p = dict(ARC_TUNED if params is None else params)
    b = base or ARC_GAINS
    gc, gd = p.pop("gamma_c", b.gamma[0]), p.pop("gamma_d", b.gamma[2])
    return ARCGains(**{**vars(b), **p, "gamma": (float(gc), b.gamma[1], float(gd))})


def project(theta: float, step: float, low: float, high: float) -> float:
    """One Euler step of the discontinuous projection of an estimate onto ``[low, high]``.

    Parameters
    ----------
    theta : float
        Current estimate, in ``[low, high]``.
    step : float
        The unprojected increment ``-Gamma_i phi_i z2 dt``.
    low, high : float
        Bounds of the estimate.

    Returns
    -------
    float
        ``theta + step`` unless that leaves the bounds: then the bound it crosses. This is the
        discrete form of Yao's projection ``Proj(.) = 0`` on the boundary when pointing outwards.
    """
    t = theta + step
    if t > high:
        return high
    if t < low:
        return low
    return t


@dataclass
class ARCState:
    """Internal state of one loop.

    Parameters
    ----------
    theta : list of float
        Estimates ``(theta_c [-], theta_v [N s/m], theta_d [N])``.
    f_prev : float or None
        Desired force of the previous step [N] (``None`` at the first step).
    df : float
        Filtered derivative of the desired force [N/s].
    """

    theta: list[float] = field(default_factory=list)
    f_prev: float | None = None
    df: float = 0.0


class ARCController(Controller):
    r"""Desired-compensation adaptive robust control with a reduced (force-level) backstepping.

    Notes
    -----
    **Model** (DESIGN section 1; ``Q`` the valve's load flow): the stepper/nut loop sets the spool,
    ``x_v = k1 (k4 u - k2 x)``, so ``Q = kq k1 (k4 u - k2 x)``, and::

        m dv/dt       = A p - F_f - F_L
        (V0/beta) dp/dt = Q - Kce p - A v

    **Parametrized force** (the friction and the unmeasured load in the form linear in the
    parameters, at desired velocities; Yao's desired compensation)::

        F_f + (F_L,true - F_L) = theta . phi + Delta,     |Delta| <= delta
        phi = (S(alpha_f), alpha, 1),   theta = (theta_c, theta_v, theta_d)
        alpha_f = v_d - k_f e1
        S(w) = (Fc + (Fs - Fc) exp(-(w/vs)^2)) tanh(w / v_b)        (nominal Fc, Fs, vs)

    The static curve is taken at ``alpha_f``, the reference velocity plus a correction towards the
    target (as pid+ff does), so that the compensation also acts at standstill; its own gain
    ``k_f`` sets how hard it pushes against stiction per unit of position error.

    ``theta_c`` scales the nominal static (Stribeck) curve (nominal 1), ``theta_v`` is the viscous
    coefficient (nominal sigma2), ``theta_d`` a lumped force offset (nominal 0).

    **Step 1, position -> velocity** (``x_d, v_d, a_d`` the reference and its derivatives)::

        e1 = x - x_d,   alpha = v_d - k e1,   z2 = v - alpha
        alpha_dot = a_d - k (v - v_d)

    **Step 2, velocity -> force** (Yao's ARC structure, ``F_d = F_a + F_s``)::

        F_a = m alpha_dot + F_L + theta_h . phi                   model compensation
        F_s = -ks z2 + u_s                                        linear + robust feedback
        u_s = -h tanh(h z2 / eps),   h = sum_i (theta_max_i - theta_min_i) |phi_i| + delta

    With ``m dz2/dt = (A p - F_d) - ks z2 + u_s + theta_t . phi - Delta`` (``theta_t = theta_h -
    theta``) the robust term meets both conditions of the framework: ``z2 u_s <= 0`` and
    ``z2 (u_s + theta_t . phi - Delta) <= h |z2| - h z2 tanh(h z2/eps) <= 0.2785 eps``.

    **Adaptation** (discontinuous projection onto the stated bounds, rate matrix
    ``Gamma = diag(gamma)``; Euler, with the projection applied to the step)::

        d theta_h/dt = Proj(-Gamma phi z2)     while |v_d| > v_adapt, else 0

    ``Proj_i(.) = 0`` when ``theta_h_i`` is on a bound and ``.`` points outwards, so every estimate
    stays in its bounds and ``theta_t' (Gamma^-1 Proj(Gamma tau) - tau) <= 0``: the projection keeps
    the Lyapunov derivative of the ideal design. Adaptation is frozen while the reference stands
    still: there the regressor has no excitation and the stiction force is anywhere in
    ``[-Fs, Fs]``, so integrating ``z2`` against it only drives integral hunting.

    **Step 3, force -> valve command.** *Reduced design* (default): the desired load flow uses the
    desired quantities, not the measured pressure::

        Q_d = A alpha + (Kce / A) F_d + (V0 / (beta A)) dF_d/dt|_f
        u   = (Q_d + kq k1 k2 x) / (kq k1 k4)

    With the force error ``F_t = A p - F_d`` this gives, on the nominal model,
    ``(V0/(beta A^2)) dF_t/dt = -(Kce/A^2) F_t - z2``, and with
    ``W = m z2^2/2 + V0 F_t^2 / (2 beta A^2) + theta_t' Gamma^-1 theta_t / 2``::

        dW/dt <= -ks z2^2 - (Kce/A^2) F_t^2 + 0.2785 eps

    The cross terms ``z2 F_t`` cancel: the valve's pressure-flow coefficient Kce closes the
    pressure step passively, so no pressure feedback is needed. ``dF_d/dt|_f`` is the backward
    difference of ``F_d`` through a first-order low-pass of time constant ``tau_f`` (off at 0).
    *Full backstepping* (``pressure_step=True``), on the measured pressure ``p_m`` and velocity::

        Q_d = A v + Kce p_m + (V0/beta) (dF_d/dt|_f / A - lambda_p (p_m - F_d / A))

    which makes ``F_t`` decay at ``lambda_p`` on the nominal model. Why the reduced design is the
    default on v1: the transducer's 1e4 Pa noise is 50 N of force, and through ``Kce p_m`` and
    ``lambda_p`` it enters the flow with the full bandwidth of the sampler, while the actuation
    delay of one period makes the measured pressure one period stale (measured: see
    :data:`ARC_GAINS`).

    **Velocity.** The velocity is the drive's estimate (v1: a 300 rad/s tracking observer on the
    encoder). It enters only ``z2`` and ``alpha_dot``; the friction model and the regressor use the
    desired velocities ``alpha`` and ``alpha_f`` (reference and encoder only). This is why the
    continuous static model is used rather than LuGre with a bristle observer: that observer is
    driven by the measured velocity, whose lag at reversals and noise the adaptive law's record
    shows it amplifies (:data:`dhc_bench.agents.adaptive.V1_GAINS`), and its presliding range
    (``Fs / sigma0`` = 0.8 um) is finer than the encoder's resolution and noise can resolve.

    Against Yao et al. (2000): the valve is the linearized one of DESIGN section 1 (``kq``,
    ``Kce``) rather than the square-root orifice law, the rod is double-acting with one load
    pressure rather than two chamber pressures, and the spool is set through the stepper and nut
    loop, so the valve command carries the screw feedback ``kq k1 k2 x``.

    **Measured** (v1, :data:`ARC_GAINS`; IAE in um s, drift ``none``, seed 0):

    * ``standard`` suite, scored as the board scores it against pid+ff: +3.5 [2.8, 7.2] overall
      (step +3.2 [-6.1, 14.0], ramp -5.1 [-7.2, -2.7], triangle +15.3 [9.9, 20.6]); the adaptive
      law -11.8 [-13.4, -9.8]. No episode terminates. (The stage-2 best, ``k 100, gamma_d 3e7``,
      which the rule did not choose, scores +9.2 [5.2, 11.7] there, but its step limit-cycles
      with one extra period of delay (IAE 1.75 -> 16.9) and it oscillates on the frictionless
      plant.)
    * ``heldout`` suite (plant mismatch), same scoring: +6.8 [4.8, 8.5] (step -0.7 [-3.7, 2.1],
      ramp +1.4 [-2.3, 1.7], triangle +20.9 [17.6, 20.9]); the adaptive law -8.7 [-10.0, -8.2].
      No episode terminates.
    * Delay margin (``delay=`` 1 to 7 periods, catalogue plant): 4 extra periods. Up to 5 periods
      every IAE stays within 1.3x of nominal (step 1.38 -> 1.72, ramp 0.18 -> 0.28, triangle
      0.31 -> 0.33); at 6 the step limit-cycles (IAE 25.5); nothing terminates up to 7.
    * Frictionless plant (friction zeroed, controller told the frictionless catalogue): stable,
      IAE 2.52 / 0.041 / 0.137 (step / ramp / triangle), and stable with every delay tried up to
      7 periods (6 extra; step 2.88, ramp 0.044, triangle 0.254 at 7). A ten times faster offset
      adaptation (``gamma_d = 3e7``) destabilizes the hydraulic mode there, which friction damps on
      the real plant (ramp and triangle IAE 51, bounded by the projection).

    Sources: B. Yao and M. Tomizuka, "Adaptive robust control of SISO nonlinear systems in a
    semi-strict feedback form", Automatica 33(5), 1997 (the ARC framework, discontinuous projection,
    the two conditions on the robust term); B. Yao, F. Bu, J. Reedy and G. T.-C. Chiu, "Adaptive
    robust motion control of single-rod hydraulic actuators: theory and experiments", IEEE/ASME
    Trans. Mechatronics 5(1), 2000 (backstepping through the load pressure and valve flow); B. Yao,
    "Desired compensation adaptive robust control", ASME J. Dyn. Syst. Meas. Control 131(6), 2009
    (regressor on the desired trajectory); L. Xu and B. Yao, "Output feedback adaptive robust
    precision motion control of linear motors", Automatica 37(7), 2001; L. Lu, B. Yao, Q. Wang and
    Z. Chen, "Adaptive robust control of linear motors with dynamic friction compensation using
    modified LuGre model", Automatica 45(12), 2009 (friction compensation inside ARC). The
    tanh-smoothed Stribeck curve is the nominal LuGre model's steady state (DESIGN section 1).

    Knowledge: measured x, v (the drive's estimate), F_L, the reference and its derivatives (and p
    with ``pressure_step=True``); the nominal hydraulic and friction parameters only.

    Parameters
    ----------
    env : gymnasium.Env or PlantModel
        The environment (through any wrappers) or its nominal model.
    gains : ARCGains, optional
        Gains and bounds; default :data:`ARC_GAINS`. Keyword overrides below take precedence.
    adapt : bool
        Adapt the estimates (``False``: fixed at their initial values). Default True.
    pressure_step : bool
        Full backstepping on the measured pressure (``True``) or the reduced design (default).
    load_feedforward : bool
        Use the measured load F_L in the model compensation. Default True.
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one (recorded in the card).
    tuned : bool
        Start from the tuned preset :data:`ARC_TUNED` (:func:`tuned_gains`) instead of
        :data:`ARC_GAINS` (``gains`` and keyword overrides still win). Default False.
    **overrides
        Any field of :class:`ARCGains`.
    """

    def __init__(
        self,
        env: gym.Env | PlantModel,
        gains: ARCGains | None = None,
        adapt: bool = True,
        pressure_step: bool = False,
        load_feedforward: bool = True,
        model: PlantModel | None = None,
        tuned: bool = False,
        **overrides: Any,
    ) -> None:
        super().__init__(env, model)
        self.tuned = bool(tuned)
        if gains is None and self.tuned:
            gains = tuned_gains()
        unknown = sorted(set(overrides) - set(ARCGains.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown ARCController gain(s) {unknown}; allowed: {sorted(ARCGains.__dataclass_fields__)}"
            )
        base = gains or ARC_GAINS
        self.gains = ARCGains(**{**vars(base), **overrides})
        self.adapt, self.pressure_step, self.load_feedforward = bool(adapt), bool(pressure_step), bool(load_feedforward)
        c, f, g = self.model.cylinder, self.model.friction, self.gains
        #: Nominal estimates (theta_c, theta_v, theta_d) [-, N s/m, N].
        self.theta_nominal = (1.0, f.sigma2, 0.0)
        self.theta_min = (g.scale_bounds[0], g.viscous_bounds[0] * f.sigma2, g.offset_bounds[0])
        self.theta_max = (g.scale_bounds[1], g.viscous_bounds[1] * f.sigma2, g.offset_bounds[1])
        self.theta_init = tuple(
            min(hi, max(lo, t)) for t, lo, hi in zip(self.theta_nominal, self.theta_min, self.theta_max, strict=True)
        )
        self._range = tuple(hi - lo for lo, hi in zip(self.theta_min, self.theta_max, strict=True))
        self._qu = c.kq * c.k1 * c.k4  # flow per unit of u [m^3/s]
        self._qx = c.kq * c.k1 * c.k2  # flow per metre of piston through the screw feedback [m^2/s]
        self._cv = c.V0 / c.beta  # [m^3/Pa]
        self.name = ("arc" if not pressure_step else "arc(pressure step)") + ("(tuned)" if self.tuned else "")

    def _new_state(self) -> ARCState:
        return ARCState(theta=list(self.theta_init))

    @property
    def estimates(self) -> dict[str, float]:
        """Current estimates of the most recent row: theta_c [-], theta_v [N s/m], theta_d [N]."""
        th = (self._states[-1] if self._states else self._new_state()).theta
        return {"theta_c": th[0], "theta_v": th[1], "theta_d": th[2]}

    def stribeck(self, w: float) -> float:
        """Nominal smoothed static friction curve ``S(w)`` [N] at the velocity ``w`` [m/s].

        Parameters
        ----------
        w : float
            Velocity [m/s].

        Returns
        -------
        float
            ``(Fc + (Fs - Fc) exp(-(w/vs)^2)) tanh(w / v_band)`` [N].
        """
        f = self.model.friction
        if f.Fs == 0.0:
            return 0.0
        return (f.Fc + (f.Fs - f.Fc) * math.exp(-((w / f.vs) ** 2))) * math.tanh(w / self.gains.v_band)

    def _control(self, st: ARCState, s: Signals) -> float:
        g, c = self.gains, self.model.cylinder
        dt = self.model.dt
        e1 = -s.error  # x - x_d [m]
        alpha = s.v_ref - g.k * e1
        z2 = s.v - alpha
        alpha_dot = s.a_ref - g.k * (s.v - s.v_ref)
        phi = (self.stribeck(s.v_ref - g.k_f * e1), alpha, 1.0)
        th = st.theta
        load = s.F_L if self.load_feedforward else 0.0
        f_a = c.m * alpha_dot + load + th[0] * phi[0] + th[1] * phi[1] + th[2] * phi[2]
        h = self._range[0] * abs(phi[0]) + self._range[1] * abs(phi[1]) + self._range[2] + g.delta
        u_s = -h * math.tanh(h * z2 / g.eps)
        f_d = f_a - g.ks * z2 + u_s
        # filtered derivative of the desired force
        if g.tau_f > 0.0 and st.f_prev is not None:
            raw = (f_d - st.f_prev) / dt
            st.df += (raw - st.df) * (dt / (g.tau_f + dt))
        st.f_prev = f_d
        df = st.df if g.tau_f > 0.0 else 0.0
        if self.pressure_step:
            q_d = c.A * s.v + c.Kce * s.p + self._cv * (df / c.A - g.lambda_p * (s.p - f_d / c.A))
        else:
            q_d = c.A * alpha + c.Kce * f_d / c.A + self._cv * df / c.A
        u = (q_d + self._qx * s.x) / self._qu
        if self.adapt and abs(s.v_ref) > g.v_adapt:
            for i in range(3):
                th[i] = project(th[i], -g.gamma[i] * phi[i] * z2 * dt, self.theta_min[i], self.theta_max[i])
        return u

    def describe(self) -> dict[str, Any]:
        """Name, what it observes and knows, gains and bounds, for results and the leaderboard.

        Returns
        -------
        dict
            ``name, observes, knows, gains, bounds, adapt, pressure_step, load_feedforward``.
        """
        observes = ["error", "x_ref", "v_ref", "a_ref", "x", "v", "F_L"]
        if self.pressure_step:
            observes.append("p")
        return {
            "name": self.name,
            "observes": observes if self.load_feedforward else [o for o in observes if o != "F_L"],
            "knows": (
                f"{'nominal' if self.knowledge.startswith('nominal') else 'designer-supplied'} hydraulic model and "
                "static friction (Stribeck); friction level, viscous coefficient and a force offset estimated online "
                "within stated bounds"
                + ("; gains from the benchmark's tuning procedure (budget 32)" if self.tuned else "")
            ),
            "told": self.knowledge,
            "gains": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self.gains).items()},
            "bounds": {
                "theta_c": [self.theta_min[0], self.theta_max[0]],
                "theta_v": [self.theta_min[1], self.theta_max[1]],
                "theta_d": [self.theta_min[2], self.theta_max[2]],
                "delta": self.gains.delta,
            },
            "adapt": self.adapt,
            "pressure_step": self.pressure_step,
            "load_feedforward": self.load_feedforward,
            **(
                {
                    "tuning": {
                        "record": ARC_TUNED_RECORD,
                        "procedure": "dhc_bench.eval.tuning.tune",
                        "space": "arc",
                        "budget": 32,
                        "seed": 0,
                        "chosen": dict(ARC_TUNED),
                    }
                }
                if self.tuned
                else {}
            ),
        }
