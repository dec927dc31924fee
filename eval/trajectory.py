r"""One dhc-bench episode as arrays of the SI truth: the input of every metric (numpy only, no Gymnasium import).

An episode is turned into a :class:`Trajectory` (equal-length float arrays of the SI truth the env
puts in ``info``) with :meth:`Trajectory.from_infos`. A *window* ``(a, b)`` holds the samples
with :math:`a \le t_k \le b` (both ends included, with a tolerance of :data:`TIME_TOL` s so that
``t = 200 * 1e-3`` counts as 0.2): :meth:`Trajectory.mask`, :meth:`Trajectory.window`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

__all__ = ["ARRAY_FIELDS", "TIME_TOL", "Trajectory"]

#: Tolerance on window edges [s].
TIME_TOL: float = 1e-9

#: The per-sample arrays of a :class:`Trajectory`, in the order of the env's ``info`` keys.
ARRAY_FIELDS: tuple[str, ...] = ("t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L")


@functools.cache
def _default_k4() -> float:
    """The default cylinder's stepper gear [rad/u], read on first use (importing dhc_env imports Gymnasium)."""
    from dhc_env.params import CylinderParams

    return CylinderParams().k4


def _as_1d(name: str, value: Any) -> np.ndarray:
    a = np.array(value, dtype=np.float64, copy=True)
    if a.ndim != 1:
        raise ValueError(f"Trajectory.{name} must be 1-D, got shape {a.shape}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode as equal-length float64 arrays of the env's SI truth.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], strictly increasing.
    x, v, p, z : numpy.ndarray
        Piston position [m], velocity [m/s], control-chamber pressure [Pa], LuGre bristle
        deflection [m].
    F_f : numpy.ndarray
        Friction force [N].
    u : numpy.ndarray
        Controller output applied (the paper's u; stepper angle ``k4 u`` [rad]).
    x_ref, v_ref : numpy.ndarray
        Reference position [m] and velocity [m/s].
    F_L : numpy.ndarray
        Load force [N].
    dt : float
        Control period [s] (metadata; integrals use ``t``); default 1e-3.
    steps_per_rev : int or None
        Stepper resolution if the motor is quantized, else ``None`` (continuous).
    k4 : float or None
        Stepper gear ``theta_v = k4 u`` [rad/u]; default (``None``) the default cylinder's,
        :attr:`dhc_env.CylinderParams.k4` (18000).
    terminated : bool
        Whether the episode ended by termination (safe range left), not by the time limit.
    termination_reason : str
        The env's ``info["termination_reason"]`` (``""`` if not terminated).

    Notes
    -----
    The arrays are copied and made read-only, so a trajectory cannot change after it is built.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    z: np.ndarray
    F_f: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray
    v_ref: np.ndarray
    F_L: np.ndarray
    dt: float = 1e-3
    steps_per_rev: int | None = None
    k4: float | None = None
    terminated: bool = False
    termination_reason: str = field(default="")

    def __post_init__(self) -> None:
        n = None
        for name in ARRAY_FIELDS:
            a = _as_1d(name, getattr(self, name))
            if n is None:
                n = len(a)
            elif len(a) != n:
                raise ValueError(f"Trajectory arrays must have equal lengths: t has {n}, {name} has {len(a)}")
            object.__setattr__(self, name, a)
        if not n:
            raise ValueError("Trajectory needs at least one sample")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) <= 0):
            raise ValueError("Trajectory.t must be finite and strictly increasing")
        if not (isinstance(self.dt, (int, float, np.floating)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite period > 0 s, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        if self.steps_per_rev is not None:
            if (
                isinstance(self.steps_per_rev, bool)
                or not isinstance(self.steps_per_rev, (int, np.integer))
                or (self.steps_per_rev < 1)
            ):
                raise ValueError(f"steps_per_rev must be None or an integer >= 1, got {self.steps_per_rev!r}")
            object.__setattr__(self, "steps_per_rev", int(self.steps_per_rev))
        k4 = _default_k4() if self.k4 is None else self.k4
        if not (math.isfinite(k4) and k4 > 0):
            raise ValueError(f"k4 must be finite and > 0, got {k4!r}")
        object.__setattr__(self, "k4", float(k4))
        object.__setattr__(self, "terminated", bool(self.terminated))
        object.__setattr__(self, "termination_reason", str(self.termination_reason or ""))

    # ----- constructors ---------------------------------------------------------------------
    @classmethod
    def from_infos(
        cls,
        infos: Sequence[Mapping[str, Any]],
        dt: float = 1e-3,
        steps_per_rev: int | None = None,
        *,
        k4: float | None = None,
        terminated: bool | None = None,
        termination_reason: str | None = None,
    ) -> Trajectory:
        """Build a trajectory from the env's ``info`` dicts, one per sample.

        Parameters
        ----------
        infos : sequence of mapping
            The ``info`` of ``env.step`` (optionally preceded by that of ``env.reset``), each with
            the keys of :data:`ARRAY_FIELDS`; other keys (``friction``, ...) are ignored. Pass the
            reset info first to match the validation table (see the module docstring).
        dt : float
            Control period [s]; default 1e-3.
        steps_per_rev : int or None
            Stepper resolution used by the env, if quantized.
        k4 : float or None
            Stepper gear [rad/u]; default the default cylinder's (18000).
        terminated, termination_reason : bool or None, str or None
            Override what is read from the infos; by default the episode counts as terminated when
            an info carries ``termination_reason`` (the env adds it on termination only).

        Returns
        -------
        Trajectory
        """
        if len(infos) == 0:
            raise ValueError("from_infos needs at least one info dict")
        cols: dict[str, Any] = {}
        for name in ARRAY_FIELDS:
            try:
                cols[name] = [float(info[name]) for info in infos]
            except KeyError as exc:
                raise ValueError(f"info dict without key {exc.args[0]!r}; needed: {list(ARRAY_FIELDS)}") from None
        reasons = [str(info["termination_reason"]) for info in infos if info.get("termination_reason")]
        if terminated is None:
            terminated = bool(reasons)
        if termination_reason is None:
            termination_reason = reasons[-1] if reasons else ""
        return cls(
            **cols,
            dt=dt,
            steps_per_rev=steps_per_rev,
            k4=k4,
            terminated=terminated,
            termination_reason=termination_reason,
        )

    @classmethod
    def from_arrays(cls, t: Any, x: Any, x_ref: Any, **kwargs: Any) -> Trajectory:
        """Build a trajectory from arrays; missing signals (v, p, z, F_f, u, v_ref, F_L) are zeros.

        Parameters
        ----------
        t, x, x_ref : array_like
            Times [s], position [m], reference position [m].
        **kwargs
            Other arrays of :data:`ARRAY_FIELDS` and the scalar fields (``dt``, ``steps_per_rev``,
            ``k4``, ``terminated``, ``termination_reason``).

        Returns
        -------
        Trajectory
        """
        known = {f.name for f in fields(cls)}
        unknown = set(kwargs) - known
        if unknown:
            raise TypeError(f"unknown Trajectory fields {sorted(unknown)}")
        n = len(np.asarray(t))
        cols = {name: kwargs.pop(name, np.zeros(n)) for name in ARRAY_FIELDS if name not in ("t", "x", "x_ref")}
        return cls(t=t, x=x, x_ref=x_ref, **cols, **kwargs)

    # ----- helpers --------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.t)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``x_ref - x`` [m]."""
        return self.x_ref - self.x

    def mask(self, t_from: float = -math.inf, t_to: float = math.inf) -> np.ndarray:
        """Boolean mask of the samples with ``t_from <= t <= t_to`` (within :data:`TIME_TOL`) [-].

        Parameters
        ----------
        t_from : float
            Start of the window [s]. Default ``-inf`` (from the first sample).
        t_to : float
            End of the window [s], included. Default ``inf`` (to the last sample).

        Returns
        -------
        numpy.ndarray
            One boolean per sample of :attr:`t`.
        """
        return (self.t >= t_from - TIME_TOL) & (self.t <= t_to + TIME_TOL)

    def window(self, t_from: float, t_to: float = math.inf, what: str = "metric") -> np.ndarray:
        """:meth:`mask` of ``[t_from, t_to]`` [s]; ``ValueError`` naming ``what`` if it holds no sample.

        Parameters
        ----------
        t_from : float
            Start of the window [s].
        t_to : float
            End of the window [s], included. Default ``inf`` (to the last sample).
        what : str
            What the window is for (a metric's name), for the error message. Default ``"metric"``.

        Returns
        -------
        numpy.ndarray
            One boolean per sample of :attr:`t`, at least one of them true.

        Raises
        ------
        ValueError
            When no sample lies in the window, naming ``what`` and the trajectory's time span.
        """
        m = self.mask(t_from, t_to)
        if not m.any():
            span = f"[{self.t[0]}, {self.t[-1]}]"
            raise ValueError(f"{what}: no sample in [{t_from}, {t_to}] s (trajectory spans {span} s)")
        return m
