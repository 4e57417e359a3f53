"""Sign of every controller's gain against the fixed cycle on the paper's grid, on each traffic backend.

For each seed, each backend (``ca``, ``sumo``) and each controller, the grid
runs 1800 s (docs/scenarios.md) with the controller's defaults, and the
paired change against the fixed cycle of the same seed and backend is
printed: ended vehicles and mean travel time. The last table gives, per
controller, the mean change over the seeds on each backend and whether its
sign is the same on both. This is the table of docs/conclusions.md
("Conclusions that flip between traffic backends"); the test suite checks
the cheaper rows (tests/traffic/test_cross_backend.py).

Usage::

    uv run python benchmarks/backend_signs.py [--seeds 1,2,3,4,5] [--controllers ...]
        [--duration S] [--param CONTROLLER:NAME=VALUE] [--json]

Cost: an 1800 s SUMO run of the election takes 40-60 s on a loaded 2-core
machine, the others 2-12 s; the automaton's 1-20 s.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from v2i import Simulation

CONTROLLERS = ("maxpressure", "sotl", "gapout", "election", "webster")
BACKENDS = ("ca", "sumo")


def run(traffic: str, controller: str, seed: int, duration: float, options: dict) -> tuple[int, float]:
    """Ended vehicles and mean travel time (s) of one grid run."""
    r = Simulation(
        "grid", traffic=traffic, controller=controller, seed=seed, duration=duration, controller_options=options or None
    ).run()
    return r.ended, r.mean_travel_time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument(
        "--param", action="append", default=[], help="CONTROLLER:NAME=VALUE, e.g. maxpressure:queue=halting"
    )
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    ctrls = a.controllers.split(",")
    options: dict[str, dict[str, str]] = {}
    for p in a.param:
        c, kv = p.split(":", 1)
        k, val = kv.split("=", 1)
        options.setdefault(c, {})[k] = val
    out = {}
    for b in BACKENDS:
        for s in seeds:
            base = run(b, "fixed", s, a.duration, {})
            for c in ctrls:
                ended, tt = run(b, c, s, a.duration, options.get(c, {}))
                out[(b, c, s)] = (ended - base[0], tt - base[1])
                if not a.json:
                    print(
                        f"{b:4} seed {s} {c:11} ended {ended - base[0]:+5d}  travel time {tt - base[1]:+7.1f} s",
                        flush=True,
                    )
    summary = []
    for c in ctrls:
        row = {"controller": c}
        for b in BACKENDS:
            de = [out[(b, c, s)][0] for s in seeds]
            dt = [out[(b, c, s)][1] for s in seeds]
            row[b] = {"ended": de, "travel_time": [round(x, 1) for x in dt], "mean_ended": float(np.mean(de))}
        row["same_sign"] = bool(np.sign(row["ca"]["mean_ended"]) == np.sign(row["sumo"]["mean_ended"]))
        summary.append(row)
    if a.json:
        print(json.dumps({"seeds": seeds, "duration": a.duration, "options": options, "rows": summary}))
        return 0
    print("\ncontroller   ended, automaton (per seed; mean)       ended, SUMO (per seed; mean)            same sign")
    for row in summary:
        cells = [f"{' '.join(f'{x:+d}' for x in row[b]['ended'])}; {row[b]['mean_ended']:+.0f}" for b in BACKENDS]
        print(f"{row['controller']:11}  {cells[0]:38}  {cells[1]:38}  {'yes' if row['same_sign'] else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
