"""Stable-Baselines3 adapter of the native vector env (importing this module imports Stable-Baselines3).

:class:`SB3VecEnv` presents a :class:`~dhc_env.vector.DHCVectorEnv` as an SB3
:class:`~stable_baselines3.common.vec_env.VecEnv`: every SB3 algorithm trains on all ``N``
cylinders stepped by one kernel call, instead of ``N`` Python envs in a ``DummyVecEnv``. It follows
``DummyVecEnv``'s conventions exactly: an ended sub-env is reset in the same step, its last
observation goes to ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]`` says whether
the time limit (and not a termination) ended it, rewards are float32, and ``reset()`` uses the
seeds of :meth:`~stable_baselines3.common.vec_env.VecEnv.seed` once (sub-env ``i`` gets ``seed + i``).
Sub-env ``i`` therefore behaves as sub-env ``i`` of ``DummyVecEnv([lambda: gym.make(ID)] * N)``.

``dhc_env`` itself never imports this module; ``import dhc_env.sb3`` (or :func:`make_sb3_vec_env`)
when Stable-Baselines3 is wanted.

Examples
--------
>>> import torch
>>> torch.set_num_threads(1)
>>> from stable_baselines3 import PPO
>>> from dhc_env.sb3 import make_sb3_vec_env
>>> venv = make_sb3_vec_env("DHC-Step-v0", n_envs=4, seed=0)
>>> model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0).learn(64)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .vector import DHCVectorEnv, reset_sub_envs

__all__ = ["SB3VecEnv", "make_sb3_vec_env"]


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a :class:`~dhc_env.vector.DHCVectorEnv` (see the module docstring).

    It drives the vector env through its adapter API only: :meth:`~dhc_env.vector.DHCVectorEnv.step_arrays`,
    :meth:`~dhc_env.vector.DHCVectorEnv.reset_rows` and :meth:`~dhc_env.vector.DHCVectorEnv.infos_list`.

    Parameters
    ----------
    venv : DHCVectorEnv
        The vector env; its ``autoreset_mode`` does not matter (this adapter resets ended sub-envs
        itself, as SB3 expects) and its time limit applies.

    Raises
    ------
    TypeError
        If ``venv`` is not a :class:`~dhc_env.vector.DHCVectorEnv`.
    """

    def __init__(self, venv: DHCVectorEnv) -> None:
        if not isinstance(venv, DHCVectorEnv):
            raise TypeError(f"venv must be a DHCVectorEnv, got {type(venv).__name__}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:
        """The vector env's spec (set by ``gym.make_vec``)."""
        return self.venv.spec

    # ----- VecEnv API ---------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        """Reset every sub-env (with the seeds and options set since the last reset, once)."""
        obs, self.reset_infos = reset_sub_envs(self.venv, self._seeds, self._options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions, shape ``(num_envs, 1)``, for :meth:`step_wait` (implements ``VecEnv.step_async``)."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every sub-env; reset the ended ones (``DummyVecEnv``'s conventions)."""
        venv = self.venv
        obs, reward, terminated, truncated = venv.step_arrays(self._actions)
        rewards = reward.astype(np.float32)
        dones = terminated | truncated
        infos = venv.infos_list()
        for info, trunc in zip(infos, (truncated & ~terminated).tolist(), strict=True):
            info["TimeLimit.truncated"] = trunc
        if dones.any():
            rows = np.flatnonzero(dones)
            for i in rows:
                infos[i]["terminal_observation"] = obs[i].copy()
            obs[rows] = venv.reset_rows(rows)
            for i, info in zip(rows, venv.infos_list(rows), strict=True):
                self.reset_infos[i] = info
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute (shared by every sub-env), once per index (implements ``VecEnv.get_attr``)."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sub-envs share their attributes: setting one is not supported (implements ``VecEnv.set_attr``)."""
        raise NotImplementedError(f"SB3VecEnv cannot set {attr_name!r}: the sub-envs share one configuration")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the vector env once (the sub-envs have no methods of their own).

        Implements ``VecEnv.env_method``.
        """
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Sub-envs are never wrapped (implements ``VecEnv.env_is_wrapped``)."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No rendering."""
        return [None for _ in range(self.num_envs)]


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    *,
    monitor: bool = True,
    **env_kwargs: Any,
) -> VecEnv:
    """A native vector env of ``env_id`` as an SB3 ``VecEnv``, the analogue of SB3's ``make_vec_env``.

    Parameters
    ----------
    env_id : str
        A registered DHC environment ID (e.g. ``"DHC-Step-v0"``).
    n_envs : int
        Number of sub-envs.
    seed : int, optional
        Seed of the first reset (sub-env ``i`` gets ``seed + i``); ``None`` for entropy.
    monitor : bool
        Wrap in SB3's ``VecMonitor`` (episode returns and lengths in ``info["episode"]``, as
        ``make_vec_env``'s per-env ``Monitor`` gives them).
    **env_kwargs
        Keyword arguments of :class:`~dhc_env.vector.DHCVectorEnv` (``max_episode_steps``, task
        options, ...).

    Returns
    -------
    VecEnv
        The adapter, in a ``VecMonitor`` if ``monitor``.
    """
    import dhc_env  # noqa: F401  (registers the IDs)

    venv = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **env_kwargs,
    )
    sb3 = SB3VecEnv(venv.unwrapped)  # type: ignore[arg-type]  # the vector entry point is a DHCVectorEnv
    if seed is not None:
        sb3.seed(seed)
    return VecMonitor(sb3) if monitor else sb3
