"""Routing of ``--param NAME=VALUE`` overrides to the part they configure.

* ``NAME`` alone: a :class:`~v2i.params.V2IParams` field, else a parameter of
  the controller (its ``Params`` attrs class);
* ``traffic.NAME`` / ``comm.NAME``: a keyword argument of the traffic / comm
  backend's constructor (``comm.range_m=110`` for the ideal channel);
* ``comm.GROUP.NAME``: a field of a parameter object the constructor takes
  (``comm.propagation.nakagami_m=1.5`` builds the default ``propagation``
  object with that field changed);
* a fault (``rsu_outage``, ``radio_blackout``, ``disconnect``, ``malformed``;
  :data:`v2i.faults.PARAMS`): collected under ``"fault"``.

Strings are converted to the type of the field's default; every name is
checked, and an unknown one fails with the valid names and the closest match.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
from typing import Any

import attrs

from .convert import field_types, from_text
from .errors import ConfigError
from .params import V2IParams, coerce
from .validate import did_you_mean

PREFIXES = ("traffic", "comm", "protocol", "attack", "defence")


def split(params: Mapping[str, Any] | tuple) -> tuple[dict, dict, dict[str, dict]]:
    """(V2IParams overrides, controller options, {prefix: {...}} for each of :data:`PREFIXES`, and "fault": {...})."""
    from .faults import PARAMS as FAULTS

    items = params.items() if isinstance(params, Mapping) else params
    fields = attrs.fields_dict(V2IParams)
    v2i, ctl, backends = {}, {}, {p: {} for p in (*PREFIXES, "fault")}
    for name, value in items:
        head, dot, rest = name.partition(".")
        if dot and head in PREFIXES:
            backends[head][rest] = value
        elif name in FAULTS:
            backends["fault"][name] = value
        elif name in fields:
            v2i[name] = value
        else:
            ctl[name] = value
    return v2i, ctl, backends


def _unwrap_optional(tp: Any) -> Any:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and len(args) == 1:
        return args[0]
    return tp


def backend_kwargs(kind: str, name: str, cls: type, options: Mapping[str, Any]) -> dict[str, Any]:
    """Constructor keyword arguments of backend ``cls`` from ``kind.NAME[.FIELD]`` overrides.

    Raises
    ------
    ConfigError
        An unknown option (with the valid ones and the closest), a group
        (``NAME.FIELD``) on an argument that has no fields, or text that is
        not a value of the argument's type.
    """
    if not options:
        return {}
    types_ = field_types(cls)
    out: dict[str, Any] = {}
    groups: dict[str, dict[str, Any]] = {}
    for key, value in options.items():
        head, dot, rest = key.partition(".")
        if head not in types_:
            close = did_you_mean(head, types_, quote=False)
            hint = f"; did you mean {kind}.{close}?" if close else ""
            valid = ", ".join(f"{kind}.{p}" for p in types_) or "none"
            raise ConfigError(f"unknown option {kind}.{head} of {kind} backend {name!r} (valid: {valid}){hint}")
        if dot:
            groups.setdefault(head, {})[rest] = value
        else:
            out[head] = from_text(cls, head, value, label=f"{kind}.{head}")
    for head, fields in groups.items():
        tp = _unwrap_optional(types_.get(head))
        if not (isinstance(tp, type) and attrs.has(tp)):
            raise ConfigError(f"{kind}.{head} of {kind} backend {name!r} has no fields to set ({kind}.{head}.FIELD)")
        out[head] = tp(**{k: coerce(tp, k, val) for k, val in fields.items()})
    return out
