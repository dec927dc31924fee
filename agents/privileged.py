r"""The friction-privileged reference: the zero's structure told the true friction and load (never ranked).

:class:`FrictionPrivilegedController` is a *reference*, not a contestant. It has the sensors and
the actuation delay of every agent (encoder position, the drive's velocity estimate, the
reference) and the nominal hydraulic model, but it reads, through the explicit privileged channel
:class:`~dhc_bench.agents.oracle.FrictionTruth` (which looks inside the simulator), at every step:

* the plant's **current, drifted static friction parameters** ``Fc``, ``Fs``, ``vs``, ``sigma2``;
* the **true load force** ``F_L`` (instead of the load cell's, which carries 1 N of noise and a
  2 N offset).

It does not read the bristle state, the friction force itself, the true position, velocity or
pressure, nor the hydraulic drift. It answers: how far does the benchmark's zero (PID-B plus
static friction and load feed-forward, :class:`~dhc_bench.agents.feedforward.FeedforwardController`)
get when its friction model is exactly the plant's, with its parameters tuned by the benchmark's one
procedure (:func:`dhc_bench.eval.tuning.tune`, the ``privileged`` space, the same budget and tuning
cells as the zero's own tuning)? Its card says ``"privileged"``, and it is never ranked.

Notes
-----
With :math:`\theta_t = (F_c, F_s, v_s, \sigma_2)(t)` the plant's parameters at the observation and
:math:`F_L(t)` the true load, the output is the zero's law (paper eq. 2's steady state, the
Stribeck curve, as feed-forward; :mod:`~dhc_bench.agents.feedforward`)::

    e   = x_ref - x_m,    v_d = v_ref + lam e
    F_s = (Fc + (Fs - Fc) exp(-(v_d / vs)^2)) tanh(v_d / v_band) + sigma2 v_ref
    u   = u_PID + k2 x_ref / k4 + A v_ref / (kq k1 k4) + G (F_s + F_L),   G = Kce / (A kq k1 k4)

with every friction parameter the true one at time t, ``F_L`` the true load, and the PID
integrating only while the reference moves.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym

from .adaptive import AdaptiveGains
from .base import Signals
from .feedforward import FeedforwardController
from .oracle import FrictionTruth, OracleController, check_single_observation

__all__ = [
    "FULL_INFORMATION_TUNED",
    "FULL_INFORMATION_TUNED_RECORD",
    "PRIVILEGED_TUNED",
    "PRIVILEGED_TUNED_RECORD",
    "FrictionPrivilegedController",
    "FullInformationController",
]

#: The configuration the tuning procedure chose for this reference (``tuned=True``); its record is
#: :data:`PRIVILEGED_TUNED_RECORD`.
PRIVILEGED_TUNED: dict[str, float] = {
    "v_band": 8.874670609540102e-06,
    "lam": 13.668451231827863,
    "Kp": 0.0063362691342760055,
    "Ki": 1.8917348924293407,
    "Kd": 5.3955106335218396e-05,
}
#: The tuning record of :data:`PRIVILEGED_TUNED` (repository path, from the repository root).
PRIVILEGED_TUNED_RECORD: str = "agents/tuned/privileged.json"
#: The gains the tuning procedure chose for the full-information reference (on the exact-sensing
#: variants of the tuning cells); its record is :data:`FULL_INFORMATION_TUNED_RECORD`.
FULL_INFORMATION_TUNED: dict[str, float] = {
    "k": 604.9499967081413,
    "ks": 229446.51409737335,
    "lambda_p": 840.5617677530822,
}
#: The tuning record of :data:`FULL_INFORMATION_TUNED` (repository path, from the repository root).
FULL_INFORMATION_TUNED_RECORD: str = "agents/tuned/full_information.json"


class FrictionPrivilegedController(FeedforwardController):
    """The zero's feed-forward structure with the true drifted static friction and the true load (privileged).

    Parameters
    ----------
    env : gymnasium.Env
        A single DHC environment (the truth channel reads it).
    lam : float, optional
        Error gain of the desired velocity [1/s] (default: the tuned preset's if ``tuned``, else 30).
    v_band : float, optional
        Smoothing band of the friction sign [m/s] (default: the tuned preset's if ``tuned``, else 2e-5).
    Kp, Ki, Kd : float, optional
        PID gains [u/m, u/(m s), u s/m] (default: the tuned preset's if ``tuned``, else PID-B's).
    true_load : bool
        Feed forward the true load force instead of the load cell's reading; default True.
    tuned : bool
        Take the defaults from :data:`PRIVILEGED_TUNED`; default True.

    Raises
    ------
    TypeError
        When ``env`` is not a single DHC environment (a model or a vector env has no truth to read).
    """

    #: A privileged controller: shown as a reference row, never ranked.
    privileged: bool = True

    def __init__(
        self,
        env: gym.Env,
        lam: float | None = None,
        v_band: float | None = None,
        Kp: float | None = None,
        Ki: float | None = None,
        Kd: float | None = None,
        true_load: bool = True,
        tuned: bool = True,
    ) -> None:
        truth = FrictionTruth(env)  # first: a model or vector env is refused before anything is built
        if tuned:
            p = PRIVILEGED_TUNED
            lam, v_band = (p["lam"] if lam is None else lam), (p["v_band"] if v_band is None else v_band)
            Kp, Ki, Kd = (
                (p["Kp"] if Kp is None else Kp),
                (p["Ki"] if Ki is None else Ki),
                (p["Kd"] if Kd is None else Kd),
            )
        super().__init__(env, lam=lam, v_band=v_band, Kp=Kp, Ki=Ki, Kd=Kd)
        self.truth = truth
        self.true_load = bool(true_load)
        self.tuned = bool(tuned)
        self.name = "friction-privileged"
        self.knowledge = (
            "nominal hydraulic model; PRIVILEGED: the true drifted static friction parameters (Fc, Fs, vs, sigma2)"
            + (" and the true load force" if self.true_load else "")
        )
        self._now: dict[str, Any] = {}

    def static_friction(self, v_d: float, v_ref: float) -> float:
        """The true static friction force [N] at the desired velocity ``v_d`` [m/s] (viscous part on ``v_ref``).

        Parameters
        ----------
        v_d : float
            Desired velocity [m/s], whose sign (smoothed over ``v_band``) sets the Stribeck term's.
        v_ref : float
            Reference velocity [m/s], on which the viscous part ``sigma2 v_ref`` acts.

        Returns
        -------
        float
            ``stribeck(v_d) tanh(v_d / v_band) + sigma2 v_ref`` [N] with the plant's current (drifted)
            friction parameters, as read at this step.
        """
        f = self._now["friction"]
        stribeck = f["Fc"] + (f["Fs"] - f["Fc"]) * math.exp(-((v_d / f["vs"]) ** 2))
        return stribeck * math.tanh(v_d / self.v_band) + f["sigma2"] * v_ref

    def _control(self, state: list[float], s: Signals) -> float:
        self._now = self.truth.read()
        if self.true_load:
            s = replace(s, F_L=float(self._now["F_L"]))
        return super()._control(state, s)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, Any]:
        """Action for one observation ``(8,)`` (or a batch of one); the controllers' ``predict``.

        Parameters
        ----------
        observation : numpy.ndarray
            One observation of the single DHC env whose truth it reads, shape ``(8,)`` or ``(1, 8)``.
        state : Any
            Unused (the internal state lives in the controller); returned as ``None``.
        episode_start : numpy.ndarray or bool, optional
            A true flag resets the internal state.
        deterministic : bool
            Unused (the controller is deterministic).

        Returns
        -------
        tuple
            ``(action, None)``, action of shape ``(1,)`` or ``(1, 1)``, float32, in [-1, 1].

        Raises
        ------
        ValueError
            For a batch of more than one observation.
        """
        check_single_observation(observation, "the friction-privileged reference")
        return super().predict(observation, state, episode_start, deterministic)

    def describe(self) -> dict[str, Any]:
        """Gains, knowledge and exactly what it reads, for results and the leaderboard."""
        card = super().describe()
        card.pop("tuned", None)
        card.update(
            name=self.name,
            observes=["error", "x_ref", "v_ref", "v"] + ([] if self.true_load else ["F_L"]),
            privileged=["friction.Fc", "friction.Fs", "friction.vs", "friction.sigma2"]
            + (["F_L"] if self.true_load else []),
            knows=self.knowledge,
        )
        if self.tuned:
            card["tuned"] = {"record": PRIVILEGED_TUNED_RECORD, "procedure": "dhc_bench.eval.tuning.tune"}
        return card


class FullInformationController(OracleController):
    """The full-information reference: exact state, no delay, the true friction force (privileged, never ranked).

    The oracle's law (:class:`~dhc_bench.agents.oracle.OracleController`, ``mode="force"``: the
    simulator's friction force cancelled) with its gains ``k``, ``ks``, ``lambda_p`` tuned by the
    benchmark's procedure on the exact-sensing variants of the tuning cells
    (:data:`FULL_INFORMATION_TUNED`; the paper's design for exact signals is its default), run on an env made with
    ``sensing="ideal"`` and ``delay=0``, whose observation then carries the true position, velocity,
    pressure and load. It is the ceiling that control reaches on this plant with today's structure:
    the exact-sensing variants of a suite's cells (:func:`dhc_bench.eval.tuning.evaluate_on_suite`
    with ``exact_sensing=True``), scored against the zero on the realistic cells.

    Parameters
    ----------
    env : gymnasium.Env
        A single DHC environment with exact sensing and no delay.
    gains : AdaptiveGains, optional
        ``k``, ``ks``, ``lambda_p``; default :data:`FULL_INFORMATION_TUNED` (``AdaptiveGains()``,
        the paper's design, with ``tuned=False``).
    tuned : bool
        Default gains from the tuned preset; default True.

    Raises
    ------
    ValueError
        When the env does not sense exactly or has an actuation delay (the reference would not be
        what its card says).
    TypeError
        When ``env`` is not a single DHC environment.
    """

    name = "full-information"

    def __init__(self, env: gym.Env, gains: AdaptiveGains | None = None, tuned: bool = True) -> None:
        if gains is None:
            tuned_gains: dict[str, Any] = dict(FULL_INFORMATION_TUNED)
            gains = AdaptiveGains(**tuned_gains) if tuned else AdaptiveGains()
        super().__init__(env, gains=gains, mode="force")
        base = self.truth._env
        if not (base.sensing.is_ideal and tuple(base.delay) == (0, 0)):
            raise ValueError(
                "the full-information reference needs an env with sensing='ideal' and delay=0, got "
                f"sensing ideal={base.sensing.is_ideal}, delay={tuple(base.delay)}"
            )
        self.knowledge = (
            "nominal hydraulic model; PRIVILEGED: exact position, velocity, pressure and load with no delay "
            "(sensing='ideal', delay=0) and the true friction force"
        )

    def describe(self) -> dict[str, Any]:
        """Gains and exactly what it reads, for results and the leaderboard."""
        card = super().describe()
        card.update(
            name=self.name,
            observes=["error", "x_ref", "v_ref", "a_ref", "x (exact)", "v (exact)", "p (exact)", "F_L (exact)"],
            privileged=["F_f", "exact sensing", "no actuation delay"],
            knows=self.knowledge,
        )
        return card
