r"""What defines a residual agent besides its policy: the spec, the named bases, the residual law.

The one home of the residual law (:func:`residual_action`)

.. math:: a = \operatorname{clip}\left(a_{base} + s \, g(e) \, a_{res},\ -1,\ 1\right)

(:math:`g = 1` unless the spec sets an error gate, :func:`error_gate_factor`), which the
training wrapper (:class:`~dhc_bench.agents.residual.ResidualWrapper`), its vector form
(:class:`~dhc_bench.agents.residual_vec.ResidualVecEnv`) and the deployed agent
(:class:`~dhc_bench.agents.residual.ResidualAgent`) all call; of :class:`ResidualSpec` (stored in
``agent.json``), the default scales and the named bases (:func:`make_base`). See
:mod:`dhc_bench.agents.residual` for the reasons behind the default scales.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv

from dhc_env import OBS_NAMES, OBS_SCALES

from .base import Agent, PlantModel
from .names import BASE_NAMES

__all__ = [
    "BASE_NAMES",
    "DEFAULT_SCALES",
    "ENV_OBS_DIM",
    "ERROR_OBS_SCALE",
    "FULL_AUTHORITY",
    "MAX_ACTION_HISTORY",
    "MAX_ERROR_GATE",
    "MAX_FRAME_STACK",
    "ObservationMemory",
    "ResidualSpec",
    "agent_obs",
    "check_action_history",
    "check_error_gate",
    "check_frame_stack",
    "check_period",
    "check_scale",
    "error_gate_factor",
    "make_base",
    "residual_action",
    "residual_obs_names",
    "spec_default_scale",
]


#: Default ``scale`` per base [env action units per residual unit] of a training run; see the module docstring.
DEFAULT_SCALES: dict[str, float] = {
    "pid": 0.05,
    "adaptive": 0.005,
    "pid+ff:tuned": 0.02,
    "adaptive:v1": 0.02,
    "adaptive:v1:tuned": 0.02,
    "none": 0.2,
}
#: Scale of a plain agent (base ``"none"``) whose spec gives none: its action is the env's action.
FULL_AUTHORITY: float = 1.0


#: Marks a :class:`ResidualSpec` built without a scale (``None`` stays an invalid scale).
_UNSET_SCALE: Any = type("_UnsetScale", (), {"__repr__": lambda self: "<base default>"})()


def spec_default_scale(base: str) -> float:
    """The scale a :class:`ResidualSpec` takes when none is given.

    Parameters
    ----------
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
        The base's name.

    Returns
    -------
    float
        :data:`DEFAULT_SCALES` of a base; :data:`FULL_AUTHORITY` for ``"none"`` (a plain agent acts
        with the env's own action units unless told otherwise).
    """
    return FULL_AUTHORITY if base == "none" else DEFAULT_SCALES[base]


#: Number of env observation entries (``dhc_env.OBS_NAMES``).
ENV_OBS_DIM: int = len(OBS_NAMES)
#: Longest ``action_history`` [env steps]: the env's longest actuation delay (``dhc_env.config.MAX_DELAY``).
MAX_ACTION_HISTORY: int = 50
#: Largest ``frame_stack`` [agent observations].
MAX_FRAME_STACK: int = 16
#: Largest ``error_gate`` [m]: 1 mm, ten times the tasks' largest step (1e-4 m).
MAX_ERROR_GATE: float = 1e-3
#: Scale of the env's observed error, ``obs[0] = e / ERROR_OBS_SCALE`` (``dhc_env.OBS_SCALES[0]``) [m].
ERROR_OBS_SCALE: float = float(OBS_SCALES[0])

BaseFactory = Callable[[Any], Agent]


def make_base(base: str, env: gym.Env | VectorEnv | PlantModel, **kwargs: Any) -> Agent | None:
    """Build a named base controller for ``env``.

    Parameters
    ----------
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
        ``"pid"``: :class:`~dhc_bench.agents.pid.PIDController` (PID-B unless ``tuning="A"``);
        ``"adaptive"``: :class:`~dhc_bench.agents.adaptive.AdaptiveController`;
        ``"pid+ff:tuned"``: :class:`~dhc_bench.agents.feedforward.FeedforwardController` with the
        tuned record (``tuned=True``, the registered ``pid+ff:tuned``);
        ``"adaptive:v1"``: :class:`~dhc_bench.agents.adaptive_servo.AdaptiveServoController`
        (``"adaptive:v1:tuned"``: with ``tuned=True``, the registered ``adaptive:v1:tuned``);
        ``"none"``: no base.
    env : gymnasium.Env, gymnasium.vector.VectorEnv or PlantModel
        The environment the base controls (its nominal model is used) or that model.
    **kwargs
        Keyword arguments of the controller's constructor (e.g. ``tuning="A"``).

    Returns
    -------
    Agent or None
        The controller, or ``None`` for ``"none"``.
    """
    if base == "pid":
        from .pid import PIDController

        return PIDController(env, **kwargs)
    if base == "adaptive":
        from .adaptive import AdaptiveController

        return AdaptiveController(env, **kwargs)
    if base == "pid+ff:tuned":
        from .feedforward import FeedforwardController

        return FeedforwardController(env, **{"tuned": True, **kwargs})
    if base in ("adaptive:v1", "adaptive:v1:tuned"):
        from .adaptive_servo import AdaptiveServoController

        tuned: dict[str, Any] = {"tuned": True} if base.endswith(":tuned") else {}
        return AdaptiveServoController(env, **tuned, **kwargs)
    if base == "none":
        if kwargs:
            raise ValueError(f"base_kwargs must be empty for base 'none', got {kwargs!r}")
        return None
    raise ValueError(f"unknown base {base!r}; allowed: {list(BASE_NAMES)} or a factory called with the env")


def check_scale(scale: Any) -> float:
    """``scale`` checked to be a number in (0, 1] [env action units per residual unit], as a float.

    Parameters
    ----------
    scale : Any
        The value to check.

    Returns
    -------
    float
        The scale.
    """
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating, np.integer)):
        raise ValueError(f"scale must be a number in (0, 1], got {scale!r}")
    s = float(scale)
    if not (math.isfinite(s) and 0.0 < s <= 1.0):
        raise ValueError(f"scale must be in (0, 1] (env action units per residual unit), got {scale!r}")
    return s


def check_period(decision_period: Any) -> int:
    """``decision_period`` checked to be an integer >= 1 [env steps].

    Parameters
    ----------
    decision_period : Any
        The value to check.

    Returns
    -------
    int
        The period.
    """
    if isinstance(decision_period, bool) or not isinstance(decision_period, (int, np.integer)):
        raise ValueError(f"decision_period must be an integer >= 1 (env steps), got {decision_period!r}")
    if decision_period < 1:
        raise ValueError(f"decision_period must be >= 1 (env steps), got {decision_period!r}")
    return int(decision_period)


def _check_count(name: str, value: Any, low: int, high: int, unit: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer with {low} <= {name} <= {high} ({unit}), got {value!r}")
    return int(value)


def check_action_history(action_history: Any) -> int:
    """``action_history`` checked to be an integer in [0, :data:`MAX_ACTION_HISTORY`] [env steps].

    Parameters
    ----------
    action_history : Any
        The value to check.

    Returns
    -------
    int
        The number of past applied actions observed.
    """
    return _check_count("action_history", action_history, 0, MAX_ACTION_HISTORY, "past applied actions, env steps")


def check_error_gate(error_gate: Any) -> float:
    """``error_gate`` checked to be a finite number in [0, :data:`MAX_ERROR_GATE`] [m].

    Parameters
    ----------
    error_gate : Any
        The value to check.

    Returns
    -------
    float
        The gate's threshold ``e_g`` [m] (0: no gate).
    """
    if isinstance(error_gate, bool) or not isinstance(error_gate, (int, float, np.integer, np.floating)):
        raise ValueError(f"error_gate must be a number with 0 <= error_gate <= {MAX_ERROR_GATE} m, got {error_gate!r}")
    value = float(error_gate)
    if not (math.isfinite(value) and 0.0 <= value <= MAX_ERROR_GATE):
        raise ValueError(f"error_gate must be a number with 0 <= error_gate <= {MAX_ERROR_GATE} m, got {error_gate!r}")
    return value


def error_gate_factor(obs: np.ndarray, error_gate: float) -> np.ndarray | float:
    r"""The residual's gate :math:`g(e)` on rows of env observations, ``(m, 1)`` float64 (1.0 without a gate).

    Parameters
    ----------
    obs : numpy.ndarray
        Env observations ``(m, 8)`` (the ones the base acts on); entry 0 is the observed error
        over :data:`ERROR_OBS_SCALE`.
    error_gate : float
        ``e_g`` [m]; 0 means no gate.

    Returns
    -------
    numpy.ndarray or float
        ``clip(|e| / e_g - 1, 0, 1)`` per row, or the scalar 1.0 when ``e_g = 0`` (so the law is
        the ungated one bit for bit).

    Notes
    -----
    The gate closes the residual where the base already holds the target: below ``e_g`` of
    observed error the applied action is the base's exactly, above ``2 e_g`` the residual has its
    full authority, linearly in between (a continuous dead zone, as the adaptive servo's
    ``e_gate`` gates its adaptation). Where a strong base tracks to a fraction of an encoder
    count, an ungated residual's small constant output is what makes it worse than its base
    (docs/learned_agents.md, section 11); the gate is a design choice of the agent, stored in its
    spec and applied in training and deployment alike.
    """
    if error_gate == 0.0:
        return 1.0
    e = np.abs(np.asarray(obs, dtype=np.float64).reshape(-1, np.shape(obs)[-1])[:, :1]) * ERROR_OBS_SCALE
    return np.clip(e / error_gate - 1.0, 0.0, 1.0)


def check_frame_stack(frame_stack: Any) -> int:
    """``frame_stack`` checked to be an integer in [1, :data:`MAX_FRAME_STACK`] [agent observations].

    Parameters
    ----------
    frame_stack : Any
        The value to check.

    Returns
    -------
    int
        The number of stacked observations (1: the current one only).
    """
    return _check_count("frame_stack", frame_stack, 1, MAX_FRAME_STACK, "stacked observations, 1 = none")


@dataclass(frozen=True)
class ResidualSpec:
    r"""Everything that defines a residual task besides the env: stored in ``agent.json``.

    Parameters
    ----------
    base : {"pid", "adaptive", "pid+ff:tuned", "adaptive:v1", "adaptive:v1:tuned", "none"}
        The base controller's name.
    scale : float
        Residual scale ``s`` in ``clip(a_base + s a_res, -1, 1)`` [env action units], in (0, 1];
        when not given, :func:`spec_default_scale`: the base's default, or full authority (1)
        for ``"none"``.
    decision_period : int
        The residual acts every ``decision_period`` env steps (1 = every 1 ms step) [steps].
    include_base_action : bool
        Whether the agent observes the base action (as ``a_base / scale``, the last entry).
    base_kwargs : dict
        Keyword arguments of the base's constructor (e.g. ``{"tuning": "A"}``); JSON-serializable.
    action_history : int
        Number ``d`` of past **applied** actions appended to the observation, in [0, 50] [env steps]
        (default 0: none). Entry ``action_t-i`` (i = 1..d, most recent first) is the action the env
        was given ``i`` env steps before this observation, ``clip(a_base + s a_res, -1, 1)``, in
        residual units: divided by ``scale`` (so that its entries are O(1) like the env's signals);
        zeros after a reset, as the env's actuation queue. With an actuation delay of ``d``
        periods, ``action_history = d`` shows exactly the actions in flight.
    frame_stack : int
        Number ``k`` of agent observations stacked, in [1, 16] (default 1: the current one only).
        A frame is what the agent observes at one decision (the env's 8 signals, then
        ``a_base / scale`` if included); the observation is the current frame, then the frames of
        the ``k - 1`` previous decisions (most recent first). After a reset the first frame fills
        the stack (the plant starts at rest, so its past was that frame; Gymnasium's
        ``FrameStackObservation`` default ``padding_type="reset"``).
    error_gate : float
        ``e_g`` [m], in [0, 1e-3] (default 0: none). With ``e_g > 0`` the residual is scaled by
        the gate :math:`g = \operatorname{clip}(|e| / e_g - 1, 0, 1)` of the observed error ``e``
        of the observation the base acts on (:func:`error_gate_factor`): the base alone below
        ``e_g``, the full residual above ``2 e_g``. Stored in ``agent.json`` only when on.

    Notes
    -----
    The agent's observation at decision ``j`` (env step ``t``) is

    .. math:: o^{agent}_j = \left[f_j,\ f_{j-1},\ \dots,\ f_{j-k+1},\ a_{t-1}/s,\ \dots,\ a_{t-d}/s\right]

    with :math:`f_j` the frame, :math:`a_{t-i}` the action applied at env step :math:`t - i`
    and :math:`s` the scale: ``obs_dim = k (8 + include_base_action) + d``. The frames are per
    decision, the actions per env step (the actuation delay is counted in env steps). With the
    defaults the observation is the frame alone, and ``agent.json`` stores neither option (every
    agent exported before these options loads and hashes as it did).
    """

    base: str = "pid"
    scale: float = _UNSET_SCALE
    decision_period: int = 1
    include_base_action: bool = False
    base_kwargs: Mapping[str, Any] = field(default_factory=dict)
    action_history: int = 0
    frame_stack: int = 1
    error_gate: float = 0.0

    def __post_init__(self) -> None:
        if self.base not in BASE_NAMES:
            raise ValueError(f"unknown base {self.base!r}; allowed: {list(BASE_NAMES)}")
        scale = spec_default_scale(self.base) if self.scale is _UNSET_SCALE else self.scale
        object.__setattr__(self, "scale", check_scale(scale))
        object.__setattr__(self, "decision_period", check_period(self.decision_period))
        if not isinstance(self.include_base_action, (bool, np.bool_)):
            raise ValueError(f"include_base_action must be a bool, got {self.include_base_action!r}")
        if self.include_base_action and self.base == "none":
            raise ValueError("include_base_action=True needs a base; base is 'none'")
        if not isinstance(self.base_kwargs, Mapping):
            raise ValueError(f"base_kwargs must be a mapping, got {self.base_kwargs!r}")
        object.__setattr__(self, "base_kwargs", dict(self.base_kwargs))
        object.__setattr__(self, "action_history", check_action_history(self.action_history))
        object.__setattr__(self, "frame_stack", check_frame_stack(self.frame_stack))
        object.__setattr__(self, "error_gate", check_error_gate(self.error_gate))
        if self.error_gate > 0.0 and self.base == "none":
            raise ValueError("error_gate > 0 needs a base (it hands the action to the base below it); base is 'none'")

    @property
    def frame_dim(self) -> int:
        """Size of one frame: the env's signals, and the base action if included."""
        return ENV_OBS_DIM + int(self.include_base_action)

    @property
    def obs_dim(self) -> int:
        """Size of the agent's observation: ``frame_stack * frame_dim + action_history``."""
        return self.frame_stack * self.frame_dim + self.action_history

    @property
    def has_memory(self) -> bool:
        """Whether the observation holds more than the current frame (a delay-aware option is on)."""
        return self.frame_stack > 1 or self.action_history > 0

    def wrapper_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of the env builders that make this spec's residual task.

        For :class:`~dhc_bench.agents.residual.ResidualWrapper` and
        :func:`~dhc_bench.agents.residual_vec.make_residual_vec_env`. One place lists the spec's
        fields for the env builders, so that a new option is passed on by adding it here.
        """
        return {
            "base": self.base,
            "scale": self.scale,
            "decision_period": self.decision_period,
            "include_base_action": self.include_base_action,
            "base_kwargs": dict(self.base_kwargs),
            "action_history": self.action_history,
            "frame_stack": self.frame_stack,
            "error_gate": self.error_gate,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form; the delay-aware options and the gate only when on (older agents' form otherwise)."""
        out: dict[str, Any] = {
            "base": self.base,
            "base_kwargs": dict(self.base_kwargs),
            "scale": self.scale,
            "decision_period": self.decision_period,
            "include_base_action": bool(self.include_base_action),
        }
        if self.action_history:
            out["action_history"] = self.action_history
        if self.frame_stack > 1:
            out["frame_stack"] = self.frame_stack
        if self.error_gate > 0.0:
            out["error_gate"] = self.error_gate
        return out


def residual_obs_names(include_base_action: bool, frame_stack: int = 1, action_history: int = 0) -> tuple[str, ...]:
    """Names of the agent's observation entries (see :class:`ResidualSpec`'s Notes).

    Parameters
    ----------
    include_base_action : bool
        A frame ends with ``"base_action"``.
    frame_stack : int
        Stacked frames: frame ``j >= 1`` back has its names suffixed ``_t-j`` (``error_t-1``).
    action_history : int
        Past applied actions ``action_t-1`` ... ``action_t-d`` (env steps back).

    Returns
    -------
    tuple of str
        The env's names (then ``"base_action"``), for each frame, then the actions.
    """
    frame = (*OBS_NAMES, "base_action") if include_base_action else tuple(OBS_NAMES)
    names = list(frame)
    for j in range(1, check_frame_stack(frame_stack)):
        names += [f"{n}_t-{j}" for n in frame]
    names += [f"action_t-{i}" for i in range(1, check_action_history(action_history) + 1)]
    return tuple(names)


class ObservationMemory:
    """Per-row state of the delay-aware options: the last frames and the last applied actions.

    The one implementation of :class:`ResidualSpec`'s observation layout, which the training
    wrapper, the vector env and the deployed agent all use, so that they build the same numbers.

    Parameters
    ----------
    spec : ResidualSpec
        Its ``frame_stack``, ``action_history``, ``scale`` and frame size.
    n : int
        Number of rows (sub-envs, or rows of a batch).
    """

    def __init__(self, spec: ResidualSpec, n: int) -> None:
        self.k = spec.frame_stack
        self.d = spec.action_history
        self.scale = spec.scale
        self.frame_dim = spec.frame_dim
        self.active = spec.has_memory
        self.resize(n)

    def resize(self, n: int) -> None:
        """Forget everything and hold ``n`` rows (zeros; every row is refilled at its next fresh frame).

        Parameters
        ----------
        n : int
            The new number of rows (sub-envs), >= 1.
        """
        self.n = int(n)
        self.frames = np.zeros((self.n, self.k, self.frame_dim), dtype=np.float32)
        self.actions = np.zeros((self.n, self.d), dtype=np.float64)

    def push_actions(self, rows: np.ndarray, applied: np.ndarray) -> None:
        """Record the actions ``(len(rows), 1)`` [env units] just applied to ``rows`` (most recent first).

        Parameters
        ----------
        rows : numpy.ndarray
            Row indices.
        applied : numpy.ndarray
            The applied actions, float32 (:func:`residual_action`).
        """
        if self.d == 0:
            return
        new = np.asarray(applied, dtype=np.float64).reshape(-1, 1) / self.scale
        self.actions[rows] = np.concatenate([new, self.actions[rows, : self.d - 1]], axis=1)

    def observe(self, rows: np.ndarray, frames: np.ndarray, fresh: np.ndarray | bool) -> np.ndarray:
        """Push the new frames of ``rows`` and return their observations ``(len(rows), obs_dim)``, float32.

        Parameters
        ----------
        rows : numpy.ndarray
            Row indices.
        frames : numpy.ndarray
            Their current frames ``(len(rows), frame_dim)``, float32 (:func:`agent_obs`).
        fresh : numpy.ndarray or bool
            Per row (or for all): a first observation of an episode. Its frame fills the stack
            and its past actions are zeros.

        Returns
        -------
        numpy.ndarray
            The agent's observations (``frames`` themselves when no option is on).
        """
        if not self.active:
            return frames
        frames = np.asarray(frames, dtype=np.float32)
        rows = np.asarray(rows)
        m = len(rows)
        fresh_rows = np.broadcast_to(np.asarray(fresh, dtype=bool), (m,))
        stack = np.concatenate([frames[:, None, :], self.frames[rows, : self.k - 1]], axis=1)
        if fresh_rows.any():
            stack[fresh_rows] = frames[fresh_rows, None, :]
            acts = self.actions[rows]
            acts[fresh_rows] = 0.0
            self.actions[rows] = acts
        self.frames[rows] = stack
        parts = [stack.reshape(m, self.k * self.frame_dim), self.actions[rows].astype(np.float32)]
        return np.concatenate(parts, axis=1)


def agent_obs(obs: np.ndarray, a_base: np.ndarray | None, include_base_action: bool, scale: float) -> np.ndarray:
    """Rows of env observations (and base actions) as the residual policy sees them, float32.

    Parameters
    ----------
    obs : numpy.ndarray
        Env observations, shape ``(m, 8)``.
    a_base : numpy.ndarray or None
        Base actions ``(m, 1)`` (needed when ``include_base_action``).
    include_base_action : bool
        Append ``a_base / scale`` as the last entry.
    scale : float
        The residual scale [env action units].

    Returns
    -------
    numpy.ndarray
        ``(m, 8)`` or ``(m, 9)``, float32.
    """
    if not include_base_action:
        return np.asarray(obs, dtype=np.float32)
    assert a_base is not None
    return np.concatenate([obs, np.asarray(a_base, dtype=np.float64).reshape(-1, 1) / scale], axis=1).astype(np.float32)


def residual_action(a_base: Any, scale: float, a_res: Any, gate: Any = 1.0) -> np.ndarray:
    """The applied action ``clip(a_base + scale gate a_res, -1, 1)``, in float64 then float32.

    Parameters
    ----------
    a_base : array_like
        Base action(s) [env action units], float32 or float64.
    scale : float
        Residual scale [env action units per residual unit].
    a_res : array_like
        Residual action(s), already clipped to [-1, 1].
    gate : array_like or float
        The gate :math:`g` in [0, 1] per row (:func:`error_gate_factor`); default 1.0, no gate
        (``scale * 1.0`` is ``scale`` exactly, so the ungated law is unchanged bit for bit).

    Returns
    -------
    numpy.ndarray
        The applied action(s), float32, broadcast shape of the inputs.
    """
    total = np.asarray(a_base, dtype=np.float64) + scale * np.asarray(gate, dtype=np.float64) * np.asarray(
        a_res, dtype=np.float64
    )
    return np.clip(total, -1.0, 1.0).astype(np.float32)
