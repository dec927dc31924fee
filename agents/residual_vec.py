"""The vector form of the residual task: :class:`ResidualVecEnv` and :func:`make_residual_vec_env`.

:class:`ResidualVecEnv` is :class:`~dhc_bench.agents.residual.ResidualWrapper` on ``N``
cylinders for training: one Stable-Baselines3 ``VecEnv`` over the native
:class:`~dhc_env.vector.DHCVectorEnv`, with the base called once per step on the whole batch. This
module imports Stable-Baselines3 (its ``VecEnv``); :mod:`dhc_bench.agents.residual` does not import it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from dhc_env import OBS_NAMES
from dhc_env.vector import DHCVectorEnv, reset_sub_envs

from .base import Agent, Controller
from .residual_spec import (
    BASE_NAMES,
    DEFAULT_SCALES,
    ObservationMemory,
    ResidualSpec,
    agent_obs,
    error_gate_factor,
    make_base,
    residual_action,
)

__all__ = ["ResidualVecEnv", "base_rows", "make_residual_vec_env"]


def base_rows(base: Agent, obs: np.ndarray, rows: np.ndarray, starts: np.ndarray | None, n: int) -> np.ndarray:
    """The base's actions ``(len(rows), 1)`` for ``rows`` of a batch of ``n``, advancing only their states.

    Parameters
    ----------
    base : Agent
        The base; a :class:`~dhc_bench.agents.base.Controller` when ``rows`` is a strict subset
        (:meth:`~dhc_bench.agents.base.Controller.predict_rows`).
    obs : numpy.ndarray
        Observations of the rows, ``(len(rows), 8)``.
    rows : numpy.ndarray
        Their indices in the batch.
    starts : numpy.ndarray or None
        Per-row episode starts.
    n : int
        Size of the batch.

    Returns
    -------
    numpy.ndarray
        ``(len(rows), 1)`` float32.
    """
    if isinstance(base, Controller):
        return base.predict_rows(obs, rows, n, starts)
    if len(rows) != n:
        raise TypeError(f"a vectorized residual env needs a Controller base, got {type(base).__name__}")
    a, _ = base.predict(obs, episode_start=starts, deterministic=True)
    return np.asarray(a, dtype=np.float32).reshape(n, 1)


class ResidualVecEnv(VecEnv):
    r"""The residual task of :class:`~dhc_bench.agents.residual.ResidualWrapper` on ``N`` native cylinders, for SB3.

    Sub-env ``i`` behaves exactly (observations, rewards, dones, terminal observations) as
    sub-env ``i`` of ``DummyVecEnv([lambda: ResidualWrapper(gym.make(ID, **kw), ...)] * N)``
    with the same seeds and actions: the residual is held for ``decision_period`` env steps,
    the base acts at every one of them (called once per step on all running sub-envs, with
    per-row ``episode_start``), rewards are summed, a sub-env whose episode ends inside the
    period stops there (the others go on) and is reset at the end of the agent step, its last
    observation in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]``
    telling whether the time limit ended it (``DummyVecEnv``'s conventions). ``reset()``
    uses the seeds of :meth:`seed` once (sub-env ``i`` gets ``seed + i``). The delay-aware
    options (``action_history``, ``frame_stack``) keep their state per sub-env, refilled at each
    sub-env's reset (:class:`~dhc_bench.agents.residual_spec.ObservationMemory`).

    Parameters
    ----------
    venv : DHCVectorEnv
        The native vector env (its ``autoreset_mode`` does not matter: this env resets the ended
        sub-envs itself); its time limit applies.
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
        A named base (:func:`make_base`), built once for the whole batch.
    scale : float or None
        Residual scale [env action units], in (0, 1]; default :data:`DEFAULT_SCALES` of the base.
    decision_period : int
        Env steps per agent step, >= 1.
    include_base_action : bool
        Append ``a_base / scale`` to the observation (needs a base).
    base_kwargs : mapping or None
        Keyword arguments of the named base.
    action_history : int
        Past applied actions observed, in [0, 50] [env steps] (:class:`ResidualSpec`).
    frame_stack : int
        Frames stacked, in [1, 16] (:class:`ResidualSpec`).
    error_gate : float
        The residual's error gate ``e_g`` [m], in [0, 1e-3] (:class:`ResidualSpec`); 0, none.
    twin : DHCVectorEnv or None
        A second native env built like ``venv`` (training only): at each sub-env's reset, the same
        row of ``twin`` draws the same episode (:meth:`~dhc_env.vector.DHCVectorEnv.copy_generators_from`)
        and runs it with the base alone (a second instance of it) to its end, and
        :attr:`base_episode_cost` holds that episode's cost, ``sum(-r)`` in reward units, for
        :class:`~dhc_bench.train.shaping.RelativeCostReward`. None: no twin (``base_episode_cost``
        stays 0).
    """

    def __init__(
        self,
        venv: DHCVectorEnv,
        base: str = "pid",
        scale: float | None = None,
        decision_period: int = 1,
        include_base_action: bool = False,
        base_kwargs: Mapping[str, Any] | None = None,
        action_history: int = 0,
        frame_stack: int = 1,
        error_gate: float = 0.0,
        twin: DHCVectorEnv | None = None,
    ) -> None:
        if not isinstance(venv, DHCVectorEnv):
            raise TypeError(f"venv must be a DHCVectorEnv, got {type(venv).__name__}")
        if twin is not None and (not isinstance(twin, DHCVectorEnv) or twin.num_envs != venv.num_envs):
            raise TypeError(f"twin must be a DHCVectorEnv of {venv.num_envs} sub-envs, got {twin!r}")
        if not isinstance(base, str) or base not in BASE_NAMES:
            raise ValueError(f"base must be one of {list(BASE_NAMES)}, got {base!r}")
        self.spec_residual = ResidualSpec(
            base,
            DEFAULT_SCALES[base] if scale is None else scale,
            decision_period,
            include_base_action,
            dict(base_kwargs or {}),
            action_history=action_history,
            frame_stack=frame_stack,
            error_gate=error_gate,
        )
        self.venv = venv
        self.base_name = base
        self.scale = self.spec_residual.scale
        self.decision_period = self.spec_residual.decision_period
        self.include_base_action = self.spec_residual.include_base_action
        self.action_history = self.spec_residual.action_history
        self.frame_stack = self.spec_residual.frame_stack
        self.error_gate = self.spec_residual.error_gate
        self.base: Agent | None = make_base(base, venv, **self.spec_residual.base_kwargs)
        n = venv.num_envs
        obs_space = spaces.Box(-np.inf, np.inf, shape=(self.spec_residual.obs_dim,), dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        super().__init__(n, obs_space, act_space)
        self._all_rows = np.arange(n)
        self._a_base = np.zeros((n, 1), dtype=np.float32)
        self._obs = np.zeros((n, len(OBS_NAMES)), dtype=np.float32)  # the observations the base acted on
        self._actions: np.ndarray | None = None
        self._memory = ObservationMemory(self.spec_residual, n)
        self.twin = twin
        self._twin_base: Agent | None = None
        if twin is not None:
            self._twin_base = make_base(base, twin, **self.spec_residual.base_kwargs)
        #: Cost ``sum(-r)`` [reward units] of each sub-env's current episode under the base alone (the twin's run).
        self.base_episode_cost = np.zeros(n)

    # ----- the twin: each episode under the base alone -------------------------------------------
    @property
    def has_twin(self) -> bool:
        """Whether a twin env runs each episode under the base alone (:attr:`base_episode_cost`)."""
        return self.twin is not None

    def _run_twin(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """Run the twin's ``rows`` (just reset, observations ``obs``) with the base to their episodes' end."""
        twin, n = self.twin, self.num_envs
        assert twin is not None and self._twin_base is not None
        if hasattr(self._twin_base, "reset") and len(rows) == n:
            self._twin_base.reset()
        active = np.zeros(n, dtype=bool)
        active[rows] = True
        cost = np.zeros(n)
        actions = np.zeros((n, 1), dtype=np.float32)
        current = np.zeros((n, len(OBS_NAMES)), dtype=np.float32)
        current[rows] = obs
        starts: np.ndarray | None = np.ones(len(rows), dtype=bool)
        while active.any():
            live = np.flatnonzero(active)
            actions[live] = base_rows(self._twin_base, current[live], live, starts, n)
            starts = None
            step_obs, reward, terminated, truncated = twin.step_arrays(actions, active)
            current[live] = step_obs[live]
            cost[live] -= reward[live]
            active &= ~(terminated | truncated)
        self.base_episode_cost[rows] = cost[rows]

    # ----- the native env (its step/reset of row subsets) -----------------------------------------

    def _base_actions(self, obs: np.ndarray, rows: np.ndarray, starts: np.ndarray | None) -> np.ndarray:
        if self.base is None:
            return np.zeros((len(rows), 1), dtype=np.float32)
        return base_rows(self.base, obs, rows, starts, self.num_envs)

    def _observation(self, obs: np.ndarray, a_base: np.ndarray, rows: np.ndarray, fresh: Any) -> np.ndarray:
        frames = agent_obs(obs, a_base if self.include_base_action else None, self.include_base_action, self.scale)
        return self._memory.observe(rows, frames, fresh)

    # ----- VecEnv API -------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset every sub-env and the base (with the seeds and options set since the last reset, once)."""
        twin_obs = None
        if self.twin is not None:
            self.twin.copy_generators_from(self.venv, self._all_rows)
            twin_obs, _ = reset_sub_envs(self.twin, self._seeds, self._options)
        obs, self.reset_infos = reset_sub_envs(self.venv, self._seeds, self._options)
        obs = np.asarray(obs, dtype=np.float32)
        if twin_obs is not None:
            self._run_twin(self._all_rows, np.asarray(twin_obs, dtype=np.float32))
        self._reset_seeds()
        self._reset_options()
        if self.base is not None and hasattr(self.base, "reset"):
            self.base.reset()
        self._a_base = self._base_actions(obs, self._all_rows, np.ones(self.num_envs, dtype=bool))
        self._obs = obs.copy()
        return self._observation(obs, self._a_base, self._all_rows, True)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the residuals, shape ``(num_envs, 1)``, for :meth:`step_wait` (implements ``VecEnv.step_async``).

        The residuals are checked (shape, finiteness) and clipped to [-1, 1] by :meth:`step_wait`.
        """
        self._actions = actions

    def step_wait(self) -> Any:
        """Hold each residual for ``decision_period`` env steps (see the class docstring)."""
        n = self.num_envs
        a = np.asarray(self._actions, dtype=np.float64)
        if a.shape != (n, 1) and a.shape != (n,):
            raise ValueError(f"actions must have shape ({n}, 1), got {a.shape}")
        a = a.reshape(n, 1)
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite (allowed range [-1, 1], clipped)")
        a_res = np.clip(a, -1.0, 1.0)
        venv = self.venv
        total = np.zeros(n, dtype=np.float64)
        active = np.ones(n, dtype=bool)
        done = np.zeros(n, dtype=bool)
        truncated_out = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        a_base_used = self._a_base.copy()
        applied = np.zeros((n, 1), dtype=np.float32)
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        obs = np.zeros((n, len(OBS_NAMES)), dtype=np.float32)
        for _ in range(self.decision_period):
            rows = self._all_rows if active.all() else np.flatnonzero(active)
            a_base_used[rows] = self._a_base[rows]
            gate = error_gate_factor(self._obs[rows], self.error_gate)
            applied[rows] = residual_action(self._a_base[rows], self.scale, a_res[rows], gate)
            step_obs, reward, terminated, truncated = venv.step_arrays(applied, None if len(rows) == n else active)
            self._memory.push_actions(rows, applied[rows])
            obs[rows] = step_obs[rows]
            self._obs[rows] = step_obs[rows]
            total[rows] += reward[rows]
            steps[rows] += 1
            self._a_base[rows] = self._base_actions(obs[rows], rows, None)
            ended = (terminated | truncated) & active
            if ended.any():
                end_rows = np.flatnonzero(ended)
                term_obs = self._observation(obs[end_rows], self._a_base[end_rows], end_rows, False)
                for j, (i, info) in enumerate(zip(end_rows, venv.infos_list(end_rows), strict=True)):
                    info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                    info["terminal_observation"] = term_obs[j]
                    infos[i] = info
                truncated_out[end_rows] = truncated[end_rows]
                done |= ended
                active &= ~ended
                if not active.any():
                    break
        if active.any():
            live = np.flatnonzero(active)
            for i, info in zip(live, venv.infos_list(live), strict=True):
                info["TimeLimit.truncated"] = False
                infos[i] = info
        for k in range(n):
            infos[k].update(
                a_base=float(a_base_used[k, 0]),
                a_res=float(a_res[k, 0]),
                a_applied=float(applied[k, 0]),
                env_steps=int(steps[k]),
            )
        if done.any():
            rows = np.flatnonzero(done)
            if self.twin is not None:
                self.twin.copy_generators_from(venv, rows)
                self._run_twin(rows, self.twin.reset_rows(rows))
            obs[rows] = venv.reset_rows(rows)
            self._obs[rows] = obs[rows]
            self._a_base[rows] = self._base_actions(obs[rows], rows, np.ones(len(rows), dtype=bool))
            for i, info in zip(rows, venv.infos_list(rows), strict=True):
                self.reset_infos[i] = info
        return self._observation(obs, self._a_base, self._all_rows, done), total.astype(np.float32), done, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The attribute of this env (residual settings) or of the vector env (shared by every sub-env).

        Implements ``VecEnv.get_attr``: ``scale``, ``decision_period``, ``include_base_action``,
        ``base``, ``action_history``, ``frame_stack``, ``error_gate``, ``base_episode_cost`` and
        ``has_twin`` are read from this env, any other name from the native vector env; the one
        value is repeated for each of ``indices`` (None: all).
        """
        own: tuple[str, ...] = ("scale", "decision_period", "include_base_action", "base", "action_history")
        own += ("frame_stack", "error_gate", "base_episode_cost", "has_twin")
        owner = self if attr_name in own else self.venv
        value = getattr(owner, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Sub-envs share their attributes: setting one is not supported (implements ``VecEnv.set_attr``).

        Raises
        ------
        NotImplementedError
            Always, naming ``attr_name``.
        """
        raise NotImplementedError(f"ResidualVecEnv cannot set {attr_name!r}: the sub-envs share one configuration")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list:
        """Call a method of the vector env once (the sub-envs have no methods of their own).

        Implements ``VecEnv.env_method``: ``method_name`` is called on the native vector env with
        ``method_args`` and ``method_kwargs``, once whatever ``indices`` selects, and its result is
        repeated for each selected sub-env.
        """
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """Sub-envs are never wrapped (implements ``VecEnv.env_is_wrapped``): False for each of ``indices``."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[None]:
        """No rendering."""
        return [None for _ in range(self.num_envs)]


def make_residual_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    base: str = "pid",
    env_kwargs: Mapping[str, Any] | None = None,
    scale: float | None = None,
    decision_period: int = 1,
    include_base_action: bool = False,
    base_kwargs: Mapping[str, Any] | None = None,
    monitor: bool = True,
    action_history: int = 0,
    frame_stack: int = 1,
    error_gate: float = 0.0,
    twin: bool = False,
) -> Any:
    """A :class:`ResidualVecEnv` of ``n_envs`` native cylinders.

    The vector analogue of :func:`~dhc_bench.agents.residual.make_residual_env`.

    Parameters
    ----------
    env_id : str
        A registered DHC ID, e.g. ``"DHC-Tracking-v1"``.
    n_envs : int
        Number of sub-envs.
    seed : int, optional
        Seed of the first reset (sub-env ``i`` gets ``seed + i``, as SB3's ``make_vec_env``).
    base, scale, decision_period, include_base_action, base_kwargs, action_history, frame_stack, error_gate
        As in :class:`~dhc_bench.agents.residual.ResidualWrapper` (a named base only).
    env_kwargs : mapping, optional
        Keyword arguments of the env (``drift``, ``delay``, ...), as given to ``gym.make``.
    monitor : bool
        Wrap in SB3's ``VecMonitor`` (episode returns and lengths, as ``make_vec_env``'s ``Monitor``).
    twin : bool
        Build a twin env that runs each episode with the base alone (``ResidualVecEnv``'s ``twin``;
        training only).

    Returns
    -------
    stable_baselines3.common.vec_env.VecEnv
        The env (``VecMonitor(ResidualVecEnv)`` by default).
    """
    from gymnasium.vector import AutoresetMode

    import dhc_env  # noqa: F401  (registers the IDs)

    def native() -> DHCVectorEnv:
        venv = gym.make_vec(
            env_id,
            num_envs=n_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.DISABLED,
            **dict(env_kwargs or {}),
        )
        return cast(DHCVectorEnv, venv.unwrapped)  # ResidualVecEnv checks it

    env = ResidualVecEnv(
        native(),
        base,
        scale,
        decision_period,
        include_base_action,
        base_kwargs,
        action_history,
        frame_stack,
        error_gate,
        twin=native() if twin else None,
    )
    if seed is not None:
        env.seed(seed)
    return VecMonitor(env) if monitor else env
