"""Every controller with every information source it can read, on the Manhattan grid.
==================================================================================

    uv run python examples/compare_controllers.py [--quick] [--duration S] [--traffic ca|sumo] [--seed N]

One table: mean travel time of the vehicles that ended, vehicles ended and
vehicles still running at the end, at penetration 0.2, 0.5 and 0.8. Only the
``v2i`` source depends on the penetration (it knows the equipped vehicles
only); a run on ``perfect``, ``detectors`` or ``none`` faces the same trips
at every penetration (the trips are drawn before the equipment, docs/model.md), so
it is run once and shown with penetration "any". Every junction is equipped
(the grid's default ratio, 1.0), so every light runs the controller.
"""

import argparse
import time

from v2i.config import RunConfig
from v2i.control import CONTROLLERS
from v2i.markdown import markdown_table
from v2i.resolve import run_config

PENETRATIONS = (0.2, 0.5, 0.8)
ORDER = ("fixed", "webster", "gapout", "maxpressure", "sotl", "election")
SOURCE_ORDER = ("none", "perfect", "detectors", "v2i")

parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
parser.add_argument("--quick", action="store_true", help="200 s runs (for CI)")
parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default 1800, 200 with --quick)")
parser.add_argument("--traffic", default="ca", help="traffic backend (ca or sumo)")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
duration = args.duration if args.duration is not None else (200.0 if args.quick else 1800.0)

rows = []
t0 = time.perf_counter()
for name in ORDER:
    factory = CONTROLLERS[name]
    for source in (s for s in SOURCE_ORDER if s in factory.sources):
        for pen in PENETRATIONS if source == "v2i" else (0.5,):
            cfg = RunConfig(
                scenario="grid",
                traffic=args.traffic,
                comm="ideal",
                controller=name,
                source=source,
                penetration=pen,
                duration=duration,
                seed=args.seed,
            )
            r = run_config(cfg)
            rows.append((name, source, f"{pen:g}" if source == "v2i" else "any", r))

print(
    f"Manhattan grid, {duration:g} s, traffic {args.traffic}, comm ideal, seed {args.seed}, "
    f"all junctions equipped ({time.perf_counter() - t0:.0f} s wall)"
)
print()
head = ("controller", "source", "penetration", "mean travel time (s)", "ended", "running")
cells = [
    (name, source, pen, "n/a" if r.mean_travel_time is None else f"{r.mean_travel_time:.1f}", r.ended, r.running)
    for name, source, pen, r in rows
]
print(markdown_table(head, cells, align="lllrrr", pad=True))
