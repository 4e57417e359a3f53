"""Routing of ``--param NAME=VALUE`` overrides to the part they configure.

* ``NAME`` alone: a :class:`~v2i.params.V2IParams` field, else a parameter of
  the controller (its ``Params`` attrs class);
* ``traffic.NAME`` / ``comm.NAME``: a keyword argument of the traffic / comm
  backend's constructor (``comm.range_m=110`` for the ideal channel);
* ``comm.GROUP.NAME``: a field of a parameter object the constructor takes
  (``comm.propagation.nakagami_m=1.5`` builds the default ``propagation``
  object with that field changed).

Strings are converted to the type of the field's default; every name is
checked, and an unknown one fails with the valid names and the closest match.
"""

from __future__ import annotations

import difflib
import inspect
import typing
from collections.abc import Mapping
from typing import Any

import attrs

from .errors import ConfigError
from .params import V2IParams, coerce

PREFIXES = ("traffic", "comm")


def split(params: Mapping[str, Any] | tuple) -> tuple[dict, dict, dict[str, dict]]:
    """(V2IParams overrides, controller options, {"traffic": {...}, "comm": {...}})."""
    items = params.items() if isinstance(params, Mapping) else params
    fields = attrs.fields_dict(V2IParams)
    v2i, ctl, backends = {}, {}, {p: {} for p in PREFIXES}
    for name, value in items:
        head, dot, rest = name.partition(".")
        if dot and head in PREFIXES:
            backends[head][rest] = value
        elif name in fields:
            v2i[name] = value
        else:
            ctl[name] = value
    return v2i, ctl, backends


def _unwrap_optional(tp: Any) -> Any:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if typing.get_origin(tp) in (typing.Union, getattr(__import__("types"), "UnionType", None)) and len(args) == 1 else tp


def backend_kwargs(kind: str, name: str, cls: type, options: Mapping[str, Any]) -> dict[str, Any]:
    """Constructor keyword arguments of backend ``cls`` from ``kind.NAME[.FIELD]`` overrides."""
    if not options:
        return {}
    if attrs.has(cls):
        params = {f.name: f for f in attrs.fields(cls) if f.init}
        defaults = {k: f.default for k, f in params.items()}
        hints = {k: f.type for k, f in params.items()}
        try:
            hints.update(typing.get_type_hints(cls))
        except Exception:  # unresolvable annotations: fall back to the defaults' types
            pass
    else:
        sig = inspect.signature(cls)
        params = {k: p for k, p in sig.parameters.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
        defaults = {k: p.default for k, p in params.items()}
        try:
            hints = typing.get_type_hints(cls.__init__)
        except Exception:
            hints = {}
    out: dict[str, Any] = {}
    groups: dict[str, dict[str, Any]] = {}
    for key, value in options.items():
        head, dot, rest = key.partition(".")
        if head not in params:
            close = difflib.get_close_matches(head, list(params), n=1)
            hint = f"; did you mean {kind}.{close[0]}?" if close else ""
            valid = ", ".join(f"{kind}.{p}" for p in params) or "none"
            raise ConfigError(f"unknown option {kind}.{head} of {kind} backend {name!r} (valid: {valid}){hint}")
        if dot:
            groups.setdefault(head, {})[rest] = value
        else:
            out[head] = _convert(f"{kind}.{head}", defaults.get(head), value)
    for head, fields in groups.items():
        tp = _unwrap_optional(hints.get(head))
        if not (isinstance(tp, type) and attrs.has(tp)):
            raise ConfigError(f"{kind}.{head} of {kind} backend {name!r} has no fields to set ({kind}.{head}.FIELD)")
        out[head] = tp(**{k: coerce(tp, k, val) for k, val in fields.items()})
    return out


def _convert(label: str, default: Any, value: Any) -> Any:
    if not isinstance(value, str) or default is None or default is inspect.Parameter.empty or default is attrs.NOTHING:
        return value
    try:
        if isinstance(default, bool):
            low = value.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(value)
        if isinstance(default, int):
            return int(value)
        if isinstance(default, float):
            return float(value)
    except ValueError:
        raise ConfigError(f"{label} must be a {type(default).__name__}, got {value!r}") from None
    return value
