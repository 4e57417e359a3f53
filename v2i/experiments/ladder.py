"""The ladder: one of the paper's experiments on several radio models, traffic backends or readings.

``v2i reproduce junction|grid --comm ideal,statistical,event`` (or
``--traffic ca,sumo``, or ``--variants default,priority_clock=restart``)
runs :func:`~v2i.experiments.reproduce.reproduce` once per value, on the
same seeds, each into its own folder, and writes one Markdown report::

    DIR/<axis>-<value>/...   each reproduction (store, tables, figures, manifest; resumable)
    DIR/ladder.md            the tables side by side and the conclusions that change

A *conclusion* of a cell is the sign of its paired change against the
baseline and whether that change is significant at 5 % (the paired test of
:mod:`v2i.experiments.tables`: Wilcoxon signed-rank by default). A cell is
listed under "Conclusions that change" when the sign or the significance
differs between two values of the axis (docs/conclusions.md).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import attrs

from ..errors import ConfigError
from ..markdown import markdown_table
from ..resolve import variant_params
from . import tables
from .reproduce import TITLES, WHICH, Reproduction, reproduce

#: What a ladder can vary: the radio model, the traffic backend, the election's readings.
AXES = ("comm", "traffic", "variant")
#: Significance level of a conclusion.
ALPHA = 0.05
_AXIS_TITLES = {"comm": "radio model", "traffic": "traffic backend", "variant": "reading"}


@attrs.frozen(kw_only=True)
class Conclusion:
    """What one cell says against its baseline.

    Attributes
    ----------
    sign : int
        -1, 0 or +1: sign of the mean paired change (0 when there is none).
    significant : bool
        The paired test's p-value is below :data:`ALPHA`.
    change : float
        %, mean paired change (nan where undefined).
    p_value : float
    """

    sign: int
    significant: bool
    change: float
    p_value: float

    def text(self) -> str:
        """``+4.2 % (p=0.001)``, the cell's change and p-value."""
        if math.isnan(self.change):
            return "n/a"
        p = "n/a" if math.isnan(self.p_value) else f"{self.p_value:.3g}"
        star = " *" if self.significant else ""
        return f"{self.change:+.1f} % (p={p}){star}"


def conclusion(cell: tables.Cell | None) -> Conclusion | None:
    """The conclusion of a non-baseline cell (None for a baseline or a missing cell)."""
    if cell is None or cell.is_baseline or not cell.change_n:
        return None
    ch = cell.change_mean
    sign = 0 if math.isnan(ch) or ch == 0 else (1 if ch > 0 else -1)
    p = cell.p_value
    return Conclusion(sign=sign, significant=(not math.isnan(p)) and p < ALPHA, change=ch, p_value=p)


@attrs.frozen(kw_only=True)
class Flip:
    """A cell whose conclusion differs between values of the axis.

    Attributes
    ----------
    indicator : str
    row, col : Any
        The cell (row and column values of the experiment's tables).
    conclusions : dict
        Axis value -> :class:`Conclusion` (None where that value has no such cell).
    what : str
        ``"sign"`` (the change has opposite signs) or ``"significance"``
        (the same sign, significant under some values only).
    """

    indicator: str
    row: Any
    col: Any
    conclusions: Mapping[str, Conclusion | None]
    what: str


def flips(by_value: Mapping[str, Sequence[tables.PairedTable]]) -> list[Flip]:
    """Every cell whose conclusion changes between the values (tables of the same experiment).

    Parameters
    ----------
    by_value : mapping
        Axis value -> the reproduction's tables (one per indicator).

    Returns
    -------
    list of Flip
        In the order indicator, row, column.
    """
    names = list(by_value)
    per = {name: {t.indicator: t for t in tabs} for name, tabs in by_value.items()}
    indicators = [i for i in dict.fromkeys(t.indicator for tabs in by_value.values() for t in tabs)]
    out: list[Flip] = []
    for ind in indicators:
        present = [per[n][ind] for n in names if ind in per[n]]
        rows = list(dict.fromkeys(r for t in present for r in t.row_values))
        cols = list(dict.fromkeys(c for t in present for c in t.col_values))
        for r in rows:
            for c in cols:
                cons = {n: conclusion(per[n][ind].cell(r, c)) if ind in per[n] else None for n in names}
                known = [x for x in cons.values() if x is not None]
                if len(known) < 2:
                    continue
                signs = {x.sign for x in known if x.sign != 0}
                if len(signs) > 1:
                    what = "sign"
                elif len({x.significant for x in known}) > 1:
                    what = "significance"
                else:
                    continue
                out.append(Flip(indicator=ind, row=r, col=c, conclusions=cons, what=what))
    return out


def side_by_side(indicator: str, by_value: Mapping[str, Sequence[tables.PairedTable]]) -> str:
    """One indicator's cells, one line per cell and one column per axis value (Markdown)."""
    tabs = {n: next((t for t in ts if t.indicator == indicator), None) for n, ts in by_value.items()}
    present = [t for t in tabs.values() if t is not None]
    if not present:
        return ""
    first = present[0]
    rows = list(dict.fromkeys(r for t in present for r in t.row_values))
    cols = list(dict.fromkeys(c for t in present for c in t.col_values))
    head = [tables._axis(first.rows), tables._axis(first.cols), *tabs]
    lines = []
    for r in rows:
        for c in cols:
            texts = [_cell_text(t.cell(r, c) if t is not None else None) for t in tabs.values()]
            if all(x == "n/a" for x in texts):
                continue
            lines.append([tables._value(first.rows, r), tables._value(first.cols, c), *texts])
    return "\n".join([f"**{first.label}**", "", markdown_table(head, lines, align="ll" + "r" * len(tabs))])


def _cell_text(cell: tables.Cell | None) -> str:
    if cell is None or cell.n == 0:
        return "n/a"
    text = tables._num(cell.mean)
    con = conclusion(cell)
    if con is not None and not math.isnan(con.change):
        text += f" ({con.change:+.1f} %{', p=' + format(con.p_value, '.2g') if not math.isnan(con.p_value) else ''})"
    return text


def report_markdown(which: str, axis: str, by_value: Mapping[str, Sequence[tables.PairedTable]], title: str) -> str:
    """The ladder's report: tables side by side, then the cells whose conclusion changes."""
    indicators = list(dict.fromkeys(t.indicator for ts in by_value.values() for t in ts))
    first = next((t for ts in by_value.values() for t in ts), None)
    base = (
        f"{tables._axis(first.cols)} {tables._value(first.cols, first.baseline)} of the same seed"
        if first is not None
        else "the baseline"
    )
    out = [
        f"# {title}",
        "",
        f"Each cell: the mean over the seeds and, in brackets, the mean paired change against {base} "
        f"with the p-value of the paired test ({tables._test_name(first.test) if first else 'Wilcoxon'}). "
        f"Columns: the {_AXIS_TITLES[axis]}s, on the same seeds.",
        "",
    ]
    for ind in indicators:
        out += [side_by_side(ind, by_value), ""]
    found = flips(by_value)
    out += ["## Conclusions that change", ""]
    if first is not None and first.test == "wilcoxon" and first.n_seeds < 6:
        out += [
            f"With {first.n_seeds} seed(s) the Wilcoxon signed-rank test cannot reach p < 0.05 "
            "(6 pairs at least): only changes of sign are found here.",
            "",
        ]
    out += [
        f"Cells where the sign of the change, or its significance at {ALPHA * 100:g} % (marked *), differs "
        f"between {_AXIS_TITLES[axis]}s: {len(found)}.",
        "",
    ]
    if found and first is not None:
        head = ["indicator", tables._axis(first.rows), tables._axis(first.cols), "what changes", *by_value]
        rows = [
            [
                tables.LABELS.get(f.indicator, f.indicator),
                tables._value(first.rows, f.row),
                tables._value(first.cols, f.col),
                f.what,
                *(x.text() if x is not None else "n/a" for x in f.conclusions.values()),
            ]
            for f in found
        ]
        out.append(markdown_table(head, rows, align="llll" + "r" * len(by_value)))
    else:
        out.append("None: every conclusion holds on every value.")
    return "\n".join(out) + "\n"


@attrs.frozen(kw_only=True)
class Ladder:
    """What :func:`ladder` wrote.

    Attributes
    ----------
    out : Path
        The folder.
    axis : str
        ``"comm"``, ``"traffic"`` or ``"variant"``.
    reproductions : dict
        Axis value -> its :class:`~v2i.experiments.reproduce.Reproduction`.
    flips : tuple of Flip
    markdown : str
        The report (also in ``out / "ladder.md"``).
    """

    out: Path
    axis: str
    reproductions: Mapping[str, Reproduction]
    flips: tuple[Flip, ...]
    markdown: str


def parse_values(text: str | Sequence[str], what: str) -> list[str]:
    """``"a,b,c"`` -> ``["a", "b", "c"]`` (at least one, no duplicates)."""
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text)]
    if not items or any(not s for s in items):
        raise ConfigError(f"{what} expects comma-separated names, got {text!r}")
    dup = [s for s in dict.fromkeys(items) if items.count(s) > 1]
    if dup:
        raise ConfigError(f"{what} names {dup[0]!r} twice")
    return items


def folder_name(axis: str, value: str) -> str:
    """The sub-folder of one value: ``comm-event``, ``variant-priority_clock=restart``."""
    return f"{axis}-" + re.sub(r"[^A-Za-z0-9_.=+-]", "_", value)


def ladder(
    which: str,
    axis: str,
    values: str | Sequence[str],
    *,
    traffic: str = "sumo",
    comm: str = "statistical",
    variant: str | None = None,
    seeds: int | None = None,
    out: str | Path | None = None,
    quick: bool = False,
    echo: TextIO | None = None,
    **reproduce_options: Any,
) -> Ladder:
    """Run one of the paper's experiments once per value of ``axis``, on the same seeds, and compare.

    Parameters
    ----------
    which : {"junction", "grid"}
    axis : {"comm", "traffic", "variant"}
        What varies.
    values : str or sequence of str
        The values of ``axis`` (``"ideal,statistical,event"``; for
        ``variant``, readings as :func:`v2i.resolve.variant_params` takes
        them, ``default`` for today's).
    traffic, comm, variant
        The fixed layers (the one named by ``axis`` is ignored).
    seeds, quick
        As for :func:`~v2i.experiments.reproduce.reproduce`.
    out : path or None
        The folder (None: ``ladder-<which>-<axis>``); rerunning resumes every
        reproduction.
    echo : file or None
        Where to print the report.
    **reproduce_options
        Passed to :func:`~v2i.experiments.reproduce.reproduce` (workers,
        dask, executor, progress, command, preset).

    Returns
    -------
    Ladder
    """
    if which not in WHICH:
        raise ConfigError(f"reproduce expects one of {', '.join(WHICH)}, got {which!r}")
    if axis not in AXES:
        raise ConfigError(f"ladder axis must be one of {', '.join(AXES)}, got {axis!r}")
    names = parse_values(values, f"--{axis}s" if axis == "variant" else f"--{axis}")
    runs = []
    for name in names:  # every value checked before anything runs
        kw: dict[str, Any] = {"traffic": traffic, "comm": comm, "params": variant_params(variant)}
        if axis == "variant":
            kw["params"] = variant_params(name)
        else:
            kw[axis] = name
        runs.append((name, kw))
    out = Path(out) if out is not None else Path(f"ladder-{which}-{axis}")
    out.mkdir(parents=True, exist_ok=True)
    reps: dict[str, Reproduction] = {}
    for name, kw in runs:
        reps[name] = reproduce(
            which, seeds=seeds, out=out / folder_name(axis, name), quick=quick, **kw, **reproduce_options
        )
    fixed = {k: v for k, v in (("traffic", traffic), ("comm", comm), ("variant", variant or "default")) if k != axis}
    n_seeds = len(next(iter(reps.values())).experiment.seeds)
    title = (
        f"{TITLES[which]} ({which}) on every {_AXIS_TITLES[axis]}: "
        + ", ".join(f"{k} {v}" for k, v in fixed.items())
        + (f", preset {reproduce_options['preset']}" if reproduce_options.get("preset") else "")
        + f", {n_seeds} seed(s){', quick' if quick else ''}"
    )
    by_value = {name: list(r.tables) for name, r in reps.items()}
    md = report_markdown(which, axis, by_value, title)
    (out / "ladder.md").write_text(md, encoding="utf-8")
    if echo is not None:
        echo.write(md)
        echo.flush()
    return Ladder(out=out, axis=axis, reproductions=reps, flips=tuple(flips(by_value)), markdown=md)
