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
    PlantModel,
)
from .drift import DriftSpec
from .params import CylinderParams, LuGreParams, SensingParams, short_repr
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


def _action_value(action: Any) -> float:
    """The one real number of an action of shape ``(1,)`` (or a scalar), or a ValueError naming it.

    Strings, complex numbers, objects and ragged or nested sequences are refused, not converted.
    """
    try:
        raw = np.asarray(action)
        a = raw.astype(np.float64) if raw.dtype.kind in "biuf" else None
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None:
        kind = type(action).__name__
        raise ValueError(
            f"action must be real numbers of shape (1,) in [-1, 1] (clipped), got a {kind}: {short_repr(action)}"
        )
    if a.shape not in ((1,), ()):
        raise ValueError(f"action must have shape (1,) (real numbers in [-1, 1], clipped), got shape {a.shape}")
    return float(a.reshape(-1)[0])


class DHCEnv(gym.Env):
    r"""Position control of a digital hydraulic cylinder with drifting LuGre friction.

    ## Description
    A stepper motor turns a feedback nut on the ball screw of a hydraulic cylinder; the nut moves
    a spool valve that meters oil into the control chamber until the piston, which turns the screw,
    has followed the motor (paper eqs. 1-5). Friction follows the LuGre model (eq. 2) and the
    plant's parameters drift as the machine warms up and wears. The agent commands the stepper
    angle (the paper's controller output u) at 1 kHz to make the piston track a reference.

    Tasks (``task=``): ``"step"`` (1e-4 m step, 100 N load step at 0.5 s), ``"ramp"`` (5e-5 m/s
    creep), ``"triangle"`` (+-10 um, period 0.8 s), ``"tracking"`` (randomized mixtures drawn from
    ``np_random`` at each reset). Two plant versions are registered for each:

    * ``DHC-Step-v0``, ``DHC-Ramp-v0``, ``DHC-Triangle-v0``, ``DHC-Tracking-v0``: the paper's
      ideal plant (exact signals, no delay), kept bit for bit;
    * ``DHC-Step-v1``, ``DHC-Ramp-v1``, ``DHC-Triangle-v1``, ``DHC-Tracking-v1``: the benchmark's
      plant, with realistic sensors (``sensing="realistic"``) and one control period of actuation
      delay.

    ``gym.make_vec(ID, num_envs=N)`` steps N of them in one kernel call, bit for bit as N of these
    (:class:`~dhc_env.vector.DHCVectorEnv`).

    ## Action Space
    ``Box(-1, 1, (1,), float32)``; the controller output is ``u = ACTION_SCALE * clip(a, -1, 1)``
    with ``ACTION_SCALE = 5e-5`` (``theta_v = k4 u`` rad, a mechanical command of 2.9 mm of
    piston at a = 1). Actions outside [-1, 1] are clipped; a NaN or infinite action, or one of the
    wrong shape, raises ``ValueError``. With an actuation delay of ``d`` periods (v1: 1) the action
    given at step k acts during period ``k + d``; the actions in flight are zeros after a reset.

    ## Observation Space
    ``Box(-inf, inf, (8,), float32)``; each entry is a measured SI signal divided by its scale:

    | Num | Name  | Signal                                          | Scale   | Unit  |
    |-----|-------|-------------------------------------------------|---------|-------|
    | 0   | error | x_ref - x_m (x_m the measured position)         | 1e-5    | m     |
    | 1   | x_ref | reference position                              | 1e-4    | m     |
    | 2   | v_ref | reference velocity                              | 1e-4    | m/s   |
    | 3   | a_ref | reference acceleration                          | 1e-2    | m/s^2 |
    | 4   | x     | measured piston position (encoder)              | 1e-4    | m     |
    | 5   | v     | piston velocity (v0 exact; v1 estimated)        | 1e-3    | m/s   |
    | 6   | p     | measured control-chamber pressure (transducer)  | 1e6     | Pa    |
    | 7   | F_L   | load force (v0 exact; v1 load cell)             | 100     | N     |

    ``sensing`` says how each signal is measured (:class:`~dhc_env.params.SensingParams`). v0
    (``"ideal"``): the exact values. v1 (``"realistic"``): a 0.1 um linear encoder with 0.05 um
    of noise; a velocity that is not measured but estimated from the encoder by the drive's
    tracking observer (bandwidth 300 rad/s, the same for every agent); a pressure transducer with
    1e4 Pa of noise and a 16-bit ADC; a load cell with 1 N of noise and a 2 N offset. The
    observation does not show the actions in flight of the actuation delay. The v0 option
    ``sensor_noise`` adds Gaussian noise to the exact signals.

    ## Rewards
    ``r = -|x_ref - x| / 1e-5 - 1e-3 a^2`` on the true position after the step (an IAE-aligned
    cost in units of 10 um per step), and ``-1e4`` once on termination. A 2-s episode that tracks
    within 1 um earns about -200.

    ## Starting State
    At rest, ``x = v = p = z = 0`` (the paper's tasks). ``random_init=True`` draws
    ``x ~ U(-5, 5) um``; ``reset(options={"state": (x, v, p, z)})`` sets it exactly (within
    ``|x| <= 1`` m, ``|v| <= 10`` m/s, ``|p| <= 1e9`` Pa, ``|z| <= 0.01`` m).

    ## Episode End
    Termination when the state leaves its safe range, with ``info["termination_reason"]``:
    ``"position_limit"`` (``|x| > x_limit``, 1 cm), ``"pressure_limit"`` (``|p| > ps``),
    ``"non_finite"``, or ``"integration_limit"`` (a bristle mode too stiff for the integrator's
    bounded work per step, :data:`~dhc_env.plant.MAX_SPLIT`); the observation stays finite.
    Truncation after 2000 steps (2 s) by the ``TimeLimit`` of the registration.

    ## Info
    The SI truth at the end of the step: ``t`` [s], ``x`` [m], ``v`` [m/s], ``p`` [Pa], ``z`` [m],
    ``F_f`` (friction force) [N], ``u`` (controller output applied, after the delay), ``x_ref``
    [m], ``v_ref`` [m/s], ``F_L`` [N] (the true load), ``friction`` (the current, drifted LuGre
    parameters [SI]) and ``hydraulics`` (the current ``beta, kc, ctp, ps, m`` [SI]).

    ## What controllers are told
    ``env.unwrapped.nominal`` (a :class:`~dhc_env.core.PlantModel`) is the registered task's
    catalogue: the preset's cylinder and friction, the version's sensing and delay. Controllers
    built from the env are told it, never the env's actual parameters: ``cylinder=``,
    ``friction=``, ``sensing=``, ``delay=`` and ``drift=`` change the plant, not the catalogue.

    ## Arguments
    ```python
    >>> import gymnasium as gym
    >>> import dhc_env
    >>> env = gym.make("DHC-Step-v1", drift="oil_warmup")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["x"], env.unwrapped.delay
    ((8,), 0.0, (1, 1))

    ```
    * ``task``: ``"step"``, ``"ramp"``, ``"triangle"``, ``"tracking"`` or a
      :class:`~dhc_env.references.Reference`.
    * ``cylinder``: :class:`~dhc_env.params.CylinderParams` or a dict of fields to change.
    * ``friction``: :class:`~dhc_env.params.LuGreParams` or a dict of fields to change.
    * ``preset``: ``"default"`` (corrected), ``"paper"`` (vs = 0.1 m/s as printed) or
      ``"frictionless"`` (Fc = Fs = sigma0 = sigma1 = 0, sigma2 kept; a diagnostic plant whose
      catalogue, and so the nominal model, is frictionless too).
    * ``drift``: a scenario name (``"none"``, ``"warmup"``, ``"wear"``, ``"random"``,
      ``"oil_warmup"``, ``"payload"``, ``"supply_sag"``, ``"randomized"``), a
      :class:`~dhc_env.drift.DriftSpec` or its dict form, e.g.
      ``{"profiles": {"beta": {"kind": "constant", "scale": 0.7}}}``.
    * ``sensing``: ``"ideal"``, ``"realistic"``, a :class:`~dhc_env.params.SensingParams` or a dict
      of fields to change; default the version's (v0 ideal, v1 realistic).
    * ``delay``: actuation delay in control periods, an integer in [0, 50] or a ``(low, high)``
      pair drawn at each reset; default the version's (v0 0, v1 1).
    * ``version``: 0 or 1, the plant version whose catalogue is the nominal model (set by the ID).
    * ``sensor_noise``: v0 option, dict of standard deviations ``{"x": m, "v": m/s, "p": Pa}``
      added to exact signals (ideal sensing only); default none.
    * ``steps_per_rev``: stepper quantization (overrides ``cylinder.steps_per_rev``).
    * ``integrator``: ``"rk4"`` (default), ``"rk4_expz"``, ``"heun"``, ``"euler"``.
    * ``substeps``: integration steps per control period, in [1, 1000]; default 20.
    * ``dt``: control period [s], in [1e-5, 0.1]; default 1e-3.
    * ``duration``: episode length for which references and drift are tabulated [s]; default 2,
      at most 200 000 control periods.
    * ``random_init``: randomize the initial position.
    * ``render_mode``: ``None`` or ``"rgb_array"``.

    ## Version History
    * v1: realistic sensors (encoder, estimated velocity, pressure transducer, load cell),
      one period of actuation delay, hydraulic drift scenarios; controllers are told the catalogue
      model only.
    * v0: initial release, the paper's ideal plant (unchanged since).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}  # type: ignore[misc]  # gymnasium annotates it per instance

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
        sensing: str | SensingParams | Mapping[str, Any] | None = None,
        delay: int | tuple[int, int] | None = None,
        version: int = 0,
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
            sensing=sensing,
            delay=delay,
            version=version,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")

        self.config = config
        self.task_name, self.reference = config.task_name, config.reference
        self.cylinder: CylinderParams = config.cylinder
        self.friction: LuGreParams = config.friction  # the plant's, before drift
        self.sensing: SensingParams = config.sensing
        self.delay: tuple[int, int] = config.delay
        self.version: int = config.version
        self.nominal: PlantModel = config.nominal  # what controllers are told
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

    # ----- helpers ------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Current simulation time [s]."""
        return int(self._batch.k[0]) * self.dt

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state ``(x, v, p, z)`` [m, m/s, Pa, m]."""
        return self._batch.state[0].copy()

    def truth(self) -> dict[str, Any]:
        """The SI truth at the current observation: the ``info`` dict the last ``reset``/``step`` returned.

        For privileged references and diagnostics (a controller that reads it is marked so on the
        leaderboard); agents see only the observation.

        Returns
        -------
        dict
            A new dict: ``x, v, p, z, F_f, F_L``, the drifted ``friction`` and ``hydraulics``, ...
        """
        return self._batch.info(0)

    # ----- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode at rest (or at ``options["state"]``); draw references and drift.

        Implements ``gymnasium.Env.reset``; the options are listed in the class docstring.
        """
        super().reset(seed=seed)
        self._batch.reset_rows([0], [self.np_random], options)
        self._history.clear()
        return self._batch.obs[0].copy(), self._batch.info(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply ``u = ACTION_SCALE * clip(action)`` for one period ``dt``; see the class docstring.

        Implements ``gymnasium.Env.step``.
        """
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            a0 = float(action[0])  # fast path: what np.asarray(action, dtype=np.float64) gives
        else:
            a0 = _action_value(action)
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
