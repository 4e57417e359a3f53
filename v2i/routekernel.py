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

Given the end point of every edge, each (origin, destination) pair has
its own search, which also leaves out the nodes no fastest path to the
destination can pass (:func:`_guided`). ``k`` times the L1 distance
between two edges' ends, with ``k`` the smallest ratio of an arc's weight
to the L1 distance it spans (:func:`_kappa`), is a lower bound on the
time between them that drops by at most an arc's weight along any arc.
A* on that bound first finds one path and its time ``ub``
(:func:`_upper`); the search above then queues no node whose distance
plus bound exceeds ``ub`` (:func:`_search_to`). A node on a fastest path,
or on a path that ties with one, never exceeds it, and its own fastest
path consists of such nodes, so its distance is the full search's; its
predecessor is, in scipy's search, the first node to leave the queue
among the in-neighbours that give its distance (later ones replace it
only when strictly shorter), and all of those stay in the queue (each
lies on a tying path) and leave it in the same order (the order of
``(distance, node)`` pairs): the route is the full search's, edge for
edge. On a grid the search covers the blocks between origin and
destination rather than a disc around the origin.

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
def _kappa(indptr, indices, weights, ex, ey):  # pragma: no cover - compiled
    """s/m, the largest factor ``k`` with ``k * L1(end(a), end(b)) <= weights[b]`` on every arc ``a -> b``.

    ``k`` times the L1 distance between the ends of two edges is then a
    lower bound on the time from one to the other that never drops by
    more than an arc's weight along an arc (a consistent bound); shrunk by
    a relative 1e-9 so the rounding of the bound's arithmetic keeps it so.
    0 when no arc joins two distinct ends (no guidance).
    """
    k = np.inf
    for a in range(indptr.size - 1):
        for j in range(indptr[a], indptr[a + 1]):
            b = indices[j]
            ln = abs(ex[b] - ex[a]) + abs(ey[b] - ey[a])
            if ln > 0.0:
                q = weights[b] / ln
                if q < k:
                    k = q
    if not k < np.inf:
        return 0.0
    return k * (1.0 - 1e-9)


@njit(cache=True)
def _first3(fa, ga, fb, gb):  # pragma: no cover - compiled
    """A* order: smaller ``f`` first, then the larger ``g`` (the entry nearer the goal: straight on through ties)."""
    return fa < fb or (fa == fb and ga > gb)


@njit(cache=True)
def _push3(hf, hg, hi, n, f, g, i):  # pragma: no cover - compiled
    """Add entry ``(f, g, i)`` to the A* heap of ``n`` entries; returns the new size."""
    c = n
    while c > 0:
        p = (c - 1) >> 1
        if not _first3(f, g, hf[p], hg[p]):
            break
        hf[c] = hf[p]
        hg[c] = hg[p]
        hi[c] = hi[p]
        c = p
    hf[c] = f
    hg[c] = g
    hi[c] = i
    return n + 1


@njit(cache=True)
def _pop3(hf, hg, hi, n):  # pragma: no cover - compiled
    """Remove the first entry of the A* heap of ``n`` entries."""
    n -= 1
    f = hf[n]
    g = hg[n]
    i = hi[n]
    c = 0
    while True:
        k = 2 * c + 1
        if k >= n:
            break
        if k + 1 < n and _first3(hf[k + 1], hg[k + 1], hf[k], hg[k]):
            k += 1
        if not _first3(hf[k], hg[k], f, g):
            break
        hf[c] = hf[k]
        hg[c] = hg[k]
        hi[c] = hi[k]
        c = k
    hf[c] = f
    hg[c] = g
    hi[c] = i
    return n


@njit(cache=True)
def _upper(
    src, dst, indptr, indices, weights, ex, ey, kappa, g, closed, hf, hg, hi, touched
):  # pragma: no cover - compiled
    """s, the time of one path from ``src`` to ``dst``, found by A* on the bound of :func:`_kappa` (inf if none).

    Any path's time bounds the fastest from above, so this needs no tie
    rule; among equal ``g + bound`` the entry with the larger ``g`` leaves
    the queue first, so on a grid in free flow (every block between origin
    and destination on a path of the same time) it goes straight to the
    destination instead of covering those blocks. A node is expanded once (``closed``), so the heap holds at most
    one entry per arc; ``g`` (inf outside the search) and ``closed`` are
    reset before returning.
    """
    tx = ex[dst]
    ty = ey[dst]
    nt = 1
    touched[0] = src
    g[src] = 0.0
    n = _push3(hf, hg, hi, 0, kappa * (abs(ex[src] - tx) + abs(ey[src] - ty)), 0.0, src)
    ub = np.inf
    while n > 0:
        v = hi[0]
        n = _pop3(hf, hg, hi, n)
        gv = g[v]
        if v == dst:
            ub = gv
            break
        if closed[v]:
            continue
        closed[v] = True
        for j in range(indptr[v], indptr[v + 1]):
            c = indices[j]
            nv = gv + weights[c]
            if nv <= np.inf and g[c] > nv and not closed[c]:
                if g[c] == np.inf:
                    touched[nt] = c
                    nt += 1
                g[c] = nv
                n = _push3(hf, hg, hi, n, nv + kappa * (abs(ex[c] - tx) + abs(ey[c] - ty)), nv, c)
    for i in range(nt):
        g[touched[i]] = np.inf
        closed[touched[i]] = False
    return ub


@njit(cache=True)
def _search_to(
    src, dst, ub, indptr, indices, weights, ex, ey, kappa, dist, pred, hd, hi, touched
):  # pragma: no cover - compiled
    """:func:`_search` for one destination, skipping the nodes no fastest path to it can pass.

    A node reached at time ``t`` whose bound to ``dst`` (:func:`_kappa`)
    brings it above ``ub`` (the time of a path to ``dst``, with a relative
    1e-9 of room for rounding) is not queued. Every node of a fastest path
    to ``dst``, and every node that ties with one, stays under ``ub``: its
    distance, the order in which it leaves the queue and its predecessor
    are those of the full search (a skipped node could only have offered
    a longer path), so the route is scipy's. Returns the number of nodes
    touched (``touched[:n]``); the caller resets their ``dist`` and ``pred``.
    """
    tx = ex[dst]
    ty = ey[dst]
    lim = ub + 1e-9 * ub
    nt = 1
    touched[0] = src
    dist[src] = 0.0
    n = _push(hd, hi, 0, 0.0, src)
    while n > 0:
        d = hd[0]
        v = hi[0]
        n = _pop(hd, hi, n)
        if dist[v] < d:
            continue
        if v == dst:
            return nt
        for j in range(indptr[v], indptr[v + 1]):
            c = indices[j]
            nv = d + weights[c]
            if nv <= np.inf and dist[c] > nv:
                if nv + kappa * (abs(ex[c] - tx) + abs(ey[c] - ty)) > lim:
                    continue  # no path through c reaches dst within ub
                if dist[c] == np.inf:
                    touched[nt] = c
                    nt += 1
                dist[c] = nv
                n = _push(hd, hi, n, nv, c)
                pred[c] = v
    return nt


@njit(cache=True)
def _store(buf, used, back, h, j, start, lengths):  # pragma: no cover - compiled
    """Append route ``j`` (``back[h]`` .. ``back[0]``, origin first) to ``buf``, grown when full; return ``(buf, used)``."""
    ln = h + 1
    if used + ln > buf.size:
        grown = np.empty(max(2 * buf.size, used + ln), np.int32)
        grown[:used] = buf[:used]
        buf = grown
    for m in range(ln):
        buf[used + m] = back[h - m]
    start[j] = used
    lengths[j] = ln
    return buf, used + ln


@njit(cache=True)
def _flatten(buf, used, start, lengths):  # pragma: no cover - compiled
    """The routes stored in ``buf`` in vehicle order, one after the other."""
    flat = np.empty(used, np.int32)
    p = 0
    for j in range(lengths.size):
        s = start[j]
        for m in range(lengths[j]):
            flat[p] = buf[s + m]
            p += 1
    return flat


@njit(cache=True)
def _guided(indptr, indices, weights, origins, destinations, ex, ey):  # pragma: no cover - compiled
    """:func:`routes` with each search bounded by the edges' ends (see :func:`routes`)."""
    n = indptr.size - 1
    k = origins.size
    kappa = _kappa(indptr, indices, weights, ex, ey)
    dist = np.full(n, np.inf)
    pred = np.full(n, _NONE, np.int64)
    hd = np.empty(indices.size + 1, np.float64)
    hi = np.empty(indices.size + 1, np.int64)
    hg = np.empty(indices.size + 1, np.float64)
    touched = np.empty(n, np.int64)
    closed = np.zeros(n, np.bool_)
    lengths = np.zeros(k, np.int64)
    start = np.zeros(k, np.int64)
    back = np.empty(n, np.int32)
    buf = np.empty(max(16, 8 * k), np.int32)
    used = 0
    order = np.argsort(origins * n + destinations, kind="mergesort")
    i = 0
    while i < k:
        o = origins[order[i]]
        t = destinations[order[i]]
        e = i + 1
        while e < k and origins[order[e]] == o and destinations[order[e]] == t:
            e += 1
        # the route, from the destination back (one edge if it is the origin)
        h = 0
        back[0] = t
        if t != o:
            ub = _upper(o, t, indptr, indices, weights, ex, ey, kappa, dist, closed, hd, hg, hi, touched)
            if not ub < np.inf:
                raise ValueError("routes() asked for an unreachable destination")
            nt = _search_to(o, t, ub, indptr, indices, weights, ex, ey, kappa, dist, pred, hd, hi, touched)
            cur = t
            while cur != o:
                cur = pred[cur]
                if cur < 0 or h + 1 >= n:
                    raise ValueError("routes() asked for an unreachable destination")
                h += 1
                back[h] = cur
            for q in range(nt):
                dist[touched[q]] = np.inf
                pred[touched[q]] = _NONE
        for q in range(i, e):
            buf, used = _store(buf, used, back, h, order[q], start, lengths)
        i = e
    return _flatten(buf, used, start, lengths), lengths


@njit(cache=True)
def routes(indptr, indices, weights, origins, destinations, ex, ey):  # pragma: no cover - compiled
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
    ex, ey : ndarray of float64
        m, the end point of each edge (``EdgeRouter.ends``), or empty: then
        each distinct origin has one search that stops once all its
        destinations have left the queue. Given, each distinct
        (origin, destination) pair has a search that also skips the nodes
        that cannot be on a fastest path to the destination (a lower bound
        from the ends, an upper bound from one path found first: see
        :func:`_search_to`), the same routes for far less of the graph.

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
    if ex.size:
        return _guided(indptr, indices, weights, origins, destinations, ex, ey)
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
            buf, used = _store(buf, used, back, h, j, start, lengths)
        i = e
    return _flatten(buf, used, start, lengths), lengths
