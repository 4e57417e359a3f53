"""The paper's Manhattan network (docs/scenarios.md, section "The Manhattan grid"), and grids of any size.

Layout of the default 4 x 4 (``spacing`` = 500 m by default, x east, y north,
origin at the bottom-left junction)::

    row 3  (y = 1500)  ->  east        N0  N1  N2  N3
    row 2  (y = 1000)  <-  west         |   |   |   |
    row 1  (y =  500)  ->  east   W3 - J03 J13 J23 J33 - E3
    row 0  (y =    0)  <-  west   ...
                                  W0 - J00 J10 J20 J30 - E0
                                        |   |   |   |
                                       S0  S1  S2  S3
    columns 0 and 2 run north, columns 1 and 3 south.

Junction ``J{c}{r}`` sits at ``(c * spacing, r * spacing)``; boundary nodes
``W{r}``/``E{r}`` end row ``r`` one spacing beyond the outer junctions,
``S{c}``/``N{c}`` end column ``c``. Edge ``A_B`` runs from node ``A`` to node
``B``. Every street is an entry edge (boundary -> junction), three inner edges
and an exit edge (junction -> boundary): 8 streets x 5 = 40 edges, one lane
each. With these directions the perimeter is a clockwise loop (bottom row
west, left column north, top row east, right column south) and every corner
junction has one entry and one exit edge.

A grid of ``rows x cols`` junctions keeps the same rules: even rows (from the
bottom) run west, odd rows east, even columns (from the left) north, odd
columns south; ``rows + cols`` streets of ``cols + 1`` or ``rows + 1`` edges.
Junction ids stay ``J{c}{r}`` while both indices have one digit and become
``J{c}_{r}`` on a grid with more than 10 rows or columns (``J111`` would be
ambiguous).

Zones: the square holding the network (boundary nodes included, so
``[-spacing, 4 * spacing]`` on both axes) is cut into 3 x 3 cells and an edge
belongs to the cell of its midpoint. Each of the 8 border cells then holds
exactly one entry and one exit edge, which are its only origin and its only
destination; the centre cell holds the 4 inner edges around the central block,
which are both its origins and its destinations. On a larger grid a border
cell holds several entry and exit edges and the centre cell every inner edge
whose midpoint it holds; the demand per zone pair is scaled so that the load
per edge stays the paper's (:func:`demand_scale`, docs/experiments.md, "Grids of
any size").
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Iterable, Sequence

import numpy as np

from .. import validate as v
from ..errors import ConfigError
from ..scenario import Junction, Network, Node, Phase, RandomTrips, Scenario, ZoneTrips, edges_between

#: Junctions per side of the paper's lattice (the default grid).
SIZE = 4
#: Zone cells per side.
CELLS = 3
#: Centre zone id (zones are ``Z{cx}{cy}``, cell column and row from the bottom left).
CENTRE = "Z11"

#: Demand table of the paper's grid (docs/scenarios.md, section "Demand"): per (origin zone,
#: destination zone) pair of distinct zones, trips in each window: (begin s,
#: end s, centre -> other, other -> centre, other -> other).
DEMAND_TABLE: tuple[tuple[float, float, int, int, int], ...] = (
    (0.0, 900.0, 10, 15, 15),
    (900.0, 1800.0, 10, 20, 20),
)

#: Bytes a run needs per edge, per junction and per trip of a grid: a bound
#: that leaves room above the peak resident memory ``benchmarks/scale.py``
#: measured (50 x 50, election + statistical, 1800 s: 207 MB, where these give
#: 0.5 GB; 32 x 32, 300 s: 88 MB). :func:`check_memory` uses them to refuse a
#: grid before building it.
BYTES_PER_EDGE = 60_000
BYTES_PER_JUNCTION = 20_000
BYTES_PER_TRIP = 6_000

#: Bytes of the block of shortest-path distances :func:`mean_route_length` holds at once.
_ROUTE_BLOCK_BYTES = 64 * 2**20


def _west(row: int) -> bool:
    """Even rows (from the bottom: 0, 2, ...) run west, odd rows east."""
    return row % 2 == 0


def _north(col: int) -> bool:
    """Even columns (from the left: 0, 2, ...) run north, odd columns south."""
    return col % 2 == 0


def junction_id(col: int, row: int, wide: bool = False) -> str:
    """Id of the junction in column ``col`` (from the left) and row ``row`` (from the bottom).

    ``wide``: the grid has more than 10 rows or columns, so the indices are
    separated (``J12_3``).
    """
    return f"J{col}_{row}" if wide else f"J{col}{row}"


def _wide(rows: int, cols: int) -> bool:
    return max(rows, cols) > 10


def _streets(rows: int = SIZE, cols: int = SIZE) -> list[list[str]]:
    """Node sequences of the streets, in driving order, boundary nodes at both ends."""
    w = _wide(rows, cols)
    streets = []
    for r in range(rows):
        seq = [f"W{r}"] + [junction_id(c, r, w) for c in range(cols)] + [f"E{r}"]
        streets.append(seq[::-1] if _west(r) else seq)
    for c in range(cols):
        seq = [f"S{c}"] + [junction_id(c, r, w) for r in range(rows)] + [f"N{c}"]
        streets.append(seq if _north(c) else seq[::-1])
    return streets


def _check_size(rows, cols) -> tuple[int, int]:
    for name, n in (("rows", rows), ("cols", cols)):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise ConfigError(f"{name} must be a whole number of junctions (at least 2), got {n!r}")
        if n < 2:
            raise ConfigError(
                f"{name} must be at least 2 (a street in each direction is needed for every zone pair to be "
                f"reachable), got {n}"
            )
    return int(rows), int(cols)


def grid_size(rows: int, cols: int) -> tuple[int, int, int]:
    """(junctions, edges, trips) of a ``rows x cols`` grid with the scaled demand, without building it.

    The trip count uses the rule of :func:`demand_scale` with the mean route
    length estimated by a line fitted to the exact one on 4 x 4 to 50 x 50
    grids (``1.72 + 0.473 * (rows + cols)`` edges; the exact scale needs the
    network); it serves the memory estimate only.
    """
    rows, cols = _check_size(rows, cols)
    n_edges = rows * (cols + 1) + cols * (rows + 1)
    paper_trips = 2400  # 72 zone pairs over both windows of DEMAND_TABLE
    scale = (n_edges / 40) * (1.72 + 0.473 * 2 * SIZE) / (1.72 + 0.473 * (rows + cols))
    return rows * cols, n_edges, int(paper_trips * scale)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def check_memory(rows: int, cols: int, available: int | None = None) -> int:
    """Estimated bytes a run on a ``rows x cols`` grid needs; ConfigError if more than is available.

    Parameters
    ----------
    rows, cols : int
        Junctions per column and per row.
    available : int, optional
        Bytes available (default: :func:`available_memory`; unknown -> no check).

    Returns
    -------
    int
        The estimate, bytes.
    """
    n_j, n_e, n_trips = grid_size(rows, cols)
    need = n_e * BYTES_PER_EDGE + n_j * BYTES_PER_JUNCTION + n_trips * BYTES_PER_TRIP
    if available is None:
        available = available_memory()
    if available is not None and need > available:
        raise ConfigError(
            f"grid {rows}x{cols}: a run needs about {need / 2**30:.1f} GiB ({n_j} junctions, {n_e} edges, "
            f"about {n_trips} trips) but {available / 2**30:.1f} GiB of memory is available; "
            f"the grid must fit in the memory at hand"
        )
    return need


def grid_network(
    *,
    rows: int = SIZE,
    cols: int = SIZE,
    spacing: float = 500.0,
    speed_limit: float = 13.89,
    cycle: float = 90.0,
    yellow: float = 3.0,
) -> Network:
    """A ``rows x cols`` lattice, by default the paper's 4 x 4 (see the module docstring for ids and directions).

    Parameters
    ----------
    rows, cols : int
        Junctions per column and per row, at least 2 each.
    spacing : float
        m, distance between neighbouring junctions, and length of every edge.
    speed_limit : float
        m/s, on every edge.
    cycle, yellow : float
        s; each junction's open-loop program gives each approach
        ``cycle / 2 - yellow`` s of green then ``yellow`` s of yellow, horizontal
        approach first, all junctions in step (no offsets).
    """
    rows, cols = _check_size(rows, cols)
    v.check("spacing", spacing, v.positive)
    v.check("speed_limit", speed_limit, v.positive)
    v.check("cycle", cycle, v.positive)
    v.check("yellow", yellow, v.non_negative)
    green = cycle / 2 - yellow
    if green <= 0:
        raise ConfigError(f"yellow ({yellow} s) must be shorter than half the cycle ({cycle / 2} s)")
    s = float(spacing)
    w = _wide(rows, cols)
    nodes: dict[str, Node] = {}
    for c in range(cols):
        for r in range(rows):
            nodes[junction_id(c, r, w)] = Node(junction_id(c, r, w), c * s, r * s)
    for k in range(max(rows, cols)):
        if k < rows:
            nodes[f"W{k}"] = Node(f"W{k}", -s, k * s)
            nodes[f"E{k}"] = Node(f"E{k}", cols * s, k * s)
        if k < cols:
            nodes[f"S{k}"] = Node(f"S{k}", k * s, -s)
            nodes[f"N{k}"] = Node(f"N{k}", k * s, rows * s)
    spec = [(f"{a}_{b}", a, b) for seq in _streets(rows, cols) for a, b in zip(seq[:-1], seq[1:])]
    edges = edges_between(nodes, spec, speed_limit)
    horizontal = {e.id for e in edges if nodes[e.from_node].y == nodes[e.to_node].y}
    inc_of: dict[str, list[str]] = {}
    out_of: dict[str, list[str]] = {}
    for e in edges:  # in edge order, as the sorts below expect
        inc_of.setdefault(e.to_node, []).append(e.id)
        out_of.setdefault(e.from_node, []).append(e.id)
    junctions = []
    for c in range(cols):
        for r in range(rows):
            jid = junction_id(c, r, w)
            inc = inc_of[jid]
            out = out_of[jid]
            inc.sort(key=lambda e: e not in horizontal)  # horizontal approach first
            out.sort(key=lambda e: e not in horizontal)
            junctions.append(
                Junction(
                    id=jid,
                    x=c * s,
                    y=r * s,
                    incoming=tuple(inc),
                    outgoing=tuple(out),
                    phases=tuple(Phase(green={e}, duration=green, yellow=yellow) for e in inc),
                )
            )
    return Network(nodes=tuple(nodes.values()), edges=tuple(edges), junctions=tuple(junctions))


def grid_zones(network: Network) -> dict[str, tuple[str, ...]]:
    """Zone id -> ids of the edges whose midpoint lies in its cell.

    Cells cut the network's bounding square (:meth:`Network.bounds`) in
    ``3 x 3``; zone ``Z{cx}{cy}`` is cell column ``cx``, row ``cy`` from the
    bottom left. A midpoint on a cell border goes to the upper cell.
    """
    xmin, ymin, xmax, ymax = network.bounds()
    wx, wy = (xmax - xmin) / CELLS, (ymax - ymin) / CELLS
    zones: dict[str, list[str]] = {f"Z{cx}{cy}": [] for cy in range(CELLS) for cx in range(CELLS)}
    for e in network.edges:
        mx = (e.shape[0][0] + e.shape[-1][0]) / 2
        my = (e.shape[0][1] + e.shape[-1][1]) / 2
        cx = min(CELLS - 1, int((mx - xmin) // wx))
        cy = min(CELLS - 1, int((my - ymin) // wy))
        zones[f"Z{cx}{cy}"].append(e.id)
    return {z: tuple(es) for z, es in zones.items()}


def zone_ends(network: Network) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """Zone id -> (origin edges, destination edges), as docs/scenarios.md defines them.

    A border zone's origins are its entry edges (starting at a boundary node)
    and its destinations its exit edges (ending at one); the centre zone's
    origins and destinations are its inner edges.
    """
    junctions = {j.id for j in network.junctions}
    out = {}
    for z, es in grid_zones(network).items():
        if z == CENTRE:
            out[z] = (es, es)
            continue
        entries = tuple(e for e in es if network.edge(e).from_node not in junctions)
        exits = tuple(e for e in es if network.edge(e).to_node not in junctions)
        out[z] = (entries, exits)
    return out


def _pair_weights(zones: Sequence[str], table) -> dict[tuple[str, str], int]:
    """(origin zone, destination zone) -> trips over all windows of ``table``."""
    w: dict[tuple[str, str], int] = {}
    for _, _, from_centre, to_centre, other in table:
        for zo in zones:
            for zd in zones:
                if zo != zd:
                    n = from_centre if zo == CENTRE else to_centre if zd == CENTRE else other
                    w[zo, zd] = w.get((zo, zd), 0) + n
    return w


def mean_route_length(network: Network, table=DEMAND_TABLE) -> float:
    """m, mean length of a trip of the zone demand on free-flow shortest paths.

    Each zone pair counts with its trips in ``table``; within a pair, every
    (origin edge, destination edge) pair counts alike (trips draw them
    uniformly). A route's length includes its origin and destination edges.
    """
    from ..routing import EdgeRouter

    idx = network.edge_index
    length = np.array([e.length for e in network.edges], dtype=float)
    router = EdgeRouter(len(network.edges), network.movements)
    g = router.graph(length)
    ends = zone_ends(network)
    origins = sorted({idx[e] for o, _ in ends.values() for e in o})
    from scipy.sparse.csgraph import dijkstra

    row = {o: k for k, o in enumerate(origins)}
    zones = sorted(ends)
    dest = [np.array([idx[e] for e in ends[z][1]], dtype=np.int64) for z in zones]
    # sums[k, z]: m summed over zone z's exit edges of the shortest paths from origin k.
    # The origins x edges distance table of a large grid does not fit in memory
    # (400 x 400: 87 GiB), so it is built a block of origins at a time.
    sums = np.empty((len(origins), len(zones)))
    block = max(1, _ROUTE_BLOCK_BYTES // (8 * max(1, len(network.edges))))
    for k0 in range(0, len(origins), block):
        dist = dijkstra(g, directed=True, indices=origins[k0 : k0 + block])  # m after the origin
        for z, d in enumerate(dest):
            sums[k0 : k0 + block, z] = dist[:, d].sum(axis=1)
    zi = {z: k for k, z in enumerate(zones)}
    total = weight = 0.0
    for (zo, zd), n in _pair_weights(zones, table).items():
        o = [row[idx[e]] for e in ends[zo][0]]
        n_d = len(ends[zd][1])
        if not o or not n_d:
            continue
        own = length[[origins[k] for k in o]].sum()  # each origin edge's own length, on every route from it
        mean = float((sums[o, zi[zd]].sum() + n_d * own) / (len(o) * n_d))
        total += n * mean
        weight += n
    return total / weight


@functools.cache
def _paper_load() -> float:
    """Edges per metre of mean route on the paper's 4 x 4 (the reference of :func:`demand_scale`)."""
    net = grid_network()
    return len(net.edges) / mean_route_length(net)


def demand_scale(network: Network, rows: int, cols: int) -> float:
    """Factor on the paper's trips per zone pair that keeps the paper's load per edge.

    The load per edge is the vehicle-metres driven per edge in a window,
    ``trips * mean route length / edges``. The 3 x 3 zones and the 72 zone
    pairs stay, so the trips per pair scale by
    ``(edges / edges_paper) * (route_paper / route)``, with the mean route
    lengths of :func:`mean_route_length`. Exactly 1 on the paper's 4 x 4.
    """
    if (rows, cols) == (SIZE, SIZE):
        return 1.0
    return len(network.edges) / mean_route_length(network) / _paper_load()


def grid_demand(
    network: Network, table: Sequence[tuple[float, float, int, int, int]] = DEMAND_TABLE, scale: float = 1.0
) -> RandomTrips:
    """The zone-to-zone demand of the paper's grid (docs/scenarios.md) as :class:`~v2i.scenario.RandomTrips`.

    One :class:`~v2i.scenario.ZoneTrips` block per window and ordered pair of
    distinct zones, with ``round(count * scale)`` trips (half up); departures
    uniform within the window, origin and destination edges uniform per
    vehicle (drawn by :meth:`Scenario.realise`). A pair whose origin or
    destination zone holds no edge (possible on a 2- or 3-wide grid) has no
    trips.
    """
    ends = zone_ends(network)
    zones = sorted(ends)
    blocks = []
    for begin, end, from_centre, to_centre, other in table:
        for zo in zones:
            for zd in zones:
                if zo == zd:
                    continue
                count = from_centre if zo == CENTRE else to_centre if zd == CENTRE else other
                if scale != 1.0:
                    if not ends[zo][0] or not ends[zd][1]:
                        continue
                    count = int(math.floor(count * scale + 0.5))
                blocks.append(
                    ZoneTrips(origins=ends[zo][0], destinations=ends[zd][1], count=count, begin=begin, end=end)
                )
    return RandomTrips(tuple(blocks))


def parse_grid(text: str) -> tuple[int, int]:
    """``"ROWSxCOLS"`` (e.g. ``"8x8"``) -> ``(rows, cols)``; ConfigError naming the value and the rule."""
    parts = str(text).lower().split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        rows, cols = (int(p) for p in parts)
    except ValueError:
        raise ConfigError(f"grid_size must be ROWSxCOLS with two whole numbers (e.g. 8x8), got {text!r}") from None
    if rows < 2 or cols < 2:
        raise ConfigError(f"grid_size must have at least 2 rows and 2 columns, got {text!r}")
    return rows, cols


def manhattan_grid(
    equipped_junctions: float = 1.0,
    penetration: float = 0.5,
    duration: float = 1800.0,
    junctions: Iterable[str] | None = None,
    *,
    rows: int = SIZE,
    cols: int = SIZE,
    step_length: float = 1.0,
    spacing: float = 500.0,
    speed_limit: float = 13.89,
    cycle: float = 90.0,
    yellow: float = 3.0,
) -> Scenario:
    """The paper's Manhattan scenario (docs/scenarios.md), or a larger grid, named ``"grid"``.

    By default 16 junctions on a 4 x 4 lattice ``spacing`` apart, 40 one-lane
    edges, a two-phase open-loop program per junction (one phase per approach,
    ``cycle / 2 - yellow`` s green + ``yellow`` s yellow, no offsets), and the
    zone-to-zone demand of both 900 s windows (2400 trips). Layout, ids and
    zones: see :mod:`v2i.scenarios.manhattan`. Other ``rows``/``cols`` build
    the same pattern at that size, with the demand per zone pair scaled to keep
    the paper's load per edge (:func:`demand_scale`).

    Parameters
    ----------
    equipped_junctions : float
        Share of junctions with an RSU, in [0, 1]; which ones is drawn with the
        seed (nested across ratios). Ignored when ``junctions`` is given.
    penetration : float
        Share of equipped vehicles, in [0, 1].
    duration : float
        s, simulated time. The demand table is fixed (trips scheduled after
        ``duration`` simply never enter).
    junctions : iterable of str, optional
        Explicit ids of the equipped junctions (``J{col}{row}``, or
        ``J{col}_{row}`` beyond 10 rows or columns).
    rows, cols : int
        Junctions per column and per row (4 x 4, the paper's); at least 2 each.
        A grid whose estimated memory (:func:`check_memory`) exceeds the memory
        available is refused before it is built.
    step_length : float
        s, traffic step (1 s, the paper's coupling).
    spacing : float
        m, junction spacing and edge length.
    speed_limit : float
        m/s (13.89 m/s = 50 km/h).
    cycle, yellow : float
        s, open-loop cycle and yellow time.

    Raises
    ------
    ConfigError
        A value breaks its rule, ``junctions`` names unknown junctions, or the
        grid does not fit in memory.
    """
    rows, cols = _check_size(rows, cols)
    if (rows, cols) != (SIZE, SIZE):
        check_memory(rows, cols)
    network = grid_network(rows=rows, cols=cols, spacing=spacing, speed_limit=speed_limit, cycle=cycle, yellow=yellow)
    if junctions is not None:
        if isinstance(junctions, str):
            junctions = [junctions]
        if not isinstance(junctions, Iterable) or not all(isinstance(j, str) for j in junctions):
            raise ConfigError(f"junctions must be junction ids (strings), got {junctions!r}")
        chosen = frozenset(junctions)
        valid = [j.id for j in network.junctions]
        unknown = sorted(chosen - set(valid))
        if unknown:
            shown = sorted(valid) if len(valid) <= 50 else [*sorted(valid)[:20], "..."]
            raise ConfigError(f"junctions: unknown junction id(s) {unknown} (valid: {', '.join(shown)})")
        equipped: float | frozenset[str] = chosen
    else:
        v.check("equipped_junctions", equipped_junctions, v.probability)
        equipped = float(equipped_junctions)
    demand = grid_demand(network, scale=demand_scale(network, rows, cols))
    return Scenario(
        name="grid",
        network=network,
        demand=demand,
        duration=duration,
        penetration=penetration,
        equipped_junctions=equipped,
        step_length=step_length,
    )
