"""The dynamic map (docs/model.md, "The election loop", steps 2 and 5): one table for many owners.

The same module serves both sides of the protocol:

* the RSU side, one map per junction, keyed by vehicle, coordinates relative
  to the traffic light (world axes, origin at the light);
* the vehicle side, one map per vehicle, keyed by RSU, coordinates relative to
  the vehicle.

All maps of one side live in one columnar table (struct of arrays) sorted by
``(owner, key)``, so an update of thousands of records is a handful of numpy
operations. Each record holds the fields of the RSU map (docs/model.md, "5. The RSU map"): ``conn`` (c),
the trajectory ``T`` (a ring buffer of the last :attr:`DynamicMap.depth`
(time, x, y) entries), ``fst``/``lst`` (first/last time heard), ``r``,
``cos``/``sin`` of the direction seen from the origin, and the state ``s``.

The state is derived from the distance alone: *approaching* while ``r``
decreases, *leaving* once it increases; unchanged while ``r`` does not move
(a stopped vehicle keeps its state). A record heard once has no trend yet and
counts as approaching (a vehicle first heard is, in every scenario, before
the junction it hears).
"""

from __future__ import annotations

import numpy as np

APPROACHING, LEAVING = 1, -1

#: Distance change (m) below which the state is kept (GPS noise, stopped vehicles).
_EPS = 0.05

_KEY_BITS = 32


class DynamicMap:
    """Records ``(owner, key) -> fields`` for many owners at once.

    Parameters
    ----------
    depth : int
        Entries kept in each record's trajectory ``T``.
    """

    _FIELDS = ("owner", "key", "conn", "fst", "lst", "x", "y", "r", "cos", "sin", "state", "speed")

    def __init__(self, depth: int = 11) -> None:
        self.depth = depth
        self.ck = np.zeros(0, np.int64)
        self.owner = np.zeros(0, np.int64)
        self.key = np.zeros(0, np.int64)
        self.conn = np.zeros(0, np.int64)
        self.fst = np.zeros(0)
        self.lst = np.zeros(0)
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self.r = np.zeros(0)
        self.cos = np.zeros(0)
        self.sin = np.zeros(0)
        self.state = np.zeros(0, np.int8)
        self.speed = np.zeros(0)  # m/s, as reported (nan: not reported)
        self.traj_t = np.zeros((0, depth))
        self.traj_x = np.zeros((0, depth))
        self.traj_y = np.zeros((0, depth))
        self.traj_n = np.zeros(0, np.int64)  # entries ever written (ring index = n % depth)
        #: Bumped by every change, so views derived from the table can be cached.
        self.version = 0

    def __len__(self) -> int:
        return int(self.ck.size)

    @staticmethod
    def _combine(owner: np.ndarray, key: np.ndarray) -> np.ndarray:
        return (np.asarray(owner, np.int64) << _KEY_BITS) | np.asarray(key, np.int64)

    def find(self, owner: np.ndarray, key: np.ndarray) -> np.ndarray:
        """Row of each (owner, key), -1 where absent."""
        ck = self._combine(owner, key)
        i = np.searchsorted(self.ck, ck)
        i = np.minimum(i, max(self.ck.size - 1, 0))
        hit = (self.ck.size > 0) & (self.ck[i] == ck) if self.ck.size else np.zeros(ck.size, bool)
        return np.where(hit, i, -1)

    def upsert(self, owner, key, t, x, y, heard=None, conn=None, speed=None) -> None:
        """Insert or refresh records with a position at time ``t``.

        Parameters
        ----------
        owner, key : array of int
        t : array of float
            s, time of the position (the trajectory's key).
        x, y : array of float
            m, coordinates relative to the owner.
        heard : array of float, optional
            s, reception time (``fst``/``lst``); defaults to ``t``.
        conn : array of int, optional
            Connection id to store in ``c``.
        speed : array of float, optional
            m/s, the speed the sender reported with the position.
        """
        owner = np.atleast_1d(np.asarray(owner, np.int64))
        if owner.size == 0:
            return
        n = owner.size

        def col(a, dtype):
            a = np.asarray(a, dtype)
            return a if a.shape == (n,) else np.full(n, a, dtype)

        key, t, x, y = col(key, np.int64), col(t, float), col(x, float), col(y, float)
        heard = t if heard is None else col(heard, float)
        conn = np.full(n, -1, np.int64) if conn is None else col(conn, np.int64)
        speed = np.full(n, np.nan) if speed is None else col(speed, float)
        ck = self._combine(owner, key)
        sorted_ck = np.sort(ck)
        if n == 1 or not (sorted_ck[1:] == sorted_ck[:-1]).any():
            self._upsert_unique(owner, key, t, x, y, heard, conn, speed)
            return
        # A key repeated in the batch goes in successive passes, in time
        # order, so its trajectory keeps every entry.
        order = np.lexsort((t, ck))
        cks = ck[order]
        rank = np.arange(n) - np.searchsorted(cks, cks, side="left")
        for p in range(int(rank.max()) + 1):
            sel = order[rank == p]
            self._upsert_unique(owner[sel], key[sel], t[sel], x[sel], y[sel], heard[sel], conn[sel], speed[sel])

    def _upsert_unique(self, owner, key, t, x, y, heard, conn, speed) -> None:
        self.version += 1
        rows = self.find(owner, key)
        new = rows < 0
        if new.any():
            self._insert(owner[new], key[new], heard[new])
            rows = self.find(owner, key)
        r = np.hypot(x, y)
        old_r = self.r[rows]
        fresh = new
        state = self.state[rows].copy()
        state[fresh] = APPROACHING
        state[~fresh & (r < old_r - _EPS)] = APPROACHING
        state[~fresh & (r > old_r + _EPS)] = LEAVING
        safe = np.where(r > 0, r, 1.0)
        self.lst[rows] = np.maximum(self.lst[rows], heard)
        self.x[rows], self.y[rows], self.r[rows] = x, y, r
        # At r = 0 (a vehicle stopped with its front on the light) the bearing is
        # undefined: keep the last one, so the vehicle stays on the approach it came by.
        self.cos[rows] = np.where(r > 0, x / safe, self.cos[rows])
        self.sin[rows] = np.where(r > 0, y / safe, self.sin[rows])
        self.state[rows] = state
        self.speed[rows] = speed
        has = conn >= 0
        self.conn[rows[has]] = conn[has]
        slot = self.traj_n[rows] % self.depth
        self.traj_t[rows, slot] = t
        self.traj_x[rows, slot] = x
        self.traj_y[rows, slot] = y
        self.traj_n[rows] += 1

    def _insert(self, owner, key, t) -> None:
        k = owner.size
        new_ck = self._combine(owner, key)
        order = np.argsort(new_ck, kind="stable")
        new_ck = new_ck[order]
        # Merge into the sorted table: the new keys are absent from it and distinct, so their final
        # rows are their insertion points shifted by the new rows before them (the order a stable
        # sort of the concatenation gives), and the old rows fill the others in their order.
        n = self.ck.size
        at = np.searchsorted(self.ck, new_ck) + np.arange(k)
        old = np.ones(n + k, bool)
        old[at] = False

        def merged(cur, add):
            out = np.empty((n + k, *cur.shape[1:]), cur.dtype)
            out[old] = cur
            out[at] = add
            return out

        self.ck = merged(self.ck, new_ck)
        t = t[order]
        fill = {
            "owner": owner[order],
            "key": key[order],
            "conn": -1,
            "fst": t,
            "lst": t,
            "x": 0.0,
            "y": 0.0,
            "r": 0.0,
            "cos": 1.0,
            "sin": 0.0,
            "state": APPROACHING,
            "speed": np.nan,
        }
        for name in self._FIELDS:
            setattr(self, name, merged(getattr(self, name), fill[name]))
        for name in ("traj_t", "traj_x", "traj_y"):
            setattr(self, name, merged(getattr(self, name), np.nan))
        self.traj_n = merged(self.traj_n, 0)

    def remove_rows(self, mask: np.ndarray) -> None:
        """Drop the records where ``mask`` is True."""
        keep = ~np.asarray(mask, bool)
        if keep.all():
            return
        self.version += 1
        self.ck = self.ck[keep]
        for name in (*self._FIELDS, "traj_t", "traj_x", "traj_y", "traj_n"):
            setattr(self, name, getattr(self, name)[keep])

    def remove(self, owner, key) -> None:
        """Drop the records (owner, key) that exist."""
        rows = self.find(np.atleast_1d(owner), np.atleast_1d(key))
        rows = rows[rows >= 0]
        if rows.size:
            mask = np.zeros(self.ck.size, bool)
            mask[rows] = True
            self.remove_rows(mask)

    def remove_owners(self, owners: np.ndarray) -> None:
        """Drop every record of the given owners."""
        if self.ck.size and np.size(owners):
            self.remove_rows(np.isin(self.owner, owners))

    def expire(self, t: float, map_length: float) -> None:
        """Drop records not heard within ``map_length`` seconds before ``t``."""
        if self.ck.size:
            self.remove_rows(self.lst < t - map_length - 1e-9)

    def synchronised(self, owners: np.ndarray, t: float, map_timeout: float) -> np.ndarray:
        """Per owner: every record was heard within ``map_timeout`` (True if it has none)."""
        owners = np.asarray(owners, np.int64)
        stale = self.owner[self.lst < t - map_timeout - 1e-9]
        if stale.size == 0:
            return np.ones(owners.size, bool)
        return ~np.isin(owners, stale)

    def bounds(self, owners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and one-past-last row of each owner (the table is sorted by owner)."""
        owners = np.asarray(owners, np.int64)
        return (
            np.searchsorted(self.ck, self._combine(owners, 0)),
            np.searchsorted(self.ck, self._combine(owners + 1, 0)),
        )

    def rows_of(self, owner: int) -> slice:
        """The contiguous rows of one owner."""
        lo = np.searchsorted(self.ck, self._combine(owner, 0))
        hi = np.searchsorted(self.ck, self._combine(owner + 1, 0))
        return slice(int(lo), int(hi))

    def trajectory(self, row: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ordered trajectory ``T`` of one record: times (s), x, y (m)."""
        n = int(self.traj_n[row])
        m = min(n, self.depth)
        idx = (np.arange(n - m, n)) % self.depth
        return self.traj_t[row, idx], self.traj_x[row, idx], self.traj_y[row, idx]
