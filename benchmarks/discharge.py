"""Queue discharge at a signal: saturation headway and start-up lost time, automaton against SUMO.

The junction of the paper's single-junction scenario (docs/scenarios.md), at
a demand above capacity so that a queue stands at every green onset, under
the fixed cycle, in two variants:

* ``straight``: the paper's junction, every vehicle goes straight on;
* ``turn``: the same nodes and edges, every vehicle turns (west to north,
  south to east), as half the movements of the grid do.

For each green that starts with at least ``N + 2`` vehicles halted on the
approach, the time ``t_n`` at which the n-th vehicle crosses the stop line
is taken (n = 1..N, N = 12), and averaged over the greens. As in the
Highway Capacity Manual's method, the saturation headway is the slope
``h = (t_N - t_5) / (N - 5)`` and the start-up lost time ``l1 = t_4 - 4 h``
(the time the first four vehicles lose against a queue that would
discharge at ``h`` from the onset).

The figures are in docs/backends.md ("Queue discharge: SUMO against the
automaton").

Usage::

    uv run python benchmarks/discharge.py [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from v2i import Simulation
from v2i.scenario import ConstantHeadway, Flow, Network, Scenario
from v2i.scenarios import single_junction

N = 12  # vehicles per green measured


def scenario(variant: str, duration: float, demand: float = 1500.0) -> Scenario:
    """The single junction at ``demand`` veh/h/lane, every vehicle straight on or every vehicle turning."""
    sc = single_junction(demand=demand, duration=duration, penetration=0.0)
    if variant == "straight":
        return sc
    net = sc.network
    turned = Network(
        nodes=net.nodes,
        edges=net.edges,
        junctions=net.junctions,
        connections=(("W2C", "C2N"), ("S2C", "C2E")),
    )
    flows = ConstantHeadway(
        (Flow(origin="W2C", destination="C2N", rate=demand), Flow(origin="S2C", destination="C2E", rate=demand))
    )
    return Scenario(
        name=f"single-junction-{variant}",
        network=turned,
        demand=flows,
        duration=duration,
        penetration=0.0,
        equipped_junctions=1.0,
        step_length=sc.step_length,
    )


def discharge(traffic: str, variant: str, duration: float, params: dict | None = None) -> dict:
    """Mean ``t_n`` (s after green onset) of the first N queued vehicles, saturation headway and l1."""
    sim = Simulation(scenario(variant, duration), traffic=traffic, controller="fixed", params=params or {})
    net = sim.scenario.network
    eidx = net.edge_index
    onset: dict[int, float] = {}
    queued: dict[int, int] = {}
    times: dict[int, list[float]] = {}
    done: list[list[float]] = []
    prev: dict[int, int] = {}
    try:
        while sim.time < duration - 1e-9:
            t0 = sim.time
            vs0 = sim.vehicles()
            for h in sim.heads:  # the colours shown during (t0, t0 + dt]
                for e, c in h.colors(t0).items():
                    ei = eidx[e]
                    if c == "G" and ei not in onset:
                        onset[ei] = t0
                        queued[ei] = int(((vs0.edge == ei) & (vs0.speed < 0.1)).sum())
                        times[ei] = []
                    elif c != "G" and ei in onset:
                        if queued[ei] >= N + 2 and len(times[ei]) >= N:
                            done.append(times[ei][:N])
                        del onset[ei]
            sim.step()
            vs = sim.vehicles()
            now = dict(zip(vs.id.tolist(), vs.edge.tolist()))
            for veh, e in prev.items():
                if e in onset and now.get(veh, -2) != e:
                    times[e].append(sim.time - onset[e])
            prev = now
    finally:
        sim.close()
    t = np.mean(np.array(done, float), axis=0)
    h = float((t[N - 1] - t[4]) / (N - 5))
    return {
        "traffic": traffic,
        "variant": variant,
        "params": params or {},
        "greens": len(done),
        "t_n": [round(float(x), 3) for x in t],
        "saturation_headway_s": round(h, 3),
        "saturation_flow_veh_h": round(3600.0 / h, 1),
        "startup_lost_time_s": round(float(t[3] - 4 * h), 3),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated s per run (default 3600)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    rows = [discharge(tr, var, a.duration) for var in ("straight", "turn") for tr in ("sumo", "ca")]
    out: dict = {"rows": rows}
    if a.json:
        print(json.dumps(out))
        return 0
    print(f"{'variant':9} {'backend':8} {'greens':>6} {'h (s)':>6} {'veh/h':>6} {'l1 (s)':>6}")
    for r in rows:
        print(
            f"{r['variant']:9} {r['traffic']:8} {r['greens']:6d} {r['saturation_headway_s']:6.2f} "
            f"{r['saturation_flow_veh_h']:6.0f} {r['startup_lost_time_s']:6.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
