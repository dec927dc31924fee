"""The search spaces of the one tuning procedure: each controller's space, the points drawn in it, its factory.

:mod:`dhc_bench.eval.tuning` holds the procedure (the cells, the objective, the record, the
command line); this module holds what it searches:

* :class:`Param` and :func:`parse_space`: a search space as data, checked;
* :func:`configurations` (the global stage: the default, then scrambled Halton points over the
  box) and :func:`local_configurations` (the local stage: Halton points in a box of
  :data:`LOCAL_WIDTH` around the best of the global stage);
* :data:`SPACES`: the search space of each controller, as data (``{param: {"low", "high",
  "default", "log", "unit"}}``), the default being the controller's own registered configuration;
* :data:`FACTORIES`: ``factory(env, **params) -> agent`` for each space (module-level functions,
  picklable for ``workers > 1``), so that ``dhc-bench tuning tune NAME`` runs it;
* :data:`EXACT_SENSING`: the controllers tuned on the exact-sensing variants of the cells;
* :data:`REFERENCES`: what ``dhc-bench tuning score NAME`` scores, the tuned
  presets among them.

Every name here is re-exported by :mod:`dhc_bench.eval.tuning` (its public API is unchanged).

Ranges. Each range is wide enough that the controller's own design point lies well inside it and
narrow enough that a 32-point search does not spend its budget on configurations known to lose the
loop (a gain far above the one that first terminated an episode in the controller's own design
notes). The PID gains of every structure built on PID-B stay within x/÷ 2 of PID-B's for Kp (x/÷ 3
for Ki), as for the zero: PID-B was designed for a sensitivity peak Ms <= 1.4.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

__all__ = [
    "ADAPTIVE_TUNED",
    "EXACT_SENSING",
    "FACTORIES",
    "LOCAL_WIDTH",
    "REFERENCES",
    "SPACES",
    "Param",
    "check_budget",
    "configurations",
    "local_configurations",
    "parse_space",
]

#: Width of the local stage's box, per parameter, as a fraction of its (log) range [-].
LOCAL_WIDTH: float = 0.5


@dataclass(frozen=True)
class Param:
    """One searched parameter.

    Attributes
    ----------
    low, high : float
        Range searched, ``low < high`` (both > 0 on a log scale) [the parameter's unit].
    default : float
        The controller's own default (evaluated first) [the parameter's unit].
    log : bool
        Search on a log scale.
    unit : str
        Unit, for the record.
    """

    low: float
    high: float
    default: float
    log: bool = True
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"a parameter range needs finite low < high, got [{self.low!r}, {self.high!r}]")
        if self.log and self.low <= 0:
            raise ValueError(f"a log-scale range needs low > 0, got {self.low!r}")
        if not (self.low <= self.default <= self.high):
            raise ValueError(f"default {self.default!r} lies outside [{self.low!r}, {self.high!r}]")

    def to_unit(self, value: float) -> float:
        """The unit coordinate in [0, 1] of ``value`` (the inverse of :meth:`at`).

        Parameters
        ----------
        value : float
            A value of the parameter [its :attr:`unit`], in ``[low, high]`` (> 0 on a log scale);
            not checked: a value outside the range maps outside [0, 1].

        Returns
        -------
        float
            ``log(value / low) / log(high / low)`` on a log scale, else
            ``(value - low) / (high - low)`` [-].
        """
        if self.log:
            return float(math.log(value / self.low) / math.log(self.high / self.low))
        return float((value - self.low) / (self.high - self.low))

    def at(self, h: float) -> float:
        """The value at the unit coordinate ``h`` in [0, 1).

        Parameters
        ----------
        h : float
            Unit coordinate [-], in [0, 1) (a sampler's draw; 1 gives ``high``); not checked.

        Returns
        -------
        float
            ``low (high / low) ** h`` on a log scale, else ``low + h (high - low)`` [the parameter's
            :attr:`unit`].
        """
        if self.log:
            return float(self.low * (self.high / self.low) ** h)
        return float(self.low + h * (self.high - self.low))


def parse_space(space: Mapping[str, Any] | str) -> dict[str, Param]:
    """A search space from its data form (or the name of one in :data:`SPACES`).

    Parameters
    ----------
    space : mapping or str
        ``{param: {"low", "high", "default", "log" (default True), "unit"}}`` or a :class:`Param`
        per name, or a key of :data:`SPACES`.

    Returns
    -------
    dict of str to Param
        The parameters, in the order given.

    Raises
    ------
    ValueError
        For an unknown space name, an empty space or a malformed parameter (naming it).
    """
    if isinstance(space, str):
        if space not in SPACES:
            raise ValueError(f"unknown search space {space!r}; allowed: {sorted(SPACES)}")
        space = SPACES[space]
    if not space:
        raise ValueError("a search space needs at least one parameter")
    out: dict[str, Param] = {}
    for name, p in space.items():
        if isinstance(p, Param):
            out[name] = p
            continue
        try:
            out[name] = Param(
                float(p["low"]), float(p["high"]), float(p["default"]), bool(p.get("log", True)), str(p.get("unit", ""))
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"space parameter {name!r} needs low, high and default: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"space parameter {name!r}: {exc}") from None
    return out


def _halton(d: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    return qmc.Halton(d=d, scramble=True, seed=np.random.default_rng(seed)).random(n)


def check_budget(budget: Any) -> int:
    """A tuning budget checked: an integer >= 1 (configurations), or a one-line ValueError.

    Parameters
    ----------
    budget : int
        Number of configurations.

    Returns
    -------
    int
        The budget.
    """
    if not (isinstance(budget, (int, np.integer)) and not isinstance(budget, bool) and budget >= 1):
        raise ValueError(f"budget must be an integer >= 1 (configurations), got {budget!r}")
    return int(budget)


def configurations(space: Mapping[str, Any] | str, budget: int, seed: int = 0) -> list[dict[str, float]]:
    """The global stage of a tuning run: the default, then scrambled Halton points over the whole box.

    Parameters
    ----------
    space : mapping or str
        The search space (:func:`parse_space`).
    budget : int
        Number of configurations, >= 1 (the default counts as one).
    seed : int
        Seed of the Halton scrambling.

    Returns
    -------
    list of dict
        ``budget`` configurations ``{param: value}``.
    """
    params = parse_space(space)
    n = check_budget(budget)
    out = [{k: p.default for k, p in params.items()}]
    if n > 1:
        for row in _halton(len(params), n - 1, seed):
            out.append({k: p.at(float(h)) for (k, p), h in zip(params.items(), row, strict=True)})
    return out


def local_configurations(
    space: Mapping[str, Any] | str, centre: Mapping[str, float], budget: int, seed: int = 0, width: float = LOCAL_WIDTH
) -> list[dict[str, float]]:
    """The local stage of a tuning run: scrambled Halton points in a box around ``centre``.

    Parameters
    ----------
    space : mapping or str
        The search space (:func:`parse_space`).
    centre : mapping
        The configuration the box is centred on (the best of the global stage).
    budget : int
        Number of configurations, >= 1.
    seed : int
        Seed of the Halton scrambling (the stream after the global stage's: ``seed + 1``).
    width : float
        Width of the box per parameter, as a fraction of its (log) range, in (0, 1].

    Returns
    -------
    list of dict
        ``budget`` configurations, each parameter within ``width / 2`` of the centre's unit
        coordinate, clipped to the range.
    """
    params = parse_space(space)
    n = check_budget(budget)
    if not 0 < width <= 1:
        raise ValueError(f"width must be in (0, 1] (a fraction of each range), got {width!r}")
    u0 = {k: p.to_unit(float(centre[k])) for k, p in params.items()}
    out = []
    for row in _halton(len(params), n, seed + 1):
        out.append(
            {
                k: p.at(min(1.0, max(0.0, u0[k] + (float(h) - 0.5) * width)))
                for (k, p), h in zip(params.items(), row, strict=True)
            }
        )
    return out


#: The PID-B ranges every structure built on PID-B searches (Kp, Ki, Kd around PID-B's).
_PID_RANGES: dict[str, dict[str, Any]] = {
    "Kp": {"low": 4.5e-3, "high": 1.8e-2, "default": 0.009, "log": True, "unit": "u/m"},
    "Ki": {"low": 1.25, "high": 11.25, "default": 3.75, "log": True, "unit": "u/(m s)"},
    "Kd": {"low": 5e-5, "high": 2e-4, "default": 1e-4, "log": True, "unit": "u s/m"},
}

#: The search spaces, by controller name: ``{param: {"low", "high", "default", "log", "unit"}}``.
#:
#: * ``pid+ff``: :class:`~dhc_bench.agents.feedforward.FeedforwardController` (v_band and lam of
#:   the friction feed-forward over wide ranges; the PID gains within x/÷ 2 of PID-B's for Kp and
#:   Kd and x/÷ 3 for Ki: PID-B was designed for a sensitivity peak Ms <= 1.4, and gains far from
#:   it destabilize the loop, which a 32-point search would spend its budget on).
#: * ``privileged``: the same structure reading the true friction
#:   (:class:`~dhc_bench.agents.privileged.FrictionPrivilegedController`).
#: * ``full-information``: :class:`~dhc_bench.agents.privileged.FullInformationController`, the
#:   gains of the oracle's force-then-pressure law, from the paper's design for exact signals.
#: * ``adaptive``: the paper's law on v1 (:class:`~dhc_bench.agents.adaptive.AdaptiveController`,
#:   default :data:`~dhc_bench.agents.adaptive.V1_GAINS`): the backstepping gains k, ks, lambda_p,
#:   the robust term's eps_r and the desired-compensation blend v_blend.
#: * ``adaptive:v1``: :class:`~dhc_bench.agents.adaptive_servo.AdaptiveServoController` (default
#:   :data:`~dhc_bench.agents.adaptive_servo.SERVO_GAINS`): the desired velocity's lam and v_e,
#:   the adaptation gate e_gate (the step hold's limit: 5 um by hand, 20 um measured better after
#:   the hand tuning's budget was spent), the observer damping k_pf, the sigma0 adaptation gain
#:   and the PID's Kp and Ki.
#: * ``lqg``: :class:`~dhc_bench.agents.lqg.LQGController`: the output weight u_tol, the filter's
#:   force noise and disturbance rate, the desired velocity's lam, the friction sign's v_band and
#:   the reversal hold (linear: 0 turns it off).
#: * ``arc``: :class:`~dhc_bench.agents.arc.ARCController` (default
#:   :data:`~dhc_bench.agents.arc.ARC_GAINS`): the position gain k (150 lost the step in its
#:   design notes), the friction model's k_f, the robust term's eps and delta, v_band, and the
#:   adaptation rates of the friction level (gamma_c) and of the force offset (gamma_d); the
#:   viscous rate stays 0 (sigma2 is not identifiable at the tasks' speeds).
SPACES: dict[str, dict[str, dict[str, Any]]] = {
    "pid+ff": {
        "v_band": {"low": 1e-6, "high": 5e-5, "default": 2e-5, "log": True, "unit": "m/s"},
        "lam": {"low": 5.0, "high": 300.0, "default": 30.0, "log": True, "unit": "1/s"},
        **{k: dict(v) for k, v in _PID_RANGES.items()},
    },
}
#: The privileged reference searches the same ranges from the best configuration known before tuning
#: (the zero's, with v_band = 5 um/s: +13.1 on ``standard`` measured in issue 18).
SPACES["privileged"] = {k: dict(v) for k, v in SPACES["pid+ff"].items()}
SPACES["privileged"]["v_band"]["default"] = 5e-6
SPACES["full-information"] = {
    "k": {"low": 50.0, "high": 1000.0, "default": 200.0, "log": True, "unit": "1/s"},
    "ks": {"low": 3e4, "high": 1e6, "default": 1e5, "log": True, "unit": "N s/m"},
    "lambda_p": {"low": 100.0, "high": 2000.0, "default": 300.0, "log": True, "unit": "1/s"},
}
SPACES["adaptive"] = {
    "k": {"low": 30.0, "high": 300.0, "default": 100.0, "log": True, "unit": "1/s"},
    "ks": {"low": 3e4, "high": 1e6, "default": 2e5, "log": True, "unit": "N s/m"},
    "lambda_p": {"low": 30.0, "high": 1000.0, "default": 100.0, "log": True, "unit": "1/s"},
    "eps_r": {"low": 10.0, "high": 1000.0, "default": 100.0, "log": True, "unit": "W"},
    "v_blend": {"low": 1e-6, "high": 1e-4, "default": 1e-5, "log": True, "unit": "m/s"},
}
SPACES["adaptive:v1"] = {
    "lam": {"low": 15.0, "high": 240.0, "default": 60.0, "log": True, "unit": "1/s"},
    "v_e": {"low": 2e-5, "high": 5e-4, "default": 1e-4, "log": True, "unit": "m/s"},
    "e_gate": {"low": 1e-6, "high": 1e-4, "default": 5e-6, "log": True, "unit": "m"},
    "k_pf": {"low": 5e-11, "high": 8e-10, "default": 2e-10, "log": True, "unit": "m^3/(s Pa)"},
    "gamma0": {"low": 2.5e18, "high": 2.5e20, "default": 2.5e19, "log": True, "unit": "N/m^3"},
    "Kp": dict(_PID_RANGES["Kp"]),
    "Ki": dict(_PID_RANGES["Ki"]),
}
SPACES["lqg"] = {
    "u_tol": {"low": 1e-8, "high": 5e-7, "default": 5e-8, "log": True, "unit": "u"},
    "force_noise": {"low": 10.0, "high": 250.0, "default": 50.0, "log": True, "unit": "N"},
    "disturbance_rate": {"low": 100.0, "high": 1e4, "default": 1000.0, "log": True, "unit": "N/sqrt(s)"},
    "lam": {"low": 2.0, "high": 50.0, "default": 10.0, "log": True, "unit": "1/s"},
    "v_band": {"low": 1e-6, "high": 5e-5, "default": 2e-5, "log": True, "unit": "m/s"},
    "reversal_hold": {"low": 0.0, "high": 0.15, "default": 0.06, "log": False, "unit": "s"},
}
SPACES["arc"] = {
    "k": {"low": 30.0, "high": 200.0, "default": 80.0, "log": True, "unit": "1/s"},
    "k_f": {"low": 10.0, "high": 250.0, "default": 50.0, "log": True, "unit": "1/s"},
    "eps": {"low": 50.0, "high": 2000.0, "default": 300.0, "log": True, "unit": "W"},
    "delta": {"low": 20.0, "high": 500.0, "default": 100.0, "log": True, "unit": "N"},
    "v_band": {"low": 1e-6, "high": 5e-5, "default": 2e-5, "log": True, "unit": "m/s"},
    "gamma_c": {"low": 1.0, "high": 100.0, "default": 10.0, "log": True, "unit": "1/(N m/s s)"},
    "gamma_d": {"low": 3e5, "high": 3e7, "default": 3e6, "log": True, "unit": "N per (N m/s) s"},
}


def _pid_ff(env: Any, **params: Any) -> Any:
    from dhc_bench.agents.feedforward import FeedforwardController

    return FeedforwardController(env, **params)


def _privileged(env: Any, **params: Any) -> Any:
    from dhc_bench.agents.privileged import FrictionPrivilegedController

    return FrictionPrivilegedController(env, **params)


def _oracle(env: Any, **params: Any) -> Any:
    from dhc_bench.agents.oracle import OracleController

    return OracleController(env, **params)


def _oracle_v0(env: Any) -> Any:
    from dhc_bench.agents.adaptive import AdaptiveGains
    from dhc_bench.agents.oracle import OracleController

    return OracleController(env, gains=AdaptiveGains())


def _full_information(env: Any, **gains: Any) -> Any:
    from dhc_bench.agents.adaptive import AdaptiveGains
    from dhc_bench.agents.privileged import FullInformationController

    return FullInformationController(env, gains=AdaptiveGains(**gains) if gains else None)


def _adaptive(env: Any, **gains: Any) -> Any:
    from dhc_bench.agents.adaptive import AdaptiveController

    return AdaptiveController(env, **gains)


def _adaptive_v1(env: Any, **params: Any) -> Any:
    from dhc_bench.agents.adaptive_servo import AdaptiveServoController

    return AdaptiveServoController(env, **params)


def _lqg(env: Any, **params: Any) -> Any:
    from dhc_bench.agents.lqg import LQGController

    return LQGController(env, **params)


def _arc(env: Any, gamma_c: float | None = None, gamma_d: float | None = None, **params: Any) -> Any:
    """ARC with the searched rates ``gamma_c``, ``gamma_d`` put into its ``gamma`` triple (viscous rate kept)."""
    from dhc_bench.agents.arc import ARC_GAINS, ARCController

    if gamma_c is not None or gamma_d is not None:
        g = ARC_GAINS.gamma
        params["gamma"] = (g[0] if gamma_c is None else gamma_c, g[1], g[2] if gamma_d is None else gamma_d)
    return ARCController(env, **params)


#: The paper's law on v1 retuned by the procedure (space ``adaptive``; record ``agents/tuned/adaptive.json``):
#: the gains chosen over :data:`~dhc_bench.agents.adaptive.V1_GAINS`. Not a registered agent (it gains
#: little, see docs/scoring.md); ``dhc-bench tuning score adaptive:tuned`` scores it.
ADAPTIVE_TUNED: dict[str, float] = {
    "k": 152.878386478742,
    "ks": 155407.76494413253,
    "lambda_p": 156.26278195777726,
    "eps_r": 654.500225066173,
    "v_blend": 2.561499648064282e-05,
}


#: The controllers ``dhc-bench tuning tune`` tunes, by the name of their space.
FACTORIES: dict[str, Callable[..., Any]] = {
    "pid+ff": _pid_ff,
    "privileged": _privileged,
    "full-information": _full_information,
    "adaptive": _adaptive,
    "adaptive:v1": _adaptive_v1,
    "lqg": _lqg,
    "arc": _arc,
}
#: The controllers tuned on the exact-sensing variants of the tuning cells.
EXACT_SENSING: frozenset[str] = frozenset({"full-information"})
#: What ``dhc-bench tuning score`` scores: name -> (factory(env), exact sensing).
REFERENCES: dict[str, tuple[Callable[..., Any], bool]] = {
    "pid+ff:tuned": (partial(_pid_ff, tuned=True), False),
    "oracle": (_oracle, False),
    "oracle:v0-gains": (_oracle_v0, False),
    "privileged": (_privileged, False),
    "full-information": (_full_information, True),
    "adaptive:v1:tuned": (partial(_adaptive_v1, tuned=True), False),
    "lqg:tuned": (partial(_lqg, tuned=True), False),
    "arc:tuned": (partial(_arc, tuned=True), False),
    "adaptive:tuned": (partial(_adaptive, **ADAPTIVE_TUNED), False),
}
