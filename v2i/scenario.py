"""Backend-neutral description of a run: network, demand, equipment, duration.

A :class:`Scenario` is a pure value. The random parts (departure times of
random demand, which vehicles and junctions are equipped) are drawn by
:meth:`Scenario.realise` from the run's *demand* stream, so every traffic
backend, radio model and controller faces the same vehicles for the same seed.

Geometry conventions: coordinates in metres in a planar frame (x east, y
north); an edge is a straight segment from its ``from_node`` to its
``to_node`` unless ``shape`` gives a polyline; positions on an edge are metres
from its start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cached_property
from typing import Protocol

import attrs
import numpy as np

from . import validate as v
from .errors import ConfigError

Point = tuple[float, float]


@attrs.frozen
class Node:
    """A point where edges meet (junction, or source/sink at the boundary)."""

    id: str
    x: float  # m
    y: float  # m


@attrs.frozen(kw_only=True)
class Edge:
    """A directed road segment.

    Attributes
    ----------
    id : str
    from_node, to_node : str
        Node ids.
    length : float
        m, along the road.
    speed_limit : float
        m/s.
    lanes : int
        Number of lanes (same direction).
    shape : tuple of (x, y)
        m, the polyline from start to end (at least two points).
    """

    id: str
    from_node: str
    to_node: str
    length: float = attrs.field(validator=v.positive)  # m
    speed_limit: float = attrs.field(validator=v.positive)  # m/s
    lanes: int = attrs.field(default=1, validator=v.positive_int)
    shape: tuple[Point, ...] = attrs.field(converter=lambda s: tuple((float(a), float(b)) for a, b in s))

    @shape.validator
    def _shape(self, attr, value) -> None:
        if len(value) < 2:
            raise ConfigError(f"edge {self.id!r}: shape needs at least two points, got {len(value)}")

    def point_at(self, pos: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates (m) of positions ``pos`` (m from the start), vectorised.

        The polyline is scaled to ``length`` so that ``pos = length`` is its end.
        """
        pts = np.asarray(self.shape)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        s = np.asarray(pos, dtype=float) * (cum[-1] / self.length)
        return np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])


@attrs.frozen(kw_only=True)
class Phase:
    """One state of a signal program.

    Attributes
    ----------
    green : frozenset of str
        Incoming edge ids that show green in this phase (all others red).
    duration : float
        s, green time in the open-loop program.
    yellow : float
        s, yellow after the green.
    all_red : float
        s, all-red clearance after the yellow.
    """

    green: frozenset[str] = attrs.field(converter=frozenset)
    duration: float = attrs.field(validator=v.positive)  # s
    yellow: float = attrs.field(default=3.0, validator=v.non_negative)  # s
    all_red: float = attrs.field(default=0.0, validator=v.non_negative)  # s
    #: Link-level green state (one character per link of ``Junction.links``,
    #: SUMO's letters), for junctions read from a SUMO network; None otherwise.
    state: str | None = None
    #: s, shortest and longest green of an actuated program (None: static).
    min_duration: float | None = None
    max_duration: float | None = None

    @property
    def state_duration(self) -> float:
        """s, green onset to the next green onset (green + yellow + all-red)."""
        return self.duration + self.yellow + self.all_red


#: SUMO signal letters that let a vehicle pass (priority, permissive, off).
GREEN_LETTERS = frozenset("GgO")


@attrs.frozen(kw_only=True)
class Link:
    """One controlled link of a traffic light: a lane-to-lane connection.

    Attributes
    ----------
    index : int
        Link index in the light's state strings.
    from_edge, to_edge : str
        Incoming and outgoing edge ids.
    from_lane, to_lane : int
        Lane indices (0 = rightmost).
    direction : str
        SUMO's direction letter (``s`` straight, ``l``/``L`` left, ``r``/``R``
        right, ``t`` U-turn).
    node : str
        Node at which the link crosses (joined lights control several nodes).
    """

    index: int
    from_edge: str
    to_edge: str
    from_lane: int = 0
    to_lane: int = 0
    direction: str = "s"
    node: str = ""


@attrs.frozen(kw_only=True)
class Junction:
    """A signalised junction: its approaches and its open-loop program.

    Attributes
    ----------
    id : str
        Also the id of its node.
    x, y : float
        m, position of the traffic light (the node).
    incoming : tuple of str
        Incoming edge ids, i.e. the approaches, in a fixed order.
    outgoing : tuple of str
        Outgoing edge ids.
    phases : tuple of Phase
        The open-loop program, in order. Each incoming edge is green in
        exactly one phase (two conflicting approaches are never green together).
    offset : float
        s, time of the first phase's green onset modulo the cycle.
    links : tuple of Link
        Controlled links of a light read from a SUMO network (empty for the
        built-in scenarios, whose lights are per approach). With links, each
        phase carries its link-level ``state`` and an approach may be green in
        several phases; :meth:`phase_of` gives the one where it is green
        longest.
    nodes : tuple of str
        Nodes the light controls (one, or several for a joined light); empty
        means the node ``id``.
    program : str
        ``static`` or ``actuated`` (the SUMO program's type).
    """

    id: str
    x: float
    y: float
    incoming: tuple[str, ...] = attrs.field(converter=tuple)
    outgoing: tuple[str, ...] = attrs.field(converter=tuple)
    phases: tuple[Phase, ...] = attrs.field(converter=tuple)
    offset: float = attrs.field(default=0.0, validator=v.non_negative)  # s
    links: tuple[Link, ...] = attrs.field(default=(), converter=tuple)
    nodes: tuple[str, ...] = attrs.field(default=(), converter=tuple)
    program: str = "static"

    def __attrs_post_init__(self) -> None:
        if not self.phases:
            raise ConfigError(f"junction {self.id!r}: a signal program needs at least one phase")
        if self.links:
            self._check_link_phases()
            return
        seen: dict[str, int] = {}
        for k, ph in enumerate(self.phases):
            for e in ph.green:
                if e not in self.incoming:
                    raise ConfigError(f"junction {self.id!r}: phase {k} gives green to {e!r}, not an incoming edge")
                if e in seen:
                    raise ConfigError(
                        f"junction {self.id!r}: edge {e!r} is green in phases {seen[e]} and {k}; "
                        "each approach must be green in exactly one phase"
                    )
                seen[e] = k
        missing = [e for e in self.incoming if e not in seen]
        if missing:
            raise ConfigError(f"junction {self.id!r}: incoming edge(s) {missing} are green in no phase")

    def _check_link_phases(self) -> None:
        n = len(self.links)
        for k, ph in enumerate(self.phases):
            if ph.state is None or len(ph.state) != n:
                raise ConfigError(f"junction {self.id!r}: phase {k} needs a state of {n} link letters")
            for e in ph.green:
                if e not in self.incoming:
                    raise ConfigError(f"junction {self.id!r}: phase {k} gives green to {e!r}, not an incoming edge")
        never = [e for e in self.incoming if not any(e in ph.green for ph in self.phases)]
        if never:
            raise ConfigError(f"junction {self.id!r}: incoming edge(s) {never} are green in no phase")

    @property
    def cycle(self) -> float:
        """s, length of the open-loop cycle."""
        return sum(p.state_duration for p in self.phases)

    @cached_property
    def _owner(self) -> dict[str, int]:
        """Approach -> the phase that gives it the most green link-seconds (ties: the first)."""
        out: dict[str, int] = {}
        if not self.links:
            for k, ph in enumerate(self.phases):
                for e in ph.green:
                    out.setdefault(e, k)
            return out
        best: dict[str, float] = {}
        for k, ph in enumerate(self.phases):
            weight: dict[str, float] = {}
            for link, c in zip(self.links, ph.state):
                if c in GREEN_LETTERS:
                    # a priority green counts above a permissive one
                    weight[link.from_edge] = weight.get(link.from_edge, 0.0) + ph.duration * (2.0 if c == "G" else 1.0)
            for e, w in weight.items():
                if w > best.get(e, 0.0):
                    best[e], out[e] = w, k
        return out

    def phase_of(self, edge: str) -> int:
        """Index of the phase that gives ``edge`` green (with links: where it is green longest)."""
        try:
            return self._owner[edge]
        except KeyError:
            raise ConfigError(f"junction {self.id!r}: {edge!r} is not one of its approaches") from None

    @cached_property
    def green_matrix(self) -> np.ndarray:
        """``(phases, approaches)`` bool: approach ``incoming[i]`` is green in phase ``k``."""
        return np.array([[e in ph.green for e in self.incoming] for ph in self.phases], dtype=bool).reshape(
            len(self.phases), len(self.incoming)
        )


@attrs.frozen(kw_only=True)
class Network:
    """Nodes, directed edges and signalised junctions.

    Movements: from an edge into any edge leaving its end node, U-turns (back
    to the node it came from) excluded, unless ``connections`` lists them.

    A network read from SUMO also has ``lane_connections``, rows ``(from
    edge, from lane, to edge, to lane, direction, response)`` with SUMO's
    direction letter and link state (``M`` major, ``m`` minor, ``=``
    all-way, ``s`` stop, ...), and ``priority_nodes``, the nodes without a
    light where the right of way applies.
    """

    nodes: tuple[Node, ...] = attrs.field(converter=tuple)
    edges: tuple[Edge, ...] = attrs.field(converter=tuple)
    junctions: tuple[Junction, ...] = attrs.field(converter=tuple)
    connections: tuple[tuple[str, str], ...] | None = attrs.field(default=None)
    lane_connections: tuple[tuple[str, int, str, int, str, str], ...] = attrs.field(default=(), converter=tuple)
    priority_nodes: tuple[str, ...] = attrs.field(default=(), converter=tuple)

    def __attrs_post_init__(self) -> None:
        node_ids = {n.id for n in self.nodes}
        if len(node_ids) != len(self.nodes):
            raise ConfigError("network: duplicate node ids")
        if len({e.id for e in self.edges}) != len(self.edges):
            raise ConfigError("network: duplicate edge ids")
        for e in self.edges:
            for end in (e.from_node, e.to_node):
                if end not in node_ids:
                    raise ConfigError(f"edge {e.id!r}: unknown node {end!r}")
        edge_ids = {e.id for e in self.edges}
        for j in self.junctions:
            for nid in j.nodes or (j.id,):
                if nid not in node_ids:
                    raise ConfigError(f"junction {j.id!r}: {nid!r} is not a node of the network")
            for e in (*j.incoming, *j.outgoing):
                if e not in edge_ids:
                    raise ConfigError(f"junction {j.id!r}: unknown edge {e!r}")

    @cached_property
    def edge_index(self) -> dict[str, int]:
        """Edge id -> index in :attr:`edges` (the integer used in arrays)."""
        return {e.id: i for i, e in enumerate(self.edges)}

    @cached_property
    def junction_index(self) -> dict[str, int]:
        """Junction id -> its index in ``junctions``."""
        return {j.id: i for i, j in enumerate(self.junctions)}

    @cached_property
    def node_by_id(self) -> dict[str, Node]:
        """Node id -> the node."""
        return {n.id: n for n in self.nodes}

    def edge(self, edge_id: str) -> Edge:
        """The edge ``edge_id`` (ConfigError if there is none)."""
        try:
            return self.edges[self.edge_index[edge_id]]
        except KeyError:
            raise ConfigError(f"unknown edge {edge_id!r}") from None

    def junction(self, junction_id: str) -> Junction:
        """The junction ``junction_id`` (ConfigError listing the junctions if there is none)."""
        try:
            return self.junctions[self.junction_index[junction_id]]
        except KeyError:
            valid = ", ".join(sorted(self.junction_index)) or "none"
            raise ConfigError(f"unknown junction {junction_id!r} (junctions: {valid})") from None

    @cached_property
    def movements(self) -> tuple[tuple[int, int], ...]:
        """(from edge index, to edge index) pairs that vehicles may take."""
        idx = self.edge_index
        if self.connections is not None:
            return tuple((idx[a], idx[b]) for a, b in self.connections)
        out: list[tuple[int, int]] = []
        by_start: dict[str, list[int]] = {}
        for i, e in enumerate(self.edges):
            by_start.setdefault(e.from_node, []).append(i)
        for i, e in enumerate(self.edges):
            for j in by_start.get(e.to_node, []):
                if self.edges[j].to_node != e.from_node:
                    out.append((i, j))
        return tuple(out)

    @cached_property
    def signal_of_edge(self) -> dict[int, int]:
        """Edge index -> index of the junction whose light controls its end."""
        return {self.edge_index[e]: k for k, j in enumerate(self.junctions) for e in j.incoming}

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of all nodes and edge shapes, m."""
        xs = [p[0] for e in self.edges for p in e.shape] + [n.x for n in self.nodes]
        ys = [p[1] for e in self.edges for p in e.shape] + [n.y for n in self.nodes]
        return min(xs), min(ys), max(xs), max(ys)


@attrs.frozen(kw_only=True)
class Trips:
    """Realised demand, one row per vehicle, sorted by departure time.

    Vehicles are routed from origin to destination at their insertion (fastest
    path given the traffic then, as SUMO does for trips).

    Attributes
    ----------
    depart : ndarray of float
        s, scheduled departure (insertion may be later if the entry is taken).
    origin, destination : ndarray of int
        Edge indices. Vehicles enter at speed 0 at the start of ``origin`` and
        leave at the end of ``destination``.
    equipped : ndarray of bool
        Whether the vehicle has an on-board unit.
    """

    depart: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    equipped: np.ndarray
    #: Per row, the vehicle as the user's route files give it (route, type,
    #: attributes; :class:`v2i.scenarios.sumo_demand.VehicleSpec`), or None
    #: for demand that v2i generates.
    specs: tuple | None = None

    def __len__(self) -> int:
        return int(self.depart.size)


class Demand(Protocol):
    """Generates the trips of a run from the network and the demand stream."""

    def generate(
        self, network: Network, duration: float, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(depart, origin, destination)`` arrays (s, edge index, edge index)."""
        ...


@attrs.frozen(kw_only=True)
class Flow:
    """Constant-headway flow from an origin edge to a destination edge."""

    origin: str
    destination: str
    rate: float = attrs.field(validator=v.non_negative)  # veh/h
    begin: float = attrs.field(default=0.0, validator=v.non_negative)  # s
    end: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # s


@attrs.frozen
class ConstantHeadway:
    """Flows inserted at constant headways (3600 / rate seconds), first at ``begin``."""

    flows: tuple[Flow, ...] = attrs.field(converter=tuple)

    def generate(self, network, duration, rng):
        """Return ``(depart, origin, destination)`` arrays (s, edge index, edge index) for ``[0, duration)`` (s)."""
        deps, ori, dst = [], [], []
        for f in self.flows:
            if f.rate <= 0:
                continue
            head = 3600.0 / f.rate
            end = min(f.end, duration)
            times = f.begin + head * np.arange(max(0, math.ceil((end - f.begin) / head - 1e-9)))
            times = times[times < end]
            deps.append(times)
            ori.append(np.full(times.size, network.edge_index[f.origin]))
            dst.append(np.full(times.size, network.edge_index[f.destination]))
        return _cat(deps, float), _cat(ori, int), _cat(dst, int)


@attrs.frozen(kw_only=True)
class ZoneTrips:
    """``count`` trips between two edge sets, departing uniformly in a window.

    Origin and destination edges are drawn uniformly per vehicle.
    """

    origins: tuple[str, ...] = attrs.field(converter=tuple)
    destinations: tuple[str, ...] = attrs.field(converter=tuple)
    count: int = attrs.field(validator=v.non_negative_int)
    begin: float = attrs.field(validator=v.non_negative)  # s
    end: float = attrs.field(validator=v.positive)  # s


@attrs.frozen
class RandomTrips:
    """Random trips between zones: a list of :class:`ZoneTrips` blocks."""

    blocks: tuple[ZoneTrips, ...] = attrs.field(converter=tuple)

    def generate(self, network, duration, rng):
        """Return ``(depart, origin, destination)`` arrays (s, edge index, edge index) for ``[0, duration)`` (s)."""
        deps, ori, dst = [], [], []
        idx = network.edge_index
        for b in self.blocks:
            o = np.array([idx[e] for e in b.origins])
            d = np.array([idx[e] for e in b.destinations])
            deps.append(rng.uniform(b.begin, b.end, b.count))
            ori.append(o[rng.integers(0, o.size, b.count)])
            dst.append(d[rng.integers(0, d.size, b.count)])
        return _cat(deps, float), _cat(ori, int), _cat(dst, int)


@attrs.frozen
class TripList:
    """Explicit trips: (depart s, origin edge id, destination edge id) rows."""

    rows: tuple[tuple[float, str, str], ...] = attrs.field(converter=tuple)

    def generate(self, network, duration, rng):
        """Return ``(depart, origin, destination)`` arrays (s, edge index, edge index) for ``[0, duration)`` (s)."""
        idx = network.edge_index
        return (
            np.array([r[0] for r in self.rows], dtype=float),
            np.array([idx[r[1]] for r in self.rows], dtype=int),
            np.array([idx[r[2]] for r in self.rows], dtype=int),
        )


def _cat(parts: list[np.ndarray], dtype) -> np.ndarray:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)


def _check_equipped_junctions(inst, attr, value) -> None:
    if isinstance(value, frozenset):
        return
    v.probability(inst, attr, value)


def _equipped_converter(value):
    if isinstance(value, (set, frozenset, list, tuple)):
        return frozenset(value)
    return value


@attrs.frozen(kw_only=True)
class Realisation:
    """The random draws of one run: trips with equipment, equipped junctions."""

    trips: Trips
    equipped_junctions: frozenset[str]


@attrs.frozen(kw_only=True)
class Scenario:
    """Everything a run needs besides the backends, the controller and the seed.

    Attributes
    ----------
    name : str
    network : Network
    demand : Demand
    duration : float
        s, simulated time.
    penetration : float
        Probability that a vehicle is equipped, in [0, 1].
    equipped_junctions : float or frozenset of str
        Share of junctions equipped with an RSU (drawn with the seed), or the
        explicit set of equipped junction ids.
    step_length : float
        s, traffic step.
    """

    name: str
    network: Network
    demand: Demand
    duration: float = attrs.field(validator=v.positive)  # s
    penetration: float = attrs.field(default=0.0, validator=v.probability)
    equipped_junctions: float | frozenset[str] = attrs.field(
        default=1.0, converter=_equipped_converter, validator=_check_equipped_junctions
    )
    step_length: float = attrs.field(default=1.0, validator=v.positive)  # s
    #: The user's SUMO files (:class:`v2i.scenarios.sumo_files.SumoFiles`)
    #: when the scenario comes from them: the SUMO backend then loads them as
    #: they are instead of building the network.
    sumo: object | None = None

    def __repr__(self) -> str:
        eq = self.equipped_junctions
        eq_text = f"{eq:g}" if isinstance(eq, float) else f"{len(eq)} ids"
        return (
            f"Scenario({self.name!r}, {len(self.network.junctions)} junctions, {len(self.network.edges)} edges, "
            f"duration={self.duration:g} s, step_length={self.step_length:g} s, "
            f"penetration={self.penetration:g}, equipped_junctions={eq_text})"
        )

    def __attrs_post_init__(self) -> None:
        if isinstance(self.equipped_junctions, frozenset):
            known = {j.id for j in self.network.junctions}
            unknown = sorted(self.equipped_junctions - known)
            if unknown:
                raise ConfigError(
                    f"equipped_junctions names unknown junction(s) {unknown} (junctions: {', '.join(sorted(known))})"
                )

    def realise(self, rng: np.random.Generator) -> Realisation:
        """Draw the trips, which vehicles and which junctions are equipped.

        Each vehicle draws one uniform number and is equipped when it is below
        the penetration rate, so the equipped fleet at 20 % is a subset of the
        one at 50 % for the same seed; junctions are equipped in the order of
        one seeded permutation, likewise nested across ratios.
        """
        specs = None
        if hasattr(self.demand, "expand"):  # route files: each vehicle with its route and type
            depart, origin, destination, specs = self.demand.expand(self.network, self.duration, rng)
        else:
            depart, origin, destination = self.demand.generate(self.network, self.duration, rng)
        order = np.argsort(depart, kind="stable")
        depart, origin, destination = depart[order], origin[order], destination[order]
        if specs is not None:
            specs = tuple(specs[i] for i in order)
        u = rng.random(depart.size)
        trips = Trips(depart=depart, origin=origin, destination=destination, equipped=u < self.penetration, specs=specs)
        ids = [j.id for j in self.network.junctions]
        perm = rng.permutation(len(ids))
        if isinstance(self.equipped_junctions, frozenset):
            equipped = self.equipped_junctions
        else:
            k = int(round(self.equipped_junctions * len(ids)))
            equipped = frozenset(ids[i] for i in perm[:k])
        return Realisation(trips=trips, equipped_junctions=equipped)


def straight(a: Node, b: Node) -> tuple[Point, Point]:
    """Shape of a straight edge from node ``a`` to node ``b``."""
    return ((a.x, a.y), (b.x, b.y))


def edges_between(nodes: Mapping[str, Node], spec: Sequence[tuple[str, str, str]], speed: float) -> list[Edge]:
    """Straight one-lane edges ``(id, from, to)`` with lengths from the geometry."""
    out = []
    for eid, a, b in spec:
        na, nb = nodes[a], nodes[b]
        out.append(
            Edge(
                id=eid,
                from_node=a,
                to_node=b,
                length=math.hypot(nb.x - na.x, nb.y - na.y),
                speed_limit=speed,
                shape=straight(na, nb),
            )
        )
    return out
