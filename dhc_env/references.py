"""Reference trajectories and load profiles of the tasks (paper Sec. 4), in piston metres.

Each task is a :class:`Reference` whose :meth:`~Reference.table` returns, on a time grid, the
columns ``(x_ref [m], v_ref [m/s], a_ref [m/s^2], F_L [N])``. Derivatives are the analytic ones of
the piecewise-smooth references (0 at a jump or a corner, where they are undefined). The paper
compares the sensor output ``y = k3 x`` with its reference r, so its ``r = 5e-5`` step is a piston
step of ``r / k3 = 1e-4`` m; here tasks are given directly as piston positions.

This module has no Gymnasium import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "MicroStepReference",
    "RampReference",
    "Reference",
    "SineReference",
    "StepReference",
    "TrackingReference",
    "TriangleReference",
]


class Reference:
    """Base class: a reference position with its derivatives and a load force, on a time grid."""

    #: Whether the table depends on the random generator (a new draw at each reset).
    randomized: bool = False

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Reference at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Random generator (only randomized references use it).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N].
        """
        raise NotImplementedError


@dataclass(frozen=True)
class StepReference(Reference):
    r"""Position step with a load step: the paper's Fig. 4 task.

    Parameters
    ----------
    amplitude : float
        Step height of the piston [m]. Default 1e-4 (paper r = 5e-5, k3 = 0.5).
    load : float
        Load force after the load step [N]. Default 100 (paper).
    load_time : float
        Time of the load step [s]. Default 0.5.

    Notes
    -----
    .. math::

        x_{ref}(t) = A, \qquad v_{ref} = a_{ref} = 0, \qquad F_L(t) = F \cdot \mathbb{1}[t \ge t_L]

    with ``A = amplitude``, ``F = load``, ``t_L = load_time`` (paper Sec. 4, Fig. 4).
    """

    amplitude: float = 1e-4
    load: float = 100.0
    load_time: float = 0.5

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Step of ``amplitude`` and load step of ``load`` at ``load_time``, at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Unused (the step is deterministic).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``x_ref`` = ``amplitude``
            throughout, ``v_ref = a_ref = 0``, ``F_L`` = 0 before ``load_time`` and ``load`` from it on.
        """
        out = np.zeros((len(t), 4))
        out[:, 0] = self.amplitude
        out[:, 3] = np.where(t >= self.load_time - 1e-12, self.load, 0.0)
        return out


@dataclass(frozen=True)
class RampReference(Reference):
    r"""Low-speed ramp (creep): the paper's Fig. 5 task.

    Parameters
    ----------
    slope : float
        Reference velocity [m/s]. Default 5e-5.

    Notes
    -----
    .. math::

        x_{ref}(t) = s\,t, \qquad v_{ref} = s, \qquad a_{ref} = F_L = 0

    with ``s = slope`` (paper Sec. 4, Fig. 5).
    """

    slope: float = 5e-5

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Ramp of slope ``slope`` from 0, at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Unused (the ramp is deterministic).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``x_ref = slope t``,
            ``v_ref = slope``, ``a_ref = F_L = 0``.
        """
        out = np.zeros((len(t), 4))
        out[:, 0] = self.slope * t
        out[:, 1] = self.slope
        return out


@dataclass(frozen=True)
class TriangleReference(Reference):
    r"""Symmetric triangle wave with velocity reversals: the paper's Fig. 6 task.

    Starts at 0 rising; reversals at ``period/4 + k period/2``.

    Parameters
    ----------
    amplitude : float
        Half peak-to-peak [m]. Default 1e-5.
    period : float
        Period [s]. Default 0.8 (slope ``4 amplitude / period`` = 5e-5 m/s).

    Notes
    -----
    .. math::

        x_{ref}(t) = \frac{2A}{\pi} \arcsin(\sin \omega t), \qquad
        v_{ref}(t) = \frac{4A}{T} \operatorname{sign}(\cos \omega t), \qquad \omega = \frac{2\pi}{T}

    with ``A = amplitude``, ``T = period``; ``a_ref = F_L = 0`` (paper Sec. 4, Fig. 6).
    """

    amplitude: float = 1e-5
    period: float = 0.8

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Triangle wave of ``amplitude`` and ``period``, at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Unused (the wave is deterministic).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``x_ref`` in
            ``[-amplitude, amplitude]``, ``v_ref = +-4 amplitude / period``, ``a_ref = F_L = 0`` (the
            acceleration impulses at the reversals are not represented).
        """
        w = 2 * np.pi / self.period
        out = np.zeros((len(t), 4))
        out[:, 0] = 2 * self.amplitude / np.pi * np.arcsin(np.clip(np.sin(w * t), -1.0, 1.0))
        out[:, 1] = 4 * self.amplitude / self.period * np.sign(np.round(np.cos(w * t), 12))
        return out


@dataclass(frozen=True)
class MicroStepReference(Reference):
    r"""Micro-positioning: a hold, then smooth moves of 1-5 um that start and stop at rest, under a slowly varying load.

    The task of benchmark v2 (``DHC-MicroStep-v*``) where friction decides the top of the scale:
    every move breaks the piston away from stiction and stops it again, most reverse its direction
    at standstill, and between moves it holds position while the load swings both ways. Each move
    is a cycloidal (raised-cosine velocity) profile, continuous in position and velocity, so that
    its error measures friction rather than the bandwidth of a jump.

    Parameters
    ----------
    moves : tuple of float
        Signed move heights, one after the other [m]. Default ``(2, 3, -1, -4, 5, -2, 1, -3)`` um:
        1-5 um each, five of the seven transitions reversing at standstill, ending 1 um from 0.
    start : float
        Start of the first move [s]. Default 0.2 (the end of the start transient of every cost).
    interval : float
        Time from the start of one move to the start of the next [s]. Default 0.225 (eight moves
        in the 2-s episode).
    duration : float
        Length of each move [s]. Default 0.1 (peak speed ``2 h / duration``: 20-100 um/s, inside
        the Stribeck band, ``vs`` = 1 mm/s); the rest of each interval (0.125 s) is a hold.
    load_amplitude : float
        Amplitude of the sinusoidal load force [N]. Default 100 (the paper's load step).
    load_period : float
        Period of the load [s]. Default 2.0 (one slow swing over the episode, pushing both ways).

    Raises
    ------
    ValueError
        For a non-finite field, a move heavier than 1e-3 m, a non-positive ``duration`` or
        ``load_period``, a negative ``start``, or ``duration`` longer than ``interval``.

    Notes
    -----
    Move :math:`i` of height :math:`h_i` starts at :math:`t_i = t_0 + i\,T_s` and lasts :math:`T`;
    with :math:`s = \mathrm{clip}((t - t_i)/T, 0, 1)`,

    .. math::

        x_{ref}(t) = \sum_i h_i \Big(s - \frac{\sin 2\pi s}{2\pi}\Big), \quad
        v_{ref}(t) = \sum_i \frac{h_i}{T} (1 - \cos 2\pi s), \quad
        a_{ref}(t) = \sum_i \frac{2\pi h_i}{T^2} \sin 2\pi s

    (the derivatives inside each move's span, 0 outside), and :math:`F_L(t) = F \sin(2\pi t / T_L)`
    with :math:`F` = ``load_amplitude``, :math:`T_L` = ``load_period``. The cycloid is the classic
    cam law of zero velocity and acceleration at both ends (e.g. R. L. Norton, *Cam Design and
    Manufacturing Handbook*, 2nd ed., Industrial Press, 2009, ch. 3).

    Examples
    --------
    >>> import numpy as np
    >>> tab = MicroStepReference().table(np.arange(2001) * 1e-3)
    >>> round(float(tab[300, 0]) * 1e6, 6), round(float(tab[-1, 0]) * 1e6, 6)
    (2.0, 1.0)
    """

    moves: tuple[float, ...] = (2e-6, 3e-6, -1e-6, -4e-6, 5e-6, -2e-6, 1e-6, -3e-6)
    start: float = 0.2
    interval: float = 0.225
    duration: float = 0.1
    load_amplitude: float = 100.0
    load_period: float = 2.0

    def __post_init__(self) -> None:
        fields = {
            "start": self.start,
            "interval": self.interval,
            "duration": self.duration,
            "load_amplitude": self.load_amplitude,
            "load_period": self.load_period,
        }
        for name, val in fields.items():
            if not math.isfinite(val):
                raise ValueError(f"MicroStepReference.{name} must be finite, got {val!r}")
        if not all(math.isfinite(h) and abs(h) <= 1e-3 for h in self.moves):
            raise ValueError(f"MicroStepReference.moves must be finite heights in [-1e-3, 1e-3] m, got {self.moves!r}")
        if self.start < 0:
            raise ValueError(f"MicroStepReference.start must be >= 0 [s], got {self.start!r}")
        if not 0 < self.duration <= self.interval:
            raise ValueError(
                f"MicroStepReference.duration must be in (0, interval = {self.interval!r}] [s], got {self.duration!r}"
            )
        if not self.load_period > 0:
            raise ValueError(f"MicroStepReference.load_period must be > 0 [s], got {self.load_period!r}")

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The cycloidal moves and the sinusoidal load, at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Unused (the moves are deterministic).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``x_ref`` the sum of
            the moves started by then, ``v_ref`` and ``a_ref`` its exact derivatives (0 during the holds),
            ``F_L = load_amplitude sin(2 pi t / load_period)``.
        """
        out = np.zeros((len(t), 4))
        T = self.duration
        for i, h in enumerate(self.moves):
            t_i = self.start + i * self.interval
            s = np.clip((t - t_i) / T, 0.0, 1.0)
            inside = (t >= t_i) & (t < t_i + T)
            out[:, 0] += h * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
            out[:, 1] += np.where(inside, h / T * (1.0 - np.cos(2 * np.pi * s)), 0.0)
            out[:, 2] += np.where(inside, 2 * np.pi * h / T**2 * np.sin(2 * np.pi * s), 0.0)
        out[:, 3] = self.load_amplitude * np.sin(2 * np.pi * t / self.load_period)
        return out


@dataclass(frozen=True)
class SineReference(Reference):
    r"""Sinusoidal reference starting at 0 rising: smooth velocity reversals (no paper task uses it).

    Used by the ``generalization`` diagnostic suite (:mod:`dhc_bench.eval.suite`) as a shape outside
    the training references; reversals at ``1/(4 f) + k/(2 f)``.

    Parameters
    ----------
    amplitude : float
        Half peak-to-peak [m]. Default 5e-6.
    frequency : float
        Frequency [Hz]. Default 8.

    Notes
    -----
    .. math::

        x_{ref}(t) = A \sin \omega t, \qquad v_{ref}(t) = A \omega \cos \omega t, \qquad
        a_{ref}(t) = -A \omega^2 \sin \omega t, \qquad \omega = 2 \pi f

    with ``A = amplitude``, ``f = frequency``; ``F_L = 0``.
    """

    amplitude: float = 5e-6
    frequency: float = 8.0

    def __post_init__(self) -> None:
        """Check the parameters."""
        if not (math.isfinite(self.amplitude) and self.amplitude > 0):
            raise ValueError(f"amplitude must be a finite length > 0 m, got {self.amplitude!r}")
        if not (math.isfinite(self.frequency) and self.frequency > 0):
            raise ValueError(f"frequency must be a finite rate > 0 Hz, got {self.frequency!r}")

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Sine of ``amplitude`` and ``frequency``, at times ``t`` [s].

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Unused (the sine is deterministic).

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``x_ref`` in
            ``[-amplitude, amplitude]``, ``v_ref`` and ``a_ref`` its exact derivatives, ``F_L = 0``.
        """
        w = 2 * np.pi * self.frequency
        out = np.zeros((len(t), 4))
        out[:, 0] = self.amplitude * np.sin(w * t)
        out[:, 1] = self.amplitude * w * np.cos(w * t)
        out[:, 2] = -self.amplitude * w * w * np.sin(w * t)
        return out


@dataclass(frozen=True)
class TrackingReference(Reference):
    """Randomized mixtures of holds, steps, ramps, triangles and sines, with random load steps.

    A new trajectory is drawn from the env's ``np_random`` at each reset: after a first hold at 0,
    segments of random kind and length follow one another, continuous in position except at steps.

    Parameters
    ----------
    max_position : float
        Bound on ``|x_ref|`` [m]. Default 2e-4.
    max_step : float
        Largest step height [m]. Default 1e-4.
    max_speed : float
        Largest ramp or triangle slope [m/s]. Default 2e-4.
    max_load : float
        Largest ``|F_L|`` [N]. Default 200.
    segment : tuple of float
        Range of segment lengths [s]. Default (0.15, 0.5).

    Raises
    ------
    ValueError
        From :meth:`table` without a random generator.
    """

    max_position: float = 2e-4
    max_step: float = 1e-4
    max_speed: float = 2e-4
    max_load: float = 200.0
    segment: tuple[float, float] = (0.15, 0.5)
    randomized = True

    KINDS = ("hold", "step", "ramp", "triangle", "sine")

    def table(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """A new random trajectory at times ``t`` [s], drawn from ``rng``.

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape ``(n,)``, evenly spaced from 0 [s].
        rng : numpy.random.Generator, optional
            Required: the env's ``np_random``; the draw advances it.

        Returns
        -------
        numpy.ndarray
            ``(n, 4)`` float64 array ``(x_ref, v_ref, a_ref, F_L)`` [m, m/s, m/s^2, N]: ``|x_ref|`` at most
            ``max_position``, ``|F_L|`` at most ``max_load`` (up to three load steps).
        """
        if rng is None:
            raise ValueError("TrackingReference needs a random generator (the env's np_random)")
        n = len(t)
        dt = float(t[1] - t[0]) if n > 1 else 1e-3
        out = np.zeros((n, 4))
        k = round(rng.uniform(0.05, 0.2) / dt)  # first hold at 0
        level = 0.0
        while k < n:
            m = min(n - k, max(1, round(rng.uniform(*self.segment) / dt)))
            tau = np.arange(m) * dt
            kind = self.KINDS[int(rng.integers(len(self.KINDS)))]
            x = np.full(m, level)
            v = np.zeros(m)
            a = np.zeros(m)
            if kind == "step":
                h = rng.uniform(0.1, 1.0) * self.max_step * rng.choice([-1.0, 1.0])
                if abs(level + h) > self.max_position:
                    h = -h
                x += h
            elif kind == "ramp":
                s = rng.uniform(0.05, 1.0) * self.max_speed * rng.choice([-1.0, 1.0])
                if abs(level + s * tau[-1]) > self.max_position:
                    s = -s
                x += s * tau
                v[:] = s
            elif kind == "triangle":
                s = rng.uniform(0.1, 1.0) * self.max_speed
                amp = rng.uniform(5e-6, 3e-5)
                per = 4 * amp / s
                w = 2 * np.pi / per
                sgn = rng.choice([-1.0, 1.0])
                x += sgn * 2 * amp / np.pi * np.arcsin(np.clip(np.sin(w * tau), -1.0, 1.0))
                v[:] = sgn * s * np.sign(np.round(np.cos(w * tau), 12))
            elif kind == "sine":
                amp = rng.uniform(5e-6, 5e-5)
                f = rng.uniform(0.5, 5.0)
                w = 2 * np.pi * f
                sgn = rng.choice([-1.0, 1.0])
                x += sgn * amp * np.sin(w * tau)
                v[:] = sgn * amp * w * np.cos(w * tau)
                a[:] = -sgn * amp * w * w * np.sin(w * tau)
            out[k : k + m, 0], out[k : k + m, 1], out[k : k + m, 2] = x, v, a
            # the next segment starts where this one would continue
            level = float(x[-1] + v[-1] * dt)
            if abs(level) > self.max_position:
                level = math.copysign(self.max_position, level)
            k += m
        # load: up to three steps at random times (after 0.1 s, or half of a shorter episode)
        t_end = float(t[-1]) if n > 1 else 1.0
        for _ in range(int(rng.integers(0, 4))):
            t_load = rng.uniform(min(0.1, 0.5 * t_end), t_end)
            out[t >= t_load, 3] = rng.uniform(-self.max_load, self.max_load)
        return out
