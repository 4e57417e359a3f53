"""``v2i animate`` and ``v2i plot-run``: seeing a run.

``v2i animate [run options] --out run.gif|run.mp4 [--fps N] [--every S]
[--from T --to T] [--junction J]`` runs the scenario and writes a top-down
animation (:mod:`v2i.viz.animate`); ``v2i plot-run TRACE.jsonl --out
fig.png|pdf`` draws one traced run over time (:mod:`v2i.viz.plot_run`). Bad
input (format, path, window, junction, trace file) exits with status 2 and
one line ``error: ...``, before anything runs.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    """Add the ``animate`` and ``plot-run`` commands to the CLI's subparsers."""
    from .cli import add_run_options

    an = subparsers.add_parser("animate", help="run a scenario and write a top-down animation (GIF or MP4)")
    add_run_options(an)
    an.add_argument(
        "--out", required=True, metavar="RUN.gif|RUN.mp4", help="output file (.gif, or .mp4 with v2i[video])"
    )
    an.add_argument("--fps", type=float, default=10.0, metavar="N", help="frames per second of the video (default 10)")
    an.add_argument(
        "--every", type=float, default=1.0, metavar="S", help="simulated seconds between frames (default 1)"
    )
    an.add_argument("--from", dest="t_from", type=float, default=None, metavar="T", help="first frame (s, default 0)")
    an.add_argument("--to", dest="t_to", type=float, default=None, metavar="T", help="last frame (s, default the end)")
    an.add_argument("--junction", default=None, metavar="J", help="zoom on this junction")
    an.add_argument("--trace", metavar="PATH.jsonl", help="also write the run's trace")
    an.set_defaults(func=cmd_animate)

    pr = subparsers.add_parser("plot-run", help="lights, elections, RSU maps and queues of a traced run over time")
    pr.add_argument("trace", metavar="TRACE.jsonl", help="written by v2i run --trace")
    pr.add_argument("--out", required=True, metavar="FIG.png|FIG.pdf")
    pr.add_argument(
        "--junction", action="append", default=None, metavar="J", help="only this junction (repeatable; default all)"
    )
    pr.set_defaults(func=cmd_plot_run)


def cmd_animate(args: argparse.Namespace) -> int:
    """``v2i animate``: a run drawn to a GIF or MP4, one frame every ``--every`` s of simulated time."""
    from .cli import config_from_args
    from .resolve import resolve
    from .viz.animate import animate, check_output, check_rates, check_window, simulation_for

    cfg = config_from_args(args)
    sc = resolve(cfg).scenario  # every name and value checked, as v2i run does
    check_output(args.out)
    check_rates(args.fps, args.every)
    check_window(args.t_from, args.t_to, sc.duration)
    if args.junction is not None:
        sc.network.junction(args.junction)
    tee = open(args.trace, "w", encoding="utf-8") if args.trace else None
    try:
        sim, rec = simulation_for(cfg, tee=tee)
        out = animate(
            sim,
            rec,
            args.out,
            fps=args.fps,
            every=args.every,
            t_from=args.t_from,
            t_to=args.t_to,
            junction=args.junction,
            progress=True,
            title=f"{cfg.scenario} | {cfg.traffic} | {cfg.controller} | ",
        )
    finally:
        if tee is not None:
            tee.close()
    print(f"wrote {out['path']}: {out['frames']} frames, t = {out['from']:g}..{out['to']:g} s")
    return 0


def cmd_plot_run(args: argparse.Namespace) -> int:
    """``v2i plot-run``: one run's trace over time (light states, elections, vehicles per RSU, queues) to a PNG."""
    from .viz.plot_run import plot_run

    out = plot_run(args.trace, args.out, junctions=args.junction)
    print(
        f"wrote {out['path']}: {out['approaches']} approaches of {out['junctions']} junction(s), "
        f"{out['elections']} elections, {out['samples']} samples"
    )
    return 0
