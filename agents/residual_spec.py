r"""What defines a residual agent besides its policy: the spec, the named bases, the residual law.

The one home of the residual law (:func:`residual_action`)

.. math:: a = \operatorname{clip}\left(a_{base} + s \, a_{res},\ -1,\ 1\right)

which the training wrapper (:class:`~dhc_bench.agents.residual.ResidualWrapper`), its vector form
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

from dhc_env import OBS_NAMES

from .base import Agent, PlantModel
from .names import BASE_NAMES

__all__ = [
    "BASE_NAMES",
    "DEFAULT_SCALES",
    "ENV_OBS_DIM",
    "FULL_AUTHORITY",
    "ResidualSpec",
    "agent_obs",
    "check_period",
    "check_scale",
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

        return AdaptiveServoController(env, **({"tuned": True} if base.endswith(":tuned") else {}), **kwargs)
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


@dataclass(frozen=True)
class ResidualSpec:
    """Everything that defines a residual task besides the env: stored in ``agent.json``.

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
    """

    base: str = "pid"
    scale: float = _UNSET_SCALE
    decision_period: int = 1
    include_base_action: bool = False
    base_kwargs: Mapping[str, Any] = field(default_factory=dict)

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

    @property
    def obs_dim(self) -> int:
        """Size of the agent's observation."""
        return ENV_OBS_DIM + int(self.include_base_action)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form."""
        return {
            "base": self.base,
            "base_kwargs": dict(self.base_kwargs),
            "scale": self.scale,
            "decision_period": self.decision_period,
            "include_base_action": bool(self.include_base_action),
        }


def residual_obs_names(include_base_action: bool) -> tuple[str, ...]:
    """Names of the agent's observation entries (the env's, then ``"base_action"`` if included)."""
    return (*OBS_NAMES, "base_action") if include_base_action else tuple(OBS_NAMES)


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


def residual_action(a_base: Any, scale: float, a_res: Any) -> np.ndarray:
    """The applied action ``clip(a_base + scale a_res, -1, 1)``, in float64 then float32.

    Parameters
    ----------
    a_base : array_like
        Base action(s) [env action units], float32 or float64.
    scale : float
        Residual scale [env action units per residual unit].
    a_res : array_like
        Residual action(s), already clipped to [-1, 1].

    Returns
    -------
    numpy.ndarray
        The applied action(s), float32, broadcast shape of the inputs.
    """
    total = np.asarray(a_base, dtype=np.float64) + scale * np.asarray(a_res, dtype=np.float64)
    return np.clip(total, -1.0, 1.0).astype(np.float32)
