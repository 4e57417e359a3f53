"""Pairs of nodes within a distance, compiled (numba): the statistical model's per-update neighbour search.

:func:`~v2i.comm.statistical.pairs_within` is the numpy formulation (a grid
of ``r``-wide cells, each cell searched against itself and four of its
neighbours); :func:`pairs_within_compiled` runs the same search as one
compiled loop and returns the same pairs in the same order, so that every
sum taken over them (the MAC fixed point's load per station) is the same to
the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: ``keep`` of :func:`_pairs_dxy` that keeps every pair.
_ALL = np.zeros(0, np.bool_)


@njit(cache=True)
def _pairs_dxy(xy, r, keep, diffs=True):  # pragma: no cover - compiled
    """The pairs ``(i, j)`` of :func:`pairs_within_compiled` as two columns, and their ``xy[i] - xy[j]`` (m).

    Only the pairs with ``keep`` true at one end or both are written (all
    of them when ``keep`` is empty), in their order; the last value
    returned is the number of pairs found, written or not. Without
    ``diffs`` the differences are not written (two empty arrays).
    """
    n = xy.shape[0]
    c0 = np.empty(n, np.int64)
    c1 = np.empty(n, np.int64)
    for a in range(n):
        c0[a] = np.int64(np.floor(xy[a, 0] / r))
        c1[a] = np.int64(np.floor(xy[a, 1] / r))
    c0 -= c0.min()
    c1 -= c1.min()
    w = c1.max() + 3
    key = c0 * w + c1 + 1
    offs = (0, w - 1, w, w + 1, 1)
    lo = np.empty((5, n), np.int64)
    hi = np.empty((5, n), np.int64)
    total = 0
    kmax = key.max()
    if kmax <= 4 * n + 4096:
        # Few cells (the usual case): a counting sort, which is stable and so gives the permutation of
        # a stable argsort, and the start of every cell, from which each range is read directly.
        start = np.zeros(kmax + 2, np.int64)
        for a in range(n):
            start[key[a] + 1] += 1
        for k in range(kmax + 1):
            start[k + 1] += start[k]
        fill = start[:-1].copy()
        order = np.empty(n, np.int64)
        for a in range(n):
            order[fill[key[a]]] = a
            fill[key[a]] += 1
        sk = key[order]
        for kk in range(5):
            off = offs[kk]
            for row in range(n):
                target = sk[row] + off
                if target > kmax:
                    a, b = n, n
                else:
                    a, b = start[target], start[target + 1]
                if kk == 0:
                    a = row + 1
                lo[kk, row] = a
                hi[kk, row] = b
                if b > a:
                    total += b - a
    else:
        order = np.argsort(key, kind="mergesort")
        sk = key[order]
        # The ranges are those of np.searchsorted (left and right) on the sorted keys; the targets grow
        # with the row, so two pointers that only move forward find them without a binary search per
        # point (whose unpredictable branches cost more than the rest of the search).
        for kk in range(5):
            off = offs[kk]
            a = 0
            b = 0
            for row in range(n):
                target = sk[row] + off
                while a < n and sk[a] < target:
                    a += 1
                while b < n and sk[b] <= target:
                    b += 1
                first = row + 1 if kk == 0 else a
                lo[kk, row] = first
                hi[kk, row] = b
                if b > first:
                    total += b - first
    r2 = r * r
    pi = np.empty(total, np.int64)
    pj = np.empty(total, np.int64)
    dx = np.empty(total if diffs else 0)
    dy = np.empty(total if diffs else 0)
    m = 0
    found = 0
    # 1 where a pair with that end is kept: every pair is written and the count moves on by its test,
    # without a branch (half the nodes offer frames: a branch on it is mispredicted half the time).
    k8 = np.ones(n, np.int64)
    if keep.size:
        for a in range(n):
            k8[a] = 1 if keep[a] else 0
    for kk in range(5):
        for row in range(n):
            a = order[row]
            xa0 = xy[a, 0]
            xa1 = xy[a, 1]
            ka = k8[a]
            for x in range(lo[kk, row], hi[kk, row]):
                b = order[x]
                d0 = xa0 - xy[b, 0]
                d1 = xa1 - xy[b, 1]
                if d0 * d0 + d1 * d1 <= r2:
                    found += 1
                    pi[m] = a
                    pj[m] = b
                    if diffs:
                        dx[m] = d0
                        dy[m] = d1
                    m += ka | k8[b]
    # Views of the first m candidates: their buffers are freed with them.
    return pi[:m], pj[:m], dx[: m if diffs else 0], dy[: m if diffs else 0], found


@njit(cache=True)
def _pairs(xy, r):  # pragma: no cover - compiled
    pi, pj, _, _, _ = _pairs_dxy(xy, r, _ALL)
    res = np.empty((pi.size, 2), np.int64)
    res[:, 0] = pi
    res[:, 1] = pj
    return res


@njit(cache=True)
def _directed(xy, r):  # pragma: no cover - compiled
    pi, pj, _, _, _ = _pairs_dxy(xy, r, _ALL)
    k = pi.size
    i = np.empty(2 * k, np.int64)
    j = np.empty(2 * k, np.int64)
    i[:k] = pi
    i[k:] = pj
    j[:k] = pj
    j[k:] = pi
    return i, j


def pairs_within_compiled(xy: np.ndarray, r: float) -> np.ndarray:
    """Pairs of points at most ``r`` (m) apart, each once as ``(i, j)``; shape (k, 2).

    Parameters
    ----------
    xy : (n, 2) float array
        m, positions (at least 2 points; ``r`` > 0).
    r : float
        m, the distance.

    Returns
    -------
    (k, 2) int64 array
        The pairs of :func:`~v2i.comm.statistical.pairs_within`, in its order.
    """
    return _pairs(np.ascontiguousarray(xy, float), float(r))


def pairs_within_directed(xy: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Each pair of :func:`pairs_within_compiled` both ways: ``(i, j)`` then ``(j, i)``, as two int64 columns.

    The ``pair_i, pair_j`` of :func:`~v2i.comm.mac.finite_load_fixed_point`
    (the pairs' first ends then their second ends, and the other way round).
    """
    xy = np.ascontiguousarray(xy, float).reshape(-1, 2)
    if xy.shape[0] < 2 or not r > 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return _directed(xy, float(r))


def pairs_within_dxy(
    xy: np.ndarray, r: float, keep: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pairs of :func:`pairs_within_compiled` as ``i, j`` (int64) and ``xy[i] - xy[j]`` per coordinate (m).

    The differences are those the search compares with ``r``; ``np.hypot``
    of them is the pair's distance, as computed from the rows. ``keep``
    (bool per point): only the pairs with ``keep`` true at one end or both,
    in their order.
    """
    xy = np.ascontiguousarray(xy, float).reshape(-1, 2)
    if xy.shape[0] < 2 or not r > 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    keep = _ALL if keep is None else np.ascontiguousarray(keep, np.bool_)
    return _pairs_dxy(xy, float(r), keep)[:4]


@njit(cache=True)
def _near(xy, rows, r2):  # pragma: no cover - compiled
    """``(k, j)`` with ``|xy[rows[k]] - xy[j]|**2 <= r2`` and ``j != rows[k]``, sorted by ``k`` then ``j``."""
    n = xy.shape[0]
    total = 0
    for k in range(rows.size):
        a = rows[k]
        for j in range(n):
            d0 = xy[a, 0] - xy[j, 0]
            d1 = xy[a, 1] - xy[j, 1]
            if d0 * d0 + d1 * d1 <= r2 and j != a:
                total += 1
    out_k = np.empty(total, np.int64)
    out_j = np.empty(total, np.int64)
    m = 0
    for k in range(rows.size):
        a = rows[k]
        for j in range(n):
            d0 = xy[a, 0] - xy[j, 0]
            d1 = xy[a, 1] - xy[j, 1]
            if d0 * d0 + d1 * d1 <= r2 and j != a:
                out_k[m] = k
                out_j[m] = j
                m += 1
    return out_k, out_j


def near_candidates(xy: np.ndarray, rows: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(k, j)``: node ``j`` may be within ``r`` (m) of node ``rows[k]`` (not itself), by ``k`` then ``j``.

    A superset of the pairs within ``r``: the squared distance is compared
    with a radius a hair wider, so that the caller decides on the exact
    distances (``np.hypot``, as the distance matrix of
    :meth:`~v2i.comm.nodes.NodePositions.within`) and keeps the matrix's
    pairs, order and values.
    """
    rw = r * (1 + 1e-9) + 1e-9
    return _near(np.ascontiguousarray(xy, float), np.ascontiguousarray(rows, np.int64), rw * rw)


@njit(cache=True)
def _near_dxy(xy, rows, r2):  # pragma: no cover - compiled
    """:func:`_near` and the coordinate differences ``xy[rows[k]] - xy[j]`` (m) of each pair."""
    out_k, out_j = _near(xy, rows, r2)
    dx = np.empty(out_k.size)
    dy = np.empty(out_k.size)
    for m in range(out_k.size):
        a = rows[out_k[m]]
        b = out_j[m]
        dx[m] = xy[a, 0] - xy[b, 0]
        dy[m] = xy[a, 1] - xy[b, 1]
    return out_k, out_j, dx, dy


@njit(cache=True)
def _keep_within(k, j, d, r):  # pragma: no cover - compiled
    """The pairs with ``d <= r``, in their order."""
    m = 0
    for x in range(d.size):
        if d[x] <= r:
            m += 1
    ok = np.empty(m, np.int64)
    oj = np.empty(m, np.int64)
    od = np.empty(m)
    m = 0
    for x in range(d.size):
        if d[x] <= r:
            ok[m] = k[x]
            oj[m] = j[x]
            od[m] = d[x]
            m += 1
    return ok, oj, od


def near_within(xy: np.ndarray, rows: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs ``(k, j, d)``: node ``j`` (not ``rows[k]``) at ``d <= r`` (m) from node ``rows[k]``, by ``k`` then ``j``.

    :func:`near_candidates` decided on ``np.hypot`` of the coordinate
    differences: the pairs, order and distances of the full distance matrix
    of :meth:`~v2i.comm.nodes.NodePositions.within`, with one numpy call.
    """
    rw = r * (1 + 1e-9) + 1e-9
    k, j, dx, dy = _near_dxy(np.ascontiguousarray(xy, float), np.ascontiguousarray(rows, np.int64), rw * rw)
    return _keep_within(k, j, np.hypot(dx, dy), float(r))
