"""Compiled fastest routes on the edge graph (numba): :meth:`v2i.routing.EdgeRouter.routes` in one call.

:func:`routes` runs, for each distinct origin of a batch, the search of
:func:`scipy.sparse.csgraph.dijkstra` (directed, with predecessors, scipy
1.15 and later): a priority queue of (distance, node) entries that always
gives the smallest distance first and, among equal distances, the highest
node index; a node's distance and predecessor change only on a strictly
shorter ``distance + weight``, summed as scipy sums it; an entry whose
node has since been reached on a shorter path is skipped. No two entries
are equal (a node is queued again only at a strictly shorter distance),
so that order decides the queue's every step, whatever heap holds it:
nodes leave it in scipy's order and every tie between paths of equal
travel time is resolved as scipy resolves it. The routes are the same,
edge for edge (``tests/test_routekernel.py`` compares both on graphs with
many ties). They are walked back from the destinations, as ``EdgeRouter``
walks scipy's predecessor matrix.

A search stops once every destination of its origin has left the queue:
with positive weights a node's predecessor is final when it leaves it, and
a route's edges all left it before its destination, so the routes do not
depend on the rest of the search.

Imported only where numba is loaded already (see
``CellularAutomaton.compiled``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Predecessor of a node not reached (scipy's ``-9999``).
_NONE = -9999


@njit(cache=True)
def _first(da, ia, db, ib):  # pragma: no cover - compiled
    """Whether entry ``(da, ia)`` leaves the queue before ``(db, ib)``: shorter distance, then higher node."""
    return da < db or (da == db and ia > ib)


@njit(cache=True)
def _push(hd, hi, n, d, i):  # pragma: no cover - compiled
    """Add entry ``(d, i)`` to the binary heap of ``n`` entries in ``hd``/``hi``; returns the new size."""
    c = n
    while c > 0:
        p = (c - 1) >> 1
        if not _first(d, i, hd[p], hi[p]):
            break
        hd[c] = hd[p]
        hi[c] = hi[p]
        c = p
    hd[c] = d
    hi[c] = i
    return n + 1


@njit(cache=True)
def _pop(hd, hi, n):  # pragma: no cover - compiled
    """Remove the first entry of the heap of ``n`` entries (read it at ``hd[0]``, ``hi[0]`` before)."""
    n -= 1
    d = hd[n]
    i = hi[n]
    c = 0
    while True:
        k = 2 * c + 1
        if k >= n:
            break
        if k + 1 < n and _first(hd[k + 1], hi[k + 1], hd[k], hi[k]):
            k += 1
        if not _first(hd[k], hi[k], d, i):
            break
        hd[c] = hd[k]
        hi[c] = hi[k]
        c = k
    hd[c] = d
    hi[c] = i
    return n


@njit(cache=True)
def _search(src, want, indptr, indices, weights, dist, pred, hd, hi):  # pragma: no cover - compiled
    """Search from ``src`` until every node with ``want[node] > 0`` has left the queue.

    ``want`` is zeroed at each wanted node as it leaves; ``dist`` and
    ``pred`` are filled (inf and ``-9999`` where not reached).
    """
    left = 0
    for v in range(pred.size):
        dist[v] = np.inf
        pred[v] = _NONE
        if want[v] > 0:
            left += 1
    dist[src] = 0.0
    n = _push(hd, hi, 0, 0.0, src)
    while n > 0:
        d = hd[0]
        v = hi[0]
        n = _pop(hd, hi, n)
        if dist[v] < d:
            continue  # reached on a shorter path after this entry was queued
        if want[v] > 0:
            want[v] = 0
            left -= 1
            if left == 0:
                return
        for j in range(indptr[v], indptr[v + 1]):
            c = indices[j]
            nv = d + weights[c]
            if nv <= np.inf and dist[c] > nv:
                dist[c] = nv
                n = _push(hd, hi, n, nv, c)
                pred[c] = v


@njit(cache=True)
def routes(indptr, indices, weights, origins, destinations):  # pragma: no cover - compiled
    """Fastest route of every ``(origins[k], destinations[k])`` pair, as ``EdgeRouter.routes``.

    Parameters
    ----------
    indptr, indices : ndarray of int
        The edge graph in CSR form (``EdgeRouter._indptr`` and
        ``_indices``: the movements sorted by (from, to)).
    weights : ndarray of float64
        s, travel time of each edge (all > 0): the weight of arc ``a -> b``
        is ``weights[b]``.
    origins, destinations : ndarray of int64
        Edge indices, one pair per vehicle.

    Returns
    -------
    flat : ndarray of int32
        The routes one after the other, origin first, destination last.
    lengths : ndarray of int64
        Number of edges of each route.

    Raises
    ------
    ValueError
        If a destination cannot be reached from its origin.
    """
    n = indptr.size - 1
    k = origins.size
    dist = np.empty(n, np.float64)
    pred = np.empty(n, np.int64)
    # a node is queued at most once per arc into it, the origin once
    hd = np.empty(indices.size + 1, np.float64)
    hi = np.empty(indices.size + 1, np.int64)
    want = np.zeros(n, np.int64)
    lengths = np.zeros(k, np.int64)
    start = np.zeros(k, np.int64)
    back = np.empty(n, np.int32)
    buf = np.empty(max(16, 8 * k), np.int32)
    used = 0
    order = np.argsort(origins, kind="mergesort")
    i = 0
    while i < k:
        o = origins[order[i]]
        e = i
        while e < k and origins[order[e]] == o:
            want[destinations[order[e]]] += 1
            e += 1
        _search(o, want, indptr, indices, weights, dist, pred, hd, hi)
        for q in range(i, e):
            j = order[q]
            cur = destinations[j]
            want[cur] = 0
            h = 0
            back[0] = cur
            while cur != o:
                cur = pred[cur]
                if cur < 0 or h + 1 >= n:
                    raise ValueError("routes() asked for an unreachable destination")
                h += 1
                back[h] = cur
            ln = h + 1
            if used + ln > buf.size:
                grown = np.empty(max(2 * buf.size, used + ln), np.int32)
                grown[:used] = buf[:used]
                buf = grown
            for m in range(ln):
                buf[used + m] = back[h - m]
            start[j] = used
            lengths[j] = ln
            used += ln
        i = e
    flat = np.empty(used, np.int32)
    p = 0
    for j in range(k):
        s = start[j]
        for m in range(lengths[j]):
            flat[p] = buf[s + m]
            p += 1
    return flat, lengths
