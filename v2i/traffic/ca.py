"""The built-in traffic model: a Nagel-Schreckenberg cellular automaton.

Model
-----
Every lane of every edge is a row of cells of about ``cell_length`` metres
(the edge's length divided into a whole number of cells, so the last cell
ends exactly at the stop line). A vehicle is its front cell plus the
``vehicle_length`` (7.5 m, the classic jam spacing: car plus gap) behind it,
so with the default 0.5 m cells a vehicle covers 15 cells. Speeds are whole
cells per *tick*; the tick is the automaton's update interval (default: the
scenario's ``step_length``, 1 s). Each tick every vehicle applies, in parallel,
the Nagel-Schreckenberg rules (Nagel & Schreckenberg, J. Phys. I France 2,
1992):

1. accelerate: ``v <- min(v + a, v_max)`` with ``a = accel * tick**2 / cell``
   cells/tick (2.5 m/s^2 -> 5 cells/tick) and ``v_max`` the largest whole
   number of cells per tick not above the edge's speed limit;
2. brake: ``v <- min(v, gap)``, ``gap`` the free cells ahead (up to the rear
   of the leader, or up to the stop line, see below);
3. dawdle: with probability ``dawdle_prob`` (default 0.1),
   ``v <- max(v - a, 0)`` (one acceleration step, as in the original rule
   where both are one cell);
4. move ``v`` cells.

The discretisation keeps the model physical at the chosen resolution: the
free-flow speed is below the speed limit by less than one cell per tick
(< 0.5 m/s at 0.5 m, 1 s: 13.5 m/s on a 13.89 m/s street), a start from rest
loses ``v_max / (2 a)`` seconds against an instant start (2.7 s), and the
dawdling lowers the mean free-flow speed by ``dawdle_prob * a`` cells/tick
(0.25 m/s).

Junctions
---------
The lead vehicle of a lane (the one closest to the lane's end) looks past the
end of its edge: on its destination edge it leaves the network when its front
passes the end (lights do not apply: it does not cross the junction, as in
SUMO); otherwise its next edge is the next one of its route, and it may enter
that edge's lane with the most room, up to the rear of the last vehicle
there, if the light at the end of its own edge lets it pass. Lights are set by
:meth:`CellularAutomaton.set_signal`:

* red (``"r"``): the stop line (the edge's end) blocks;
* yellow (``"y"``): a vehicle that can stop before the line with the
  comfortable deceleration ``decel`` (``v**2 / (2 decel) <= distance`` plus
  one cell, with the speed and distance at the start of the tick) treats it
  as red; one that cannot goes on as on green;
* approaching a closed line (red, or a yellow it stops at) the lead vehicle
  keeps to the speed from which it can still stop comfortably after the
  tick, ``b dt (sqrt(1 + 2 d / (b dt**2)) - 1)`` with ``b = decel`` and ``d``
  the distance to the line (Gipps' safe speed towards a standing obstacle),
  and creeps up to the line at one cell per tick; braking to the gap stays
  unlimited, as in the original rule, so a line that turns red right in front
  of a vehicle still stops it (the yellow phase exists to avoid that);
* green (``"G"``): the vehicle goes on if there is room.

Until the first ``set_signal`` of a junction, its first phase shows green and
the others red. Edges that end at a node which is not a signalised junction
have no light. A vehicle crossing an edge boundary is slowed to the next
edge's ``v_max``; it crosses at most one boundary per tick (edges must be at
least one vehicle long, which also keeps a vehicle on at most two edges). At
most one vehicle enters a given lane per tick: when several lead vehicles
would enter the same lane in one tick (a merge), one of them, drawn at random,
goes and the others stop at their line. Conflicts inside a non-signalised
junction (crossing streams) are not modelled; there is no teleporting of
stuck vehicles.

Lanes: an edge with ``lanes > 1`` is that many parallel rows of cells without
lane changes; a vehicle entering the edge (or inserted on it) takes the lane
with the most room at its start (the lowest-numbered on a tie). Positions are
reported on the edge's centre line.

Demand and routing
------------------
A trip is due at its departure time. At the end of each tick (and at load,
for time 0) every origin edge inserts the first due vehicle of its queue, at
speed 0 with its rear at the edge's start (front ``vehicle_length`` in), if
that many metres are free; due vehicles that could not enter wait
(``TrafficCounts.waiting``). A vehicle of a user's SUMO files with
``departSpeed``, ``departPos`` or ``departLane`` is placed as
:mod:`v2i.traffic.ca_depart` says instead. At insertion the vehicle is routed on the fastest
path to its destination given the current edge travel times
(:class:`~v2i.traffic.routing.EdgeRouter`, one Dijkstra per distinct origin
of the tick). The travel time of an edge is its free part crossed at the
free-flow speed plus the part its vehicles take up (``n * vehicle_length`` per
lane, at most the edge's length) crossed at their mean speed, that speed never
taken below ``jam_speed``: an empty edge costs its free-flow time, a full
edge of stopped vehicles ``length / jam_speed``, and a few vehicles waiting at
a red light only what their queue adds.

Order within a tick: the update rule moves every vehicle (arrivals are
recorded at the tick's end time), then the due vehicles are inserted, so
after ``load`` or any ``step`` every trip due by the current time has had its
chance to enter.

The trip log keeps the insertion time (travel time = arrival - insertion; the
insertion delay = insertion - scheduled departure is its own figure) and the
arrival time (end of the tick in which the front passed the destination's end).

State is columnar: one row per vehicle in numpy arrays kept sorted by lane and
position, so every vehicle's leader is the next row; a tick is a fixed number
of whole-array operations plus a few on the lanes' lead vehicles.

Reference figures (defaults, 1 s tick; the single junction of docs/scenarios.md: 600 m trips at
13.89 m/s, ``benchmarks/ca_throughput.py`` and ``tests/traffic/test_ca.py``):
free-flow travel time 47.0 s without dawdling and 47.6 s mean with
``dawdle_prob = 0.1`` (length / speed limit: 43.2 s); saturation flow of a
queue through a 42 s green about 1900 veh/h of green (headway from the
fifth vehicle on about 1.8 s, 2000 veh/h).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from typing import NamedTuple

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError, SimulationError
from ..scenario import Scenario, Trips
from .base import COLORS, GREEN, RED, YELLOW, TrafficCounts, TripLog, VehicleStates
from ..routing import EdgeRouter
from .ca_depart import ADAPTED, LANE_FREE, LANE_GIVEN, LANE_RANDOM, SPEED_AVG, SPEED_GIVEN
from .ca_depart import SPEED_LAST, SPEED_RANDOM, SPEED_ZERO, LaneOccupancy, config_defaults, depart_rules

_SIG = {GREEN: 0, YELLOW: 1, RED: 2}
_BIG = np.int32(1 << 29)  # "no obstacle ahead" gap, in cells
_EPS = 1e-9
#: Trips times edges from which ``compiled=None`` runs the compiled rule and route search from the
#: start: scipy's search costs about 75 ns per edge and trip, so above this the searches alone cost
#: more than the 1.5 s of CPU that loading numba and its kernels takes (the 50 x 50 grid in 300 s
#: has 4,881 trips on 5,100 edges; the 32 x 32 has 3,146 on 2,112 and stays numpy for 300 s).
COMPILE_ROUTE_WORK = 20_000_000
#: Per-vehicle state arrays, all in the same row order (by lane, then position).
_STATE = ("_vid", "_lane", "_key", "_v", "_rp", "_prev")


class _Leads(NamedTuple):
    """The lead (most downstream) and last (most upstream) vehicle of each occupied lane, and that lane."""

    row: np.ndarray
    last: np.ndarray
    lane: np.ndarray


class _LookAhead(NamedTuple):
    """What each lead vehicle sees past its edge's end.

    ``gap``: cells it may move; ``to_end``: cells to its edge's end;
    ``next_edge``: next edge of its route (with lane choice, its lane group;
    -1 at its destination); ``best_lane``: per edge (or group), the lane an
    entrant takes.
    """

    gap: np.ndarray
    to_end: np.ndarray
    next_edge: np.ndarray
    at_dest: np.ndarray
    best_lane: np.ndarray
    #: Per lead vehicle, the lane it enters (None: ``best_lane`` of its next edge or group).
    entry: np.ndarray | None = None


def _ranks(lens: np.ndarray) -> np.ndarray:
    """0, 1, ..., lens[0]-1, 0, 1, ..., lens[1]-1, ... (position within each run)."""
    starts = np.cumsum(lens) - lens
    return np.arange(int(lens.sum())) - np.repeat(starts, lens)


def _tick_validator(inst, attr, value) -> None:
    if value is not None:
        v.positive(inst, attr, value)


@attrs.define(kw_only=True, slots=False, eq=False)
class CellularAutomaton:
    """Nagel-Schreckenberg cellular automaton traffic backend (see the module doc).

    Parameters
    ----------
    cell_length : float
        m, nominal cell length (each edge uses the nearest length that divides
        it into whole cells). Default 0.5 m.
    vehicle_length : float
        m, space a vehicle takes in a jam, car and gap (7.5 m); at least one cell.
    accel : float
        m/s^2, acceleration per tick (also the dawdling decrement). Default 2.5.
    decel : float
        m/s^2, comfortable deceleration of the yellow rule. Default 4.5 (SUMO's
        passenger-car default).
    dawdle_prob : float
        Probability, per vehicle and tick, of the random slow-down. Default 0.1.
    tick : float or None
        s, update interval of the automaton; ``None`` takes the scenario's
        ``step_length``. ``step(dt)`` needs ``dt`` to be a whole number of ticks.
    jam_speed : float
        m/s, lowest mean speed used for the travel time of an occupied edge
        when routing (stopped traffic). Default 1.0.
    lane_change_prob : float
        Probability that a vehicle whose lane-change rules hold changes lanes
        in a tick (Rickert et al. 1996's ``p_change``; 0 disables lane
        changes). Default 0.5.
    critical_gap : float
        s, gap acceptance on networks read from SUMO: a vehicle on a
        movement that must yield (a permissive green ``g``, or a minor link
        of a junction without a light) enters only when no vehicle that is
        free to go on a conflicting approach of the same node is less than
        this many seconds from the node. Default 4 s (about the critical
        headway of a left turn from the major road in the Highway Capacity
        Manual); 0 disables yielding.
    compiled : bool or None
        Whether the update rule runs as the compiled kernel of
        :mod:`v2i.traffic.ca_kernel` (numba) rather than as numpy code; the
        results are the same to the bit. ``None`` (default): compiled from
        the start when the trips due within the run times the edges reach
        :data:`COMPILE_ROUTE_WORK` (the routes' searches then cost more than
        loading numba), else once numba is loaded in the process (by the
        radio models, from the tick it is on if that happens during the
        run), numpy until then: loading numba costs about a CPU second per
        process, more than the kernel saves on smaller runs
        (docs/performance.md, "Cost against network size").
        Networks with lane connections (read from SUMO) always run the
        numpy code.
    """

    cell_length: float = attrs.field(default=0.5, validator=v.positive)  # m
    vehicle_length: float = attrs.field(default=7.5, validator=v.positive)  # m
    accel: float = attrs.field(default=2.5, validator=v.positive)  # m/s^2
    decel: float = attrs.field(default=4.5, validator=v.positive)  # m/s^2
    dawdle_prob: float = attrs.field(default=0.1, validator=v.probability)
    tick: float | None = attrs.field(default=None, validator=_tick_validator)  # s
    jam_speed: float = attrs.field(default=1.0, validator=v.positive)  # m/s
    lane_change_prob: float = attrs.field(default=0.5, validator=v.probability)
    critical_gap: float = attrs.field(default=4.0, validator=v.non_negative)  # s
    compiled: bool | None = attrs.field(
        default=None, validator=attrs.validators.optional(attrs.validators.instance_of(bool))
    )

    name = "ca"
    capabilities = frozenset({"routing", "multi_lane", "lane_change"})

    def __attrs_post_init__(self) -> None:
        if self.cell_length > self.vehicle_length:
            raise ConfigError(
                f"cell_length ({self.cell_length} m) must not exceed vehicle_length "
                f"({self.vehicle_length} m): a vehicle covers at least one cell"
            )
        self._loaded = False
        self._closed = False

    # ------------------------------------------------------------------ load
    def load(self, scenario: Scenario, trips: Trips, rng: np.random.Generator) -> None:
        """Build the cell rows, check every trip can be routed, insert the trips due at 0."""
        if self._closed:
            raise SimulationError("ca: load() after close()")
        net = scenario.network
        self._net = net
        self._rng = rng
        tick = float(self.tick if self.tick is not None else scenario.step_length)
        self._dt = tick
        self._duration = float(scenario.duration)
        n_e = len(net.edges)
        length = np.array([e.length for e in net.edges], dtype=float)
        limit = np.array([e.speed_limit for e in net.edges], dtype=float)
        nlanes = np.array([e.lanes for e in net.edges], dtype=np.int64)
        veh = max(1, int(round(self.vehicle_length / self.cell_length)))
        self._net_length = length
        # An edge shorter than a vehicle is carried as one vehicle long (its
        # positions are reported within its real length): a vehicle is then
        # never on more than two edges and crosses one boundary per tick.
        self._stretched = bool((np.rint(length / self.cell_length) < veh).any())
        if self._stretched:
            length = np.maximum(length, veh * self.cell_length)
        cells = np.maximum(1, np.rint(length / self.cell_length)).astype(np.int64)
        cell_e = length / cells  # m, the edge's own cell length
        vmax_e = np.floor(limit * tick / cell_e + _EPS).astype(np.int64)
        slow = [net.edges[i].id for i in np.flatnonzero(vmax_e < 1)]
        if slow:
            raise ConfigError(
                f"edge(s) {slow[:5]}: speed limit below one cell per tick "
                f"(cell_length {self.cell_length} m, tick {tick} s); use a shorter cell or a longer tick"
            )
        self._veh = veh
        self._a = max(1, int(round(self.accel * tick * tick / self.cell_length)))
        self._length = length
        self._cell_e = cell_e
        self._vfree = vmax_e * cell_e / tick  # m/s, free-flow speed of each edge
        self._tt_free = length / self._vfree
        self._nlanes = nlanes
        # lanes: contiguous per edge
        self._lane_first = np.concatenate([[0], np.cumsum(nlanes)[:-1]]).astype(np.int64)
        lane_edge = np.repeat(np.arange(n_e), nlanes)
        self._lane_edge = lane_edge.astype(np.int32)
        self._Lc = cells[lane_edge].astype(np.int32)
        self._vmax = vmax_e[lane_edge].astype(np.int32)
        self._cell_l = cell_e[lane_edge]
        # one speed limit everywhere (the common case): a scalar instead of a gather
        self._vmax_all = int(self._vmax[0]) if self._vmax.size and (self._vmax == self._vmax[0]).all() else 0
        self._lane_off = np.concatenate([[0], np.cumsum(self._Lc.astype(np.int64))[:-1]])
        if int(self._Lc.sum()) < (1 << 30):
            self._lane_off = self._lane_off.astype(np.int32)
        self._multi = bool((nlanes > 1).any())
        self._maxl = int(nlanes.max()) if n_e else 1
        n_l = int(nlanes.sum())
        self._n_lanes = n_l
        self._prot = np.zeros(n_l, dtype=np.int32)
        # signals
        self._sig = np.zeros(n_l, dtype=np.int8)
        for j in net.junctions:
            green = j.phases[0].green
            for eid in j.incoming:
                self._set_edge_colour(net.edge_index[eid], _SIG[GREEN if eid in green else RED])
        self._geometry(net)
        self._router = EdgeRouter(n_e, net.movements, ends=np.array([e.shape[-1] for e in net.edges], dtype=float))
        self._check_trips(trips, n_e)
        self._trips = trips
        self._lane_groups(net)
        self._kernel = self._pick_kernel()
        self._given_routes(net, trips)
        self._load_depart_rules(scenario, trips)
        # one lane per edge, no depart attributes, no given routes: insertion and the tick's end compiled
        self._simple_insert = self._rules is None and not self._multi and not self._lane_choice and not self._has_given
        self._depart = np.asarray(trips.depart, dtype=float)
        n_t = len(trips)
        self._log_in = np.full(n_t, np.nan)
        self._log_arr = np.full(n_t, np.nan)
        # insertion queues: trips grouped by origin, in departure order
        origin = np.asarray(trips.origin, dtype=np.int64)
        order = np.argsort(origin, kind="stable")
        self._q_rows = order.astype(np.int64)
        self._q_edge, start, count = np.unique(origin[order], return_index=True, return_counts=True)
        self._q_ptr = start.astype(np.int64)
        self._q_end = (start + count).astype(np.int64)
        self._q_dep = self._depart[order]
        # departure of each queue's head (inf once empty): one comparison finds the due heads
        self._q_head = np.where(
            self._q_ptr < self._q_end, self._q_dep[np.minimum(self._q_ptr, max(n_t - 1, 0))], np.inf
        )
        self._t_orig = np.asarray(trips.origin, dtype=np.int64)
        self._t_dest = np.asarray(trips.destination, dtype=np.int64)
        # route pool; with lane choice, the lane group of each route position
        self._pool = np.zeros(1024, dtype=np.int32)
        self._gpool = np.zeros(1024, dtype=np.int32) if self._lane_choice else None
        self._pool_n = 0
        # vehicles (sorted by lane, then position)
        # key: global cell index of the front (lane offset + cell in lane);
        # rp: pool index of the current edge of the route (routes are stored
        # one after the other in the pool, each followed by -1)
        self._kdt = np.int32 if int(self._Lc.sum()) < (1 << 30) else np.int64
        z32 = np.zeros(0, np.int32)
        self._vid = np.zeros(0, np.int64)
        self._lane = z32
        self._key = np.zeros(0, self._kdt)
        self._v = np.zeros(0, self._kdt)
        self._rp = np.zeros(0, np.int64)
        self._prev = z32
        self._steps = 0
        self._inserted = 0
        self._ended = 0
        self._loaded = True
        # the trips due at t = 0
        first = np.full(n_l, -1, dtype=np.int32)
        self._assemble(None, self._insert_lanes(0.0, first), sort=False)

    def _pick_kernel(self):
        """The compiled rule's module if this run uses it now (see ``compiled``), else None.

        With ``compiled=None`` on a small network this is asked again at
        every tick until numba is loaded (the radio models load it at their
        first position update, after the traffic is loaded): from then on
        the kernel costs only its own cache load.
        """
        use = self.compiled
        self._kernel_pending = False
        if self._lane_choice:
            use = False  # lane groups, per-movement signals and yielding are numpy only
        elif use is None:
            # scipy's full search per insertion costs about 75 ns per edge, the compiled bounded one a
            # fraction of it; loading numba about 1.5 s of CPU once (docs/performance.md)
            due = int(np.searchsorted(self._trips.depart, self._duration, side="right"))
            use = "numba" in sys.modules or due * self._router.n >= COMPILE_ROUTE_WORK
            self._kernel_pending = not use
        if not use:
            return None
        self._kernel_pending = False
        from . import ca_kernel

        return ca_kernel

    def _check_trips(self, trips: Trips, n_e: int) -> None:
        net = self._net
        dep = np.asarray(trips.depart, dtype=float)
        o = np.asarray(trips.origin)
        d = np.asarray(trips.destination)
        n = dep.size
        if not (o.size == d.size == n == np.asarray(trips.equipped).size):
            raise ConfigError("trips: depart, origin, destination and equipped must have the same length")
        if n == 0:
            return
        if not np.all(np.isfinite(dep)) or dep.min() < 0:
            raise ConfigError("trips: departure times must be finite and >= 0")
        if np.any(np.diff(dep) < 0):
            raise ConfigError("trips: must be sorted by departure time")
        for name, arr in (("origin", o), ("destination", d)):
            bad = (arr < 0) | (arr >= n_e)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ConfigError(f"trip {k}: {name} edge index {int(arr[k])} is not an edge of the network")
        ok = self._router.reachable(self._tt_free, o, d)
        if not ok.all():
            bad = np.flatnonzero(~ok)
            pairs = sorted({(net.edges[o[k]].id, net.edges[d[k]].id) for k in bad})
            listed = "; ".join(f"{a!r} -> {b!r}" for a, b in pairs[:5])
            more = f" and {len(pairs) - 5} more" if len(pairs) > 5 else ""
            raise ConfigError(
                f"{bad.size} trip(s) (first: trip {int(bad[0])}) have a destination unreachable from "
                f"their origin through the network's movements: {listed}{more}"
            )

    def _lane_groups(self, net) -> None:
        """Lanes a vehicle may take on each edge, for its next turn (from the net's lane connections).

        Group ``e < n_edges``: every lane of edge ``e`` (the last edge of a
        route, or a net without lane connections). Group ``n_edges + k``:
        the lanes of movement ``k``'s from-edge that connect to its to-edge
        (all its lanes if none is listed).
        """
        self._lane_choice = bool(net.lane_connections)
        if not self._lane_choice:
            return
        n_e = len(net.edges)
        idx = net.edge_index
        serves: dict[tuple[int, int], set[int]] = {}
        for a, la, b, _lb, _d, _st in net.lane_connections:
            if a in idx and b in idx:
                serves.setdefault((idx[a], idx[b]), set()).add(int(la))
        mv = sorted(set(net.movements))
        lanes, first, edge_of = [], [], []
        for e in range(n_e):
            first.append(len(lanes))
            lanes += list(range(int(self._nlanes[e])))
            edge_of.append(e)
        for a, b in mv:
            first.append(len(lanes))
            ok = sorted(w for w in serves.get((a, b), ()) if w < int(self._nlanes[a])) or list(
                range(int(self._nlanes[a]))
            )
            lanes += ok
            edge_of.append(a)
        edge_of = np.array(edge_of, np.int64)
        within = np.array(lanes, np.int64)
        first = np.array(first, np.int64)
        self._g_first = first
        self._g_within = within
        self._g_lanes = np.repeat(self._lane_first[edge_of], np.diff(np.r_[first, within.size])) + within
        self._g_lanes = self._g_lanes.astype(np.int64)
        allowed = np.zeros((edge_of.size, self._maxl), bool)
        allowed[np.repeat(np.arange(edge_of.size), np.diff(np.r_[first, within.size])), within] = True
        self._g_allowed = allowed
        self._g_base = self._g_lanes[first] - within[first]  # first lane of each group's edge
        self._g_pair = np.array([a * n_e + b for a, b in mv], np.int64)  # sorted: mv is sorted
        self._n_e = n_e
        # the edge a group's lanes belong to
        self._g_edge_to = np.r_[np.arange(n_e), np.array([a for a, _b in mv], np.int64)].astype(np.int64)
        # Lane connections: (global lane, next edge) -> bit mask of the next edge's lanes it reaches.
        conn: dict[int, int] = {}
        for a, la, b, lb, _d, _st in net.lane_connections:
            if a in idx and b in idx and int(la) < int(self._nlanes[idx[a]]) and int(lb) < int(self._nlanes[idx[b]]):
                key = (int(self._lane_first[idx[a]]) + int(la)) * n_e + idx[b]
                conn[key] = conn.get(key, 0) | (1 << int(lb))
        keys = sorted(conn)
        self._lc_key = np.array(keys, np.int64)
        self._lc_mask = np.array([conn[k] for k in keys], np.int64)
        self._movement_rules(net, mv, idx)

    def _movement_rules(self, net, mv, idx) -> None:
        """Per movement: its signal (from the light's links), whether it yields, and its foe approaches.

        A movement of a junction without a light yields when the net's link
        state is minor (``m``, ``s``, ``=``, ``w``): to the other approaches
        of its node that have a major link (``M``), or to all of them at an
        all-way junction (``=``). A signalised movement yields while its
        link shows permissive green (``g``): to the other approaches of its
        node (a permissive right turn yields to pedestrians only, who are not
        modelled). A vehicle yields to a foe approach's lead vehicle only if
        that one is free to go (its own light does not stop it).
        """
        n_mv = len(mv)
        k_of = {m: k for k, m in enumerate(mv)}
        state: dict[int, set[str]] = {}
        turns_left = np.zeros(n_mv, bool)
        for a, _la, b, _lb, d, st in net.lane_connections:
            if a in idx and b in idx and (idx[a], idx[b]) in k_of:
                k = k_of[(idx[a], idx[b])]
                state.setdefault(k, set()).add(st)
                turns_left[k] |= d in ("l", "L", "t")
        node_in: dict[str, list[int]] = {}
        for i, e in enumerate(net.edges):
            node_in.setdefault(e.to_node, []).append(i)
        major_edge: set[int] = set()
        for k, sts in state.items():
            if "M" in sts:
                major_edge.add(mv[k][0])
        signalised = {idx[e] for j in net.junctions for e in j.incoming}
        minor = np.zeros(n_mv, bool)
        foes_flat, foes_first = [], []
        for k, (a, _b) in enumerate(mv):
            foes_first.append(len(foes_flat))
            others = [c for c in node_in.get(net.edges[a].to_node, []) if c != a]
            sts = state.get(k, set())
            if a in signalised:
                if turns_left[k]:  # a permissive left turn or U-turn yields to the other approaches
                    foes_flat += others
            elif sts & set("ms=w") and not sts & {"M"}:
                minor[k] = True
                foes_flat += others if "=" in sts else [c for c in others if c in major_edge]
        self._mv_minor = minor
        self._mv_foes = np.array(foes_flat, np.int64)
        self._mv_foes_first = np.array(foes_first, np.int64)
        self._mv_has_foes = np.diff(np.r_[self._mv_foes_first, self._mv_foes.size]) > 0
        self._mv_sig = np.full(n_mv, -1, np.int8)  # -1: no link-level signal (go by the lane's)
        self._mv_perm = np.zeros(n_mv, bool)
        self._mv_of_link: dict[str, np.ndarray] = {}
        for j in net.junctions:
            ks = [k_of.get((idx.get(lk.from_edge, -1), idx.get(lk.to_edge, -1)), -1) for lk in j.links]
            self._mv_of_link[j.id] = np.array(ks, np.int64)

    def _link_signals(self, junction: str, links: str) -> None:
        """Per-movement colours from a light's state string: a movement shows its best link (G > g > y > r)."""
        ks = self._mv_of_link.get(junction)
        if ks is None or len(ks) != len(links):
            return
        rank = {"G": 0, "O": 0, "g": 1, "y": 2, "Y": 2}
        best: dict[int, int] = {}
        for k, c in zip(ks.tolist(), links):
            if k >= 0:
                r = rank.get(c, 3)
                best[k] = min(best.get(k, 3), r)
        for k, r in best.items():
            self._mv_sig[k] = _SIG[GREEN] if r <= 1 else (_SIG[YELLOW] if r == 2 else _SIG[RED])
            self._mv_perm[k] = r == 1

    def _route_groups(self, flat: np.ndarray, lens: np.ndarray) -> np.ndarray:
        """Lane group of every position of the routes ``flat`` (each ``lens`` long)."""
        n_e = self._n_e
        nxt = np.empty_like(flat)
        nxt[:-1] = flat[1:]
        last = np.cumsum(lens) - 1
        pair = flat.astype(np.int64) * n_e + nxt
        k = np.searchsorted(self._g_pair, pair)
        k = np.minimum(k, self._g_pair.size - 1)
        g = np.where(self._g_pair[k] == pair, n_e + k, flat).astype(np.int32)
        g[last] = flat[last]
        return g

    def _group_room(self, space: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Free cells at the start of each lane group's roomiest lane, and that lane."""
        m = self._maxl
        comb = space[self._g_lanes].astype(np.int64) * m + (m - 1 - self._g_within)
        best = np.maximum.reduceat(comb, self._g_first)
        room = best // m
        lane = self._g_base + (m - 1 - best % m)
        return room.astype(np.int32), lane.astype(np.int32)

    def _given_routes(self, net, trips: Trips) -> None:
        """Routes of the trips whose route files give one (followed as given, not re-routed)."""
        self._has_given = False
        specs = getattr(trips, "specs", None)
        if specs is None:
            return
        idx = net.edge_index
        moves = set(net.movements)
        lens = np.zeros(len(trips), np.int64)
        parts = []
        for k, sp in enumerate(specs):
            if not sp.edges:
                continue
            r = [idx[e] for e in sp.edges]
            for a, b in zip(r[:-1], r[1:]):
                if (a, b) not in moves:
                    raise ConfigError(
                        f"vehicle {sp.name!r}: its route goes from edge {net.edges[a].id!r} to "
                        f"{net.edges[b].id!r}, which the network does not connect"
                    )
            lens[k] = len(r)
            parts.append(np.array(r, np.int32))
        if not parts:
            return
        self._has_given = True
        self._given_len = lens
        self._given_at = np.concatenate([[0], np.cumsum(lens)[:-1]])
        self._given_flat = np.concatenate(parts)

    def _load_depart_rules(self, scenario: Scenario, trips: Trips) -> None:
        """SUMO's ``departSpeed``/``departPos``/``departLane`` of the trips (:mod:`v2i.traffic.ca_depart`).

        None for demand without them (every built-in scenario): insertion is
        then exactly the rule of the module docstring, and nothing is drawn.
        """
        files = getattr(scenario, "sumo", None)
        defaults = {}
        if files is not None:  # SUMO runs them with its own defaults: so does the automaton
            from .sumo_build import sumo_version

            defaults = config_defaults(files.options, sumo_version())
        self._rules = depart_rules(getattr(trips, "specs", None), defaults)
        self._rules_u = None
        if self._rules is not None and self._rules.needs_draws:
            self._rules_u = self._rng.random((len(trips), 3))  # speed, lane, position
        self._tick_new: list[tuple[np.ndarray, np.ndarray]] = []

    def _change_lanes(self) -> None:
        """Lane changes on multi-lane edges, before the move (Rickert et al. 1996, symmetric rules).

        M. Rickert, K. Nagel, M. Schreckenberg and A. Latour, "Two lane
        traffic simulations using cellular automata", Physica A 231 (1996)
        534-550: a vehicle changes lanes when (T1) its gap ahead is below
        ``v + a``, (T2) the gap ahead in the other lane is larger than that,
        and (S) the gap back to the follower there is at least ``v_max``,
        with probability ``p_change`` (``lane_change_prob``). All changes of a
        tick go the same way (left on even ticks, right on odd ones), so two
        vehicles never change into the same place; a vehicle only takes a
        lane that serves its next turn (its lane group), and only with its
        whole length on the edge.
        """
        n = self._vid.size
        if n == 0:
            return
        lane, key, v = self._lane, self._key, self._v
        edge = self._lane_edge[lane]
        nl = self._nlanes[edge]
        if not (nl > 1).any():
            return
        L = self._veh
        off = self._lane_off[lane]
        pos = key - off
        same = np.zeros(n, bool)
        same[:-1] = lane[1:] == lane[:-1]
        ahead = np.empty(n, np.int64)
        ahead[:-1] = key[1:]
        ahead[-1] = 0
        gap = np.where(same, ahead - key - L, self._Lc[lane] - 1 - pos)
        a = self._a
        side = 1 if self._steps % 2 == 0 else -1
        within = lane - self._lane_first[edge]
        tw = within + side
        want = (nl > 1) & (gap < v + a) & (pos >= L - 1) & (tw >= 0) & (tw < nl)
        if self._lane_choice:
            grp = self._gpool[self._rp]
            want &= self._g_allowed[grp, np.clip(tw, 0, self._maxl - 1)]
        c = np.flatnonzero(want)
        if c.size == 0:
            return
        tl = (lane[c] + side).astype(lane.dtype)
        toff = self._lane_off[tl]
        tkey = toff + pos[c]
        j = np.searchsorted(key, tkey, side="left")
        jc = np.minimum(j, n - 1)
        has_lead = (j < n) & (lane[jc] == tl)
        gap_o = np.where(has_lead, key[jc].astype(np.int64) - tkey - L, self._Lc[tl] - 1 - pos[c])
        jf = np.maximum(j - 1, 0)
        has_fol = (j >= 1) & (lane[jf] == tl)
        back = np.where(has_fol, tkey - (L - 1) - key[jf].astype(np.int64) - 1, pos[c] - (L - 1) - self._prot[tl])
        ok = (gap_o > gap[c]) & (gap_o >= 0) & (back >= self._vmax[tl]) & (back >= 0)
        if self.lane_change_prob < 1.0:
            ok &= self._rng.random(c.size) < self.lane_change_prob
        c, tl, tkey = c[ok], tl[ok], tkey[ok]
        if c.size == 0:
            return
        self._lane = lane.copy()
        self._lane[c] = tl
        self._key = key.copy()
        self._key[c] = tkey.astype(key.dtype)
        self._assemble(None, None, sort=True)

    def _geometry(self, net) -> None:
        """Segment tables for a vectorised ``Edge.point_at``."""
        self._straight = all(len(e.shape) == 2 for e in net.edges)
        if self._straight:
            pts = np.array([e.shape for e in net.edges], dtype=float).reshape(-1, 2, 2)
            self._x0, self._y0 = pts[:, 0, 0], pts[:, 0, 1]
            self._ux = (pts[:, 1, 0] - pts[:, 0, 0]) / self._net_length
            self._uy = (pts[:, 1, 1] - pts[:, 0, 1]) / self._net_length
            return
        # Polylines scaled to the edge's length, as Edge.point_at does; segment
        # k of edge i spans [s0, s0 + len] edge metres, keyed i * span + s0.
        self._span = 2.0 * float(self._length.max()) + 1.0
        xs, ys, s0, seglen, seg_edge = [], [], [], [], []
        for i, e in enumerate(net.edges):
            p = np.asarray(e.shape, dtype=float)
            seg = np.hypot(*np.diff(p, axis=0).T)
            c = np.concatenate([[0.0], np.cumsum(seg)]) * (e.length / max(seg.sum(), 1e-12))
            xs.append(np.stack([p[:-1, 0], p[1:, 0]], axis=1))
            ys.append(np.stack([p[:-1, 1], p[1:, 1]], axis=1))
            s0.append(c[:-1])
            seglen.append(np.diff(c))
            seg_edge.append(np.full(len(seg), i))
        self._seg_x = np.concatenate(xs)
        self._seg_y = np.concatenate(ys)
        self._seg_s0 = np.concatenate(s0)
        self._seg_len = np.concatenate(seglen)
        self._seg_key = np.concatenate(seg_edge) * self._span + self._seg_s0

    def _xy(self, edge: np.ndarray, pos_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._straight:
            return self._x0[edge] + self._ux[edge] * pos_m, self._y0[edge] + self._uy[edge] * pos_m
        k = np.searchsorted(self._seg_key, edge * self._span + pos_m, side="right") - 1
        f = np.clip((pos_m - self._seg_s0[k]) / np.maximum(self._seg_len[k], 1e-12), 0.0, 1.0)
        x = self._seg_x[k, 0] + f * (self._seg_x[k, 1] - self._seg_x[k, 0])
        y = self._seg_y[k, 0] + f * (self._seg_y[k, 1] - self._seg_y[k, 0])
        return x, y

    # ------------------------------------------------------------ interface
    @property
    def time(self) -> float:
        """s, current simulated time."""
        return self._steps * self._dt if self._loaded else 0.0

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds, a whole number of ticks (``ConfigError`` otherwise)."""
        self._require()
        v.check("dt", dt, v.positive)
        k = int(round(dt / self._dt))
        if k < 1 or abs(k * self._dt - dt) > 1e-9 * max(1.0, dt):
            raise ConfigError(f"dt must be a whole number of the automaton's ticks ({self._dt} s), got {dt!r}")
        for _ in range(k):
            self._tick_once()

    def vehicles(self, columns: frozenset[str] | None = None, *, equipped_only: bool = False) -> VehicleStates:
        """Vehicles in the network, in lane order (not id order).

        The whole state is at hand, so every column and row is returned
        whatever ``columns`` and ``equipped_only`` ask for (the
        :class:`~v2i.traffic.base.TrafficBackend` contract allows it).
        """
        self._require()
        e = self._lane_edge[self._lane]
        ce = self._cell_e[e]
        pos_m = (self._key - self._lane_off[self._lane] + 1) * ce
        if self._stretched:
            pos_m = np.minimum(pos_m, self._net_length[e])
        x, y = self._xy(e, pos_m)
        return VehicleStates(
            id=self._vid.copy(),
            x=x,
            y=y,
            speed=self._v * ce / self._dt,
            edge=e.astype(np.int32),
            pos=pos_m,
            equipped=np.asarray(self._trips.equipped, dtype=bool)[self._vid],
            depart_time=self._log_in[self._vid],
        )

    def set_signal(self, junction: str, state: Mapping[str, str], links: str | None = None) -> None:
        """Show ``state`` (incoming edge id -> ``"G"``/``"y"``/``"r"``) at ``junction``."""
        self._require()
        j = self._net.junction(junction)
        for eid, colour in state.items():
            if eid not in j.incoming:
                raise ConfigError(
                    f"junction {junction!r}: {eid!r} is not one of its incoming edges ({', '.join(j.incoming)})"
                )
            if colour not in _SIG:
                raise ConfigError(
                    f"junction {junction!r}, edge {eid!r}: colour must be one of {', '.join(COLORS)}, got {colour!r}"
                )
        for eid, colour in state.items():
            self._set_edge_colour(self._net.edge_index[eid], _SIG[colour])
        if links is not None and self._lane_choice:
            self._link_signals(junction, links)

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far."""
        self._require()
        due = int(np.searchsorted(self._depart, self.time + _EPS, side="right"))
        return TrafficCounts(
            inserted=self._inserted,
            ended=self._ended,
            running=int(self._vid.size),
            waiting=due - self._inserted,
        )

    def trip_log(self) -> TripLog:
        """Insertion and arrival times (s) of every trip so far (nan where not yet)."""
        self._require()
        return TripLog(inserted=self._log_in.copy(), arrived=self._log_arr.copy())

    def close(self) -> None:
        """Drop the state; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._loaded = False
        for k in (*_STATE, "_pool"):
            self.__dict__.pop(k, None)

    # ------------------------------------------------------------- internals
    def _require(self) -> None:
        if self._closed:
            raise SimulationError("ca: the backend is closed")
        if not self._loaded:
            raise SimulationError("ca: call load() first")

    def _set_edge_colour(self, edge: int, code: int) -> None:
        f = int(self._lane_first[edge])
        self._sig[f : f + int(self._nlanes[edge])] = code

    def _edge_room(self, space: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Free cells at the start of each edge's roomiest lane, and that lane."""
        if not self._multi:
            return space, np.arange(space.size, dtype=np.int32)
        m = self._maxl
        within = np.arange(space.size) - np.repeat(self._lane_first, self._nlanes)
        comb = space.astype(np.int64) * m + (m - 1 - within)
        best = np.maximum.reduceat(comb, self._lane_first)
        room = best // m
        lane = self._lane_first + (m - 1 - best % m)
        return room.astype(np.int32), lane.astype(np.int32)

    def _tick_once(self) -> None:
        """One tick: lane changes, then the update rule, the edge crossings and arrivals, then insertions."""
        if self._multi and self.lane_change_prob > 0:
            self._change_lanes()
        n = self._vid.size
        t_new = (self._steps + 1) * self._dt
        first_new = np.full(self._n_lanes, -1, dtype=np.int32)
        self._steps += 1
        if self._kernel_pending and "numba" in sys.modules:
            self._kernel = self._pick_kernel()
        if n == 0:
            self._prot[:] = 0
            self._assemble(None, self._insert_lanes(t_new, first_new), sort=False)
            return
        if self._kernel is not None:
            self._tick_compiled(first_new, t_new)
            return
        gap, leads = self._gaps_and_leads()
        look = self._look_past_edge_end(leads)
        gap[leads.row] = look.gap
        speed = self._nagel_schreckenberg(gap)
        arriving, entering, entry_lane = self._edge_crossings(leads, look, speed)
        self._move(leads, speed, arriving, entering, entry_lane, first_new, t_new)

    def _tick_compiled(self, first_new: np.ndarray, t_new: float) -> None:
        """The update rule, edge crossings and move as :mod:`v2i.traffic.ca_kernel`'s kernels; draws as numpy's."""
        k = self._kernel
        n = self._vid.size
        if self.dawdle_prob > 0:  # the draw of _nagel_schreckenberg
            dawdle = self._rng.random(n, dtype=np.float32) < self.dawdle_prob
        else:
            dawdle = np.zeros(n, dtype=bool)
        speed, row, last, lane, to_end, arriving, goes, target, merge = k.rule(
            self._key, self._lane, self._v, self._rp, self._pool, self._sig, self._prot,
            self._Lc, self._lane_off, self._lane_first, self._nlanes, self._lane_edge,
            self._vmax, self._cell_l, dawdle, self.dawdle_prob > 0, self._a, self._veh, self._dt, self.decel, int(_BIG),
        )  # fmt: skip
        if merge:  # one entrant per target lane, drawn at random (as _edge_crossings)
            pri = self._rng.random(goes.size)
            o = np.lexsort((pri, target))
            keep = np.ones(goes.size, dtype=bool)
            keep[o[1:]] = target[o[1:]] != target[o[:-1]]
            lose = goes[~keep]
            speed[row[lose]] = to_end[lose]
            goes, target = goes[keep], target[keep]
        leads = _Leads(row=row, last=last, lane=lane)
        self._move(leads, speed, arriving, goes, target.astype(np.int32), first_new, t_new)

    def _gaps_and_leads(self) -> tuple[np.ndarray, _Leads]:
        """Free cells ahead of every vehicle (to its leader's rear) and each occupied lane's lead and last vehicle.

        Rows are sorted by (lane, position): a vehicle's leader is the next row.
        The lead vehicles' gaps are set by :meth:`_look_past_edge_end`.
        """
        n = self._vid.size
        lane, key = self._lane, self._key
        same_lane = lane[1:] == lane[:-1]
        gap = np.empty(n, dtype=key.dtype)
        np.subtract(key[1:], key[:-1], out=gap[:-1])
        gap[:-1] -= self._veh
        is_lead = np.empty(n, dtype=bool)
        np.logical_not(same_lane, out=is_lead[:-1])
        is_lead[-1] = True
        lead_row = np.flatnonzero(is_lead)  # most downstream vehicle of each occupied lane
        last_row = np.empty_like(lead_row)  # most upstream vehicle of the same lanes
        last_row[0] = 0
        last_row[1:] = lead_row[:-1] + 1
        return gap, _Leads(row=lead_row, last=last_row, lane=lane[lead_row])

    def _look_past_edge_end(self, leads: _Leads) -> _LookAhead:
        """What each lead vehicle sees past its edge's end: the light, its next lane and the room there."""
        veh_cells = self._veh
        key, v = self._key, self._v
        lane = leads.lane
        # room at the start of every lane (before the move)
        protected = self._prot
        lane_off = self._lane_off[lane]
        space = self._Lc - protected
        space[lane] = key[leads.last] - lane_off - (veh_cells - 1)
        room, best_lane = self._edge_room(space)
        if self._lane_choice:  # enter the next edge on a lane serving the turn after it
            room, best_lane = self._group_room(space)
        to_end = self._Lc[lane] - 1 - (key[leads.row] - lane_off)
        next_edge = self._pool[self._rp[leads.row] + 1]
        at_dest = next_edge < 0
        if self._lane_choice:
            next_edge = np.where(at_dest, -1, self._gpool[self._rp[leads.row] + 1])
        signal = self._sig[lane]
        movement = None
        if self._lane_choice:  # the light of the vehicle's own movement, where the light says
            # the movement taken at this stop line: the lane group of the current route position
            movement = np.where(at_dest, -1, self._gpool[self._rp[leads.row]] - self._n_e)
            movement = np.where(movement >= 0, movement, -1)
            has_mv = movement >= 0
            mv_sig = self._mv_sig[np.maximum(movement, 0)]
            signal = np.where(has_mv & (mv_sig >= 0), mv_sig, signal).astype(signal.dtype)
        overhang = protected[lane]  # cells of this lane's start still under a vehicle that left it
        blocked = (signal == 2) | (overhang > 0)
        yellow = signal == 1
        if yellow.any():
            speed_m = v[leads.row] * self._cell_l[lane] / self._dt
            # one cell of slack: the front is known to the cell
            can_stop = speed_m * speed_m / (2.0 * self.decel) <= (to_end + 1) * self._cell_l[lane] + _EPS
            blocked |= yellow & can_stop
        if movement is not None and self.critical_gap > 0:
            blocked |= self._must_yield(leads, movement, to_end, blocked | at_dest)
        entry = None
        lead_room = room[next_edge]
        if self._lane_choice and self._lc_key.size:
            lead_room, entry = self._connected_entry(lane, next_edge, at_dest, space, lead_room, best_lane)
        lead_gap = np.where(blocked, to_end - overhang, to_end + lead_room)
        closed = (signal == 2) | (yellow & blocked)
        if closed.any():
            # approach a closed line at a speed from which a comfortable stop
            # is still possible after this tick (Gipps' safe speed towards a
            # standing obstacle), creeping up to it at one cell per tick
            ci = np.flatnonzero(closed)
            cell = self._cell_l[lane[ci]]
            b_dt = self.decel * self._dt
            safe_m = b_dt * (np.sqrt(1.0 + 2.0 * to_end[ci] * cell / (b_dt * self._dt)) - 1.0)
            safe_cells = np.maximum(np.floor(safe_m * self._dt / cell + _EPS), 1).astype(lead_gap.dtype)
            lead_gap[ci] = np.minimum(lead_gap[ci], safe_cells)
        lead_gap[at_dest & (overhang == 0)] = _BIG  # leaves at its destination's end
        return _LookAhead(
            gap=lead_gap, to_end=to_end, next_edge=next_edge, at_dest=at_dest, best_lane=best_lane, entry=entry
        )

    def _connected_entry(self, lane, group, at_dest, space, room, best_lane):
        """Room and lane of each lead vehicle's entry: the roomiest lane of its next group its own lane connects to.

        The net's lane connections say which lanes of the next edge a lane
        reaches (lane 0 of a widening to lanes 0 and 1, for instance); among
        those that also serve the turn after it (the group), the one with the
        most room at its start, the lowest index on a tie. A lead vehicle
        whose lane reaches none of the group's lanes takes the group's
        roomiest lane, as without lane connections.
        """
        g = np.maximum(group, 0)
        nb = self._g_edge_to[g]
        key = lane.astype(np.int64) * self._n_e + nb
        k = np.minimum(np.searchsorted(self._lc_key, key), self._lc_key.size - 1)
        mask = np.where((self._lc_key[k] == key) & ~at_dest, self._lc_mask[k], 0)
        m = self._maxl
        w = np.arange(m)
        ok = self._g_allowed[g] & (((mask[:, None] >> w) & 1) == 1) & (w < self._nlanes[nb][:, None])
        first = self._lane_first[nb]
        lanes = np.minimum(first[:, None] + w, self._n_lanes - 1)
        comb = np.where(ok, space[lanes].astype(np.int64) * m + (m - 1 - w), np.iinfo(np.int64).min)
        best = comb.max(axis=1)
        has = ok.any(axis=1)  # (a lane's room may be negative: a vehicle still entering it)
        w_best = m - 1 - best % m
        room = np.where(has, best // m, room).astype(room.dtype)
        entry = np.where(has, first + w_best, best_lane[g]).astype(np.int32)
        return room, entry

    def _must_yield(self, leads: _Leads, movement: np.ndarray, to_end: np.ndarray, stopped: np.ndarray) -> np.ndarray:
        """Lead vehicles that must let a conflicting vehicle pass first (gap acceptance, see ``critical_gap``)."""
        k = np.maximum(movement, 0)
        yields = (movement >= 0) & self._mv_has_foes[k] & (self._mv_minor[k] | self._mv_perm[k])
        if not yields.any():
            return yields
        # s until each approach's first free lead vehicle reaches its node
        speed = self._v[leads.row] * self._cell_l[leads.lane] / self._dt
        dist = (to_end + 1) * self._cell_l[leads.lane]
        eta = np.where(~stopped & (speed > 0), dist / np.maximum(speed, 1e-9), np.inf)
        edge_eta = np.full(self._n_e, np.inf)
        np.minimum.at(edge_eta, self._lane_edge[leads.lane], eta)
        yk = np.flatnonzero(yields)
        mk = k[yk]
        first = self._mv_foes_first[mk]
        count = np.diff(np.r_[self._mv_foes_first, self._mv_foes.size])[mk]
        foe = self._mv_foes[np.repeat(first, count) + _ranks(count)]
        owner = np.repeat(np.arange(yk.size), count)
        soonest = np.full(yk.size, np.inf)
        np.minimum.at(soonest, owner, edge_eta[foe])
        out = np.zeros(movement.size, bool)
        out[yk] = soonest < self.critical_gap
        return out

    def _nagel_schreckenberg(self, gap: np.ndarray) -> np.ndarray:
        """New speeds (cells/tick): accelerate, brake to the gap, dawdle."""
        a = self._a
        speed = self._v + a
        np.minimum(speed, self._vmax_all if self._vmax_all else self._vmax[self._lane], out=speed)
        np.minimum(speed, gap, out=speed)
        if self.dawdle_prob > 0:
            slow = (self._rng.random(speed.size, dtype=np.float32) < self.dawdle_prob).astype(speed.dtype)
            slow *= a
            speed -= slow
            np.maximum(speed, 0, out=speed)
        return speed

    def _edge_crossings(self, leads: _Leads, look: _LookAhead, speed: np.ndarray):
        """Lead vehicles that arrive, and those that enter their next edge (one per target lane, a merge drawn at random).

        Returns the indices (into the leads) of arrivals and of entrants, and
        each entrant's new lane; entrants' speeds are capped in ``speed``.
        """
        lead_speed = speed[leads.row]
        over = lead_speed > look.to_end
        arriving = np.flatnonzero(over & look.at_dest)
        crossing = over & ~look.at_dest
        entering = np.zeros(0, dtype=np.int64)
        entry_lane = np.zeros(0, dtype=np.int32)
        if crossing.any():
            ck = np.flatnonzero(crossing)
            to_end = look.to_end[ck]
            target = look.best_lane[look.next_edge[ck]] if look.entry is None else look.entry[ck]
            # enter the next edge at no more than its speed limit
            capped = np.maximum(to_end, np.minimum(lead_speed[ck], self._vmax[target]))
            goes = np.flatnonzero(capped > to_end)
            if goes.size > 1:
                tg = target[goes]
                srt = np.sort(tg)
                if np.any(srt[1:] == srt[:-1]):
                    # merge: one entrant per target lane, drawn at random
                    pri = self._rng.random(goes.size)
                    o = np.lexsort((pri, tg))
                    keep = np.ones(goes.size, dtype=bool)
                    keep[o[1:]] = tg[o[1:]] != tg[o[:-1]]
                    capped[goes[~keep]] = to_end[goes[~keep]]
                    goes = goes[keep]
            speed[leads.row[ck]] = capped
            entering = ck[goes]
            entry_lane = target[goes]
        return arriving, entering, entry_lane

    def _move(self, leads: _Leads, speed, arriving, entering, entry_lane, first_new, t_new) -> None:
        """Move every vehicle, put entrants on their new lane, record arrivals, insert, restore the order."""
        if self._kernel is not None and self._simple_insert:
            self._finish_compiled(leads, speed, arriving, entering, entry_lane, first_new, t_new)
            return
        n = self._vid.size
        win = leads.row[entering]
        if self._kernel is not None:
            self.__dict__["_prot"] = prot = np.zeros(self._n_lanes, dtype=np.int32)
            key_new, lane = self._kernel.move(
                self._key, self._lane, self._rp, self._prev, speed, leads.row, leads.last, leads.lane,
                arriving, entering, entry_lane, self._lane_off, self._Lc, self._veh, first_new, prot,
            )  # fmt: skip
        else:
            key_new, lane = self._move_numpy(leads, speed, arriving, entering, entry_lane, first_new)
        d = self.__dict__
        d["_v"] = speed
        d["_key"] = key_new
        d["_lane"] = lane
        keep_idx = None
        if arriving.size:
            arrive = leads.row[arriving]
            self._log_arr[self._vid[arrive]] = t_new
            self._ended += int(arrive.size)
            mask = np.ones(n, dtype=bool)
            mask[arrive] = False
            keep_idx = mask.nonzero()[0]
        self._assemble(keep_idx, self._insert_lanes(t_new, first_new, keep_idx), sort=bool(win.size))

    def _finish_compiled(self, leads: _Leads, speed, arriving, entering, entry_lane, first_new, t_new) -> None:
        """:meth:`_move`, its arrivals, :meth:`_insert` and :meth:`_assemble` as one kernel call (``ca_kernel.finish``)."""
        vid, lane, key, v, rp, prev, prot, pool, pool_n, n_arr, n_ins = self._kernel.finish(
            self._key, self._lane, speed, self._rp, self._prev, self._vid, leads.row, leads.last, leads.lane,
            arriving, entering, entry_lane, first_new, t_new, self._log_arr,
            self._q_head, self._q_edge, self._q_ptr, self._q_end, self._q_dep, self._q_rows, self._Lc, self._veh,
            self._t_orig, self._t_dest, self._lane_off, self._tt_free, self._lane_edge, self._cell_l, self._dt,
            self._length, self._vfree, self._nlanes, float(self.jam_speed), float(self.vehicle_length),
            self._router._indptr, self._router._indices, self._router._ex, self._router._ey,
            self._pool, self._pool_n, self._log_in,
        )  # fmt: skip
        d = self.__dict__  # past attrs' validating __setattr__, as _assemble
        d["_vid"], d["_lane"], d["_key"], d["_v"], d["_rp"], d["_prev"], d["_prot"] = vid, lane, key, v, rp, prev, prot
        self._pool = pool
        self._pool_n = pool_n
        self._ended += n_arr
        self._inserted += n_ins

    def _move_numpy(self, leads: _Leads, speed, arriving, entering, entry_lane, first_new):
        """The new keys and lanes after the move; entrants' route position and previous lane, ``first_new`` and the protected cells updated."""
        veh_cells = self._veh
        lane = self._lane
        key_new = self._key + speed
        win = leads.row[entering]
        if win.size:
            from_lane = leads.lane[entering]
            key_new[win] += self._lane_off[entry_lane] - (self._lane_off[from_lane] + self._Lc[from_lane])
            self._prev[win] = from_lane
            self._rp[win] += 1
            lane = lane.copy()
            lane[win] = entry_lane
        # first vehicle of each lane after the move: an entrant, else the old
        # first if it is still there (only a lane's single vehicle can leave it)
        left = np.zeros(leads.row.size, dtype=bool)
        left[arriving] = True
        left[entering] = True
        stay = ~(left & (leads.last == leads.row))
        cand = np.concatenate([leads.last[stay], win])
        cand_lane = np.concatenate([leads.lane[stay], entry_lane])
        cand_pos = (key_new[cand] - self._lane_off[cand_lane]).astype(np.int32)
        first_new[cand_lane] = cand_pos
        # rear overhang of vehicles that just entered a lane, on the lane they
        # left (such a vehicle is the first of its new lane)
        self._prot = np.zeros(self._n_lanes, dtype=np.int32)
        hang = (cand_pos < veh_cells - 1) & (self._prev[cand] >= 0)
        if hang.any():
            np.maximum.at(self._prot, self._prev[cand[hang]], (veh_cells - 1) - cand_pos[hang])
        return key_new, lane

    def _insert_lanes(self, t: float, first_new: np.ndarray, keep: np.ndarray | None = None):
        """:meth:`_insert`, and on a SUMO network's multi-lane origins up to one vehicle per lane and tick.

        On the built-in networks (no lane connections) one vehicle per origin
        edge and tick, as before. ``first_new`` is updated for the lanes filled.
        """
        self._tick_new = []
        new = self._insert(t, first_new, keep)
        if new is None or not (self._lane_choice and self._multi):
            return new
        parts = [new]
        for _ in range(self._maxl - 1):
            first_new[parts[-1]["_lane"]] = self._veh - 1  # the entrant's front: the lane is full at its start
            more = self._insert(t, first_new, keep)
            if more is None:
                break
            parts.append(more)
        if len(parts) == 1:
            return new
        return {k: np.concatenate([p[k] for p in parts]) for k in _STATE}

    def _insert(self, t: float, first_new: np.ndarray, keep: np.ndarray | None = None):
        """New vehicles due by ``t`` whose origin has room (``None`` if none).

        ``keep``: rows still in the network (None: all), for the travel times.
        """
        ptr = self._q_ptr
        due = self._q_head <= t + _EPS
        if not due.any():
            return None
        L = self._veh
        qi = due.nonzero()[0]
        placed = None
        simple = self._rules is None and not self._multi and not self._lane_choice
        if self._kernel is not None and self._simple_insert:
            return self._insert_compiled(t, first_new, keep)
        if simple:  # one lane per edge, lane index = edge index: the room of the due heads' lanes only
            e = self._q_edge[qi]
            f = first_new[e]
            qi = qi[np.where(f >= 0, f - (L - 1), self._Lc[e] - self._prot[e]) >= L]
        else:
            space = np.where(first_new >= 0, first_new - (L - 1), self._Lc - self._prot)
            room, best = self._edge_room(space)
        if self._rules is None:
            if not simple:
                qi = qi[room[self._q_edge[qi]] >= L]
            if qi.size == 0:
                return None
            rows = self._q_rows[ptr[qi]]
            orig = self._t_orig[rows]
            dest = self._t_dest[rows]
            flat, lens = self._insertion_routes(rows, orig, dest, keep)
        else:
            got = self._select_with_rules(qi, space, room, keep)
            if got is None:
                return None
            qi, rows, orig, dest, flat, lens, placed = got
        p = self._q_ptr[qi] + 1
        self._q_ptr[qi] = p
        self._q_head[qi] = np.where(p < self._q_end[qi], self._q_dep[np.minimum(p, self._q_dep.size - 1)], np.inf)
        # each route followed by a -1 end marker
        ends = np.cumsum(lens + 1)
        beg = self._pool_n + ends - (lens + 1)
        need = self._pool_n + int(ends[-1])
        block = np.insert(flat, np.cumsum(lens), -1)
        if need > self._pool.size:
            grown = np.zeros(max(need, 2 * self._pool.size), dtype=np.int32)
            grown[: self._pool_n] = self._pool[: self._pool_n]
            self._pool = grown
            if self._lane_choice:
                g2 = np.zeros(grown.size, dtype=np.int32)
                g2[: self._pool_n] = self._gpool[: self._pool_n]
                self._gpool = g2
        self._pool[self._pool_n : need] = block
        if self._lane_choice:
            gblock = np.full(block.size, -1, dtype=np.int32)
            gblock[np.repeat(beg - self._pool_n, lens) + _ranks(lens)] = self._route_groups(flat, lens)
            self._gpool[self._pool_n : need] = gblock
        self._pool_n = need
        self._log_in[rows] = t
        self._inserted += int(rows.size)
        k = rows.size
        lanes = orig.astype(np.int32) if simple else best[orig].astype(np.int32)
        if self._lane_choice:  # a lane serving the first turn, where it has room
            g0 = self._gpool[beg]
            room_g, best_g = self._group_room(space)
            lanes = np.where(room_g[g0] >= L, best_g[g0], lanes).astype(np.int32)
        keys = (self._lane_off[lanes] + (L - 1)).astype(self._kdt)
        speeds = np.zeros(k, dtype=self._kdt)
        if placed is not None:  # SUMO's depart attributes: lane, front cell and speed as placed
            m, p_lane, p_front, p_speed = placed
            lanes[m] = p_lane
            keys[m] = (self._lane_off[p_lane] + p_front).astype(self._kdt)
            speeds[m] = p_speed
            self._tick_new.append((keys.astype(np.int64), speeds.astype(np.int64)))
        return {
            "_vid": rows.astype(np.int64),
            "_lane": lanes,
            "_key": keys,
            "_v": speeds,
            "_rp": beg.astype(np.int64),
            "_prev": np.full(k, -1, dtype=np.int32),
        }

    def _insert_compiled(self, t: float, first_new: np.ndarray, keep: np.ndarray | None):
        """:meth:`_insert` on one-lane edges without depart rules or given routes, as one kernel call."""
        all_rows = keep is None
        rows, lanes, keys, speeds, rp, prev, pool, pool_n = self._kernel.insert(
            t, self._q_head, self._q_edge, self._q_ptr, self._q_end, self._q_dep, self._q_rows, first_new,
            self._Lc, self._prot, self._veh, self._t_orig, self._t_dest, self._lane_off,
            self._tt_free, self._lane, self._v, self._q_rows[:0] if all_rows else keep, all_rows,
            self._lane_edge, self._cell_l, self._dt, self._length, self._vfree, self._nlanes,
            float(self.jam_speed), float(self.vehicle_length),
            self._router._indptr, self._router._indices, self._router._ex, self._router._ey,
            self._pool, self._pool_n, self._log_in,
        )  # fmt: skip
        if rows.size == 0:
            return None
        self._pool = pool
        self._pool_n = pool_n
        self._inserted += int(rows.size)
        return {"_vid": rows, "_lane": lanes, "_key": keys, "_v": speeds, "_rp": rp, "_prev": prev}

    def _insertion_routes(self, rows, orig, dest, keep):
        """Routes of the vehicles inserted now: as the route files give them, else the fastest now."""
        if self._has_given:
            return self._routes_with_given(rows, orig, dest, keep)
        return self._router.routes(self._travel_times(keep), orig, dest, compiled=self._kernel is not None)

    def _select_with_rules(self, qi, space, room, keep):
        """The due queue heads that enter now, SUMO's depart attributes applied (:mod:`v2i.traffic.ca_depart`).

        Heads without attributes enter as without rules (rear at the start of
        the roomiest lane, speed 0, if it has room); the others are placed one
        by one on the lane their ``departLane`` gives, at their ``departPos``
        and ``departSpeed``, or wait. Returns the entering heads (queue
        indices, trip rows, origins, destinations, routes) and the placement
        of those with attributes (mask, lane, front cell in the lane, speed),
        or None if none enters.
        """
        L = self._veh
        rules = self._rules
        rows = self._q_rows[self._q_ptr[qi]]
        special = rules.special[rows]
        qi = qi[special | (room[self._q_edge[qi]] >= L)]
        if qi.size == 0:
            return None
        rows = self._q_rows[self._q_ptr[qi]]
        special = rules.special[rows]
        orig = self._t_orig[rows]
        dest = self._t_dest[rows]
        flat, lens = self._insertion_routes(rows, orig, dest, keep)
        starts = np.cumsum(lens) - lens
        if self._lane_choice:
            room_g, best_g = self._group_room(space)
            g0 = self._route_groups(flat, lens)[starts]
        _, best_e = self._edge_room(space)
        kept = keep if keep is not None else slice(None)
        prev = [p for p in self._tick_new]
        occ = LaneOccupancy(
            np.concatenate([self._key[kept].astype(np.int64), *[k for k, _ in prev]]),
            np.concatenate([self._v[kept].astype(np.int64), *[v for _, v in prev]]),
            self._lane_off,
            self._Lc,
            self._prot,
            L,
        )
        u = self._rules_u
        ok = ~special
        p_lane, p_front, p_speed = [], [], []
        for i in np.flatnonzero(special).tolist():
            r, e = int(rows[i]), int(orig[i])
            f, nl = int(self._lane_first[e]), int(self._nlanes[e])
            lk = int(rules.lane_kind[r])
            if lk == LANE_GIVEN:
                lane = f + min(int(rules.lane_value[r]), nl - 1)
            elif lk == LANE_FREE:
                counts = [occ.count(f + w) for w in range(nl)]
                lane = f + int(np.argmin(counts))
            elif lk == LANE_RANDOM:
                lane = f + min(int(u[r, 1] * nl), nl - 1)
            else:  # LANE_BEST: the roomiest lane serving the first turn
                lane = int(best_g[g0[i]]) if self._lane_choice else int(best_e[e])
            vmax = int(self._vmax[lane])
            sk = int(rules.speed_kind[r])
            if sk == SPEED_ZERO:
                v0 = 0
            elif sk == SPEED_GIVEN:
                v0 = int(np.floor(rules.speed_value[r] * self._dt / self._cell_l[lane] + _EPS))
            elif sk == SPEED_RANDOM:
                v0 = int(u[r, 0] * (vmax + 1))
            elif sk in (SPEED_AVG, SPEED_LAST):
                _, on_lane = occ.lane(lane)
                v0 = vmax if on_lane.size == 0 else int(on_lane.mean() if sk == SPEED_AVG else on_lane[0])
            else:  # max, desired, speedLimit: the automaton's drivers aim at the limit
                v0 = vmax
            got = occ.place(
                lane,
                int(rules.pos_kind[r]),
                float(rules.pos_value[r]),
                float(self._cell_l[lane]),
                min(max(v0, 0), vmax),
                sk in ADAPTED,
                float(u[r, 2]) if u is not None else 0.0,
            )
            if got is None:
                continue
            ok[i] = True
            p_lane.append(lane)
            p_front.append(got[0])
            p_speed.append(got[1])
            occ.add(int(self._lane_off[lane]) + got[0], got[1])
        if not ok.any():
            return None
        if not ok.all():
            keep_pos = np.repeat(ok, lens)
            flat, lens = flat[keep_pos], lens[ok]
            qi, rows, orig, dest, special = qi[ok], rows[ok], orig[ok], dest[ok], special[ok]
        placed = (
            special,
            np.array(p_lane, np.int32),
            np.array(p_front, np.int64),
            np.array(p_speed, np.int64),
        )
        return qi, rows, orig, dest, flat, lens, placed

    def _routes_with_given(self, rows, orig, dest, keep):
        """Routes of inserted ``rows``: as the route files give them, else the fastest now."""
        glen = self._given_len[rows]
        given = glen > 0
        lens = glen.copy()
        routed = np.flatnonzero(~given)
        flat_r = np.zeros(0, np.int32)
        if routed.size:
            flat_r, lens_r = self._router.routes(
                self._travel_times(keep), orig[routed], dest[routed], compiled=self._kernel is not None
            )
            lens[routed] = lens_r
        start = np.cumsum(lens) - lens
        flat = np.empty(int(lens.sum()), np.int32)
        if routed.size:
            lr = lens[routed]
            flat[np.repeat(start[routed], lr) + _ranks(lr)] = flat_r
        gi = np.flatnonzero(given)
        if gi.size:
            lg = glen[gi]
            src = np.repeat(self._given_at[rows[gi]], lg) + _ranks(lg)
            flat[np.repeat(start[gi], lg) + _ranks(lg)] = self._given_flat[src]
        return flat, lens

    def _assemble(self, keep: np.ndarray | None, new, sort: bool) -> None:
        """Drop arrived rows, append inserted ones, restore the (lane, position) order.

        Every state array is rewritten at most once: one gather with the
        kept rows in key order.
        """
        d = self.__dict__  # the state written past attrs' validating __setattr__ (a Python call per write)
        if new is not None:
            n0 = d["_vid"].size
            for k in _STATE:
                d[k] = np.concatenate((d[k], new[k]))
            if keep is not None:
                keep = np.concatenate((keep, np.arange(n0, n0 + new["_vid"].size)))
            sort = True
        idx = keep
        if sort and d["_vid"].size > 1:
            key = d["_key"] if keep is None else d["_key"][keep]
            if not (key[1:] > key[:-1]).all():
                order = key.argsort(kind="stable")
                idx = order if keep is None else keep[order]
        if idx is not None:
            for k in _STATE:
                d[k] = d[k].take(idx)

    def _travel_times(self, keep: np.ndarray | None = None) -> np.ndarray:
        """s, current travel time of each edge for routing (see the module doc)."""
        if self._kernel is not None:
            rows = np.arange(self._vid.size) if keep is None else keep
            return self._kernel.travel_times(
                self._tt_free, self._lane, self._v, rows, self._lane_edge, self._cell_l, self._dt,
                self._length, self._vfree, self._nlanes, float(self.jam_speed), float(self.vehicle_length),
            )  # fmt: skip
        tt = self._tt_free.copy()
        lane = self._lane if keep is None else self._lane[keep]
        vel = self._v if keep is None else self._v[keep]
        if lane.size == 0:
            return tt
        e = self._lane_edge[lane]
        n_e = tt.size
        cnt = np.bincount(e, minlength=n_e)
        spd = np.bincount(e, weights=vel * self._cell_l[lane] / self._dt, minlength=n_e)
        occ = np.flatnonzero(cnt)
        vbar = np.maximum(spd[occ] / cnt[occ], self.jam_speed)
        q = np.minimum(self._length[occ], cnt[occ] * self.vehicle_length / self._nlanes[occ])
        slow = (self._length[occ] - q) / self._vfree[occ] + q / np.minimum(vbar, self._vfree[occ])
        tt[occ] = slow
        return tt


__all__ = ["CellularAutomaton"]
