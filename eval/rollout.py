"""Run one agent for one episode and keep the SI truth of every step."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import dhc_env  # noqa: F401  (registers the IDs)
from dhc_bench.agents.base import Agent

__all__ = ["Episode", "rollout"]


@dataclass
class Episode:
    """One episode's record.

    Attributes
    ----------
    env_id : str
        The Gymnasium ID.
    env_kwargs : dict
        The keyword arguments the env was made with.
    seed : int
        The reset seed.
    infos : list of dict
        The ``info`` dict of the reset, then of every step (SI truth, t = 0, dt, ...).
    total_reward : float
        Sum of rewards.
    terminated : bool
        Whether the episode ended on the safe-range check.
    termination_reason : str
        ``info["termination_reason"]`` if terminated, else ``""``.
    extras : dict of str to numpy.ndarray
        Per-step values recorded by the ``record`` callback (e.g. estimates), one per decision:
        ``extras[k]`` belongs to the sample ``infos[k]`` the decision was made on.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    seed: int
    infos: list[dict[str, Any]]
    total_reward: float
    terminated: bool
    termination_reason: str = ""
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def column(self, key: str) -> np.ndarray:
        """One ``info`` entry over the episode, as a float array.

        Parameters
        ----------
        key : str
            A key of the env's info dict (``"x"``, ``"F_f"``, ...; SI units).

        Returns
        -------
        numpy.ndarray
            Its value at every step, shape ``(steps,)``, float64.

        Raises
        ------
        KeyError
            When a step's info has no ``key``.
        """
        return np.array([i[key] for i in self.infos], dtype=float)


def rollout(
    agent: Agent | Callable[[gym.Env], Agent],
    env_id: str,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    record: Callable[[Agent], Mapping[str, float]] | None = None,
    max_steps: int | None = None,
) -> Episode:
    """Run ``agent`` on a fresh ``gym.make(env_id, **env_kwargs)`` for one episode.

    Parameters
    ----------
    agent : Agent or callable
        An object with SB3's ``predict``, or a factory called with the env (so that controllers
        are built from the env they control).
    env_id : str
        Registered ID, e.g. ``"DHC-Step-v0"``.
    seed : int
        Seed of ``reset``.
    env_kwargs : mapping, optional
        Env options (drift, parameters, noise, ...).
    record : callable, optional
        Callback run after every ``predict``; its values are stacked into :attr:`Episode.extras`
        (e.g. ``lambda c: c.estimates``).
    max_steps : int, optional
        Stop after this many steps (default: the registration's time limit).

    Returns
    -------
    Episode
        The episode's record (SI truth per sample).
    """
    kwargs = dict(env_kwargs or {})
    env = gym.make(env_id, **kwargs)
    is_factory = isinstance(agent, type) or not hasattr(agent, "predict")
    policy: Agent = agent(env) if is_factory else agent  # type: ignore[operator, assignment]
    obs, info0 = env.reset(seed=seed)
    infos: list[dict[str, Any]] = [info0]
    rec: dict[str, list[float]] = {}
    total, terminated, reason = 0.0, False, ""
    start = True
    k = 0
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]), deterministic=True)
        start = False
        if record is not None:
            for name, val in record(policy).items():
                rec.setdefault(name, []).append(float(val))
        obs, reward, terminated, truncated, info = env.step(action)
        infos.append(info)
        total += float(reward)
        k += 1
        if terminated or truncated or (max_steps is not None and k >= max_steps):
            reason = info.get("termination_reason", "") if terminated else ""
            break
    env.close()
    return Episode(
        env_id, kwargs, seed, infos, total, bool(terminated), reason, {k: np.array(v) for k, v in rec.items()}
    )
