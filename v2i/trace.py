"""The run trace (``v2i run --trace PATH.jsonl``): its record kinds, their builders and a reader.

One JSON object per line, each with ``kind`` and ``t`` (s):

* ``run`` (first line, ``t`` 0): ``version``, ``scenario``, ``traffic``,
  ``comm``, ``controller``, ``seed``, ``duration`` (s), ``step_length`` (s) and
  ``junctions``: junction id -> ``{"incoming": [edge ids], "phases": [[edge ids
  green in phase k], ...], "equipped": bool}``;
* ``signal``: a light changed; ``junction``, ``state`` (incoming edge id ->
  ``"G"``/``"y"``/``"r"``);
* ``election``: a controller elected a vehicle; ``junction``, ``vehicle``
  (trip row), ``phase``;
* ``sample`` (after every traffic step): ``queues``, incoming edge id ->
  vehicles on it slower than :data:`HALTING_SPEED` (a queue length per
  approach, SUMO's "halting" threshold); ``connected``, equipped junction id ->
  vehicles in its RSU's map (only while the V2I protocol runs);
* ``fault`` (runs with faults, docs/faults.md): ``fault`` (``rsu_outage``,
  ``radio_blackout``: at the window's start, with ``start`` and ``end`` in
  s, and ``junction`` for an outage; ``disconnect``: ``vehicle``, ``conn``;
  ``malformed``: ``reason``, ``junction``);
* ``fallback``: a junction runs its program instead of its controller;
  ``junction``, ``cause`` (the fault), ``start`` (s) and ``end`` (s; null in
  the record written when the fallback starts, set in the one written when
  it ends or when the run stops).

A traced run reads the vehicle states once per step to write the samples
(an open-loop run without a trace reads none).
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from .errors import ConfigError

VERSION = 1
#: m/s, below this a vehicle counts as halting (queued), as in SUMO.
HALTING_SPEED = 0.1


def header(sim) -> dict[str, Any]:
    """The ``run`` record of a Simulation."""
    sc = sim.scenario
    eq = {sc.network.junctions[k].id for k in np.asarray(sim.equipped_idx).tolist()}
    return {
        "kind": "run",
        "t": 0.0,
        "version": VERSION,
        "scenario": sc.name,
        "traffic": getattr(sim.traffic, "name", type(sim.traffic).__name__),
        "comm": getattr(sim.comm, "name", type(sim.comm).__name__),
        "controller": sim.controller_name,
        "seed": sim.seed,
        "duration": float(sc.duration),
        "step_length": float(sc.step_length),
        "junctions": {
            j.id: {"incoming": list(j.incoming), "phases": [sorted(p.green) for p in j.phases], "equipped": j.id in eq}
            for j in sc.network.junctions
        },
    }


def sample(sim) -> dict[str, Any]:
    """The ``sample`` record of a Simulation now: queue per approach, vehicles per RSU map."""
    net = sim.scenario.network
    vs = sim.vehicles()
    n_e = len(net.edges)
    halting = np.bincount(np.asarray(vs.edge)[np.asarray(vs.speed) < HALTING_SPEED], minlength=n_e)
    queues = {e: int(halting[net.edge_index[e]]) for j in net.junctions for e in j.incoming}
    connected = {}
    app = getattr(sim, "protocol", None)  # the V2I protocol holds the RSU maps
    if app is not None and getattr(sim, "v2i_active", False):
        for k in np.asarray(sim.equipped_idx).tolist():
            connected[net.junctions[k].id] = int(len(app.known_vehicles(int(k), sim.time).id))
    return {"kind": "sample", "t": round(float(sim.time), 9), "queues": queues, "connected": connected}


def read(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The records of a run trace (ConfigError naming the file if it is not one)."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise ConfigError(f"trace {p!r}: no such file")
    out = []
    with open(p, encoding="utf-8") as f:
        for no, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError:
                raise ConfigError(
                    f"trace {p!r} line {no}: not JSON; expected a run trace (JSON lines written by v2i run --trace)"
                ) from None
            if not isinstance(rec, dict) or "kind" not in rec:
                raise ConfigError(
                    f"trace {p!r} line {no}: a record without 'kind'; expected a run trace (written by v2i run --trace)"
                )
            out.append(rec)
    if not out or out[0]["kind"] != "run":
        raise ConfigError(
            f"trace {p!r}: not a v2i run trace (its first record must be kind 'run'; "
            "write one with v2i run --trace PATH.jsonl)"
        )
    if out[0].get("version") != VERSION:
        raise ConfigError(f"trace {p!r}: version {out[0].get('version')!r}, this v2i reads version {VERSION}")
    return out
