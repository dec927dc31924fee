r"""Reward shaping of residual training: a price on the residual's authority.

A residual agent trained on the tracking reward alone uses its authority wherever that lowers the
training error, however little. Where the base already tracks to a fraction of a micrometre (the
adaptive law) the residual then adds more error than it removes on other references and plants.
:class:`ResidualPenalty` charges every env step the residual is held

.. math:: r'_k = r_k - c \, a_{res}^2 ,\qquad a_{res} \in [-1, 1],

so that a residual at full authority must lower the tracking cost by ``c`` per step (in the env's
reward units, ``-|e|`` in units of 10 um per step) before it pays; ``c = 0`` is no shaping.
(Residual policy learning regularizes toward the base in the same spirit: Silver et al. 2018.)
The penalty is a training choice only: the deployed agent's actions do not depend on it.

It wraps the training ``VecEnv`` (SB3's DummyVecEnv or the native residual vector env) below
``VecNormalize``, from ``residual.action_penalty`` of the run configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["ResidualPenalty"]


class ResidualPenalty(VecEnvWrapper):
    """Subtract ``penalty * a_res**2`` per env step the residual is held from each sub-env's reward.

    Parameters
    ----------
    venv : VecEnv
        The residual training env (actions are residuals in [-1, 1]; larger are clipped, as the env does).
    penalty : float
        ``c`` >= 0 [reward units per env step at a full residual].
    decision_period : int
        Env steps a residual is held (the reward of one agent step sums that many env steps); a
        sub-env whose episode ends inside the hold reports its steps in ``info["env_steps"]``.
    """

    def __init__(self, venv: VecEnv, penalty: float, decision_period: int = 1) -> None:
        super().__init__(venv)
        if not (np.isfinite(penalty) and penalty >= 0.0):
            raise ValueError(f"action_penalty must be a finite number >= 0, got {penalty!r}")
        self.penalty = float(penalty)
        self.decision_period = int(decision_period)
        self._cost = np.zeros(self.num_envs)

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the residuals' cost, then pass the actions on (implements ``VecEnv.step_async``)."""
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1), -1.0, 1.0)
        self._cost = self.penalty * np.sum(a * a, axis=1)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        """The wrapped step, with each reward lowered by the held residual's cost."""
        obs, rewards, dones, infos = self.venv.step_wait()
        steps = np.array([float(info.get("env_steps", self.decision_period)) for info in infos])
        return obs, np.asarray(rewards, dtype=np.float64) - self._cost * steps, dones, infos

    def reset(self) -> Any:
        """Reset the wrapped env."""
        return self.venv.reset()
