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


@njit(cache=True)
def _pairs(xy, r):  # pragma: no cover - compiled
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
    order = np.argsort(key, kind="mergesort")
    sk = key[order]
    offs = (0, w - 1, w, w + 1, 1)
    r2 = r * r
    cap = 64 + 8 * n
    out_i = np.empty(cap, np.int64)
    out_j = np.empty(cap, np.int64)
    m = 0
    for kk in range(5):
        off = offs[kk]
        for row in range(n):
            target = sk[row] + off
            lo = row + 1 if kk == 0 else np.searchsorted(sk, target, side="left")
            hi = np.searchsorted(sk, target, side="right")
            a = order[row]
            for x in range(lo, hi):
                b = order[x]
                d0 = xy[a, 0] - xy[b, 0]
                d1 = xy[a, 1] - xy[b, 1]
                if d0 * d0 + d1 * d1 <= r2:
                    if m == cap:
                        cap *= 2
                        grown_i = np.empty(cap, np.int64)
                        grown_j = np.empty(cap, np.int64)
                        grown_i[:m] = out_i[:m]
                        grown_j[:m] = out_j[:m]
                        out_i, out_j = grown_i, grown_j
                    out_i[m] = a
                    out_j[m] = b
                    m += 1
    res = np.empty((m, 2), np.int64)
    res[:, 0] = out_i[:m]
    res[:, 1] = out_j[:m]
    return res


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
