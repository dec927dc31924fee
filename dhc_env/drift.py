"""Drift: how the plant's parameters change with temperature, wear and payload.

A :class:`DriftSpec` gives, per parameter, a :class:`Profile`: a multiplicative factor over the
time of an episode,

    theta(t) = theta_nominal * scale * (1 + amplitude * shape(t)),

where ``shape`` is one of :data:`PROFILE_KINDS`. Any numeric field of a profile may be given as a
``(low, high)`` pair instead of a number: it is then drawn uniformly at every reset, which is the
across-episode randomization used for training. Draws come from the generator the environment
passes in (its ``np_random``), so a seed fixes them.

The parameters that can drift (:data:`DRIFT_FIELDS`, in the order of their draws):

* friction, :data:`~dhc_env.params.FRICTION_FIELDS`: ``Fc, Fs, vs, sigma0, sigma1, sigma2``;
* hydraulics, :data:`HYDRAULIC_FIELDS`: ``beta`` (effective bulk modulus), ``kc`` and ``ctp``
  (valve flow-pressure coefficient and cylinder leakage), ``ps`` (supply pressure) and ``m``
  (moving mass) of :class:`~dhc_env.params.CylinderParams`;
* sensing, :data:`SENSING_DRIFT_FIELDS`: the noise levels and the load-cell offset of
  :class:`~dhc_env.params.SensingParams`.

After drifting, ``Fs`` is kept ``>= Fc`` (stiction never falls below Coulomb friction) and every
parameter stays positive (factors are floored at 1 % of nominal). The termination limit
``|p| <= ps`` stays at the nominal supply pressure.

Named scenarios (:data:`SCENARIOS`), for reproducible evaluation:

``none``
    No drift.
``warmup``
    Machine warm-up: Fc and Fs +40 %, sigma0 x2, linear over 2 s.
``wear``
    A worn seal: Coulomb friction +30 %, stiction +15 % (the Stribeck excess shrinks), bristles
    30 % softer, viscous friction +50 %, constant over the episode.
``random``
    Training randomization of friction: every parameter's scale drawn in [0.7, 1.4] (vs in
    [0.5, 2]) and a linear drift of Fc, Fs and sigma0 of -10 %..+40 % over 2 s, drawn at each reset.
``oil_warmup``
    The oil warms up: effective bulk modulus -30 % (entrained air, temperature) and the laminar
    leakages ``kc`` and ``ctp`` x2.5 (viscosity roughly halves per 15-20 K), linear over 2 s.
``payload``
    A heavier payload: moving mass +50 %, constant.
``supply_sag``
    Supply pressure sagging under flow demand: ``ps`` -15 %, constant.
``randomized``
    Training randomization of everything at once: the ``random`` friction draws, bulk modulus
    x[0.65, 1.05], leakages x[1, 3], supply pressure x[0.8, 1.05], mass x[0.9, 1.6], and the sensor
    noise levels x[0.5, 2] and load-cell offset x[0, 2] of the env's sensing profile.

The drift time scale is compressed: a real warm-up takes minutes to hours, here it runs within a
2-s episode so that one episode shows it (see ``docs/parameters.md``).

This module has no Gymnasium import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .params import FRICTION_FIELDS, LuGreParams, Range, short_repr

__all__ = [
    "DRIFT_FIELDS",
    "HYDRAULIC_FIELDS",
    "PROFILE_KINDS",
    "PROFILE_RANGES",
    "SCENARIOS",
    "SENSING_DRIFT_FIELDS",
    "DriftSpec",
    "Profile",
    "box_corner",
    "box_face",
    "make_drift",
]

#: Cylinder fields that can drift (:class:`~dhc_env.params.CylinderParams`).
HYDRAULIC_FIELDS: tuple[str, ...] = ("beta", "kc", "ctp", "ps", "m")
#: Sensing fields that can drift (:class:`~dhc_env.params.SensingParams`).
SENSING_DRIFT_FIELDS: tuple[str, ...] = ("x_noise", "p_noise", "load_noise", "load_offset")
#: Every parameter a drift spec may name, in the order of its draws (friction first, as in v0).
DRIFT_FIELDS: tuple[str, ...] = FRICTION_FIELDS + HYDRAULIC_FIELDS + SENSING_DRIFT_FIELDS

#: Shapes ``shape(t)`` of a profile; ``T`` is its ``duration`` [s], ``t0`` its ``start`` [s].
PROFILE_KINDS: dict[str, str] = {
    "constant": "shape = 0 (the factor is `scale`)",
    "linear": "shape = clip((t - t0) / T, 0, 1)",
    "exp": "shape = 1 - exp(-(t - t0) / T) for t >= t0 (saturating warm-up)",
    "step": "shape = 1 for t >= t0, else 0",
    "sine": "shape = sin(2 pi (t - t0) / T)",
    "random_walk": "shape = W(t) / sqrt(T), W a Wiener process drawn per episode",
}

Number = float | tuple[float, float]

#: Allowed range of each numeric field of a :class:`Profile` (of both ends of a ``(low, high)`` pair).
#: A factor ``scale (1 + amplitude shape)`` below 1 % is floored there; the scale reaches 1e12 for
#: stiffness studies (the kernel bounds the work of a step however stiff the drifted plant is).
PROFILE_RANGES: dict[str, Range] = {
    "amplitude": Range(-100.0, 100.0, "-"),
    "scale": Range(0.0, 1e12, "-", low_open=True),
    "duration": Range(1e-6, 1e4, "s"),
    "start": Range(-1e4, 1e4, "s"),
}


def _is_number(value: Any) -> bool:
    """Whether ``value`` is a Python int or float (bools excluded): what a profile's JSON form holds."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _draw(value: Number, rng: np.random.Generator | None) -> float:
    if isinstance(value, tuple):
        lo, hi = value
        if rng is None:
            return 0.5 * (lo + hi)
        return float(rng.uniform(lo, hi))
    return float(value)


@dataclass(frozen=True)
class Profile:
    """Multiplicative drift of one parameter over an episode.

    ``factor(t) = scale * (1 + amplitude * shape(t))``; ``shape`` per :data:`PROFILE_KINDS`.

    Parameters
    ----------
    kind : str
        One of :data:`PROFILE_KINDS`.
    amplitude : float or (float, float)
        Relative change at full shape [-]; a pair draws it uniformly per episode. Default 0.
        Allowed: [-100, 100] (the factor is floored at 0.01).
    scale : float or (float, float)
        Constant factor [-]; a pair draws it per episode. Default 1. Allowed: (0, 1e12].
    duration : float or (float, float)
        Time constant, ramp time or period T [s]. Default 2. Allowed: [1e-6, 1e4] s.
    start : float or (float, float)
        Onset t0 [s]. Default 0. Allowed: [-1e4, 1e4] s.

    Raises
    ------
    ValueError
        For an unknown kind, or a field that is not a number or ``(low, high)`` pair within its
        range (:data:`PROFILE_RANGES`); the message names the field and its range.
    """

    kind: str = "constant"
    amplitude: Number = 0.0
    scale: Number = 1.0
    duration: Number = 2.0
    start: Number = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in PROFILE_KINDS:
            raise ValueError(f"unknown drift profile kind {short_repr(self.kind)}; allowed: {sorted(PROFILE_KINDS)}")
        for f, rng in PROFILE_RANGES.items():
            val = getattr(self, f)
            allowed = f"a number in {rng.describe()} or a (low, high) pair of them"
            if not (_is_number(val) or (isinstance(val, tuple) and len(val) == 2)):
                raise ValueError(f"Profile.{f} must be {allowed}, got {short_repr(val)}")
            for x in val if isinstance(val, tuple) else (val,):
                if not _is_number(x) or (isinstance(x, float) and not math.isfinite(x)):
                    raise ValueError(f"Profile.{f} must be finite numbers: {allowed}, got {short_repr(val)}")
                if not rng.contains(x):
                    raise ValueError(f"Profile.{f} must be {allowed}, got {short_repr(val)}")
            if isinstance(val, tuple) and val[0] > val[1]:
                raise ValueError(f"Profile.{f} range must have low <= high, got {short_repr(val)}")

    @property
    def is_identity(self) -> bool:
        """True when the factor is 1 at all times."""
        return self.scale == 1.0 and (self.kind == "constant" or self.amplitude == 0.0)

    @property
    def randomized(self) -> bool:
        """True when :meth:`factors` draws from the generator: a ``(low, high)`` field or a random walk."""
        return self.kind == "random_walk" or any(
            isinstance(getattr(self, f), tuple) for f in ("amplitude", "scale", "duration", "start")
        )

    def factors(self, t: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Factor at times ``t`` [s] (increasing, evenly spaced), drawing random fields from ``rng``.

        Parameters
        ----------
        t : numpy.ndarray
            Times since the reset [s], increasing and evenly spaced, shape ``(T,)``.
        rng : numpy.random.Generator or None
            Draws each ``(low, high)`` field (uniform) and the random walk's increments. With None,
            a ``(low, high)`` field takes its midpoint; a ``random_walk`` profile then raises.

        Returns
        -------
        numpy.ndarray
            The multiplicative factor ``scale (1 + amplitude shape(t - start))`` [-] at each time,
            shape ``(T,)``.

        Raises
        ------
        ValueError
            For a ``random_walk`` profile without ``rng``.
        """
        scale = _draw(self.scale, rng)
        amp = _draw(self.amplitude, rng)
        T = _draw(self.duration, rng)
        t0 = _draw(self.start, rng)
        tau = t - t0
        if self.kind == "constant":
            shape = np.zeros_like(t)
        elif self.kind == "linear":
            shape = np.clip(tau / T, 0.0, 1.0)
        elif self.kind == "exp":
            shape = np.where(tau >= 0, 1.0 - np.exp(-np.maximum(tau, 0.0) / T), 0.0)
        elif self.kind == "step":
            shape = (tau >= 0).astype(float)
        elif self.kind == "sine":
            shape = np.sin(2 * np.pi * tau / T)
        else:  # random_walk
            if rng is None:
                raise ValueError("a random_walk profile needs a random generator")
            dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
            steps = rng.normal(0.0, math.sqrt(dt), size=len(t))
            steps[tau < 0] = 0.0
            if len(t):
                steps[0] = 0.0
            shape = np.cumsum(steps) / math.sqrt(T)
        return scale * (1.0 + amp * shape)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form (pairs become lists)."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}


@dataclass(frozen=True)
class DriftSpec:
    """Drift of the plant's parameters; parameters not named keep their nominal value.

    Parameters
    ----------
    profiles : mapping of str to Profile
        Keys among :data:`DRIFT_FIELDS` (friction, hydraulic and sensing fields).
    name : str
        A label carried into ``info`` and results. Default ``"custom"``.
    """

    profiles: Mapping[str, Profile] = field(default_factory=dict)
    name: str = "custom"

    def __post_init__(self) -> None:
        if not isinstance(self.profiles, Mapping):
            raise ValueError(
                f"drift profiles must be a dict of parameter name to profile, got {type(self.profiles).__name__}"
            )
        for k, prof in self.profiles.items():
            if k not in DRIFT_FIELDS:
                raise ValueError(f"unknown drift parameter {k!r} in drift spec; allowed: {list(DRIFT_FIELDS)}")
            if not isinstance(prof, Profile):
                raise ValueError(f"drift profile for {k!r} must be a Profile, got {type(prof).__name__}")
        if not isinstance(self.name, str):
            raise ValueError(f"drift name must be a string, got {self.name!r}")
        object.__setattr__(self, "profiles", dict(self.profiles))

    @property
    def is_identity(self) -> bool:
        """True when no parameter ever changes."""
        return all(p.is_identity for p in self.profiles.values())

    @property
    def randomized(self) -> bool:
        """True when :meth:`table` draws from the generator (a new draw at each reset)."""
        return any(not p.is_identity and p.randomized for p in self.profiles.values())

    @property
    def columns(self) -> tuple[str, ...]:
        """The fields :meth:`table` tabulates, in :data:`DRIFT_FIELDS` order.

        All six friction fields when any of them drifts (so that ``Fs >= Fc`` can be kept), then
        each drifting hydraulic or sensing field.
        """
        moving = {k for k, p in self.profiles.items() if not p.is_identity}
        fric = FRICTION_FIELDS if moving & set(FRICTION_FIELDS) else ()
        return fric + tuple(k for k in HYDRAULIC_FIELDS + SENSING_DRIFT_FIELDS if k in moving)

    def table(
        self, nominal: LuGreParams | Mapping[str, float], t: np.ndarray, rng: np.random.Generator | None
    ) -> np.ndarray:
        """Drifted parameters at times ``t``, one column per field of :attr:`columns`.

        Parameters
        ----------
        nominal : LuGreParams or mapping of str to float
            The nominal values of (at least) the fields of :attr:`columns` [SI].
        t : numpy.ndarray
            Times [s], shape ``(n,)``, evenly spaced.
        rng : numpy.random.Generator or None
            Generator for the random fields (``np_random`` of the env).

        Returns
        -------
        numpy.ndarray
            ``(n, len(columns))`` array [SI].
        """
        values = nominal.to_dict() if isinstance(nominal, LuGreParams) else nominal
        cols = self.columns
        out = np.tile(np.array([float(values[k]) for k in cols], dtype=np.float64), (len(t), 1))
        for j, name in enumerate(cols):  # fixed order: same draws for the same seed
            prof = self.profiles.get(name)
            if prof is not None and not prof.is_identity:
                out[:, j] *= np.maximum(prof.factors(t, rng), 0.01)
        if cols[:1] == ("Fc",):
            out[:, 1] = np.maximum(out[:, 1], out[:, 0])  # Fs >= Fc
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form."""
        return {"name": self.name, "profiles": {k: p.to_dict() for k, p in sorted(self.profiles.items())}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DriftSpec:
        """Inverse of :meth:`to_dict`; errors name the offending field.

        Parameters
        ----------
        data : mapping
            ``{"name": str, "profiles": {field: {"kind": ..., "scale": ..., ...}}}``.

        Returns
        -------
        DriftSpec
            The spec.

        Raises
        ------
        ValueError
            For a malformed dict.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"drift must be a dict with 'profiles', got {type(data).__name__}")
        unknown = sorted(set(map(str, data)) - {"name", "profiles"})
        if unknown:
            raise ValueError(f"unknown drift key(s) {unknown}; allowed: ['name', 'profiles']")
        profiles = data.get("profiles", {})
        if not isinstance(profiles, Mapping):
            raise ValueError(
                f"drift['profiles'] must be a dict of parameter name to profile dict, got {type(profiles).__name__}"
            )
        allowed = [f.name for f in fields(Profile)]

        def prof(key: Any, d: Any) -> Profile:
            if isinstance(d, Profile):
                return d
            if not isinstance(d, Mapping):
                raise ValueError(f"drift['profiles'][{key!r}] must be a dict of {allowed}, got {d!r}")
            bad = sorted(str(k) for k in d if k not in allowed)
            if bad:
                raise ValueError(f"unknown field(s) {bad} in drift['profiles'][{key!r}]; allowed: {allowed}")
            given: dict[str, Any] = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
            try:
                return Profile(**given)
            except ValueError as err:
                raise ValueError(f"drift['profiles'][{key!r}]: {err}") from None

        return cls({k: prof(k, v) for k, v in profiles.items()}, name=data.get("name", "custom"))


SCENARIOS: dict[str, DriftSpec] = {
    "none": DriftSpec({}, name="none"),
    "warmup": DriftSpec(
        {
            "Fc": Profile("linear", amplitude=0.4, duration=2.0),
            "Fs": Profile("linear", amplitude=0.4, duration=2.0),
            "sigma0": Profile("linear", amplitude=1.0, duration=2.0),
        },
        name="warmup",
    ),
    "wear": DriftSpec(
        {
            "Fc": Profile("constant", scale=1.3),
            "Fs": Profile("constant", scale=1.15),
            "sigma0": Profile("constant", scale=0.7),
            "sigma2": Profile("constant", scale=1.5),
        },
        name="wear",
    ),
    "random": DriftSpec(
        {
            "Fc": Profile("linear", scale=(0.7, 1.4), amplitude=(-0.1, 0.4), duration=2.0),
            "Fs": Profile("linear", scale=(0.7, 1.4), amplitude=(-0.1, 0.4), duration=2.0),
            "vs": Profile("constant", scale=(0.5, 2.0)),
            "sigma0": Profile("linear", scale=(0.7, 1.4), amplitude=(-0.1, 0.4), duration=2.0),
            "sigma1": Profile("constant", scale=(0.7, 1.4)),
            "sigma2": Profile("constant", scale=(0.7, 1.4)),
        },
        name="random",
    ),
    "oil_warmup": DriftSpec(
        {
            "beta": Profile("linear", amplitude=-0.3, duration=2.0),
            "kc": Profile("linear", amplitude=1.5, duration=2.0),
            "ctp": Profile("linear", amplitude=1.5, duration=2.0),
        },
        name="oil_warmup",
    ),
    "payload": DriftSpec({"m": Profile("constant", scale=1.5)}, name="payload"),
    "supply_sag": DriftSpec({"ps": Profile("constant", scale=0.85)}, name="supply_sag"),
}
SCENARIOS["randomized"] = DriftSpec(
    {
        **SCENARIOS["random"].profiles,
        "beta": Profile("constant", scale=(0.65, 1.05)),
        "kc": Profile("constant", scale=(1.0, 3.0)),
        "ctp": Profile("constant", scale=(1.0, 3.0)),
        "ps": Profile("constant", scale=(0.8, 1.05)),
        "m": Profile("constant", scale=(0.9, 1.6)),
        "x_noise": Profile("constant", scale=(0.5, 2.0)),
        "p_noise": Profile("constant", scale=(0.5, 2.0)),
        "load_noise": Profile("constant", scale=(0.5, 2.0)),
        "load_offset": Profile("constant", scale=(0.01, 2.0)),
    },
    name="randomized",
)


#: Per hydraulic field, the end of its range that makes the plant softer (less stiffness, margin or supply).
_SOFT_END: dict[str, str] = {"beta": "low", "kc": "high", "ctp": "high", "ps": "low", "m": "high"}


def box_corner(soft: bool, scenario: str = "randomized") -> dict[str, Any]:
    """A corner of the training distribution's hydraulic box, as a constant drift (dict form).

    The ``randomized`` scenario (:data:`SCENARIOS`), on which the shipped agents train, draws each
    hydraulic scale (:data:`HYDRAULIC_FIELDS`) from a range; the *soft* corner takes every field at the end
    that lowers the loop's stiffness or margin (bulk modulus and supply pressure low; leakages and
    mass high), the *stiff* corner the other end. Robust-control practice checks a design at the
    vertices of its uncertainty box; the ``validation`` suite of :mod:`dhc_bench.eval.suite` does so
    for learned agents.

    Parameters
    ----------
    soft : bool
        Which corner.
    scenario : str
        A scenario that draws every field of :data:`HYDRAULIC_FIELDS` from a range.

    Returns
    -------
    dict
        ``{"name", "profiles"}``, the dict form of a :class:`~dhc_env.drift.DriftSpec`.
    """
    box = make_drift(scenario).profiles
    profiles = {}
    for f in HYDRAULIC_FIELDS:
        low, high = box[f].scale  # type: ignore[misc]
        low_end = (_SOFT_END[f] == "low") == soft
        profiles[f] = {"kind": "constant", "scale": float(low if low_end else high)}
    return {"name": f"box_{'soft' if soft else 'stiff'}", "profiles": profiles}


def box_face(field_name: str, scenario: str = "randomized") -> dict[str, Any]:
    """One hydraulic field of the training box at its soft end, the others nominal (dict-form drift).

    Parameters
    ----------
    field_name : str
        One of ``beta``, ``kc``, ``ctp``, ``ps``, ``m``.
    scenario : str
        As in :func:`box_corner`.

    Returns
    -------
    dict
        ``{"name", "profiles"}``, the dict form of a :class:`~dhc_env.drift.DriftSpec`.
    """
    if field_name not in HYDRAULIC_FIELDS:
        raise ValueError(f"unknown box field {field_name!r}; allowed: {list(HYDRAULIC_FIELDS)}")
    return {"name": f"face_{field_name}", "profiles": {field_name: box_corner(True, scenario)["profiles"][field_name]}}


def make_drift(drift: str | DriftSpec | Mapping[str, Any] | None) -> DriftSpec:
    """Resolve a scenario name, a spec, its dict form or ``None`` (no drift) to a :class:`DriftSpec`.

    Parameters
    ----------
    drift : str, DriftSpec, mapping or None
        What the user passed as ``drift=``.

    Raises
    ------
    ValueError
        For an unknown scenario name or a malformed spec.
    """
    if drift is None:
        return SCENARIOS["none"]
    if isinstance(drift, DriftSpec):
        return drift
    if isinstance(drift, str):
        if drift not in SCENARIOS:
            raise ValueError(f"unknown drift scenario {drift!r}; allowed: {sorted(SCENARIOS)}")
        return SCENARIOS[drift]
    if isinstance(drift, Mapping):
        return DriftSpec.from_dict(drift)
    raise ValueError(f"drift must be a scenario name {sorted(SCENARIOS)}, a DriftSpec or a dict, got {drift!r}")
