"""Wall time of the Manhattan grid on each comm model (issue 4, item 7).

The grid (SPEC 5B), 1800 s, every junction equipped, 80 % penetration, on
the built-in automaton, with the ideal, statistical and event-level radio.
Targets: statistical <= 1.3 x ideal; event-level <= 90 s (20 x real time).
Prints a table, or one JSON object with ``--json``.

Usage::

    uv run python benchmarks/comm.py [--duration 1800] [--models ideal,statistical,event] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

from v2i.config import RunConfig
from v2i.simulation import run_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument("--penetration", type=float, default=0.8)
    ap.add_argument("--models", default="ideal,statistical,event")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = {}
    for name in args.models.split(","):
        cfg = RunConfig(scenario="grid", traffic="ca", comm=name, penetration=args.penetration,
                        equipped_junctions=1.0, duration=args.duration, seed=args.seed)
        w0 = time.perf_counter()
        res = run_config(cfg).to_dict()
        wall = time.perf_counter() - w0
        extra = res.get("comm_extra") or {}
        rows[name] = {
            "wall_time_s": wall, "real_time_factor": args.duration / wall,
            "frames": extra.get("frames"), "events": extra.get("events"),
            "events_per_s": (extra["events"] / wall) if extra.get("events") else None,
            "tcp_delay_mean": res.get("tcp_delay_mean"), "rsu_throughput_bps": res.get("rsu_throughput_bps"),
            "app_data_rate_bps": res.get("app_data_rate_bps"), "messages_sent": res.get("messages_sent"),
            "messages_delivered": res.get("messages_delivered"),
        }
    out = {"scenario": "grid", "duration": args.duration, "penetration": args.penetration, "models": rows}
    if "ideal" in rows:
        for name, r in rows.items():
            r["ratio_to_ideal"] = r["wall_time_s"] / rows["ideal"]["wall_time_s"]
    if args.json:
        print(json.dumps(out))
        return
    print(f"grid, {args.duration:g} s, all junctions equipped, penetration {args.penetration:g}")
    print(f"{'model':12s} {'wall s':>9s} {'x real':>8s} {'x ideal':>8s} {'frames':>10s} {'events/s':>10s} {'tcp delay s':>12s}")
    for name, r in rows.items():
        ratio = r.get("ratio_to_ideal")
        eps = r["events_per_s"]
        print(f"{name:12s} {r['wall_time_s']:9.1f} {r['real_time_factor']:8.1f} "
              f"{(f'{ratio:.2f}' if ratio is not None else '-'):>8s} {str(r['frames']):>10s} "
              f"{(f'{eps:.0f}' if eps else '-'):>10s} {r['tcp_delay_mean'] if r['tcp_delay_mean'] is None else round(r['tcp_delay_mean'], 4)!s:>12s}")


if __name__ == "__main__":
    main()
