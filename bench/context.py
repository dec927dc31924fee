"""What every benchmark section receives and returns, and the helpers they share."""

from __future__ import annotations

import os
import platform
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["BenchContext", "Section", "fmt_us", "platform_info", "summary"]


@dataclass
class BenchContext:
    """What every section receives.

    Attributes
    ----------
    quick : bool
        Short runs and fewer repeats (a smoke test of the benchmark, not for publication).
    cache : dict
        Results shared between sections (e.g. the Radau references, key ``"radau"``).
    log : callable
        Progress messages (``str -> None``); silent by default.
    """

    quick: bool = False
    cache: dict[str, Any] = field(default_factory=dict)
    log: Callable[[str], None] = lambda _msg: None


@dataclass
class Section:
    """One measured table of the report.

    Attributes
    ----------
    key : str
        Identifier in the result dict.
    title : str
        Table title.
    columns : list of str
        Column headers (with units).
    rows : list of list of str
        Formatted rows.
    data : dict
        The raw numbers [SI or as named].
    notes : list of str
        Lines printed under the table.
    """

    key: str
    title: str
    columns: list[str]
    rows: list[list[str]]
    data: dict[str, Any]
    notes: list[str] = field(default_factory=list)


def fmt_us(seconds: float) -> str:
    """A time [s] formatted in microseconds [us], two decimals.

    Parameters
    ----------
    seconds : float
        A duration [s].

    Returns
    -------
    str
        The duration in microseconds, e.g. ``"3.42"`` for 3.42e-6 s.
    """
    return f"{seconds * 1e6:.2f}"


def summary(values: Sequence[float]) -> dict[str, float]:
    """Median, min, max, mean of ``values`` [their unit].

    Parameters
    ----------
    values : sequence of float
        The measurements (at least one), e.g. the times of the repeats [s].

    Returns
    -------
    dict
        ``median``, ``min``, ``max`` and ``mean``, in the unit of ``values``.
    """
    v = list(values)
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "mean": statistics.fmean(v)}


def platform_info() -> dict[str, Any]:
    """Versions, CPU count [-], numba threads [-] and the 1-min load average [-] of this machine."""
    import gymnasium
    import numba
    import scipy

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.get_num_threads(),
        "scipy": scipy.__version__,
        "gymnasium": gymnasium.__version__,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
    }
