"""The compiled neighbour search returns the numpy search's pairs, in its order."""

import numpy as np
import pytest


@pytest.mark.parametrize("n, half_width", [(2, 10.0), (40, 100.0), (300, 600.0), (2000, 3000.0)])
def test_compiled_is_the_numpy_search(n, half_width):
    from v2i.comm.statistical import pairs_within

    rng = np.random.default_rng(n)
    xy = rng.uniform(-half_width, half_width, (n, 2))
    xy[: n // 3] = np.round(xy[: n // 3] / 57.0) * 57.0  # coincident points, and pairs exactly r apart
    for r in (57.0, 114.0, 333.3):
        assert np.array_equal(pairs_within(xy, r), pairs_within(xy, r, compiled=False))


@pytest.mark.parametrize("spread", [False, True])
def test_differences_and_directed_pairs(spread):
    from v2i.comm.neighbours import pairs_within_directed, pairs_within_dxy
    from v2i.comm.statistical import pairs_within

    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 900, (250, 2))
    if spread:  # far-apart clusters: more cells than the counting sort takes, the sorted-key search
        xy[::2] += 3e6
    for r in (50.0, 114.15, 227.75):
        want = pairs_within(xy, r, compiled=False)
        pi, pj, dx, dy = pairs_within_dxy(xy, r)
        assert pi.dtype == pj.dtype == np.int64
        assert np.array_equal(pi, want[:, 0]) and np.array_equal(pj, want[:, 1])
        assert np.array_equal(dx, xy[want[:, 0], 0] - xy[want[:, 1], 0])
        assert np.array_equal(dy, xy[want[:, 0], 1] - xy[want[:, 1], 1])
        keep = rng.uniform(size=xy.shape[0]) < 0.3
        kept = keep[want[:, 0]] | keep[want[:, 1]]
        ki, kj, kx, ky = pairs_within_dxy(xy, r, keep)
        assert np.array_equal(ki, pi[kept]) and np.array_equal(kj, pj[kept])
        assert np.array_equal(kx, dx[kept]) and np.array_equal(ky, dy[kept])
        i, j = pairs_within_directed(xy, r)
        assert np.array_equal(i, np.concatenate([want[:, 0], want[:, 1]]))
        assert np.array_equal(j, np.concatenate([want[:, 1], want[:, 0]]))
    for empty in (pairs_within_dxy(xy[:1], 10.0), pairs_within_directed(xy, 0.0)):
        assert all(a.size == 0 for a in empty)


def test_near_within_is_the_matrix():
    from v2i.comm.neighbours import near_within
    from v2i.comm.nodes import NodePositions

    rng = np.random.default_rng(9)
    xy = np.round(rng.uniform(0, 600, (200, 2)) / 60.0) * 60.0  # pairs exactly r apart, coincident nodes
    nodes = NodePositions(np.arange(200), xy)
    rows = np.array([0, 5, 5, 17, 199])
    for r in (60.0, 120.0, 361.0):
        for g, w in zip(near_within(xy, rows, r), nodes.within(rows, r)):
            assert np.array_equal(g, w)
