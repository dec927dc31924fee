"""The controller protocol shared by fixed controllers and trained agents.

Every agent of the benchmark answers Stable-Baselines3's call::

    action, state = agent.predict(obs, state=None, episode_start=None, deterministic=True)

so that one harness (SB3's ``evaluate_policy`` or :mod:`eval`) scores PID, adaptive law and
learned agents alike. :class:`Controller` implements that call for model-based controllers that
keep an internal state (integrators, observers, estimates): it accepts a single observation
``(8,)`` or a batch ``(n, 8)`` (one internal state per row, as with a vector env), resets a row's
state where ``episode_start`` is true, and otherwise carries it over from the previous call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from dhc_env import ACTION_SCALE, OBS_NAMES, OBS_SCALES, CylinderParams, DHCEnv, LuGreParams

__all__ = ["Agent", "Controller", "PlantModel", "Signals", "as_obs_batch", "episode_starts", "plant_model"]


@runtime_checkable
class Agent(Protocol):
    """Anything the evaluation harness can score: SB3's ``predict`` signature."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Return the action for ``observation`` and the (recurrent) state."""
        ...


@dataclass(frozen=True)
class PlantModel:
    """What a model-based controller is told: the nominal parameters and the env's constants.

    :param cylinder: nominal cylinder parameters.
    :param friction: nominal LuGre parameters (never the drifted ones).
    :param dt: control period [s].
    :param action_scale: controller output u at action +1.
    """

    cylinder: CylinderParams
    friction: LuGreParams
    dt: float
    action_scale: float = ACTION_SCALE


def plant_model(source: gym.Env | DHCEnv | PlantModel) -> PlantModel:
    """The nominal model of an env (through any wrappers), or ``source`` itself if already a model."""
    if isinstance(source, PlantModel):
        return source
    env = source.unwrapped if isinstance(source, gym.Env) else source
    if not isinstance(env, DHCEnv):
        raise TypeError(f"expected a DHC environment or a PlantModel, got {type(env).__name__}")
    return PlantModel(env.cylinder, env.friction, env.dt)


@dataclass
class Signals:
    """One observation in SI units (unscaled with :data:`dhc_env.OBS_SCALES`)."""

    error: float  # x_ref - x [m]
    x_ref: float  # [m]
    v_ref: float  # [m/s]
    a_ref: float  # [m/s^2]
    x: float  # [m]
    v: float  # [m/s]
    p: float  # [Pa]
    F_L: float  # [N]

    @classmethod
    def from_obs(cls, row: np.ndarray) -> Signals:
        """Unscale one observation row."""
        vals = (np.asarray(row, dtype=np.float64) * OBS_SCALES).tolist()
        return cls(*vals)


assert tuple(Signals.__dataclass_fields__) == OBS_NAMES


def as_obs_batch(observation: np.ndarray, dim: int = len(OBS_NAMES)) -> tuple[np.ndarray, bool]:
    """View one observation ``(dim,)`` or a batch ``(n, dim)`` as rows; also say whether it was single.

    :raises ValueError: for any other shape.
    """
    obs = np.asarray(observation)
    single = obs.ndim == 1
    rows = obs.reshape(1, -1) if single else obs
    if rows.ndim != 2 or rows.shape[1] != dim:
        raise ValueError(f"observation must have shape ({dim},) or (n, {dim}), got {obs.shape}")
    return rows, single


def episode_starts(episode_start: np.ndarray | bool | None, n: int) -> np.ndarray:
    """SB3's ``episode_start`` (None, a flag or per-row flags) as ``n`` booleans."""
    if episode_start is None:
        return np.zeros(n, dtype=bool)
    return np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)).copy()


class Controller:
    """Base class of the model-based controllers: SB3's ``predict`` over per-row internal states.

    Subclasses implement :meth:`_new_state` (the internal state at the start of an episode) and
    :meth:`_control` (the controller output u for one row). Actions are ``u / action_scale``,
    clipped to [-1, 1]; :attr:`saturated_steps` counts the calls where clipping was needed.

    :param env: the environment (through any wrappers) or a :class:`PlantModel`.
    """

    #: Name used in results and the leaderboard.
    name: str = "controller"

    def __init__(self, env: gym.Env | PlantModel) -> None:
        self.model = plant_model(env)
        self._states: list[Any] = []
        self.saturated_steps = 0

    def reset(self) -> None:
        """Forget all internal states (the next call starts fresh episodes)."""
        self._states = []

    def _new_state(self) -> Any:
        raise NotImplementedError

    def _control(self, state: Any, s: Signals) -> float:
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | bool | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action for one observation ``(8,)`` or a batch ``(n, 8)``; SB3's signature.

        :param observation: observation(s) of a DHC env.
        :param state: unused (the internal state lives in the controller); returned as ``None``.
        :param episode_start: per-row flags; a true flag resets that row's internal state.
        :param deterministic: unused (the controllers are deterministic).
        :return: ``(action, None)``, action of shape ``(1,)`` or ``(n, 1)``, float32.
        """
        obs = np.asarray(observation)
        single = obs.ndim == 1
        rows = obs.reshape(1, -1) if single else obs
        if rows.ndim != 2 or rows.shape[1] != len(OBS_NAMES):
            raise ValueError(
                f"observation must have shape ({len(OBS_NAMES)},) or (n, {len(OBS_NAMES)}), got {obs.shape}"
            )
        n = rows.shape[0]
        if len(self._states) != n:
            self._states = [self._new_state() for _ in range(n)]
        if episode_start is not None:
            starts = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,))
            for i in np.flatnonzero(starts):
                self._states[i] = self._new_state()
        out = np.empty((n, 1), dtype=np.float32)
        scale = self.model.action_scale
        for i in range(n):
            a = self._control(self._states[i], Signals.from_obs(rows[i])) / scale
            if a > 1.0 or a < -1.0:
                self.saturated_steps += 1
                a = 1.0 if a > 1.0 else -1.0
            out[i, 0] = a
        return (out[0] if single else out), None
