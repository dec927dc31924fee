"""The Gymnasium environment of the digital hydraulic cylinder (one class for every task)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .drift import DriftSpec, make_drift
from .params import FRICTION_FIELDS, CylinderParams, LuGreParams, paper_preset
from .plant import FRICTION_COLS, METHODS, friction_force, pack_params, step_batch
from .references import TASKS, Reference

__all__ = ["ACTION_SCALE", "OBS_NAMES", "OBS_SCALES", "OBS_UNITS", "DHCEnv"]

#: Controller output u at action +1 [u]. One action unit is a mechanical command of
#: ``ACTION_SCALE k4 / k2`` = 2.9 mm of piston; no baseline controller exceeds 30 % of it on any task.
ACTION_SCALE: float = 5e-5

#: Names, scales (SI value of 1.0) and units of the observation entries.
OBS_NAMES: tuple[str, ...] = ("error", "x_ref", "v_ref", "a_ref", "x", "v", "p", "F_L")
OBS_SCALES: np.ndarray = np.array([1e-5, 1e-4, 1e-4, 1e-2, 1e-4, 1e-3, 1e6, 100.0])
OBS_UNITS: tuple[str, ...] = ("m", "m", "m/s", "m/s^2", "m", "m/s", "Pa", "N")

#: Scale of the tracking error in the reward [m].
REWARD_ERROR_SCALE = 1e-5
#: Weight of the control-effort term of the reward [-].
REWARD_ACTION_WEIGHT = 1e-3
#: Reward given once when the episode terminates on leaving the safe range [-].
TERMINATION_PENALTY = 1e4


def _coerce(kind: type, value: Any, name: str) -> Any:
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        return kind().replace(**dict(value))
    raise ValueError(f"{name} must be a {kind.__name__}, a dict of its fields or None, got {type(value).__name__}")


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
    ``DHC-Triangle-v0`` and ``DHC-Tracking-v0``.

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
        if isinstance(task, str):
            if task not in TASKS:
                raise ValueError(f"unknown task {task!r}; allowed: {sorted(TASKS)}")
            self.task_name, self.reference = task, TASKS[task]
        elif isinstance(task, Reference):
            self.task_name, self.reference = type(task).__name__, task
        else:
            raise ValueError(f"task must be a task name {sorted(TASKS)} or a Reference, got {task!r}")
        if preset not in ("default", "paper"):
            raise ValueError(f"preset must be 'default' or 'paper', got {preset!r}")
        base_cyl, base_fric = paper_preset() if preset == "paper" else (CylinderParams(), LuGreParams())
        cyl = base_cyl if cylinder is None else _coerce(CylinderParams, cylinder, "cylinder")
        if steps_per_rev is not None:
            cyl = cyl.replace(steps_per_rev=steps_per_rev)
        fric = base_fric if friction is None else (
            base_fric.replace(**dict(friction)) if isinstance(friction, Mapping) else _coerce(LuGreParams, friction, "friction")
        )
        if integrator not in METHODS:
            raise ValueError(f"unknown integrator {integrator!r}; allowed: {sorted(METHODS)}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= 100000:
            raise ValueError(f"substeps must be an integer in [1, 100000], got {substeps!r}")
        if not (isinstance(dt, (int, float)) and 0 < dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {dt!r}")
        if not (isinstance(duration, (int, float)) and duration >= dt):
            raise ValueError(f"duration must be >= dt = {dt} s, got {duration!r}")
        noise = dict(sensor_noise or {})
        for k, std in noise.items():
            if k not in ("x", "v", "p"):
                raise ValueError(f"unknown sensor_noise channel {k!r}; allowed: ['p', 'v', 'x']")
            if not (isinstance(std, (int, float)) and np.isfinite(std) and std >= 0):
                raise ValueError(f"sensor_noise[{k!r}] must be a finite standard deviation >= 0, got {std!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")

        self.cylinder: CylinderParams = cyl
        self.friction: LuGreParams = fric  # nominal: what controllers are told
        self.drift: DriftSpec = make_drift(drift)
        self.integrator, self.substeps, self.dt, self.duration = integrator, int(substeps), float(dt), float(duration)
        self.random_init = bool(random_init)
        self.render_mode = render_mode
        self._noise = np.array([noise.get("x", 0.0), noise.get("v", 0.0), noise.get("p", 0.0)])
        self._method = METHODS[integrator]
        self._n_table = round(self.duration / self.dt) + 1

        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBS_NAMES),), dtype=np.float32)

        self._state = np.zeros((1, 4))
        self._prm = pack_params(cyl, fric)
        self._u = np.zeros(1)
        self._load = np.zeros(1)
        self._ff = np.zeros(1)
        self._k = 0
        self._ref_table = np.zeros((self._n_table, 4))
        self._drift_table: np.ndarray | None = None
        self._meas = np.zeros(3)
        self._obs = np.zeros(len(OBS_NAMES), dtype=np.float32)
        self._history: list[tuple[float, float, float, float, float]] = []
        self._renderer: Any = None

    # ----- helpers ------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Current simulation time [s]."""
        return self._k * self.dt

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state ``(x, v, p, z)`` [m, m/s, Pa, m]."""
        return self._state[0].copy()

    def _ref_row(self, k: int) -> np.ndarray:
        if k < self._n_table:
            return self._ref_table[k]
        if self.reference.randomized:  # past the tabulated horizon a random reference holds
            row = self._ref_table[-1].copy()
            row[1:3] = 0.0
            return row
        return self.reference.table(np.array([k * self.dt]))[0]

    def _friction_row(self, k: int) -> np.ndarray:
        assert self._drift_table is not None
        return self._drift_table[min(k, self._n_table - 1)]

    def _observe(self) -> np.ndarray:
        s = self._state[0]
        meas = s[:3].copy()
        if self._noise.any():
            meas += self._noise * self.np_random.standard_normal(3)
        ref = self._ref_row(self._k)
        o = self._obs
        o[0] = (ref[0] - meas[0]) / OBS_SCALES[0]
        o[1] = ref[0] / OBS_SCALES[1]
        o[2] = ref[1] / OBS_SCALES[2]
        o[3] = ref[2] / OBS_SCALES[3]
        o[4] = meas[0] / OBS_SCALES[4]
        o[5] = meas[1] / OBS_SCALES[5]
        o[6] = meas[2] / OBS_SCALES[6]
        o[7] = ref[3] / OBS_SCALES[7]
        return o.copy()

    def _info(self) -> dict[str, Any]:
        s = self._state[0]
        ref = self._ref_row(self._k)
        fr = self._prm[0, FRICTION_COLS]
        return {
            "t": self._k * self.dt,
            "x": float(s[0]),
            "v": float(s[1]),
            "p": float(s[2]),
            "z": float(s[3]),
            "F_f": float(self._ff[0]),
            "u": float(self._u[0]),
            "x_ref": float(ref[0]),
            "v_ref": float(ref[1]),
            "F_L": float(ref[3]),
            "friction": dict(zip(FRICTION_FIELDS, fr.tolist(), strict=True)),
        }

    # ----- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode at rest (or at ``options["state"]``); draw references and drift."""
        super().reset(seed=seed)
        self._k = 0
        t = np.arange(self._n_table) * self.dt
        # fixed draw order: reference, drift, initial state (same seed, same episode)
        self._ref_table = self.reference.table(t, self.np_random)
        self._drift_table = None if self.drift.is_identity else self.drift.table(self.friction, t, self.np_random)
        self._prm[0, FRICTION_COLS] = self.friction.as_array() if self._drift_table is None else self._drift_table[0]
        self._state[:] = 0.0
        if self.random_init:
            self._state[0, 0] = self.np_random.uniform(-5e-6, 5e-6)
        if options and "state" in options:
            s0 = np.asarray(options["state"], dtype=np.float64)
            if s0.shape != (4,) or not np.all(np.isfinite(s0)):
                raise ValueError(f"options['state'] must be 4 finite numbers (x, v, p, z), got {options['state']!r}")
            self._state[0] = s0
        self._u[0] = 0.0
        self._load[0] = self._ref_table[0, 3]
        self._ff[:] = 0.0
        self._ff[0] = self._friction_now()
        self._history.clear()
        obs = self._observe()
        self._last_obs = obs
        return obs, self._info()

    def _friction_now(self) -> float:
        return float(friction_force(self._state, self._prm)[0])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply ``u = ACTION_SCALE * clip(action)`` for one period ``dt``; see the class docstring."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape not in ((1,), ()):
            raise ValueError(f"action must have shape (1,), got shape {a.shape}")
        a0 = float(a.reshape(-1)[0])
        if not np.isfinite(a0):
            raise ValueError(f"action must be finite, got {a0!r} (allowed range [-1, 1], clipped)")
        a0 = min(1.0, max(-1.0, a0))
        k = self._k
        if self._drift_table is not None:
            self._prm[0, FRICTION_COLS] = self._friction_row(k)
        self._u[0] = ACTION_SCALE * a0
        self._load[0] = self._ref_row(k)[3]
        step_batch(self._state, self._u, self._load, self._prm, self.dt, self.substeps, self._method, self._ff)
        self._k = k + 1
        s = self._state[0]
        ref = self._ref_row(self._k)
        reason = ""
        if not np.all(np.isfinite(s)):
            reason = "non_finite"
        elif abs(s[0]) > self.cylinder.x_limit:
            reason = "position_limit"
        elif abs(s[2]) > self.cylinder.ps:
            reason = "pressure_limit"
        if reason:
            if reason == "non_finite":
                obs = self._last_obs
            else:
                with np.errstate(over="ignore", invalid="ignore"):
                    obs = self._observe()
                if not np.all(np.isfinite(obs)):  # a diverged state overflows float32: keep obs finite
                    obs = self._last_obs
            reward = -TERMINATION_PENALTY
        else:
            obs = self._observe()
            reward = -abs(ref[0] - s[0]) / REWARD_ERROR_SCALE - REWARD_ACTION_WEIGHT * a0 * a0
        self._last_obs = obs
        info = self._info()
        if reason:
            info["termination_reason"] = reason
        if self.render_mode is not None:
            self._history.append((info["t"], info["x"], info["x_ref"], info["F_f"], info["u"]))
        return obs, float(reward), bool(reason), False, info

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
