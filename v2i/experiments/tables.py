"""The paper's tables: one indicator, rows x columns of a grid, paired against a baseline.

Layout (the grid experiment, docs/scenarios.md): rows are the equipped-junction ratio, columns the
penetration rate. Each cell gives the indicator's mean +- standard deviation
over the seeds and the *paired* relative change against the baseline column
(penetration 0) of the same seed, as the mean +- standard deviation of the
per-seed changes in %. Pairing by seed uses the common random numbers of
:mod:`v2i.rng`: a run and its baseline face the same vehicles, so the paired
change is far sharper than the difference of two means.

Every cell also carries the 95 % confidence interval of the mean and of the
mean change (Student t), and the p-value of a paired test of the absolute
differences against zero: Wilcoxon signed-rank (default; no normality
assumed, fine for 20 seeds) or the paired t-test (``test="t"``), both from
:mod:`scipy.stats`.

The baseline of a row is the run with the column value ``baseline`` (0) and
the same row value when the experiment has one; otherwise the one baseline
configuration of the experiment (e.g. the grid experiment's fixed-cycle run, whose
equipped-junction ratio does not matter) serves every row.

Output: :meth:`PairedTable.to_markdown`, :meth:`PairedTable.to_latex` and
:meth:`PairedTable.csv_rows` (one row per cell with every number).
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import attrs
import numpy as np

from ..convert import number_or_none
from ..errors import ConfigError
from ..markdown import markdown_table

#: Labels (with units) of the indicators the tables and figures show.
LABELS = {
    "ended": "Ended vehicles",
    "running": "Running vehicles",
    "inserted": "Inserted vehicles",
    "waiting": "Vehicles waiting to enter",
    "ended_ratio": "Ended / inserted",
    "mean_travel_time": "Mean travel time (s)",
    "mean_travel_time_equipped": "Mean travel time of equipped vehicles (s)",
    "mean_action_interval": "Mean action interval (s)",
    "tcp_delay_mean": "Mean TCP end-to-end delay (s)",
    "rsu_throughput_bps": "RSU throughput (bit/s)",
    "app_data_rate_bps": "Application data sent (bit/s)",
    "messages_sent": "Messages sent",
    "messages_delivered": "Messages delivered",
}

#: Axis labels.
AXIS_LABELS = {
    "penetration": "penetration",
    "equipped_junctions": "equipped junctions",
    "demand": "demand (veh/h/lane)",
}

_PERCENT_AXES = ("penetration", "equipped_junctions")


@attrs.frozen(kw_only=True)
class Cell:
    """Statistics of one (row, column) of a paired table.

    Attributes
    ----------
    n : int
        Seeds with a value (indicators that do not apply are left out).
    mean, std, ci_low, ci_high : float
        Over those seeds (std with ddof=1; CI: 95 %, Student t). nan when undefined.
    change_n : int
        Seeds paired with a baseline whose value is non-zero.
    change_mean, change_std, change_ci_low, change_ci_high : float
        %, of the per-seed relative change ``100 (x - x_base) / x_base``.
    p_value : float
        Paired test of ``x - x_base`` against 0 (nan with fewer than 2 pairs).
    is_baseline : bool
        The cell is (made of) the baseline runs themselves.
    """

    n: int
    mean: float
    std: float
    ci_low: float
    ci_high: float
    change_n: int = 0
    change_mean: float = math.nan
    change_std: float = math.nan
    change_ci_low: float = math.nan
    change_ci_high: float = math.nan
    p_value: float = math.nan
    is_baseline: bool = False


def describe(values: Sequence[float]) -> tuple[int, float, float, float, float]:
    """(n, mean, std, ci_low, ci_high) of ``values`` (95 % Student-t interval)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and not math.isnan(v)], float)
    n = int(x.size)
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    mean = float(x.mean())
    if n == 1:
        return 1, mean, math.nan, math.nan, math.nan
    std = float(x.std(ddof=1))
    if std == 0.0:
        return n, mean, 0.0, mean, mean
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return n, mean, std, mean - half, mean + half


def paired_test(x: Sequence[float], base: Sequence[float], test: str = "wilcoxon") -> float:
    """p-value of a paired test that ``x - base`` is centred on 0.

    Parameters
    ----------
    test : {"wilcoxon", "t"}
        Wilcoxon signed-rank (:func:`scipy.stats.wilcoxon`) or paired t
        (:func:`scipy.stats.ttest_rel`).
    """
    from scipy import stats

    x, base = np.asarray(x, float), np.asarray(base, float)
    d = x - base
    if d.size < 2:
        return math.nan
    if np.all(d == 0):
        return 1.0  # identical pairs: no evidence of any difference
    if test == "wilcoxon":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy warns on ties/zeros; the p-value stays valid
            return float(stats.wilcoxon(x, base).pvalue)
    if test == "t":
        if np.all(d == d[0]):
            return 0.0  # a constant non-zero shift: t is infinite
        return float(stats.ttest_rel(x, base).pvalue)
    raise ConfigError(f"test must be 'wilcoxon' or 't', got {test!r}")


@attrs.frozen(kw_only=True)
class PairedTable:
    """One indicator over rows x columns, with the paired change against the baseline column."""

    indicator: str
    rows: str
    cols: str
    row_values: tuple[Any, ...]
    col_values: tuple[Any, ...]
    cells: Mapping[tuple[Any, Any], Cell]
    baseline: Any
    test: str
    n_seeds: int

    @property
    def label(self) -> str:
        """The indicator's label for titles (its name if it has none)."""
        return LABELS.get(self.indicator, self.indicator)

    def cell(self, row: Any, col: Any) -> Cell | None:
        """The cell at (``row``, ``col``), or None if no run gave it."""
        return self.cells.get((row, col))

    # -- text forms --------------------------------------------------------------
    def caption(self) -> str:
        """The caption: what a cell shows, the baseline, the confidence interval and the test."""
        test = "Wilcoxon signed-rank" if self.test == "wilcoxon" else "paired t-test"
        return (
            f"{self.label}: mean ± std over {self.n_seeds} seed{'s' if self.n_seeds != 1 else ''}; in brackets the change against "
            f"{_axis(self.cols)} {_value(self.cols, self.baseline)} of the same seed, mean ± std of the "
            f"per-seed change (%). 95 % CI of that change and {test} p-value below."
        )

    def to_markdown(self) -> str:
        """The table as Markdown, with its caption."""
        head = [f"{_axis(self.rows)} \\ {_axis(self.cols)}", *(_value(self.cols, c) for c in self.col_values)]
        align = "l" + "r" * len(self.col_values)

        def table(text_of) -> str:
            rows = [
                [_value(self.rows, r), *(text_of(self.cell(r, c)) for c in self.col_values)] for r in self.row_values
            ]
            return markdown_table(head, rows, align=align)

        return "\n".join(
            [
                f"**{self.label}**",
                "",
                table(self._main_text),
                "",
                f"95 % CI of the change (%) and p-value ({_test_name(self.test)})",
                "",
                table(self._ci_text),
                "",
                f"_{self.caption()}_",
            ]
        )

    def to_latex(self) -> str:
        """The table as a LaTeX ``table`` environment, with its caption and label."""
        spec = "l" + "r" * len(self.col_values)
        cols = [_value(self.cols, c).replace("%", r"\%") for c in self.col_values]
        out = [
            r"\begin{table}[htbp]",
            r"\centering",
            rf"\caption{{{_tex(self.caption())}}}",
            rf"\label{{tab:{self.indicator}}}",
            rf"\begin{{tabular}}{{{spec}}}",
            r"\hline",
            " & ".join([_tex(f"{_axis(self.rows)} \\ {_axis(self.cols)}"), *cols]) + r" \\",
            r"\hline",
        ]
        for r in self.row_values:
            main, ci = [], []
            for c in self.col_values:
                cell = self.cell(r, c)
                main.append(self._main_latex(cell))
                ci.append(self._ci_latex(cell))
            out.append(" & ".join([_value(self.rows, r).replace("%", r"\%"), *main]) + r" \\")
            out.append(" & ".join(["", *ci]) + r" \\")
        out += [r"\hline", r"\end{tabular}", r"\end{table}"]
        return "\n".join(out)

    def csv_rows(self) -> list[dict[str, Any]]:
        """One dict per cell with every statistic (long format)."""
        out = []
        for r in self.row_values:
            for c in self.col_values:
                cell = self.cell(r, c)
                if cell is None:
                    continue
                d = {"indicator": self.indicator, self.rows: r, self.cols: c}
                d.update(attrs.asdict(cell))
                d["test"] = self.test
                out.append(d)
        return out

    # -- cell texts ---------------------------------------------------------------
    def _main_text(self, cell: Cell | None) -> str:
        if cell is None or cell.n == 0:
            return "n/a"
        text = _pm(cell.mean, cell.std, cell.n)
        if not cell.is_baseline and cell.change_n:
            text += f" ({_pm(cell.change_mean, cell.change_std, cell.change_n, signed=True)} %)"
        return text

    def _ci_text(self, cell: Cell | None) -> str:
        if cell is None or cell.is_baseline or not cell.change_n:
            return "—"
        if cell.change_n < 2:
            return "— (one pair: no interval, no test)"
        return f"[{_signed(cell.change_ci_low)}, {_signed(cell.change_ci_high)}] p{_p(cell.p_value)}"

    def _main_latex(self, cell: Cell | None) -> str:
        if cell is None or cell.n == 0:
            return "n/a"
        text = "$" + _pm(cell.mean, cell.std, cell.n).replace("±", r"\pm") + "$"
        if not cell.is_baseline and cell.change_n:
            change = _pm(cell.change_mean, cell.change_std, cell.change_n, signed=True).replace("±", r"\pm")
            text += rf" (${change}$\,\%)"
        return text

    def _ci_latex(self, cell: Cell | None) -> str:
        if cell is None or cell.is_baseline or cell.change_n < 2:
            return ""
        return (
            rf"\footnotesize $[{_signed(cell.change_ci_low)}, {_signed(cell.change_ci_high)}]$\,\%, "
            rf"$p{_p(cell.p_value)}$"
        )


def paired_table(
    records: Iterable[Mapping[str, Any]],
    indicator: str,
    *,
    rows: str = "equipped_junctions",
    cols: str = "penetration",
    baseline: Any = 0.0,
    test: str = "wilcoxon",
) -> PairedTable:
    """Build the paper-layout table of ``indicator`` from flat run records (``Store.records``).

    Only ``done`` records are used.

    Raises
    ------
    ConfigError
        No done run has the indicator, the axes are missing, or the baseline
        is ambiguous (several baseline runs for the same row and seed).
    """
    if test not in ("wilcoxon", "t"):
        raise ConfigError(f"test must be 'wilcoxon' or 't', got {test!r}")
    recs = [r for r in records if r.get("status", "done") == "done"]
    if not recs:
        raise ConfigError("no finished run to tabulate")
    for axis in (rows, cols, indicator):
        if all(axis not in r for r in recs):
            raise ConfigError(f"the runs have no {axis!r} column")
    values = _values_by_cell(recs, indicator, rows, cols)
    base_key = _key(baseline)
    row_values = tuple(sorted({k[0] for k in values if k[1] != base_key} or {k[0] for k in values}, key=_order))
    col_values = tuple(sorted({k[1] for k in values}, key=_order))
    cells: dict[tuple[Any, Any], Cell] = {}
    for rv in row_values:
        base = _baseline_of_row(values, rv, base_key, rows, cols)
        for cv in col_values:
            is_base = cv == base_key
            cur = values.get((rv, cv))
            if cur is None and is_base and base is not None:
                cur = base
            if cur is None:
                continue
            n, mean, std, lo, hi = describe(list(cur.values()))
            cell_kw: dict[str, Any] = dict(n=n, mean=mean, std=std, ci_low=lo, ci_high=hi, is_baseline=is_base)
            if base is not None and not is_base:
                cell_kw.update(_paired_change(cur, base, test))
            cells[(rv, cv)] = Cell(**cell_kw)
    n_seeds = len({r["seed"] for r in recs})
    return PairedTable(
        indicator=indicator,
        rows=rows,
        cols=cols,
        row_values=row_values,
        col_values=col_values,
        cells=cells,
        baseline=base_key,
        test=test,
        n_seeds=n_seeds,
    )


#: Per-seed values of one cell: seed -> indicator value (None where the run has none).
PerSeed = dict[int, "float | None"]


def _values_by_cell(
    recs: list[Mapping[str, Any]], indicator: str, rows: str, cols: str
) -> dict[tuple[Any, Any], PerSeed]:
    """(row value, column value) -> seed -> indicator; one run per cell and seed, or ConfigError."""
    values: dict[tuple[Any, Any], PerSeed] = {}
    for r in recs:
        key = (_key(r.get(rows)), _key(r.get(cols)))
        per_seed = values.setdefault(key, {})
        if r["seed"] in per_seed:
            raise ConfigError(
                f"several runs for {rows}={key[0]}, {cols}={key[1]}, seed {r['seed']}: the table needs one "
                "configuration per cell (filter the records by the other parameters first)"
            )
        per_seed[r["seed"]] = number_or_none(r.get(indicator), bools=False)
    return values


def _baseline_of_row(
    values: dict[tuple[Any, Any], PerSeed], row: Any, base_key: Any, rows: str, cols: str
) -> PerSeed | None:
    """The baseline runs a row is paired with: its own, else the experiment's only one, else None."""
    if (row, base_key) in values:
        return values[(row, base_key)]
    base_rows = [k[0] for k in values if k[1] == base_key]
    if len(base_rows) == 1:
        return values[(base_rows[0], base_key)]  # one baseline configuration serves every row
    if not base_rows:
        return None
    raise ConfigError(
        f"ambiguous baseline for {rows}={row}: baseline runs ({cols}={base_key}) exist for "
        f"{rows} in {sorted(base_rows, key=_order)} but not for {row}"
    )


def _paired_change(cur: PerSeed, base: PerSeed, test: str) -> dict[str, Any]:
    """The per-seed change (%) of ``cur`` against ``base``: its statistics and the paired test's p-value."""
    seeds = [s for s in cur if cur[s] is not None and base.get(s) is not None]
    x = np.array([cur[s] for s in seeds], float)
    b = np.array([base[s] for s in seeds], float)
    nz = b != 0
    change = 100.0 * (x[nz] - b[nz]) / b[nz]
    cn, cm, cs, clo, chi = describe(list(change))
    return dict(
        change_n=cn,
        change_mean=cm,
        change_std=cs,
        change_ci_low=clo,
        change_ci_high=chi,
        p_value=paired_test(x, b, test),
    )


# -- files -------------------------------------------------------------------------


def tables_markdown(tables: Sequence[PairedTable], title: str | None = None) -> str:
    """The tables as one Markdown document, under ``title`` if given."""
    parts = [f"# {title}", ""] if title else []
    for t in tables:
        parts += [t.to_markdown(), ""]
    return "\n".join(parts)


def tables_latex(tables: Sequence[PairedTable]) -> str:
    """The tables as LaTeX, one ``table`` environment each."""
    return "\n\n".join(t.to_latex() for t in tables) + "\n"


def tables_csv(tables: Sequence[PairedTable]) -> str:
    """The tables as CSV, one row per cell (columns: the union of the cells' fields)."""
    rows = [r for t in tables for r in t.csv_rows()]
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv(v) for k, v in r.items()})
    return buf.getvalue()


# -- run summary (v2i results --table) -------------------------------------------------

SUMMARY_INDICATORS = ("ended", "running", "mean_travel_time", "mean_action_interval", "tcp_delay_mean")


def summary_table(
    records: Sequence[Mapping[str, Any]],
    indicators: Sequence[str] = SUMMARY_INDICATORS,
    *,
    params: Sequence[str] = (),
) -> str:
    """Markdown: one line per configuration, runs done / failed, mean ± std of some indicators.

    Parameters
    ----------
    records : flat run records (``Store.records()``)
    indicators : indicator columns to summarise
    params : names of the parameter overrides (``Store.param_names()``); with
        the RunConfig fields, those that vary between configurations are shown.
    """
    if not records:
        return "(no runs)"
    from .store import CONFIG_COLUMNS

    candidates = [c for c in CONFIG_COLUMNS if c != "seed"] + list(params)
    varying = [c for c in candidates if len({_key(r.get(c)) for r in records}) > 1]
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault(r["config_key"], []).append(r)
    head = [*(_axis(c) for c in varying), "done", "failed", *indicators]
    table_rows = []
    ordered = sorted(groups.values(), key=lambda g: tuple(_order(_key(g[0].get(c))) for c in varying))
    for g in ordered:
        done = [r for r in g if r["status"] == "done"]
        cells = [_value(c, _key(g[0].get(c))) for c in varying]
        cells += [str(len(done)), str(len(g) - len(done))]
        for ind in indicators:
            n, mean, std, _, _ = describe([number_or_none(r.get(ind), bools=False) for r in done])
            cells.append("n/a" if n == 0 else _pm(mean, std, n))
        table_rows.append(cells)
    return markdown_table(head, table_rows)


# -- formatting ----------------------------------------------------------------------


def _key(x: Any) -> Any:
    if isinstance(x, list):
        return tuple(x)
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x)
    return x


def _order(x: Any) -> tuple:
    if x is None:
        return (0, 0.0, "")
    if isinstance(x, float):
        return (1, x, "")
    return (2, 0.0, str(x))


def _axis(name: str) -> str:
    return AXIS_LABELS.get(name, name.replace("_", " "))


def _value(axis: str, x: Any) -> str:
    if isinstance(x, float) and axis in _PERCENT_AXES and 0.0 <= x <= 1.0:
        return f"{100 * x:g} %"
    if isinstance(x, float):
        return f"{x:g}"
    if isinstance(x, tuple):
        return "+".join(map(str, x))
    return "default" if x is None else str(x)


def _num(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    a = abs(x)
    if a >= 100:
        return f"{x:.1f}"
    if a >= 10:
        return f"{x:.2f}"
    if a >= 0.01 or a == 0:
        return f"{x:.3f}"
    return f"{x:.3g}"


def _pm(mean: float, std: float, n: int, signed: bool = False) -> str:
    """``mean ± std``; the mean alone from a single seed (no spread to show)."""
    m = _signed(mean) if signed else _num(mean)
    if n < 2:
        return m
    # the spread with the mean's number of decimals: 100.0 ± 7.9, 84.00 ± 8.86
    decimals = len(m.split(".")[1]) if "." in m and "e" not in m else None
    sd = f"{std:.{decimals}f}" if decimals is not None else _num(std)
    return f"{m} ± {sd}"


def _signed(x: float) -> str:
    if x is None or math.isnan(x):
        return "n/a"
    return ("+" if x > 0 else "") + _num(x)


def _p(p: float) -> str:
    if math.isnan(p):
        return "=n/a"
    return "<0.001" if p < 0.001 else f"={p:.3f}"


def _test_name(test: str) -> str:
    return "Wilcoxon signed-rank" if test == "wilcoxon" else "paired t"


def _tex(s: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("%", r"\%"), ("_", r"\_"), ("&", r"\&"), ("±", r"$\pm$"), ("#", r"\#")):
        s = s.replace(a, b)
    return s


def _csv(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return ""
    if isinstance(v, tuple):
        return "+".join(map(str, v))
    return v
