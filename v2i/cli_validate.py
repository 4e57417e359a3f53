"""``v2i validate-comm saturation|pdr|compare|calibrate``: the radio models against references (and ns-3)."""

from __future__ import annotations

import argparse
import json
import math

from .convert import finite_or_none, json_default, parse


def register(subparsers) -> None:
    """Add the ``validate-comm`` command to the CLI's subparsers."""
    vc = subparsers.add_parser("validate-comm", help="comm models against analytic references (Bianchi, link budget)")
    sub = vc.add_subparsers(dest="what", metavar="WHAT", parser_class=type(vc))
    sub.required = True

    sat = sub.add_parser("saturation", help="event-level model vs Bianchi (2000): N saturated stations, one sink")
    sat.add_argument("--stations", type=int, required=True, metavar="N")
    sat.add_argument("--payload-bytes", type=int, required=True, metavar="B")
    sat.add_argument("--duration", type=float, default=10.0, metavar="S", help="measured simulated seconds")
    sat.add_argument("--rate", type=float, default=27.0, metavar="MBPS", help="PHY rate (802.11p 10 MHz rates)")
    sat.add_argument("--seed", type=int, default=0)
    sat.add_argument("--against", choices=AGAINST, help="also run the scenario in ns-3 (extra v2i[ns3])")
    sat.add_argument("--json", action="store_true")
    sat.set_defaults(func=_saturation)

    pdr = sub.add_parser("pdr", help="broadcast delivery ratio between two nodes at a distance, no other traffic")
    pdr.add_argument("--model", default=None, help="statistical or event (required unless --against)")
    pdr.add_argument("--distance", type=float, required=True, metavar="D", help="m")
    pdr.add_argument("--frames", type=int, default=2000)
    pdr.add_argument("--seed", type=int, default=0)
    pdr.add_argument("--against", choices=AGAINST, help="ns-3, the event-level model and the analytic value")
    pdr.add_argument("--json", action="store_true")
    pdr.set_defaults(func=_pdr)

    cal = sub.add_parser(
        "calibrate",
        help="fit the statistical model's hidden_window to event-level runs of a "
        "junction cell; residuals before and after",
    )
    cal.add_argument("--loads", default="20,40,80", metavar="N,N,...", help="vehicles in the cell, one run each")
    cal.add_argument("--radius", type=float, default=110.0, metavar="M", help="m, cell radius")
    cal.add_argument("--approaches", type=int, default=4, help="roads meeting at the RSU (0: a disc)")
    cal.add_argument("--duration", type=float, default=20.0, metavar="S", help="measured seconds per run")
    cal.add_argument("--seed", type=int, default=0)
    cal.add_argument("--json", action="store_true")
    cal.set_defaults(func=_calibrate)

    cmp_ = sub.add_parser("compare", help="one scenario and seed on the ideal, statistical and event-level models")
    from .cli import add_run_options

    add_run_options(cmp_)
    cmp_.add_argument("--models", default="ideal,statistical,event", help="comma-separated comm models")
    cmp_.add_argument("--json", action="store_true")
    cmp_.set_defaults(func=_compare)


#: Outside references ``--against`` accepts.
AGAINST = ("ns3",)


def _print(d: dict, as_json: bool, keys=None) -> None:
    if as_json:
        print(json.dumps(finite_or_none(d), default=json_default))
        return
    for k in keys or d:
        val = d[k]
        print(f"{k:32s} {val:.6g}" if isinstance(val, float) else f"{k:32s} {val}")


def _saturation(args: argparse.Namespace) -> int:
    from .radio_validation import saturation

    if not (args.duration > 0 and math.isfinite(args.duration)):
        from .errors import ConfigError

        raise ConfigError(f"--duration must be > 0 and finite, got {args.duration!r}")
    if args.against == "ns3":
        from . import ns3ref

        ns3ref.load()  # fail before the event-level run when the extra is missing
    r = saturation(args.stations, args.payload_bytes, duration=args.duration, rate_mbps=args.rate, seed=args.seed)
    if args.against == "ns3":
        n3 = ns3ref.saturation(
            args.stations, args.payload_bytes, duration=args.duration, rate_mbps=args.rate, seed=args.seed
        )
        r = {
            "stations": r["stations"],
            "payload_bytes": r["payload_bytes"],
            "duration": r["duration"],
            "ns3_throughput_bps": n3["throughput_bps"],
            "event_throughput_bps": r["throughput_bps"],
            "bianchi_throughput_bps": r["bianchi_throughput_bps"],
            "event_vs_ns3": r["throughput_bps"] / n3["throughput_bps"] - 1.0 if n3["throughput_bps"] else None,
            "bianchi_vs_ns3": r["bianchi_throughput_bps"] / n3["throughput_bps"] - 1.0
            if n3["throughput_bps"]
            else None,
            "ns3_wall_time_s": n3["wall_time_s"],
            "event_wall_time_s": r["wall_time_s"],
        }
    _print(r, args.json)
    return 0


def _pdr(args: argparse.Namespace) -> int:
    from .radio_validation import pdr

    if args.against == "ns3":
        from . import ns3ref

        ns3ref.load()
        e = pdr(args.model or "event", args.distance, frames=args.frames, seed=args.seed)
        n3 = ns3ref.pdr(args.distance, frames=args.frames, seed=args.seed)
        _print(
            {
                "distance": e["distance"],
                "frames": e["frames"],
                "ns3_pdr": n3["pdr"],
                f"{e['model']}_pdr": e["pdr"],
                "analytic_pdr": e["analytic_pdr"],
                f"{e['model']}_minus_ns3": e["pdr"] - n3["pdr"],
            },
            args.json,
        )
        return 0
    if args.model is None:
        from .errors import ConfigError

        raise ConfigError("--model is required (statistical or event) unless --against is given")
    _print(pdr(args.model, args.distance, frames=args.frames, seed=args.seed), args.json)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from .comm.calibration import calibrate

    loads = tuple(parse("--loads", x, int) for x in parse("--loads", args.loads, tuple[str, ...]))
    out = calibrate(loads=loads, radius=args.radius, approaches=args.approaches, duration=args.duration, seed=args.seed)
    if args.json:
        print(json.dumps(finite_or_none(out), default=json_default))
        return 0
    print(
        f"{out['parameter']}: default {out['default']:.3g}, fitted {out['fitted']:.3g} "
        f"(bounds {out['bounds'][0]:g}-{out['bounds'][1]:g}, {out['evaluations']} evaluations); "
        f"cost {out['cost_before']:.4g} -> {out['cost_after']:.4g}"
    )

    def cell(x, fmt):
        return f"{x:{fmt}}" if isinstance(x, (int, float)) else f"{'-':>{int(fmt.split('.')[0])}}"

    print(
        f"{'vehicles':>8s} {'dist_m':>6s} {'delay_event_ms':>14s} {'stat_before':>11s} {'stat_after':>10s}"
        f" {'pdr_event':>9s} {'before':>7s} {'after':>7s}"
    )
    for b, a in zip(out["before"], out["after"]):
        if b["distance_m"] is None:
            continue
        ms = [x * 1e3 if x is not None else None for x in (b["delay_event_s"], b["delay_stat_s"], a["delay_stat_s"])]
        print(
            f"{b['vehicles']:8d} {b['distance_m']:6d} {cell(ms[0], '14.3f')} {cell(ms[1], '11.3f')} "
            f"{cell(ms[2], '10.3f')} {cell(b['pdr_event'], '9.4f')} {cell(b['pdr_stat'], '7.4f')} "
            f"{cell(a['pdr_stat'], '7.4f')}"
        )
    print(f"{'vehicles':>8s} {'thr_event_bps':>14s} {'stat_before':>11s} {'stat_after':>10s}")
    for b, a in zip(out["before"], out["after"]):
        if b["distance_m"] is None:
            print(
                f"{b['vehicles']:8d} {b['throughput_event_bps']:14.1f} {b['throughput_stat_bps']:11.1f} "
                f"{a['throughput_stat_bps']:10.1f}"
            )
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .cli import config_from_args
    from .radio_validation import compare

    cfg = config_from_args(args)
    models = tuple(m.strip() for m in args.models.split(",") if m.strip())
    from . import comm

    for m in models:
        comm.BACKENDS.get(m)  # an unknown name fails here, with the closest one
    out = compare(cfg, models)
    if args.json:
        print(json.dumps(finite_or_none(out), default=json_default))
        return 0
    names = list(out["models"])
    keys = [k for k in next(iter(out["models"].values())) if k != "comm_extra"]
    # The gap between the two 802.11p models (docs/radio_validation.md): event-level / statistical.
    gap = "statistical" in names and "event" in names
    print(f"{'indicator':28s}" + "".join(f"{n:>16s}" for n in names) + (f"{'event/statistical':>18s}" if gap else ""))
    for k in keys:
        cells = []
        for n in names:
            val = out["models"][n][k]
            cells.append(f"{val:16.4g}" if isinstance(val, (int, float)) and val is not None else f"{str(val):>16s}")
        if gap:
            s_, e_ = out["models"]["statistical"][k], out["models"]["event"][k]
            ok = isinstance(s_, (int, float)) and isinstance(e_, (int, float)) and s_ and k != "wall_time_s"
            cells.append(f"{e_ / s_:18.3g}" if ok else f"{'':18s}")
        print(f"{k:28s}" + "".join(cells))
    return 0
