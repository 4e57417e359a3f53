"""The Manhattan grid of docs/scenarios.md: geometry, directions, programs, zones and demand of the Manhattan grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from v2i.errors import ConfigError
from v2i.scenarios import manhattan_grid
from v2i.scenarios.manhattan import CENTRE, grid_zones, junction_id, zone_ends


@pytest.fixture(scope="module")
def grid():
    return manhattan_grid()


def _vec(net, eid):
    e = net.edge(eid)
    (x0, y0), (x1, y1) = e.shape[0], e.shape[-1]
    return x1 - x0, y1 - y0


def test_name_and_defaults(grid):
    assert grid.name == "grid"
    assert grid.duration == 1800.0
    assert grid.step_length == 1.0
    assert grid.penetration == 0.5


def test_sixteen_junctions_on_a_500_m_lattice(grid):
    net = grid.network
    assert len(net.junctions) == 16
    pos = sorted((j.x, j.y) for j in net.junctions)
    assert pos == sorted((500.0 * c, 500.0 * r) for c in range(4) for r in range(4))
    for j in net.junctions:
        node = net.node_by_id[j.id]
        assert (node.x, node.y) == (j.x, j.y)


def test_forty_one_lane_edges_of_500_m(grid):
    net = grid.network
    assert len(net.edges) == 40
    for e in net.edges:
        assert e.lanes == 1
        assert e.length == pytest.approx(500.0)
        assert e.speed_limit == pytest.approx(13.89)
        dx, dy = _vec(net, e.id)
        assert math.hypot(dx, dy) == pytest.approx(500.0)
        assert dx == 0 or dy == 0  # axis-aligned streets


def test_each_street_is_entry_three_inner_exit(grid):
    net = grid.network
    jids = {j.id for j in net.junctions}
    entries = [e for e in net.edges if e.from_node not in jids]
    exits = [e for e in net.edges if e.to_node not in jids]
    inner = [e for e in net.edges if e.from_node in jids and e.to_node in jids]
    assert (len(entries), len(exits), len(inner)) == (8, 8, 24)
    # Each entry edge leads through four junctions to one exit edge, straight on.
    for e in entries:
        dx, dy = _vec(net, e.id)
        chain = [e]
        while chain[-1].to_node in jids:
            nxt = [f for f in net.edges if f.from_node == chain[-1].to_node and _vec(net, f.id) == (dx, dy)]
            assert len(nxt) == 1
            chain.append(nxt[0])
        assert len(chain) == 5
        assert chain[-1] in exits


@pytest.mark.parametrize("row", range(4))
def test_row_directions(grid, row):
    net = grid.network
    y = 500.0 * row
    horizontal = [e for e in net.edges if e.shape[0][1] == y and e.shape[-1][1] == y]
    assert len(horizontal) == 5
    west = row in (0, 2)
    for e in horizontal:
        dx, _ = _vec(net, e.id)
        assert (dx < 0) == west


@pytest.mark.parametrize("col", range(4))
def test_column_directions(grid, col):
    net = grid.network
    x = 500.0 * col
    vertical = [e for e in net.edges if e.shape[0][0] == x and e.shape[-1][0] == x]
    assert len(vertical) == 5
    north = col in (0, 2)
    for e in vertical:
        _, dy = _vec(net, e.id)
        assert (dy > 0) == north


def test_every_junction_has_two_incoming_and_two_outgoing(grid):
    net = grid.network
    for j in net.junctions:
        inc = {e.id for e in net.edges if e.to_node == j.id}
        out = {e.id for e in net.edges if e.from_node == j.id}
        assert set(j.incoming) == inc and len(inc) == 2
        assert set(j.outgoing) == out and len(out) == 2
        # one horizontal and one vertical approach
        kinds = sorted(_vec(net, e)[1] == 0 for e in inc)
        assert kinds == [False, True]


def test_two_phase_program_42_plus_3(grid):
    for j in grid.network.junctions:
        assert len(j.phases) == 2
        assert j.offset == 0.0
        assert j.cycle == pytest.approx(90.0)
        assert [set(p.green) for p in j.phases] == [{j.incoming[0]}, {j.incoming[1]}]
        for p in j.phases:
            assert (p.duration, p.yellow, p.all_red) == (42.0, 3.0, 0.0)


def test_perimeter_is_a_clockwise_loop(grid):
    net = grid.network
    ring = [junction_id(c, 0) for c in range(4)] + [junction_id(3, r) for r in range(1, 4)]
    ring += [junction_id(c, 3) for c in range(2, -1, -1)] + [junction_id(0, r) for r in range(2, 0, -1)]
    # ring lists the perimeter counter-clockwise; traffic must run the other way.
    pairs = {(e.from_node, e.to_node) for e in net.edges}
    for a, b in zip(ring, ring[1:] + ring[:1]):
        assert (b, a) in pairs and (a, b) not in pairs
    # Signed area of the driven loop is negative (clockwise).
    loop = ring[::-1]
    xy = [(net.node_by_id[n].x, net.node_by_id[n].y) for n in loop]
    area = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(xy, xy[1:] + xy[:1])) / 2
    assert area < 0


def test_corners_have_one_entry_and_one_exit(grid):
    net = grid.network
    jids = {j.id for j in net.junctions}
    for c, r in ((0, 0), (0, 3), (3, 0), (3, 3)):
        jid = junction_id(c, r)
        entries = [e for e in net.edges if e.to_node == jid and e.from_node not in jids]
        exits = [e for e in net.edges if e.from_node == jid and e.to_node not in jids]
        assert len(entries) == 1 and len(exits) == 1


def test_zones_by_midpoint(grid):
    net = grid.network
    zones = grid_zones(net)
    assert len(zones) == 9
    assert sorted(e for es in zones.values() for e in es) == sorted(e.id for e in net.edges)
    cell = 2500.0 / 3
    for z, es in zones.items():
        cx, cy = int(z[1]), int(z[2])
        for eid in es:
            e = net.edge(eid)
            mx = (e.shape[0][0] + e.shape[-1][0]) / 2
            my = (e.shape[0][1] + e.shape[-1][1]) / 2
            assert -500 + cx * cell <= mx < -500 + (cx + 1) * cell
            assert -500 + cy * cell <= my < -500 + (cy + 1) * cell


def test_zone_origins_and_destinations(grid):
    net = grid.network
    jids = {j.id for j in net.junctions}
    ends = zone_ends(net)
    for z, (origins, dests) in ends.items():
        if z == CENTRE:
            continue
        assert len(origins) == 1 and len(dests) == 1, z
        assert net.edge(origins[0]).from_node not in jids
        assert net.edge(dests[0]).to_node not in jids
    centre_o, centre_d = ends[CENTRE]
    assert set(centre_o) == set(centre_d)
    central = {junction_id(c, r) for c in (1, 2) for r in (1, 2)}
    assert len(centre_o) == 4
    for eid in centre_o:
        e = net.edge(eid)
        assert e.from_node in central and e.to_node in central
    # all 8 entries and 8 exits are used once
    assert len({o for z, (o, _) in ends.items() if z != CENTRE for o in o}) == 8
    assert len({d for z, (_, d) in ends.items() if z != CENTRE for d in d}) == 8


def _counts_by_pair(grid, trips):
    ends = zone_ends(grid.network)
    ids = [e.id for e in grid.network.edges]
    zone_of_o = {ids.index(e): z for z, (o, _) in ends.items() for e in o}
    zone_of_d = {ids.index(e): z for z, (_, d) in ends.items() for e in d}
    return zone_of_o, zone_of_d


def test_demand_table_2400_trips(grid):
    trips = grid.realise(np.random.default_rng(0)).trips
    assert len(trips) == 2400
    assert np.all(np.diff(trips.depart) >= 0)
    assert trips.depart.min() >= 0 and trips.depart.max() <= 1800
    zo, zd = _counts_by_pair(grid, trips)
    o = np.array([zo[i] for i in trips.origin])
    d = np.array([zd[i] for i in trips.destination])
    assert np.all(o != d)
    for w, (lo, hi, from_c, to_c, other) in enumerate(((0, 900, 10, 15, 15), (900, 1800, 10, 20, 20))):
        in_w = (trips.depart >= lo) & (trips.depart < hi)
        for a in sorted(set(zo.values())):
            for b in sorted(set(zd.values())):
                if a == b:
                    continue
                n = int(np.sum(in_w & (o == a) & (d == b)))
                want = from_c if a == CENTRE else to_c if b == CENTRE else other
                assert n == want, (w, a, b)


def test_every_od_pair_reachable(grid):
    net = grid.network
    n = len(net.edges)
    rows, cols = zip(*net.movements)
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    dist = shortest_path(adj, directed=True, unweighted=True)
    trips = grid.realise(np.random.default_rng(1)).trips
    pairs = set(zip(trips.origin.tolist(), trips.destination.tolist()))
    for a, b in pairs:
        assert np.isfinite(dist[a, b]), (net.edges[a].id, net.edges[b].id)
    ends = zone_ends(net)
    for za, (oa, _) in ends.items():
        for zb, (_, db) in ends.items():
            if za != zb:
                for a in oa:
                    for b in db:
                        assert np.isfinite(dist[net.edge_index[a], net.edge_index[b]]), (a, b)


def test_same_seed_same_trips(grid):
    a = grid.realise(np.random.default_rng(7)).trips
    b = grid.realise(np.random.default_rng(7)).trips
    for f in ("depart", "origin", "destination", "equipped"):
        assert np.array_equal(getattr(a, f), getattr(b, f))


@settings(max_examples=20, deadline=None)
@given(ratio=st.sampled_from([0.0, 0.25, 0.5, 1.0]), seed=st.integers(0, 2**32 - 1))
def test_equipped_junction_ratio_drawn_with_the_seed(ratio, seed):
    sc = manhattan_grid(equipped_junctions=ratio)
    eq = sc.realise(np.random.default_rng(seed)).equipped_junctions
    assert len(eq) == round(16 * ratio)
    assert eq <= {j.id for j in sc.network.junctions}


def test_explicit_junctions():
    sc = manhattan_grid(junctions=["J00", "J33"])
    assert sc.realise(np.random.default_rng(0)).equipped_junctions == {"J00", "J33"}


def test_unknown_junctions_list_valid_ones():
    with pytest.raises(ConfigError, match=r"junctions.*'J44'.*valid: J00"):
        manhattan_grid(junctions=["J00", "J44"])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"equipped_junctions": 1.5}, "equipped_junctions"),
        ({"penetration": -0.1}, "penetration"),
        ({"duration": 0}, "duration"),
        ({"spacing": -5}, "spacing"),
        ({"cycle": 4, "yellow": 3}, "yellow"),
        ({"step_length": 0}, "step_length"),
    ],
)
def test_bad_values_name_the_parameter(kwargs, name):
    with pytest.raises(ConfigError, match=name):
        manhattan_grid(**kwargs)


# -- grids of any size -------------------------------------------------------------------------------------------


def test_default_is_the_papers_four_by_four():
    a, b = manhattan_grid(), manhattan_grid(rows=4, cols=4)
    assert a.network == b.network and a.demand == b.demand


@pytest.mark.parametrize("rows, cols", [(2, 2), (3, 5), (8, 8), (12, 11)])
def test_any_size_keeps_the_pattern(rows, cols):
    from v2i.scenarios.manhattan import grid_network

    net = grid_network(rows=rows, cols=cols)
    assert len(net.junctions) == rows * cols
    assert len(net.edges) == rows * (cols + 1) + cols * (rows + 1)
    wide = max(rows, cols) > 10
    for j in net.junctions:
        assert len(j.incoming) == 2 and len(j.outgoing) == 2
    for r in range(rows):  # even rows west, odd rows east
        j = net.junction(junction_id(1, r, wide))
        dx, _ = _vec(net, j.incoming[0])
        assert (dx < 0) == (r % 2 == 0)
    for c in range(cols):  # even columns north, odd columns south
        j = net.junction(junction_id(c, 1, wide))
        _, dy = _vec(net, j.incoming[1])
        assert (dy > 0) == (c % 2 == 0)


def test_wide_grids_separate_the_indices():
    net = manhattan_grid(rows=12, cols=11).network
    ids = {j.id for j in net.junctions}
    assert "J10_11" in ids and "J1_11" in ids and len(ids) == 132


@pytest.mark.parametrize("rows, cols", [(8, 8), (5, 12)])
def test_scaled_demand_keeps_the_load_per_edge(rows, cols):
    from v2i.scenarios.manhattan import demand_scale, grid_network, mean_route_length

    paper = manhattan_grid().network
    net = grid_network(rows=rows, cols=cols)
    scale = demand_scale(net, rows, cols)
    load = 2400 * scale * mean_route_length(net) / len(net.edges)
    assert load == pytest.approx(2400 * mean_route_length(paper) / len(paper.edges))
    sc = manhattan_grid(rows=rows, cols=cols)
    trips = sc.realise(np.random.default_rng(0)).trips
    # 72 pairs x 2 windows, each count rounded: within one trip per block of the exact scale
    assert abs(len(trips) - 2400 * scale) <= 144
    assert np.all(trips.origin != trips.destination)


def test_mean_route_length_by_blocks_of_origins(monkeypatch):
    """The distances are summed a block of origins at a time (memory), and blocks of one origin give the same mean."""
    from v2i.scenarios import manhattan

    net = manhattan.grid_network(rows=6, cols=5)
    whole = manhattan.mean_route_length(net)
    monkeypatch.setattr(manhattan, "_ROUTE_BLOCK_BYTES", 1)
    assert manhattan.mean_route_length(net) == pytest.approx(whole, rel=1e-12)
    # the mean from the full origins x edges table, as the rule in docs/experiments.md states it
    from scipy.sparse.csgraph import dijkstra

    from v2i.routing import EdgeRouter

    idx, length = net.edge_index, np.array([e.length for e in net.edges])
    dist = dijkstra(EdgeRouter(len(net.edges), net.movements).graph(length), directed=True)
    ends = manhattan.zone_ends(net)
    total = weight = 0.0
    for (zo, zd), n in manhattan._pair_weights(sorted(ends), manhattan.DEMAND_TABLE).items():
        o, d = [idx[e] for e in ends[zo][0]], [idx[e] for e in ends[zd][1]]
        if o and d:
            total += n * float(np.mean(dist[np.ix_(o, d)] + length[o][:, None]))
            weight += n
    assert whole == pytest.approx(total / weight, rel=1e-12)


def test_scaled_demand_pairs_reachable():
    sc = manhattan_grid(rows=6, cols=7)
    net = sc.network
    n = len(net.edges)
    r, c = zip(*net.movements)
    dist = shortest_path(csr_matrix((np.ones(len(r)), (r, c)), shape=(n, n)), directed=True, unweighted=True)
    trips = sc.realise(np.random.default_rng(2)).trips
    assert np.all(np.isfinite(dist[trips.origin, trips.destination]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rows": 1}, r"rows must be at least 2.*got 1"),
        ({"cols": 0}, r"cols must be at least 2.*got 0"),
        ({"rows": 2.5}, r"rows must be a whole number.*2.5"),
        ({"rows": True}, r"rows must be a whole number"),
    ],
)
def test_bad_sizes_name_value_and_rule(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        manhattan_grid(**kwargs)


def test_too_large_for_memory_is_refused_before_building():
    from v2i.scenarios.manhattan import check_memory

    need = check_memory(50, 50, available=1 << 60)
    assert need > 0
    with pytest.raises(ConfigError, match=r"grid 50x50: a run needs about .* GiB .* available"):
        check_memory(50, 50, available=need - 1)
    with pytest.raises(ConfigError, match=r"grid 100000x100000"):
        manhattan_grid(rows=100_000, cols=100_000)  # would take minutes and terabytes if built


@pytest.mark.parametrize("text, want", [("8x8", (8, 8)), ("4X6", (4, 6))])
def test_parse_grid(text, want):
    from v2i.scenarios.manhattan import parse_grid

    assert parse_grid(text) == want


@pytest.mark.parametrize(
    "text, match",
    [("0x4", "at least 2"), ("4", "ROWSxCOLS"), ("ax4", "ROWSxCOLS"), ("4x4x4", "ROWSxCOLS"), ("1x9", "at least 2")],
)
def test_parse_grid_refuses(text, match):
    from v2i.scenarios.manhattan import parse_grid

    with pytest.raises(ConfigError, match=match):
        parse_grid(text)
