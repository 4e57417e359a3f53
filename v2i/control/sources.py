"""Information sources: how a junction's :class:`KnownVehicles` are filled.

* ``v2i``: the RSU's dynamic map (only equipped vehicles it heard), built by
  :class:`v2i.protocols.paper.intersection.IntersectionApp`.
* ``perfect``: ground truth from the traffic backend: every vehicle on the
  junction's incoming edges (approaching) and outgoing edges (leaving).
* ``detectors``: induction loops and lane-area detectors on every edge
  (:class:`DetectorSource`), at the distances of the controller's
  :class:`~v2i.control.base.Zones`. No vehicle is identified: the
  controller gets counts, queues, loop gaps and occupancy, not positions.
* ``none``: nothing (open-loop control).

Every source fills the same aggregate fields of the
:class:`~v2i.control.base.JunctionView` (``count``, ``near``, ``queue``),
over the same zones, so two sources differ only in what they know:

========== =========================== ================================ ==================
source     vehicles (ids, distances)   count / near / queue             downstream queue
========== =========================== ================================ ==================
perfect    all on in/out edges         exact                            exact
detectors  none                        exact inside the detector zones  exact (detectors of
                                                                        the next edge)
v2i        equipped vehicles heard     equipped vehicles heard only     unknown (None)
none       none                        not filled                       not filled
========== =========================== ================================ ==================

The detectors are computed from the traffic backend's
:class:`~v2i.traffic.base.VehicleStates` between consecutive steps (edge and
position of every vehicle), which every backend provides, so they behave the
same on the automaton and on SUMO. Loop events are sampled once per traffic
step: a crossing is dated at the end of the step in which it happened, so
gaps have the resolution of the traffic step.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .. import validate as v
from ..errors import UnknownBackend
from ..registry import Registry
from ..scenario import Junction, Network
from ..types import VEHICLE_COLUMNS, DetectorReadings, KnownVehicles, VehicleStates, Zones


@attrs.frozen
class SourceInfo:
    """What the resolver needs to know of an information source.

    Attributes
    ----------
    needs : frozenset of str
        Traffic-backend capabilities the source reads (none of the built-in
        ones: the detectors are computed from VehicleStates, edge and
        position, which every backend offers).
    identifies : bool
        Whether the source names vehicles (ids and distances), or gives only
        aggregates.
    """

    needs: frozenset[str] = frozenset()
    identifies: bool = False


#: Information sources by name (:class:`~v2i.registry.Registry` of :class:`SourceInfo`).
SOURCES: Registry[SourceInfo] = Registry("information source", axis="sources", error=UnknownBackend)
SOURCES.register("v2i", SourceInfo(identifies=True), help="the RSU's dynamic map: equipped vehicles it heard")
SOURCES.register("perfect", SourceInfo(identifies=True), help="ground truth: every vehicle on the junction's edges")
SOURCES.register("detectors", SourceInfo(), help="loops and lane-area detectors: counts, queues, gaps, occupancy")
SOURCES.register("none", SourceInfo(), help="nothing (open-loop control)")


#: The fields of a :class:`~v2i.control.base.JunctionView` an information
#: source computes from the vehicles, which a controller may list in its
#: ``reads`` (:func:`view_reads`).
SOURCE_FIELDS = frozenset({"count", "near", "queue", "out_queue", "out_count", "detectors"})


def view_reads(controllers) -> frozenset[str] | None:
    """The :data:`SOURCE_FIELDS` the ``controllers`` read: the union of their ``reads``, None (all) if one does not say.

    A controller says so with a ``reads`` attribute (a frozenset, or None
    for all) defined by its own class: a subclass that does not define it
    again may read more than its parent, so it counts as reading all.
    """
    out: set[str] = set()
    for c in controllers:
        reads = getattr(c, "reads", None) if "reads" in vars(type(c)) else None
        if reads is None:
            return None
        out |= frozenset(reads) & SOURCE_FIELDS
    return frozenset(out)


class PerfectSource:
    """Ground-truth observations of every junction of a network."""

    def __init__(self, network: Network) -> None:
        self.network = network
        n_edges = len(network.edges)
        self.length = np.array([e.length for e in network.edges])
        # edge index -> (junction index, approach index) for incoming, -1 otherwise
        self.in_junction = np.full(n_edges, -1)
        self.in_approach = np.full(n_edges, -1)
        self.out_junction = np.full(n_edges, -1)
        for k, j in enumerate(network.junctions):
            for a, e in enumerate(j.incoming):
                self.in_junction[network.edge_index[e]] = k
                self.in_approach[network.edge_index[e]] = a
            for e in j.outgoing:
                self.out_junction[network.edge_index[e]] = k

    def known_vehicles(self, junction: int, vs: VehicleStates) -> KnownVehicles:
        """Ground truth: every vehicle on junction ``junction``'s incoming and outgoing edges, from ``vs``."""
        on = vs.edge >= 0  # SUMO reports -1 on lanes it cannot map (never on the junction's own edges)
        e_all = np.where(on, vs.edge, 0)
        inc = on & (self.in_junction[e_all] == junction)
        out = on & (self.out_junction[e_all] == junction)
        sel = inc | out
        e = vs.edge[sel]
        return KnownVehicles(
            id=vs.id[sel].astype(np.int64),
            approach=np.where(inc[sel], self.in_approach[e], -1),
            distance=np.where(inc[sel], self.length[e] - vs.pos[sel], vs.pos[sel]),
            approaching=inc[sel],
            speed=vs.speed[sel].astype(float),
            age=np.zeros(int(sel.sum())),
        )


def turning_fractions(network: Network, junction: Junction) -> np.ndarray:
    """``(incoming, outgoing)`` turning fractions of a junction, uniform over its allowed movements.

    Without counts per movement, each approach is assumed to split evenly
    between the exits its movements reach (on the grid: half straight on,
    half turning). Rows of approaches without an exit are zero.
    """
    idx = network.edge_index
    inc = [idx[e] for e in junction.incoming]
    out = [idx[e] for e in junction.outgoing]
    allowed = set(network.movements)
    m = np.array([[1.0 if (a, o) in allowed else 0.0 for o in out] for a in inc]).reshape(len(inc), len(out))
    rows = m.sum(axis=1, keepdims=True)
    return np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)


class EdgeCounts:
    """Per edge of the network, vehicles in the zones of :class:`Zones` (ground truth).

    After :meth:`update`, ``count[e]``, ``near[e]`` and ``queue[e]`` are the
    vehicles within ``zones.far`` of the end of edge ``e``, within
    ``zones.near``, and the halting ones within ``zones.far``.
    """

    def __init__(self, network: Network, zones: Zones, *, near: bool = True, queue: bool = True) -> None:
        self.zones = zones
        self.length = np.array([e.length for e in network.edges])
        n = self.length.size
        self.count = np.zeros(n)
        #: None where not asked for (``near``, ``queue`` False).
        self.near = np.zeros(n) if near else None
        self.queue = np.zeros(n) if queue else None
        #: The columns of VehicleStates :meth:`update` reads: the position only where a
        #: zone ends inside the edge (``far`` finite) or the near count is asked for, the
        #: speed only for the queues.
        self.columns = frozenset(
            {"edge"} | ({"pos"} if near or not math.isinf(zones.far) else set()) | ({"speed"} if queue else set())
        )

    def update(self, vs: VehicleStates) -> None:
        """Count, per edge, the vehicles of ``vs`` within ``zones.far`` and ``zones.near`` (m) of its end, and the halting ones."""
        z, n = self.zones, self.length.size
        on = vs.edge >= 0
        e = vs.edge[on].astype(np.int64)
        if "pos" in self.columns:
            to_end = self.length[e] - vs.pos[on]
            far = to_end <= z.far
        else:  # the zone is the whole edge: every vehicle on it counts, wherever it is
            far = np.ones(e.size, bool)
        self.count = np.bincount(e[far], minlength=n).astype(float)
        if self.near is not None:
            self.near = np.bincount(e[to_end <= z.near], minlength=n).astype(float)
        if self.queue is not None:
            self.queue = np.bincount(e[far & (vs.speed[on] < z.halt_speed)], minlength=n).astype(float)


class DetectorSource:
    """Induction loops and lane-area detectors on every edge, from VehicleStates.

    On each edge an induction loop sits ``zones.near`` m upstream of the edge's
    end (the stop line; at the edge's start if the edge is shorter) and a
    lane-area detector covers the last ``zones.far`` m. The lane-area
    detector gives the vehicle count and the halting count in its range (as
    SUMO's E2 detectors do); the loop gives passages, the time since it was
    last occupied (the *gap* of actuated control) and its occupancy (as SUMO's
    E1 detectors do).

    Parameters
    ----------
    network : Network
    zones : Zones
    n_vehicles : int
        Rows of the run's Trips (vehicle ids are rows).
    step_length : float
        s, the traffic step (the sampling period of the loops).
    vehicle_length : float
        m, length over which a vehicle occupies a loop (5 m, SUMO's default
        passenger car).
    occupancy_window : float
        s, averaging window of the occupancy.
    fields : frozenset of str, optional
        The view fields of :data:`SOURCE_FIELDS` the run's controllers read
        (None: all); the loops run only if ``detectors`` is among them, the
        near counts and queues only if asked for.
    """

    def __init__(
        self,
        network: Network,
        zones: Zones,
        n_vehicles: int,
        step_length: float,
        *,
        vehicle_length: float = 5.0,
        occupancy_window: float = 30.0,
        fields: frozenset[str] | None = None,
    ) -> None:
        v.check("vehicle_length", vehicle_length, v.positive)
        v.check("occupancy_window", occupancy_window, v.positive)
        v.check("step_length", step_length, v.positive)
        self.zones = zones
        self.loops = fields is None or "detectors" in fields
        self.edges = EdgeCounts(
            network,
            zones,
            near=fields is None or "near" in fields,
            queue=fields is None or bool(fields & {"queue", "out_queue"}),
        )
        #: The columns of VehicleStates :meth:`update` reads.
        self.columns = self.edges.columns | ({"pos"} if self.loops else frozenset())
        n = len(network.edges)
        self.loop = np.maximum(self.edges.length - zones.near, 0.0)
        self.vehicle_length = float(vehicle_length)
        self.window = float(occupancy_window)
        self.passages = np.zeros(n, np.int64)
        self.last_on = np.full(n, -math.inf)
        self._ring = np.zeros((max(1, int(round(occupancy_window / step_length))), n), bool)
        self._ring_i = 0
        self._ring_n = 0
        self._prev_edge = np.full(n_vehicles, -1, np.int64)
        self._prev_pos = np.zeros(n_vehicles)
        self._alive = np.zeros(n_vehicles, bool)
        self.t = 0.0

    def update(self, vs: VehicleStates, t: float) -> None:
        """Take the detector events between the previous states and ``vs`` (at time ``t``, s)."""
        self.t = t
        if not self.loops:
            self.edges.update(vs)
            return
        n = self.loop.size
        on = vs.edge >= 0
        ids = vs.id[on].astype(np.int64)
        e = vs.edge[on].astype(np.int64)
        pos = vs.pos[on]
        pe, pp = self._prev_edge[ids], self._prev_pos[ids]
        known = pe >= 0
        pe0 = np.where(known, pe, 0)
        same = known & (pe == e)
        # crossed the loop of the edge it is on (moved over it, or entered past it)
        here = np.where(same, (pp < self.loop[e]) & (pos >= self.loop[e]), pos >= self.loop[e])
        # left an edge since the last states: it crossed that edge's loop if it was before it
        before = known & ~same & (pp < self.loop[pe0])
        # vehicles gone from the network ended on their last edge, past its loop
        alive = np.zeros_like(self._alive)
        alive[ids] = True
        gone = np.flatnonzero(self._alive & ~alive & (self._prev_edge >= 0))
        gone = gone[self._prev_pos[gone] < self.loop[self._prev_edge[gone]]]
        crossed = np.concatenate([e[here], pe[before], self._prev_edge[gone]])
        hits = np.bincount(crossed, minlength=n)
        self.passages += hits
        front = pos - self.loop[e]
        over = np.bincount(e[(front >= 0) & (front < self.vehicle_length)], minlength=n) > 0
        occupied = over | (hits > 0)
        self.last_on[occupied] = t
        self._ring[self._ring_i] = occupied
        self._ring_i = (self._ring_i + 1) % self._ring.shape[0]
        self._ring_n = min(self._ring_n + 1, self._ring.shape[0])
        self._prev_edge[ids], self._prev_pos[ids] = e, pos
        self._alive = alive
        self.t = t
        self.edges.update(vs)

    def readings(self, edges: np.ndarray) -> DetectorReadings:
        """Loop readings of the given edges (indices)."""
        occ = self._ring[:, edges].sum(axis=0) / max(self._ring_n, 1)
        return DetectorReadings(
            passages=self.passages[edges].copy(), gap=self.t - self.last_on[edges], occupancy=occ, window=self.window
        )


class Observer:
    """Fills the aggregate fields of every junction's view for one information source.

    The Simulation calls :meth:`update` with the vehicle states after every
    traffic step and :meth:`fields` when it builds a junction's view.

    Parameters
    ----------
    network : Network
    source : str
        A name of :data:`SOURCES`.
    zones : Zones
    n_vehicles : int
        Rows of the run's Trips.
    step_length : float
        s, traffic step.
    fields : frozenset of str, optional
        The fields of :data:`SOURCE_FIELDS` the run's controllers read
        (:func:`view_reads`; None: all). With the ``detectors`` source only
        those are computed, and the others are None in the views, so that
        the traffic backend is asked only for what they need
        (:attr:`columns`): max-pressure's vehicle counts over whole edges
        need only each vehicle's edge.
    """

    def __init__(
        self,
        network: Network,
        source: str,
        zones: Zones,
        n_vehicles: int,
        step_length: float,
        fields: frozenset[str] | None = None,
    ) -> None:
        self.source = source
        self.zones = zones
        idx = network.edge_index
        self.incoming = [np.array([idx[e] for e in j.incoming], np.int64) for j in network.junctions]
        self.outgoing = [np.array([idx[e] for e in j.outgoing], np.int64) for j in network.junctions]
        self.turning = [turning_fractions(network, j) for j in network.junctions]
        self.detectors = (
            DetectorSource(network, zones, n_vehicles, step_length, fields=fields) if source == "detectors" else None
        )
        self.edges = self.detectors.edges if self.detectors is not None else EdgeCounts(network, zones)

    @property
    def columns(self) -> frozenset[str]:
        """The columns of :class:`~v2i.types.VehicleStates` of every vehicle :meth:`update` reads (none: no read)."""
        if self.source == "perfect":
            return VEHICLE_COLUMNS
        if self.detectors is not None:
            return self.detectors.columns
        return frozenset()

    def update(self, vs: VehicleStates, t: float) -> None:
        """Feed the vehicle states after a traffic step at ``t`` (s) to the run's source (detectors or edge counts)."""
        if self.source == "none":
            return
        if self.detectors is not None:
            self.detectors.update(vs, t)
        elif self.source == "perfect":
            self.edges.update(vs)

    def fields(self, junction: int, known: KnownVehicles) -> dict:
        """Keyword fields of :class:`~v2i.control.base.JunctionView` for ``junction``."""
        if self.source == "none":
            return {}
        inc, out = self.incoming[junction], self.outgoing[junction]
        common = {"turning": self.turning[junction], "zones": self.zones}
        if self.source in ("perfect", "detectors"):
            ec = self.edges
            common.update(count=ec.count[inc], out_count=ec.count[out])
            if ec.near is not None:
                common["near"] = ec.near[inc]
            if ec.queue is not None:
                common.update(queue=ec.queue[inc], out_queue=ec.queue[out])
            if self.detectors is not None and self.detectors.loops:
                common["detectors"] = self.detectors.readings(inc)
            return common
        common.update(summarise(known, inc.size, self.zones))
        return common


def summarise(known: KnownVehicles, n_approaches: int, zones: Zones) -> dict[str, np.ndarray]:
    """``count``, ``near`` and ``queue`` per approach from the vehicles a source knows.

    Vehicles of unknown speed (nan: a single report so far) count as present,
    not as halting.
    """
    ok = known.approaching & (known.approach >= 0) & (known.distance <= zones.far)
    a = known.approach[ok].astype(np.int64)
    d = known.distance[ok]
    with np.errstate(invalid="ignore"):
        halting = known.speed[ok] < zones.halt_speed
    return {
        "count": np.bincount(a, minlength=n_approaches).astype(float),
        "near": np.bincount(a[d <= zones.near], minlength=n_approaches).astype(float),
        "queue": np.bincount(a[halting], minlength=n_approaches).astype(float),
    }
