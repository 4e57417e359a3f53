"""The paper's two experiments (docs/scenarios.md) as :class:`Experiment` specs, and ``v2i reproduce``.

:func:`reproduce` runs one of them into a folder::

    DIR/results.sqlite     every run (resumable: rerun the command to finish it)
    DIR/tables.md          the paper-format tables (also printed)
    DIR/tables.tex         the same in LaTeX
    DIR/tables.csv         every statistic of every cell (long format)
    DIR/figures/*.png|pdf  surfaces and heat maps (junction), bar charts (grid)
    DIR/manifest.json      what ran, where, with which versions, and a hash of each file

``junction``, the single junction: demand 100..1200 veh/h/lane (step 100) x penetration
0..100 % (step 10 %), 600 s, traffic step 1 s. The demand is inserted at
constant headways, so the seed only draws which vehicles are equipped (and
the radio); a few seeds are enough (default 3).

``grid``, the Manhattan grid: equipped-junction ratio 25, 50, 100 % x penetration 20,
50, 80 %, plus the baseline, the open-loop fixed cycle (penetration 0): 10
configurations x 20 seeds x 1800 s. The baseline does not depend on which
junctions carry an RSU, so it is run once per seed and is the paired
reference of every row.

``quick=True`` keeps the layout but shrinks everything (2 demands x 3
penetrations, 1 seed, 120 s for the junction; 2 ratios x 1 penetration +
baseline, 2 seeds, 240 s for the grid), for tests and a first look.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import attrs

from ..config import RunConfig
from ..convert import json_default
from ..errors import ConfigError
from . import figures, tables
from .progress import Progress
from .spec import Experiment
from .store import Store
from .sweep import SweepReport, provenance, run_sweep

WHICH = ("junction", "grid")

#: Indicators tabulated per experiment.
JUNCTION_TABLES = figures.JUNCTION_INDICATORS
GRID_TABLES = ("ended", "running", "mean_travel_time")


def junction_experiment(
    *,
    traffic: str = "sumo",
    comm: str = "statistical",
    seeds: int = 3,
    quick: bool = False,
    params: Mapping[str, Any] | None = None,
    preset: str | None = None,
) -> Experiment:
    """The single junction's surfaces over demand x penetration (``params``: overrides of every run; ``preset``: v2i.presets)."""
    if quick:
        demands, pens, duration = (300.0, 900.0), (0.0, 0.5, 1.0), 120.0
    else:
        demands = tuple(float(d) for d in range(100, 1201, 100))
        pens = tuple(round(0.1 * k, 1) for k in range(11))
        duration = 600.0
    return Experiment(
        name="paper-junction" + ("-quick" if quick else ""),
        base=RunConfig(
            scenario="single-junction",
            traffic=traffic,
            comm=comm,
            controller="election",
            duration=duration,
            step_length=1.0,
            params=params,
            preset=preset,
        ),
        grid={"demand": demands, "penetration": pens},
        seeds=seeds,
    )


def grid_experiment(
    *,
    traffic: str = "sumo",
    comm: str = "statistical",
    seeds: int = 20,
    quick: bool = False,
    params: Mapping[str, Any] | None = None,
    preset: str | None = None,
) -> Experiment:
    """The Manhattan grid, equipped-junction ratio x penetration, with the fixed-cycle baseline (``params``: overrides; ``preset``: v2i.presets)."""
    if quick:
        ratios, pens, duration = (0.5, 1.0), (0.5,), 240.0
    else:
        ratios, pens, duration = (0.25, 0.5, 1.0), (0.2, 0.5, 0.8), 1800.0
    return Experiment(
        name="paper-grid" + ("-quick" if quick else ""),
        base=RunConfig(
            scenario="grid",
            traffic=traffic,
            comm=comm,
            controller="election",
            duration=duration,
            step_length=1.0,
            params=params,
            preset=preset,
        ),
        grid={"equipped_junctions": ratios, "penetration": pens},
        # The baseline of every row: the open-loop fixed cycle (same 90 s
        # cycle), penetration 0; its equipped ratio is irrelevant, so it runs once.
        include=[{"penetration": 0.0, "controller": "fixed", "equipped_junctions": 1.0}],
        seeds=seeds,
    )


def experiment(which: str, **kw: Any) -> Experiment:
    """The :class:`~v2i.experiments.Experiment` of ``v2i reproduce which`` (``junction`` or ``grid``), with ``kw`` passed on."""
    if which == "junction":
        return junction_experiment(**kw)
    if which == "grid":
        return grid_experiment(**kw)
    raise ConfigError(f"reproduce expects one of {', '.join(WHICH)}, got {which!r}")


@attrs.frozen(kw_only=True)
class Reproduction:
    """What :func:`reproduce` wrote."""

    out: Path
    experiment: Experiment
    sweep: SweepReport
    tables: tuple[tables.PairedTable, ...]
    markdown: str
    files: tuple[Path, ...]


def make_tables(which: str, records: Sequence[dict], test: str = "wilcoxon") -> list[tables.PairedTable]:
    """The paper-format tables of a reproduction from its records."""
    out = []
    if which == "grid":
        for ind in GRID_TABLES:
            out.append(tables.paired_table(records, ind, rows="equipped_junctions", cols="penetration", test=test))
    else:
        for ind in JUNCTION_TABLES:
            if any(r.get(ind) is not None for r in records if r.get("status") == "done"):
                out.append(tables.paired_table(records, ind, rows="demand", cols="penetration", test=test))
    return out


#: Seeds per configuration when ``seeds`` is None: (full, quick).
DEFAULT_SEEDS = {"junction": (3, 1), "grid": (20, 2)}
#: Headings of the tables and of the manifest.
TITLES = {"junction": "single junction", "grid": "Manhattan grid"}


def reproduce(
    which: str,
    *,
    traffic: str = "sumo",
    comm: str = "statistical",
    seeds: int | None = None,
    workers: int | None = None,
    dask: str | None = None,
    executor: Any = None,
    out: str | Path | None = None,
    quick: bool = False,
    progress: Progress | bool | None = None,
    echo: TextIO | None = None,
    command: Sequence[str] | None = None,
    params: Mapping[str, Any] | None = None,
    preset: str | None = None,
) -> Reproduction:
    """Run one of the paper's experiments into ``out``: the store, tables, figures and manifest.

    Parameters
    ----------
    which : {"junction", "grid"}
    traffic, comm : str
        Backends (registry names).
    seeds : int or None
        Seeds per configuration (None: 3 for the junction, 20 for the grid;
        1 and 2 with ``quick``).
    workers, dask, executor
        As for :func:`~v2i.experiments.sweep.run_sweep`.
    out : path or None
        Output folder (None: ``reproduce-<which>`` in the current folder).
        An existing folder with a store is resumed.
    quick : bool
        The small version (tests, a first look).
    echo : file or None
        Where to print the tables (None: nowhere).
    command : sequence of str or None
        The command line recorded in the manifest (None: ``sys.argv``).
    params : mapping or None
        Parameter overrides of every run (e.g. a reading of the election:
        ``{"priority_clock": "restart"}``).
    preset : str or None
        A named set of traffic-backend settings for every run
        (:mod:`v2i.presets`, ``"paper2016"``; docs/backends.md).
    """
    if which not in WHICH:
        raise ConfigError(f"reproduce expects one of {', '.join(WHICH)}, got {which!r}")
    if seeds is None:
        full, small = DEFAULT_SEEDS[which]
        seeds = small if quick else full
    exp = experiment(which, traffic=traffic, comm=comm, seeds=seeds, quick=quick, params=params, preset=preset)
    exp.check()  # every run checked before the folder is touched
    out = Path(out) if out is not None else Path(f"reproduce-{which}")
    out.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    t0 = time.perf_counter()
    report, records = _run_into_store(
        exp, out / "results.sqlite", executor=executor, workers=workers, dask=dask, progress=progress
    )
    wall = time.perf_counter() - t0
    done = [r for r in records if r["status"] == "done"]
    title = (
        f"{TITLES[which]} ({which}), traffic {traffic}, comm {comm}, "
        f"{len(exp.seeds)} seed(s){', quick' if quick else ''}"
        + "".join(f", {k}={val}" for k, val in sorted((params or {}).items()))
        + (f", preset {preset}" if preset else "")
    )
    tabs, md, written = _write_tables_and_figures(which, done, out, title)
    manifest = {
        "experiment": exp.to_dict(),
        "which": which,
        "quick": quick,
        "traffic": traffic,
        "comm": comm,
        "params": dict(params or {}),
        "preset": preset,
        "seeds": list(exp.seeds),
        "command": list(command) if command is not None else sys.argv,
        "started_at": started,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "wall_time_s": wall,
        "runs": {
            "total": report.total,
            "done": len(done),
            "failed": len(records) - len(done),
            "run_now": report.done + report.failed,
            "skipped": report.skipped,
        },
        "failures": [{"run": c.to_dict(), "error": e} for c, e in report.failures],
        "executor": dict(report.executor),
        "provenance": provenance(),
        "files": {str(p.relative_to(out)): _sha256(p) for p in [out / "results.sqlite", *written]},
    }
    (out / "manifest.json").write_text(
        json.dumps(manifest, indent=2, sort_keys=True, default=json_default) + "\n", encoding="utf-8"
    )
    written.append(out / "manifest.json")
    if echo is not None:
        echo.write(md + "\n")
        echo.write(
            f"wrote {len(written) + 1} files into {out} ({report.done + report.failed} runs now, "
            f"{report.skipped} from an earlier call, {wall:.1f} s)\n"
        )
        echo.flush()
    return Reproduction(
        out=out, experiment=exp, sweep=report, tables=tuple(tabs), markdown=md, files=(out / "results.sqlite", *written)
    )


def _run_into_store(exp: Experiment, path: Path, **sweep_options: Any) -> tuple[SweepReport, list[dict]]:
    """Run what the store at ``path`` lacks of ``exp``; return the report and this experiment's records.

    The store may hold runs of other experiments (a folder reused with other
    options): only the configurations and seeds of ``exp`` are returned.
    """
    with Store(path) as store:
        report = run_sweep(exp, store, **sweep_options)
        records = store.records()
    keys = {c.key() for c in exp.configs()}
    # Seeds beyond the experiment's (a folder run earlier with more) are left out too.
    seeds = set(exp.seeds)
    return report, [r for r in records if r["config_key"] in keys and r["seed"] in seeds]


def _write_tables_and_figures(
    which: str, done: list[dict], out: Path, title: str
) -> tuple[list[tables.PairedTable], str, list[Path]]:
    """Tables (Markdown, LaTeX, CSV) and figures of the finished runs; (tables, Markdown, files written)."""
    if not done:
        return [], f"# {title}\n\nno run finished: no table.\n", []
    tabs = make_tables(which, done)
    md = tables.tables_markdown(tabs, title=title)
    written: list[Path] = []
    for name, text in (
        ("tables.md", md),
        ("tables.tex", tables.tables_latex(tabs)),
        ("tables.csv", tables.tables_csv(tabs)),
    ):
        (out / name).write_text(text, encoding="utf-8")
        written.append(out / name)
    fig_dir = out / "figures"
    if which == "junction":
        written += figures.surfaces(done, fig_dir)
    else:
        written += figures.grid_bars(tabs, fig_dir)
    return tabs, md, written


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
