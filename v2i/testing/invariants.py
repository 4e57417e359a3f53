"""Invariants every run must keep, checked on its trace and its result (for tests and fuzzing).

* :func:`conflicting_greens`: P1, two phases of a junction never show green
  or yellow together (docs/model.md, "8. Action"), read from the ``signal``
  records of a trace;
* :func:`bad_indicators`: no indicator of a :class:`~v2i.result.Result` is
  NaN, infinite or negative, and the vehicles are conserved
  (``inserted == ended + running``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any


def conflicting_greens(records: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The ``signal`` records of a trace at which two phases of a junction are not red together (P1).

    Parameters
    ----------
    records : iterable of dict
        A run trace (:mod:`v2i.trace`): its ``run`` header first.

    Returns
    -------
    list of dict
        The offending records (empty: P1 holds).
    """
    phase_of: dict[tuple[str, str], set[int]] = {}
    bad = []
    for rec in records:
        if rec["kind"] == "run":
            for j, info in rec["junctions"].items():
                for k, green in enumerate(info["phases"]):
                    for e in green:
                        phase_of.setdefault((j, e), set()).add(k)
        elif rec["kind"] == "signal":
            j = rec["junction"]
            on = [phase_of.get((j, e), set()) for e, c in rec["state"].items() if c != "r"]
            # Approaches that are on must share a phase (an approach may be green in several phases).
            if on and not set.intersection(*on):
                bad.append(dict(rec))
    return bad


def bad_indicators(result: Any) -> list[str]:
    """The indicators of ``result`` that are NaN, infinite or negative, and a broken vehicle count.

    Counters of the comm backend, the protocol and the faults are checked
    too; ``traffic_extra`` (the traffic backend's settings) is not.

    Parameters
    ----------
    result : Result or dict
        A run's :class:`~v2i.result.Result` (or its ``to_dict()``).

    Returns
    -------
    list of str
        ``"NAME=VALUE"`` of each bad indicator, and ``"conservation"`` if
        ``inserted != ended + running`` (empty: all good).
    """
    d = result if isinstance(result, Mapping) else result.to_dict()
    out = []
    for k, val in d.items():
        if k == "traffic_extra":
            continue  # the traffic backend's settings (SUMO's time_to_teleport -1: disabled), not indicators
        values = val.items() if isinstance(val, Mapping) else [(k, val)]
        for name, x in values:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                continue
            if math.isnan(x) or math.isinf(x) or x < 0:
                out.append(f"{name}={x!r}")
    if d["inserted"] != d["ended"] + d["running"]:
        out.append("conservation")
    return out


__all__ = ["bad_indicators", "conflicting_greens"]
