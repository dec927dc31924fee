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

    :param env_id: the Gymnasium ID.
    :param env_kwargs: the keyword arguments the env was made with.
    :param seed: the reset seed.
    :param infos: the ``info`` dict of the reset, then of every step (SI truth, t = 0, dt, ...).
    :param total_reward: sum of rewards.
    :param terminated: whether the episode ended on the safe-range check.
    :param termination_reason: ``info["termination_reason"]`` if terminated, else ``""``.
    :param extras: per-step values recorded by the ``record`` callback (e.g. estimates), one per
        decision: ``extras[k]`` belongs to the sample ``infos[k]`` the decision was made on.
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
        """One ``info`` entry over the episode, as a float array."""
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

    :param agent: an object with SB3's ``predict``, or a factory called with the env (so that
        controllers are built from the env they control).
    :param env_id: registered ID, e.g. ``"DHC-Step-v0"``.
    :param seed: seed of ``reset``.
    :param env_kwargs: env options (drift, parameters, noise, ...).
    :param record: optional callback run after every ``predict``; its values are stacked into
        :attr:`Episode.extras` (e.g. ``lambda c: c.estimates``).
    :param max_steps: stop after this many steps (default: the registration's time limit).
    :return: the :class:`Episode`.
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
