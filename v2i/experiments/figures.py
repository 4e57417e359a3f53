"""The paper's figures, with matplotlib's Agg canvas (no display, no global pyplot state).

* :func:`surfaces`: the single-junction experiment, each one-junction indicator over the demand x
  penetration plane, as a 3D surface and as a heat map (mean over the seeds).
* :func:`grid_bars`: the grid experiment, one bar chart per grid table: groups by
  penetration, one bar per equipped-junction ratio, error bars of one
  standard deviation over the seeds.

Every figure is written as PNG (for a quick look) and PDF (for a paper).
Figures are built on :class:`matplotlib.figure.Figure` with an explicit Agg
canvas rather than through ``pyplot``, so that a library call never changes
the caller's backend or leaks open figures.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..convert import number_or_none
from .tables import LABELS, PairedTable, _axis, _key, _order, _value

#: The one-junction indicators of the paper's surfaces (docs/scenarios.md), in its order.
JUNCTION_INDICATORS = (
    "app_data_rate_bps",
    "tcp_delay_mean",
    "rsu_throughput_bps",
    "ended_ratio",
    "mean_travel_time_equipped",
    "mean_action_interval",
)


def _figure(**kw):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, stem: Path) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        path = stem.with_suffix(f".{ext}")
        # metadata without a creation date: the same data gives the same PDF bytes
        meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
        fig.savefig(path, dpi=150, bbox_inches="tight", metadata=meta)
        paths.append(path)
    return paths


def mean_grid(
    records: Iterable[Mapping[str, Any]], indicator: str, *, x: str, y: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x values, y values, Z[y, x]): the mean over seeds of ``indicator`` (nan where it does not apply)."""
    acc: dict[tuple[Any, Any], list[float]] = {}
    for r in records:
        if r.get("status", "done") != "done":
            continue
        k = (_key(r.get(x)), _key(r.get(y)))
        v = number_or_none(r.get(indicator), bools=False)
        acc.setdefault(k, [])
        if v is not None:
            acc[k].append(v)
    xs = sorted({k[0] for k in acc}, key=_order)
    ys = sorted({k[1] for k in acc}, key=_order)
    z = np.full((len(ys), len(xs)), np.nan)
    for (kx, ky), vals in acc.items():
        if vals:
            z[ys.index(ky), xs.index(kx)] = float(np.mean(vals))
    return np.asarray(xs, float), np.asarray(ys, float), z


def surfaces(
    records: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    indicators: Sequence[str] = JUNCTION_INDICATORS,
    x: str = "demand",
    y: str = "penetration",
    stem: str = "junction",
) -> list[Path]:
    """3D surface and heat map of each indicator over ``x`` x ``y``; returns the files written."""
    out = Path(out_dir)
    written: list[Path] = []
    for ind in indicators:
        xs, ys, z = mean_grid(records, ind, x=x, y=y)
        if z.size == 0 or np.all(np.isnan(z)):
            continue
        label = LABELS.get(ind, ind)
        in_percent = y in ("penetration", "equipped_junctions")
        y_shown = 100 * ys if in_percent else ys
        y_label = _axis(y) + (" (%)" if in_percent else "")
        written += _save(_surface_figure(xs, y_shown, z, _axis(x), y_label, label), out / f"{stem}_{ind}_surface")
        written += _save(_heatmap_figure(xs, y_shown, z, _axis(x), y_label, label), out / f"{stem}_{ind}_heatmap")
    return written


def _surface_figure(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, x_label: str, y_label: str, label: str):
    """A 3D surface of ``z[i, j]`` over ``(xs[j], ys[i])`` (points when one axis has a single value)."""
    fig = _figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot(projection="3d")
    X, Y = np.meshgrid(xs, ys)
    if len(xs) > 1 and len(ys) > 1:
        ax.plot_surface(X, Y, np.ma.masked_invalid(z), cmap="viridis", edgecolor="k", linewidth=0.3)
    else:
        ax.scatter(X.ravel(), Y.ravel(), z.ravel(), c=z.ravel(), cmap="viridis")
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_zlabel(label)
    ax.set_title(label)
    return fig


def _heatmap_figure(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, x_label: str, y_label: str, label: str):
    """A heat map of ``z[i, j]`` over ``(xs[j], ys[i])``, each cell labelled with its value when there are few."""
    fig = _figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(z), cmap="viridis", shading="flat")
    fig.colorbar(mesh, ax=ax, label=label)
    lo, hi = np.nanmin(z), np.nanmax(z)
    for i, yy in enumerate(ys):
        for j, xx in enumerate(xs):
            if not math.isnan(z[i, j]) and z.size <= 150:
                # dark text on the bright end of viridis, light text on the dark end
                bright = hi > lo and (z[i, j] - lo) / (hi - lo) > 0.6
                ax.text(xx, yy, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=6, color="k" if bright else "w")
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(label)
    return fig


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres (for pcolormesh)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else np.array([v[0] * 0.5, v[0] * 1.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def grid_bars(tables: Sequence[PairedTable], out_dir: str | Path, *, stem: str = "grid") -> list[Path]:
    """A grouped bar chart per table (groups: columns; bars: rows; error bars: 1 std)."""
    out = Path(out_dir)
    written: list[Path] = []
    for t in tables:
        fig = _figure(figsize=(6.4, 4.0))
        ax = fig.add_subplot()
        n_rows = max(1, len(t.row_values))
        width = 0.8 / n_rows
        pos = np.arange(len(t.col_values), dtype=float)
        for i, rv in enumerate(t.row_values):
            means = [getattr(t.cell(rv, cv), "mean", math.nan) for cv in t.col_values]
            stds = [getattr(t.cell(rv, cv), "std", math.nan) for cv in t.col_values]
            stds = [0.0 if s is None or math.isnan(s) else s for s in stds]
            ax.bar(
                pos + (i - (n_rows - 1) / 2) * width,
                means,
                width,
                yerr=stds,
                capsize=3,
                label=f"{_axis(t.rows)} {_value(t.rows, rv)}",
            )
        ax.set_xticks(pos, [_value(t.cols, c) for c in t.col_values])
        ax.set_xlabel(_axis(t.cols))
        ax.set_ylabel(t.label)
        ax.set_title(f"{t.label} (mean ± std over {t.n_seeds} seeds)")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        written += _save(fig, out / f"{stem}_{t.indicator}_bars")
    return written
