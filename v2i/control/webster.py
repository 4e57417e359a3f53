"""Fixed-time control with Webster's cycle and splits, from the scenario's demand.

F. V. Webster, *Traffic Signal Settings*, Road Research Technical Paper
No. 39, HMSO, London (1958). For a junction with phases ``k``, critical flow
ratios ``y_k = max over the phase's approaches of q / s`` (flow over
saturation flow) and ``Y = sum y_k``, total lost time ``L = n * l`` (``l``
lost per phase), the cycle that minimises the mean delay is approximately

    C0 = (1.5 L + 5) / (1 - Y)          (s)

and the effective green of phase ``k`` is ``g_k = (C0 - L) y_k / Y``. The
displayed green is ``g_k + l - yellow - all_red`` (the lost time of a phase
covers start-up loss and the unused part of its clearance). Practice bounds
the cycle: ``C0`` is clipped to ``[min_cycle, max_cycle]``, a junction with
``Y >= 1`` (oversaturated, where the formula has no meaning) gets
``max_cycle``, and each green is at least ``min_green`` (which may lengthen
the cycle). A junction without demand gets ``min_cycle`` split evenly.

Flows ``q`` (veh/h per approach) are estimated from the scenario, not
measured: each trip kind of :mod:`v2i.scenario` gives a flow per (origin,
destination) pair and time window (a :class:`~v2i.scenario.Flow` its rate;
a :class:`~v2i.scenario.ZoneTrips` block ``count`` trips over its window,
spread evenly over its origin x destination pairs; a
:class:`~v2i.scenario.TripList` its trips over the run), each pair is routed
on the free-flow fastest path (edge length / speed limit, over the network's
movements), and the flows of the pairs whose path uses an edge add up. The
design flow of a junction is that of the busiest window within the run (the
one with the largest ``Y``), as a design hour is the peak hour. Any other
demand is sampled once (seed 0) and treated as a trip list. The plan is open
loop: it reads no information source.
"""

from __future__ import annotations

import functools
import math

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError
from ..params import V2IParams
from ..scenario import ConstantHeadway, Junction, Network, RandomTrips, Scenario
from .base import Decision, JunctionView, SignalTiming, approach_phases


@attrs.frozen(kw_only=True)
class WebsterParams:
    """Parameters of :class:`Webster`.

    Attributes
    ----------
    saturation_flow : float
        veh/h per lane of green (1800, the usual design value).
    lost_time : float
        s lost per phase (start-up plus unused clearance; 4 s is the usual
        design value).
    min_cycle, max_cycle : float
        s, bounds of the cycle.
    min_green : float
        s, shortest displayed green.
    """

    saturation_flow: float = attrs.field(default=1800.0, validator=v.positive)  # veh/h/lane
    lost_time: float = attrs.field(default=4.0, validator=v.non_negative)  # s per phase
    min_cycle: float = attrs.field(default=30.0, validator=v.positive)  # s
    max_cycle: float = attrs.field(default=120.0, validator=v.positive)  # s
    min_green: float = attrs.field(default=5.0, validator=v.positive)  # s

    def __attrs_post_init__(self) -> None:
        if self.max_cycle < self.min_cycle:
            raise ConfigError(f"max_cycle must be >= min_cycle ({self.min_cycle:g} s), got {self.max_cycle!r}")


def webster_cycle(y: np.ndarray, lost_per_phase: float) -> float:
    """Webster's optimum cycle (s) for critical flow ratios ``y`` (one per phase); inf if ``sum(y) >= 1``."""
    Y = float(np.sum(y))
    if Y >= 1.0:
        return math.inf
    L = lost_per_phase * len(y)
    return (1.5 * L + 5.0) / (1.0 - Y)


def webster_greens(y: np.ndarray, p: WebsterParams, clearance: float) -> np.ndarray:
    """Displayed green (s) per phase for critical flow ratios ``y`` (see the module docstring)."""
    y = np.asarray(y, float)
    n = y.size
    L = p.lost_time * n
    Y = float(y.sum())
    if Y <= 0:
        cycle = p.min_cycle
        eff = np.full(n, max(cycle - L, 0.0) / n)
    else:
        cycle = min(max(webster_cycle(y, p.lost_time), p.min_cycle), p.max_cycle)
        eff = max(cycle - L, 0.0) * y / Y
    return np.maximum(eff + p.lost_time - clearance, p.min_green)


# -- flows from the demand ----------------------------------------------------------
def _routes(network: Network, pairs: list[tuple[int, int]]) -> dict[tuple[int, int], list[int]]:
    """Free-flow fastest edge path of each (origin, destination) edge pair (unreachable pairs left out)."""
    from ..routing import EdgeRouter

    out: dict[tuple[int, int], list[int]] = {}
    if not pairs:
        return out
    time = np.array([e.length / e.speed_limit for e in network.edges])
    router = EdgeRouter(len(network.edges), network.movements)
    o = np.array([a for a, _ in pairs], np.int64)
    d = np.array([b for _, b in pairs], np.int64)
    ok = router.reachable(time, o, d)
    flat, lengths = router.routes(time, o[ok], d[ok])
    for (a, b), path in zip(np.array(pairs)[ok].tolist(), np.split(flat, np.cumsum(lengths)[:-1])):
        out[(a, b)] = path.tolist()
    return out


def _od_windows(scenario: Scenario) -> list[tuple[float, float, int, int, float]]:
    """(begin s, end s, origin, destination, veh/h) rows of the demand, clipped to the run."""
    net, T = scenario.network, scenario.duration
    idx = net.edge_index
    rows: list[tuple[float, float, int, int, float]] = []
    demand = scenario.demand
    if isinstance(demand, ConstantHeadway):
        for f in demand.flows:
            b, e = f.begin, min(f.end, T)
            if f.rate > 0 and e > b:
                rows.append((b, e, idx[f.origin], idx[f.destination], f.rate))
    elif isinstance(demand, RandomTrips):
        for blk in demand.blocks:
            b, e = blk.begin, min(blk.end, T)
            if blk.count == 0 or e <= b:
                continue
            rate = blk.count / (blk.end - blk.begin) * 3600.0 / (len(blk.origins) * len(blk.destinations))
            rows.extend((b, e, idx[o], idx[d], rate) for o in blk.origins for d in blk.destinations)
    else:  # a TripList (exact), or a demand of the user's own (one sample, seed 0, stands for it)
        dep, ori, dst = demand.generate(net, T, np.random.default_rng(0))
        keep = dep < T
        pairs, counts = np.unique(np.column_stack([ori[keep], dst[keep]]), axis=0, return_counts=True)
        rows.extend((0.0, T, int(o), int(d), c / T * 3600.0) for (o, d), c in zip(pairs, counts))
    return rows


@functools.lru_cache(maxsize=8)
def window_flows(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Estimated flow of every edge (veh/h) in every demand window of the run.

    Returns
    -------
    bounds : ndarray, shape (w + 1,)
        s, window limits.
    flows : ndarray, shape (w, n_edges)
        veh/h on each edge in each window.
    """
    rows = _od_windows(scenario)
    n = len(scenario.network.edges)
    if not rows:
        return np.array([0.0, scenario.duration]), np.zeros((1, n))
    routes = _routes(scenario.network, sorted({(o, d) for _, _, o, d, _ in rows}))
    bounds = np.unique(np.array([[b, e] for b, e, *_ in rows]).ravel())
    flows = np.zeros((bounds.size - 1, n))
    mids = (bounds[:-1] + bounds[1:]) / 2
    for b, e, o, d, rate in rows:
        path = routes.get((o, d))
        if path is None:
            continue
        w = (mids >= b) & (mids < e)
        flows[np.ix_(w, path)] += rate
    return bounds, flows


class Webster:
    """Open-loop plan with Webster's cycle and splits for one junction (see the module docstring).

    Parameters
    ----------
    junction : Junction
    params : V2IParams
        Uses ``yellow_duration`` and ``all_red_duration``.
    scenario : Scenario
        Its demand and network give the flows (the Simulation passes it).
    flows : mapping of edge id -> veh/h, optional
        Design flows of the junction's approaches, instead of the estimate.
    **options
        Fields of :class:`WebsterParams`.
    """

    Params = WebsterParams
    sources = frozenset({"none"})
    default_source = "none"
    interval = math.inf
    #: The Simulation passes ``scenario=`` to the factory.
    wants_scenario = True

    def __init__(
        self,
        junction: Junction,
        params: V2IParams | None = None,
        *,
        scenario: Scenario | None = None,
        flows=None,
        **options,
    ) -> None:
        params = params or V2IParams()
        self.junction = junction
        self.p = WebsterParams(**options)
        phase_of = approach_phases(junction)
        cap = self.p.saturation_flow
        if flows is not None:
            q = np.array([[float(flows.get(e, 0.0)) for e in junction.incoming]])
        elif scenario is not None:
            _, f = window_flows(scenario)
            q = f[:, [scenario.network.edge_index[e] for e in junction.incoming]]
            lanes = np.array([scenario.network.edge(e).lanes for e in junction.incoming])
            cap = cap * lanes
        else:
            raise ConfigError("controller 'webster' needs the scenario (its demand gives the flows) or flows=")
        n = len(junction.phases)
        ratio = q / cap  # (windows, approaches)
        y = np.zeros((ratio.shape[0], n))
        np.maximum.at(y.T, phase_of, ratio.T)
        design = int(np.argmax(y.sum(axis=1)))  # the busiest window
        #: Critical flow ratio per phase in the design window.
        self.y = y[design]
        #: veh/h per approach in the design window.
        self.flows = q[design]
        clearance = params.yellow_duration + params.all_red_duration
        #: s, displayed green per phase.
        self.greens = webster_greens(self.y, self.p, clearance)
        states = tuple(float(g + clearance) for g in self.greens)
        #: s, the plan's cycle.
        self.cycle = float(sum(states))
        self.timing = SignalTiming(
            min_state=min(states), max_state=states, yellow=params.yellow_duration, all_red=params.all_red_duration
        )

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """None: Webster's plan is fixed at construction (its state durations, s, are the timing)."""
        return None
