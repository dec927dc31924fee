"""The Gymnasium environment of the digital hydraulic cylinder (one class for every task)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .core import (
    ACTION_SCALE,
    OBS_NAMES,
    OBS_SCALES,
    OBS_UNITS,
    REWARD_ACTION_WEIGHT,
    REWARD_ERROR_SCALE,
    TERMINATION_PENALTY,
    Batch,
    EnvConfig,
)
from .drift import DriftSpec
from .params import CylinderParams, LuGreParams
from .references import Reference

__all__ = [
    "ACTION_SCALE",
    "OBS_NAMES",
    "OBS_SCALES",
    "OBS_UNITS",
    "REWARD_ACTION_WEIGHT",
    "REWARD_ERROR_SCALE",
    "TERMINATION_PENALTY",
    "DHCEnv",
]


class DHCEnv(gym.Env):
    r"""Position control of a digital hydraulic cylinder with drifting LuGre friction.

    ## Description
    A stepper motor turns a feedback nut on the ball screw of a hydraulic cylinder; the nut moves
    a spool valve that meters oil into the control chamber until the piston, which turns the screw,
    has followed the motor (paper eqs. 1-5). Friction follows the LuGre model (eq. 2) and its
    parameters drift as the machine warms up and wears. The agent commands the stepper angle
    (the paper's controller output u) at 1 kHz to make the piston track a reference.

    Tasks (``task=``): ``"step"`` (1e-4 m step, 100 N load step at 0.5 s), ``"ramp"`` (5e-5 m/s
    creep), ``"triangle"`` (+-10 um, period 0.8 s), ``"tracking"`` (randomized mixtures drawn from
    ``np_random`` at each reset). Registered as ``DHC-Step-v0``, ``DHC-Ramp-v0``,
    ``DHC-Triangle-v0`` and ``DHC-Tracking-v0``; ``gym.make_vec(ID, num_envs=N)`` steps N of them
    in one kernel call, bit for bit as N of these (:class:`~dhc_env.vector.DHCVectorEnv`).

    ## Action Space
    ``Box(-1, 1, (1,), float32)``; the controller output is ``u = ACTION_SCALE * clip(a, -1, 1)``
    with ``ACTION_SCALE = 5e-5`` (``theta_v = k4 u`` rad, a mechanical command of 2.9 mm of
    piston at a = 1). Actions outside [-1, 1] are clipped; a NaN or infinite action, or one of the
    wrong shape, raises ``ValueError``.

    ## Observation Space
    ``Box(-inf, inf, (8,), float32)``; each entry is an SI signal divided by its scale:

    | Num | Name  | Signal                                  | Scale   | Unit  |
    |-----|-------|-----------------------------------------|---------|-------|
    | 0   | error | x_ref - x (measured)                    | 1e-5    | m     |
    | 1   | x_ref | reference position                      | 1e-4    | m     |
    | 2   | v_ref | reference velocity                      | 1e-4    | m/s   |
    | 3   | a_ref | reference acceleration                  | 1e-2    | m/s^2 |
    | 4   | x     | measured piston position                | 1e-4    | m     |
    | 5   | v     | measured piston velocity                | 1e-3    | m/s   |
    | 6   | p     | measured control-chamber pressure       | 1e6     | Pa    |
    | 7   | F_L   | load force (known, as in the paper)     | 100     | N     |

    Measured signals carry Gaussian sensor noise when ``sensor_noise`` is set (none by default).

    ## Rewards
    ``r = -|x_ref - x| / 1e-5 - 1e-3 a^2`` on the true position after the step (an IAE-aligned
    cost in units of 10 um per step), and ``-1e4`` once on termination. A 2-s episode that tracks
    within 1 um earns about -200.

    ## Starting State
    At rest, ``x = v = p = z = 0`` (the paper's tasks). ``random_init=True`` draws
    ``x ~ U(-5, 5) um``; ``reset(options={"state": (x, v, p, z)})`` sets it exactly.

    ## Episode End
    Termination when the state leaves its safe range, with ``info["termination_reason"]``:
    ``"position_limit"`` (``|x| > x_limit``, 1 cm), ``"pressure_limit"`` (``|p| > ps``) or
    ``"non_finite"``; the observation stays finite. Truncation after 2000 steps (2 s) by the
    ``TimeLimit`` of the registration.

    ## Info
    The SI truth at the end of the step: ``t`` [s], ``x`` [m], ``v`` [m/s], ``p`` [Pa], ``z`` [m],
    ``F_f`` (friction force) [N], ``u`` (controller output applied), ``x_ref`` [m], ``v_ref`` [m/s],
    ``F_L`` [N] and ``friction``, the dict of current (drifted) LuGre parameters [SI].

    ## Arguments
    ```python
    >>> import gymnasium as gym
    >>> import dhc_env
    >>> env = gym.make("DHC-Step-v0", drift="warmup")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["x"]
    ((8,), 0.0)

    ```
    * ``task``: ``"step"``, ``"ramp"``, ``"triangle"``, ``"tracking"`` or a
      :class:`~dhc_env.references.Reference`.
    * ``cylinder``: :class:`~dhc_env.params.CylinderParams` or a dict of fields to change.
    * ``friction``: nominal :class:`~dhc_env.params.LuGreParams` or a dict of fields to change.
    * ``preset``: ``"default"`` (corrected) or ``"paper"`` (vs = 0.1 m/s as printed).
    * ``drift``: a scenario name (``"none"``, ``"warmup"``, ``"wear"``, ``"random"``), a
      :class:`~dhc_env.drift.DriftSpec` or its dict form.
    * ``sensor_noise``: dict of standard deviations ``{"x": m, "v": m/s, "p": Pa}``; default none.
    * ``steps_per_rev``: stepper quantization (overrides ``cylinder.steps_per_rev``).
    * ``integrator``: ``"rk4"`` (default), ``"rk4_expz"``, ``"heun"``, ``"euler"``.
    * ``substeps``: integration steps per 1 ms control period; default 20.
    * ``dt``: control period [s]; default 1e-3.
    * ``duration``: episode length for which references and drift are tabulated [s]; default 2.
    * ``random_init``: randomize the initial position.
    * ``render_mode``: ``None`` or ``"rgb_array"``.

    ## Version History
    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str | Reference = "step",
        cylinder: CylinderParams | Mapping[str, Any] | None = None,
        friction: LuGreParams | Mapping[str, Any] | None = None,
        preset: str = "default",
        drift: str | DriftSpec | Mapping[str, Any] | None = "none",
        sensor_noise: Mapping[str, float] | None = None,
        steps_per_rev: int | None = None,
        integrator: str = "rk4",
        substeps: int = 20,
        dt: float = 1e-3,
        duration: float = 2.0,
        random_init: bool = False,
        render_mode: str | None = None,
    ) -> None:
        config = EnvConfig.create(
            task=task,
            cylinder=cylinder,
            friction=friction,
            preset=preset,
            drift=drift,
            sensor_noise=sensor_noise,
            steps_per_rev=steps_per_rev,
            integrator=integrator,
            substeps=substeps,
            dt=dt,
            duration=duration,
            random_init=random_init,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")

        self.config = config
        self.task_name, self.reference = config.task_name, config.reference
        self.cylinder: CylinderParams = config.cylinder
        self.friction: LuGreParams = config.friction  # nominal: what controllers are told
        self.drift: DriftSpec = config.drift
        self.integrator, self.substeps, self.dt, self.duration = (
            config.integrator,
            config.substeps,
            config.dt,
            config.duration,
        )
        self.random_init = config.random_init
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBS_NAMES),), dtype=np.float32)

        self._batch = Batch(config, 1)  # the shared step: this env is a batch of one
        self._history: list[tuple[float, float, float, float, float]] = []
        self._renderer: Any = None

    # ----- helpers ------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Current simulation time [s]."""
        return int(self._batch.k[0]) * self.dt

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state ``(x, v, p, z)`` [m, m/s, Pa, m]."""
        return self._batch.state[0].copy()

    # ----- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode at rest (or at ``options["state"]``); draw references and drift."""
        super().reset(seed=seed)
        self._batch.reset_rows([0], [self.np_random], options)
        self._history.clear()
        return self._batch.obs[0].copy(), self._batch.info(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply ``u = ACTION_SCALE * clip(action)`` for one period ``dt``; see the class docstring."""
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            a0 = float(action[0])  # fast path: what np.asarray(action, dtype=np.float64) gives
        else:
            a = np.asarray(action, dtype=np.float64)
            if a.shape not in ((1,), ()):
                raise ValueError(f"action must have shape (1,), got shape {a.shape}")
            a0 = float(a.reshape(-1)[0])
        if not math.isfinite(a0):
            raise ValueError(f"action must be finite, got {a0!r} (allowed range [-1, 1], clipped)")
        if a0 > 1.0:
            a0 = 1.0
        elif a0 < -1.0:
            a0 = -1.0
        b = self._batch
        obs, reward, reason, info = b.step_one(a0, self.np_random if b.has_noise else None)
        if self.render_mode is not None:
            self._history.append((info["t"], info["x"], info["x_ref"], info["F_f"], info["u"]))
        return obs, reward, reason != 0, False, info

    def render(self) -> np.ndarray | None:
        """Draw the recent trajectory (position vs reference, error, friction force) as RGB."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        from .rendering import render_history

        return render_history(self._history, title=f"DHC {self.task_name} (drift: {self.drift.name})")

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d
