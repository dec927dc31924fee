"""Physical parameters of the digital hydraulic cylinder and of its LuGre friction.

Two frozen dataclasses hold every constant of the plant, in SI units:

* :class:`CylinderParams` - stepper motor, feedback nut / ball screw, spool valve, cylinder and load
  (paper eqs. 1, 3, 4, 5);
* :class:`LuGreParams` - the LuGre friction model (paper eq. 2).

The defaults are the corrected set of ``docs/parameters.md`` (the paper's printed values where
it gives them, typical values with a cited reason where it is silent). :func:`paper_preset` returns
the set as printed, with the Stribeck velocity ``vs = 0.1`` m/s, so that users can see the
difference: at 0.1 m/s the Stribeck term is inert at the tasks' 50 um/s and stick-slip vanishes.

Every constructor validates its fields against physical ranges (:data:`CYLINDER_RANGES`,
:data:`FRICTION_RANGES`, :data:`SENSING_RANGES`, each documented with the field); a bad value,
of any type, raises :class:`ValueError` naming the field and its allowed range.

References
----------
.. [1] "Research on Adaptive Friction Compensation of Digital Hydraulic Cylinder Based on LuGre
   Friction Model" (the paper; equation numbers are its own).
.. [2] C. Canudas de Wit, H. Olsson, K. J. Astrom, P. Lischinsky, "A new model for control of
   systems with friction", IEEE TAC 40(3), 1995.
.. [3] H. E. Merritt, "Hydraulic Control Systems", Wiley, 1967.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np
from numba.extending import register_jitable

__all__ = [
    "CYLINDER_RANGES",
    "FRICTION_FIELDS",
    "FRICTION_RANGES",
    "MAX_STEPS_PER_REV",
    "OBSERVER_LIMIT",
    "SENSING_PROFILES",
    "SENSING_RANGES",
    "CylinderParams",
    "LuGreParams",
    "Range",
    "SensingParams",
    "is_real",
    "paper_preset",
    "short_repr",
    "stribeck",
]

#: Order of the friction parameters wherever they travel as an array (drift tables, kernel).
FRICTION_FIELDS: tuple[str, ...] = ("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2")


@register_jitable(inline="always")
def stribeck(v: float, fc: float, fs: float, vs: float) -> float:
    """The static Stribeck curve ``sigma0 g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2)`` [N] (paper eq. 2, corrected).

    The one definition of the curve: numba compiles it into the kernel (:mod:`dhc_env.plant`, where
    it is inlined), and Python calls it as a plain function (the controllers, :class:`LuGreParams`).
    The independent check simulator :mod:`dhc_env.validation` keeps its own copy on purpose.

    Parameters
    ----------
    v : float
        Velocity [m/s].
    fc : float
        Coulomb friction force Fc [N].
    fs : float
        Static friction force Fs [N].
    vs : float
        Stribeck velocity vs [m/s], > 0.

    Returns
    -------
    float
        The friction force of steady sliding at speed ``|v|`` without the viscous part [N]; the
        LuGre function ``g(v)`` [m] is this over ``sigma0``.

    Notes
    -----
    LuGre model, paper eq. (2), with the exponent corrected to ``(v / vs)^2``
    (``docs/corrections.md``)::

        g(v) sigma0 = Fc + (Fs - Fc) exp(-(v / vs)^2)

    It falls from ``Fs`` at rest to ``Fc`` in sliding, to ``Fc + (Fs - Fc)/e`` at ``|v| = vs``.
    The expression is kept as written (``(v / vs) ** 2``, ``math.exp``): its floating-point
    operations are those the kernel and the controllers always ran.

    Examples
    --------
    >>> stribeck(0.0, 400.0, 800.0, 1e-3)
    800.0
    >>> round(stribeck(1e-3, 400.0, 800.0, 1e-3), 6)  # Fc + (Fs - Fc) / e
    547.151776
    """
    return fc + (fs - fc) * math.exp(-((v / vs) ** 2))


class Range(NamedTuple):
    """The allowed range of a numeric field: ``low <= value <= high`` (``low < value`` if ``low_open``).

    Parameters
    ----------
    low : float
        Lower bound [the field's unit].
    high : float
        Upper bound [the field's unit].
    unit : str
        The field's unit, for messages (``"-"`` for a dimensionless field).
    low_open : bool
        Whether ``low`` itself is excluded. Default ``False``.
    """

    low: float
    high: float
    unit: str
    low_open: bool = False

    def describe(self) -> str:
        """The range as text, e.g. ``"(0, 1]"`` or ``"[0.001, 1e+16] kg"``."""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{self.suffix}"

    @property
    def suffix(self) -> str:
        """The unit as a suffix of a number (``" kg"``; empty for a dimensionless field)."""
        return "" if self.unit == "-" else f" {self.unit}"

    def contains(self, value: Any) -> bool:
        """Whether ``value`` is a real number (not a bool) inside the range.

        Integers are compared exactly, so that one too large for a float (``10**400``) is simply
        out of range; NaN and infinities are outside every range.

        Parameters
        ----------
        value : Any
            The value to test, in the field's unit; any type (a non-number is simply outside).

        Returns
        -------
        bool
            True when ``value`` is a finite real number within ``[low, high]`` (``(low, high]`` when
            ``low_open``).
        """
        if not is_real(value):
            return False
        if isinstance(value, (float, np.floating)) and not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        return bool(above and value <= self.high)


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number of a built-in or numpy type (bools excluded).

    Parameters
    ----------
    value : Any
        The value to test.

    Returns
    -------
    bool
        True for an ``int``, ``float``, numpy integer or numpy floating value that is not a bool
        (``bool`` or ``numpy.bool_``); NaN and infinities count (finiteness is checked apart).
    """
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.floating, np.integer))


def _check(name: str, value: Any, rng: Range) -> None:
    """Raise a ValueError naming ``name`` and its range unless ``value`` is a finite real number within ``rng``.

    Parameters
    ----------
    name : str
        Field name, as the user spells it.
    value : Any
        The value to check.
    rng : Range
        The allowed range.

    Raises
    ------
    ValueError
        ``"<name> must be a real number ..."``, ``"<name> must be finite ..."`` or
        ``"<name> must be >= <low> and <= <high> <unit>, got ..."``.
    """
    if rng.contains(value):
        return
    allowed = rng.describe()
    if not is_real(value):
        raise ValueError(f"{name} must be a real number in {allowed}, got {short_repr(value)}")
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        raise ValueError(f"{name} must be finite, in {allowed}, got {value!r}")
    low = f"{'>' if rng.low_open else '>='} {rng.low:g}"
    raise ValueError(f"{name} must be {low} and <= {rng.high:g}{rng.suffix}, got {short_repr(value)}")


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)``, shortened: a huge integer or a long sequence stays readable in a message.

    Parameters
    ----------
    value : Any
        The value to show.
    limit : int
        Longest result [characters], >= 4. Default 80.

    Returns
    -------
    str
        Its ``repr`` (``<TypeName>`` when that raises), cut to ``limit`` characters ending in ``...``.
    """
    try:
        text = repr(value)
    except Exception:  # a user object whose repr fails still gets a message
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


#: Allowed range of every numeric field of :class:`CylinderParams` [SI]. Wide enough for any real
#: cylinder (a 1 mm^2 piston to a 10 m^2 press; 1 kPa to 1 GPa of supply), narrow enough that the
#: derived quantities (``kq``, ``Kv``, ``omega_h``, the Routh coefficients) are finite floats. The
#: mass goes up to 1e16 kg so that a test can make the load inertial (prescribed velocity).
CYLINDER_RANGES: dict[str, Range] = {
    "A": Range(1e-6, 10.0, "m^2"),
    "V0": Range(1e-8, 10.0, "m^3"),
    "w": Range(1e-6, 10.0, "m"),
    "m": Range(1e-3, 1e16, "kg"),
    "ps": Range(1e3, 1e9, "Pa"),
    "p1": Range(1e-5, 1.0, "m"),
    "p2": Range(1e-5, 1.0, "m"),
    "k3": Range(1e-3, 1e3, "-"),
    "k4": Range(1e-3, 1e9, "rad per unit of u"),
    "beta": Range(1e5, 1e11, "Pa"),
    "rho": Range(1.0, 2e4, "kg/m^3"),
    "Cd": Range(1e-3, 1.0, "-"),
    "kc": Range(0.0, 1e-6, "m^3/(s Pa)"),
    "ctp": Range(0.0, 1e-6, "m^3/(s Pa)"),
    "x_v_max": Range(1e-7, 0.1, "m"),
    "x_limit": Range(1e-6, 10.0, "m"),
}
#: Largest stepper resolution ``steps_per_rev`` [steps/rev]; microstepping drives reach about 1e6.
MAX_STEPS_PER_REV = 10_000_000

#: Allowed range of every field of :class:`LuGreParams` [SI]. The bristle stiffness and the viscous
#: coefficient reach far beyond any real seal (1e9 N/m, 2e3 N s/m by default) so that stiffness
#: studies fit; the kernel bounds the work of a step however stiff the bristles are.
FRICTION_RANGES: dict[str, Range] = {
    "Fc": Range(0.0, 1e6, "N"),
    "Fs": Range(0.0, 1e6, "N"),
    "vs": Range(1e-7, 10.0, "m/s"),
    "sigma0": Range(0.0, 1e17, "N/m"),
    "sigma1": Range(0.0, 1e10, "N s/m"),
    "sigma2": Range(0.0, 1e9, "N s/m"),
}

#: Largest ``v_bandwidth * dt`` [-] of a stable velocity observer, ``2 (sqrt(2) - 1)``
#: (:meth:`SensingParams.observer_gains`).
OBSERVER_LIMIT: float = 2.0 * (math.sqrt(2.0) - 1.0)

#: Allowed range of every field of :class:`SensingParams` [SI].
SENSING_RANGES: dict[str, Range] = {
    "x_resolution": Range(0.0, 1e-3, "m"),
    "x_noise": Range(0.0, 1e-3, "m"),
    "v_bandwidth": Range(0.0, 1e5, "rad/s"),
    "p_resolution": Range(0.0, 1e7, "Pa"),
    "p_noise": Range(0.0, 1e7, "Pa"),
    "load_noise": Range(0.0, 1e5, "N"),
    "load_offset": Range(-1e5, 1e5, "N"),
}


@dataclass(frozen=True)
class CylinderParams:
    """Stepper motor, feedback screw, spool valve, cylinder and load of the digital hydraulic cylinder.

    Parameters
    ----------
    A : float
        Piston area of the control chamber [m^2]. Default 0.005 (paper).
        Allowed: [1e-06, 10] m^2.
    V0 : float
        Control-chamber volume [m^3]. Default 5e-4 (paper).
        Allowed: [1e-08, 10] m^3.
    w : float
        Spool-valve area gradient (port width) [m]. Default 0.0848 (paper: 84.8 mm).
        Allowed: [1e-06, 10] m.
    m : float
        Moving mass: piston, rod and load [kg]. Default 500 (paper).
        Allowed: [0.001, 1e+16] kg.
    ps : float
        Supply pressure [Pa]. Default 7e6 (paper).
        Allowed: [1000, 1e+09] Pa.
    p1 : float
        Lead of the feedback nut [m]. Default 1.5e-3 (paper). Gives ``k1 = p1 / (2 pi)`` [m/rad].
        Allowed: [1e-05, 1] m.
    p2 : float
        Lead of the ball screw [m]. Default 20e-3 (paper). Gives ``k2 = 2 pi / p2`` [rad/m].
        Allowed: [1e-05, 1] m.
    k3 : float
        Position-sensor gain of the feedback link, ``y = k3 x`` [-]. Default 0.5 (paper).
        Allowed: [0.001, 1000].
    k4 : float
        Stepper-motor gain, ``theta_v = k4 u`` [rad per unit of u]. Default 18000 (paper).
        Allowed: [0.001, 1e+09] rad per unit of u.
    beta : float
        Effective bulk modulus of the oil with hoses and entrained air [Pa]. Default 7e8 (typical
        effective value, [3]).
        Allowed: [100000, 1e+11] Pa.
    rho : float
        Oil density [kg/m^3]. Default 850 (mineral oil).
        Allowed: [1, 20000] kg/m^3.
    Cd : float
        Discharge coefficient of the metering orifice [-]. Default 0.61 (sharp-edged orifice, [3]).
        Allowed: [0.001, 1].
    kc : float
        Flow-pressure coefficient of the valve [m^3/(s Pa)]. Default 9.5e-11 (chosen so that
        ``Kce = kc + ctp = 1e-10``; the inner loop needs ``Kce > Kv V0 / beta = 5e-11``).
        Allowed: [0, 1e-06] m^3/(s Pa).
    ctp : float
        Total leakage coefficient of the cylinder [m^3/(s Pa)]. Default 5e-12 (typical).
        Allowed: [0, 1e-06] m^3/(s Pa).
    x_v_max : float
        Spool stroke limit, ``|x_v| <= x_v_max`` [m]. Default 1e-3 (the tasks need 18 um at most).
        Allowed: [1e-07, 0.1] m.
    steps_per_rev : int or None
        Stepper resolution; ``theta_v`` is quantized to ``2 pi / steps_per_rev`` [rad]. Default
        ``None`` (continuous); 51200 microsteps/rev is a realistic option (0.39 um of piston).
        Allowed: None or an integer in [1, 10_000_000] steps/rev.
    x_limit : float
        Safe range of the piston about its start, ``|x| <= x_limit`` [m]; leaving it ends an episode.
        Default 0.01 (a hundred times the tasks' travel, well inside any stroke).
        Allowed: [1e-06, 10] m.

    Notes
    -----
    Plant, paper eqs. (1)-(5) as corrected in ``docs/corrections.md``::

        theta_v = k4 u                                     (1) stepper motor
        x_v     = k1 (theta_v - k2 x),  |x_v| <= x_v_max         feedback nut and ball screw
        q       = kq x_v - kc p,  kq = Cd w sqrt(ps / rho)  (3) linearized valve
        dp/dt   = beta / V0 (kq x_v - Kce p - A v)          (4) continuity, Kce = kc + ctp
        m dv/dt = A p - F_f - F_L                           (5) force balance

    Without an outer loop the cylinder is a mechanical position servo with velocity gain
    ``Kv = kq k1 k2 / A`` and rests at ``x = p2 theta_v / (2 pi)``.
    """

    A: float = 0.005
    V0: float = 5e-4
    w: float = 0.0848
    m: float = 500.0
    ps: float = 7e6
    p1: float = 1.5e-3
    p2: float = 20e-3
    k3: float = 0.5
    k4: float = 18000.0
    beta: float = 7e8
    rho: float = 850.0
    Cd: float = 0.61
    kc: float = 9.5e-11
    ctp: float = 5e-12
    x_v_max: float = 1e-3
    steps_per_rev: int | None = None
    x_limit: float = 0.01

    def __post_init__(self) -> None:
        for name, rng in CYLINDER_RANGES.items():
            _check(name, getattr(self, name), rng)
        spr = self.steps_per_rev
        if spr is not None and (
            isinstance(spr, (bool, np.bool_))
            or not isinstance(spr, (int, np.integer))
            or not 1 <= spr <= MAX_STEPS_PER_REV
        ):
            raise ValueError(
                f"steps_per_rev must be None or an integer in [1, {MAX_STEPS_PER_REV}] steps/rev, got {short_repr(spr)}"
            )
        if not self.is_stable():
            raise ValueError(
                f"the mechanical position loop is unstable: velocity gain Kv = {self.Kv:.4g} 1/s must be "
                f"< {self.Kv_critical:.4g} 1/s (Routh-Hurwitz with Kce = kc + ctp = {self.Kce:.3g}); "
                "raise kc/ctp or lower w, p1 or 1/p2"
            )

    # ----- derived quantities -------------------------------------------------------------------
    @property
    def kq(self) -> float:
        """Valve flow gain ``Cd w sqrt(ps / rho)`` [m^2/s] (paper eq. 3)."""
        return self.Cd * self.w * math.sqrt(self.ps / self.rho)

    @property
    def Kce(self) -> float:
        """Total flow-pressure coefficient ``kc + ctp`` [m^3/(s Pa)] (paper eq. 4)."""
        return self.kc + self.ctp

    @property
    def k1(self) -> float:
        """Feedback-nut gain ``p1 / (2 pi)`` [m/rad]."""
        return self.p1 / (2.0 * math.pi)

    @property
    def k2(self) -> float:
        """Ball-screw gain ``2 pi / p2`` [rad/m]."""
        return 2.0 * math.pi / self.p2

    @property
    def Kv(self) -> float:
        """Velocity gain of the mechanical position loop ``kq k1 k2 / A`` [1/s]."""
        return self.kq * self.k1 * self.k2 / self.A

    @property
    def omega_h(self) -> float:
        """Hydraulic natural frequency ``sqrt(beta A^2 / (V0 m))`` [rad/s]."""
        return math.sqrt(self.beta * self.A**2 / (self.V0 * self.m))

    def zeta_h(self, sigma2: float = 0.0) -> float:
        """Hydraulic damping ratio [-] of the valve-cylinder-mass second-order part.

        ``zeta_h = Kce/(2A) sqrt(beta m / V0) + sigma2/(4A) sqrt(V0 / (beta m))`` ([3], single
        control chamber of volume V0, viscous friction sigma2 [N s/m]).

        Parameters
        ----------
        sigma2 : float
            Viscous friction coefficient [N s/m].
        """
        return self.Kce / (2 * self.A) * math.sqrt(self.beta * self.m / self.V0) + sigma2 / (4 * self.A) * math.sqrt(
            self.V0 / (self.beta * self.m)
        )

    @property
    def tau_p(self) -> float:
        """Pressure time constant ``V0 / (beta Kce)`` [s]."""
        return self.V0 / (self.beta * self.Kce)

    def _char_poly(self, sigma2: float = 0.0) -> tuple[float, float, float]:
        """Coefficients ``(a2, a1, a0)`` of ``s^3 + a2 s^2 + a1 s + a0`` of the linear loop."""
        a2 = self.beta * self.Kce / self.V0 + sigma2 / self.m
        a1 = self.beta * self.A**2 / (self.V0 * self.m) + self.beta * self.Kce * sigma2 / (self.V0 * self.m)
        a0 = self.beta * self.A * self.kq * self.k1 * self.k2 / (self.V0 * self.m)
        return a2, a1, a0

    @property
    def Kv_critical(self) -> float:
        """Largest velocity gain [1/s] for which the frictionless mechanical loop is stable (Routh)."""
        a2, a1, _ = self._char_poly()
        return a2 * a1 / self.omega_h**2

    def is_stable(self, sigma2: float = 0.0) -> bool:
        """Whether the linearized mechanical loop (viscous friction ``sigma2`` [N s/m]) is stable.

        Routh-Hurwitz on the characteristic polynomial ``s^3 + a2 s^2 + a1 s + a0`` of
        :meth:`linear_matrix`: all coefficients positive and ``a2 a1 > a0``.

        Parameters
        ----------
        sigma2 : float
            Viscous friction coefficient [N s/m], >= 0. Default 0 (frictionless).

        Returns
        -------
        bool
            True when every eigenvalue of the linear loop has a negative real part.
        """
        a2, a1, a0 = self._char_poly(sigma2)
        return a2 > 0 and a1 > 0 and a0 > 0 and a2 * a1 > a0

    def linear_matrix(self, sigma2: float = 0.0) -> np.ndarray:
        """State matrix of the loop linearized in sliding, states ``(x, v, p)``.

        Parameters
        ----------
        sigma2 : float
            Viscous friction coefficient [N s/m] (the LuGre force linearized in sliding).

        Returns
        -------
        numpy.ndarray
            A 3x3 array [SI].
        """
        b = self.beta / self.V0
        return np.array(
            [
                [0.0, 1.0, 0.0],
                [0.0, -sigma2 / self.m, self.A / self.m],
                [-b * self.kq * self.k1 * self.k2, -b * self.A, -b * self.Kce],
            ]
        )

    def linear_eigenvalues(self, sigma2: float = 0.0) -> np.ndarray:
        """Eigenvalues [1/s] of :meth:`linear_matrix`, sorted by imaginary part.

        Parameters
        ----------
        sigma2 : float
            Viscous friction coefficient [N s/m], >= 0. Default 0 (frictionless).

        Returns
        -------
        numpy.ndarray
            The three complex eigenvalues [1/s], shape ``(3,)``.
        """
        ev = np.linalg.eigvals(self.linear_matrix(sigma2))
        return ev[np.argsort(ev.imag)]

    def u_for_position(self, x: float) -> float:
        """Controller output u that makes the mechanical servo rest at piston position ``x`` [m].

        Parameters
        ----------
        x : float
            Piston position [m].

        Returns
        -------
        float
            The output ``u = x k2 / k4`` [units of u] whose motor angle ``theta_v = k4 u`` puts the
            feedback nut's rest point at ``x``.
        """
        return x * self.k2 / self.k4

    def friction_deadband(self, Fs: float) -> float:
        """Position deadband [m] of the mechanical loop alone against stiction ``Fs`` [N]: ``Fs Kce/(A^2 Kv)``.

        Parameters
        ----------
        Fs : float
            Static (breakaway) friction force [N], >= 0.

        Returns
        -------
        float
            The largest position error [m] at which the loop's pressure cannot yet break the piston
            free.
        """
        return Fs * self.Kce / (self.A**2 * self.Kv)

    def replace(self, **changes: Any) -> CylinderParams:
        """Return a copy with ``changes`` applied (validated).

        Parameters
        ----------
        **changes : Any
            New values by field name (``A=0.004``), in the fields' SI units and within
            :data:`CYLINDER_RANGES`.

        Returns
        -------
        CylinderParams
            The new parameter set; ``self`` is unchanged.

        Raises
        ------
        ValueError
            For an unknown field name, or a value outside its allowed range.
        """
        _reject_unknown(self, changes)
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-serializable)."""
        return asdict(self)


@dataclass(frozen=True)
class LuGreParams:
    """LuGre friction parameters (paper eq. 2).

    Parameters
    ----------
    Fc : float
        Coulomb friction force [N]. Default 400 (paper).
        Allowed: [0, 1e+06] N.
    Fs : float
        Static (stiction) friction force [N], ``Fs >= Fc``. Default 800 (paper).
        Allowed: [0, 1e+06] N.
    vs : float
        Stribeck velocity [m/s]. Default 1e-3: the usual LuGre value [2]. The paper prints 0.1,
        which makes the Stribeck term inert at the tasks' speeds (see :func:`paper_preset`).
        Allowed: [1e-07, 10] m/s.
    sigma0 : float
        Bristle stiffness [N/m]. Default 1e9: pre-sliding ``Fs / sigma0 = 0.8`` um; at <= 3e8 the
        10 um tasks stay elastic and stick-slip vanishes.
        Allowed: [0, 1e+17] N/m.
    sigma1 : float
        Bristle damping [N s/m]. Default ``2 * 0.1 * sqrt(sigma0 m)`` = 1.414e5 (damping ratio 0.1
        with m = 500 kg).
        Allowed: [0, 1e+10] N s/m.
    sigma2 : float
        Viscous friction coefficient [N s/m]. Default 2000 (typical).
        Allowed: [0, 1e+09] N s/m.

    Notes
    -----
    LuGre model, paper eq. (2) with the Stribeck typo ``exp(-(v vs)^2)`` corrected::

        dz/dt = v - |v| z / g(v)
        g(v)  = (Fc + (Fs - Fc) exp(-(v / vs)^2)) / sigma0            [m]
        F_f   = sigma0 z + sigma1 dz/dt + sigma2 v                    [N]

    At constant velocity ``z -> sign(v) g(v)`` and ``F_f -> sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2))
    + sigma2 v`` (the Stribeck curve). ``Fc = Fs = sigma0 = sigma1 = 0`` switches friction off except
    the viscous part (:meth:`frictionless`).
    """

    Fc: float = 400.0
    Fs: float = 800.0
    vs: float = 1e-3
    sigma0: float = 1e9
    sigma1: float = 2 * 0.1 * math.sqrt(1e9 * 500.0)
    sigma2: float = 2000.0

    def __post_init__(self) -> None:
        for name, rng in FRICTION_RANGES.items():
            _check(name, getattr(self, name), rng)
        if self.Fs < self.Fc:
            raise ValueError(f"Fs must be >= Fc = {self.Fc} N (stiction is at least Coulomb friction), got {self.Fs}")
        if self.Fs > 0 and self.sigma0 <= 0:
            raise ValueError(f"sigma0 must be > 0 when Fs > 0 (bristle stiffness), got {self.sigma0}")

    @classmethod
    def frictionless(cls, sigma2: float = 0.0) -> LuGreParams:
        """No Coulomb or Stribeck friction; only the viscous part ``sigma2 v`` [N s/m] if given.

        Parameters
        ----------
        sigma2 : float
            Viscous friction coefficient [N s/m], in [0, 1e9]. Default 0 (no friction at all).

        Returns
        -------
        LuGreParams
            ``Fc = Fs = sigma0 = sigma1 = 0`` and the given ``sigma2`` (``vs`` is a placeholder,
            1e-3 m/s, inert without Fs).
        """
        return cls(Fc=0.0, Fs=0.0, vs=1e-3, sigma0=0.0, sigma1=0.0, sigma2=sigma2)

    def as_array(self) -> np.ndarray:
        """The parameters as a float64 array in :data:`FRICTION_FIELDS` order."""
        return np.array([getattr(self, n) for n in FRICTION_FIELDS], dtype=np.float64)

    @classmethod
    def from_array(cls, values: np.ndarray) -> LuGreParams:
        """Build from an array in :data:`FRICTION_FIELDS` order.

        Parameters
        ----------
        values : numpy.ndarray
            Six numbers ``(Fc [N], Fs [N], vs [m/s], sigma0 [N/m], sigma1 [N s/m], sigma2 [N s/m])``, as
            :meth:`as_array` gives them.

        Returns
        -------
        LuGreParams
            The parameter set, validated.

        Raises
        ------
        ValueError
            If ``values`` has not six entries, or an entry is outside its range of :data:`FRICTION_RANGES`.
        """
        return cls(**{n: float(v) for n, v in zip(FRICTION_FIELDS, values, strict=True)})

    def g(self, v: float | np.ndarray) -> float | np.ndarray:
        """Stribeck function ``g(v)`` [m] (paper eq. 2, corrected) at velocity ``v`` [m/s]: stribeck / sigma0.

        Parameters
        ----------
        v : float or numpy.ndarray
            Velocity [m/s] (any shape).

        Returns
        -------
        float or numpy.ndarray
            ``g(v) = (Fc + (Fs - Fc) exp(-(v/vs)^2)) / sigma0`` [m], the bristle deflection of steady
            sliding, of ``v``'s shape. Undefined (division by zero) when ``sigma0 = 0``.
        """
        return _stribeck_array(v, self) / self.sigma0

    def steady_state_force(self, v: float | np.ndarray) -> float | np.ndarray:
        """Friction force [N] at constant velocity ``v`` [m/s]: the Stribeck curve, ``sign(v) stribeck + sigma2 v``.

        Parameters
        ----------
        v : float or numpy.ndarray
            Constant sliding velocity [m/s] (any shape).

        Returns
        -------
        float or numpy.ndarray
            The steady-state LuGre friction force [N] (``sigma0 z + sigma1 dz/dt + sigma2 v`` with
            ``dz/dt = 0``), of ``v``'s shape; 0 at ``v = 0``.
        """
        v = np.asarray(v, dtype=float)
        return np.sign(v) * _stribeck_array(v, self) + self.sigma2 * v

    def replace(self, **changes: Any) -> LuGreParams:
        """Return a copy with ``changes`` applied (validated).

        Parameters
        ----------
        **changes : Any
            New values by field name (``Fs=250.0``), in the fields' SI units and within
            :data:`FRICTION_RANGES`.

        Returns
        -------
        LuGreParams
            The new parameter set; ``self`` is unchanged.

        Raises
        ------
        ValueError
            For an unknown field name, a value outside its allowed range, or ``Fs < Fc``.
        """
        _reject_unknown(self, changes)
        return replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Plain-dict form (JSON-serializable)."""
        return asdict(self)


def _stribeck_array(v: float | np.ndarray, f: LuGreParams) -> np.ndarray:
    """:func:`stribeck` of ``f`` at every element of ``v`` [m/s], as a float64 array of ``v``'s shape [N]."""
    return np.vectorize(stribeck, otypes=[np.float64])(np.asarray(v, dtype=np.float64), f.Fc, f.Fs, f.vs)


def _reject_unknown(obj: Any, changes: dict[str, Any]) -> None:
    names = {f.name for f in fields(obj)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ValueError(f"unknown {type(obj).__name__} field(s) {unknown}; allowed: {sorted(names)}")


def paper_preset() -> tuple[CylinderParams, LuGreParams]:
    """The parameters as the paper prints them: the corrected defaults with ``vs = 0.1`` m/s.

    Returns
    -------
    tuple of CylinderParams and LuGreParams
        ``(CylinderParams(), LuGreParams(vs=0.1))``.

    Examples
    --------
    >>> cyl, fric = paper_preset()
    >>> fric.vs
    0.1
    """
    return CylinderParams(), LuGreParams(vs=0.1)


@dataclass(frozen=True)
class SensingParams:
    """The sensors of the axis and the drive's velocity estimate (benchmark v1).

    Every measured signal of the observation comes from one of these models; ``ideal()`` is the
    v0 plant's perfect sensing (exact position, velocity, pressure and load).

    Parameters
    ----------
    x_resolution : float
        Resolution of the linear encoder [m]; the reading is ``q round(x_noisy / q)``; 0 for none.
        Realistic default 1e-7 (0.1 um: an interpolated optical linear encoder, e.g. 20 um grating
        period with 200-fold interpolation, typical of precision machine axes).
        Allowed: [0, 0.001] m.
    x_noise : float
        Standard deviation of the encoder's position noise, before quantization [m]. Realistic
        default 5e-8 (interpolation error and electrical noise of such an encoder).
        Allowed: [0, 0.001] m.
    v_bandwidth : float
        Bandwidth ``w_o`` of the drive's velocity estimator [rad/s]; 0 passes the true velocity
        (ideal). Realistic default 300. The velocity is not measured: it is estimated from the
        encoder reading ``x_m`` by the second-order tracking observer (alpha-beta filter) that
        servo drives run on encoder counts, with a double pole at ``-w_o``::

            x_pred = x_hat + v_hat dt
            r      = x_m - x_pred
            x_hat  = x_pred + 2 w_o dt r
            v_hat  = v_hat + w_o^2 dt r

        At 300 rad/s it turns the 0.1 um counts of a 50 um/s creep (raw differencing: 8e-5 m/s of
        noise, more than the speed) into an estimate with about 5e-6 m/s of noise, and it has no
        lag at constant velocity.
        Allowed: [0, 100000] rad/s, and ``w_o dt < 2 (sqrt(2) - 1) = 0.8284`` with the env's control
        period dt (a stable observer: 828 rad/s at 1 kHz).
    p_resolution : float
        Resolution of the pressure transducer's ADC [Pa]; 0 for none. Realistic default 305
        (16 bits over +-10 MPa).
        Allowed: [0, 1e+07] Pa.
    p_noise : float
        Standard deviation of the pressure reading [Pa]. Realistic default 1e4 (0.1 % of a
        10 MPa transducer's range, a typical accuracy class).
        Allowed: [0, 1e+07] Pa.
    load_noise : float
        Standard deviation of the load cell's reading [N]. Realistic default 1.0.
        Allowed: [0, 100000] N.
    load_offset : float
        Calibration offset of the load cell [N] (added to every reading). Realistic default 2.0.
        Allowed: [-100000, 100000] N.

    Notes
    -----
    Measured signals at control step ``k`` (``n_*`` independent standard normal draws)::

        x_m = q_x round((x + sigma_x n_x) / q_x)
        p_m = q_p round((p + sigma_p n_p) / q_p)
        F_m = F_L + offset + sigma_F n_F

    and ``v_hat`` from the observer above. The adaptive law's load feed-forward and every other
    controller see only these signals.
    """

    x_resolution: float = 1e-7
    x_noise: float = 5e-8
    v_bandwidth: float = 300.0
    p_resolution: float = 305.0
    p_noise: float = 1e4
    load_noise: float = 1.0
    load_offset: float = 2.0

    def __post_init__(self) -> None:
        for name, rng in SENSING_RANGES.items():
            _check(name, getattr(self, name), rng)

    @classmethod
    def ideal(cls) -> SensingParams:
        """Perfect sensing (the v0 plant): exact position, velocity, pressure and load."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def is_ideal(self) -> bool:
        """True when every signal is exact."""
        return self == SensingParams.ideal()

    def observer_gains(self, dt: float) -> tuple[float, float]:
        """Gains ``(alpha, beta / dt)`` of the velocity observer at control period ``dt`` [s].

        Parameters
        ----------
        dt : float
            Control period [s].

        Returns
        -------
        tuple of float
            ``alpha = 2 w_o dt`` [-] and ``w_o^2 dt`` [1/s].

        Raises
        ------
        ValueError
            When the discrete observer would be unstable: ``w_o dt >= 2 (sqrt(2) - 1) = 0.8284``
            (:data:`OBSERVER_LIMIT`).

        Notes
        -----
        The estimation error of the observer obeys ``e' = A e`` with characteristic polynomial
        ``z^2 - (2 - alpha - beta) z + (1 - alpha)``, ``alpha = 2 q``, ``beta = q^2``, ``q = w_o dt``.
        Jury's conditions (``|1 - alpha| < 1``, ``4 - 2 alpha - beta > 0``) hold for
        ``0 <= q < 2 (sqrt(2) - 1)``; past that the estimate diverges, so the configuration is refused.
        """
        w = self.v_bandwidth
        if w * dt >= OBSERVER_LIMIT:
            raise ValueError(
                f"sensing.v_bandwidth must be < 1/dt = {1.0 / dt:g} rad/s times 2 (sqrt(2) - 1) = "
                f"{OBSERVER_LIMIT:.4f}, i.e. < {OBSERVER_LIMIT / dt:.4g} rad/s, for a stable velocity observer, "
                f"got {w!r}"
            )
        return 2.0 * w * dt, w * w * dt

    def replace(self, **changes: Any) -> SensingParams:
        """Return a copy with ``changes`` applied (validated).

        Parameters
        ----------
        **changes : Any
            New values by field name (``x_noise=2e-7``), in the fields' SI units and within
            :data:`SENSING_RANGES`.

        Returns
        -------
        SensingParams
            The new parameter set; ``self`` is unchanged.

        Raises
        ------
        ValueError
            For an unknown field name, or a value outside its allowed range.
        """
        _reject_unknown(self, changes)
        return replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Plain-dict form (JSON-serializable)."""
        return asdict(self)


#: Named sensing profiles: ``"ideal"`` (the v0 plant) and ``"realistic"`` (the v1 default).
SENSING_PROFILES: dict[str, SensingParams] = {"ideal": SensingParams.ideal(), "realistic": SensingParams()}
