"""The compiled route search gives scipy's routes, ties included."""

from __future__ import annotations

import numpy as np
import pytest

from v2i.routing import EdgeRouter
from v2i.scenarios import manhattan_grid

pytest.importorskip("numba")


def _random_graph(rng, n, p):
    """Movements of a random directed graph with a ring, so every node reaches every other."""
    mv = {(i, (i + 1) % n) for i in range(n)}
    a, b = np.nonzero(rng.random((n, n)) < p)
    mv.update((int(x), int(y)) for x, y in zip(a, b) if x != y)
    return sorted(mv)


@pytest.mark.parametrize("seed", range(40))
def test_routes_equal_scipy_on_tied_weights(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 60))
    r = EdgeRouter(n, _random_graph(rng, n, float(rng.uniform(0.05, 0.4))))
    # small integer weights: many paths of equal cost, so the heap's order decides
    w = rng.integers(1, 4, n).astype(float)
    k = int(rng.integers(1, 3 * n))
    o = rng.integers(0, n, k)
    d = rng.integers(0, n, k)
    flat_s, len_s = r.routes(w, o, d)
    flat_c, len_c = r.routes(w, o, d, compiled=True)
    np.testing.assert_array_equal(len_c, len_s)
    np.testing.assert_array_equal(flat_c, flat_s)
    assert flat_c.dtype == np.int32 and len_c.dtype == np.int64


@pytest.mark.parametrize("seed", range(5))
def test_routes_equal_scipy_on_the_grid(seed):
    net = manhattan_grid().network
    n = len(net.edges)
    r = EdgeRouter(n, net.movements)
    rng = np.random.default_rng(seed)
    length = np.array([e.length for e in net.edges])
    # free-flow times (equal blocks: ties everywhere), then some edges slowed
    for w in (length / 13.89, length / 13.89 + rng.integers(0, 3, n) * 5.0):
        o = rng.integers(0, n, 300)
        d = rng.integers(0, n, 300)
        ok = r.reachable(w, o, d)
        o, d = o[ok], d[ok]
        flat_s, len_s = r.routes(w, o, d)
        flat_c, len_c = r.routes(w, o, d, compiled=True)
        np.testing.assert_array_equal(len_c, len_s)
        np.testing.assert_array_equal(flat_c, flat_s)


def test_unreachable_destination_raises():
    r = EdgeRouter(3, [(0, 1), (1, 2)])
    with pytest.raises(ValueError, match="unreachable"):
        r.routes(np.ones(3), np.array([2]), np.array([0]), compiled=True)


def test_route_to_its_own_origin_is_one_edge():
    r = EdgeRouter(3, [(0, 1), (1, 2), (2, 0)])
    flat, lens = r.routes(np.ones(3), np.array([1, 1]), np.array([1, 0]), compiled=True)
    np.testing.assert_array_equal(lens, [1, 3])
    np.testing.assert_array_equal(flat, [1, 1, 2, 0])


def _guided_router(n, movements, ends):
    r = EdgeRouter(n, movements, ends=ends)
    if r._ex.size == 0:  # below GUIDE_MIN: force the guided search for the test
        r._ex = np.ascontiguousarray(np.asarray(ends, float)[:, 0])
        r._ey = np.ascontiguousarray(np.asarray(ends, float)[:, 1])
    return r


@pytest.mark.parametrize("seed", range(40))
def test_guided_routes_equal_scipy_on_tied_weights(seed):
    """The search bounded by the edges' ends gives scipy's routes, ties and arbitrary geometry included."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 60))
    mv = _random_graph(rng, n, float(rng.uniform(0.05, 0.4)))
    # ends on a coarse lattice (many equal bounds), some edges of the same end
    ends = rng.integers(0, 4, (n, 2)).astype(float) * float(rng.choice([0.5, 1.0, 3.0]))
    r = _guided_router(n, mv, ends)
    w = rng.integers(1, 4, n).astype(float)
    k = int(rng.integers(1, 3 * n))
    o = rng.integers(0, n, k)
    d = rng.integers(0, n, k)
    flat_s, len_s = r.routes(w, o, d)
    flat_c, len_c = r.routes(w, o, d, compiled=True)
    np.testing.assert_array_equal(len_c, len_s)
    np.testing.assert_array_equal(flat_c, flat_s)


@pytest.mark.parametrize("size", [4, 12])
def test_guided_routes_equal_scipy_on_grids(size):
    """On grids (equal blocks: ties everywhere), free-flow and slowed times alike."""
    net = manhattan_grid(rows=size, cols=size).network
    n = len(net.edges)
    ends = np.array([e.shape[-1] for e in net.edges])
    r = _guided_router(n, net.movements, ends)
    rng = np.random.default_rng(size)
    length = np.array([e.length for e in net.edges])
    for w in (length / 13.89, length / 13.89 + rng.integers(0, 3, n) * 5.0, length / 13.89 * rng.uniform(1, 3, n)):
        o = rng.integers(0, n, 400)
        d = rng.integers(0, n, 400)
        ok = r.reachable(w, o, d)
        o, d = o[ok], d[ok]
        flat_s, len_s = r.routes(w, o, d)
        flat_c, len_c = r.routes(w, o, d, compiled=True)
        np.testing.assert_array_equal(len_c, len_s)
        np.testing.assert_array_equal(flat_c, flat_s)


def test_guided_unreachable_destination_raises():
    r = _guided_router(3, [(0, 1), (1, 2)], np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))
    with pytest.raises(ValueError, match="unreachable"):
        r.routes(np.ones(3), np.array([2]), np.array([0]), compiled=True)
    flat, lens = r.routes(np.ones(3), np.array([1, 0]), np.array([1, 2]), compiled=True)
    np.testing.assert_array_equal(lens, [1, 3])
    np.testing.assert_array_equal(flat, [1, 0, 1, 2])
