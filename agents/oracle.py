"""The privileged friction oracle: the adaptive law's structure with the true friction cancelled (never ranked).

:class:`OracleController` is a *reference*, not a contestant. It measures what every agent measures
(the observation: encoder position, observer velocity, pressure, load cell, the reference) and is told
the nominal (catalogue) hydraulic model like everyone, but it also reads the plant's **true friction
state and parameters** through an explicit privileged channel, :class:`FrictionTruth`, which looks
inside the simulator. No real controller can do that. The oracle shows on every suite how far
friction compensation alone could go with the benchmark's sensors, delay and nominal hydraulics; it
is reported as a non-ranked row (``dhc_bench.eval.scores.ORACLE_SPEC``) and its card says
``"privileged": True``.

The law is :class:`~dhc_bench.agents.adaptive.AdaptiveController`'s force-then-pressure design with
the estimate ``F_hat`` replaced by the truth (no observers, no adaptation, no robust term)::

    e1  = x - x_d,  e2 = v - xd_d + k e1
    F_d = m (xdd_d - k (v - xd_d)) + F_f,true + F_L - ks e2
    p_d = F_d / A
    u   = [(V0/beta) (dp_d/dt - lambda_p (p - p_d)) + Kce p + A v + kq k1 k2 x] / (kq k1 k4)

with ``F_f,true = sigma0 z + sigma1 (v_m - a(v_m) z) + sigma2 v_m`` from the true bristle state ``z``
and the true, drifted LuGre parameters (``a(v) = |v| sigma0 / g(v)``), evaluated at the measured
velocity ``v_m`` (``mode="model"``: friction truth only, the measured velocity as everyone has it),
or the simulator's friction force itself (``mode="force"``, the default, which also carries the true
velocity inside ``F_f``; it tracks better, e.g. step limit cycle 1.35 vs 2.12 um on the nominal v1 plant).

The oracle is a reference for *friction knowledge*, not an upper bound on the score: it keeps the
adaptive law's bandwidth and its loose hold (with friction cancelled nothing holds the piston but
the feedback, so it dithers by a few encoder counts), and it knows nothing of hydraulic mismatch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from dhc_env.params import stribeck

from .adaptive import AdaptiveGains, default_gains
from .base import Controller, Signals

__all__ = ["FrictionTruth", "OracleController", "OracleState", "check_single_observation"]


def check_single_observation(observation: Any, who: str) -> None:
    """Refuse a batch of more than one observation: a truth channel reads one :class:`~dhc_env.DHCEnv`.

    Parameters
    ----------
    observation : array_like
        The observation given to ``predict``, shape ``(8,)`` or ``(m, 8)``.
    who : str
        What controls the env, for the message (e.g. ``"the oracle"``).

    Raises
    ------
    ValueError
        For ``m > 1``.
    """
    if getattr(observation, "ndim", 1) == 2 and observation.shape[0] != 1:
        raise ValueError(f"{who} controls one environment (its truth is one DHCEnv's), got {observation.shape[0]} rows")


class FrictionTruth:
    """The privileged channel: the plant's true friction state and parameters at the last observation.

    It reads the simulator of a single :class:`~dhc_env.DHCEnv` (through any wrappers); a
    controller holding one is privileged and must never be ranked.

    Parameters
    ----------
    env : gymnasium.Env
        A DHC environment (one cylinder).

    Raises
    ------
    TypeError
        When ``env`` is not a single DHC environment (vector envs are not supported).
    """

    privileged: bool = True

    def __init__(self, env: gym.Env) -> None:
        from dhc_env import DHCEnv

        base = getattr(env, "unwrapped", env)
        if not isinstance(base, DHCEnv):
            raise TypeError(f"the oracle reads one DHCEnv's truth, got {type(env).__name__}")
        self._env = base

    def read(self) -> dict[str, Any]:
        """The truth at the time of the current observation.

        Returns
        -------
        dict
            ``z`` (bristle deflection [m]), ``F_f`` (friction force [N]), ``friction`` (the
            current, drifted ``Fc, Fs, vs, sigma0, sigma1, sigma2`` [SI]) and ``F_L`` (the true
            load force [N], without the load cell's noise and offset).
        """
        info = self._env.truth()  # the simulator's SI truth (what the env puts in info)
        return {"z": info["z"], "F_f": info["F_f"], "friction": info["friction"], "F_L": info["F_L"]}


@dataclass
class OracleState:
    """Internal state of one loop: the previous desired pressure [Pa] (``None`` at the first step)."""

    p_d_prev: float | None = None


class OracleController(Controller):
    """Adaptive-law structure with the true LuGre friction cancelled (privileged, never ranked).

    Parameters
    ----------
    env : gymnasium.Env
        A single DHC environment (the oracle needs its :class:`FrictionTruth`).
    gains : AdaptiveGains, optional
        ``k``, ``ks`` and ``lambda_p`` are used. Default: the gains the adaptive law picks for the
        catalogue the oracle is told (:func:`~dhc_bench.agents.adaptive.default_gains`: the paper's
        design on the v0 catalogue, :data:`~dhc_bench.agents.adaptive.V1_GAINS` on v1). Pass
        ``AdaptiveGains()`` to reproduce the entries scored before this default (v0 gains on v1).
    mode : {"model", "force"}
        ``"force"`` (default): the simulator's friction force at the observation; ``"model"``: the
        LuGre force from the true ``z`` and parameters at the measured velocity.
    """

    name = "oracle"
    #: A privileged controller: shown as a reference row, never ranked.
    privileged: bool = True

    def __init__(self, env: gym.Env, gains: AdaptiveGains | None = None, mode: str = "force") -> None:
        super().__init__(env)
        if mode not in ("model", "force"):
            raise ValueError(f"mode must be 'model' or 'force', got {mode!r}")
        self.truth = FrictionTruth(env)
        self.gains = gains or default_gains(self.model)
        self.mode = mode
        self.knowledge = "nominal hydraulic model; PRIVILEGED: the true friction state and drifted parameters"
        c = self.model.cylinder
        self._cv = c.V0 / c.beta
        self._den = c.kq * c.k1 * c.k4
        self._kx = c.kq * c.k1 * c.k2

    def _new_state(self) -> OracleState:
        return OracleState()

    def friction_force(self, v: float) -> float:
        """The true friction force [N] at the measured velocity ``v`` [m/s] (or the simulator's, ``mode="force"``).

        Parameters
        ----------
        v : float
            Measured piston velocity [m/s] (unused with ``mode="force"``).

        Returns
        -------
        float
            ``mode="model"``: the LuGre force ``sigma0 z + sigma1 dz/dt + sigma2 v`` [N] of the true
            (drifted) parameters and bristle state at ``v``; ``mode="force"``: the simulator's
            friction force at the observation [N].
        """
        tr = self.truth.read()
        if self.mode == "force":
            return float(tr["F_f"])
        f, z = tr["friction"], tr["z"]
        gnum = stribeck(v, f["Fc"], f["Fs"], f["vs"])
        a = abs(v) * f["sigma0"] / gnum if gnum > 0 else 0.0
        return f["sigma0"] * z + f["sigma1"] * (v - a * z) + f["sigma2"] * v

    def _control(self, st: OracleState, s: Signals) -> float:
        g, c = self.gains, self.model.cylinder
        v = s.v
        e2 = v - s.v_ref - g.k * s.error
        f_d = c.m * (s.a_ref - g.k * (v - s.v_ref)) + self.friction_force(v) + s.F_L - g.ks * e2
        p_d = f_d / c.A
        dp_d = 0.0 if st.p_d_prev is None else (p_d - st.p_d_prev) / self.model.dt
        st.p_d_prev = p_d
        return (self._cv * (dp_d - g.lambda_p * (s.p - p_d)) + c.Kce * s.p + c.A * v + self._kx * s.x) / self._den

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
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
        check_single_observation(observation, "the oracle")
        return super().predict(observation, state, episode_start, deterministic)

    def describe(self) -> dict[str, Any]:
        """Gains, mode and knowledge, for results and the leaderboard."""
        return {
            "name": self.name,
            "gains": {"k": self.gains.k, "ks": self.gains.ks, "lambda_p": self.gains.lambda_p},
            "mode": self.mode,
            "observes": ["error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L"],
            "privileged": ["z", "F_f", "friction"],
            "knows": "nominal hydraulic model; PRIVILEGED: the true friction force and drifted LuGre parameters",
            "told": self.knowledge,
        }
