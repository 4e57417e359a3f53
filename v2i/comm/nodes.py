"""Positions of the nodes a comm model knows: fixed RSUs plus moving vehicles."""

from __future__ import annotations

import numpy as np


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

    def update(self, vehicle_ids: np.ndarray, vehicle_xy: np.ndarray) -> np.ndarray:
        """Replace the vehicles; return the ids of vehicles that are gone."""
        before = self.ids
        self._set(np.concatenate([self.rsu_ids, vehicle_ids]), np.concatenate([self.rsu_xy, vehicle_xy.reshape(-1, 2)]))
        return np.setdiff1d(before, self.ids, assume_unique=True)

    def lookup(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, (n, 2) positions; nan where absent) of ``ids``."""
        ids = np.asarray(ids, np.int64)
        k = np.searchsorted(self.ids, ids)
        k = np.minimum(k, max(self.ids.size - 1, 0))
        present = (self.ids.size > 0) & (self.ids[k] == ids) if self.ids.size else np.zeros(ids.size, bool)
        xy = np.where(present[:, None], self.xy[k] if self.ids.size else np.nan, np.nan)
        return present, xy
