"""The compiled steps of the statistical model's position update give the numpy formulations' results."""

import numpy as np
import pytest

from v2i.comm import poskernels as pk
from v2i.comm.connections import CLOSED, OPEN, OPENING
from v2i.comm.nodes import NodePositions


def renumber_numpy(old_ids, rsu_ids, rsu_xy, ids, xy, old_frames, old_p):
    """NodePositions.update and the carry-over of Statistical80211p.update_positions, as numpy did them."""
    nodes = NodePositions(rsu_ids, rsu_xy)
    nodes.ids = old_ids
    gone = nodes.update(ids, xy)
    k = np.minimum(np.searchsorted(old_ids, nodes.ids), old_ids.size - 1)
    keep = old_ids[k] == nodes.ids
    frames = np.where(keep, old_frames[k], 0.0)
    p0 = np.where(keep, old_p[k], 0.0) if old_p.size == old_ids.size else np.zeros(nodes.ids.size)
    return nodes.ids, nodes.xy, gone, frames, p0


@pytest.mark.parametrize("seed", range(5))
def test_renumber_is_numpy(seed):
    rng = np.random.default_rng(seed)
    rsu_ids = np.arange(6, dtype=np.int64) if seed != 3 else np.array([4, 0, 2], np.int64)  # unsorted RSUs
    rsu_xy = rng.uniform(0, 100, (rsu_ids.size, 2))
    pool = 10**9 + rng.choice(400, 120, replace=False)
    old_v = np.sort(rng.choice(pool, 80, replace=False))
    old_ids = np.sort(np.concatenate([rsu_ids, old_v]))
    ids = rng.choice(pool, 70, replace=False)  # the traffic's order, not sorted
    if seed == 4:
        ids = np.sort(ids)
    xy = rng.uniform(0, 1000, (ids.size, 2))
    old_frames = rng.integers(0, 9, old_ids.size).astype(float)
    old_p = rng.uniform(0, 1, old_ids.size) if seed != 2 else np.zeros(3)  # no usable last solution
    got = pk.renumber(old_ids, rsu_ids, rsu_xy, ids, xy, old_frames, old_p)
    want = renumber_numpy(old_ids, rsu_ids, rsu_xy, ids, xy, old_frames, old_p)
    for g, w in zip(got, want):
        assert g.dtype == w.dtype and np.array_equal(g, w)


def test_renumber_repeated_id_takes_the_old_values():
    old_ids = np.array([0, 10, 20, 30], np.int64)
    got = pk.renumber(old_ids, old_ids[:1], np.zeros((1, 2)), np.array([20, 20, 40]), np.ones((3, 2)),
                      np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.1, 0.2, 0.3, 0.4]))  # fmt: skip
    want = renumber_numpy(old_ids, old_ids[:1], np.zeros((1, 2)), np.array([20, 20, 40]), np.ones((3, 2)),
                          np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.1, 0.2, 0.3, 0.4]))  # fmt: skip
    for g, w in zip(got, want):
        assert np.array_equal(g, w)


def test_broken_by_is_isin():
    rng = np.random.default_rng(7)
    n, cap = 300, 400
    src = rng.integers(0, 60, cap)
    dst = rng.integers(0, 60, cap)
    state = rng.choice([OPENING, OPEN, CLOSED], cap).astype(np.int8)
    broken = rng.uniform(size=cap) < 0.2
    gone = np.sort(rng.choice(60, 9, replace=False))
    hit = np.isin(src[:n], gone) | np.isin(dst[:n], gone)
    want = np.flatnonzero(hit & (state[:n] != CLOSED) & ~broken[:n])
    assert np.array_equal(pk.broken_by(gone, src, dst, state, broken, n, CLOSED), want)
    assert pk.broken_by(gone[:0], src, dst, state, broken, n, CLOSED).size == 0


def test_candidate_steps_are_numpy():
    rng = np.random.default_rng(3)
    n_rsu, k = 5, 90
    rows = np.sort(rng.choice([0, 1, 3, 4], k))  # an RSU without candidates
    ri = rng.integers(0, 200, k)
    lam = rng.uniform(0, 30, k)
    q = rng.uniform(0, 1, k)
    q[::7] = 1e-9
    q[1::7] = 1e-10
    keep = q >= 1e-9
    for g, w in zip(pk.keep_heard(rows, ri, lam, q, 1e-9), (rows[keep], ri[keep], lam[keep], q[keep])):
        assert np.array_equal(g, w)
    ptr = pk.row_starts(rows, n_rsu)
    assert np.array_equal(ptr, np.searchsorted(rows, np.arange(n_rsu + 1)))
    s_idx = np.array([3, 0, 2, 3, 4, 1], np.int64)
    start, cnt = ptr[s_idx], ptr[s_idx + 1] - ptr[s_idx]
    mi = np.repeat(np.arange(s_idx.size), cnt)
    at = np.repeat(start - (np.cumsum(cnt) - cnt), cnt) + np.arange(int(cnt.sum()))
    for g, w in zip(pk.gather_heard(ptr, s_idx, ri, lam, q), (mi, ri[at], lam[at], q[at])):
        assert np.array_equal(g, w)
    air = rng.uniform(1e-4, 1e-3, s_idx.size)
    assert np.array_equal(pk.hidden_exponent(lam[at], 2.0, air, mi), -lam[at] * 2.0 * air[mi])


@pytest.mark.parametrize(
    "vehicle_ids",
    [
        [10**9 + 7, 10**9 + 3, 10**9 + 7, 10**9 + 1],  # repeated ids: the stable order
        [10**12, 10**9 + 5, 10**9, 10**10 + 3, 10**9 + 1],  # a span far above the count: the merge sort
        [5, 40, 2, 30],  # vehicle ids below an RSU's: the whole table sorted
        [3, 9, 12],  # a vehicle id equal to the last RSU's: the RSU first
    ],
)
def test_renumber_orders(vehicle_ids):
    rng = np.random.default_rng(1)
    rsu_ids = np.array([0, 1, 3], np.int64)
    ids = np.array(vehicle_ids, np.int64)
    old_ids = np.array([0, 1, 3, 5, 10**9 + 3], np.int64)
    args = (old_ids, rsu_ids, rng.uniform(0, 9, (3, 2)), ids, rng.uniform(0, 9, (ids.size, 2)),
            rng.uniform(0, 9, old_ids.size), rng.uniform(0, 1, old_ids.size))  # fmt: skip
    for g, w in zip(pk.renumber(*args), renumber_numpy(*args)):
        assert g.dtype == w.dtype and np.array_equal(g, w)
