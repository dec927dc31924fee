"""The layout of the kernel's arrays, generated at import from the tuples that name the fields.

The compiled step reads a cylinder's parameters from one float64 row (:func:`dhc_env.plant.pack_params`)
and writes the values of a step into the rows of an info buffer (:class:`dhc_env.core.Batch`). Both
layouts are numbered here, from :data:`~dhc_env.params.FRICTION_FIELDS`,
:data:`~dhc_env.drift.HYDRAULIC_FIELDS` and :data:`~dhc_env.drift.SENSING_DRIFT_FIELDS`, instead of by
hand: every field gets exactly one column, the sizes follow, and a name that is not in a layout is
a ``KeyError`` at import rather than a wrong column read in silence.

The kernels read module-level integers (``dhc_env.plant.I_FC``, ``dhc_env.core.B_FRIC``, ...) that
:mod:`dhc_env.plant` and :mod:`dhc_env.core` take from :data:`KERNEL` at import. Numba freezes a
module's global integers when it compiles a function, so to the compiled code these are literals,
exactly as the hand-typed numbers were; the generated code is the same.

Parameter row (:attr:`KernelLayout.param`), in this order:

1. the drifting parameters, :data:`~dhc_env.drift.DRIFT_FIELDS` order: friction, hydraulics, sensing
   (so that friction and hydraulics are one contiguous block, copied into the info buffer in one loop);
2. the cylinder's constants the kernel reads, :data:`PLANT_CONSTANTS`, less those that drift;
3. the sensors' constants, :data:`SENSING_CONSTANTS`, less those that drift.

Info buffer (:attr:`KernelLayout.info`), one row per value, one column per cylinder:
:data:`INFO_SCALARS`, the friction fields, the hydraulic fields (together ``info_columns``, the
values the info dict reports), then :data:`INFO_EXTRAS` (reward, termination code, clipped action,
applied load and three noise draws).

This module has no Gymnasium and no numba import.

Adding a drifting parameter
---------------------------
A friction parameter, in this order (the layout, the info dict and the drift follow by themselves):

1. ``dhc_env/params.py``: the field of :class:`~dhc_env.params.LuGreParams` (documented with unit,
   default and source), its range in :data:`~dhc_env.params.FRICTION_RANGES`, its name appended to
   :data:`~dhc_env.params.FRICTION_FIELDS`; if it shapes the Stribeck curve, also
   :func:`~dhc_env.params.stribeck` (and its callers).
2. ``dhc_env/plant.py``: the physics that reads it, ``prm[PARAM["name"]]`` (a module constant
   ``I_NAME = PARAM["name"]``; a row of the lane scratch ``_LANE`` if the 8-lane RK4 needs it).
3. ``dhc_env/validation.py``: the same physics in the independent check simulator (a copy on
   purpose: a check that shared the code it checks would check nothing).
4. ``docs/parameters.md``: the parameter's row.

A hydraulic or sensing parameter is the same with :data:`~dhc_env.drift.HYDRAULIC_FIELDS` or
:data:`~dhc_env.drift.SENSING_DRIFT_FIELDS` in ``dhc_env/drift.py`` (and its value packed in
:func:`dhc_env.plant.pack_params`). The numba caches of the kernels are dropped when this module,
``params.py`` or ``drift.py`` changes (:func:`dhc_env.jit.refresh_cache`), so that no compiled
kernel keeps the old numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .drift import HYDRAULIC_FIELDS, SENSING_DRIFT_FIELDS
from .params import FRICTION_FIELDS

__all__ = [
    "INFO_EXTRAS",
    "INFO_GROUPS",
    "INFO_SCALARS",
    "KERNEL",
    "PLANT_CONSTANTS",
    "SENSING_CONSTANTS",
    "KernelLayout",
    "Layout",
    "kernel_layout",
]

#: Cylinder constants of a parameter row [SI]: :class:`~dhc_env.params.CylinderParams` fields and
#: derived gains (``kq``, ``Kce``, ``k1``, ``k2``), the stepper's angle quantum ``q_theta =
#: 2 pi / steps_per_rev`` [rad] (0: continuous) and ``Cd_w = Cd w`` [m]. ``kc``, ``ctp``, ``ps``,
#: ``Cd_w`` and ``rho`` are read only when hydraulics drift (``kq`` and ``Kce`` are then recomputed).
PLANT_CONSTANTS: tuple[str, ...] = (
    "A",
    "V0",
    "beta",
    "m",
    "kq",
    "Kce",
    "k1",
    "k2",
    "k4",
    "x_v_max",
    "q_theta",
    "kc",
    "ctp",
    "ps",
    "Cd_w",
    "rho",
)
#: Sensor constants of a parameter row (:class:`~dhc_env.params.SensingParams`) and the velocity
#: observer's gains ``obs_alpha = 2 w_o dt`` [-] and ``obs_beta = w_o^2 dt`` [1/s].
SENSING_CONSTANTS: tuple[str, ...] = (
    "x_resolution",
    "x_noise",
    "p_resolution",
    "p_noise",
    "load_noise",
    "load_offset",
    "obs_alpha",
    "obs_beta",
)
#: Scalar info keys, in the order of the info dict and of the rows of the info buffer.
INFO_SCALARS: tuple[str, ...] = ("t", "x", "v", "p", "z", "F_f", "u", "x_ref", "v_ref", "F_L")
#: Sub-dicts of the info dict: ``(key, group)``, the group one of ``"friction"`` or ``"hydraulic"``.
INFO_GROUPS: tuple[tuple[str, str], ...] = (("friction", "friction"), ("hydraulics", "hydraulic"))
#: Rows of the info buffer after the reported ones, with their widths (not in the info dict).
INFO_EXTRAS: tuple[tuple[str, int], ...] = (("reward", 1), ("reason", 1), ("action", 1), ("load", 1), ("noise", 3))


@dataclass(frozen=True)
class Layout:
    """Named blocks of consecutive rows (or columns) of an array, numbered in the order given.

    Parameters
    ----------
    names : tuple of str
        The block names, each once.
    widths : tuple of int
        The rows of each block (1 for a single value), same length as ``names``.

    Raises
    ------
    ValueError
        For a repeated or empty name, a width below 1, or lengths that differ.

    Examples
    --------
    >>> rows = Layout.of("x", "v", ("d", 3), "z")
    >>> rows["z"], rows.size, rows.rows("x", "v"), rows.block("d")
    (5, 6, (0, 1), slice(2, 5, None))
    """

    names: tuple[str, ...]
    widths: tuple[int, ...]
    index: Mapping[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.names) != len(self.widths):
            raise ValueError(f"a layout needs one width per name, got {len(self.names)} names and {len(self.widths)}")
        index: dict[str, int] = {}
        start = 0
        for name, width in zip(self.names, self.widths, strict=True):
            if not isinstance(name, str) or not name:
                raise ValueError(f"layout names must be non-empty strings, got {name!r}")
            if name in index:
                raise ValueError(f"layout name {name!r} is given twice; every field has exactly one column")
            if not isinstance(width, int) or isinstance(width, bool) or width < 1:
                raise ValueError(f"layout width of {name!r} must be an integer >= 1, got {width!r}")
            index[name] = start
            start += width
        object.__setattr__(self, "index", index)

    @classmethod
    def of(cls, *entries: str | tuple[str, int]) -> Layout:
        """A layout from names (one row each) and ``(name, width)`` pairs, in order.

        Parameters
        ----------
        *entries : str or (str, int)
            A name, or a name and its number of rows.

        Returns
        -------
        Layout
            The numbered layout.
        """
        names = tuple(e if isinstance(e, str) else e[0] for e in entries)
        widths = tuple(1 if isinstance(e, str) else e[1] for e in entries)
        return cls(names, widths)

    @property
    def size(self) -> int:
        """Total number of rows [-]."""
        return sum(self.widths)

    def __getitem__(self, name: str) -> int:
        """The first row of block ``name`` (a plain ``int``)."""
        try:
            return self.index[name]
        except KeyError:
            raise KeyError(f"{name!r} is not in the layout; known: {list(self.names)}") from None

    def __contains__(self, name: object) -> bool:
        """Whether ``name`` is a block of the layout."""
        return name in self.index

    def rows(self, *names: str) -> tuple[int, ...]:
        """The first rows of the blocks ``names``, in the order given.

        Parameters
        ----------
        *names : str
            Block names.

        Returns
        -------
        tuple of int
            One row index per name.
        """
        return tuple(self[n] for n in names)

    def block(self, name: str) -> slice:
        """The rows of block ``name`` as a slice.

        Parameters
        ----------
        name : str
            Block name.

        Returns
        -------
        slice
            ``slice(first, first + width)``.
        """
        first = self[name]
        return slice(first, first + self.widths[self.names.index(name)])

    def span(self, names: Sequence[str]) -> slice:
        """The rows of consecutive blocks ``names`` as one slice (empty for no names).

        Parameters
        ----------
        names : sequence of str
            Block names that follow each other in the layout.

        Returns
        -------
        slice
            From the first block's first row to the last block's last row.

        Raises
        ------
        ValueError
            When the blocks are not consecutive, in the order given.
        """
        if not names:
            return slice(0, 0)
        first = self[names[0]]
        end = first
        for n in names:
            if self[n] != end:
                raise ValueError(f"layout blocks {list(names)} are not consecutive (at {n!r})")
            end = self.block(n).stop
        return slice(first, end)


@dataclass(frozen=True)
class KernelLayout:
    """The parameter row and the info buffer of the compiled step, numbered from the field tuples.

    Build it with :func:`kernel_layout`; the package's own is :data:`KERNEL`.

    Parameters
    ----------
    friction : tuple of str
        Friction fields, :data:`~dhc_env.params.FRICTION_FIELDS` order.
    hydraulic : tuple of str
        Drifting cylinder fields, :data:`~dhc_env.drift.HYDRAULIC_FIELDS` order.
    sensing : tuple of str
        Drifting sensor fields, :data:`~dhc_env.drift.SENSING_DRIFT_FIELDS` order.
    param : Layout
        Columns of a packed parameter row (module docstring).
    info : Layout
        Rows of the info buffer (module docstring).

    Attributes
    ----------
    info_dict : callable
        ``info_dict(v)``: the info dict (scalars, ``friction``, ``hydraulics``) of one column ``v``
        of the info buffer, a list of floats.
    """

    friction: tuple[str, ...]
    hydraulic: tuple[str, ...]
    sensing: tuple[str, ...]
    param: Layout
    info: Layout
    info_dict: Callable[[Sequence[float]], dict[str, Any]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "info_dict", _compile_info_dict(self, ()))

    def info_function(self, reasons: Sequence[str]) -> Callable[[Sequence[float]], dict[str, Any]]:
        """:attr:`info_dict` that also names a termination: ``info["termination_reason"]``.

        Parameters
        ----------
        reasons : sequence of str
            The name of each termination code (code 0, the episode goes on, adds nothing).

        Returns
        -------
        callable
            ``f(v)``: the info dict of one column ``v`` of the info buffer (a list of floats).
        """
        return _compile_info_dict(self, tuple(reasons))

    @property
    def drift_fields(self) -> tuple[str, ...]:
        """Every field that can drift, in the order of the drift draws (friction, hydraulics, sensing)."""
        return self.friction + self.hydraulic + self.sensing

    @property
    def param_columns(self) -> dict[str, int]:
        """Packed column of every drifting field (what a drift table's columns are written to)."""
        return {name: self.param[name] for name in self.drift_fields}

    @property
    def info_columns(self) -> tuple[str, ...]:
        """Names of the reported rows of the info buffer: scalars, friction, hydraulics."""
        return INFO_SCALARS + self.friction + self.hydraulic

    @property
    def reported(self) -> slice:
        """Columns of the parameter row copied into the info buffer at every step (friction, hydraulics)."""
        return self.param.span(self.friction + self.hydraulic)

    def group(self, name: str) -> tuple[str, ...]:
        """The fields of group ``"friction"``, ``"hydraulic"`` or ``"sensing"``.

        Parameters
        ----------
        name : str
            Group name.

        Returns
        -------
        tuple of str
            Its fields, in order.
        """
        groups = {"friction": self.friction, "hydraulic": self.hydraulic, "sensing": self.sensing}
        if name not in groups:
            raise ValueError(f"unknown field group {name!r}; allowed: {sorted(groups)}")
        return groups[name]


def kernel_layout(
    friction: Sequence[str] = FRICTION_FIELDS,
    hydraulic: Sequence[str] = HYDRAULIC_FIELDS,
    sensing: Sequence[str] = SENSING_DRIFT_FIELDS,
) -> KernelLayout:
    """Number the parameter row and the info buffer of the compiled step from the field tuples.

    Parameters
    ----------
    friction : sequence of str
        Friction fields. Default :data:`~dhc_env.params.FRICTION_FIELDS`.
    hydraulic : sequence of str
        Drifting cylinder fields. Default :data:`~dhc_env.drift.HYDRAULIC_FIELDS`.
    sensing : sequence of str
        Drifting sensor fields. Default :data:`~dhc_env.drift.SENSING_DRIFT_FIELDS`.

    Returns
    -------
    KernelLayout
        The layout.

    Raises
    ------
    ValueError
        When a name is given twice (within or across the tuples), or collides with an info key.

    Examples
    --------
    >>> lay = kernel_layout(friction=("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2", "Fv"))
    >>> lay.param["Fv"], lay.param.size, lay.info["beta"]
    (6, 31, 17)
    """
    friction, hydraulic, sensing = tuple(friction), tuple(hydraulic), tuple(sensing)
    drifting = friction + hydraulic + sensing
    constants = tuple(n for n in PLANT_CONSTANTS + SENSING_CONSTANTS if n not in drifting)
    param = Layout.of(*drifting, *constants)
    info = Layout.of(*INFO_SCALARS, *friction, *hydraulic, *INFO_EXTRAS)
    return KernelLayout(friction, hydraulic, sensing, param, info)


def _compile_info_dict(layout: KernelLayout, reasons: tuple[str, ...]) -> Callable[[Sequence[float]], dict[str, Any]]:
    """The info dict of one column of the info buffer, as a function compiled from the layout.

    The function is generated as source (as :mod:`dataclasses` does for ``__init__``) so that it is
    one dict display with constant indices: as fast as the hand-written dict it replaces, on the
    path of every step of a single env. Keys are written with ``repr``, indices are integers.
    With ``reasons``, a non-zero termination code adds ``termination_reason = reasons[code]``.
    """
    items = [f"{name!r}: v[{layout.info[name]}]" for name in INFO_SCALARS]
    for key, group in INFO_GROUPS:
        inner = ", ".join(f"{name!r}: v[{layout.info[name]}]" for name in layout.group(group))
        items.append(f"{key!r}: {{{inner}}}")
    lines = ["def info_dict(v):", "    info = {" + ", ".join(items) + "}"]
    if reasons:
        r = layout.info["reason"]
        lines += [f"    if v[{r}]:", f"        info['termination_reason'] = reasons[int(v[{r}])]"]
    lines.append("    return info")
    namespace: dict[str, Any] = {"reasons": reasons}
    exec(compile("\n".join(lines) + "\n", "<dhc_env.layout info_dict>", "exec"), namespace)
    fn = namespace["info_dict"]
    fn.__doc__ = "The info dict of one column ``v`` of the info buffer (a list of floats)."
    return fn


#: The layout of the package's kernels (the field tuples as they are).
KERNEL: KernelLayout = kernel_layout()
