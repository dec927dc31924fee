"""Friction drift: how the LuGre parameters change with temperature and wear.

A :class:`DriftSpec` gives, per friction parameter (``Fc, Fs, vs, sigma0, sigma1, sigma2``), a
:class:`Profile`: a multiplicative factor over the time of an episode,

    theta(t) = theta_nominal * scale * (1 + amplitude * shape(t)),

where ``shape`` is one of :data:`PROFILE_KINDS`. Any numeric field of a profile may be given as a
``(low, high)`` pair instead of a number: it is then drawn uniformly at every reset, which is the
across-episode randomization used for training. Draws come from the generator the environment
passes in (its ``np_random``), so a seed fixes them.

After drifting, ``Fs`` is kept ``>= Fc`` (stiction never falls below Coulomb friction) and every
parameter stays positive (factors are floored at 1 % of nominal).

Named scenarios (:data:`SCENARIOS`), for reproducible evaluation:

``none``
    No drift.
``warmup``
    Machine warm-up: Fc and Fs +40 %, sigma0 x2, linear over 2 s.
``wear``
    A worn seal: Coulomb friction +30 %, stiction +15 % (the Stribeck excess shrinks), bristles
    30 % softer, viscous friction +50 %, constant over the episode.
``random``
    Training randomization: every parameter's scale drawn in [0.7, 1.4] (vs in [0.5, 2]) and a
    linear drift of Fc, Fs and sigma0 of -10 %..+40 % over 2 s, drawn at each reset.

This module has no Gymnasium import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .params import FRICTION_FIELDS, LuGreParams

__all__ = ["PROFILE_KINDS", "SCENARIOS", "DriftSpec", "Profile", "make_drift"]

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


def _draw(name: str, value: Number, rng: np.random.Generator | None) -> float:
    if isinstance(value, tuple):
        lo, hi = value
        if rng is None:
            return 0.5 * (lo + hi)
        return float(rng.uniform(lo, hi))
    return float(value)


@dataclass(frozen=True)
class Profile:
    """Multiplicative drift of one friction parameter over an episode.

    ``factor(t) = scale * (1 + amplitude * shape(t))``; ``shape`` per :data:`PROFILE_KINDS`.

    Parameters
    ----------
    kind : str
        One of :data:`PROFILE_KINDS`.
    amplitude : float or (float, float)
        Relative change at full shape [-]; a pair draws it uniformly per episode. Default 0.
    scale : float or (float, float)
        Constant factor [-]; a pair draws it per episode. Default 1.
    duration : float or (float, float)
        Time constant, ramp time or period T [s]. Default 2.
    start : float or (float, float)
        Onset t0 [s]. Default 0.
    """

    kind: str = "constant"
    amplitude: Number = 0.0
    scale: Number = 1.0
    duration: Number = 2.0
    start: Number = 0.0

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ValueError(f"unknown drift profile kind {self.kind!r}; allowed: {sorted(PROFILE_KINDS)}")
        for f in ("amplitude", "scale", "duration", "start"):
            val = getattr(self, f)
            vals = val if isinstance(val, tuple) else (val,)
            if isinstance(val, list) or (isinstance(val, tuple) and len(val) != 2):
                raise ValueError(f"Profile.{f} must be a number or a (low, high) pair, got {val!r}")
            for x in vals:
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise ValueError(f"Profile.{f} must be finite numbers, got {val!r}")
            if isinstance(val, tuple) and val[0] > val[1]:
                raise ValueError(f"Profile.{f} range must have low <= high, got {val!r}")
        lo = lambda v: v[0] if isinstance(v, tuple) else v  # noqa: E731
        if lo(self.scale) <= 0:
            raise ValueError(f"Profile.scale must be > 0, got {self.scale!r}")
        if lo(self.duration) <= 0:
            raise ValueError(f"Profile.duration must be > 0 s, got {self.duration!r}")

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
        """Factor at times ``t`` [s] (increasing, evenly spaced), drawing random fields from ``rng``."""
        scale = _draw("scale", self.scale, rng)
        amp = _draw("amplitude", self.amplitude, rng)
        T = _draw("duration", self.duration, rng)
        t0 = _draw("start", self.start, rng)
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
    """Drift of every friction parameter; parameters not named keep their nominal value.

    Parameters
    ----------
    profiles : mapping of str to Profile
        Keys among :data:`~dhc_env.params.FRICTION_FIELDS`.
    name : str
        A label carried into ``info`` and results. Default ``"custom"``.
    """

    profiles: Mapping[str, Profile] = field(default_factory=dict)
    name: str = "custom"

    def __post_init__(self) -> None:
        for k, prof in self.profiles.items():
            if k not in FRICTION_FIELDS:
                raise ValueError(f"unknown friction parameter {k!r} in drift spec; allowed: {list(FRICTION_FIELDS)}")
            if not isinstance(prof, Profile):
                raise ValueError(f"drift profile for {k!r} must be a Profile, got {type(prof).__name__}")
        object.__setattr__(self, "profiles", dict(self.profiles))

    @property
    def is_identity(self) -> bool:
        """True when no parameter ever changes."""
        return all(p.is_identity for p in self.profiles.values())

    @property
    def randomized(self) -> bool:
        """True when :meth:`table` draws from the generator (a new draw at each reset)."""
        return any(not p.is_identity and p.randomized for p in self.profiles.values())

    def table(self, nominal: LuGreParams, t: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Drifted friction parameters at times ``t``.

        :param nominal: the nominal friction parameters.
        :param t: times [s], shape ``(n,)``, evenly spaced.
        :param rng: generator for the random fields (``np_random`` of the env).
        :return: ``(n, 6)`` array in :data:`~dhc_env.params.FRICTION_FIELDS` order [SI].
        """
        out = np.tile(nominal.as_array(), (len(t), 1))
        for j, name in enumerate(FRICTION_FIELDS):  # fixed order: same draws for the same seed
            prof = self.profiles.get(name)
            if prof is not None and not prof.is_identity:
                out[:, j] *= np.maximum(prof.factors(t, rng), 0.01)
        out[:, 1] = np.maximum(out[:, 1], out[:, 0])  # Fs >= Fc
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form."""
        return {"name": self.name, "profiles": {k: p.to_dict() for k, p in sorted(self.profiles.items())}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DriftSpec:
        """Inverse of :meth:`to_dict`."""

        def prof(d: Mapping[str, Any]) -> Profile:
            return Profile(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})

        return cls({k: prof(v) for k, v in data.get("profiles", {}).items()}, name=data.get("name", "custom"))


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
}


def make_drift(drift: str | DriftSpec | Mapping[str, Any] | None) -> DriftSpec:
    """Resolve a scenario name, a spec, its dict form or ``None`` (no drift) to a :class:`DriftSpec`.

    :param drift: what the user passed as ``drift=``.
    :raises ValueError: for an unknown scenario name or a malformed spec.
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
