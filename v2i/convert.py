"""Conversions at the edges: text to a field's type, and values to JSON.

Every place that reads a value as text (``--param NAME=VALUE``, ``--grid``,
a TOML row, ``comm.range_m=110``) converts it here, to the type the field
declares (its annotation, else the type of its default), so ``"0.5"``,
``"true"``, ``"none"`` or ``"J0+J5"`` mean the same thing everywhere.
"""

from __future__ import annotations

import inspect
import math
import types
import typing
from typing import Any

import attrs

from .errors import ConfigError

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")
_NONE = ("none", "default", "")


def _union_args(kind: Any) -> tuple[Any, ...] | None:
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return typing.get_args(kind)
    return None


def _describe(kind: Any) -> str:
    args = _union_args(kind)
    if args is not None:
        return " or ".join(_describe(a) for a in args)
    if kind is type(None):
        return "none"
    if typing.get_origin(kind) is tuple:
        return "a list of names"
    return {bool: "a boolean (true/false)", int: "an integer", float: "a number", str: "a string"}.get(
        kind, getattr(kind, "__name__", str(kind))
    )


def parse(label: str, text: str, kind: Any, *, sep: str = ",") -> Any:
    """``text`` as a value of ``kind`` (a type or an annotation such as ``float | None``).

    Parameters
    ----------
    label : str
        What the value is, for the message (``"comm.range_m"``).
    text : str
        The text to convert (surrounding spaces are ignored).
    kind : type or annotation
        ``bool``, ``int``, ``float``, ``str``, ``tuple[str, ...]`` (items
        separated by ``sep``), ``None``, or a union of these, tried in order
        (``none``/``default``/empty text is None where None is allowed).
    sep : str
        Separator of the items of a tuple.

    Raises
    ------
    ConfigError
        The text is not a value of ``kind``; the message names ``label``.
    """
    s = text.strip()
    args = _union_args(kind)
    if args is not None:
        if type(None) in args and s.lower() in _NONE:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return parse(label, s, a, sep=sep)
            except ConfigError:
                continue
        raise ConfigError(f"{label} must be {_describe(kind)}, got {text!r}")
    try:
        if kind is bool:
            low = s.lower()
            if low in _TRUE:
                return True
            if low in _FALSE:
                return False
            raise ValueError(s)
        if kind is int:
            return int(s)
        if kind is float:
            x = float(s)
            if math.isnan(x):
                raise ValueError(s)
            return x
        if typing.get_origin(kind) is tuple:
            items = tuple(p.strip() for p in s.split(sep) if p.strip())
            if not items:
                raise ValueError(s)
            return items
    except ValueError:
        raise ConfigError(f"{label} must be {_describe(kind)}, got {text!r}") from None
    return s


def field_types(cls: type) -> dict[str, Any]:
    """Declared type of each constructor argument of ``cls`` (annotation, else its default's type)."""
    if attrs.has(cls):
        fields = {f.name: f for f in attrs.fields(cls) if f.init}
        out = {n: (f.type if not isinstance(f.type, str) else None) for n, f in fields.items()}
        defaults = {n: f.default for n, f in fields.items()}
        target: Any = cls
    else:
        sig = inspect.signature(cls)
        params = {k: p for k, p in sig.parameters.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
        out = {n: None for n in params}
        defaults = {n: p.default for n, p in params.items()}
        target = cls.__init__
    try:
        hints = typing.get_type_hints(target)
    except Exception:  # unresolvable annotations: fall back on the defaults' types
        hints = {}
    for n in out:
        if n in hints:
            out[n] = hints[n]
        if out[n] is None or out[n] is typing.Any:
            d = defaults[n]
            if isinstance(d, attrs.Factory):
                d = d.factory() if not d.takes_self else None
            empty = d is None or d is inspect.Parameter.empty or d is attrs.NOTHING
            out[n] = None if empty else type(d)
    return out


def from_text(cls: type, name: str, value: Any, *, label: str | None = None, sep: str = ",") -> Any:
    """``value`` converted to the declared type of argument ``name`` of ``cls`` when it is text.

    Values that are not strings, and arguments of unknown type, are returned
    as they are (their own validators judge them).
    """
    if not isinstance(value, str):
        return value
    kind = field_types(cls).get(name)
    if kind is None or kind is str:
        return value.strip()
    return parse(label or name, value, kind, sep=sep)


def json_default(o: Any) -> Any:
    """``default=`` of :func:`json.dumps` for v2i's values.

    numpy scalars become Python numbers, arrays and tuples lists, sets sorted
    lists (so equal values give identical JSON); anything else its ``str``.
    """
    if hasattr(o, "dtype") and hasattr(o, "tolist"):  # numpy scalar or array
        return o.tolist()
    if isinstance(o, (set, frozenset)):
        return sorted(o, key=str)
    if isinstance(o, tuple):
        return list(o)
    return str(o)


def number_or_none(x: Any, *, bools: bool = True) -> float | None:
    """``x`` as a float for a numeric column (the store's indicator columns, the tables), or None.

    Numbers (numpy's included), numeric text and, with ``bools``, booleans
    become floats; None, NaN and anything that is no number (a list, a word)
    become None.
    """
    if x is None or (not bools and isinstance(x, bool)):
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(f) else f


def finite_or_none(d: Any) -> Any:
    """``d`` with non-finite floats replaced by None, recursively (JSON has no inf/nan)."""
    if isinstance(d, float) and not math.isfinite(d):
        return None
    if isinstance(d, dict):
        return {k: finite_or_none(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [finite_or_none(v) for v in d]
    return d


__all__ = ["field_types", "finite_or_none", "from_text", "json_default", "number_or_none", "parse"]
