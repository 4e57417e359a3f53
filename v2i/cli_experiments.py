"""``v2i sweep``, ``v2i results`` and ``v2i reproduce`` (registered by :mod:`v2i.cli`).

Exit status: 0 when every run is done; 1 when some run failed (the sweep
still ran every other run, and a summary of the failures ends stderr); 2 for
a bad argument, parameter, experiment file or store, reported in one line
before any run starts; 130 when interrupted.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any


def register(subparsers) -> None:
    """Add the ``sweep``, ``results`` and ``reproduce`` subcommands to ``v2i``'s parser."""
    from .cli import add_run_options

    sweep = subparsers.add_parser(
        "sweep",
        help="run a grid of parameters x seeds into a SQLite store",
        description="Run an experiment (a TOML file, or the flags) on all cores or a Dask cluster. "
        "Finished runs are kept in the store; running the same command again runs only the missing ones.",
    )
    sweep.add_argument("experiment", nargs="?", metavar="EXPERIMENT.toml", help="experiment file (see examples/)")
    add_run_options(sweep)
    # None marks "not given", so that a flag overrides the TOML file only when present.
    sweep.set_defaults(scenario=None, traffic=None, comm=None, protocol=None, controller=None, seed=None)
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a grid axis (repeatable): a run setting (penetration, equipped_junctions, demand, "
        "controller...) or a V2IParams field",
    )
    sweep.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds per configuration: --seed, --seed+1, ... (default 1, or the file's)",
    )
    sweep.add_argument("--name", default=None, help="experiment name stored with the rows")
    _executor_options(sweep)
    sweep.add_argument("--store", default=None, metavar="PATH", help="SQLite store (default: <experiment name>.sqlite)")
    sweep.add_argument(
        "--no-retry-failed",
        dest="retry_failed",
        action="store_false",
        help="leave runs the store holds as failed alone (default: run them again)",
    )
    sweep.add_argument(
        "--runner",
        default=None,
        metavar="MODULE:FUNCTION",
        help="run each configuration with this function (RunConfig -> Result or dict) instead of "
        "v2i.resolve.run_config, e.g. to add indicators; it must be importable by the workers",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress output")
    sweep.set_defaults(func=cmd_sweep)

    results = subparsers.add_parser("results", help="read a sweep's store back (table or CSV)")
    results.add_argument("store", metavar="DB", help="SQLite store written by v2i sweep / v2i reproduce")
    fmt = results.add_mutually_exclusive_group()
    fmt.add_argument(
        "--table",
        dest="format",
        action="store_const",
        const="table",
        help="one line per configuration, mean ± std of the main indicators (default)",
    )
    fmt.add_argument(
        "--csv",
        dest="format",
        action="store_const",
        const="csv",
        help="one row per run: parameters, then every key of 'v2i run --json'",
    )
    fmt.add_argument(
        "--paper",
        dest="format",
        action="store_const",
        const="paper",
        help="paper-layout tables (rows x columns, paired change against column value 0)",
    )
    results.add_argument("--status", choices=("done", "failed", "all"), default="all")
    results.add_argument("--rows", default="equipped_junctions", help="row axis of --paper")
    results.add_argument("--cols", default="penetration", help="column axis of --paper")
    results.add_argument(
        "--indicators", default="ended,running,mean_travel_time", help="comma-separated indicators of --table / --paper"
    )
    results.add_argument("--test", choices=("wilcoxon", "t"), default="wilcoxon", help="paired test of --paper")
    results.add_argument("--out", default=None, metavar="PATH", help="write to a file instead of stdout")
    results.set_defaults(func=cmd_results, format="table")

    rep = subparsers.add_parser("reproduce", help="the paper's experiments: tables, figures, store, manifest")
    rep.add_argument(
        "which",
        choices=("junction", "grid"),
        help="junction: the single-junction surfaces; grid: the Manhattan grid tables (docs/scenarios.md)",
    )
    rep.add_argument(
        "--traffic",
        default="sumo",
        help="traffic backend (default sumo, as in the paper; ca is fast); a comma-separated list (ca,sumo) runs the ladder",
    )
    rep.add_argument(
        "--comm",
        default="statistical",
        help="comm backend: ideal, statistical, event; a comma-separated list runs the ladder (docs/conclusions.md)",
    )
    rep.add_argument(
        "--variant",
        default=None,
        metavar="READING=VALUE[+...]",
        help="a reading of the election for every run (docs/model.md, 'Readings of the algorithm')",
    )
    rep.add_argument(
        "--variants",
        default=None,
        metavar="V,V,...",
        help="the ladder over readings: comma-separated variants, 'default' for today's (docs/conclusions.md)",
    )
    rep.add_argument(
        "--preset",
        default=None,
        metavar="NAME",
        help="a named set of traffic-backend settings for every run: paper2016, SUMO's defaults of "
        "the paper's era (docs/backends.md, 'The paper's baseline')",
    )
    rep.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds per configuration (default 3 for junction, 20 for grid)",
    )
    _executor_options(rep)
    rep.add_argument("--out", default=None, metavar="DIR", help="output folder (default reproduce-<which>)")
    rep.add_argument("--quick", action="store_true", help="a small version (seconds, for tests and a first look)")
    rep.add_argument("--quiet", action="store_true", help="no progress output")
    rep.set_defaults(func=cmd_reproduce)


def _executor_options(p: argparse.ArgumentParser) -> None:
    ex = p.add_mutually_exclusive_group()
    ex.add_argument(
        "--workers", type=int, default=None, metavar="N", help="local worker processes (default: the number of cores)"
    )
    ex.add_argument("--sequential", action="store_true", help="run in this process, one run after the other")
    p.add_argument(
        "--dask",
        default=None,
        metavar="ADDR|local",
        help="run on Dask: 'local' starts a LocalCluster (of --workers processes), "
        "tcp://host:8786 uses a running scheduler (needs v2i[dask])",
    )


def _executor_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    from .cli import CliError

    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers must be an integer >= 1, got {args.workers}")
    if args.dask is not None and args.sequential:
        raise CliError("--sequential and --dask exclude each other")
    return {"workers": args.workers, "dask": args.dask, "executor": "sequential" if args.sequential else None}


# -- sweep ----------------------------------------------------------------------------


def experiment_from_args(args: argparse.Namespace):
    """The Experiment of ``v2i sweep``: the TOML file if any, overridden by the flags."""
    import attrs

    from .cli import CliError, parse_equipped, run_params, scenario_of
    from .experiments.spec import Experiment, coerce_value, parse_assignment

    if args.seeds is not None and args.seeds < 1:
        raise CliError(f"--seeds must be an integer >= 1, got {args.seeds}")
    if args.experiment:
        exp = Experiment.from_toml(args.experiment)
    else:
        exp = Experiment(name="sweep")
    overrides: dict[str, Any] = {}
    for name in (
        "scenario",
        "traffic",
        "comm",
        "protocol",
        "controller",
        "source",
        "demand",
        "penetration",
        "duration",
        "step_length",
        "net_file",
        "sumocfg",
        "routes",
        "additional",
        "attack",
        "defence",
        "preset",
    ):
        value = getattr(args, name, None)
        if value is not None:
            overrides[name] = value
    if args.scenario is None and scenario_of(args) is not None:
        # --net implies net, --sumocfg or --routes sumo (with another --scenario the resolver refuses the pair)
        overrides["scenario"] = scenario_of(args)
    eq = parse_equipped(args.equipped_junctions)
    if eq is not None:
        overrides["equipped_junctions"] = eq
    params = dict(exp.base.params)
    given = run_params(args)
    params.update({k: coerce_value(k, val) for k, val in given.items()})
    base = attrs.evolve(exp.base, **overrides, params=params) if (overrides or given) else exp.base
    grid = dict(exp.grid)
    for item in args.grid:
        name, values = parse_assignment(item)
        grid[name] = [coerce_value(name, x) for x in values]
    first = args.seed if args.seed is not None else 0
    if args.seeds is not None:
        seeds = tuple(range(first, first + args.seeds))
    elif args.seed is not None:
        seeds = tuple(s + first for s in exp.seeds)
    else:
        seeds = exp.seeds
    return attrs.evolve(exp, base=base, grid=grid, seeds=seeds, name=args.name or exp.name)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``v2i sweep``: every run of the experiment is checked, then the missing ones run into the store."""
    from .experiments.store import Store
    from .experiments.sweep import run_sweep

    exp = experiment_from_args(args)
    kw = _executor_kwargs(args)
    runs = exp.check()  # every run checked (names, values, scenario) before the store is touched
    path = Path(args.store) if args.store else Path(f"{exp.name}.sqlite")
    with Store(path) as store:
        report = run_sweep(
            exp,
            store,
            progress=False if args.quiet else None,
            retry_failed=args.retry_failed,
            runner=_load_runner(args.runner),
            **kw,
        )
        recs = [r for r in store.records() if r["config_key"] in {c.key() for c in runs}]
        _print_summary(recs, store.param_names())
    print(
        f"store: {path} ({report.skipped + report.done} of {report.total} runs done, {report.failed} failed, "
        f"{report.wall_time_s:.1f} s on {report.executor.get('executor')})"
    )
    if report.failed:
        print(f"error: {report.summary()}", file=sys.stderr)
        return 1
    return 0


def _load_runner(spec: str | None):
    """``MODULE:FUNCTION`` -> the function (None: the default runner)."""
    if spec is None:
        return None
    import importlib

    from .cli import CliError

    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise CliError(f"--runner expects MODULE:FUNCTION, got {spec!r}")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise CliError(f"--runner {spec}: {e}") from None
    if not callable(fn):
        raise CliError(f"--runner {spec}: not a function")
    return fn


def _print_summary(records, params) -> None:
    from .experiments import tables

    print(tables.summary_table(records, params=params))


# -- results --------------------------------------------------------------------------


def cmd_results(args: argparse.Namespace) -> int:
    """``v2i results``: a store read back as a summary table, the paired tables of the paper, or CSV."""
    from .experiments import tables
    from .experiments.store import Store

    from .resolve import check_output_path

    path = Path(args.store)
    if args.out:
        check_output_path(args.out, "--out")
    check_readable_store(path)
    with Store(path) as store:
        recs = store.records(status=None if args.status == "all" else args.status)
        params = store.param_names()
        cols = store.columns(recs)
    indicators = [s.strip() for s in args.indicators.split(",") if s.strip()]
    _check_indicators(indicators, cols)
    out = open(args.out, "w", newline="", encoding="utf-8") if args.out else sys.stdout
    try:
        if args.format == "csv":
            w = csv.DictWriter(out, fieldnames=cols, lineterminator="\n")
            w.writeheader()
            for r in recs:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
        elif args.format == "paper":
            tabs = [
                tables.paired_table(
                    recs, ind, rows=args.rows.replace("-", "_"), cols=args.cols.replace("-", "_"), test=args.test
                )
                for ind in indicators
            ]
            out.write(tables.tables_markdown(tabs) + "\n")
        else:
            out.write(tables.summary_table(recs, indicators, params=params) + "\n")
            n_failed = sum(r["status"] == "failed" for r in recs)
            out.write(f"\n{len(recs)} runs ({len(recs) - n_failed} done, {n_failed} failed) in {path}\n")
    except BrokenPipeError:
        # `v2i results DB --csv | head`: the reader left; not an error of ours.
        sys.stderr.close()
        return 0
    finally:
        if out is not sys.stdout:
            out.close()
    return 0


def check_readable_store(path: Path) -> None:
    """Refuse, without writing anything, a file that is not a v2i store: a command that reads must never write.

    Opening a file as a :class:`~v2i.experiments.store.Store` creates the
    schema in an empty file; ``v2i results`` must leave any file it is
    given as it was, so it checks the file read-only first.
    """
    import sqlite3

    from .errors import ConfigError

    if path.is_dir():
        raise ConfigError(f"store {str(path)!r} is a folder, not a file")
    if not path.is_file():
        raise ConfigError(f"no store at {str(path)!r}")
    with open(path, "rb") as f:
        head = f.read(16)
    if head != b"SQLite format 3\x00":
        what = "an empty file" if not head else "not a SQLite file"
        raise ConfigError(f"store {str(path)!r} is {what}, not a v2i result store")
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            db.close()
    except sqlite3.DatabaseError as e:
        raise ConfigError(f"store {str(path)!r} is not a usable SQLite database ({e})") from e
    if "meta" not in tables or "runs" not in tables:
        raise ConfigError(
            f"store {str(path)!r} is a SQLite file but not a v2i result store "
            f"(tables: {', '.join(sorted(tables)) or 'none'})"
        )


def _check_indicators(indicators: list[str], columns: list[str]) -> None:
    from .errors import ConfigError
    from .experiments.store import INDICATOR_COLUMNS
    from .result import CONTRACT_KEYS
    from .validate import did_you_mean

    valid = list(dict.fromkeys([*INDICATOR_COLUMNS, *CONTRACT_KEYS, *columns]))
    if not indicators:
        raise ConfigError("--indicators is empty: give comma-separated indicator names, e.g. mean_travel_time")
    for name in indicators:
        if name not in valid:
            raise ConfigError(
                f"--indicators: unknown indicator {name!r} (valid: {', '.join(INDICATOR_COLUMNS)})"
                f"{did_you_mean(name, valid)}"
            )


# -- reproduce ------------------------------------------------------------------------


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``v2i reproduce junction|grid``: the paper's sweep, its tables and its surfaces."""
    from .cli import CliError
    from .experiments.reproduce import reproduce
    from .resolve import variant_params

    if args.seeds is not None and args.seeds < 1:
        raise CliError(f"--seeds must be an integer >= 1, got {args.seeds}")
    kw = _executor_kwargs(args)
    axes = [a for a, text in (("comm", args.comm), ("traffic", args.traffic)) if "," in text]
    if args.variants is not None:
        axes.append("variant")
    if len(axes) > 1:
        raise CliError(f"reproduce varies one thing at a time: got lists for {' and '.join(axes)}")
    if axes:
        return _ladder(args, axes[0], kw)
    rep = reproduce(
        args.which,
        traffic=args.traffic,
        comm=args.comm,
        seeds=args.seeds,
        out=args.out,
        quick=args.quick,
        progress=False if args.quiet else None,
        echo=sys.stdout,
        command=["v2i", *sys.argv[1:]],
        params=variant_params(args.variant),
        preset=args.preset,
        **kw,
    )
    if rep.sweep.failed:
        print(f"error: {rep.sweep.summary()}", file=sys.stderr)
        return 1
    return 0


def _ladder(args: argparse.Namespace, axis: str, kw: dict[str, Any]) -> int:
    """``v2i reproduce`` with a list on one axis: the ladder report (docs/conclusions.md)."""
    from .experiments.ladder import ladder

    values = {"comm": args.comm, "traffic": args.traffic, "variant": args.variants}[axis]
    lad = ladder(
        args.which,
        axis,
        values,
        traffic=args.traffic,
        comm=args.comm,
        variant=args.variant,
        preset=args.preset,
        seeds=args.seeds,
        out=args.out,
        quick=args.quick,
        progress=False if args.quiet else None,
        echo=sys.stdout,
        command=["v2i", *sys.argv[1:]],
        **kw,
    )
    failed = [r.sweep.summary() for r in lad.reproductions.values() if r.sweep.failed]
    if failed:
        print(f"error: {'; '.join(failed)}", file=sys.stderr)
        return 1
    return 0
