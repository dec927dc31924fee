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

from dhc_env import ACTION_SCALE, OBS_NAMES, OBS_SCALES, DHCEnv, DHCVectorEnv, PlantModel

__all__ = [
    "Agent",
    "Controller",
    "PlantModel",
    "Signals",
    "actual_model",
    "as_obs_batch",
    "episode_starts",
    "plant_model",
]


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
        """Return the action for ``observation`` and the (recurrent) state.

        Parameters
        ----------
        observation : numpy.ndarray
            One observation of a DHC env, shape ``(8,)``, or a batch ``(n, 8)`` (scaled as
            :data:`dhc_env.OBS_SCALES` says).
        state : Any
            The recurrent state returned by the previous call (None for a stateless policy, or at
            the first call).
        episode_start : numpy.ndarray, optional
            Per-row flags, shape ``(n,)``: true where an episode starts at this observation.
        deterministic : bool
            Whether to return the deterministic action (a stochastic policy's mode). Default True.

        Returns
        -------
        tuple
            ``(action, state)``: the action in [-1, 1], shape ``(1,)`` or ``(n, 1)``, and the next
            recurrent state.
        """
        ...


def plant_model(source: Any) -> PlantModel:
    """The nominal (catalogue) model a controller built from ``source`` is told.

    The nominal-model rule: whatever the source, a controller learns the registered task's
    catalogue model (``env.unwrapped.nominal``: the preset's cylinder and friction, the version's
    sensing and delay), never the environment's actual, mismatched or drifted parameters. A
    designer who deliberately gives a controller more knowledge passes a :class:`PlantModel`
    explicitly (e.g. :func:`actual_model`), and the controller's card says so.

    Parameters
    ----------
    source : gymnasium.Env, gymnasium.vector.VectorEnv, SB3 VecEnv or PlantModel
        A DHC environment through any wrappers, a DHC vector environment (native, or adapted to
        Stable-Baselines3), or a model.

    Returns
    -------
    PlantModel
        The nominal model.

    Raises
    ------
    TypeError
        When ``source`` is none of these.
    """
    if isinstance(source, PlantModel):
        return source
    env = _dhc_env_of(source)
    return env.nominal


def actual_model(source: Any) -> PlantModel:
    """The environment's actual plant before drift: more than the nominal rule allows, on purpose.

    For a designer who deliberately tells a controller the true (mismatched) cylinder, friction,
    sensing and delay: pass the result as the controller's ``model=`` argument; its card then
    records ``"knows": "designer-supplied model"``.

    Parameters
    ----------
    source : gymnasium.Env, gymnasium.vector.VectorEnv or SB3 VecEnv
        A DHC environment.

    Returns
    -------
    PlantModel
        The environment's own parameters (drift excluded: nothing knows the drift).
    """
    env = _dhc_env_of(source)
    return PlantModel(env.cylinder, env.friction, env.dt, ACTION_SCALE, env.sensing, env.delay[1])


def _dhc_env_of(source: Any) -> Any:
    """The :class:`~dhc_env.DHCEnv` or :class:`~dhc_env.DHCVectorEnv` under ``source``'s wrappers."""
    env = source
    for _ in range(32):  # SB3 VecEnv wrappers (.venv), the SB3 adapter (.venv), Gymnasium wrappers (.unwrapped)
        if isinstance(env, (DHCEnv, DHCVectorEnv)):
            return env
        if isinstance(env, (gym.Env, gym.vector.VectorEnv)) and env.unwrapped is not env:
            env = env.unwrapped
        elif hasattr(env, "venv"):
            env = env.venv
        else:
            break
    raise TypeError(
        f"expected a DHC environment (through wrappers), a DHC vector environment or a PlantModel, "
        f"got {type(source).__name__}"
    )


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
        """Unscale one observation row.

        Parameters
        ----------
        row : numpy.ndarray
            One observation of a DHC env, shape ``(8,)``, as the env scales it.

        Returns
        -------
        Signals
            The eight signals in SI units [m, m/s, m/s^2, Pa, N].
        """
        vals = (np.asarray(row, dtype=np.float64) * OBS_SCALES).tolist()
        return cls(*vals)


assert tuple(Signals.__dataclass_fields__) == OBS_NAMES


def as_obs_batch(observation: np.ndarray, dim: int = len(OBS_NAMES)) -> tuple[np.ndarray, bool]:
    """View one observation ``(dim,)`` or a batch ``(n, dim)`` as rows; also say whether it was single.

    Parameters
    ----------
    observation : numpy.ndarray
        One observation, shape ``(dim,)``, or a batch, shape ``(n, dim)``.
    dim : int
        Length of an observation. Default 8 (:data:`dhc_env.OBS_NAMES`).

    Returns
    -------
    tuple
        ``(rows, single)``: the observation(s) as a 2-D array ``(n, dim)`` (a view, ``n = 1`` for a
        single one) and whether ``observation`` was a single one.

    Raises
    ------
    ValueError
        For any other shape.
    """
    obs = np.asarray(observation)
    single = obs.ndim == 1
    rows = obs.reshape(1, -1) if single else obs
    if rows.ndim != 2 or rows.shape[1] != dim:
        raise ValueError(f"observation must have shape ({dim},) or (n, {dim}), got {obs.shape}")
    return rows, single


def episode_starts(episode_start: np.ndarray | bool | None, n: int) -> np.ndarray:
    """SB3's ``episode_start`` (None, a flag or per-row flags) as ``n`` booleans.

    Parameters
    ----------
    episode_start : numpy.ndarray, bool or None
        None (no episode starts), one flag for every row, or one flag per row (``n`` of them).
    n : int
        Number of rows, >= 0.

    Returns
    -------
    numpy.ndarray
        ``n`` booleans (a new array), all false for None.

    Raises
    ------
    ValueError
        When per-row flags are not ``n`` (nor one).
    """
    if episode_start is None:
        return np.zeros(n, dtype=bool)
    return np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)).copy()


class Controller:
    """Base class of the model-based controllers: SB3's ``predict`` over per-row internal states.

    Subclasses implement :meth:`_new_state` (the internal state at the start of an episode) and
    :meth:`_control` (the controller output u for one row). Actions are ``u / action_scale``,
    clipped to [-1, 1]; :attr:`saturated_steps` counts the calls where clipping was needed.

    Parameters
    ----------
    env : gymnasium.Env, vector env or PlantModel
        The environment (through any wrappers), a vector environment, or a model; the controller
        is told its nominal model (:func:`plant_model`).
    model : PlantModel, optional
        A model the designer supplies on purpose instead (e.g. :func:`actual_model`); recorded in
        :attr:`knowledge`.
    """

    #: Name used in results and the leaderboard.
    name: str = "controller"

    def __init__(self, env: Any, model: PlantModel | None = None) -> None:
        if model is not None and not isinstance(model, PlantModel):
            raise TypeError(f"model must be a PlantModel or None, got {type(model).__name__}")
        self.model = plant_model(env) if model is None else model
        #: What the controller was told: the catalogue, or a model its designer supplied.
        self.knowledge = "nominal (catalogue) model" if model is None else "designer-supplied model"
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

        Parameters
        ----------
        observation : numpy.ndarray
            Observation(s) of a DHC env.
        state : Any
            Unused (the internal state lives in the controller); returned as ``None``.
        episode_start : numpy.ndarray or bool, optional
            Per-row flags; a true flag resets that row's internal state.
        deterministic : bool
            Unused (the controllers are deterministic).

        Returns
        -------
        tuple
            ``(action, None)``, action of shape ``(1,)`` or ``(n, 1)``, float32.
        """
        rows, single = as_obs_batch(observation)
        n = rows.shape[0]
        if len(self._states) != n:
            self._states = [self._new_state() for _ in range(n)]
        if episode_start is not None:
            for j in np.flatnonzero(episode_starts(episode_start, n)):
                self._states[j] = self._new_state()
        out = np.empty((n, 1), dtype=np.float32)
        scale = self.model.action_scale
        for i in range(n):
            a = self._control(self._states[i], Signals.from_obs(rows[i])) / scale
            if a > 1.0 or a < -1.0:
                self.saturated_steps += 1
                a = 1.0 if a > 1.0 else -1.0
            out[i, 0] = a
        return (out[0] if single else out), None

    def predict_rows(
        self, observation: np.ndarray, rows: np.ndarray, n: int, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """Actions for ``rows`` of a batch of ``n`` rows, advancing only those rows' internal states.

        :meth:`predict` keeps one internal state per row of the batch it is called with, so calling
        it on a subset would restart every row; this call advances the states of ``rows`` alone (as
        one controller per env would), e.g. for a vector env where some sub-envs have ended.

        Parameters
        ----------
        observation : numpy.ndarray
            Observations of the rows, shape ``(len(rows), 8)``.
        rows : numpy.ndarray
            Indices of those rows in the batch, in ``[0, n)``.
        n : int
            Size of the whole batch.
        episode_start : numpy.ndarray, optional
            Per-row flags of ``rows``; a true flag resets that row's state.

        Returns
        -------
        numpy.ndarray
            Actions ``(len(rows), 1)``, float32.
        """
        if len(rows) == n:
            a, _ = self.predict(observation, episode_start=episode_start)
            return np.asarray(a, dtype=np.float32).reshape(n, 1)
        states = self._states if len(self._states) == n else [self._new_state() for _ in range(n)]
        self._states = [states[i] for i in rows]
        try:
            a, _ = self.predict(observation, episode_start=episode_start)
            for j, i in enumerate(rows):
                states[i] = self._states[j]
        finally:
            self._states = states
        return np.asarray(a, dtype=np.float32).reshape(len(rows), 1)
