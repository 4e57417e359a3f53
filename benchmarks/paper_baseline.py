"""The fixed-cycle grid baseline under each setting of the ``paper2016`` preset.

The paper's fixed-cycle grid (20 seeds, 1800 s) ended 1373 +- 19 vehicles
with 954 +- 16 still running and a mean travel time of 413.9 +- 1.8 s. This
script runs the same baseline (penetration 0, the open-loop 90 s cycle) with
today's SUMO defaults, with each setting of the preset alone, and with the
whole preset, and prints one row per variant (docs/backends.md, "The paper's
baseline")::

    uv run python benchmarks/paper_baseline.py --seeds 5
    uv run python benchmarks/paper_baseline.py --seeds 20 --only 'default;paper2016'
    uv run python benchmarks/paper_baseline.py --traffic ca --only 'default;paper2016' --json
    uv run python benchmarks/paper_baseline.py --traffic ca --scan traffic.dawdle_prob=0.1,0.2,0.3

The runs go one after the other in this process (a SUMO run after another is
the same as in a fresh process: tests/traffic/test_sumo.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from v2i import Simulation
from v2i.presets import PRESETS

#: The paper's fixed-cycle grid baseline (mean, std over 20 seeds).
PAPER = {"ended": (1373, 19), "running": (954, 16), "mean_travel_time": (413.9, 1.8)}


def variants(traffic: str) -> dict[str, dict]:
    """Name -> run keywords: today's defaults, each preset setting alone, the preset."""
    out: dict[str, dict] = {"default": {}}
    settings = PRESETS["paper2016"].traffic.get(traffic, {})
    groups: dict[str, dict] = {}
    for name, value in settings.items():  # fields of one group (net.*, routing.*) also alone
        groups.setdefault(name, {})[f"traffic.{name}"] = value
    # Settings that only make sense together (impatience was tied to teleporting).
    if "time_to_teleport" in settings and "time_to_impatience" in settings:
        groups.pop("time_to_impatience")
        groups["time_to_teleport"]["traffic.time_to_impatience"] = settings["time_to_impatience"]
    for name, params in groups.items():
        out[name] = {"params": params}
    out["paper2016"] = {"preset": "paper2016"}
    if traffic == "sumo":  # candidates outside the preset: not SUMO's defaults of 2016
        out["paper2016 + speed_dev 0.1"] = {"preset": "paper2016", "params": {"traffic.vehicle_type.speed_dev": 0.1}}
        out["paper2016 + free-flow routes"] = {
            "preset": "paper2016",
            "params": {"traffic.routing.adaptation_interval": 0.0},
        }
        out["free-flow routes"] = {"params": {"traffic.routing.adaptation_interval": 0.0}}
    return out


def run(traffic: str, seeds: list[int], duration: float, kw: dict) -> dict:
    rows = []
    for seed in seeds:
        r = Simulation(
            "grid",
            traffic=traffic,
            comm="ideal",
            controller="fixed",
            penetration=0.0,
            seed=seed,
            duration=duration,
            **kw,
        ).run()
        rows.append((r.inserted, r.ended, r.running, r.waiting, r.mean_travel_time))
    a = np.array(rows, float)
    sd = a.std(axis=0, ddof=1) if len(a) > 1 else np.zeros(a.shape[1])
    keys = ("inserted", "ended", "running", "waiting", "mean_travel_time")
    return {k: {"mean": float(a[:, i].mean()), "std": float(sd[i])} for i, k in enumerate(keys)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--traffic", default="sumo", help="traffic backend (default sumo)")
    p.add_argument("--seeds", type=int, default=5, help="seeds 1..N (default 5)")
    p.add_argument("--duration", type=float, default=1800.0, help="s (default 1800, the paper's)")
    p.add_argument("--only", default=None, help="variants, separated by ';' (default: all)")
    p.add_argument(
        "--scan",
        default=None,
        metavar="NAME=V1,V2,...",
        help="instead of the variants: one run per value of parameter NAME (e.g. traffic.dawdle_prob=0.1,0.2)",
    )
    p.add_argument("--preset", default=None, help="with --scan: the preset of every run")
    p.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = p.parse_args(argv)
    if args.scan:
        name, _, values = args.scan.partition("=")
        base = {"preset": args.preset} if args.preset else {}
        table = {f"{name}={x}": {**base, "params": {name.strip(): x.strip()}} for x in values.split(",") if x.strip()}
    else:
        table = variants(args.traffic)
    if args.only:
        names = [n.strip() for n in args.only.split(";") if n.strip()]
        unknown = [n for n in names if n not in table]
        if unknown:
            print(f"error: --only: unknown variant {unknown[0]!r} (valid: {', '.join(table)})", file=sys.stderr)
            return 2
        table = {n: table[n] for n in names}
    seeds = list(range(1, args.seeds + 1))
    out = {}
    for name, kw in table.items():
        t0 = time.perf_counter()
        out[name] = run(args.traffic, seeds, args.duration, kw)
        out[name]["wall_time_s"] = time.perf_counter() - t0
        if not args.json:
            m = out[name]
            print(
                f"{name:28s} inserted {m['inserted']['mean']:6.0f}  ended {m['ended']['mean']:6.0f} ± "
                f"{m['ended']['std']:3.0f}  running {m['running']['mean']:5.0f} ± {m['running']['std']:3.0f}  "
                f"travel time {m['mean_travel_time']['mean']:6.1f} ± {m['mean_travel_time']['std']:4.1f} s",
                flush=True,
            )
    if args.json:
        print(json.dumps({"traffic": args.traffic, "seeds": seeds, "paper": PAPER, "variants": out}))
    else:
        print(
            f"{'paper (20 seeds)':30s} inserted ~2327  ended {PAPER['ended'][0]:6d} ± {PAPER['ended'][1]:3d}  "
            f"running {PAPER['running'][0]:5d} ± {PAPER['running'][1]:3d}  "
            f"travel time {PAPER['mean_travel_time'][0]:6.1f} ± {PAPER['mean_travel_time'][1]:4.1f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
