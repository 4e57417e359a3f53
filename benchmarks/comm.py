"""Wall time of the Manhattan grid on each comm model (issue 4, item 7).

The Manhattan grid (docs/scenarios.md), 1800 s, every junction equipped, 80 % penetration, on
the built-in automaton, with the ideal, statistical and event-level radio.
Targets: statistical <= 1.3 x ideal; event-level <= 90 s (20 x real time). The CPU time of
the process (``cpu_time_s``, ``real_time_factor_cpu``) is printed next to the wall time: on a
machine shared with other jobs it is the steadier figure.
Prints a table, or one JSON object with ``--json``.

Two ideal channels are run: ``ideal`` with its default unlimited range
(every beacon reaches every vehicle of the grid: tens of millions of
deliveries, so slow that it flatters any other model), and ``ideal-range``
with ``range_m`` the free-space range of the link budget (0 dBm, -89 dBm,
5.89 GHz: about 114 m), which delivers what a radio could. ``ideal-range``
is the reference of the statistical target (``ratio_to_ideal``); the ratio to
the unlimited one is printed too (``ratio_to_ideal_unlimited``).

Usage::

    uv run python benchmarks/comm.py [--duration 1800] [--models ideal,ideal-range,statistical,event] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

from v2i.comm.propagation import Propagation
from v2i.config import RunConfig
from v2i.params import V2IParams
from v2i.resolve import run_config


def link_budget_range_m() -> float:
    """m, free-space range of the default link budget (mean power reaches the sensitivity)."""
    p = V2IParams()
    return Propagation(frequency_hz=p.frequency_hz).range_m(p.tx_power_dbm, p.sensitivity_dbm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument("--penetration", type=float, default=0.8)
    ap.add_argument("--models", default="ideal,ideal-range,statistical,event")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = {}
    range_m = link_budget_range_m()
    for name in args.models.split(","):
        comm, params = name, ()
        if name == "ideal-range":
            comm, params = "ideal", (("comm.range_m", range_m),)
        cfg = RunConfig(
            scenario="grid",
            traffic="ca",
            comm=comm,
            penetration=args.penetration,
            equipped_junctions=1.0,
            duration=args.duration,
            seed=args.seed,
            params=params,
        )
        w0, c0 = time.perf_counter(), time.process_time()
        res = run_config(cfg).to_dict()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        extra = res.get("comm_extra") or {}
        rows[name] = {
            "wall_time_s": wall,
            "real_time_factor": args.duration / wall,
            # CPU time of the process: the steadier figure on a machine shared with other jobs.
            "cpu_time_s": cpu,
            "real_time_factor_cpu": args.duration / cpu,
            "frames": extra.get("frames"),
            "events": extra.get("events"),
            "events_per_s": (extra["events"] / wall) if extra.get("events") else None,
            "tcp_delay_mean": res.get("tcp_delay_mean"),
            "rsu_throughput_bps": res.get("rsu_throughput_bps"),
            "app_data_rate_bps": res.get("app_data_rate_bps"),
            "messages_sent": res.get("messages_sent"),
            "messages_delivered": res.get("messages_delivered"),
        }
    out = {
        "scenario": "grid",
        "duration": args.duration,
        "penetration": args.penetration,
        "ideal_range_m": range_m,
        "models": rows,
    }
    # The statistical target is against the ideal channel with the link budget's range.
    ref = "ideal-range" if "ideal-range" in rows else ("ideal" if "ideal" in rows else None)
    out["reference"] = ref
    for r in rows.values():
        if ref is not None:
            r["ratio_to_ideal"] = r["wall_time_s"] / rows[ref]["wall_time_s"]
        if "ideal" in rows:
            r["ratio_to_ideal_unlimited"] = r["wall_time_s"] / rows["ideal"]["wall_time_s"]
    if args.json:
        print(json.dumps(out))
        return
    print(f"grid, {args.duration:g} s, all junctions equipped, penetration {args.penetration:g}")
    print(
        f"x ideal: against {ref} (ideal-range: range_m = {range_m:.1f} m, the link budget's free-space range); "
        f"x unlim: against the ideal channel of unlimited range"
    )
    print(
        f"{'model':12s} {'wall s':>9s} {'x real':>8s} {'cpu s':>9s} {'x real cpu':>10s} {'x ideal':>8s} {'x unlim':>8s} {'frames':>10s} "
        f"{'delivered':>10s} {'events/s':>10s} {'tcp delay s':>12s}"
    )
    for name, r in rows.items():
        ratio, unl = r.get("ratio_to_ideal"), r.get("ratio_to_ideal_unlimited")
        eps = r["events_per_s"]
        delay = r["tcp_delay_mean"]
        print(
            f"{name:12s} {r['wall_time_s']:9.1f} {r['real_time_factor']:8.1f} "
            f"{r['cpu_time_s']:9.1f} {r['real_time_factor_cpu']:10.1f} "
            f"{(f'{ratio:.2f}' if ratio is not None else '-'):>8s} {(f'{unl:.2f}' if unl is not None else '-'):>8s} "
            f"{str(r['frames']):>10s} {str(r['messages_delivered']):>10s} "
            f"{(f'{eps:.0f}' if eps else '-'):>10s} {(f'{delay:.4f}' if delay is not None else '-'):>12s}"
        )


if __name__ == "__main__":
    main()
