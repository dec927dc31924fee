r"""Reward shaping of residual training: a price on the residual's authority and on its rate of change.

A residual agent trained on the tracking reward alone uses its authority wherever that lowers the
training error, however little. Where the base already tracks to a fraction of a micrometre (the
adaptive law) the residual then adds more error than it removes on other references and plants.
:class:`ResidualPenalty` charges every env step the residual is held

.. math:: r'_k = r_k - c \, a_{res}^2 ,\qquad a_{res} \in [-1, 1],

so that a residual at full authority must lower the tracking cost by ``c`` per step (in the env's
reward units, ``-|e|`` in units of 10 um per step) before it pays; ``c = 0`` is no shaping.
(Residual policy learning regularizes toward the base in the same spirit: Silver et al. 2018.)

A residual that answers the sensors' noise dithers: its action changes sign from one decision to
the next, which the tracking reward hardly sees but the valve, the velocity ripple and the
references it was not trained on do (measured in docs/learned_agents.md, section 11). The rate
price charges each decision ``j`` once

.. math:: r'_j = r_j - c_\Delta \, (a_{res,j} - a_{res,j-1})^2 ,\qquad a_{res,-1} = 0,

with the previous residual of the same episode (zero at an episode's first decision, as the
residual starts from the base); ``c_\Delta = 0`` is no shaping. It is the reward form of the
temporal smoothness term of CAPS (Mysore et al. 2021, "Regularizing action policies for smooth
control with reinforcement learning", ICRA), which puts the same squared difference of
successive actions into the policy loss.

Both prices are training choices only: the deployed agent's actions do not depend on them. They
wrap the training ``VecEnv`` (SB3's DummyVecEnv or the native residual vector env) below
``VecNormalize``, from ``residual.action_penalty`` and ``residual.rate_penalty`` of the run
configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["ResidualPenalty"]


def _check_price(name: str, value: float) -> float:
    if not (np.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class ResidualPenalty(VecEnvWrapper):
    r"""Lower each sub-env's reward by the residual's prices: its size per held env step, its change per decision.

    The reward of agent step ``j`` of a sub-env becomes
    ``r_j - penalty * a_j**2 * n_j - rate_penalty * (a_j - a_{j-1})**2``, with ``n_j`` the env
    steps held (``info["env_steps"]``), ``a`` the residual clipped to [-1, 1] and
    ``a_{-1} = 0`` at each episode's first decision (see the module's Notes).

    Parameters
    ----------
    venv : VecEnv
        The residual training env (actions are residuals in [-1, 1]; larger are clipped, as the env does).
    penalty : float
        ``c`` >= 0 [reward units per env step at a full residual].
    decision_period : int
        Env steps a residual is held (the reward of one agent step sums that many env steps); a
        sub-env whose episode ends inside the hold reports its steps in ``info["env_steps"]``.
    rate_penalty : float
        ``c_Delta`` >= 0 [reward units per decision at a unit change of the residual]; default 0.
    """

    def __init__(self, venv: VecEnv, penalty: float, decision_period: int = 1, rate_penalty: float = 0.0) -> None:
        super().__init__(venv)
        self.penalty = _check_price("action_penalty", penalty)
        self.rate_penalty = _check_price("rate_penalty", rate_penalty)
        self.decision_period = int(decision_period)
        self._cost = np.zeros(self.num_envs)
        self._rate_cost = np.zeros(self.num_envs)
        self._previous = np.zeros(self.num_envs)

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the residuals' prices, then pass the actions on (implements ``VecEnv.step_async``)."""
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1), -1.0, 1.0)
        self._cost = self.penalty * np.sum(a * a, axis=1)
        now = a[:, 0]
        self._rate_cost = self.rate_penalty * (now - self._previous) ** 2
        self._previous = now.copy()
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        """The wrapped step, with each reward lowered by its prices; an ended episode's next residual starts from 0."""
        obs, rewards, dones, infos = self.venv.step_wait()
        steps = np.array([float(info.get("env_steps", self.decision_period)) for info in infos])
        shaped = np.asarray(rewards, dtype=np.float64) - self._cost * steps - self._rate_cost
        self._previous[np.asarray(dones, dtype=bool)] = 0.0
        return obs, shaped, dones, infos

    def reset(self) -> Any:
        """Reset the wrapped env; every sub-env's previous residual is 0 again."""
        self._previous = np.zeros(self.num_envs)
        return self.venv.reset()
