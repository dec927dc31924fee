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

The tracking reward weighs every cell by its absolute error, while safety rule v2 and the board
compare ratios to the base cell by cell: a residual that trades a micrometre on a cell where the
base errs by 10 um for 0.1 um on a cell where it errs by 0.05 um gains reward and fails the rule
(docs/learned_agents.md, section 13). :class:`LogCostReward` replaces the reward of decision ``j``
by the decrease of the log of the episode's cost so far,

.. math:: r'_j = -\ln\frac{F + S_j}{F + S_{j-1}},\qquad S_j = \sum_{i \le j} c_i,\quad c_i = -r_i \ge 0,

so that an episode's return telescopes to ``-ln((F + S_T) / F)``: its log-cost, whose difference
to the base's is the per-cell log ratio the rule and the score read (the base's term does not
depend on the policy). ``c_i`` is the shaped cost of the decision (tracking error in the env's
units of 10 um per step, the action term, the prices above, the termination penalty), and ``F``
the floor, given in m s of IAE (the score's floor is 1e-7 m s) and turned into reward units
with the env's period: ``F = floor / (dt * 1e-5)``.

The log-cost weighs the first decisions of an episode most (``1 / (F + S)`` falls as the
episode's cost grows), and was measured to do harm (docs/learned_agents.md, section 13).
:class:`RelativeCostReward` instead divides every reward of an episode by one number, the cost
``C_b`` of the same episode under the base alone (a twin env draws the same episode and runs it
with the base to its end, at each reset: ``ResidualVecEnv``'s ``twin``):

.. math:: r'_j = \frac{r_j}{F + C_b},\qquad \sum_j r'_j = -\frac{C}{F + C_b},

so an episode's return is minus its cost relative to the base's on the same episode, the first
order of the per-cell log ratio, with weights the policy cannot change.

All four are training choices only: the deployed agent's actions do not depend on them. They
wrap the training ``VecEnv`` (SB3's DummyVecEnv or the native residual vector env) below
``VecNormalize``, from ``residual.action_penalty`` and ``residual.rate_penalty`` of the run
configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from dhc_env.core import REWARD_ERROR_SCALE

__all__ = ["LogCostReward", "RelativeCostReward", "ResidualPenalty"]


def _check_price(name: str, value: float) -> float:
    if not (np.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def _floor_units(venv: VecEnv, name: str, floor: float) -> float:
    """The floor ``F`` [m s of IAE] in the env's reward units (10 um per step at its period ``dt``), checked."""
    if not (np.isfinite(floor) and floor > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 [m s], got {floor!r}")
    return float(floor) / (float(venv.get_attr("dt")[0]) * REWARD_ERROR_SCALE)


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


class LogCostReward(VecEnvWrapper):
    r"""Each sub-env's reward as the decrease of the log of its episode's cost so far (see the module's Notes).

    The reward of decision ``j`` becomes ``-ln((F + S_j) / (F + S_{j-1}))`` with ``S_j`` the sum of
    ``-r_i`` (clipped at 0) over the episode's decisions ``i <= j``; ``S`` starts from 0 at each
    episode. An episode's return is ``-ln(1 + S_T / F)``.

    Parameters
    ----------
    venv : VecEnv
        The training env (its rewards are costs <= 0: the env's tracking reward, after any
        :class:`ResidualPenalty`); its ``dt`` attribute is the control period [s].
    floor : float
        ``F`` [m s of IAE], > 0 and finite (1e-7, the score's floor, is the documented choice).
    """

    def __init__(self, venv: VecEnv, floor: float) -> None:
        super().__init__(venv)
        #: ``F`` in the env's reward units (10 um per step at a period of ``dt``).
        self.floor_units = _floor_units(venv, "log_cost_floor", floor)
        self.floor = float(floor)
        self._cost = np.zeros(self.num_envs)

    def step_async(self, actions: np.ndarray) -> None:
        """Pass the actions on (implements ``VecEnv.step_async``)."""
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        """The wrapped step, each reward the decrease of ``ln(F + S)``; an ended episode's ``S`` restarts at 0."""
        obs, rewards, dones, infos = self.venv.step_wait()
        before = self.floor_units + self._cost
        self._cost = self._cost + np.maximum(-np.asarray(rewards, dtype=np.float64), 0.0)
        shaped = -np.log((self.floor_units + self._cost) / before)
        self._cost[np.asarray(dones, dtype=bool)] = 0.0
        return obs, shaped.astype(np.float32), dones, infos

    def reset(self) -> Any:
        """Reset the wrapped env; every sub-env's cost restarts at 0."""
        self._cost = np.zeros(self.num_envs)
        return self.venv.reset()


class RelativeCostReward(VecEnvWrapper):
    r"""Each reward of an episode divided by ``F`` plus the same episode's cost under the base alone.

    The reward of decision ``j`` becomes ``r_j / (F + C_b)``, with ``C_b`` the base's cost of the
    episode that decision belongs to (``base_episode_cost`` of the native residual env, read before
    the step, so an episode's last decision is weighed by its own episode). An episode's return is
    ``-C / (F + C_b)``: 1 for a residual that is its base, less for a better one.

    Parameters
    ----------
    venv : VecEnv
        The training env over a ``ResidualVecEnv`` built with a twin (``make_residual_vec_env(...,
        twin=True)``), possibly wrapped (:class:`ResidualPenalty`, ``VecMonitor``); its ``dt``
        attribute is the control period [s].
    floor : float
        ``F`` [m s of IAE], > 0 and finite, turned into reward units as :class:`LogCostReward` does.

    Raises
    ------
    ValueError
        If ``floor`` is not a finite number > 0, or ``venv`` has no twin.
    """

    def __init__(self, venv: VecEnv, floor: float) -> None:
        super().__init__(venv)
        #: ``F`` in the env's reward units (10 um per step at a period of ``dt``).
        self.floor_units = _floor_units(venv, "relative_cost_floor", floor)
        self.floor = float(floor)
        try:
            has_twin = bool(venv.get_attr("has_twin")[0])
        except AttributeError:
            has_twin = False
        if not has_twin:
            raise ValueError(
                "relative_cost_floor needs the native residual env with a twin (vec: native; "
                "make_residual_vec_env(..., twin=True)), which runs each episode under the base alone"
            )
        self._weight = np.ones(self.num_envs)

    def _weights(self) -> np.ndarray:
        cost = np.asarray(self.venv.get_attr("base_episode_cost")[0], dtype=np.float64)
        return 1.0 / (self.floor_units + cost)

    def step_async(self, actions: np.ndarray) -> None:
        """Read the running episodes' weights, then pass the actions on (implements ``VecEnv.step_async``)."""
        self._weight = self._weights()
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        """The wrapped step, each reward divided by ``F`` plus its episode's base cost."""
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, (np.asarray(rewards, dtype=np.float64) * self._weight).astype(np.float32), dones, infos

    def reset(self) -> Any:
        """Reset the wrapped env (the twin runs the new episodes under the base)."""
        return self.venv.reset()
