r"""Residual reinforcement learning on top of a fixed controller (the base).

A residual agent keeps a base controller (PID-B, the adaptive law, or nothing) in the loop at the
env's 1 kHz and learns only a bounded correction:

.. math:: a_k = \operatorname{clip}\left(a_{base,k} + s \, a_{res,j},\ -1,\ 1\right),
          \qquad j = \lfloor k / d \rfloor

with :math:`a_{res} \in [-1, 1]` the learned residual, :math:`s` = ``scale`` (in env action units:
one action unit is ``ACTION_SCALE`` = 5e-5 of controller output u, a mechanical command of
2.9 mm of piston), and :math:`d` = ``decision_period``: the residual acts every ``d`` env steps
(``d`` ms) and is held in between, while the base runs at every step (Silver et al. 2018;
Johannink et al. 2019).

:class:`ResidualWrapper` turns a registered task into that residual task, for training;
:class:`ResidualAgent` bundles a base and a trained policy behind SB3's ``predict`` on the
*original* env's observations, so that the evaluation harness scores it like the PID.
:func:`zero_init_residual` makes an SB3 model's deterministic action exactly 0 (the agent starts
as its base).

Default scales (:data:`DEFAULT_SCALES`), from the baselines' action magnitudes on the tasks
(PID-B ~0.02-0.06, the adaptive law up to ~0.11 at the step onset, usually <= 0.06):

======================  =====  ============================================================================
base                    scale  why
======================  =====  ============================================================================
``pid``                 0.05   the residual can at most double or cancel the PID's typical output; 0.05
                               action = 143 um of piston command, ~3x the mechanical loop's friction
                               deadband (45 um, 0.016 action), enough to break stiction under +40 % drift
``adaptive``            0.005  the adaptive law already holds the tasks to ~0.01 um, and its force loop
                               turns a steady residual bias into a position error (an action bias of 1e-3
                               gives ~1 um); at 0.02 the trained residuals cost 1 % of the step score, at
                               0.005 (14 um of command) none scored below the adaptive law on any task
``pid+ff:tuned``        0.02   the strong bases already cancel the nominal static friction (median |a|
``adaptive:v1``         0.02   0.016-0.036 on the v1 tasks, like PID-B); what is left for the residual is
``adaptive:v1:tuned``   0.02   the friction drift (up to +40 % of Fc, ~0.006 action), sensing and delay:
                               0.02 (57 um of command) covers 3x that drift, and deployment may lower it
``none``                0.2    plain RL (the applied action is ``0.2 a``): covers the tracking task's
                               references (up to 2e-4 m, action 0.07) plus friction, while keeping random
                               exploration (0.57 mm at most) far from the 1 cm position limit
======================  =====  ============================================================================

These are the scales a *training* run starts from (:class:`ResidualWrapper`, ``dhc-bench train``).
A :class:`ResidualSpec` built without a scale describes an agent that already exists: on a base it
takes the base's default above, and a plain agent (base ``"none"``) gets full authority,
:data:`FULL_AUTHORITY` = 1 (its action is applied as it is), which is what an outside policy
trained directly on the env's actions expects.

:class:`ResidualVecEnv` is the vector form of :class:`ResidualWrapper` for training: one
Stable-Baselines3 ``VecEnv`` over the native :class:`~dhc_env.vector.DHCVectorEnv`, with the base
called once per step on the whole batch; it lives in :mod:`dhc_bench.agents.residual_vec` and is
built by :func:`~dhc_bench.agents.residual_vec.make_residual_vec_env`. The spec, the named
bases and the residual law itself live in :mod:`dhc_bench.agents.residual_spec`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .base import Agent, as_obs_batch, episode_starts
from .residual_spec import (
    BASE_NAMES,
    DEFAULT_SCALES,
    ENV_OBS_DIM,
    FULL_AUTHORITY,
    BaseFactory,
    ObservationMemory,
    ResidualSpec,
    agent_obs,
    check_action_history,
    check_error_gate,
    check_frame_stack,
    check_period,
    check_scale,
    error_gate_factor,
    make_base,
    residual_action,
    residual_obs_names,
    spec_default_scale,
)

__all__ = [
    "BASE_NAMES",
    "DEFAULT_SCALES",
    "FULL_AUTHORITY",
    "ResidualAgent",
    "ResidualSpec",
    "ResidualWrapper",
    "make_base",
    "make_residual_env",
    "residual_obs_names",
    "spec_default_scale",
    "zero_init_residual",
]


class ResidualWrapper(gym.Wrapper):
    r"""Turn a DHC task and a base controller into the residual task an RL agent is trained on.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: the residual :math:`a_{res}`. The env receives
    ``clip(a_base + scale * a_res, -1, 1)`` at every 1 kHz step; with base ``"none"`` it receives
    ``clip(scale * a_res, -1, 1)`` (plain RL).

    ## Observation Space
    ``Box(-inf, inf, (obs_dim,), float32)``: the env's 8 scaled signals (``dhc_env.OBS_NAMES``)
    and, with ``include_base_action=True``, ``a_base / scale`` [-] — the base's action for this
    observation in residual units (so that ``a_res = -obs[8]`` would cancel the base): 8 or 9
    entries, a *frame*. The delay-aware options (:class:`ResidualSpec`) add the frames of the
    ``frame_stack - 1`` previous decisions, then the ``action_history`` last applied actions
    over ``scale`` (the actions in flight of the env's actuation delay).

    ## Decision period
    One ``step(a_res)`` runs ``decision_period`` env steps (``decision_period`` ms) holding
    ``a_res``, with the base acting at every one of them; the reward is the **sum** of the env
    rewards over the held steps, and the step returns the last observation and ``info``. An episode
    that ends inside the period ends the step. ``info`` gains ``a_base``, ``a_res`` and
    ``a_applied`` (of the last env step) and ``env_steps`` (env steps run in this call).

    ## Base
    The base is rebuilt state-free on every ``reset`` (a named base, or the factory's agent,
    gets ``episode_start=True`` at the reset observation) and is called exactly once per env
    observation, so a stateful base (integrator, observers) sees the same sequence as in a plain
    rollout.

    Parameters
    ----------
    env : gymnasium.Env
        A DHC env, e.g. ``gym.make("DHC-Tracking-v0", drift="random")``.
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"} or callable
        A named base (:func:`make_base`) or a factory called with ``env`` that returns an object
        with SB3's ``predict``. Default ``"pid"`` (PID-B).
    scale : float or None
        Residual scale [env action units], in (0, 1]; default :data:`DEFAULT_SCALES` of the base
        (0.05 for a factory).
    decision_period : int
        Env steps per agent step, >= 1 [steps]; default 1.
    include_base_action : bool
        Append ``a_base / scale`` to the observation; default False (RPL found it helped less than
        expected). Needs a base.
    base_kwargs : dict or None
        Keyword arguments of a named base (e.g. ``{"tuning": "A"}``).
    action_history : int
        Past applied actions observed, in [0, 50] [env steps]; default 0 (:class:`ResidualSpec`).
    frame_stack : int
        Frames stacked, in [1, 16]; default 1, the current one only (:class:`ResidualSpec`).
    error_gate : float
        The residual's error gate ``e_g`` [m], in [0, 1e-3]; default 0, none (:class:`ResidualSpec`).

    Examples
    --------
    >>> import gymnasium as gym
    >>> import dhc_env
    >>> env = ResidualWrapper(gym.make("DHC-Step-v0"), base="pid", decision_period=5)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.scale
    ((8,), 0.05)
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
    >>> info["env_steps"], info["t"]
    (5, 0.005)
    """

    def __init__(
        self,
        env: gym.Env,
        base: str | BaseFactory = "pid",
        scale: float | None = None,
        decision_period: int = 1,
        include_base_action: bool = False,
        base_kwargs: Mapping[str, Any] | None = None,
        action_history: int = 0,
        frame_stack: int = 1,
        error_gate: float = 0.0,
    ) -> None:
        super().__init__(env)
        if isinstance(base, str):
            if base not in BASE_NAMES:
                raise ValueError(f"unknown base {base!r}; allowed: {list(BASE_NAMES)} or a factory called with the env")
            self.base_name: str | None = base
            default_scale = DEFAULT_SCALES[base]
        elif callable(base):
            self.base_name = None
            default_scale = DEFAULT_SCALES["pid"]
        else:
            raise ValueError(f"base must be one of {list(BASE_NAMES)} or a factory called with the env, got {base!r}")
        self.scale = check_scale(default_scale if scale is None else scale)
        self.decision_period = check_period(decision_period)
        if not isinstance(include_base_action, (bool, np.bool_)):
            raise ValueError(f"include_base_action must be a bool, got {include_base_action!r}")
        if include_base_action and base == "none":
            raise ValueError("include_base_action=True needs a base; base is 'none'")
        self.include_base_action = bool(include_base_action)
        self.base_kwargs = dict(base_kwargs or {})
        if self.base_kwargs and not isinstance(base, str):
            raise ValueError("base_kwargs are for a named base; pass a factory that builds the configured base instead")
        self.base: Agent | None = make_base(base, env, **self.base_kwargs) if isinstance(base, str) else base(env)
        if self.base is not None and not hasattr(self.base, "predict"):
            raise ValueError(f"the base factory must return an object with SB3's predict, got {self.base!r}")
        self.action_history = check_action_history(action_history)
        self.frame_stack = check_frame_stack(frame_stack)
        self.error_gate = check_error_gate(error_gate)
        if self.error_gate > 0.0 and base == "none":
            raise ValueError("error_gate > 0 needs a base (it hands the action to the base below it); base is 'none'")
        layout = ResidualSpec(
            self.base_name or "pid",
            self.scale,
            self.decision_period,
            self.include_base_action,
            action_history=self.action_history,
            frame_stack=self.frame_stack,
        )
        self._memory = ObservationMemory(layout, 1)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(layout.obs_dim,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._obs = np.zeros(ENV_OBS_DIM, dtype=np.float32)
        self._a_base = np.zeros(1, dtype=np.float32)
        self._start = True
        self._row = np.zeros(1, dtype=np.int64)

    @property
    def spec_residual(self) -> ResidualSpec:
        """The :class:`ResidualSpec` of this wrapper (a named base only)."""
        if self.base_name is None:
            raise ValueError("the residual spec needs a named base ('pid', 'adaptive' or 'none'), not a factory")
        return ResidualSpec(
            self.base_name,
            self.scale,
            self.decision_period,
            self.include_base_action,
            self.base_kwargs,
            action_history=self.action_history,
            frame_stack=self.frame_stack,
            error_gate=self.error_gate,
        )

    def _base_action(self, obs: np.ndarray) -> np.ndarray:
        if self.base is None:
            return np.zeros(1, dtype=np.float32)
        a, _ = self.base.predict(obs, episode_start=np.array([self._start]), deterministic=True)
        self._start = False
        return np.asarray(a, dtype=np.float32).reshape(1)

    def _observation(self, fresh: bool) -> np.ndarray:
        a = self._a_base.reshape(1, 1) if self.include_base_action else None
        frame = agent_obs(self._obs.reshape(1, -1), a, self.include_base_action, self.scale)
        return self._memory.observe(self._row, frame, fresh)[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Reset the env and the base; return the agent's first observation.

        Implements ``gymnasium.Wrapper.reset``: ``seed`` and ``options`` go to the wrapped env
        unchanged. The base is reset too, the delay-aware memory (``action_history``,
        ``frame_stack``) is refilled from the first observation, and the base's action for it is
        computed (the ``a_base / scale`` entry with ``include_base_action``).

        Returns
        -------
        tuple
            The agent's observation ``(obs_dim,)`` float32 (the class's Observation Space) and the
            wrapped env's ``info``.
        """
        obs, info = self.env.reset(seed=seed, options=options)
        if self.base is not None and hasattr(self.base, "reset"):
            self.base.reset()
        self._start = True
        self._obs = np.asarray(obs, dtype=np.float32)
        self._a_base = self._base_action(self._obs)
        return self._observation(fresh=True), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold the residual ``action`` for ``decision_period`` env steps; sum their rewards.

        Implements ``gymnasium.Wrapper.step`` for the residual task: ``action`` is the residual
        :math:`a_{res}`, shape ``(1,)`` (or anything that reshapes to it), clipped to [-1, 1]; the
        env receives ``clip(a_base + scale * a_res, -1, 1)`` at each held step (see the class's
        Decision period).

        Returns
        -------
        tuple
            ``(obs, reward, terminated, truncated, info)``: the agent's last observation, the sum of
            the env rewards over the steps run, the env's flags of the last step, and its ``info``
            with ``a_base``, ``a_res``, ``a_applied`` (of the last env step) and ``env_steps``.

        Raises
        ------
        ValueError
            For an action of another shape, or a non-finite one.
        """
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (1,):
            raise ValueError(f"action must have shape (1,), got {np.shape(action)}")
        if not np.isfinite(a[0]):
            raise ValueError(f"action must be finite, got {a[0]!r} (allowed range [-1, 1], clipped)")
        a_res = min(1.0, max(-1.0, float(a[0])))
        total = 0.0
        n = 0
        while True:  # decision_period >= 1 env steps (check_period)
            a_base = float(self._a_base[0])
            gate = error_gate_factor(self._obs.reshape(1, -1), self.error_gate)
            applied = residual_action([a_base], self.scale, a_res, gate).reshape(1)
            obs, reward, terminated, truncated, info = self.env.step(applied)
            self._memory.push_actions(self._row, applied.reshape(1, 1))
            n += 1
            total += float(reward)
            self._obs = np.asarray(obs, dtype=np.float32)
            self._a_base = self._base_action(self._obs)
            if terminated or truncated or n >= self.decision_period:
                break
        info = dict(info)
        info.update(a_base=a_base, a_res=a_res, a_applied=float(applied[0]), env_steps=n)
        return self._observation(fresh=False), total, bool(terminated), bool(truncated), info


def make_residual_env(
    env_id: str,
    base: str | BaseFactory = "pid",
    env_kwargs: Mapping[str, Any] | None = None,
    scale: float | None = None,
    decision_period: int = 1,
    include_base_action: bool = False,
    base_kwargs: Mapping[str, Any] | None = None,
    action_history: int = 0,
    frame_stack: int = 1,
    error_gate: float = 0.0,
) -> ResidualWrapper:
    """``ResidualWrapper(gym.make(env_id, **env_kwargs), ...)``; see :class:`ResidualWrapper`.

    Parameters
    ----------
    env_id : str
        A registered ID, e.g. ``"DHC-Tracking-v0"``.
    base, scale, decision_period, include_base_action, base_kwargs, action_history, frame_stack, error_gate
        As in :class:`ResidualWrapper`.
    env_kwargs : dict or None
        Keyword arguments of ``gym.make`` (e.g. ``{"drift": "random"}``).

    Returns
    -------
    ResidualWrapper
    """
    import dhc_env  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **dict(env_kwargs or {}))
    return ResidualWrapper(
        env, base, scale, decision_period, include_base_action, base_kwargs, action_history, frame_stack, error_gate
    )


Policy = Callable[[np.ndarray, bool], np.ndarray]


class RecurrentPolicy(Protocol):
    """A policy with a hidden state per row (e.g. :class:`~dhc_bench.agents.loading.LSTMActor`)."""

    def initial_state(self, m: int) -> tuple[np.ndarray, ...]:
        """The state of ``m`` rows at an episode start (arrays with the rows on axis 1).

        Parameters
        ----------
        m : int
            Number of rows (sub-envs) of the batch.

        Returns
        -------
        tuple of numpy.ndarray
            The recurrent state of the rows.
        """

    def step(self, obs: np.ndarray, state: tuple[np.ndarray, ...], deterministic: bool) -> tuple[Any, Any]:
        """``(actions (m, 1), next state)`` for observations ``(m, obs_dim)`` and the rows' state.

        Parameters
        ----------
        obs : numpy.ndarray
            Agent observations ``(m, obs_dim)``, float32.
        state : tuple of numpy.ndarray
            The rows' recurrent state (:meth:`initial_state` at an episode start).
        deterministic : bool
            The policy's mean action (True) or a sample.

        Returns
        -------
        tuple
            The residual actions ``(m, 1)`` in [-1, 1] and the next state.
        """


class ResidualAgent:
    """A base controller plus a trained residual policy, behind SB3's ``predict`` on the env's obs.

    The agent does internally what :class:`ResidualWrapper` does around the env: it calls the base
    on every observation (1 kHz), queries the policy every ``decision_period`` calls and holds its
    residual in between, and returns ``clip(a_base + scale a_res, -1, 1)``. A true
    ``episode_start`` (per row of a batch) resets the base and the decision clock; so does a change
    of batch size. With the delay-aware options of ``spec`` it keeps, per row, the frames of its
    last decisions and the actions it returned (the env applies them), and builds the policy's
    observation as the wrapper does (:class:`~dhc_bench.agents.residual_spec.ObservationMemory`).

    A recurrent policy (one with ``initial_state(m)`` and ``step(obs, state, deterministic)``,
    e.g. the LSTM actor of :func:`dhc_bench.agents.loading.load_agent` or :meth:`from_sb3` of a
    ``RecurrentPPO``) has its hidden state carried per row: zeros at an episode start, advanced
    at every decision, returned as ``predict``'s ``state`` and taken from it when given.

    Parameters
    ----------
    base : Agent or None
        The base controller (``None``: plain RL, applied action ``scale a_res``).
    policy : callable
        ``policy(obs, deterministic)`` maps agent observations ``(m, obs_dim)`` float32 to residuals
        ``(m, 1)`` in [-1, 1] (e.g. :meth:`from_sb3`, or the actor of :func:`dhc_bench.agents.loading.load_agent`);
        or a recurrent policy (above).
    spec : ResidualSpec
        Scale, decision period, observation options and base name.

    Examples
    --------
    >>> import numpy as np, dhc_env
    >>> from dhc_bench.agents.pid import PIDController
    >>> from dhc_env import CylinderParams, LuGreParams, PlantModel
    >>> model = PlantModel(CylinderParams(), LuGreParams(), 1e-3)
    >>> agent = ResidualAgent(PIDController(model), lambda o, d: np.zeros((len(o), 1)), ResidualSpec("pid"))
    >>> obs = np.zeros(8, dtype=np.float32); obs[0] = 1.0
    >>> bool(np.array_equal(agent.predict(obs)[0], PIDController(model).predict(obs)[0]))
    True
    """

    def __init__(self, base: Agent | None, policy: Policy | RecurrentPolicy, spec: ResidualSpec) -> None:
        if not isinstance(spec, ResidualSpec):
            raise ValueError(f"spec must be a ResidualSpec, got {type(spec).__name__}")
        if (base is None) != (spec.base == "none"):
            raise ValueError(
                f"spec.base is {spec.base!r} but base is {'None' if base is None else type(base).__name__}"
            )
        self.base = base
        self.policy = policy
        self.spec = spec
        self.name = f"residual-{spec.base}"
        #: Provenance (the validated ``agent.json`` of a loaded agent; empty otherwise).
        self.metadata: dict[str, Any] = {}
        self._count = np.zeros(0, dtype=np.int64)
        self._held = np.zeros((0, 1), dtype=np.float64)
        self._memory = ObservationMemory(spec, 0)
        self.recurrent = callable(getattr(policy, "initial_state", None)) and callable(getattr(policy, "step", None))
        self._rstate: Any = None

    @classmethod
    def from_sb3(cls, model: Any, base: Agent | None, spec: ResidualSpec) -> ResidualAgent:
        """Wrap an SB3 model (trained on ``ResidualWrapper`` with ``spec``) as a residual agent.

        Parameters
        ----------
        model : stable_baselines3.common.base_class.BaseAlgorithm
            The trained model; its ``predict`` gives the residual.
        base : Agent or None
            A fresh base controller for the env the agent will run on (:func:`make_base`).
        spec : ResidualSpec
            The residual task the model was trained on.

        Returns
        -------
        ResidualAgent
            A ``RecurrentPPO`` model's hidden state is carried per row (a recurrent policy).
        """
        if hasattr(model.policy, "lstm_actor"):
            return cls(base, _SB3Recurrent(model), spec)

        def policy(obs: np.ndarray, deterministic: bool) -> np.ndarray:
            a, _ = model.predict(obs, deterministic=deterministic)
            return np.asarray(a, dtype=np.float64).reshape(-1, 1)

        return cls(base, policy, spec)

    def reset(self) -> None:
        """Forget all internal states (base and decision clocks)."""
        self._count = np.zeros(0, dtype=np.int64)
        self._held = np.zeros((0, 1), dtype=np.float64)
        self._memory.resize(0)
        self._rstate = None
        if self.base is not None and hasattr(self.base, "reset"):
            self.base.reset()

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | bool | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action for one env observation ``(8,)`` or a batch ``(n, 8)``; SB3's signature.

        Parameters
        ----------
        observation : numpy.ndarray
            Observation(s) of a DHC env (the original env, not the wrapper).
        state : Any
            A recurrent policy's hidden state of the rows (as returned by the previous call); None:
            the state the agent carries. Unused by a feed-forward policy.
        episode_start : numpy.ndarray, bool or None
            Per-row flags; a true flag resets that row's base and decision clock.
        deterministic : bool
            Passed to the policy (the exported actor of :mod:`dhc_bench.agents.loading` is deterministic).

        Returns
        -------
        tuple
            ``(action, state)``, action of shape ``(1,)`` or ``(n, 1)``, float32, in [-1, 1];
            ``state`` the recurrent policy's hidden state after this call (copies), else None.
        """
        rows, single = as_obs_batch(np.asarray(observation, dtype=np.float32), ENV_OBS_DIM)
        n = rows.shape[0]
        starts = episode_starts(episode_start, n)
        if len(self._count) != n:
            self._count = np.zeros(n, dtype=np.int64)
            self._held = np.zeros((n, 1), dtype=np.float64)
            self._memory.resize(n)
            if self.recurrent:
                self._rstate = tuple(np.array(x) for x in self.policy.initial_state(n))  # type: ignore[union-attr]
            starts[:] = True
        if self.recurrent:
            if state is not None:
                self._rstate = tuple(np.array(x, dtype=np.float32) for x in state)
            for x in self._rstate:
                x[:, starts] = 0.0
        self._count[starts] = 0
        if self.base is None:
            a_base = np.zeros((n, 1), dtype=np.float32)
        else:
            a, _ = self.base.predict(rows, episode_start=starts, deterministic=True)
            a_base = np.asarray(a, dtype=np.float32).reshape(n, 1)
        due = self._count % self.spec.decision_period == 0
        if due.any():
            frames = agent_obs(rows[due], a_base[due], self.spec.include_base_action, self.spec.scale)
            seen = self._memory.observe(np.flatnonzero(due), frames, starts[due])
            if self.recurrent:
                sub = tuple(x[:, due] for x in self._rstate)
                out, new = self.policy.step(seen, sub, deterministic)  # type: ignore[union-attr]
                for x, y in zip(self._rstate, new, strict=True):
                    x[:, due] = y
            else:
                out = self.policy(seen, deterministic)  # type: ignore[operator]
            res = np.asarray(out, dtype=np.float64).reshape(-1, 1)
            self._held[due] = np.clip(res, -1.0, 1.0)
        self._count += 1
        applied = residual_action(a_base, self.spec.scale, self._held, error_gate_factor(rows, self.spec.error_gate))
        self._memory.push_actions(np.arange(n), applied)
        out_state = tuple(x.copy() for x in self._rstate) if self.recurrent else None
        return (applied[0] if single else applied), out_state


class _SB3Recurrent:
    """A ``RecurrentPPO`` model as a recurrent policy of :class:`ResidualAgent` (its ``predict``, one step)."""

    def __init__(self, model: Any) -> None:
        self.model = model
        lstm = model.policy.lstm_actor
        self.shape = (lstm.num_layers, lstm.hidden_size)

    def initial_state(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Zero hidden and cell states ``(layers, m, hidden)``."""
        layers, hidden = self.shape
        return np.zeros((layers, m, hidden), np.float32), np.zeros((layers, m, hidden), np.float32)

    def step(self, obs: np.ndarray, state: tuple[np.ndarray, ...], deterministic: bool) -> tuple[Any, Any]:
        """One step of the model's ``predict`` from ``state`` (no episode start: the agent zeroed it)."""
        a, new = self.model.predict(
            obs, state=state, episode_start=np.zeros(len(obs), dtype=bool), deterministic=deterministic
        )
        return np.asarray(a, dtype=np.float64).reshape(-1, 1), new


def zero_init_residual(model: Any) -> None:
    """Make an SB3 model's deterministic action exactly 0 by zeroing its actor's last layer.

    The residual agent then starts exactly as its base (Silver et al. 2018). The last linear layer
    of the actor is zeroed (weights and bias): PPO/A2C's ``action_net`` (the Gaussian mean), SAC's
    ``actor.mu`` (then ``tanh(0) = 0``), TD3's last linear of ``actor.mu`` (``tanh(0) = 0``; its
    target actor is synchronized). Exploration noise is unchanged.

    Parameters
    ----------
    model : stable_baselines3.common.base_class.BaseAlgorithm
        A PPO, A2C, SAC or TD3 model with an MLP policy.
    """
    import torch
    from torch import nn

    policy = model.policy
    if hasattr(policy, "action_net"):  # on-policy ActorCriticPolicy
        last = policy.action_net
    elif hasattr(policy, "actor") and hasattr(policy.actor, "mu"):
        mu = policy.actor.mu
        linears = [m for m in mu.modules() if isinstance(m, nn.Linear)] if isinstance(mu, nn.Sequential) else [mu]
        last = linears[-1]
    else:
        raise ValueError(f"zero_init_residual: unsupported policy {type(policy).__name__}")
    if not isinstance(last, nn.Linear):
        raise ValueError(f"zero_init_residual: the actor's last layer is {type(last).__name__}, not Linear")
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()
    target = getattr(policy, "actor_target", None)
    if target is not None:
        target.load_state_dict(policy.actor.state_dict())
