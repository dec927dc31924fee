"""Declarative validation of JSON-like data (``agent.json``, training configurations, ...).

A schema is a tree of :class:`Field` objects built with the helpers :func:`integer`,
:func:`number`, :func:`string`, :func:`boolean`, :func:`array`, :func:`mapping`, :func:`anything`
and :func:`forbidden`. :func:`validate` walks the data against it and raises :class:`SchemaError`
at the first problem, naming the dotted field and what is allowed::

    >>> schema = mapping({"seed": integer(minimum=0), "eval": mapping({"freq": integer(minimum=0)})})
    >>> validate({"seed": 1, "eval": {"freq": -1}}, schema, "config")
    Traceback (most recent call last):
    ...
    dhc_bench.agents.schema.SchemaError: config: field 'eval.freq' must be an integer >= 0, got -1

Cross-field rules (e.g. "the first layer size equals ``obs_dim``") stay in the caller's code, after
:func:`validate`; they raise :class:`SchemaError` too (or :func:`fail`), so that every message has the
same form ``WHERE: field 'DOTTED.NAME' REASON``.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Field",
    "SchemaError",
    "anything",
    "array",
    "boolean",
    "fail",
    "forbidden",
    "integer",
    "json_depth",
    "loads_capped",
    "mapping",
    "number",
    "one_line",
    "string",
    "validate",
]


class SchemaError(ValueError):
    """A value does not fit its schema.

    Parameters
    ----------
    where : str
        What is validated (``"agent.json"``, ``"config"``, a file name); the message's prefix.
    field : str
        The dotted field name, e.g. ``"architecture.layer_sizes[2]"`` (``""``: the whole document).
    reason : str
        What is wrong, e.g. ``"must be an integer in [1, 1024], got 60000"``.
    """

    def __init__(self, where: str, field: str, reason: str) -> None:
        self.where = where
        self.field = field
        self.reason = reason
        name = f"field '{_printable(field)}'" if field else "the document"
        super().__init__(f"{_printable(where)}: {name} {_printable(reason, 400)}")


def _printable(text: str, limit: int = 200) -> str:
    """``text`` on one line: control characters escaped, cut to ``limit`` characters."""
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fail(where: str, field: str, reason: str) -> SchemaError:
    """A :class:`SchemaError` to raise (for cross-field rules in the caller's code).

    Parameters
    ----------
    where : str
        What is validated (``"agent.json"``, ``"config"``, a file name); the message's prefix.
    field : str
        The dotted field name, e.g. ``"architecture.layer_sizes[0]"`` (``""``: the whole document).
    reason : str
        What is wrong, e.g. ``"must equal obs_dim (9), got 8"``.

    Returns
    -------
    SchemaError
        The error, not raised: ``raise fail(...)``; its message is ``WHERE: field 'FIELD' REASON``.
    """
    return SchemaError(where, field, reason)


@dataclass(frozen=True)
class Field:
    """One node of a schema (build it with the helper functions of this module).

    Parameters
    ----------
    kind : str
        ``"int"``, ``"number"``, ``"str"``, ``"bool"``, ``"list"``, ``"mapping"``, ``"any"`` or
        ``"forbidden"``.
    required : bool
        Whether the key must be present in its mapping.
    nullable : bool
        Whether ``null`` (None) is allowed.
    minimum, maximum : float or None
        Inclusive bounds of a number or integer (``minimum`` exclusive if ``exclusive_minimum``).
    exclusive_minimum : bool
        ``minimum`` itself is not allowed.
    choices : sequence or None
        The allowed values.
    pattern : str or None
        A regular expression a string must match entirely.
    items : Field or None
        The schema of every element of a list.
    min_items, max_items : int or None
        Bounds of a list's length.
    fields : mapping of str to Field or None
        The keys of a mapping.
    extra : bool
        Whether a mapping may hold keys not in ``fields`` (their values are checked by ``values``).
    values : Field or None
        The schema of the values of a mapping's keys that are not in ``fields`` (e.g. metrics by name).
    check : callable or None
        ``check(value) -> reason or None``, an extra rule run after the others.
    reason : str
        For ``"forbidden"``: why the key may not be given.
    """

    kind: str
    required: bool = True
    nullable: bool = False
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: Sequence[Any] | None = None
    pattern: str | None = None
    items: Field | None = None
    min_items: int | None = None
    max_items: int | None = None
    fields: Mapping[str, Field] | None = None
    extra: bool = False
    values: Field | None = None
    check: Callable[[Any], str | None] | None = None
    reason: str = ""
    _compiled: Any = field(default=None, compare=False, repr=False)

    def describe(self) -> str:
        """What the field allows, in words (the middle of an error message)."""
        if self.choices is not None:
            return f"one of {list(self.choices)}"
        base = {
            "int": "an integer",
            "number": "a finite number",
            "str": "a string",
            "bool": "true or false",
            "list": "a list",
            "mapping": "an object",
            "any": "any value",
        }.get(self.kind, self.kind)
        if self.kind in ("int", "number"):
            lo, hi = self.minimum, self.maximum
            if lo is not None and hi is not None:
                return f"{base} in {'(' if self.exclusive_minimum else '['}{lo}, {hi}]"
            if lo is not None:
                return f"{base} {'>' if self.exclusive_minimum else '>='} {lo}"
            if hi is not None:
                return f"{base} <= {hi}"
        if self.kind == "list" and self.items is not None:
            n = ""
            if self.min_items is not None and self.max_items is not None:
                n = f" of {self.min_items} to {self.max_items}"
            elif self.min_items is not None:
                n = f" of >= {self.min_items}"
            elif self.max_items is not None:
                n = f" of <= {self.max_items}"
            return f"a list{n} entries, each {self.items.describe()}"
        if self.kind == "str" and self.pattern is not None:
            return f"a string matching {self.pattern!r}"
        return base


def integer(
    minimum: int | None = None,
    maximum: int | None = None,
    *,
    choices: Sequence[int] | None = None,
    required: bool = True,
    nullable: bool = False,
) -> Field:
    """An integer (not a bool) in ``[minimum, maximum]``, or one of ``choices``.

    Parameters
    ----------
    minimum, maximum : int or None
        Inclusive bounds; None (default): unbounded on that side.
    choices : sequence of int or None
        The allowed values; None (default): any integer within the bounds.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.

    Returns
    -------
    Field
        The schema node (kind ``"int"``).
    """
    return Field("int", required, nullable, minimum, maximum, choices=choices)


def number(
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    exclusive_minimum: bool = False,
    required: bool = True,
    nullable: bool = False,
) -> Field:
    """A finite int or float (not a bool) within the bounds.

    Parameters
    ----------
    minimum, maximum : float or None
        Inclusive bounds; None (default): unbounded on that side. NaN and infinities are always refused.
    exclusive_minimum : bool
        ``minimum`` itself is not allowed (e.g. a positive step size); default False.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.

    Returns
    -------
    Field
        The schema node (kind ``"number"``).
    """
    return Field("number", required, nullable, minimum, maximum, exclusive_minimum)


def string(
    *,
    choices: Sequence[str] | None = None,
    pattern: str | None = None,
    check: Callable[[Any], str | None] | None = None,
    required: bool = True,
    nullable: bool = False,
) -> Field:
    """A string, optionally one of ``choices`` or matching ``pattern`` entirely.

    Parameters
    ----------
    choices : sequence of str or None
        The allowed values; None (default): any string.
    pattern : str or None
        A regular expression the whole string must match (``re.fullmatch``), compiled once here;
        None (default): no pattern.
    check : callable or None
        ``check(value) -> reason or None``, an extra rule run after the others; a returned reason
        becomes the error's reason. None (default): none.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.

    Returns
    -------
    Field
        The schema node (kind ``"str"``).
    """
    return Field(
        "str",
        required,
        nullable,
        choices=choices,
        pattern=pattern,
        check=check,
        _compiled=re.compile(pattern) if pattern else None,
    )


def boolean(*, required: bool = True, nullable: bool = False) -> Field:
    """``true`` or ``false``.

    Parameters
    ----------
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.

    Returns
    -------
    Field
        The schema node (kind ``"bool"``; integers 0 and 1 are refused).
    """
    return Field("bool", required, nullable)


def array(
    items: Field | None = None,
    *,
    min_items: int | None = None,
    max_items: int | None = None,
    required: bool = True,
    nullable: bool = False,
) -> Field:
    """A list whose elements fit ``items``, with ``min_items`` to ``max_items`` elements.

    Parameters
    ----------
    items : Field or None
        The schema of every element (errors name the element as ``field[i]``); None (default): any
        elements.
    min_items, max_items : int or None
        Inclusive bounds of the length, >= 0; None (default): unbounded on that side.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.

    Returns
    -------
    Field
        The schema node (kind ``"list"``; a tuple is refused, as JSON has none).
    """
    return Field("list", required, nullable, items=items, min_items=min_items, max_items=max_items)


def mapping(
    fields: Mapping[str, Field] | None = None,
    *,
    extra: bool = False,
    values: Field | None = None,
    required: bool = True,
    nullable: bool = False,
    check: Callable[[Any], str | None] | None = None,
) -> Field:
    """An object with the keys ``fields``; others are refused unless ``extra`` or ``values`` (their schema).

    Parameters
    ----------
    fields : mapping of str to Field or None
        The known keys and their schemas (a key whose field is ``required`` must be present);
        None (default): no known keys.
    extra : bool
        Allow keys not in ``fields``, unchecked; default False (an unknown key is refused, naming
        the allowed ones).
    values : Field or None
        The schema of the values of keys not in ``fields`` (e.g. metrics by name); giving it
        implies ``extra``. None (default): none.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default False.
    check : callable or None
        ``check(value) -> reason or None``, a cross-key rule run after the keys are checked; None
        (default): none.

    Returns
    -------
    Field
        The schema node (kind ``"mapping"``).
    """
    return Field(
        "mapping",
        required,
        nullable,
        fields=dict(fields or {}),
        extra=extra or values is not None,
        values=values,
        check=check,
    )


def anything(
    *, check: Callable[[Any], str | None] | None = None, required: bool = True, nullable: bool = True
) -> Field:
    """Any value, optionally checked by ``check(value) -> reason or None``.

    Parameters
    ----------
    check : callable or None
        ``check(value) -> reason or None``; a returned reason becomes the error's reason. It is not
        called for None when ``nullable``. None (default): every value passes.
    required : bool
        Whether the key must be present in its mapping; default True.
    nullable : bool
        Whether ``null`` (None) is allowed; default True.

    Returns
    -------
    Field
        The schema node (kind ``"any"``).
    """
    return Field("any", required, nullable, check=check)


def forbidden(reason: str) -> Field:
    """A key that may not be given, with the reason (e.g. ``"is set by the run"``).

    Parameters
    ----------
    reason : str
        The error's reason when the key is present, phrased to follow ``field 'NAME'``.

    Returns
    -------
    Field
        The schema node (kind ``"forbidden"``, not required; left out of the allowed keys that an
        unknown-key error lists).
    """
    return Field("forbidden", required=False, reason=reason)


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _check(value: Any, spec: Field, where: str, name: str) -> None:
    def bad(reason: str | None = None) -> SchemaError:
        return SchemaError(where, name, reason or f"must be {spec.describe()}, got {_printable(repr(value), 80)}")

    if value is None:
        if spec.nullable:
            return
        raise bad()
    if spec.kind == "forbidden":
        raise bad(spec.reason)
    _check_kind(value, spec, where, name, bad)
    if spec.choices is not None and value not in spec.choices:
        raise bad()
    if spec.check is not None:
        reason = spec.check(value)
        if reason:
            raise bad(reason)


def _check_kind(value: Any, spec: Field, where: str, name: str, bad: Callable[..., SchemaError]) -> None:
    """The check of ``spec.kind`` on a value that is not None (``bad()`` makes the error)."""
    kind = spec.kind
    if kind == "any":
        pass
    elif kind == "bool":
        if not isinstance(value, bool):
            raise bad()
    elif kind in ("int", "number"):
        if not _number_ok(value, spec):
            raise bad()
    elif kind == "str":
        if not isinstance(value, str):
            raise bad()
        if spec._compiled is not None and not spec._compiled.fullmatch(value):
            raise bad()
    elif kind == "list":
        _check_list(value, spec, where, name, bad)
    elif kind == "mapping":
        if not isinstance(value, Mapping):
            raise bad()
        _check_mapping(value, spec, where, name)
    else:  # pragma: no cover - a schema bug, not a data error
        raise TypeError(f"unknown schema kind {kind!r}")


def _check_list(value: Any, spec: Field, where: str, name: str, bad: Callable[..., SchemaError]) -> None:
    """A list: its type, its length within the bounds, and each item against ``spec.items``."""
    if not isinstance(value, list):
        raise bad()
    if (spec.min_items is not None and len(value) < spec.min_items) or (
        spec.max_items is not None and len(value) > spec.max_items
    ):
        raise bad(f"must be {spec.describe()}, got {len(value)} entries")
    if spec.items is not None:
        for i, item in enumerate(value):
            _check(item, spec.items, where, f"{name}[{i}]")


def _number_ok(value: Any, spec: Field) -> bool:
    """Whether ``value`` is a finite number of ``spec``'s kind (``int`` or ``number``) within its bounds."""
    ok_type = isinstance(value, int) if spec.kind == "int" else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        return False
    lo, hi = spec.minimum, spec.maximum
    if lo is not None and (value < lo or (spec.exclusive_minimum and value == lo)):
        return False
    return not (hi is not None and value > hi)


def _check_mapping(value: Mapping[str, Any], spec: Field, where: str, prefix: str) -> None:
    fields = spec.fields or {}
    if not spec.extra:
        unknown = sorted(str(k) for k in value if k not in fields)
        if unknown:
            allowed = sorted(k for k, f in fields.items() if f.kind != "forbidden")
            raise SchemaError(where, _join(prefix, unknown[0]), f"is not allowed here; allowed: {allowed}")
    for key, sub in fields.items():
        if key not in value:
            if sub.required:
                raise SchemaError(where, _join(prefix, key), "is missing")
            continue
        _check(value[key], sub, where, _join(prefix, key))
    if spec.values is not None:
        for key in value:
            if key not in fields:
                _check(value[key], spec.values, where, _join(prefix, str(key)))


def validate(data: Any, schema: Field, where: str) -> None:
    """Check ``data`` against ``schema``; raise :class:`SchemaError` at the first problem.

    Parameters
    ----------
    data : Any
        The parsed document (e.g. from ``json.loads`` or ``yaml.safe_load``).
    schema : Field
        Its schema, usually a :func:`mapping`.
    where : str
        The prefix of error messages (``"agent.json"``, ``"config"``, a file name).

    Raises
    ------
    SchemaError
        A ``ValueError`` with ``.field`` (dotted name, ``""`` for the whole document) and ``.reason``.
    """
    _check(data, schema, where, "")


_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def json_depth(text: str, stop: int) -> int:
    """Deepest nesting of ``[`` and ``{`` in JSON text (strings skipped), scanned once, up to ``stop + 1``.

    Parameters
    ----------
    text : str
        The JSON text (not parsed: the scan runs before the parser, and never recurses).
    stop : int
        Stop scanning once the nesting exceeds this depth.

    Returns
    -------
    int
        The deepest nesting found (``stop + 1`` at most).
    """
    depth = deepest = 0
    for m in _JSON_TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > stop:
                    return deepest
        elif c in "]}":
            depth -= 1
    return deepest


def loads_capped(raw: bytes, where: str, *, max_bytes: int, max_depth: int) -> Any:
    """Parse JSON bytes after checking their size and nesting, refusing NaN and infinities.

    The size and the nesting are checked on the raw text before ``json.loads`` runs, so a huge or
    deeply nested document is one :class:`SchemaError` and never a ``MemoryError`` or a
    ``RecursionError``; a NaN or infinite number anywhere is refused naming its field.

    Parameters
    ----------
    raw : bytes
        The file's content.
    where : str
        The prefix of error messages (a file name).
    max_bytes : int
        Largest document [bytes].
    max_depth : int
        Deepest nesting of arrays and objects.

    Returns
    -------
    Any
        The parsed document.

    Raises
    ------
    SchemaError
        ``WHERE: the document ...`` for a document over the caps, ``WHERE: field ...``
        for a NaN or infinite number.
    ValueError
        ``WHERE: not valid JSON (...)``, also for text that is not UTF-8.
    """
    if len(raw) > max_bytes:
        raise SchemaError(where, "", f"has {len(raw)} bytes, more than the limit of {max_bytes}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 text: {exc.reason} at byte {exc.start}"
        raise ValueError(f"{_printable(where)}: not valid JSON ({reason})") from None
    if json_depth(text, max_depth) > max_depth:
        raise SchemaError(where, "", f"is nested more than the limit of {max_depth} levels")
    try:
        data = json.loads(text)
    except RecursionError:  # pragma: no cover - the scan above bounds the nesting
        raise SchemaError(where, "", f"is nested more than the limit of {max_depth} levels") from None
    except ValueError as exc:  # JSONDecodeError, integers too long to convert
        raise ValueError(f"{_printable(where)}: not valid JSON ({one_line(exc)})") from None
    stack: list[tuple[Any, str]] = [(data, "")]
    while stack:  # NaN and infinities anywhere, named by their field (no recursion)
        value, name = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            raise SchemaError(where, name, f"must be a finite number, got {value!r}")
        if isinstance(value, dict):
            stack += [(v, _join(name, str(k))) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(v, f"{name}[{i}]") for i, v in enumerate(value)]
    return data


def one_line(text: object, limit: int | None = None) -> str:
    """``text`` (an exception, a message) on one line: every run of whitespace made one space.

    The one owner of the project's one-line messages (errors and logs name one line each).

    Parameters
    ----------
    text : object
        The text, converted with ``str`` (an exception gives its message, without its type).
    limit : int, optional
        Longest result [characters]; ``None`` (default) for no cut.

    Returns
    -------
    str
        The collapsed, stripped text, cut to ``limit`` characters if given.

    Examples
    --------
    >>> one_line("  cannot read   the file ")
    'cannot read the file'
    """
    s = " ".join(str(text).split())
    return s if limit is None else s[:limit]
