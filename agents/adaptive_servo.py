"""Adaptive LuGre friction compensation in a position servo: the paper's idea engineered for the v1 sensors."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from .base import Controller, PlantModel, Signals

__all__ = ["AdaptiveServoController", "AdaptiveServoGains", "AdaptiveServoState", "SERVO_GAINS"]


@dataclass(frozen=True)
class AdaptiveServoGains:
    """Gains of :class:`AdaptiveServoController`.

    Parameters
    ----------
    lam : float
        Gain of the desired velocity ``v_d = v_ref + lam e`` [1/s] (the paper's k of
        ``v_eq = dx_d/dt - k e1``). Default 30.
    Kp, Ki, Kd : float
        PID gains on the sensor error ``k3 e`` [u/m, u/(m s), u s/m]. Default PID-B.
    k0, k1 : float
        Dual-observer gains (paper eqs. 11, 15) [-]. Default 0.01, 1e-5.
    gamma0, gamma1, gamma2 : float
        Adaptation gains of sigma0, sigma1, sigma2. Default 2.5e19, 1.4e11, 2e9.
    bounds : tuple of float
        Projection range of every estimate as multiples of its nominal value [-]. Default (0.2, 3).
    init_scale : float
        Initial estimates as a multiple of the nominal parameters [-]. Default 1.
    lead : float
        Weight of the compressibility (pressure-build-up) term of the force feed-forward [-]. Default 1.
    preview : float
        Reference preview [control periods]; default 1.
    """

    lam: float = 30.0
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
    lead: float = 1.0
    preview: float = 1.0
    v_e: float = 2e-5
    e_gate: float = 5e-6
    k_pf: float = 0.0
    w_hp: float = 30.0
    L_p: float = 50.0


SERVO_GAINS = AdaptiveServoGains()


@dataclass
class AdaptiveServoState:
    """Internal state of one loop."""

    z0: float = 0.0
    z1: float = 0.0
    integral: float = 0.0
    theta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    f_hat: float = 0.0
    p_hat: float = 0.0
    p_lp: float = 0.0
    u_past: list = None  # type: ignore[assignment]


class AdaptiveServoController(Controller):
    """Prototype (docstring to come)."""

    def __init__(
        self,
        env: gym.Env | PlantModel,
        gains: AdaptiveServoGains | None = None,
        adapt: bool = True,
        friction: bool = True,
        load: bool = True,
        model: PlantModel | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__(env, model)
        base = gains or SERVO_GAINS
        unknown = sorted(set(overrides) - set(AdaptiveServoGains.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown AdaptiveServoController gain(s) {unknown}; allowed: {sorted(AdaptiveServoGains.__dataclass_fields__)}"
            )
        self.gains = AdaptiveServoGains(**{**vars(base), **overrides})
        self.adapt, self.use_friction, self.use_load = bool(adapt), bool(friction), bool(load)
        f, c = self.model.friction, self.model.cylinder
        self.theta_nominal = (f.sigma2, f.sigma0, f.sigma1)
        lo, hi = self.gains.bounds
        self.theta_min = tuple(lo * t for t in self.theta_nominal)
        self.theta_max = tuple(hi * t for t in self.theta_nominal)
        kqk = c.kq * c.k1 * c.k4
        self._G = c.Kce / (c.A * kqk)  # static hydraulic gain [u/N]
        self._Gd = (c.V0 / c.beta) / (c.A * kqk)  # compressibility gain [u s/N]
        self._kx = c.k2 / c.k4
        self._kv = c.A / kqk
        self._tp = self.gains.preview * self.model.dt
        self.name = "adaptive-servo"

    def _new_state(self) -> AdaptiveServoState:
        s = self.gains.init_scale
        return AdaptiveServoState(
            theta=(s * self.theta_nominal[0], s * self.theta_nominal[1], s * self.theta_nominal[2]),
            u_past=[0.0] * max(1, self.model.delay),
        )

    def _control(self, st: AdaptiveServoState, s: Signals) -> float:
        g, c, f = self.gains, self.model.cylinder, self.model.friction
        dt = self.model.dt
        k3 = c.k3
        tp = self._tp
        x_ref = s.x_ref + tp * s.v_ref
        v_ref = s.v_ref + tp * s.a_ref
        e = s.error
        # PID-B with the integrator frozen at standstill
        if s.v_ref != 0.0:
            st.integral += k3 * e * dt
        u = g.Kp * k3 * e + g.Ki * st.integral + g.Kd * k3 * (s.v_ref - s.v)
        u += self._kx * x_ref + self._kv * v_ref
        force = c.m * s.a_ref
        if self.use_load:
            force += s.F_L
        if self.use_friction and f.sigma0 > 0.0:
            vd = v_ref + g.v_e * math.tanh(g.lam * e / g.v_e)
            e2 = s.v - vd
            gnum = f.Fc + (f.Fs - f.Fc) * math.exp(-((vd / f.vs) ** 2))
            a = abs(vd) * f.sigma0 / gnum if gnum > 0 else 0.0
            th2, th0, th1 = st.theta
            phi2, phi0, phi1 = vd, st.z0, vd - a * st.z1
            zdot0 = vd - a * st.z0 - g.k0 * e2
            f_hat = th2 * phi2 + th0 * phi0 + th1 * phi1
            force += f_hat
            st.f_hat = f_hat
            u += g.lead * self._Gd * th0 * zdot0
            b0 = zdot0 + a * st.z0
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
                    min(hi[0], max(lo[0], th2 - g.gamma2 * phi2 * e2 * dt)),
                    min(hi[1], max(lo[1], th0 - g.gamma0 * phi0 * e2 * dt)),
                    min(hi[2], max(lo[2], th1 - g.gamma1 * phi1 * e2 * dt)),
                )
        u += self._G * force
        if g.k_pf > 0.0:
            # pressure observer on the continuity equation (4), driven by the applied (delayed) u
            ua = st.u_past[0] if self.model.delay > 0 else u
            xv = c.k1 * (c.k4 * ua - c.k2 * s.x)
            st.p_hat += dt * ((c.beta / c.V0) * (c.kq * xv - c.Kce * st.p_hat - c.A * s.v) + g.L_p * (s.p - st.p_hat))
            dp = st.p_hat - force / c.A
            st.p_lp += dt * g.w_hp * (dp - st.p_lp)
            u -= g.k_pf * (dp - st.p_lp) / (c.kq * c.k1 * c.k4)
        if self.model.delay > 0:
            st.u_past.pop(0)
            st.u_past.append(u)
        return u

    def describe(self) -> dict[str, Any]:
        """Gains, options and knowledge, for results and the leaderboard."""
        return {"name": self.name, "gains": vars(self.gains), "observes": [], "knows": self.knowledge}
