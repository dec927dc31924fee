"""The environment's configuration and what controllers are told (no Gymnasium import).

:class:`EnvConfig` resolves and validates the keyword arguments of :class:`~dhc_env.env.DHCEnv`
and :class:`~dhc_env.vector.DHCVectorEnv` (every error names the argument and its allowed range);
:class:`PlantModel` is the nominal (catalogue) model of a registered task, which controllers are
told instead of the plant's actual parameters.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .drift import SENSING_DRIFT_FIELDS, DriftSpec, make_drift
from .params import SENSING_PROFILES, CylinderParams, LuGreParams, SensingParams, is_real, paper_preset, short_repr
from .plant import METHODS
from .references import Reference
from .tasks import TASKS

__all__ = [
    "ACTION_SCALE",
    "MAX_DELAY",
    "MAX_TABLE_ROWS",
    "PRESETS",
    "STATE_LIMITS",
    "VERSIONS",
    "EnvConfig",
    "PlantModel",
    "initial_state",
    "preset_params",
]

#: Controller output u at action +1 [u]. One action unit is a mechanical command of
#: ``ACTION_SCALE k4 / k2`` = 2.9 mm of piston; no baseline controller exceeds 30 % of it on any task.
ACTION_SCALE: float = 5e-5

#: Longest actuation delay [control periods].
MAX_DELAY = 50
#: Most rows of a reference or drift table (``duration / dt + 1``): 200 s at 1 kHz.
MAX_TABLE_ROWS = 200_001

#: What each plant version is by default: its sensing profile and actuation delay [periods].
VERSIONS: dict[int, tuple[str, int]] = {0: ("ideal", 0), 1: ("realistic", 1)}


# ----------------------------------------------------------------------------------------------
# what controllers are told
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantModel:
    """The nominal (catalogue) model of a registered task: what a model-based controller is told.

    A controller built from an environment is told this model, never the environment's actual,
    mismatched or drifted parameters (see :attr:`EnvConfig.nominal`).

    Parameters
    ----------
    cylinder : CylinderParams
        Nominal cylinder parameters.
    friction : LuGreParams
        Nominal LuGre parameters.
    dt : float
        Control period [s].
    action_scale : float
        Controller output u at action +1 [u].
    sensing : SensingParams
        The sensors of the catalogue (their specifications, as a data sheet gives them).
    delay : int
        Nominal actuation delay [control periods].
    """

    cylinder: CylinderParams
    friction: LuGreParams
    dt: float
    action_scale: float = ACTION_SCALE
    sensing: SensingParams = SENSING_PROFILES["ideal"]
    delay: int = 0


#: The presets of ``preset=``: the catalogue each gives the plant and the nominal model (:func:`preset_params`).
PRESETS: tuple[str, ...] = ("default", "paper", "frictionless")


def preset_params(preset: str) -> tuple[CylinderParams, LuGreParams]:
    """The catalogue (cylinder, friction) of a preset: the plant's parameters and what controllers are told.

    Parameters
    ----------
    preset : str
        ``"default"`` (the corrected parameters), ``"paper"`` (``vs = 0.1`` m/s as printed,
        :func:`~dhc_env.params.paper_preset`) or ``"frictionless"`` (the default cylinder; LuGre
        with ``Fc = Fs = sigma0 = sigma1 = 0`` and the default viscous ``sigma2`` = 2000 N s/m,
        :meth:`~dhc_env.params.LuGreParams.frictionless`: a diagnostic plant whose catalogue is
        frictionless too, so that controllers are told the friction it has).

    Returns
    -------
    tuple of CylinderParams and LuGreParams
        The preset's parameters.

    Raises
    ------
    ValueError
        For another name.
    """
    if preset == "default":
        return CylinderParams(), LuGreParams()
    if preset == "paper":
        return paper_preset()
    if preset == "frictionless":
        return CylinderParams(), LuGreParams.frictionless(sigma2=LuGreParams().sigma2)
    raise ValueError(f"preset must be one of {list(PRESETS)}, got {short_repr(preset)}")


# ----------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------
def _coerce(kind: type, value: Any, name: str, base: Any = None) -> Any:
    """``value`` as a ``kind`` dataclass: itself, ``base`` (or the default) with a dict's fields changed."""
    if value is None:
        return kind() if base is None else base
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        bad = [k for k in value if not isinstance(k, str)]
        if bad:
            raise ValueError(f"{name}: field names must be strings, got {bad[0]!r}")
        try:
            return (kind() if base is None else base).replace(**dict(value))
        except ValueError as exc:  # a cross-field refusal (stability) names derived fields: say what was given
            msg = str(exc)
            if any(re.search(rf"\b{re.escape(k)}\b", msg) for k in value):
                raise
            given = ", ".join(f"{k}={v!r}" for k, v in value.items())
            raise ValueError(f"{name}: the given {given} is refused: {msg}") from None
    raise ValueError(f"{name} must be a {kind.__name__}, a dict of its fields or None, got {type(value).__name__}")


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _in_range(v: Any, low: float, high: float) -> bool:
    """Whether ``v`` is a real number in ``[low, high]`` (integers compared exactly: ``10**400`` is just out)."""
    return is_real(v) and bool(low <= v <= high)


def _delay_range(delay: Any) -> tuple[int, int]:
    """``delay=`` as ``(low, high)`` periods: an integer, or a pair drawn uniformly at each reset."""
    if _is_int(delay):
        lo = hi = int(delay)
    elif isinstance(delay, (tuple, list)) and len(delay) == 2 and all(_is_int(d) for d in delay):
        lo, hi = int(delay[0]), int(delay[1])
    else:
        raise ValueError(
            f"delay must be an integer in [0, {MAX_DELAY}] control periods or a (low, high) pair, "
            f"got {short_repr(delay)}"
        )
    if not 0 <= lo <= hi <= MAX_DELAY:
        raise ValueError(
            f"delay must lie in [0, {MAX_DELAY}] control periods with low <= high, got {short_repr(delay)}"
        )
    return lo, hi


def _task(task: Any) -> tuple[str, Reference]:
    """``task=`` as ``(task_name, reference)``: a registered task name or a :class:`Reference`."""
    if isinstance(task, str):
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; allowed: {sorted(TASKS)}")
        return task, TASKS[task].reference
    if isinstance(task, Reference):
        return type(task).__name__, task
    raise ValueError(f"task must be a task name {sorted(TASKS)} or a Reference, got {short_repr(task)}")


def _sensor_noise(sensor_noise: Any) -> dict[str, Any]:
    """``sensor_noise=`` checked: a dict of standard deviations per channel ``x`` [m], ``v`` [m/s], ``p`` [Pa]."""
    if sensor_noise is not None and not isinstance(sensor_noise, Mapping):
        raise ValueError(
            f"sensor_noise must be a dict {{'x': m, 'v': m/s, 'p': Pa}} or None, got {short_repr(sensor_noise)}"
        )
    noise = dict(sensor_noise or {})
    limits = {"x": (1e-3, "m"), "v": (1.0, "m/s"), "p": (1e7, "Pa")}
    for k, std in noise.items():
        if not isinstance(k, str) or k not in limits:
            raise ValueError(f"unknown sensor_noise channel {short_repr(k)}; allowed: ['p', 'v', 'x']")
        if not _in_range(std, 0.0, limits[k][0]):
            raise ValueError(
                f"sensor_noise[{k!r}] must be a finite standard deviation in [0, {limits[k][0]:g}] {limits[k][1]}, "
                f"got {short_repr(std)}"
            )
    return noise


def _sensing(sensing: Any, default: str, dt: float, noise: Mapping[str, Any]) -> SensingParams:
    """``sensing=`` as :class:`SensingParams` (``default``: the version's profile), its observer stable at ``dt``."""
    if isinstance(sensing, str):
        if sensing not in SENSING_PROFILES:
            raise ValueError(f"unknown sensing profile {short_repr(sensing)}; allowed: {sorted(SENSING_PROFILES)}")
        sens = SENSING_PROFILES[sensing]
    else:
        sens = _coerce(SensingParams, sensing, "sensing", SENSING_PROFILES[default])
    sens.observer_gains(float(dt))  # refuses an unstable observer
    if noise and not sens.is_ideal:
        raise ValueError(
            "sensor_noise is the v0 option for ideal sensing; with sensing models set their noise fields instead, "
            "e.g. sensing={'x_noise': 5e-8, 'p_noise': 1e4}"
        )
    return sens


@dataclass(frozen=True)
class EnvConfig:
    """The resolved, validated configuration of an environment (every sub-env of a vector env shares it).

    Build it with :meth:`create` from the keyword arguments documented in
    :class:`~dhc_env.env.DHCEnv`.

    Parameters
    ----------
    task_name : str
        Task name, or the class name of a custom reference.
    reference : Reference
        The reference generator.
    cylinder : CylinderParams
        Cylinder parameters of the plant.
    friction : LuGreParams
        Friction parameters of the plant, before drift.
    drift : DriftSpec
        The drift specification.
    noise : tuple of float
        v0 sensor-noise standard deviations of ``(x, v, p)`` [m, m/s, Pa].
    integrator : str
        Integrator name, a key of :data:`~dhc_env.plant.METHODS`.
    substeps : int
        Integration steps per control period.
    dt : float
        Control period [s].
    duration : float
        Episode length over which references and drift are tabulated [s].
    random_init : bool
        Whether the initial position is drawn.
    sensing : SensingParams
        The plant's sensors.
    delay : tuple of int
        Actuation delay range ``(low, high)`` [control periods]; equal ends for a fixed delay.
    version : int
        The plant version whose catalogue is the nominal model (:data:`VERSIONS`).
    nominal : PlantModel
        What controllers are told: the catalogue of the preset and version, whatever the plant is.
    """

    task_name: str
    reference: Reference
    cylinder: CylinderParams
    friction: LuGreParams
    drift: DriftSpec
    noise: tuple[float, float, float]
    integrator: str
    substeps: int
    dt: float
    duration: float
    random_init: bool
    sensing: SensingParams
    delay: tuple[int, int]
    version: int
    nominal: PlantModel

    @classmethod
    def create(
        cls,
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
    ) -> EnvConfig:
        """Resolve and validate the environment's keyword arguments (see :class:`~dhc_env.env.DHCEnv`).

        Parameters
        ----------
        task : str or Reference
            ``"step"``, ``"ramp"``, ``"triangle"``, ``"tracking"`` or a
            :class:`~dhc_env.references.Reference`. Default ``"step"``.
        cylinder : CylinderParams or mapping, optional
            The cylinder, or a dict of fields to change in the preset's. Default the preset's.
        friction : LuGreParams or mapping, optional
            The LuGre friction, or a dict of fields to change in the preset's. Default the preset's.
        preset : str
            ``"default"`` (corrected), ``"paper"`` (vs = 0.1 m/s as printed) or ``"frictionless"``:
            the base parameters and the catalogue of the nominal model. Default ``"default"``.
        drift : str, DriftSpec or mapping, optional
            A drift scenario name, a :class:`~dhc_env.drift.DriftSpec` or its dict form. Default
            ``"none"``.
        sensor_noise : mapping, optional
            v0 noise standard deviations ``{"x": m, "v": m/s, "p": Pa}`` added to exact signals
            (ideal sensing only). Default none.
        steps_per_rev : int, optional
            Stepper quantization [steps/rev]; overrides ``cylinder.steps_per_rev``.
        integrator : str
            ``"rk4"``, ``"rk4_expz"``, ``"heun"`` or ``"euler"``. Default ``"rk4"``.
        substeps : int
            Integration steps per control period, in [1, 1000]. Default 20.
        dt : float
            Control period [s], in [1e-5, 0.1]. Default 1e-3.
        duration : float
            Episode length for which references and drift are tabulated [s], in ``[dt, 200000 dt]``.
            Default 2.
        random_init : bool
            Randomize the initial position at each reset. Default False.
        sensing : str, SensingParams or mapping, optional
            ``"ideal"``, ``"realistic"``, a :class:`~dhc_env.params.SensingParams` or a dict of fields to
            change. Default the version's (v0 ideal, v1 realistic).
        delay : int or tuple of int, optional
            Actuation delay [control periods], an integer in [0, 50] or a ``(low, high)`` pair drawn
            at each reset. Default the version's (v0 0, v1 1).
        version : int
            Plant version, 0 or 1, whose catalogue is the nominal model. Default 0.

        Returns
        -------
        EnvConfig
            The validated, frozen configuration.

        Raises
        ------
        ValueError
            Naming the offending argument and its allowed range.
        """
        task_name, reference = _task(task)
        if not (_is_int(version) and int(version) in VERSIONS):
            raise ValueError(f"version must be one of {sorted(VERSIONS)}, got {short_repr(version)}")
        version = int(version)
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ValueError(f"preset must be 'default', 'paper' or 'frictionless', got {short_repr(preset)}")
        base_cyl, base_fric = preset_params(preset)
        cyl = _coerce(CylinderParams, cylinder, "cylinder", base_cyl)
        if steps_per_rev is not None:
            cyl = cyl.replace(steps_per_rev=steps_per_rev)
        fric = _coerce(LuGreParams, friction, "friction", base_fric)
        if not isinstance(integrator, str) or integrator not in METHODS:
            raise ValueError(f"unknown integrator {short_repr(integrator)}; allowed: {sorted(METHODS)}")
        if not _is_int(substeps) or not 1 <= substeps <= 1000:
            raise ValueError(f"substeps must be an integer in [1, 1000], got {short_repr(substeps)}")
        if not _in_range(dt, 1e-5, 0.1):
            raise ValueError(f"dt must be in [1e-05, 0.1] s, got {short_repr(dt)}")
        # compare before dividing: an infinite or huge duration is out of range, not an overflow
        if not (_in_range(duration, dt, MAX_TABLE_ROWS * dt) and round(float(duration) / dt) + 1 <= MAX_TABLE_ROWS):
            raise ValueError(
                f"duration must be in [dt, {(MAX_TABLE_ROWS - 1) * dt:g}] s (at most {MAX_TABLE_ROWS - 1} "
                f"control periods), got {short_repr(duration)}"
            )
        if not isinstance(random_init, (bool, np.bool_)):
            raise ValueError(f"random_init must be True or False, got {short_repr(random_init)}")
        noise = _sensor_noise(sensor_noise)
        default_sensing, default_delay = VERSIONS[version]
        sens = _sensing(sensing, default_sensing, dt, noise)
        delays = _delay_range(default_delay if delay is None else delay)
        nominal = PlantModel(
            base_cyl, base_fric, float(dt), ACTION_SCALE, SENSING_PROFILES[default_sensing], default_delay
        )
        return cls(
            task_name=task_name,
            reference=reference,
            cylinder=cyl,
            friction=fric,
            drift=make_drift(drift),
            noise=(float(noise.get("x", 0.0)), float(noise.get("v", 0.0)), float(noise.get("p", 0.0))),
            integrator=integrator,
            substeps=int(substeps),
            dt=float(dt),
            duration=float(duration),
            random_init=bool(random_init),
            sensing=sens,
            delay=delays,
            version=version,
            nominal=nominal,
        )

    @property
    def n_table(self) -> int:
        """Rows of the reference and drift tables drawn at a reset: ``duration / dt + 1``."""
        return round(self.duration / self.dt) + 1

    @property
    def has_noise(self) -> bool:
        """Whether observations carry the v0 sensor noise (drawn by the caller from the generator)."""
        return any(s != 0.0 for s in self.noise)

    @property
    def models_sensors(self) -> bool:
        """Whether the sensor models run (non-ideal sensing, or a drift of a sensing field)."""
        return not self.sensing.is_ideal or any(k in SENSING_DRIFT_FIELDS for k in self.drift.columns)

    def drift_nominal(self) -> dict[str, float]:
        """The plant's values of every field a drift may name (before drift) [SI]."""
        return {**self.friction.to_dict(), **self.cylinder.to_dict(), **self.sensing.to_dict()}


#: Largest magnitudes of a reset state ``(x, v, p, z)`` [m, m/s, Pa, m]: generous physical bounds (a state
#: beyond ``x_limit`` or ``ps`` terminates at the first step), small enough for a finite observation.
STATE_LIMITS = {"x": 1.0, "v": 10.0, "p": 1e9, "z": 1e-2}


def initial_state(value: Any) -> np.ndarray:
    """``options["state"]`` as 4 floats inside the safe range, or a ValueError naming the entry and range.

    Parameters
    ----------
    value : Any
        What the caller passed: 4 real numbers ``(x [m], v [m/s], p [Pa], z [m])``.

    Returns
    -------
    numpy.ndarray
        The state, float64, shape ``(4,)``.

    Raises
    ------
    ValueError
        Unless ``value`` is 4 real numbers (not strings, complex numbers or objects) within
        :data:`STATE_LIMITS`.
    """
    units = ("m", "m/s", "Pa", "m")
    ranges = ", ".join(f"|{k}| <= {b:g} {u}" for (k, b), u in zip(STATE_LIMITS.items(), units, strict=True))
    s0 = None
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "biuf":  # strings, complex numbers and objects are refused, not converted
            s0 = raw.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        pass
    if s0 is None or s0.shape != (4,) or not np.all(np.isfinite(s0)):
        raise ValueError(
            f"options['state'] must be 4 finite numbers (x, v, p, z) with {ranges}, got {short_repr(value)}"
        )
    for name, val, bound in zip("xvpz", s0, STATE_LIMITS.values(), strict=True):
        if abs(val) > bound:
            raise ValueError(f"options['state'] {name} must be in [-{bound:g}, {bound:g}] (SI), got {val!r}")
    return s0
