"""One run over time from its trace: ``v2i plot-run TRACE.jsonl --out fig.png|pdf``.

Panels, all against simulated time:

1. the lights: one strip per approach (``junction: edge``), coloured by the
   state it showed (green, yellow, red), with a black tick where a vehicle
   was elected at that junction for the phase that approach belongs to;
2. the elected vehicles: trip row of each elected vehicle, per junction;
3. vehicles connected per RSU (the vehicles in each RSU's map);
4. queue length per approach (halting vehicles on the incoming edge).

A junction that fell back to its program (an RSU outage or a radio
blackout, docs/faults.md) has its strips hatched over the fallback window.

With many junctions (the grid has 16 and 32 approaches) the strips stay one
row per approach; ``junctions`` restricts the figure to some of them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import trace as trace_mod
from ..errors import ConfigError
from .animate import check_output
from .render import LIGHT_RGB

FORMATS = (".png", ".pdf", ".svg")


def _intervals(changes: list[tuple[float, str]], end: float):
    """(start, length, colour) spans from the (time, colour) changes of one approach."""
    out = []
    for k, (t, c) in enumerate(changes):
        t1 = changes[k + 1][0] if k + 1 < len(changes) else end
        if t1 > t:
            out.append((t, t1 - t, c))
    return out


def plot_run(trace_path: str | os.PathLike, out: str | os.PathLike, *, junctions=None) -> dict:
    """Draw the run of ``trace_path`` to ``out`` (``.png``, ``.pdf`` or ``.svg``).

    Parameters
    ----------
    trace_path : path
        A trace written by ``v2i run --trace`` (:mod:`v2i.trace`).
    out : path
    junctions : sequence of str, optional
        Junctions to show (default: all).

    Returns
    -------
    dict
        ``path``, ``junctions``, ``approaches``, ``elections``, ``samples``.
    """
    path = check_output(out, FORMATS)
    recs = trace_mod.read(trace_path)
    head = recs[0]
    alljs = head["junctions"]
    if junctions is None:
        junctions = list(alljs)
    else:
        bad = [j for j in junctions if j not in alljs]
        if bad:
            raise ConfigError(
                f"--junction {bad[0]!r} is not a junction of the traced run (junctions: {', '.join(alljs)})"
            )
    end = max([float(head["duration"])] + [float(r["t"]) for r in recs])
    approaches = [(j, e) for j in junctions for e in alljs[j]["incoming"]]
    changes: dict[tuple[str, str], list[tuple[float, str]]] = {a: [] for a in approaches}
    elections: list[tuple[float, str, int, int | None]] = []
    samples = [r for r in recs if r["kind"] == "sample"]
    for r in recs:
        if r["kind"] == "signal" and r["junction"] in junctions:
            for e, c in r["state"].items():
                lst = changes[(r["junction"], e)]
                if not lst or lst[-1][1] != c:
                    lst.append((float(r["t"]), c))
        elif r["kind"] == "election" and r["junction"] in junctions:
            elections.append((float(r["t"]), r["junction"], int(r["vehicle"]), r.get("phase")))
    fallbacks = _fallbacks(recs, end)

    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n_a = len(approaches)
    strip_h = 0.22
    fig = Figure(figsize=(10.0, 2.0 + strip_h * n_a + 5.5), dpi=120)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(4, 1, height_ratios=[max(1.0, strip_h * n_a), 1.5, 2.0, 2.0], hspace=0.4)
    ax = fig.add_subplot(gs[0])
    for row, a in enumerate(approaches):
        spans = _intervals(changes[a], end)
        for c in ("G", "y", "r"):
            bars = [(t, w) for t, w, cc in spans if cc == c]
            if bars:
                ax.broken_barh(bars, (row - 0.4, 0.8), facecolors=LIGHT_RGB[c], edgecolor="none")
    for row, (j, _) in enumerate(approaches):  # fallback to the program: hatched over the strips
        if fallbacks.get(j):
            ax.broken_barh(
                fallbacks[j], (row - 0.4, 0.8), facecolors="none", edgecolor="black", hatch="///", lw=0, zorder=2
            )
    if any(fallbacks.get(j) for j in junctions):
        ax.plot([], [], color="black", lw=0, marker="s", mfc="none", label="fallback to the program")
    # elections: a tick on the strips of the elected phase's approaches
    phases = _phases_of(head, approaches)
    ex, ey = [], []
    for t, j, _, ph in elections:
        for row, (jj, e) in enumerate(approaches):
            if jj == j and (ph is None or phases.get((jj, e)) == ph):
                ex.append(t)
                ey.append(row)
    if ex:
        ax.scatter(ex, ey, marker="|", s=60, c="black", linewidths=0.8, zorder=3, label="election")
    if ex or any(fallbacks.get(j) for j in junctions):
        ax.legend(loc="upper right", fontsize=7, frameon=True)
    ax.set_yticks(range(n_a))
    ax.set_yticklabels([f"{j}: {e}" for j, e in approaches], fontsize=7)
    ax.set_ylim(n_a - 0.5, -0.5)
    ax.set_xlim(0, end)
    ax.set_title(
        f"{head['scenario']} | traffic {head['traffic']} | comm {head['comm']} | "
        f"controller {head['controller']} | seed {head['seed']}",
        fontsize=9,
    )
    ax.set_ylabel("lights")

    axe = fig.add_subplot(gs[1], sharex=ax)
    for j in junctions:
        pts = [(t, v) for t, jj, v, _ in elections if jj == j]
        if pts:
            axe.scatter(*zip(*pts), s=4, label=j)
    axe.set_ylabel("elected vehicle")
    if not elections:
        axe.text(0.5, 0.5, "no election in this run", transform=axe.transAxes, ha="center", va="center")
    elif len(junctions) <= 16:
        axe.legend(fontsize=6, ncol=8, loc="upper left", markerscale=2)

    ax2 = fig.add_subplot(gs[2], sharex=ax)
    ts = np.array([float(s["t"]) for s in samples])
    rsus = [j for j in junctions if alljs[j]["equipped"]]
    for j in rsus:
        y = np.array([s["connected"].get(j, 0) for s in samples])
        if y.size:
            ax2.step(ts, y, where="post", lw=0.9, label=j)
    ax2.set_ylabel("vehicles in RSU map")
    if rsus and len(rsus) <= 16:
        ax2.legend(fontsize=6, ncol=8, loc="upper left")
    if not rsus:
        ax2.text(0.5, 0.5, "no RSU in this run", transform=ax2.transAxes, ha="center", va="center")

    ax3 = fig.add_subplot(gs[3], sharex=ax)
    for j, e in approaches:
        y = np.array([s["queues"].get(e, 0) for s in samples])
        if y.size:
            ax3.step(ts, y, where="post", lw=0.8, label=f"{j}: {e}")
    ax3.set_ylabel("queue (halting vehicles)")
    ax3.set_xlabel("time (s)")
    if n_a <= 12:
        ax3.legend(fontsize=6, ncol=4, loc="upper left")
    fig.savefig(str(path))
    return {
        "path": str(Path(path)),
        "junctions": len(junctions),
        "approaches": n_a,
        "elections": len(elections),
        "samples": len(samples),
        "fallbacks": sum(len(fallbacks.get(j, [])) for j in junctions),
    }


def _fallbacks(recs, end: float) -> dict[str, list[tuple[float, float]]]:
    """Junction -> (start, length) of each fallback window (one still running at the end runs to ``end``)."""
    out: dict[str, list[tuple[float, float]]] = {}
    open_: dict[str, float] = {}
    for r in recs:
        if r["kind"] != "fallback":
            continue
        if r.get("end") is None:
            open_[r["junction"]] = float(r["start"])
        else:
            open_.pop(r["junction"], None)
            out.setdefault(r["junction"], []).append((float(r["start"]), float(r["end"]) - float(r["start"])))
    for j, t in open_.items():
        out.setdefault(j, []).append((t, end - t))
    return out


def _phases_of(head, approaches) -> dict[tuple[str, str], int]:
    """Approach -> index of the phase that gives it green (from the trace's header)."""
    out = {}
    for j, e in approaches:
        for k, green in enumerate(head["junctions"][j]["phases"]):
            if e in green:
                out[(j, e)] = k
    return out
