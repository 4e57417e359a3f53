"""Command-line interface: ``v2i run``, ``v2i demo`` and the experiment commands.

Contract (README.md, "Running one scenario"): ``v2i run --json`` prints exactly one JSON object;
a bad argument or parameter exits with status 2 and one line on stderr naming
it, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from .convert import finite_or_none, json_default, parse
from .errors import V2IError
from .registry import RegistryError

#: RunConfig fields that have a flag of their own (error messages name the flag).
_FLAGS = {
    "scenario": "--scenario",
    "traffic": "--traffic",
    "comm": "--comm",
    "protocol": "--protocol",
    "controller": "--controller",
    "source": "--source",
    "demand": "--demand",
    "penetration": "--penetration",
    "equipped_junctions": "--equipped-junctions",
    "duration": "--duration",
    "step_length": "--step-length",
    "seed": "--seed",
    "net_file": "--net",
    "trace": "--trace",
    "grid_size": "--grid",
    "sumocfg": "--sumocfg",
    "routes": "--routes",
    "additional": "--additional",
    "attack": "--attack",
    "defence": "--defence",
    "preset": "--preset",
}
#: Fields whose name may open any message (never the subject of a sentence about something else).
_ALWAYS_FLAG = ("trace", "net_file", "sumocfg", "routes", "additional")


class CliError(Exception):
    """A usage error: printed as one line, exit status 2."""


class _Formatter(argparse.HelpFormatter):
    """Shows every default that is a value; "None" defaults say in their help what they mean."""

    def _get_help_string(self, action: argparse.Action) -> str:
        d = action.default
        if d is None or d is False or d == [] or d is argparse.SUPPRESS or "default" in (action.help or ""):
            return action.help or ""
        return ((action.help or "") + " (default: %(default)s)").strip()


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # one line, no usage block
        raise CliError(message)


def _flag_message(msg: str) -> str:
    """Name the flag rather than the field: ``penetration must ...`` -> ``--penetration must ...``."""
    for field, flag in _FLAGS.items():
        for verb in (" must", " does not", " (") if field not in _ALWAYS_FLAG else (" ", ":"):
            if msg.startswith(field + verb):
                return flag + msg[len(field) :]
    return msg


def add_run_options(p: argparse.ArgumentParser, *, seed: bool = True) -> None:
    """The scenario / backend / controller flags shared by ``run`` and ``sweep``."""
    from .config import DEFAULTS
    from .scenarios.single_junction import DEFAULT_DEMAND

    p.add_argument(
        "--scenario",
        default=None,
        help="single-junction (the default), grid (the paper's two, docs/scenarios.md), net "
        "(implied by --net) or sumo (implied by --sumocfg or --routes); which options apply to which: "
        "docs/configuration.md",
    )
    p.add_argument(
        "--net",
        dest="net_file",
        metavar="FILE.net.xml",
        help="a SUMO network, run as its file is with random trips from SUMO's randomTrips.py (implies "
        "--scenario net; applies to net only; with --routes or --additional, scenario sumo)",
    )
    p.add_argument(
        "--sumocfg",
        metavar="FILE.sumocfg",
        help="a SUMO user's own scenario, run as its files are (implies --scenario sumo; applies to sumo only)",
    )
    p.add_argument(
        "--routes",
        metavar="FILE[,FILE]",
        help="SUMO route files, with --net (implies --scenario sumo: the net is used as it is)",
    )
    p.add_argument("--additional", metavar="FILE[,FILE]", help="SUMO additional files, with --net (scenario sumo)")
    p.add_argument(
        "--traffic", default=DEFAULTS["traffic"], help="traffic backend: ca (built-in automaton), sumo, highway"
    )
    p.add_argument(
        "--comm",
        default=DEFAULTS["comm"],
        help="comm backend: ideal (lossless, within the link-budget range), statistical (802.11p link budget, "
        "fading, MAC and TCP model), event (frame-by-frame 802.11p); docs/configuration.md, 'Defaults'",
    )
    p.add_argument(
        "--protocol",
        default=DEFAULTS["protocol"],
        help="V2I application protocol: paper (beacons, TCP reports, election message) or "
        "bsm (Basic Safety Messages broadcast at 10 Hz, the RSU actuates the light); docs/protocols.md",
    )
    p.add_argument(
        "--controller",
        default=DEFAULTS["controller"],
        help="controller of the equipped junctions: election, fixed, gapout, maxpressure, sotl, webster",
    )
    p.add_argument(
        "--source",
        default=None,
        help="information source of the controller: v2i, perfect, detectors, none "
        "(default: the controller's own: v2i for election, detectors for gapout/maxpressure/sotl)",
    )
    p.add_argument(
        "--demand",
        type=float,
        default=None,
        metavar="VEH_PER_H_PER_LANE",
        help=f"demand within [0, 3600] (single-junction: veh/h per lane, default {DEFAULT_DEMAND:g}; net and "
        "sumo without vehicles in the files: veh/h of random trips over the network, default 120 veh/h per km "
        "of road; not the grid, whose demand is its zone table)",
    )
    p.add_argument(
        "--penetration",
        type=float,
        default=None,
        metavar="P",
        help="share of equipped vehicles, [0, 1] (every scenario; default 0.5)",
    )
    p.add_argument(
        "--equipped-junctions",
        default=None,
        metavar="R|ID,ID",
        help="share of junctions with an RSU in [0, 1], or a comma-separated list of junction ids "
        "(every scenario; single-junction: 0, 1 or C; default 1)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds, a whole number of steps (default: 600 single-junction, 1800 grid, 3600 net)",
    )
    p.add_argument(
        "--step-length",
        type=float,
        default=None,
        metavar="S",
        help="traffic step in s, at most the duration (default 1)",
    )
    p.add_argument(
        "--attack",
        default=None,
        metavar="NAME",
        help="an attack on the election: falsify, ghost, replay, flood, roadside (docs/security.md; "
        "parameters: --param attack.NAME=VALUE)",
    )
    p.add_argument(
        "--defence",
        default=None,
        metavar="NAME[,NAME]",
        help="the RSUs' defences: auth, plausibility, ratelimit (docs/security.md; "
        "parameters: --param defence.NAME=VALUE)",
    )
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME",
        help="a named set of traffic-backend settings: paper2016, SUMO's defaults of the paper's era "
        "(docs/backends.md, 'The paper's baseline'); --param traffic.X=V overrides one of them",
    )
    if seed:
        p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of every random stream of the run")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a V2IParams field or a controller parameter (repeatable)",
    )
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="READING=VALUE",
        help="a reading of the election (priority_clock, lead, map_sync, on_failure; docs/model.md) (repeatable)",
    )


def run_params(args: argparse.Namespace) -> dict[str, str]:
    """``--variant`` readings and ``--param`` overrides of a command, merged (a clash is an error)."""
    from .resolve import variant_params

    out: dict[str, str] = {}
    for item in getattr(args, "variant", None) or []:
        for name, value in variant_params(item).items():
            if out.get(name, value) != value:
                raise CliError(f"--variant gives {name} twice ({out[name]!r} and {value!r})")
            out[name] = value
    for name, value in parse_params(args.param).items():
        if name in out and out[name] != value:
            raise CliError(f"--param {name}={value} contradicts --variant {name}={out[name]}")
        out[name] = value
    return out


def parse_params(items: Sequence[str]) -> dict[str, str]:
    """``--param NAME=VALUE`` items as ``{NAME: VALUE}`` (strings; CliError for an item without ``=``)."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise CliError(f"--param expects NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def parse_equipped(text: str | None) -> float | tuple[str, ...] | None:
    """``--equipped-junctions``: a share, or comma-separated junction ids (None: not given)."""
    if text is None:
        return None
    return parse("--equipped-junctions", text, float | tuple[str, ...])


def scenario_of(args: argparse.Namespace) -> str | None:
    """``--scenario``, or the one the files imply (a conflict is the resolver's to refuse).

    ``--grid`` implies ``grid``; ``--sumocfg``, ``--routes`` or ``--additional``
    imply ``sumo`` (the user's files as they are); ``--net`` alone implies ``net``.
    """
    if args.scenario is not None:
        return args.scenario
    if getattr(args, "grid_size", None) is not None:
        return "grid"
    if any(getattr(args, name, None) for name in ("sumocfg", "routes", "additional")):
        return "sumo"
    return "net" if args.net_file else None


def config_from_args(args: argparse.Namespace, **overrides: Any):
    """A RunConfig from the shared flags (errors name the flag)."""
    from .config import RunConfig

    kw: dict[str, Any] = dict(
        scenario=scenario_of(args),
        traffic=args.traffic,
        comm=args.comm,
        protocol=args.protocol,
        controller=args.controller,
        source=args.source,
        demand=args.demand,
        duration=args.duration,
        step_length=args.step_length,
        params=run_params(args),
        net_file=args.net_file,
        grid_size=getattr(args, "grid_size", None),
        sumocfg=getattr(args, "sumocfg", None),
        routes=getattr(args, "routes", None),
        additional=getattr(args, "additional", None),
        attack=getattr(args, "attack", None),
        defence=getattr(args, "defence", None),
        preset=getattr(args, "preset", None),
    )
    kw = {k: val for k, val in kw.items() if val is not None}
    if getattr(args, "seed", None) is not None:
        kw["seed"] = args.seed
    if args.penetration is not None:
        kw["penetration"] = args.penetration
    eq = parse_equipped(args.equipped_junctions)
    if eq is not None:
        kw["equipped_junctions"] = eq
    kw.update(overrides)
    return RunConfig(**kw)


def check_config(cfg) -> None:
    """Resolve every name and value of a RunConfig before anything runs (as the run itself would)."""
    from .resolve import resolve

    resolve(cfg)


# -- run ----------------------------------------------------------------------------
_SUMMARY = (
    ("inserted", "vehicles inserted", "{:d}"),
    ("ended", "vehicles ended", "{:d}"),
    ("running", "vehicles running", "{:d}"),
    ("waiting", "vehicles waiting to enter", "{:d}"),
    ("ended_ratio", "ended / inserted", "{:.3f}"),
    ("mean_travel_time", "mean travel time (s)", "{:.1f}"),
    ("mean_travel_time_equipped", "  equipped vehicles (s)", "{:.1f}"),
    ("mean_travel_time_unequipped", "  unequipped vehicles (s)", "{:.1f}"),
    ("mean_insertion_delay", "mean insertion delay (s)", "{:.1f}"),
    ("mean_action_interval", "mean action interval (s)", "{:.1f}"),
    ("tcp_delay_mean", "mean TCP delay (ms)", "{:.3f}"),
    ("rsu_throughput_bps", "RSU throughput (kbit/s)", "{:.2f}"),
    ("app_data_rate_bps", "application data sent (kbit/s)", "{:.2f}"),
    ("messages_sent", "messages sent", "{:d}"),
    ("messages_delivered", "messages delivered", "{:d}"),
    ("connections_opened", "TCP connections opened", "{:d}"),
    ("wall_time_s", "wall time (s)", "{:.2f}"),
)


def _fmt(key: str, fmt: str, value: Any) -> str:
    if value is None:
        return "n/a"
    if key == "tcp_delay_mean":
        value = value * 1e3
    elif key.endswith("_bps"):
        value = value / 1e3
    return fmt.format(value)


def cmd_run(args: argparse.Namespace) -> int:
    """``v2i run``: one run from the flags; prints its indicators (``--json``: one JSON object)."""
    from .resolve import resolve
    from .simulation import Simulation

    cfg = config_from_args(args)
    parts = resolve(cfg, trace=args.trace)  # every name, value, file and output path checked before the run
    name = parts.scenario.name if cfg.scenario == "sumo" else cfg.scenario
    t0 = time.perf_counter()
    result = Simulation(parts).run()
    d = result.to_dict()
    d["wall_time_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(finite_or_none(d), default=json_default))
        return 0
    print(
        f"{name} | traffic {d['traffic']} | comm {d['comm']} | protocol {d['protocol']} | "
        f"controller {d['controller']} "
        f"({d['source']}) | seed {d['seed']} | {d['duration']:g} s | penetration {d['penetration']:g} | "
        f"equipped junctions {d['equipped_junctions']}/{d['junctions']}"
    )
    for key, label, fmt in _SUMMARY:
        print(f"  {label:<32} {_fmt(key, fmt, d.get(key))}")
    return 0


# -- demo ---------------------------------------------------------------------------
def cmd_demo(args: argparse.Namespace) -> int:
    """Election vs fixed cycle on the single junction at penetration 0, 0.5 and 1."""
    from .config import RunConfig
    from .resolve import run_config

    from .experiments.progress import progress_bar
    from .markdown import markdown_table

    runs = [(pen, ctl) for pen in (0.0, 0.5, 1.0) for ctl in ("fixed", "election")]
    rows = []
    t0 = time.perf_counter()
    bar = progress_bar(runs)
    for pen, ctl in bar:
        cfg = RunConfig(
            scenario="single-junction",
            traffic=args.traffic,
            comm=args.comm,
            controller=ctl,
            demand=args.demand,
            penetration=pen,
            duration=args.duration,
            seed=args.seed,
        )
        bar.set_description_str(f"{ctl} at penetration {pen:g}")
        rows.append((pen, ctl, run_config(cfg).to_dict()))
    print(
        f"v2i demo: the single junction, {args.demand:g} veh/h/lane on each approach, "
        f"{args.duration:g} s, traffic {args.traffic}, comm {args.comm}, seed {args.seed}"
    )
    print()
    head = ("penetration", "controller", "travel time (s)", "equipped (s)", "ended ratio", "action interval (s)")
    cells = [
        (
            f"{pen:g}",
            ctl,
            _num(d["mean_travel_time"]),
            _num(d["mean_travel_time_equipped"]),
            _num(d["ended_ratio"], "{:.3f}"),
            _num(d["mean_action_interval"]),
        )
        for pen, ctl, d in rows
    ]
    print(markdown_table(head, cells, align="rlrrrr", pad=True))
    print()
    base = {pen: d for pen, ctl, d in rows if ctl == "fixed"}
    for pen, ctl, d in rows:
        if ctl == "election" and pen > 0 and d["mean_travel_time_equipped"] and base[pen]["mean_travel_time_equipped"]:
            gain = 1 - d["mean_travel_time_equipped"] / base[pen]["mean_travel_time_equipped"]
            print(
                f"At penetration {pen:g} the election cuts equipped vehicles' mean travel time by {100 * gain:.1f} % "
                f"against the fixed cycle."
            )
    print(f"({len(runs)} runs in {time.perf_counter() - t0:.1f} s)")
    return 0


def _num(x: Any, fmt: str = "{:.1f}") -> str:
    return "n/a" if x is None else fmt.format(x)


# -- entry point --------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``v2i`` command and all its subcommands (the CLI reference is generated from it)."""
    from . import __version__

    parser = _Parser(prog="v2i", description="Traffic-light control driven by V2I communication.")
    parser.add_argument("--version", action="version", version=f"v2i {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    run = sub.add_parser("run", help="run one scenario and print its indicators")
    add_run_options(run)
    run.add_argument(
        "--grid",
        dest="grid_size",
        metavar="ROWSxCOLS",
        help="a Manhattan grid of that size (implies --scenario grid; default 4x4, the paper's)",
    )
    run.add_argument("--trace", metavar="PATH.jsonl", help="write signal changes (and elections) as JSON lines")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.set_defaults(func=cmd_run)

    from .config import DEFAULTS
    from .scenarios.single_junction import DEFAULT_DEMAND

    demo = sub.add_parser("demo", help="election vs fixed cycle on one junction, a quick comparison")
    demo.add_argument(
        "--demand",
        type=float,
        default=DEFAULT_DEMAND,
        metavar="VEH_PER_H_PER_LANE",
        help="demand per approach, as the single junction's",
    )
    demo.add_argument("--duration", type=float, default=600.0, metavar="S", help="simulated seconds of each run")
    demo.add_argument("--traffic", default=DEFAULTS["traffic"], help="traffic backend")
    demo.add_argument("--comm", default=DEFAULTS["comm"], help="comm backend, as for v2i run")
    demo.add_argument("--seed", type=int, default=0, help="seed of every run")
    demo.set_defaults(func=cmd_demo)

    for module in ("cli_validate", "cli_experiments", "cli_viz"):
        try:
            mod = __import__(f"v2i.{module}", fromlist=["register"])
        except ImportError:
            continue
        mod.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``v2i``: the command's exit status (2 and one ``error:`` line for bad input)."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except CliError as e:
        print(f"error: {_flag_message(str(e))}", file=sys.stderr)
        return 2
    except V2IError as e:
        # ConfigError, UnknownBackend, IncompatibleBackends...: a bad input (2);
        # SimulationError: the run failed (1). One line either way.
        msg = " ".join(str(e).split())
        print(f"error: {_flag_message(msg)}", file=sys.stderr)
        return 2 if _is_input_error(e) else 1
    except RegistryError as e:  # a plug-in failed to load
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        # Ctrl-C can land inside a library's clean-up (a lock released twice in
        # concurrent.futures), which then raises its own error while handling
        # the interrupt: still an interruption, not a crash.
        if _interrupted(e):
            print("error: interrupted", file=sys.stderr)
            return 130
        raise


def _interrupted(e: BaseException) -> bool:
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__context__ or e.__cause__
    return False


def _is_input_error(e: Exception) -> bool:
    from .errors import BackendUnavailable, ConfigError, IncompatibleBackends, UnknownBackend

    return isinstance(e, (ConfigError, UnknownBackend, IncompatibleBackends, BackendUnavailable))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
