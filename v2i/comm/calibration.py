"""Fit the statistical 802.11p model's free parameter to event-level runs (``v2i validate-comm calibrate``).

The scenario is the one-cell script of :mod:`v2i.comm.cell` with the
vehicles on the roads of a junction (hidden terminals included) at several
loads. The event-level model is run once per load; the statistical model is
run for each trial value with the same seeds (common random numbers), and
:func:`scipy.optimize.minimize_scalar` (bounded Brent) minimises the sum of
squared residuals over loads and 20 m distance bands:

* delay: ``log(statistical / event)`` of the mean TCP delay of the band;
* PDR: the difference of the delivery ratios of the band, over 0.05 (so that
  a 0.05 gap weighs like a factor e in delay);
* throughput: ``log(statistical / event)`` of the RSU throughput of the load.

The free parameter is ``hidden_window`` (airtimes of the frame received
during which a hidden sender's frame destroys it, default 2). The fit is
reported, not applied: pass ``--param comm.hidden_window=VALUE`` to use it.
"""

from __future__ import annotations

import math

import numpy as np

from .. import validate as v
from ..errors import ConfigError
from .cell import layout, reports
from .event import EventLevel80211p
from .statistical import Statistical80211p

#: Bounds of the fitted parameter (airtimes).
BOUNDS = {"hidden_window": (0.0, 20.0)}

#: PDR difference that weighs as much as a factor e in delay or throughput.
PDR_SCALE = 0.05


def _rows(loads, stat: list[dict], event: list[dict]) -> list[dict]:
    rows = []
    for n, s, e in zip(loads, stat, event):
        for band in sorted(e["delay_by_distance"]):
            ds, de = s["delay_by_distance"].get(band), e["delay_by_distance"][band]
            ps, pe = s["pdr_by_distance"].get(band), e["pdr_by_distance"][band]
            rows.append(
                {
                    "vehicles": n,
                    "distance_m": band,
                    "delay_stat_s": ds,
                    "delay_event_s": de,
                    "delay_residual": math.log(ds / de) if ds and de else None,
                    "pdr_stat": ps,
                    "pdr_event": pe,
                    "pdr_residual": (ps - pe) if ps is not None and pe is not None else None,
                }
            )
        rows.append(
            {
                "vehicles": n,
                "distance_m": None,
                "throughput_stat_bps": s["rsu_throughput_bps"],
                "throughput_event_bps": e["rsu_throughput_bps"],
                "throughput_residual": (
                    math.log(s["rsu_throughput_bps"] / e["rsu_throughput_bps"])
                    if s["rsu_throughput_bps"] and e["rsu_throughput_bps"]
                    else None
                ),
            }
        )
    return rows


def _cost(rows: list[dict]) -> float:
    c = 0.0
    for r in rows:
        for key, scale in (("delay_residual", 1.0), ("pdr_residual", PDR_SCALE), ("throughput_residual", 1.0)):
            val = r.get(key)
            if val is not None:
                c += (val / scale) ** 2
    return c


def calibrate(
    *,
    loads=(20, 40, 80),
    radius: float = 110.0,
    approaches: int = 4,
    duration: float = 20.0,
    seed: int = 0,
    parameter: str = "hidden_window",
    max_evaluations: int = 12,
) -> dict:
    """Fit ``parameter`` of the statistical model to event-level runs of the junction cell.

    Parameters
    ----------
    loads : sequence of int
        Vehicles in the cell, one event-level run each.
    radius : float
        m, vehicles stand uniformly within this distance of the RSU.
    approaches : int
        Roads meeting at the RSU (0: a disc, no structure).
    duration : float
        s, measured time per run (after a 5 s warm-up).
    max_evaluations : int
        Most statistical runs per load the optimiser may ask for.

    Returns
    -------
    dict
        ``parameter``, ``default`` and ``fitted`` values, ``cost_before`` and
        ``cost_after``, and ``before``/``after``: residual rows by load and
        distance band (delay, PDR) and by load (throughput).
    """
    if parameter not in BOUNDS:
        raise ConfigError(f"parameter must be one of {', '.join(BOUNDS)}, got {parameter!r}")
    loads = tuple(loads)
    if not loads or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 for n in loads):
        raise ConfigError(f"loads must be positive integers (vehicles), got {loads!r}")
    v.check("radius", radius, v.positive)
    v.check("duration", duration, v.positive)
    v.check("max_evaluations", max_evaluations, v.positive_int)
    v.check("approaches", approaches, v.non_negative_int)
    v.check("seed", seed, v.non_negative_int)
    from scipy import optimize  # a well-kept optimiser; imported only when calibrating

    cells = [layout(int(n), radius, seed=seed + k, approaches=approaches) for k, n in enumerate(loads)]
    event = [reports(EventLevel80211p(), xy, duration=duration, seed=seed) for xy in cells]

    def run(value: float) -> list[dict]:
        return [reports(Statistical80211p(**{parameter: value}), xy, duration=duration, seed=seed) for xy in cells]

    default = float(Statistical80211p().__dict__[parameter])
    before = _rows(loads, run(default), event)
    lo, hi = BOUNDS[parameter]
    res = optimize.minimize_scalar(
        lambda x: _cost(_rows(loads, run(float(x)), event)),
        bounds=(lo, hi),
        method="bounded",
        options={"maxiter": int(max_evaluations), "xatol": 0.05},
    )
    fitted = float(res.x)
    after = _rows(loads, run(fitted), event)
    return {
        "parameter": parameter,
        "default": default,
        "fitted": fitted,
        "bounds": [lo, hi],
        "cost_before": _cost(before),
        "cost_after": _cost(after),
        "evaluations": int(res.nfev),
        "loads": list(loads),
        "radius": float(radius),
        "approaches": int(approaches),
        "duration": float(duration),
        "seed": int(seed),
        "before": before,
        "after": after,
    }
