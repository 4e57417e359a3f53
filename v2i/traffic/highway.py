"""A kinematic traffic backend on highway-env: IDM car following, MOBIL lane changes.

Between the automaton (fast, coarse) and SUMO (detailed, heavy), this backend
lets a user ask whether a conclusion depends on the car-following model. See
``docs/backends.md`` (section "Traffic: highway-env") for the model, its parameters and
its measured agreement with the other backends.

Network
-------
Every lane of every edge of the Scenario becomes a highway-env lane
(``StraightLane`` for a straight edge, ``PolyLaneFixedWidth`` for a polyline,
lanes side by side, ``AbstractLane.DEFAULT_WIDTH`` apart) of a highway-env
``RoadNetwork`` keyed by the edge's end nodes, held in :attr:`HighwayEnvBackend.road`
(a highway-env ``Road``) for highway-env's own tools. Positions are reported on
the edge's centre line, as the automaton does.

Vehicles
--------
highway-env's ``IDMVehicle`` is one Python object per vehicle, and its
``Road.neighbour_vehicles`` scans every vehicle for every vehicle: 600 of them
on 20 lanes run about 150 vehicle-substeps/s (``benchmarks/highway.py
--objects 600``), some 0.1 s per vehicle and simulated second at 15 Hz. So
the vehicles here are columns of numpy arrays sorted by (lane, position),
a vehicle's leader is the
next row, and every substep evaluates highway-env's equations for all vehicles
at once with highway-env's parameters (:class:`IDMParameters`: the values of
``highway_env.vehicle.behavior.IDMVehicle`` and
``highway_env.vehicle.kinematics.Vehicle``, v1.12):

* IDM (Treiber, Hennecke & Helbing, Phys. Rev. E 62, 2000), as in
  ``IDMVehicle.acceleration`` and ``IDMVehicle.desired_gap``::

      a = A [1 - (v / v0)^delta - (d* / d)^2]
      d* = d0 + max(0, v T + v (v - v_lead) / (2 sqrt(A B)))

  with ``A = COMFORT_ACC_MAX`` (3 m/s^2), ``B = -COMFORT_ACC_MIN`` (5 m/s^2),
  ``T = TIME_WANTED`` (1.5 s), ``d0 = DISTANCE_WANTED`` (10 m, front to front:
  5 m of gap plus ``LENGTH`` 5 m), ``delta = DELTA`` (4), ``d`` the
  front-to-front distance to the leader (highway-env's ``lane_distance_to``)
  and ``v0`` the edge's speed limit (highway-env clips the target speed to the
  lane's limit); the command is clipped to ``[-ACC_MAX, ACC_MAX]``
  (6 m/s^2). The ``max(0, .)`` is Treiber's form: highway-env omits it, which
  makes a much faster leader look close.
* Integration as ``Vehicle.step``: the position advances with the speed at
  the start of the substep, then the speed with the acceleration; speeds are
  kept in ``[0, speed limit]`` (no reversing). The substep is
  ``1 / frequency`` (default 15 Hz, highway-env's ``simulation_frequency``).
* MOBIL (Kesting, Treiber & Helbing, Transp. Res. Rec. 1999, 2007) on edges
  with several lanes, as ``IDMVehicle.mobil``: every ``LANE_CHANGE_DELAY``
  (1 s) a moving vehicle (speed >= 1 m/s) moves to an adjacent lane when the
  new follower would brake at most ``LANE_CHANGE_MAX_BRAKING_IMPOSED``
  (2 m/s^2) and its own gain plus ``POLITENESS`` (0) times the followers'
  is at least ``LANE_CHANGE_MIN_ACC_GAIN`` (0.2 m/s^2). All lanes of an edge
  lead to all its next edges, so the route never forces a lane. A change is
  instantaneous (positions are on the centre line); two vehicles never change
  into the same gap in one substep.

Junctions
---------
The lead vehicle of a lane looks past the end of its edge: its leader is the
last vehicle on the lane of its next edge with the most room (the one it will
enter), and on its destination edge it leaves the network when its front
passes the end (lights do not apply there, as in SUMO). A closed stop line
is a standing obstacle whose rear is at the line, as highway-env's road
objects are (``LENGTH`` long, so the IDM distance is the distance to the line
plus ``LENGTH`` and a queue's first vehicle stands ``d0 - LENGTH`` = 5 m
before the line), and a hard wall: no front passes it. Red
closes the line; yellow closes it for a vehicle that can stop with the
comfortable deceleration ``B`` (``v^2 / (2 B) <= distance``), and the others
go on as on green. A vehicle entering an edge takes at most that edge's speed
limit. When two lead vehicles would enter the same lane in one substep, the
one further past its line goes and the other stops at its line.

Demand and routing
------------------
At ``load`` and at the end of every step each origin edge inserts the
first due vehicle of its queue, at speed 0 with its rear at the edge's start,
on the lane with the most room, if the first vehicle there is at least
``d0`` ahead of the new one's front; due vehicles that could not enter wait.
A vehicle is routed at insertion on the fastest path given the current edge
travel times (:class:`~v2i.routing.EdgeRouter`): an edge costs its length
over the mean speed of its vehicles, that speed kept between ``jam_speed``
and the limit (an empty edge: its free-flow time).

The trip log holds the insertion and arrival times; an arrival carries the
end time of the step in which the front passed the destination's end, as
with the automaton and SUMO (the substeps are the integration, the step is
what the run observes).
"""

from __future__ import annotations

from collections.abc import Mapping

import attrs
import numpy as np

from .. import validate as v
from ..errors import BackendUnavailable, ConfigError, SimulationError
from ..routing import EdgeRouter
from ..scenario import Scenario, Trips
from .base import COLORS, GREEN, RED, YELLOW, TrafficCounts, TripLog, VehicleStates

_SIG = {GREEN: 0, YELLOW: 1, RED: 2}
_EPS = 1e-9
_FAR = 1e12  # m, "no leader"
#: Per-vehicle state arrays, all in the same row order (by lane, then position).
_STATE = ("_vid", "_lane", "_pos", "_v", "_rp", "_timer")


def _import_highway_env():
    try:
        from highway_env.road.lane import AbstractLane, PolyLaneFixedWidth, StraightLane
        from highway_env.road.road import Road, RoadNetwork
        from highway_env.vehicle.behavior import IDMVehicle
    except ImportError as e:
        raise BackendUnavailable(
            "the highway backend needs highway-env: pip install 'v2i[highway]' (or pip install highway-env)"
        ) from e
    return AbstractLane, PolyLaneFixedWidth, StraightLane, Road, RoadNetwork, IDMVehicle


@attrs.frozen(kw_only=True)
class IDMParameters:
    """IDM and MOBIL parameters; the defaults are highway-env's (``IDMVehicle``, v1.12).

    Attributes
    ----------
    acc_max : float
        m/s^2, bound of the acceleration command (``ACC_MAX``, 6).
    comfort_acc_max : float
        m/s^2, IDM's maximum acceleration ``A`` (``COMFORT_ACC_MAX``, 3).
    comfort_acc_min : float
        m/s^2, minus IDM's comfortable deceleration ``B`` (``COMFORT_ACC_MIN``, -5).
    distance_wanted : float
        m, jam distance, front to front (``DISTANCE_WANTED``, 5 + ``LENGTH``).
    time_wanted : float
        s, desired time gap (``TIME_WANTED``, 1.5).
    delta : float
        Exponent of the speed term (``DELTA``, 4).
    length : float
        m, vehicle length (``Vehicle.LENGTH``, 5).
    politeness : float
        MOBIL politeness (``POLITENESS``, 0).
    lane_change_min_acc_gain : float
        m/s^2, MOBIL's threshold (``LANE_CHANGE_MIN_ACC_GAIN``, 0.2).
    lane_change_max_braking_imposed : float
        m/s^2, MOBIL's safety bound (``LANE_CHANGE_MAX_BRAKING_IMPOSED``, 2).
    lane_change_delay : float
        s, between two lane-change decisions of a vehicle (``LANE_CHANGE_DELAY``, 1).
    """

    acc_max: float = attrs.field(default=6.0, validator=v.positive)
    comfort_acc_max: float = attrs.field(default=3.0, validator=v.positive)
    comfort_acc_min: float = attrs.field(default=-5.0)
    distance_wanted: float = attrs.field(default=10.0, validator=v.positive)
    time_wanted: float = attrs.field(default=1.5, validator=v.non_negative)
    delta: float = attrs.field(default=4.0, validator=v.positive)
    length: float = attrs.field(default=5.0, validator=v.positive)
    politeness: float = attrs.field(default=0.0, validator=v.non_negative)
    lane_change_min_acc_gain: float = attrs.field(default=0.2)
    lane_change_max_braking_imposed: float = attrs.field(default=2.0, validator=v.positive)
    lane_change_delay: float = attrs.field(default=1.0, validator=v.positive)

    def __attrs_post_init__(self) -> None:
        if not self.comfort_acc_min < 0:
            raise ConfigError(f"comfort_acc_min must be < 0 (a deceleration), got {self.comfort_acc_min!r}")
        if self.distance_wanted < self.length:
            raise ConfigError(
                f"distance_wanted ({self.distance_wanted} m, front to front) must be at least "
                f"the vehicle length ({self.length} m)"
            )

    @classmethod
    def from_highway_env(cls) -> IDMParameters:
        """The values ``highway_env.vehicle.behavior.IDMVehicle`` holds now.

        highway-env's own environments may change them (its intersection
        environment sets ``DISTANCE_WANTED`` 7, ``COMFORT_ACC_MAX`` 6 and
        ``COMFORT_ACC_MIN`` -3 on the class), which is why the defaults are
        fixed values rather than read at load.
        """
        *_, c = _import_highway_env()
        return cls(
            acc_max=float(c.ACC_MAX),
            comfort_acc_max=float(c.COMFORT_ACC_MAX),
            comfort_acc_min=float(c.COMFORT_ACC_MIN),
            distance_wanted=float(c.DISTANCE_WANTED),
            time_wanted=float(c.TIME_WANTED),
            delta=float(c.DELTA),
            length=float(c.LENGTH),
            politeness=float(c.POLITENESS),
            lane_change_min_acc_gain=float(c.LANE_CHANGE_MIN_ACC_GAIN),
            lane_change_max_braking_imposed=float(c.LANE_CHANGE_MAX_BRAKING_IMPOSED),
            lane_change_delay=float(c.LANE_CHANGE_DELAY),
        )

    def capacity(self, v0: float) -> float:
        """veh/h, largest equilibrium flow of one lane with desired speed ``v0`` (m/s).

        In equilibrium ``a = 0``, so the front-to-front spacing at speed ``v``
        is ``(d0 + v T) / sqrt(1 - (v / v0)^delta)`` and the flow is ``v`` over
        it; a queue cannot discharge faster than its maximum over ``v``.
        """
        sp = np.linspace(0.0, v0, 2001)[1:-1]
        q = sp * np.sqrt(1.0 - (sp / v0) ** self.delta) / (self.distance_wanted + sp * self.time_wanted)
        return float(q.max() * 3600.0)


class _Centreline:
    """Vectorised ``Edge.point_at`` for all edges: segment tables keyed by (edge, position)."""

    def __init__(self, net, length: np.ndarray) -> None:
        self.span = 2.0 * float(length.max()) + 1.0 if length.size else 1.0
        keys, ax, ay, bx, by, s0, sl = [], [], [], [], [], [], []
        for i, e in enumerate(net.edges):
            p = np.asarray(e.shape, dtype=float)
            seg = np.hypot(*np.diff(p, axis=0).T)
            cum = np.concatenate([[0.0], np.cumsum(seg)]) * (e.length / max(seg.sum(), 1e-12))
            keys.append(i * self.span + cum[:-1])
            ax.append(p[:-1, 0]), ay.append(p[:-1, 1]), bx.append(p[1:, 0]), by.append(p[1:, 1])
            s0.append(cum[:-1]), sl.append(np.diff(cum))
        cat = (lambda a: np.concatenate(a)) if keys else (lambda a: np.zeros(0))
        self.key, self.ax, self.ay, self.bx, self.by, self.s0, self.sl = map(cat, (keys, ax, ay, bx, by, s0, sl))

    def xy(self, edge: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.searchsorted(self.key, edge * self.span + pos, side="right") - 1
        f = np.clip((pos - self.s0[k]) / np.maximum(self.sl[k], 1e-12), 0.0, 1.0)
        return self.ax[k] + f * (self.bx[k] - self.ax[k]), self.ay[k] + f * (self.by[k] - self.ay[k])


def _changed_fields(params: IDMParameters) -> str:
    """``IDMParameters(...)`` with only the fields that differ from highway-env's defaults (a short repr)."""
    changed = [
        f"{f.name}={getattr(params, f.name)!r}"
        for f in attrs.fields(type(params))
        if getattr(params, f.name) != f.default
    ]
    return f"IDMParameters({', '.join(changed)})"


@attrs.define(kw_only=True, slots=False, eq=False)
class HighwayEnvBackend:
    """IDM/MOBIL kinematics on highway-env lanes (see the module doc).

    Parameters
    ----------
    frequency : float
        Hz, substeps per simulated second (highway-env's default
        ``simulation_frequency``, 15). ``step(dt)`` runs ``round(dt * frequency)``
        substeps (at least one).
    jam_speed : float
        m/s, lowest mean speed used for the travel time of an occupied edge
        when routing. Default 1.0.
    idm : IDMParameters
        Car-following and lane-change parameters (default: highway-env's own).
    process : bool
        Run the kinematics in a child process, each step beside the V2I work
        of its interval (:mod:`v2i.traffic.process`): the same result, in
        less wall time where a second core is free.
    """

    frequency: float = attrs.field(default=15.0, validator=v.positive)  # Hz
    jam_speed: float = attrs.field(default=1.0, validator=v.positive)  # m/s
    idm: IDMParameters = attrs.field(factory=IDMParameters, repr=lambda p: _changed_fields(p))
    process: bool = attrs.field(default=False, converter=bool, repr=False)

    name = "highway"
    capabilities = frozenset({"routing", "multi_lane", "lane_change"})

    def __attrs_post_init__(self) -> None:
        _import_highway_env()  # fail at construction, not mid-setup, without the extra
        self._loaded = False
        self._closed = False
        self.road = None

    # ------------------------------------------------------------------ load
    def load(self, scenario: Scenario, trips: Trips, rng: np.random.Generator) -> None:
        """Build the highway-env road network, check the trips, insert the trips due at 0."""
        if self._closed:
            raise SimulationError("highway: load() after close()")
        net = scenario.network
        p = self.idm
        self._net = net
        self._rng = rng
        n_e = len(net.edges)
        length = np.array([e.length for e in net.edges], dtype=float)
        limit = np.array([e.speed_limit for e in net.edges], dtype=float)
        nlanes = np.array([e.lanes for e in net.edges], dtype=np.int64)
        short = [net.edges[i].id for i in np.flatnonzero(length < p.distance_wanted)]
        if short:
            raise ConfigError(
                f"edge(s) {short[:5]} shorter than the IDM jam distance ({p.distance_wanted} m): "
                "the highway backend needs every edge to hold one vehicle"
            )
        self._length, self._limit, self._nlanes = length, limit, nlanes
        self._lane_first = np.concatenate([[0], np.cumsum(nlanes)[:-1]]).astype(np.int64)
        self._lane_edge = np.repeat(np.arange(n_e), nlanes).astype(np.int32)
        self._n_lanes = int(nlanes.sum())
        # index of a lane within its edge, and its neighbours (-1: none)
        within = np.arange(self._n_lanes) - self._lane_first[self._lane_edge]
        self._left = np.where(within + 1 < nlanes[self._lane_edge], np.arange(self._n_lanes) + 1, -1)
        self._right = np.where(within > 0, np.arange(self._n_lanes) - 1, -1)
        self._multi = bool((nlanes > 1).any())
        self._span = 2.0 * float(length.max()) + 10.0 if n_e else 1.0
        self._L_lane = length[self._lane_edge]
        self._vmax_lane = limit[self._lane_edge]
        self._sig = np.zeros(self._n_lanes, dtype=np.int8)
        for j in net.junctions:
            green = j.phases[0].green
            for eid in j.incoming:
                self._set_edge_colour(net.edge_index[eid], _SIG[GREEN if eid in green else RED])
        self.road = self._road_network(net)
        self._geo = _Centreline(net, length)
        self._router = EdgeRouter(n_e, net.movements)
        self._check_trips(trips, n_e)
        self._trips = trips
        self._equipped = np.asarray(trips.equipped, dtype=bool)
        self._depart = np.asarray(trips.depart, dtype=float)
        n_t = len(trips)
        self._log_in = np.full(n_t, np.nan)
        self._log_arr = np.full(n_t, np.nan)
        origin = np.asarray(trips.origin, dtype=np.int64)
        order = np.argsort(origin, kind="stable")
        self._q_rows = order.astype(np.int64)
        self._q_edge, start, count = np.unique(origin[order], return_index=True, return_counts=True)
        self._q_ptr = start.astype(np.int64)
        self._q_end = (start + count).astype(np.int64)
        self._q_dep = self._depart[order]
        self._pool = np.full(1024, -1, dtype=np.int32)
        self._pool_n = 0
        self._vid = np.zeros(0, np.int64)
        self._lane = np.zeros(0, np.int32)
        self._pos = np.zeros(0)
        self._v = np.zeros(0)
        self._rp = np.zeros(0, np.int64)
        self._timer = np.zeros(0)
        self._t = 0.0
        self._inserted = 0
        self._ended = 0
        self._sub = 1.0 / self.frequency
        self._sqrt_ab = float(np.sqrt(p.comfort_acc_max * -p.comfort_acc_min))
        self._loaded = True
        self._insert(0.0)

    def _road_network(self, net):
        """The Scenario's lanes as a highway-env ``Road`` (its ``RoadNetwork`` holds one lane per lane)."""
        AbstractLane, PolyLaneFixedWidth, StraightLane, Road, RoadNetwork, _ = _import_highway_env()
        rn = RoadNetwork()
        w = AbstractLane.DEFAULT_WIDTH
        for e in net.edges:
            pts = np.asarray(e.shape, dtype=float)
            for k in range(e.lanes):
                off = (k - (e.lanes - 1) / 2.0) * w  # to the left of the direction of travel
                if len(pts) == 2:
                    d = pts[1] - pts[0]
                    nrm = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
                    lane = StraightLane(pts[0] + off * nrm, pts[1] + off * nrm, width=w, speed_limit=e.speed_limit)
                else:
                    lane = PolyLaneFixedWidth([tuple(q) for q in pts], width=w, speed_limit=e.speed_limit)
                rn.add_lane(e.from_node, e.to_node, lane)
        return Road(network=rn, np_random=np.random.RandomState(0))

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
        ok = self._router.reachable(self._length / self._limit, o, d)
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise ConfigError(
                f"{int((~ok).sum())} trip(s) (first: trip {k}, {net.edges[o[k]].id!r} -> "
                f"{net.edges[d[k]].id!r}) have a destination unreachable from their origin"
            )

    # ------------------------------------------------------------ interface
    @property
    def time(self) -> float:
        """s, current simulated time."""
        return self._t if self._loaded else 0.0

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds in ``round(dt * frequency)`` substeps (at least one)."""
        self._require()
        v.check("dt", dt, v.positive)
        k = max(1, int(round(dt * self.frequency)))
        h = dt / k
        t1 = round(self._t + dt, 9)
        for _ in range(k):
            if self._vid.size:
                self._move(h, t1)
        self._t = t1
        self._insert(t1)

    def vehicles(self, columns: frozenset[str] | None = None, *, equipped_only: bool = False) -> VehicleStates:
        """Vehicles in the network, in lane order (not id order).

        The whole state is at hand, so every column and row is returned
        whatever ``columns`` and ``equipped_only`` ask for (the
        :class:`~v2i.traffic.base.TrafficBackend` contract allows it).
        """
        self._require()
        e = self._lane_edge[self._lane]
        x, y = self._geo.xy(e, self._pos)
        return VehicleStates(
            id=self._vid.copy(),
            x=x,
            y=y,
            speed=self._v.copy(),
            edge=e.astype(np.int32),
            pos=self._pos.copy(),
            equipped=self._equipped[self._vid],
            depart_time=self._log_in[self._vid],
        )

    def set_signal(self, junction: str, state: Mapping[str, str], links: str | None = None) -> None:
        """Show ``state`` (incoming edge id -> ``"G"``/``"y"``/``"r"``) at ``junction``.

        ``links`` (a SUMO light's state per link) is not used: highway-env's
        stop lines are per lane of an approach, so the approach's colour applies.
        """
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

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far."""
        self._require()
        due = int(np.searchsorted(self._depart, self._t + _EPS, side="right"))
        return TrafficCounts(
            inserted=self._inserted, ended=self._ended, running=int(self._vid.size), waiting=due - self._inserted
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
        self.road = None
        for k in (*_STATE, "_pool"):
            self.__dict__.pop(k, None)

    # ------------------------------------------------------------- internals
    def _require(self) -> None:
        if self._closed:
            raise SimulationError("highway: the backend is closed")
        if not self._loaded:
            raise SimulationError("highway: call load() first")

    def _set_edge_colour(self, edge: int, code: int) -> None:
        f = int(self._lane_first[edge])
        self._sig[f : f + int(self._nlanes[edge])] = code

    def _idm(self, v, v0, d, v_lead, d0):
        """highway-env's IDM acceleration (m/s^2) for speed ``v`` at front-to-front distance ``d``."""
        p = self.idm
        s = d0 + np.maximum(0.0, v * p.time_wanted + v * (v - v_lead) / (2.0 * self._sqrt_ab))
        dd = np.where(np.abs(d) < 1e-2, 1e-2, d)  # highway-env's utils.not_zero
        return p.comfort_acc_max * (1.0 - np.power(v / v0, p.delta) - (s / dd) ** 2)

    def _lane_ends(self):
        """Per lane: (row of its first, i.e. most upstream, vehicle or -1; room at its start in m)."""
        n_l = self._n_lanes
        first = np.full(n_l, -1, dtype=np.int64)
        room = self._L_lane.copy()
        if self._vid.size:
            lane = self._lane
            start = np.flatnonzero(np.concatenate([[True], lane[1:] != lane[:-1]]))
            first[lane[start]] = start
            room[lane[start]] = self._pos[start]
        return first, room

    def _best_lane(self, room: np.ndarray) -> np.ndarray:
        """Per edge: the lane with the most room at its start (the lowest on a tie)."""
        if not self._multi:
            return np.arange(room.size, dtype=np.int64)
        best = np.empty(self._nlanes.size, dtype=np.int64)
        # few lanes per edge: one pass per lane index
        best[:] = self._lane_first
        bestroom = room[self._lane_first].copy()
        for k in range(1, int(self._nlanes.max())):
            has = self._nlanes > k
            cand = self._lane_first[has] + k
            better = room[cand] > bestroom[has] + _EPS
            idx = np.flatnonzero(has)[better]
            best[idx] = cand[better]
            bestroom[idx] = room[cand[better]]
        return best

    def _move(self, h: float, t_new: float) -> None:
        p = self.idm
        lane, pos, vel = self._lane, self._pos, self._v
        n = lane.size
        first, room = self._lane_ends()
        best = self._best_lane(room)
        v0 = self._vmax_lane[lane]
        # leader: the next row on the same lane
        lead = np.empty(n, dtype=bool)
        lead[:-1] = lane[1:] != lane[:-1]
        lead[-1] = True
        d = np.full(n, _FAR)
        vl = np.zeros(n)
        d[:-1] = pos[1:] - pos[:-1]
        vl[:-1] = vel[1:]
        cap = np.full(n, _FAR)  # largest front position this substep, on the current lane's axis
        cap[:-1] = pos[1:] - p.length
        lid = np.flatnonzero(lead)
        ll = lane[lid]
        d_end = self._L_lane[ll] - pos[lid]
        nxt = self._pool[self._rp[lid] + 1]
        at_dest = nxt < 0
        tl = np.where(at_dest, -1, best[np.maximum(nxt, 0)])
        fr = np.where(at_dest, -1, first[np.maximum(tl, 0)])
        has = fr >= 0
        d[lid] = np.where(has, d_end + pos[np.maximum(fr, 0)], _FAR)
        vl[lid] = np.where(has, vel[np.maximum(fr, 0)], 0.0)
        cap[lid] = np.where(has, self._L_lane[ll] + pos[np.maximum(fr, 0)] - p.length, _FAR)
        acc = self._idm(vel, v0, d, vl, p.distance_wanted)
        # stop lines: red, or yellow for a vehicle that can stop comfortably
        sig = self._sig[ll]
        vlead = vel[lid]
        closed = (sig == 2) | ((sig == 1) & (vlead * vlead / (-2.0 * p.comfort_acc_min) <= d_end + _EPS))
        closed &= ~at_dest
        ci = np.flatnonzero(closed)
        if ci.size:
            rows = lid[ci]
            wall = self._idm(vel[rows], v0[rows], d_end[ci] + p.length, 0.0, p.distance_wanted)
            acc[rows] = np.minimum(acc[rows], wall)
            at_wall = self._L_lane[ll[ci]] <= cap[rows]
            vl[rows[at_wall]] = 0.0  # what a capped vehicle's speed is cut to
            cap[rows] = np.minimum(cap[rows], self._L_lane[ll[ci]])
        np.clip(acc, -p.acc_max, p.acc_max, out=acc)
        # Vehicle.step: move with the old speed, then update the speed
        new_pos = pos + vel * h
        new_v = np.clip(vel + acc * h, 0.0, v0)
        hit = new_pos > cap
        if hit.any():  # no front passes the rear ahead, nor a closed line
            new_pos[hit] = np.maximum(cap[hit], pos[hit])
            new_v[hit] = np.minimum(new_v[hit], vl[hit])
        # lead vehicles past their edge's end
        over = new_pos[lid] > self._L_lane[ll] + _EPS
        arr = lid[over & at_dest]
        cross = np.flatnonzero(over & ~at_dest)
        lane = lane.copy()
        rp = self._rp
        if cross.size:
            rows, tgt = lid[cross], tl[cross]
            past = new_pos[rows] - self._L_lane[ll[cross]]
            # one entrant per target lane: the one furthest past its line
            o = np.lexsort((-past, tgt))
            keep = np.ones(o.size, dtype=bool)
            keep[1:] = tgt[o[1:]] != tgt[o[:-1]]
            lose = rows[o[~keep]]
            new_pos[lose] = self._L_lane[lane[lose]]
            new_v[lose] = 0.0
            win = o[keep]
            rows, tgt, past = rows[win], tgt[win], past[win]
            lane[rows] = tgt
            new_pos[rows] = np.minimum(past, self._L_lane[tgt])
            new_v[rows] = np.minimum(new_v[rows], self._vmax_lane[tgt])
            rp = rp.copy()
            rp[rows] += 1
        keep_idx = None
        if arr.size:
            self._log_arr[self._vid[arr]] = t_new
            self._ended += int(arr.size)
            m = np.ones(n, dtype=bool)
            m[arr] = False
            keep_idx = np.flatnonzero(m)
        self._lane, self._pos, self._v, self._rp = lane, new_pos, new_v, rp
        self._timer = self._timer + h
        if self._multi:
            self._lane_changes(keep_idx)
        self._reorder(keep_idx)

    def _lane_changes(self, keep: np.ndarray | None) -> None:
        """MOBIL for the vehicles due to decide (rows in ``keep``; the state is not yet re-sorted)."""
        p = self.idm
        rows = np.arange(self._vid.size) if keep is None else keep
        due = rows[
            (self._timer[rows] >= p.lane_change_delay - _EPS) & (self._nlanes[self._lane_edge[self._lane[rows]]] > 1)
        ]
        if due.size == 0:
            return
        self._timer[due] = 0.0
        due = due[self._v[due] >= 1.0]
        if due.size == 0:
            return
        # a sorted view of the vehicles still in the network
        key = self._lane[rows] * self._span + self._pos[rows]
        o = np.argsort(key, kind="stable")
        srows, skey = rows[o], key[o]
        m = skey.size
        lane, pos, vel = self._lane, self._pos, self._v
        v0 = self._vmax_lane[lane[due]]

        def row_at(k, lo):
            """Row at sorted index ``k`` if it is on the lane whose keys start at ``lo``, else -1."""
            kc = np.clip(k, 0, m - 1)
            on = (k >= 0) & (k < m) & (skey[kc] >= lo) & (skey[kc] < lo + self._span)
            return np.where(on, srows[kc], -1)

        def around(target_lane, at):
            """Rows of the leader and the follower on ``target_lane`` at position ``at`` (-1: none)."""
            lo = target_lane * self._span
            k = np.searchsorted(skey, lo + at, side="left")
            return row_at(k, lo), row_at(k - 1, lo)

        def acc_behind(ego, front):
            """IDM acceleration of rows ``ego`` (>= 0) behind rows ``front`` (-1: free road)."""
            fr = np.maximum(front, 0)
            d = np.where(front >= 0, pos[fr] - pos[ego], _FAR)
            vf = np.where(front >= 0, vel[fr], 0.0)
            return self._idm(vel[ego], self._vmax_lane[lane[ego]], d, vf, p.distance_wanted)

        # current neighbours on the vehicle's own lane
        lo = lane[due] * self._span
        me = np.searchsorted(skey, lo + pos[due], side="left")
        cur_lead, cur_fol = row_at(me + 1, lo), row_at(me - 1, lo)
        self_a = acc_behind(due, cur_lead)
        of = np.maximum(cur_fol, 0)
        of_now = np.where(cur_fol >= 0, acc_behind(of, due), 0.0)
        of_pred = np.where(cur_fol >= 0, acc_behind(of, cur_lead), 0.0)
        best_gain = np.full(due.size, -np.inf)
        best_lane = np.full(due.size, -1, dtype=np.int64)
        best_gap = np.full(due.size, -1, dtype=np.int64)
        for side in (self._left, self._right):
            tgt = side[lane[due]]
            ok = tgt >= 0
            if not ok.any():
                continue
            tg = np.maximum(tgt, 0)
            new_lead, new_fol = around(tg, pos[due])
            # room: neither neighbour overlaps
            nl = np.maximum(new_lead, 0)
            nf = np.maximum(new_fol, 0)
            room = ((new_lead < 0) | (pos[nl] - pos[due] >= p.length)) & (
                (new_fol < 0) | (pos[due] - pos[nf] >= p.length)
            )
            # safety for the new follower
            nf_pred = np.where(
                new_fol >= 0,
                self._idm(vel[nf], self._vmax_lane[lane[nf]], pos[due] - pos[nf], vel[due], p.distance_wanted),
                0.0,
            )
            nf_now = np.where(new_fol >= 0, acc_behind(nf, new_lead), 0.0)
            safe = nf_pred >= -p.lane_change_max_braking_imposed
            # my gain, and the followers' (politeness)
            d_new = np.where(new_lead >= 0, pos[nl] - pos[due], _FAR)
            self_pred = self._idm(vel[due], v0, d_new, np.where(new_lead >= 0, vel[nl], 0.0), p.distance_wanted)
            gain = self_pred - self_a + p.politeness * (nf_pred - nf_now + of_pred - of_now)
            go = ok & room & safe & (gain >= p.lane_change_min_acc_gain) & (gain > best_gain)
            best_gain[go] = gain[go]
            best_lane[go] = tgt[go]
            # the gap is named by its follower (or the lane's first slot)
            best_gap[go] = np.where(new_fol[go] >= 0, new_fol[go], -2 - tgt[go])
        go = np.flatnonzero(best_lane >= 0)
        if go.size == 0:
            return
        # never two vehicles into one gap, nor into a gap a changer leaves from
        gaps = best_gap[go]
        o = np.lexsort((-pos[due[go]], gaps))
        keep = np.ones(o.size, dtype=bool)
        keep[1:] = gaps[o[1:]] != gaps[o[:-1]]
        go = go[o[keep]]
        movers = set(due[go].tolist())
        ok = np.array([g not in movers for g in best_gap[go].tolist()], dtype=bool) if go.size else np.zeros(0, bool)
        go = go[ok]
        self._lane[due[go]] = best_lane[go]

    def _reorder(self, keep: np.ndarray | None) -> None:
        idx = np.arange(self._vid.size) if keep is None else keep
        key = self._lane[idx] * self._span + self._pos[idx]
        if idx.size > 1 and not np.all(key[1:] > key[:-1]):
            idx = idx[np.argsort(key, kind="stable")]
        elif keep is None:
            return
        for k in _STATE:
            setattr(self, k, getattr(self, k)[idx])

    def _travel_times(self) -> np.ndarray:
        """s, current travel time of each edge for routing (see the module doc)."""
        vfree = self._limit
        tt = self._length / vfree
        if self._vid.size == 0:
            return tt
        e = self._lane_edge[self._lane]
        cnt = np.bincount(e, minlength=tt.size)
        spd = np.bincount(e, weights=self._v, minlength=tt.size)
        occ = np.flatnonzero(cnt)
        vbar = np.clip(spd[occ] / cnt[occ], self.jam_speed, vfree[occ])
        tt[occ] = self._length[occ] / vbar
        return tt

    def _insert(self, t: float) -> None:
        """Insert the first due trip of each origin whose roomiest lane has space."""
        ptr = self._q_ptr
        if ptr.size == 0:
            return
        due = ptr < self._q_end
        if not due.any():
            return
        due[due] = self._q_dep[ptr[due]] <= t + _EPS
        if not due.any():
            return
        p = self.idm
        first, room = self._lane_ends()
        best = self._best_lane(room)
        qi = np.flatnonzero(due)
        lanes = best[self._q_edge[qi]]
        ok = (first[lanes] < 0) | (room[lanes] >= p.length + p.distance_wanted - _EPS)
        qi, lanes = qi[ok], lanes[ok]
        if qi.size == 0:
            return
        rows = self._q_rows[ptr[qi]]
        self._q_ptr[qi] += 1
        orig = np.asarray(self._trips.origin, dtype=np.int64)[rows]
        dest = np.asarray(self._trips.destination, dtype=np.int64)[rows]
        flat, lens = self._router.routes(self._travel_times(), orig, dest)
        # routes one after the other in the pool, each followed by -1
        ends = np.cumsum(lens + 1)
        beg = self._pool_n + ends - (lens + 1)
        need = self._pool_n + int(ends[-1])
        if need + 1 > self._pool.size:
            grown = np.full(max(need + 1, 2 * self._pool.size), -1, dtype=np.int32)
            grown[: self._pool_n] = self._pool[: self._pool_n]
            self._pool = grown
        starts = np.repeat(beg, lens)
        rank = np.arange(int(lens.sum())) - np.repeat(np.cumsum(lens) - lens, lens)
        self._pool[self._pool_n : need] = -1
        self._pool[starts + rank] = flat
        self._pool_n = need
        self._log_in[rows] = t
        self._inserted += int(rows.size)
        k = rows.size
        new = {
            "_vid": rows.astype(np.int64),
            "_lane": lanes.astype(np.int32),
            "_pos": np.full(k, p.length),
            "_v": np.zeros(k),
            "_rp": beg.astype(np.int64),
            "_timer": np.zeros(k),
        }
        for name in _STATE:
            setattr(self, name, np.concatenate([getattr(self, name), new[name]]))
        self._reorder(None)


__all__ = ["HighwayEnvBackend", "IDMParameters"]
