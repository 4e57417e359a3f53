"""Fastest paths on the edge graph of a network, batched for many vehicles.

The routing graph has one node per network edge and one arc per allowed
movement ``(from_edge, to_edge)`` (:attr:`v2i.scenario.Network.movements`).
The weight of arc ``a -> b`` is the travel time of ``b``, so the cost of a path
is the time spent on every edge after the origin; the origin's own time is the
same for every path and does not change the choice.

Paths come from :func:`scipy.sparse.csgraph.dijkstra` with ``indices=`` set to
all the distinct origins of a batch (one Dijkstra run per distinct origin,
however many vehicles share it) and ``return_predecessors=True``; the routes
are then read back from the predecessor matrix: hop by hop in Python for a
batch of up to :data:`WALK_MAX` vehicles (the usual insertions of a tick),
for all vehicles at once, one numpy operation per hop, for larger batches.
Both give the same routes, and so does ``routes(..., compiled=True)``
(:mod:`v2i.routekernel`, numba: scipy's search and the walk in one compiled
call, for callers that have loaded numba already).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

#: Predecessor value scipy uses for "none" (the source itself, or unreachable).
NO_PRED = -9999

#: Largest number of distance-matrix cells computed in one Dijkstra call, so a
#: batch with many origins on a large network stays within a few tens of MB.
MAX_CELLS = 4_000_000

#: Fewest edges for which the compiled search uses the edges' ends (see
#: :class:`EdgeRouter`): on smaller graphs a search is over in microseconds
#: and the bounds would cost as much as they save.
GUIDE_MIN = 400

#: Largest batch whose routes are walked back in Python (:meth:`EdgeRouter._walk`);
#: larger batches are read back with numpy (:meth:`EdgeRouter._read_back`).
WALK_MAX = 64


class EdgeRouter:
    """Fastest-path router on the edge graph.

    Parameters
    ----------
    n_edges : int
        Number of network edges (graph nodes).
    movements : sequence of (int, int)
        Allowed ``(from_edge, to_edge)`` pairs (duplicates are ignored).
    ends : ndarray of float, shape (n_edges, 2), optional
        m, the end point of each edge. On a graph of at least
        :data:`GUIDE_MIN` edges the compiled search then skips the edges
        that cannot be on a fastest path (:mod:`v2i.routekernel`): the same
        routes, far less of a large graph searched.
    """

    def __init__(self, n_edges: int, movements: Sequence[tuple[int, int]], ends: np.ndarray | None = None) -> None:
        self.n = int(n_edges)
        if ends is not None and self.n >= GUIDE_MIN:
            ends = np.asarray(ends, dtype=np.float64).reshape(self.n, 2)
            self._ex, self._ey = np.ascontiguousarray(ends[:, 0]), np.ascontiguousarray(ends[:, 1])
        else:
            self._ex = self._ey = np.zeros(0, np.float64)
        mv = np.unique(np.asarray(movements, dtype=np.int64).reshape(-1, 2), axis=0)
        mv = mv[mv[:, 0] != mv[:, 1]]  # a self-loop never shortens a path
        self._src = mv[:, 0]
        self._dst = mv[:, 1]
        # CSR structure built once; only ``data`` changes with the weights.
        # ``mv`` is sorted by (from, to), which is CSR order.
        counts = np.bincount(self._src, minlength=self.n)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._indices = self._dst.astype(np.int32)
        self._graph = None  # scipy.sparse.csr_matrix, built on first use

    def graph(self, weights: np.ndarray):
        """The weighted edge graph for per-edge travel times ``weights`` (s, all > 0).

        One matrix is kept and its ``data`` overwritten: building a
        csr_matrix validates its structure, which costs more than the search.
        """
        from scipy.sparse import csr_matrix  # imported here: `import v2i` stays light

        data = np.asarray(weights, dtype=float)[self._dst]
        if self._graph is None:
            self._graph = csr_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))
        else:
            self._graph.data[:] = data
        return self._graph

    def reachable(self, weights: np.ndarray, origins: np.ndarray, destinations: np.ndarray) -> np.ndarray:
        """Whether each ``destinations[k]`` can be reached from ``origins[k]``."""
        origins = np.asarray(origins, dtype=np.int64)
        destinations = np.asarray(destinations, dtype=np.int64)
        ok = np.ones(origins.size, dtype=bool)
        g = self.graph(weights)
        for sel, uniq, row in self._chunks(origins):
            dist = _dijkstra()(g, directed=True, indices=uniq)
            ok[sel] = np.isfinite(dist[row, destinations[sel]])
        return ok

    def routes(
        self, weights: np.ndarray, origins: np.ndarray, destinations: np.ndarray, *, compiled: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fastest routes from ``origins[k]`` to ``destinations[k]``.

        Parameters
        ----------
        weights : ndarray of float
            s, travel time of each edge (all > 0).
        origins, destinations : ndarray of int
            Edge indices, one pair per vehicle; every destination must be
            reachable from its origin (checked at load).
        compiled : bool
            Search and walk back with :func:`v2i.routekernel.routes` (numba,
            imported here) rather than scipy's Dijkstra: the same routes,
            without scipy's per-call checks and the Python walk.

        Returns
        -------
        flat : ndarray of int32
            The routes one after the other, origin first, destination last.
        lengths : ndarray of int64
            Number of edges of each route (``flat`` splits at their cumsum).
        """
        origins = np.asarray(origins, dtype=np.int64)
        destinations = np.asarray(destinations, dtype=np.int64)
        k = origins.size
        if k == 0:
            return np.zeros(0, np.int32), np.zeros(0, np.int64)
        if compiled:
            from .routekernel import routes

            w = np.asarray(weights, dtype=np.float64)
            return routes(self._indptr, self._indices, w, origins, destinations, self._ex, self._ey)
        g = self.graph(weights)
        if k <= WALK_MAX:
            return self._walk(g, origins, destinations)
        return self._read_back(g, origins, destinations)

    def _walk(self, g, origins: np.ndarray, destinations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`routes` for a few vehicles: each route walked back hop by hop in Python.

        A hop is one read of the predecessor matrix through a memoryview
        (a Python int, no numpy call), so a batch costs its hops; the numpy
        read-back (:meth:`_read_back`) costs some ten numpy calls per hop of
        the longest route whatever the batch, cheaper only for large batches.
        """
        o_list = origins.tolist()
        d_list = destinations.tolist()
        uniq = sorted(set(o_list))  # the order of np.unique: Dijkstra's rows
        per = max(1, MAX_CELLS // max(self.n, 1))
        routes: list[list[int]] = [[]] * len(o_list)
        for start in range(0, len(uniq), per):
            batch = uniq[start : start + per]
            row_of = {e: i for i, e in enumerate(batch)}
            _, pred = _dijkstra()(g, directed=True, indices=np.array(batch, np.int64), return_predecessors=True)
            pm = memoryview(pred)
            for j, o in enumerate(o_list):
                r = row_of.get(o)
                if r is None:
                    continue
                cur = d_list[j]
                back = [cur]
                while cur != o:
                    cur = pm[r, cur]
                    if cur < 0:
                        raise ValueError("routes() asked for an unreachable destination")
                    back.append(cur)
                back.reverse()
                routes[j] = back
        lengths = np.array([len(r) for r in routes], dtype=np.int64)
        flat = np.fromiter(itertools.chain.from_iterable(routes), dtype=np.int32, count=int(lengths.sum()))
        return flat, lengths

    def _read_back(self, g, origins: np.ndarray, destinations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`routes` for many vehicles: all routes read back at once, one numpy step per hop."""
        k = origins.size
        # back[h, j]: the h-th edge of vehicle j's route counted from its destination.
        hops = np.zeros(k, dtype=np.int64)
        parts: list[tuple[np.ndarray, np.ndarray]] = []
        for sel, uniq, row in self._chunks(origins):
            _, pred = _dijkstra()(g, directed=True, indices=uniq, return_predecessors=True)
            cur = destinations[sel].copy()
            orig = origins[sel]
            back = [cur.copy()]
            h = np.zeros(sel.size, dtype=np.int64)
            active = cur != orig
            while active.any():
                nxt = pred[row, cur]
                if np.any(active & (nxt < 0)):
                    raise ValueError("routes() asked for an unreachable destination")
                cur = np.where(active, nxt, cur)
                h += active
                back.append(cur.copy())
                active = cur != orig
            parts.append((sel, np.stack(back)))
            hops[sel] = h
        lengths = hops + 1
        width = int(lengths.max())
        fwd = np.full((k, width), -1, dtype=np.int64)
        cols = np.arange(width)
        for sel, back in parts:
            # forward position m holds back[hops - m]
            idx = hops[sel][:, None] - cols[None, : back.shape[0]]
            valid = idx >= 0
            vals = back[np.clip(idx, 0, None), np.arange(sel.size)[:, None]]
            block = np.where(valid, vals, -1)
            fwd[sel, : back.shape[0]] = block
        mask = cols[None, :] < lengths[:, None]
        return fwd[mask].astype(np.int32), lengths

    def _chunks(self, origins: np.ndarray):
        """Split vehicles by distinct origin into Dijkstra batches of bounded size.

        Yields ``(sel, uniq, row)``: the vehicles of the batch, the batch's
        distinct origins, and for each vehicle the row of its origin in ``uniq``.
        """
        uniq_all, inv = np.unique(origins, return_inverse=True)
        per = max(1, MAX_CELLS // max(self.n, 1))
        for start in range(0, uniq_all.size, per):
            stop = min(start + per, uniq_all.size)
            sel = np.flatnonzero((inv >= start) & (inv < stop))
            yield sel, uniq_all[start:stop], inv[sel] - start


def _dijkstra():
    from scipy.sparse.csgraph import dijkstra

    return dijkstra
