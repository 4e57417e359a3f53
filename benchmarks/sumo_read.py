"""CPU time of SumoBackend's vehicle read, for the columns a V2I protocol declares against every column.

Runs the SUMO election closed loop (grid, 100 % junctions, the radio of
``--comm``, 80 % penetration) and, after each traffic step, reads the equipped
vehicles twice: with the columns the protocol declares (``reads``, the read
the run makes) and with every column (what a protocol that declares nothing
gets). The backend keeps one read per step and request, so each read goes to
SUMO; which of the two comes first (straight after SUMO's step) alternates
from step to step, so both pay the cache misses of the first read equally.
Prints the CPU seconds of each over the run, and checks that the columns the
protocol reads are the same in both.

Usage::

    uv run python benchmarks/sumo_read.py [--protocol paper] [--comm statistical] [--duration 1800] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from v2i.config import RunConfig
from v2i.resolve import make_simulation
from v2i.simulation import protocol_reads


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--protocol", default="paper")
    ap.add_argument("--comm", default="statistical")
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    cfg = RunConfig(
        scenario="grid",
        traffic="sumo",
        comm=a.comm,
        protocol=a.protocol,
        controller="election",
        penetration=0.8,
        duration=a.duration,
        seed=a.seed,
    )
    sim = make_simulation(cfg)
    declared = protocol_reads(sim.protocol)
    narrow = sim._read_columns
    backend = sim.traffic
    read = backend.vehicles
    cpu = {"declared": 0.0, "all": 0.0}
    steps = [0]

    def vehicles(columns=None, *, equipped_only=False):
        # The run's own read, and the other one, in alternating order (each goes to SUMO).
        order = [("declared", narrow), ("all", None)]
        if steps[0] % 2:
            order.reverse()
        steps[0] += 1
        out = {}
        for name, cols in order:
            backend._cache = []  # a fresh read from SUMO for each
            t0 = time.process_time()
            out[name] = read(cols, equipped_only=equipped_only)
            cpu[name] += time.process_time() - t0
        a_, b_ = out["declared"], out["all"]
        for col in sorted(declared or ()):
            if not np.array_equal(getattr(a_, col), getattr(b_, col), equal_nan=True):
                raise AssertionError(f"column {col!r} differs between the two reads")
        return out["declared"]

    sim.traffic.vehicles = vehicles
    sim.run()
    res = {
        "protocol": a.protocol,
        "declared_columns": sorted(declared) if declared is not None else None,
        "read_columns": sorted(narrow) if narrow is not None else None,
        "steps": steps[0],
        "read_declared_cpu_s": cpu["declared"],
        "read_all_cpu_s": cpu["all"],
        "ratio": cpu["declared"] / cpu["all"] if cpu["all"] else None,
    }
    if a.json:
        print(json.dumps(res))
        return
    print(
        f"{a.protocol}: reading {res['read_columns']} {cpu['declared']:.3f} s of CPU, every column "
        f"{cpu['all']:.3f} s, over {steps[0]} steps ({res['ratio']:.2f})"
    )


if __name__ == "__main__":
    main()
