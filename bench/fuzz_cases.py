"""Random cases of the env fuzzer: a :class:`Case` is a seeded env ID, options and action sequence.

:func:`make_case` draws one from ``(seed, index)`` alone, mixing valid values with hostile ones
(NaN, infinities, huge integers, wrong types, malformed actions). Re-exported by
:mod:`dhc_bench.bench.fuzz`, which runs the cases.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import dhc_env

__all__ = ["DEFAULT_STEPS", "ENV_IDS", "Case", "case_repr", "make_case"]

#: The IDs a case is made of: every registered one.
ENV_IDS: tuple[str, ...] = tuple(dhc_env.ENV_IDS)

#: Longest episode of a case [steps]: a full registered episode (10,000 cases take a few minutes on two cores).
DEFAULT_STEPS = 2000


# ----------------------------------------------------------------------------------------------
# cases
# ----------------------------------------------------------------------------------------------
@dataclass
class Case:
    """One fuzz case: ``gym.make(env_id, **kwargs)``, ``reset(seed, options)``, then the actions.

    Attributes
    ----------
    index : int
        Case number within its run.
    seed : int
        Seed of the run.
    env_id : str
        A registered ID.
    kwargs : dict
        Keyword arguments of ``gym.make``.
    options : Any
        ``reset(options=...)``; ``None`` for none.
    reset_seed : int
        ``reset(seed=...)``.
    actions : list
        The actions, in order (most are float arrays of shape (1,), some malformed).
    """

    index: int
    seed: int
    env_id: str
    kwargs: dict[str, Any]
    options: Any
    reset_seed: int
    actions: list[Any] = field(default_factory=list)

    def describe(self) -> str:
        """A readable reproducer (the values as ``repr`` gives them; replay with ``--case``)."""
        lines = [
            f"# dhc-bench fuzz --seed {self.seed} --case {self.index}",
            f"env = gym.make({self.env_id!r}, **{case_repr(self.kwargs)})",
            f"env.reset(seed={self.reset_seed}, options={case_repr(self.options)})",
            f"for a in {case_repr(self.actions)}:",
            "    env.step(a)",
        ]
        return "\n".join(lines)


def case_repr(value: Any, limit: int = 2000) -> str:
    """``repr(value)`` on one line, cut at ``limit`` characters: a case, an observation or an error in a report.

    Parameters
    ----------
    value : Any
        The value (a ``repr`` that raises gives ``<TypeName>``).
    limit : int
        Longest result [characters], >= 4. Default 2000.

    Returns
    -------
    str
        The text, line breaks made spaces, ending in ``...`` when cut.
    """
    try:
        text = repr(value)
    except Exception:  # an integer too long for str(), an object whose repr fails
        text = f"<{type(value).__name__}>"
    text = text.replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


_HUGE = 10**400


def _specials(r: random.Random) -> Any:
    """A malformed or extreme scalar."""
    import numpy as np

    return r.choice(
        [
            math.nan,
            math.inf,
            -math.inf,
            -1.0,
            0.0,
            _HUGE,
            -_HUGE,
            1e308,
            -1e308,
            5e-324,
            True,
            "1",
            "",
            None,
            [1.0],
            [[1.0, 2.0], [3.0]],
            complex(1.0, 1.0),
            np.float32(1.0),
            np.array([1.0]),
            np.array([1.0, 2.0]),
            {},
            object(),
            b"x",
        ]
    )


def _wrap(r: random.Random, x: float) -> Any:
    """``x`` as a Python float mostly, sometimes as a numpy scalar or an int."""
    import numpy as np

    u = r.random()
    if u < 0.8:
        return float(x)
    if u < 0.9:
        return np.float64(x)
    if u < 0.95:
        return np.float32(x)
    return int(x) if abs(x) < 1e18 and x == int(x) else float(x)


def _number(r: random.Random, low: float, high: float, default: float, p_bad: float = 0.25) -> Any:
    """A value for a field of range ``[low, high]`` and default ``default``; ``p_bad`` of them at a range end or bad."""
    if r.random() < p_bad:
        if r.random() < 0.5:  # at a range end or just beyond
            eps = max(abs(low), abs(high)) * 1e-9
            return r.choice([low, high, low * 0.999 if low > 0 else low - eps, high * 1.001])
        return _specials(r)
    if r.random() < 0.7:  # near the default
        x = default * 10 ** r.uniform(-0.5, 0.5) if default > 0 else r.uniform(low, min(high, low + 1.0))
    else:  # anywhere in the range
        if low > 0:
            x = 10 ** r.uniform(math.log10(low), math.log10(high))
        elif low == 0 and high > 0 and r.random() < 0.7:
            x = 10 ** r.uniform(math.log10(high) - 12, math.log10(high))
        else:
            x = r.uniform(low, high)
    return _wrap(r, min(max(x, low), high))


def _fields(r: random.Random, ranges: dict[str, Any], defaults: Any, k_max: int, p_bad: float) -> dict[str, Any]:
    names = r.sample(sorted(ranges), r.randint(1, min(k_max, len(ranges))))
    out: dict[Any, Any] = {n: _number(r, ranges[n].low, ranges[n].high, getattr(defaults, n), p_bad) for n in names}
    u = r.random()
    if u < 0.1 * p_bad:
        out["bogus"] = 1.0
    elif u < 0.2 * p_bad:
        out[1] = 2.0
    return out


def _profile(r: random.Random, p_bad: float) -> Any:
    from dhc_env.drift import PROFILE_KINDS, PROFILE_RANGES

    if r.random() < 0.1 * p_bad:
        return r.choice([1, "linear", [1, 2], None])
    prof: dict[str, Any] = {"kind": r.choice(sorted(PROFILE_KINDS))} if r.random() < 0.95 else {}
    if r.random() < 0.1 * p_bad:
        prof["kind"] = r.choice(["wobble", ["linear"], 3, None])
    plausible = {
        "amplitude": lambda: r.uniform(-0.9, 1.5),
        "scale": lambda: 10 ** r.uniform(-1, 1),
        "duration": lambda: 10 ** r.uniform(-2, 1),
        "start": lambda: r.uniform(-1.0, 2.0),
    }
    for f, rng in PROFILE_RANGES.items():
        if r.random() < 0.5:
            continue
        u = r.random()
        if u < 0.6:
            prof[f] = plausible[f]()
        elif u < 0.8:
            a, b = sorted((plausible[f](), plausible[f]()))
            prof[f] = [a, b] if r.random() >= p_bad else r.choice([[b, a], [a, b, 1.0], [a]])
        else:  # anywhere in the range, or bad
            low = rng.low if rng.low > 0 else (1e-12 if f == "scale" else rng.low)
            prof[f] = _number(r, low, rng.high, 1.0 if f != "start" else 0.0, p_bad)
    if r.random() < 0.1 * p_bad:
        prof["size"] = 2
    return prof


def _drift(r: random.Random, p_bad: float) -> Any:
    from dhc_env.drift import DRIFT_FIELDS, SCENARIOS

    if r.random() < 0.3:
        return r.choice(sorted(SCENARIOS))
    if r.random() < 0.2 * p_bad:
        return r.choice(["bogus", None, 3, ["warmup"], {"profiles": [1]}, {"profile": {}}, {"name": 3}])
    names = r.sample(DRIFT_FIELDS, r.randint(1, 5))
    profiles: dict[Any, Any] = {n: _profile(r, p_bad) for n in names}
    if r.random() < 0.1 * p_bad:
        profiles["mu"] = {"kind": "linear"}
    spec: dict[str, Any] = {"profiles": profiles}
    if r.random() < 0.3:
        spec["name"] = r.choice(["fuzz", "warm"]) if r.random() >= p_bad else 3
    return spec


def _state(r: random.Random, p_bad: float) -> Any:
    from dhc_env.config import STATE_LIMITS

    if r.random() >= p_bad:
        return [r.choice([0.0, 1.0, -1.0]) * b * 10 ** r.uniform(-8, 0) for b in STATE_LIMITS.values()]
    if r.random() < 0.3:
        return [b * r.choice([1.0, -1.0, 1.001]) for b in STATE_LIMITS.values()]
    import numpy as np

    return r.choice(
        [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, math.nan, 0.0],
            [_HUGE, 0, 0, 0],
            [1j, 0, 0, 0],
            ["1", "2", "3", "4"],
            "abcd",
            np.zeros((2, 2)),
            [[0.0, 0.0], [0.0, 0.0]],
            [object()] * 4,
            None,
        ]
    )


def _options(r: random.Random, p_bad: float) -> Any:
    u = r.random()
    if u < 0.75:
        return None
    if u < 0.95 or r.random() >= p_bad:
        return {"state": _state(r, p_bad)}
    import numpy as np

    return r.choice([[1], "x", 3, {}, {"other": 1}, np.array([1.0, 2.0]), (("state", (0, 0, 0, 0)),)])


def _malformed_action(r: random.Random) -> Any:
    import numpy as np

    return r.choice(
        [
            np.array([1 + 1j]),
            "abc",
            [[1.0], [2.0, 3.0]],
            [[0.5]],
            object(),
            np.array(["1"]),
            _HUGE,
            None,
            {"a": 1},
            np.array([math.nan], dtype=np.float32),
            np.array([math.inf]),
            np.zeros(2, dtype=np.float32),
            np.zeros((1, 1)),
            np.zeros(0),
            b"\x00",
            np.array([0.5], dtype=object),
        ]
    )


def _actions(r: random.Random, n: int, p_bad: float) -> list[Any]:
    import numpy as np

    pattern = r.choice(["uniform", "bang", "constant", "huge", "small"])
    c = r.uniform(-1.0, 1.0)
    out: list[Any] = []
    for _ in range(n):
        if pattern == "uniform":
            x = r.uniform(-1.5, 1.5)
        elif pattern == "bang":
            x = r.choice([-1.0, 1.0])
        elif pattern == "constant":
            x = c
        elif pattern == "huge":
            x = r.choice([-1.0, 1.0]) * 10 ** r.uniform(0, 30)
        else:
            x = r.uniform(-0.05, 0.05)
        form = r.random()
        if form < 0.8:
            a: Any = np.array([x], dtype=np.float32)
        elif form < 0.9:
            a = np.array([x])
        elif form < 0.95:
            a = [x]
        else:
            a = np.float64(x)
        out.append(a)
    if r.random() < 0.5 * p_bad:
        out.insert(r.randrange(len(out) + 1), _malformed_action(r))
    return out


def _pick(r: random.Random, p_bad: float, good: Callable[[], Any], bad: Sequence[Any]) -> Any:
    """One of ``bad`` with probability ``p_bad``, else ``good()``."""
    return r.choice(bad) if r.random() < p_bad else good()


def _model_kwargs(r: random.Random, p_bad: float) -> dict[str, Any]:
    """The plant keywords of a case: friction, cylinder, sensing, drift and delay (each drawn or not)."""
    from dhc_env.params import (
        CYLINDER_RANGES,
        FRICTION_RANGES,
        SENSING_RANGES,
        CylinderParams,
        LuGreParams,
        SensingParams,
    )

    kw: dict[str, Any] = {}
    if r.random() < 0.5:
        kw["friction"] = _pick(r, p_bad, lambda: _fields(r, FRICTION_RANGES, LuGreParams(), 3, p_bad), [[1], "x", 3])
    if r.random() < 0.4:
        kw["cylinder"] = _pick(r, p_bad, lambda: _fields(r, CYLINDER_RANGES, CylinderParams(), 3, p_bad), [[1], "x", 3])
        if isinstance(kw["cylinder"], dict) and r.random() < 0.1:
            spr = _pick(r, p_bad, lambda: r.choice([1, 200, 51200, 10**7, None]), [0, 1.5, _HUGE, True])
            kw["cylinder"]["steps_per_rev"] = spr
    if r.random() < 0.3:
        u = r.random()
        if u < 0.4:
            kw["sensing"] = _pick(r, p_bad, lambda: r.choice(["ideal", "realistic"]), ["perfect", 3, [], None])
        else:
            kw["sensing"] = _fields(r, SENSING_RANGES, SensingParams(), 3, p_bad)
    if r.random() < 0.5:
        kw["drift"] = _drift(r, p_bad)
    if r.random() < 0.25:

        def delay() -> Any:
            lo = r.randint(0, 50)
            return lo if r.random() < 0.5 else (lo, r.randint(lo, 50)) if r.random() < 0.7 else [lo, r.randint(lo, 50)]

        kw["delay"] = _pick(r, p_bad, delay, [-1, 51, 1.5, (2, 1), (0, 1, 2), "1", _HUGE, None, True])
    return kw


def _timing_kwargs(r: random.Random, p_bad: float) -> dict[str, Any]:
    """The time-grid keywords of a case: dt, duration, substeps and integrator (each drawn or not)."""
    from dhc_env.plant import METHODS

    kw: dict[str, Any] = {}
    if r.random() < 0.3:
        kw["dt"] = _pick(
            r,
            p_bad,
            lambda: 10 ** r.uniform(-5, -1) if r.random() < 0.5 else r.choice([1e-3, 5e-4, 2e-3]),
            [0.0, -1e-3, 1.0, 1e-9, math.nan, math.inf, _HUGE, "1e-3", None, [1e-3]],
        )
    if r.random() < 0.3:
        dt = kw.get("dt", 1e-3)
        dt = dt if isinstance(dt, float) and 1e-5 <= dt <= 0.1 else 1e-3
        kw["duration"] = _pick(
            r,
            p_bad,
            lambda: dt * r.randint(1, 5000) if r.random() < 0.8 else r.choice([dt, 200_000 * dt, 200.0]),
            [math.inf, math.nan, 1e7, _HUGE, 0.0, -1.0, "2", None, 200_001 * dt],
        )
    if r.random() < 0.3:
        kw["substeps"] = _pick(r, p_bad, lambda: round(10 ** r.uniform(0, 3)), [0, 1001, 2.5, True, _HUGE, "20", None])
    if r.random() < 0.3:
        kw["integrator"] = _pick(r, p_bad, lambda: r.choice(sorted(METHODS)), ["rk45", ["rk4"], None, 3])
    return kw


def _other_kwargs(r: random.Random, p_bad: float) -> dict[str, Any]:
    """The other keywords of a case: sensor noise, steps per rev, random init, preset, task, version, render mode."""
    kw: dict[str, Any] = {}
    if r.random() < 0.1:
        limits = {"x": 1e-3, "v": 1.0, "p": 1e7}
        kw["sensor_noise"] = _pick(
            r,
            p_bad,
            lambda: {k: b * 10 ** r.uniform(-4, 0) for k, b in limits.items() if r.random() < 0.6},
            ["x", {"q": 1e-6}, {1: 2}, {"x": math.nan}, {"x": _HUGE}, {"x": 1.1e-3}, [1]],
        )
    # (key, probability of drawing it, a valid value, invalid values), drawn in this order
    simple: list[tuple[str, float, Callable[[], Any], list[Any]]] = [
        ("steps_per_rev", 0.05, lambda: r.choice([1, 200, 51200, 10**7]), [0, 10**7 + 1, 1.5, _HUGE, True]),
        ("random_init", 0.05, lambda: r.choice([True, False]), [1, "yes", None]),
        ("preset", 0.05, lambda: r.choice(["default", "paper"]), ["bogus", 1]),
        ("task", 0.05, lambda: r.choice(["step", "ramp", "triangle", "tracking"]), ["bogus", 3]),
        ("version", 0.02, lambda: r.choice([0, 1]), [2, "1"]),
        # Gymnasium's make handles "human" (pygame) and non-string modes before the environment
        ("render_mode", 0.02, lambda: "rgb_array", ["ansi"]),
    ]
    for key, prob, good, bad in simple:
        if r.random() < prob:
            kw[key] = _pick(r, p_bad, good, bad)
    return kw


def make_case(seed: int, index: int, steps: int = DEFAULT_STEPS) -> Case:
    """The fuzz case ``index`` of the run seeded ``seed`` (deterministic).

    Parameters
    ----------
    seed : int
        Seed of the run.
    index : int
        Case number.
    steps : int
        Most actions of the episode.

    Returns
    -------
    Case
        The case.
    """
    r = random.Random(seed * 1_000_003 + index)
    env_id = r.choice(ENV_IDS)
    # half the cases are clean (every value valid on its own, so that most run an episode); in the
    # others a quarter of the values are at or beyond a range end, or malformed
    p_bad = 0.0 if r.random() < 0.5 else 0.25
    kw = _model_kwargs(r, p_bad)
    kw.update(_timing_kwargs(r, p_bad))
    kw.update(_other_kwargs(r, p_bad))
    return Case(
        index=index,
        seed=seed,
        env_id=env_id,
        kwargs=kw,
        options=_options(r, p_bad),
        reset_seed=r.randrange(2**31),
        actions=_actions(r, r.randint(1, steps), p_bad),
    )
