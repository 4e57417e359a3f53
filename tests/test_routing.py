"""Batched fastest paths on the edge graph."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from v2i.scenarios import manhattan_grid
from v2i import routing
from v2i.routing import EdgeRouter

# 0 -> 1 -> 3 (short) and 0 -> 2 -> 3 (long); 4 is isolated
MOVES = [(0, 1), (0, 2), (1, 3), (2, 3)]


def test_fastest_path_follows_the_weights():
    r = EdgeRouter(5, MOVES)
    w = np.array([10.0, 20.0, 40.0, 10.0, 1.0])
    flat, lens = r.routes(w, np.array([0]), np.array([3]))
    assert flat.tolist() == [0, 1, 3] and lens.tolist() == [3]
    w[1] = 100.0  # a jam on edge 1
    flat, _ = r.routes(w, np.array([0]), np.array([3]))
    assert flat.tolist() == [0, 2, 3]


def test_batch_of_vehicles_and_origins():
    r = EdgeRouter(5, MOVES)
    w = np.array([10.0, 20.0, 40.0, 10.0, 1.0])
    o = np.array([0, 1, 0, 3, 2, 0])
    d = np.array([3, 3, 1, 3, 3, 2])
    flat, lens = r.routes(w, o, d)
    routes = np.split(flat, np.cumsum(lens)[:-1])
    assert [x.tolist() for x in routes] == [[0, 1, 3], [1, 3], [0, 1], [3], [2, 3], [0, 2]]


def test_reachability():
    r = EdgeRouter(5, MOVES)
    ok = r.reachable(np.ones(5), np.array([0, 3, 4, 1]), np.array([3, 0, 4, 2]))
    assert ok.tolist() == [True, False, True, False]


def test_unreachable_route_is_an_error():
    r = EdgeRouter(5, MOVES)
    with pytest.raises(ValueError, match="unreachable"):
        r.routes(np.ones(5), np.array([3]), np.array([0]))


def test_duplicate_movements_do_not_add_up():
    r = EdgeRouter(4, [(0, 1), (0, 1), (1, 3), (0, 2), (2, 3)])
    w = np.array([1.0, 5.0, 4.0, 1.0])  # 0-1-3 costs 6, 0-2-3 costs 5
    flat, _ = r.routes(w, np.array([0]), np.array([3]))
    assert flat.tolist() == [0, 2, 3]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 60), chunk=st.sampled_from([1, 3, 10**7]))
def test_routes_are_shortest_and_valid(seed, n, chunk):
    """On the Manhattan grid with random weights: every route is a chain of
    movements from origin to destination whose cost is Dijkstra's distance,
    however the origins are split into batches."""
    net = manhattan_grid().network
    rng = np.random.default_rng(seed)
    n_e = len(net.edges)
    w = rng.uniform(5, 100, n_e)
    r = EdgeRouter(n_e, net.movements)
    o = rng.integers(0, n_e, n)
    d = rng.integers(0, n_e, n)
    ok = r.reachable(w, o, d)
    o, d = o[ok], d[ok]
    old = routing.MAX_CELLS
    routing.MAX_CELLS = chunk * n_e
    try:
        flat, lens = r.routes(w, o, d)
    finally:
        routing.MAX_CELLS = old
    dist = dijkstra(r.graph(w), directed=True)
    moves = set(net.movements)
    for k, route in enumerate(np.split(flat, np.cumsum(lens)[:-1]) if o.size else []):
        assert route[0] == o[k] and route[-1] == d[k]
        assert all((int(a), int(b)) in moves for a, b in zip(route[:-1], route[1:]))
        assert w[route[1:]].sum() == pytest.approx(dist[o[k], d[k]])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 80), chunk=st.sampled_from([1, 3, 10**7]))
def test_walk_and_numpy_read_back_agree(seed, n, chunk):
    """The Python walk of small batches and the numpy read-back of large ones
    give the same routes, on weights with many equal-time paths (whole
    seconds) as well as distinct ones."""
    net = manhattan_grid().network
    rng = np.random.default_rng(seed)
    n_e = len(net.edges)
    w = rng.integers(1, 4, n_e).astype(float) if seed % 2 else rng.uniform(5, 100, n_e)
    r = EdgeRouter(n_e, net.movements)
    o = rng.integers(0, n_e, n)
    d = rng.integers(0, n_e, n)
    ok = r.reachable(w, o, d)
    o, d = o[ok], d[ok]
    if o.size == 0:
        return
    old = routing.MAX_CELLS
    routing.MAX_CELLS = chunk * n_e
    try:
        walked = r._walk(r.graph(w), o, d)
        read = r._read_back(r.graph(w), o, d)
    finally:
        routing.MAX_CELLS = old
    assert walked[0].dtype == read[0].dtype == np.int32
    assert walked[1].dtype == read[1].dtype == np.int64
    np.testing.assert_array_equal(walked[0], read[0])
    np.testing.assert_array_equal(walked[1], read[1])


def test_walk_reports_an_unreachable_destination():
    r = EdgeRouter(5, MOVES)
    with pytest.raises(ValueError, match="unreachable"):
        r._walk(r.graph(np.ones(5)), np.array([3]), np.array([0]))
