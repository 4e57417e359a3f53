"""Positions of the nodes a comm model knows: fixed RSUs plus moving vehicles."""

from __future__ import annotations

import numpy as np

#: Largest queries x nodes for which :meth:`NodePositions.within` computes the full distance matrix
#: (about 1 ms); above it a k-d tree is cheaper.
DENSE_CELLS = 50_000


class NodePositions:
    """Sorted node ids with their (x, y) in m; RSUs stay, vehicles come and go."""

    def __init__(self, rsu_ids: np.ndarray, rsu_xy: np.ndarray) -> None:
        self.rsu_ids = np.asarray(rsu_ids, np.int64)
        self.rsu_xy = np.asarray(rsu_xy, float).reshape(-1, 2)
        self._set(self.rsu_ids, self.rsu_xy)

    def _set(self, ids: np.ndarray, xy: np.ndarray) -> None:
        order = np.argsort(ids, kind="stable")
        self.ids = ids[order]
        self.xy = xy[order]
        self._tree = None  # k-d tree of xy, built on the first query after each update

    def within(self, rows: np.ndarray, r: float, compiled: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nodes at most ``r`` (m) from each of the nodes ``rows`` (indices into :attr:`ids`), themselves excluded.

        Returns ``(k, j, d)``: for each pair, the position ``k`` in ``rows`` of
        the query, the node row ``j`` and the distance (m, ``np.hypot`` of
        the coordinate differences), sorted by ``k`` then ``j``: the order
        and the values of ``np.nonzero`` on the full distance matrix, at the
        cost of a k-d tree (:class:`scipy.spatial.cKDTree`, built once per
        position update) instead of ``len(rows) x n`` distances. ``compiled``
        scans small queries in one compiled loop
        (:func:`~v2i.comm.neighbours.near_within`, numba) instead of the
        matrix: the same pairs, order and distances.
        """
        rows = np.asarray(rows, np.int64)
        if rows.size == 0 or self.ids.size == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        xy = self.xy
        if rows.size * self.ids.size <= DENSE_CELLS and compiled:
            from .neighbours import near_within  # numba: imported where first needed

            # The candidates by squared distance (a hair wider), then the matrix's own test on np.hypot:
            # the pairs, order and distances of np.nonzero on the full matrix.
            return near_within(xy, rows, r)
        if rows.size * self.ids.size <= DENSE_CELLS:  # small: the matrix is cheaper than the tree
            d = np.hypot(xy[rows, None, 0] - xy[None, :, 0], xy[rows, None, 1] - xy[None, :, 1])
            near = d <= r
            near[np.arange(rows.size), rows] = False
            k, j = np.nonzero(near)
            return k, j, d[k, j]
        from scipy.spatial import cKDTree  # imported here: `import v2i` stays light

        if self._tree is None:
            self._tree = cKDTree(self.xy)
        q = self.xy[rows]
        # The tree's own distances may differ from np.hypot in the last bit: search a hair wider, then
        # decide with the same arithmetic as the dense matrix.
        m = cKDTree(q).sparse_distance_matrix(self._tree, r * (1 + 1e-9) + 1e-9, output_type="ndarray")
        k, j = m["i"].astype(np.int64), m["j"].astype(np.int64)
        order = np.lexsort((j, k))
        k, j = k[order], j[order]
        d = np.hypot(q[k, 0] - self.xy[j, 0], q[k, 1] - self.xy[j, 1])
        keep = (d <= r) & (j != rows[k])
        return k[keep], j[keep], d[keep]

    def set_sorted(self, ids: np.ndarray, xy: np.ndarray) -> None:
        """Install a node table already sorted by id (RSUs included), with its (n, 2) positions (m)."""
        self.ids = ids
        self.xy = xy
        self._tree = None

    def update(self, vehicle_ids: np.ndarray, vehicle_xy: np.ndarray) -> np.ndarray:
        """Replace the vehicles; return the ids of vehicles that are gone."""
        before = self.ids
        self._set(np.concatenate([self.rsu_ids, vehicle_ids]), np.concatenate([self.rsu_xy, vehicle_xy.reshape(-1, 2)]))
        if not before.size or not self.ids.size:
            return before
        # np.setdiff1d(before, ids, assume_unique=True), through one binary search of the sorted ids.
        k = np.minimum(np.searchsorted(self.ids, before), self.ids.size - 1)
        return before[self.ids[k] != before]

    def index(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, row in :attr:`ids`) of ``ids``; the row is meaningless where absent."""
        ids = np.asarray(ids, np.int64)
        if self.ids.size == 0:
            return np.zeros(ids.size, bool), np.zeros(ids.size, np.int64)
        k = np.minimum(np.searchsorted(self.ids, ids), self.ids.size - 1)
        return self.ids[k] == ids, k

    def lookup(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, (n, 2) positions; nan where absent) of ``ids``."""
        ids = np.asarray(ids, np.int64)
        k = np.searchsorted(self.ids, ids)
        k = np.minimum(k, max(self.ids.size - 1, 0))
        present = (self.ids.size > 0) & (self.ids[k] == ids) if self.ids.size else np.zeros(ids.size, bool)
        xy = np.where(present[:, None], self.xy[k] if self.ids.size else np.nan, np.nan)
        return present, xy
