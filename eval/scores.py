"""Normalized scores and their aggregates: IQM with 95 % bootstrap intervals.

Normalized score of a cost J (D4RL's convention, with PID-B and the adaptive law as references)::

    score = 100 (J_PID - J) / (J_PID - J_adaptive)          PID-B: 0, adaptive: 100

computed per (task, scenario, seed) cell on the IAE, against the references' IAE on the same
cell of the same suite. Aggregates are the interquartile mean (IQM: the mean of the middle 50 %,
``scipy.stats.trim_mean(x, 0.25)``), with a 95 % percentile bootstrap interval over the cells
(rliable's recommendation for few runs).

References
----------
.. [1] R. Agarwal et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice",
   NeurIPS 2021 (IQM, bootstrap intervals).
.. [2] J. Fu et al., "D4RL: Datasets for Deep Data-Driven Reinforcement Learning", 2020 (normalized scores).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Aggregate", "aggregate", "bootstrap_ci", "iqm", "normalized_score"]


def normalized_score(j: float, j_pid: float, j_adaptive: float) -> float:
    """``100 (J_PID - J) / (J_PID - J_adaptive)`` [-]; raises if the references coincide."""
    denom = j_pid - j_adaptive
    if not np.isfinite(denom) or denom == 0:
        raise ValueError(f"references must differ: J_PID = {j_pid!r}, J_adaptive = {j_adaptive!r}")
    return float(100.0 * (j_pid - j) / denom)


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % of ``values``."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("iqm of no values")
    return float(stats.trim_mean(x, 0.25))


def bootstrap_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the IQM of ``values`` (deterministic for a given seed).

    A single value, or values all equal, give the degenerate interval ``(x, x)``.
    """
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("bootstrap of no values")
    if x.size == 1 or np.all(x == x[0]):
        return float(x[0]), float(x[0])
    res = stats.bootstrap(
        (x,),
        lambda s, axis=-1: stats.trim_mean(s, 0.25, axis=axis),
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    point = iqm(x)
    return min(lo, point), max(hi, point)


@dataclass(frozen=True)
class Aggregate:
    """IQM of a set of scores with its 95 % bootstrap interval and the number of values."""

    iqm: float
    ci: tuple[float, float]
    n: int

    def to_dict(self) -> dict[str, float | list[float] | int]:
        """JSON form."""
        return {"iqm": self.iqm, "ci": [self.ci[0], self.ci[1]], "n": self.n}


def aggregate(values: Sequence[float] | np.ndarray, seed: int = 0) -> Aggregate:
    """IQM and bootstrap interval of ``values``."""
    x = np.asarray(values, dtype=float)
    return Aggregate(iqm(x), bootstrap_ci(x, seed=seed), int(x.size))
