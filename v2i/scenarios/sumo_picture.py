"""The backend-neutral picture of any SUMO network, read with sumolib.

:func:`sumo_picture` reads a ``.net.xml`` (``sumolib.net.readNet(...,
withPrograms=True)``) and the traffic-light programs of the additional files
(``<tlLogic>``; SUMO runs the program loaded last for each light) into a
:class:`~v2i.scenario.Network`:

* **Edges**: every normal edge that a road vehicle may use (pedestrian-,
  rail- and ship-only edges are left out), with its speed limit, lane count
  and shape (node to node, so that an edge's length covers its part of the
  junction areas, as SUMO's lane plus internal lane do).
* **Movements**: the net's connections at edge level (U-turns included where
  the net has them); lane-level connections in ``Network.lane_connections``
  (turn lanes included).
* **Traffic lights**: one :class:`~v2i.scenario.Junction` per light (a joined
  light controlling several nodes is one junction), with its controlled
  links (``Junction.links``, SUMO's link indices), its approaches (the
  incoming edges of its links) and its phases as the program has them.
* **Priority junctions**: nodes without a light where the net's right of way
  applies (``Network.priority_nodes``).

How a program becomes phases: a program state with a green link (``G``,
``g``) and no yellow is a *green phase*; the states after it that hold a
yellow (``y``; including states that keep some links green while others turn
yellow) are its yellow, the all-red states after them its all-red, up to the
next green phase. A program that starts with yellow or red hands that time
to its last green phase (the program is a cycle). A light whose program
never shows green is left out (nothing to control); a program with one
green phase is a single-phase light, which every controller leaves alone.

Errors (:class:`~v2i.errors.ConfigError`, naming the file and the light): a
state whose length differs from the light's number of links; a green phase
that gives two conflicting movements priority green (``G``) together, per
the net's foe relations.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from ..errors import ConfigError
from ..scenario import GREEN_LETTERS, Edge, Junction, Link, Network, Node, Phase

#: Vehicle classes v2i drives (an edge allowing none of them is left out).
ROAD_CLASSES = (
    "passenger",
    "truck",
    "bus",
    "delivery",
    "taxi",
    "emergency",
    "motorcycle",
    "evehicle",
    "coach",
    "trailer",
    "moped",
    "bicycle",
    "private",
    "authority",
    "army",
    "vip",
    "hov",
    "custom1",
    "custom2",
)
_YELLOW = frozenset("yYu")


def read_net(path: Path):
    """The sumolib net of ``path`` (ConfigError if it is missing or unreadable)."""
    import sumolib

    if not path.is_file():
        raise ConfigError(f"{path}: no such network file")
    try:
        net = sumolib.net.readNet(str(path), withPrograms=True, withInternal=False, withConnections=True)
    except Exception as e:
        msg = " ".join(str(e).split()) or type(e).__name__
        raise ConfigError(f"{path}: not a readable SUMO network ({msg})") from e
    if not net.getEdges():
        raise ConfigError(f"{path}: not a SUMO network (no edges found)")
    return net


def _road(lane) -> bool:
    return any(lane.allows(c) for c in ROAD_CLASSES)


def _shape_len(shape: Sequence[tuple[float, float]]) -> float:
    return sum(math.dist(p, q) for p, q in zip(shape[:-1], shape[1:]))


def _open(path: Path):
    import gzip

    return gzip.open(path) if str(path).endswith(".gz") else open(path, "rb")


def additional_programs(files: Sequence[Path]) -> dict[str, tuple[str, str, float, list[tuple]]]:
    """Light id -> (file, type, offset, phases) of the last ``<tlLogic>`` in ``files``.

    Phases are ``(state, duration, minDur or None, maxDur or None)``.
    """
    out: dict[str, tuple[str, str, float, list[tuple]]] = {}
    for f in files:
        try:
            with _open(f) as fh:
                for _, el in ET.iterparse(fh):
                    if el.tag != "tlLogic":
                        continue
                    phases = [
                        (
                            p.get("state", ""),
                            float(p.get("duration", "0")),
                            float(p.get("minDur")) if p.get("minDur") else None,
                            float(p.get("maxDur")) if p.get("maxDur") else None,
                        )
                        for p in el
                        if p.tag == "phase"
                    ]
                    out[el.get("id")] = (str(f), el.get("type", "static"), float(el.get("offset", "0") or 0), phases)
                    el.clear()
        except ET.ParseError as e:
            raise ConfigError(f"{f}: not readable XML ({e})") from e
    return out


def state_kind(state: str) -> str:
    """``"y"`` for a state with a yellow link, else ``"g"`` with a green link, else ``"r"``."""
    if any(c in _YELLOW for c in state):
        return "y"
    return "g" if any(c in "Gg" for c in state) else "r"


def program_phases(where: str, states: list[tuple]) -> list[Phase]:
    """Green phases with their true yellows and all-reds (see the module docstring).

    ``states`` are ``(state, duration, minDur, maxDur)``; the returned phases'
    ``green`` sets are filled in by the caller (they are per link here).
    """
    kinds = [state_kind(st) for st, *_ in states]
    if "g" not in kinds:
        return []
    first = kinds.index("g")
    order = list(range(first, len(states))) + list(range(first))  # leading clearance wraps to the end
    rows: list[list] = []  # [state, green s, yellow s, all-red s, min, max]
    for k in order:
        st, dur, lo, hi = states[k]
        if kinds[k] == "g":
            prev = rows[-1] if rows else None
            if prev is not None and prev[0] == st and prev[2] == 0 and prev[3] == 0:
                prev[1] += dur  # the same state split in two: one green
            else:
                rows.append([st, dur, 0.0, 0.0, lo, hi])
        elif kinds[k] == "y":
            rows[-1][2] += dur
        else:
            rows[-1][3] += dur
    return [
        Phase(green=(), duration=max(g, 1e-3), yellow=y, all_red=r, state=st, min_duration=lo, max_duration=hi)
        for st, g, y, r, lo, hi in rows
    ]


def _check_conflicts(where: str, tls_id: str, links: list[Link], phases: list[Phase], foes) -> None:
    for k, ph in enumerate(phases):
        prio = [i for i, c in enumerate(ph.state) if c == "G"]
        for a in range(len(prio)):
            for b in range(a + 1, len(prio)):
                i, j = prio[a], prio[b]
                if foes(i, j):
                    li, lj = links[i], links[j]
                    raise ConfigError(
                        f"{where}: traffic light {tls_id!r}, phase {k} ({ph.state}): links {i} "
                        f"({li.from_edge}->{li.to_edge}) and {j} ({lj.from_edge}->{lj.to_edge}) conflict but are "
                        "both priority green (G); one of them must yield (g)"
                    )


def sumo_picture(
    path: str | os.PathLike, additional: Sequence[str | os.PathLike] = (), *, check_conflicts: bool = True
) -> Network:
    """The :class:`~v2i.scenario.Network` of a SUMO net and its additional programs.

    Parameters
    ----------
    path : path
        The ``.net.xml`` (optionally gzipped).
    additional : sequence of path
        Additional files; their ``<tlLogic>`` elements replace the net's
        programs of the same lights (the last one loaded wins, as in SUMO).
    check_conflicts : bool
        Refuse a green phase that gives conflicting movements priority green.

    Raises
    ------
    ConfigError
        Missing or malformed file, or a program the picture cannot hold (see
        the module docstring); the message names the file and the light.
    """
    path = Path(path)
    net = read_net(path)
    edges = [e for e in net.getEdges() if e.getFunction() != "internal" and any(_road(ln) for ln in e.getLanes())]
    keep = {e.getID() for e in edges}
    node_ids = sorted({n for e in edges for n in (e.getFromNode().getID(), e.getToNode().getID())})
    nodes = tuple(Node(n, *map(float, net.getNode(n).getCoord()[:2])) for n in node_ids)
    out_edges = []
    for e in edges:
        shape = [tuple(map(float, p[:2])) for p in e.getRawShape()]
        if len(shape) < 2:
            shape = [tuple(map(float, e.getFromNode().getCoord()[:2])), tuple(map(float, e.getToNode().getCoord()[:2]))]
        length = _shape_len(shape)
        if length <= 0.1:  # a degenerate shape: the lane's own length, laid out straight
            length = max(float(e.getLength()), 0.1)
            shape = [shape[0], (shape[0][0] + length, shape[0][1])]
        lanes = sum(1 for ln in e.getLanes() if _road(ln))
        out_edges.append(
            Edge(
                id=e.getID(),
                from_node=e.getFromNode().getID(),
                to_node=e.getToNode().getID(),
                length=length,
                speed_limit=float(e.getSpeed()),
                lanes=max(1, lanes),
                shape=shape,
            )
        )
    connections = set()
    lane_connections = []
    for e in edges:
        for ln in e.getLanes():
            for c in ln.getOutgoing():
                to = c.getTo().getID()
                if to in keep and _road(c.getToLane()):
                    connections.add((e.getID(), to))
                    lane_connections.append(
                        (e.getID(), ln.getIndex(), to, c.getToLane().getIndex(), c.getDirection(), c.getState())
                    )
    extra = additional_programs([Path(a) for a in additional])
    junctions = []
    controlled_nodes: set[str] = set()
    for tls in sorted(net.getTrafficLights(), key=lambda t: t.getID()):
        tid = tls.getID()
        conns = tls.getConnections()  # [inLane, outLane, linkIndex]
        if not conns:
            continue
        if tid in extra:
            where, kind, offset, states = extra[tid]
        else:
            programs = tls.getPrograms()
            if not programs:
                continue
            prog = list(programs.values())[-1]  # SUMO runs the program loaded last
            where, kind, offset = str(path), getattr(prog, "_type", "static"), float(getattr(prog, "_offset", 0) or 0)
            states = [
                (
                    p.state,
                    float(p.duration),
                    float(p.minDur) if p.minDur not in (None, -1) else None,
                    float(p.maxDur) if p.maxDur not in (None, -1) else None,
                )
                for p in prog.getPhases()
            ]
        n_links = max([1 + max(c[2] for c in conns)] + [len(st) for st, *_ in states])
        links: list[Link | None] = [None] * n_links
        conn_obj: dict[int, object] = {}
        for in_lane, out_lane, idx in conns:
            if links[idx] is not None:
                continue
            direction, node = "s", in_lane.getEdge().getToNode().getID()
            for c in in_lane.getOutgoing():
                if c.getToLane() is out_lane:
                    direction = c.getDirection()
                    conn_obj[idx] = c
            links[idx] = Link(
                index=idx,
                from_edge=in_lane.getEdge().getID(),
                to_edge=out_lane.getEdge().getID(),
                from_lane=in_lane.getIndex(),
                to_lane=out_lane.getIndex(),
                direction=direction,
                node=node,
            )
        # Links of pedestrian crossings are not among the lane connections: placeholders.
        links = [lk if lk is not None else Link(index=i, from_edge="", to_edge="") for i, lk in enumerate(links)]
        if not any(lk.from_edge in keep for lk in links):
            continue  # a light for pedestrians or bicycles only
        for st, *_ in states:
            if len(st) != n_links:
                raise ConfigError(
                    f"{where}: traffic light {tid!r}: state {st!r} has {len(st)} letters, "
                    f"the light controls {n_links} links"
                )
        phases = program_phases(where, states)
        if not phases:
            continue  # never green (off or blinking): nothing to control
        # Links of non-road lanes (crossings, bicycle-only) stay in the state strings but are not approaches.
        road = [lk.from_edge in keep and lk.to_edge in keep for lk in links]
        phases = [
            Phase(
                green={lk.from_edge for lk, c, r in zip(links, ph.state, road) if r and c in GREEN_LETTERS},
                duration=ph.duration,
                yellow=ph.yellow,
                all_red=ph.all_red,
                state=ph.state,
                min_duration=ph.min_duration,
                max_duration=ph.max_duration,
            )
            for ph in phases
        ]
        if check_conflicts:

            def foes(i, j, links=links, conn_obj=conn_obj):
                a, b = links[i], links[j]
                if a.node != b.node or a.from_edge == b.from_edge or i not in conn_obj or j not in conn_obj:
                    return False
                node = net.getNode(a.node)
                if any(ln.startswith(":") for ln in node._incLanes) or not all(
                    _road(ln) for e in node.getIncoming() for ln in e.getLanes()
                ):
                    return False  # sumolib's junction link indices skip walking areas: not reliable here
                try:
                    return node.areFoes(conn_obj[i].getJunctionIndex(), conn_obj[j].getJunctionIndex())
                except (KeyError, IndexError, AttributeError):
                    return False

            _check_conflicts(where, tid, links, phases, foes)
        incoming = sorted({e for ph in phases for e in ph.green})
        if not incoming:
            continue
        tls_nodes = sorted({lk.node for lk in links if lk.from_edge in keep})
        controlled_nodes.update(tls_nodes)
        outgoing = sorted({e.getID() for e in edges if e.getFromNode().getID() in tls_nodes})
        xy = [net.getNode(n).getCoord()[:2] for n in tls_nodes]
        x = sum(float(p[0]) for p in xy) / len(xy)
        y = sum(float(p[1]) for p in xy) / len(xy)
        junctions.append(
            Junction(
                id=tid,
                x=x,
                y=y,
                incoming=incoming,
                outgoing=outgoing,
                phases=phases,
                offset=offset % max(sum(p.state_duration for p in phases), 1e-9),
                links=tuple(links),
                nodes=tuple(tls_nodes),
                program=kind,
            )
        )
    priority = tuple(
        n
        for n in node_ids
        if n not in controlled_nodes
        and net.getNode(n).getType()
        in (
            "priority",
            "priority_stop",
            "right_before_left",
            "left_before_right",
            "allway_stop",
            "zipper",
            "traffic_light_unregulated",
            "traffic_light",
        )
    )
    return Network(
        nodes=nodes,
        edges=tuple(out_edges),
        junctions=tuple(junctions),
        connections=tuple(sorted(connections)),
        lane_connections=tuple(lane_connections),
        priority_nodes=priority,
    )
