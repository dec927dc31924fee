"""The paper's adaptive LuGre friction compensation, corrected (the benchmark's 100 reference)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from dhc_env.params import stribeck

from .base import Controller, PlantModel, Signals

__all__ = ["V1_GAINS", "AdaptiveController", "AdaptiveGains", "AdaptiveState", "default_gains"]


@dataclass(frozen=True)
class AdaptiveGains:
    """Gains of :class:`AdaptiveController` (values that work, ``docs/corrections.md``).

    Parameters
    ----------
    k : float
        Error-filter gain of ``e2 = de1/dt + k e1`` [1/s]. Default 200.
    ks : float
        Force feedback on e2 [N s/m]. Default 1e5 (the paper's 10 is negligible in force units).
    lambda_p : float
        Pressure-tracking gain of the backstepping step [1/s]. Default 300.
    k0 : float
        Observer gain of z0 (paper eq. 11) [-]. Default 0.01.
    k1 : float
        Observer gain of z1 (paper eq. 15) [-]. Default 1e-5.
    gamma0 : float
        Adaptation gain of sigma0 [N^2/(m^3 s) per (m/s)]. Default 2.5e19.
    gamma1 : float
        Adaptation gain of sigma1. Default 1.4e11.
    gamma2 : float
        Adaptation gain of sigma2 (or of sigma1 + sigma2 in the paper's form). Default 2e9.
    eps_r : float
        Robustness tolerance of the nonlinear damping (paper eq. 23) [W]; ``inf`` turns it off.
        Default 100.
    bounds : tuple of float
        Projection range of every estimate, as multiples of its nominal value. Default (0.2, 3).
    v_blend : float
        Velocity scale ``v_b`` [m/s] of the desired-compensation friction model; 0 (default) drives
        the friction model, observers and regressor with the measured velocity, as the paper does.
        With ``v_b > 0`` they are driven by ``v_f = w v_ref + (1 - w) v``, ``w = 1 - exp(-(v_ref /
        v_b)^2)``: the desired velocity while tracking, the measured one while regulating
        (:data:`V1_GAINS`).
    """

    k: float = 200.0
    ks: float = 1e5
    lambda_p: float = 300.0
    k0: float = 0.01
    k1: float = 1e-5
    gamma0: float = 2.5e19
    gamma1: float = 1.4e11
    gamma2: float = 2e9
    eps_r: float = 100.0
    bounds: tuple[float, float] = (0.2, 3.0)
    v_blend: float = 0.0


#: The gains for real sensors and actuation delay (the v1 catalogue: an encoder, the drive's
#: 300 rad/s velocity estimate, one period of delay), tuned on the nominal v1 plant only.
#:
#: * **Desired compensation** (``v_blend = 1e-5`` m/s, after Sadegh and Horowitz's desired
#:   compensation adaptive law): the drive's velocity estimate lags at reversals and carries
#:   noise, and the friction model, its observers and the regressor amplify both. Driving them with
#:   the reference velocity while tracking takes the estimate out of the friction path; the
#:   measured velocity still feeds e2. Measured on the nominal v1 plant (IAE step / ramp /
#:   triangle, um s): 3.04 / 0.68 / 3.22 with the paper's measured-velocity regressor,
#:   3.04 / 0.56 / 0.66 with desired compensation.
#: * **A delay margin of one period**: the v0 gains lose the step (the episode terminates) with
#:   one more period of delay than the catalogue's. Over a grid of k in {100, 150, 200},
#:   lambda_p in {100, 150, 200, 300} and ks in {1e5, 2e5}, these are the gains with the least
#:   IAE summed over the three tasks among those whose IAE with one extra period of delay stays
#:   within 1.5x of nominal on every task: 3.39 / 0.56 / 0.81 nominal, 4.34 / 0.53 / 0.72 with
#:   two periods of delay. The criterion looks at the nominal plant and one extra period of delay
#:   only, never at the held-out mismatches.
#:
#: Other additions were measured and left out because each made the law worse on the nominal v1
#: plant: a low-pass on the pressure, a filtered derivative of the desired pressure, a
#: one-period predictor of the nominal hydraulics, and a model-based velocity observer.
V1_GAINS = AdaptiveGains(k=100.0, ks=2e5, lambda_p=100.0, v_blend=1e-5)


def default_gains(model: PlantModel) -> AdaptiveGains:
    """The gains a controller told ``model`` uses by default.

    Parameters
    ----------
    model : PlantModel
        The catalogue model the controller is told.

    Returns
    -------
    AdaptiveGains
        The paper's design (:class:`AdaptiveGains` defaults) for exact signals without delay (the
        v0 catalogue), :data:`V1_GAINS` for real sensors or a delay.
    """
    ideal = model.sensing.is_ideal and model.delay == 0
    return AdaptiveGains() if ideal else V1_GAINS


@dataclass
class AdaptiveState:
    """Internal state of one loop: observers, estimates and the previous desired pressure.

    Parameters
    ----------
    z0 : float
        Bristle observer z0-hat [m] (paper eq. 11).
    z1 : float
        Bristle observer z1-hat [m] (paper eq. 15).
    theta : list of float
        Estimates; ``(sigma2, sigma0, sigma1)`` [N s/m, N/m, N s/m], or in the paper's form
        ``(sigma1 + sigma2, sigma0, sigma1)``.
    p_d_prev : float or None
        Desired pressure of the previous step [Pa] (``None`` at the first step).
    """

    z0: float = 0.0
    z1: float = 0.0
    theta: list[float] = field(default_factory=list)
    p_d_prev: float | None = None


class AdaptiveController(Controller):
    r"""Adaptive LuGre friction compensation with a dual observer and pressure backstepping.

    The paper's Sec. 3 law, corrected and sign-checked against its Lyapunov function.

    Notes
    -----
    Errors and regressor (``x_d, xd_d, xdd_d`` the reference and its derivatives)::

        e1   = x - x_d,   e2 = de1/dt + k e1 = v - v_eq,   v_eq = xd_d - k e1
        a(v) = |v| / g(v)                              (nominal g, paper eq. 2)

    Friction in the form linear in its parameters, with ``dz/dt = v - a z``::

        F_f = sigma2 v + sigma0 z + sigma1 (v - a z)

    Desired force (paper eqs. 9, 17, 22-23)::

        F_d = m (xdd_d - k (v - xd_d)) + s2h v + s0h z0h + s1h (v - a z1h) + F_L - (ks + kr) e2

    Dual observer (paper eqs. 11 and 15), discretized exactly for v and e2 held over a period::

        dz0h/dt = v - a z0h - k0 e2
        dz1h/dt = v - a z1h + k1 a e2

    Adaptation (paper eqs. 18-20), Euler with projection onto ``[0.2, 3] x nominal``::

        ds2h/dt = -gamma2 v e2,   ds0h/dt = -gamma0 z0h e2,   ds1h/dt = -gamma1 (v - a z1h) e2

    Robust term (paper eq. 23) as nonlinear damping: ``kr = h^2 / (4 eps_r)`` with
    ``h = sum_i (theta_max_i - theta_min_i) |phi_i|`` the bound of the parametric force error, so
    that ``|e2| h - kr e2^2 <= eps_r``.

    With ``V = m e2^2/2 + sigma0 z0t^2/(2 k0) + sigma1 z1t^2/(2 k1) + sum theta_t^2/(2 gamma)``
    (``z0t = z0h - z`` etc.) these give
    ``dV/dt = -(ks + kr) e2^2 - (sigma0/k0) a z0t^2 - (sigma1/k1) a z1t^2 + A e2 (p - p_d)``.

    The force is realized through the pressure (backstepping): ``p_d = F_d / A``, ``dp_d/dt`` by
    backward difference, and from the continuity equation (4) with the valve (3) and the screw
    feedback (1)::

        u = [(V0/beta) (dp_d/dt - lambda_p (p - p_d)) + Kce p + A v + kq k1 k2 x] / (kq k1 k4)

    so that ``dp/dt = dp_d/dt - lambda_p (p - p_d)`` on the nominal model.

    Changes from the paper (``docs/corrections.md``): the Stribeck exponent ``(v/vs)^2``; the error
    signs, made consistent with the Lyapunov function above; ``ks`` scaled to force units; the
    pressure backstepping instead of the paper's algebraic loop through a measured dp/dt (which
    cancels u identically, and one sample late is marginally stable); the parametrization
    ``(sigma2, sigma0, sigma1)`` instead of the paper's ill-conditioned ``(sigma1 + sigma2, sigma0,
    sigma1)`` (available as ``parametrization="paper"``).

    Knowledge: measured x, v, p, the load F_L, the reference and its derivatives, and the nominal
    hydraulic and friction parameters (never the drifted ones).

    Parameters
    ----------
    env : gymnasium.Env, gymnasium.vector.VectorEnv or PlantModel
        The environment (through any wrappers), a vector environment, or its nominal model.
    gains : AdaptiveGains, optional
        Gains; default :func:`default_gains` of the nominal model (the paper's design on the v0
        catalogue, :data:`V1_GAINS` on the v1 catalogue). Keyword overrides below take precedence.
    adapt : bool
        Adapt the estimates (``False``: fixed estimates, the ablation). Default True.
    init_scale : float
        Initial estimates as a multiple of the nominal parameters [-]. Default 0.5 (50 % wrong).
    load_feedforward : bool
        Use the measured load F_L in F_d. Default True.
    robust : bool
        Add the nonlinear damping term (paper eq. 23). Default True.
    parametrization : {"design", "paper"}
        Estimate ``(sigma2, sigma0, sigma1)`` (default) or the paper's ``(sigma1 + sigma2, sigma0, sigma1)``.
    model : PlantModel, optional
        A model supplied on purpose instead of the env's nominal one (recorded in the card).
    **overrides
        Any field of :class:`AdaptiveGains`.
    """

    def __init__(
        self,
        env: gym.Env | VectorEnv | PlantModel,
        gains: AdaptiveGains | None = None,
        adapt: bool = True,
        init_scale: float = 0.5,
        load_feedforward: bool = True,
        robust: bool = True,
        parametrization: str = "design",
        model: PlantModel | None = None,
        **overrides: float,
    ) -> None:
        super().__init__(env, model)
        base = gains or default_gains(self.model)
        unknown = sorted(set(overrides) - set(AdaptiveGains.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown AdaptiveController gain(s) {unknown}; allowed: {sorted(AdaptiveGains.__dataclass_fields__)}"
            )
        self.gains = AdaptiveGains(**{**vars(base), **overrides})
        if parametrization not in ("design", "paper"):
            raise ValueError(f"parametrization must be 'design' or 'paper', got {parametrization!r}")
        if not (math.isfinite(init_scale) and init_scale > 0):
            raise ValueError(f"init_scale must be a finite number > 0, got {init_scale!r}")
        self.adapt, self.init_scale = bool(adapt), float(init_scale)
        self.load_feedforward, self.robust, self.parametrization = bool(load_feedforward), bool(robust), parametrization
        f, c = self.model.friction, self.model.cylinder
        self.theta_nominal = (
            [f.sigma2, f.sigma0, f.sigma1] if parametrization == "design" else [f.sigma1 + f.sigma2, f.sigma0, f.sigma1]
        )
        lo, hi = self.gains.bounds
        self.theta_min = [lo * t for t in self.theta_nominal]
        self.theta_max = [hi * t for t in self.theta_nominal]
        self.gamma = [self.gains.gamma2, self.gains.gamma0, self.gains.gamma1]
        # constants of the backstepping step
        self._cv = c.V0 / c.beta
        self._den = c.kq * c.k1 * c.k4
        self._kx = c.kq * c.k1 * c.k2
        self.name = (
            "adaptive" if (adapt and init_scale == 0.5) else f"adaptive({'on' if adapt else 'off'},{init_scale:g})"
        )

    def _new_state(self) -> AdaptiveState:
        return AdaptiveState(theta=[self.init_scale * t for t in self.theta_nominal])

    @property
    def estimates(self) -> dict[str, float]:
        """Current estimates of the most recent row: sigma0, sigma1, sigma2 [SI], z0, z1 [m]."""
        st = self._states[-1] if self._states else self._new_state()
        th = st.theta
        s2 = th[0] if self.parametrization == "design" else th[0] - th[2]
        return {"sigma0": th[1], "sigma1": th[2], "sigma2": s2, "z0": st.z0, "z1": st.z1}

    def _control(self, st: AdaptiveState, s: Signals) -> float:
        g, c, f = self.gains, self.model.cylinder, self.model.friction
        dt = self.model.dt
        v = s.v
        e1 = -s.error  # x - x_d
        e2 = v - s.v_ref + g.k * e1
        vf = v  # the velocity of the friction model: measured, or blended with the desired one
        if g.v_blend > 0.0:
            w = 1.0 - math.exp(-((s.v_ref / g.v_blend) ** 2))
            vf = w * s.v_ref + (1.0 - w) * v
        gnum = stribeck(vf, f.Fc, f.Fs, f.vs)
        a = abs(vf) * f.sigma0 / gnum if gnum > 0 else 0.0
        # regressor phi and estimates theta
        if self.parametrization == "design":
            phi = (vf, st.z0, vf - a * st.z1)
        else:
            phi = (vf, st.z0, -a * st.z1)
        th = st.theta
        f_hat = th[0] * phi[0] + th[1] * phi[1] + th[2] * phi[2]
        kr = 0.0
        if self.robust and math.isfinite(g.eps_r):
            h = sum((hi - lo) * abs(p) for hi, lo, p in zip(self.theta_max, self.theta_min, phi, strict=True))
            kr = h * h / (4.0 * g.eps_r)
        load = s.F_L if self.load_feedforward else 0.0
        f_d = c.m * (s.a_ref - g.k * (v - s.v_ref)) + f_hat + load - (g.ks + kr) * e2
        p_d = f_d / c.A
        dp_d = 0.0 if st.p_d_prev is None else (p_d - st.p_d_prev) / dt
        st.p_d_prev = p_d
        u = (self._cv * (dp_d - g.lambda_p * (s.p - p_d)) + c.Kce * s.p + c.A * v + self._kx * s.x) / self._den
        # observers: exact solution of dz/dt = b - a z over dt (v, e2 held)
        b0 = vf - g.k0 * e2
        b1 = vf + g.k1 * a * e2
        if a > 0.0:
            ea = math.exp(-a * dt)
            st.z0 = b0 / a + (st.z0 - b0 / a) * ea
            st.z1 = b1 / a + (st.z1 - b1 / a) * ea
        else:
            st.z0 += b0 * dt
            st.z1 += b1 * dt
        if self.adapt:  # gradient laws with projection (phi from the start of the period)
            for i in range(3):
                t = th[i] - self.gamma[i] * phi[i] * e2 * dt
                th[i] = min(self.theta_max[i], max(self.theta_min[i], t))
        return u

    def describe(self) -> dict[str, Any]:
        """Gains, options and knowledge, for results and the leaderboard (the card's observes and knows)."""
        told = "nominal" if self.knowledge.startswith("nominal") else "designer-supplied"
        scale = f"{self.init_scale:g}x"
        adapting = f"estimates of sigma0..2 start at {scale} and adapt"
        estimates = adapting if self.adapt else f"estimates fixed at {scale}"
        return {
            "name": self.name,
            "gains": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self.gains).items()},
            "adapt": self.adapt,
            "init_scale": self.init_scale,
            "load_feedforward": self.load_feedforward,
            "robust": self.robust,
            "parametrization": self.parametrization,
            "observes": ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
            "knows": f"{told} hydraulic and LuGre parameters ({estimates})",
            "told": self.knowledge,
        }
