"""The dynamic map (docs/model.md, "The election loop", steps 2 and 5): one table for many owners.

The same module serves both sides of the protocol:

* the RSU side, one map per junction, keyed by vehicle, coordinates relative
  to the traffic light (world axes, origin at the light);
* the vehicle side, one map per vehicle, keyed by RSU, coordinates relative to
  the vehicle.

All maps of one side live in one table sorted by ``(owner, key)``, so an
update of thousands of records is a handful of numpy operations; its columns
are views of two blocks (integers, floats), so that inserting or dropping
records copies two arrays. Where numba is loaded already (by the comm model),
the upsert and the deletions run as compiled loops
(:mod:`v2i.protocols.paper.compiled`) that leave the same table, in place:
the blocks are the first rows of buffers with room to spare, so that a batch
of new records moves the rows after them rather than copying the table. Each record holds the fields of the RSU map (docs/model.md, "5. The RSU map"): ``conn`` (c),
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

import sys

import numpy as np

APPROACHING, LEAVING = 1, -1

#: Distance change (m) below which the state is kept (GPS noise, stopped vehicles).
_EPS = 0.05

_KEY_BITS = 32

#: Use the compiled upsert (:mod:`v2i.protocols.paper.compiled`) where numba is loaded already.
#: The numpy code gives the same tables; False keeps to it (the tests compare the two).
USE_COMPILED = True
_compiled = None
_NO_INTS = np.zeros(0, np.int64)
_NO_FLOATS = np.zeros(0)


def check_compiled(value) -> bool | None:
    """``value`` of a protocol's ``compiled`` option, checked: True, False or None."""
    if value is not None and not isinstance(value, (bool, np.bool_)):
        from ...errors import ConfigError

        raise ConfigError(
            f"compiled must be True (load numba for the compiled kernels), False (never load it) or None "
            f"(the default: load it once the run has repaid it), got {value!r}"
        )
    return None if value is None else bool(value)


#: A protocol with ``compiled=None`` loads numba itself for its kernels once it has been handed this
#: many rows and run :data:`COMPILE_AFTER_TICKS` instants: by then the numpy code has cost about what
#: loading numba and the cached kernels costs a fresh process (about a second of CPU), so a run pays at
#: most about that over the better choice for its length (the rent-or-buy rule), and a long one gains
#: the rest. Rows alone would load it early on large networks, whose big batches numpy handles well
#: (docs/performance.md, "The ideal channel").
COMPILE_AFTER = 200_000
#: Instants (application ticks: 650 s at the default 0.5 s, so that a run of the common 600 s never
#: pays the load at its end) before the rows count, see COMPILE_AFTER.
COMPILE_AFTER_TICKS = 1300


#: Ticks a run with a known length (:meth:`CompileBudget.expect`) runs before it is judged by its rows so
#: far (30 s at the default 0.5 s tick).
PROJECT_AFTER_TICKS = 60


class CompileBudget:
    """When a protocol with ``compiled=option`` loads numba itself (docs/protocols.md, "Compiled kernels").

    Never where numba is loaded already (the kernels run from the start),
    with ``option=False`` or with :data:`USE_COMPILED` off; at once with
    ``True``; with None once the run has been handed :data:`COMPILE_AFTER`
    rows and run :data:`COMPILE_AFTER_TICKS` ticks, or, in a run whose
    length is known (:meth:`expect`), from :data:`PROJECT_AFTER_TICKS`
    ticks on as soon as at least :data:`COMPILE_AFTER_TICKS` ticks are
    left and the run has been handed at least one row per tick so far (the
    kernels' savings are per tick in every layer, docs/protocols.md). The
    kernels give the same results as the numpy code, so when they start
    changes no result.
    """

    def __init__(self, option: bool | None) -> None:
        self.active = option is not False and USE_COMPILED and "numba" not in sys.modules
        self.rows, self.ticks = (0, 0) if option else (COMPILE_AFTER, COMPILE_AFTER_TICKS)
        self._start = (self.rows, self.ticks)  # the countdowns' starts: what was seen is derived from them
        self.total: int | None = None  # ticks of the whole run, where known

    @property
    def seen_rows(self) -> int:
        """Rows counted so far."""
        return self._start[0] - self.rows

    @property
    def seen_ticks(self) -> int:
        """Ticks counted so far."""
        return self._start[1] - self.ticks

    def expect(self, ticks: int) -> None:
        """The run will have ``ticks`` application ticks in all."""
        self.total = int(ticks)

    def tick(self) -> None:
        """Count an application tick."""
        if self.active:
            self.ticks -= 1
            self._check()

    def handed(self, rows: int) -> None:
        """Count ``rows`` handed to the protocol."""
        if self.active:
            self.rows -= rows
            self._check()

    def _check(self) -> None:
        if self.rows <= 0 and self.ticks <= 0:
            self.active = False
            load_compiled()
        elif self.total is not None and self.seen_ticks >= PROJECT_AFTER_TICKS:
            left = self.total - self.seen_ticks
            if left >= COMPILE_AFTER_TICKS and self.seen_rows >= self.seen_ticks:
                self.active = False
                load_compiled()


def load_compiled() -> None:
    """Import the kernels, and numba with them: from then on every layer that runs compiled where numba is loaded does."""
    global _compiled
    from . import compiled as module

    _compiled = module


def compiled():
    """The compiled upsert's module where numba is loaded already (by the comm model), else None.

    Importing numba costs about a second of CPU in a fresh process, more than the
    kernel saves on a small run: a run whose comm model does not load it (the ideal
    channel) keeps to numpy.
    """
    global _compiled
    if not USE_COMPILED:
        return None
    if _compiled is None:
        if "numba" not in sys.modules:
            return None
        from . import compiled as module

        _compiled = module
    return _compiled


class DynamicMap:
    """Records ``(owner, key) -> fields`` for many owners at once.

    The fields are columns of two row-major blocks, one row per record, so
    that inserting or dropping records copies two arrays, not one per field:
    the integers ``ck`` (the combined key the rows are sorted by),
    ``owner``, ``key``, ``conn``, ``traj_n`` (entries ever written; ring
    index ``n % depth``) and ``state``; the floats ``fst``, ``lst``, ``x``,
    ``y``, ``r``, ``cos``, ``sin``, ``speed`` and the trajectory ``traj_t``,
    ``traj_x``, ``traj_y`` (each ``(rows, depth)``). Each field is a view of
    its block: read it, or write into it (``m.state[rows] = ...``), as an array.

    Parameters
    ----------
    depth : int
        Entries kept in each record's trajectory ``T``.
    """

    _FIELDS = ("owner", "key", "conn", "fst", "lst", "x", "y", "r", "cos", "sin", "state", "speed")
    #: Columns of the integer block, and of the first part of the float block (the trajectory follows).
    _INTS = ("ck", "owner", "key", "conn", "traj_n", "state")
    _FLOATS = ("fst", "lst", "x", "y", "r", "cos", "sin", "speed")

    def __init__(self, depth: int = 11) -> None:
        self.depth = depth
        self._width = len(self._FLOATS) + 3 * depth
        # The blocks (_i, _f) are the first rows of the buffers (_ibuf, _fbuf); the compiled loops
        # insert and drop rows in the buffers, the numpy code replaces both (_set).
        self._set(np.zeros((0, len(self._INTS)), np.int64), np.zeros((0, self._width)))
        # A new record's columns: conn -1, traj_n 0, state approaching; fst, lst set at insertion;
        # r = inf until its first position is written (so that position counts as approaching);
        # bearing (1, 0); speed and trajectory nan.
        self._new_i = np.array([[0, 0, 0, -1, 0, APPROACHING]], np.int64)
        self._new_f = np.full((1, self._width), np.nan)
        self._new_f[0, 2:7] = 0.0, 0.0, np.inf, 1.0, 0.0
        #: Bumped by every change, so views derived from the table can be cached.
        self.version = 0

    ck = property(lambda self: self._i[:, 0])
    owner = property(lambda self: self._i[:, 1])
    key = property(lambda self: self._i[:, 2])
    conn = property(lambda self: self._i[:, 3])
    traj_n = property(lambda self: self._i[:, 4])
    state = property(lambda self: self._i[:, 5])
    fst = property(lambda self: self._f[:, 0])
    lst = property(lambda self: self._f[:, 1])
    x = property(lambda self: self._f[:, 2])
    y = property(lambda self: self._f[:, 3])
    r = property(lambda self: self._f[:, 4])
    cos = property(lambda self: self._f[:, 5])
    sin = property(lambda self: self._f[:, 6])
    speed = property(lambda self: self._f[:, 7])  # m/s, as reported (nan: not reported)
    traj_t = property(lambda self: self._f[:, 8 : 8 + self.depth])
    traj_x = property(lambda self: self._f[:, 8 + self.depth : 8 + 2 * self.depth])
    traj_y = property(lambda self: self._f[:, 8 + 2 * self.depth :])

    def __len__(self) -> int:
        return self._i.shape[0]

    def _set(self, ints: np.ndarray, floats: np.ndarray) -> None:
        """Make ``ints`` and ``floats`` the blocks, and their buffers (no room to spare)."""
        self._ibuf = self._i = ints
        self._fbuf = self._f = floats

    def keep_rows(self, m: int) -> None:
        """Keep the first ``m`` rows of the buffers, where a compiled loop dropped records in place."""
        if m < len(self):
            self.version += 1
            self._i, self._f = self._ibuf[:m], self._fbuf[:m]

    def _set_rows(self, ints: np.ndarray, floats: np.ndarray, m: int) -> None:
        """Make ``ints`` and ``floats`` the buffers, of which the first ``m`` rows are the blocks."""
        self._ibuf, self._fbuf = ints, floats
        self._i, self._f = ints[:m], floats[:m]

    @staticmethod
    def _combine(owner: np.ndarray, key: np.ndarray) -> np.ndarray:
        return (np.asarray(owner, np.int64) << _KEY_BITS) | np.asarray(key, np.int64)

    def _locate(self, ck: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Insertion point of each combined key, and whether the key is there."""
        table = self._i[:, 0]
        pos = table.searchsorted(ck)
        if table.size == 0:
            return pos, np.zeros(pos.shape, bool)
        return pos, table.take(pos, mode="clip") == ck

    def find(self, owner: np.ndarray, key: np.ndarray) -> np.ndarray:
        """Row of each (owner, key), -1 where absent."""
        pos, hit = self._locate(self._combine(owner, key))
        return np.where(hit, pos, -1)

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

        A key repeated in the batch is applied entry by entry in time order
        (ties in batch order), as that many successive upserts would: its
        trajectory keeps every entry, and its state follows each step.
        """
        owner = np.ascontiguousarray(owner, np.int64).reshape(-1)
        n = owner.size
        if n == 0:
            return

        def col(a, dtype):
            a = np.ascontiguousarray(a, dtype)  # one compiled signature for every caller
            return a if a.shape == (n,) else np.full(n, a, dtype)

        key, t, x, y = col(key, np.int64), col(t, float), col(x, float), col(y, float)
        kernels = compiled()
        if kernels is not None:
            self.upsert_columns(
                kernels,
                owner,
                key,
                t,
                x,
                y,
                t if heard is None else col(heard, float),
                _NO_INTS if conn is None else col(conn, np.int64),
                _NO_FLOATS if speed is None else col(speed, float),
            )
            return
        self.version += 1
        ck = (owner << _KEY_BITS) | key
        starts = None
        if n > 1:
            order = np.lexsort((t, ck))  # by record, then time (ties: batch order)
            ck, owner, key, t, x, y = ck[order], owner[order], key[order], t[order], x[order], y[order]
            if heard is not None:
                heard = col(heard, float)[order]
            if conn is not None:
                conn = col(conn, np.int64)[order]
            if speed is not None:
                speed = col(speed, float)[order]
            step = ck[1:] != ck[:-1]
            if np.count_nonzero(step) < n - 1:
                starts = np.concatenate(([0], step.nonzero()[0] + 1))
        else:
            heard = None if heard is None else col(heard, float)
            conn = None if conn is None else col(conn, np.int64)
            speed = None if speed is None else col(speed, float)
        if heard is None:
            heard = t
        if starts is None:
            self._update(ck, owner, key, t, x, y, heard, conn, speed)
        else:
            self._update_repeated(starts, ck, owner, key, t, x, y, heard, conn, speed)

    def upsert_columns(self, kernels, owner, key, t, x, y, heard, conn, speed) -> None:
        """:meth:`upsert` through the compiled loop, on columns ready for it.

        ``kernels`` is :func:`compiled`'s module; every argument a contiguous
        array of one row per entry (int64 ``owner``, ``key``, ``conn``, float64
        the others), ``conn`` and ``speed`` empty where not given. The loop
        sorts the batch as :meth:`upsert` does and only compares and assigns;
        the distances are numpy's.
        """
        if owner.size == 0:
            return
        self.version += 1
        ints, floats, m = kernels.upsert(
            self._ibuf,
            self._fbuf,
            self._i.shape[0],
            self.depth,
            owner,
            key,
            t,
            x,
            y,
            heard,
            conn,
            speed,
            np.hypot(x, y),
            _EPS,
            APPROACHING,
            LEAVING,
        )
        self._set_rows(ints, floats, m)

    def took(self, ints: np.ndarray, floats: np.ndarray, m: int) -> None:
        """Take the buffers and rows a compiled upsert of this map returned (its records changed)."""
        self.version += 1
        self._set_rows(ints, floats, m)

    def _rows(self, ck, owner, key, heard) -> np.ndarray:
        """Rows of the sorted, distinct keys ``ck``, inserting the absent ones (``fst`` = ``lst`` = ``heard``)."""
        pos, hit = self._locate(ck)
        k = hit.size - np.count_nonzero(hit)
        if k == 0:
            return pos
        new = ~hit
        # An absent key's row is its insertion point shifted by the absent keys before it (the keys
        # are sorted), and so is a present key's: the table's rows fill the other places in order.
        rows = pos + (new.cumsum() - new)
        sel = new.nonzero()[0]
        fill = np.zeros(k, np.intp)
        add_i = self._new_i[fill]
        add_i[:, 0], add_i[:, 1], add_i[:, 2] = ck[sel], owner[sel], key[sel]
        add_f = self._new_f[fill]
        add_f[:, 0] = add_f[:, 1] = heard[sel]
        self._insert(pos[sel], add_i, add_f)
        return rows

    def _insert(self, pos, add_i, add_f) -> None:
        """Insert rows before the table's rows ``pos`` (increasing)."""
        if len(self) == 0:
            self._set(add_i, add_f)
            return
        if pos.size > 8:
            n, k = len(self), pos.size
            # Row of the old table (or any, for a new row) behind each final row.
            src = np.arange(n + k)
            at = pos + np.arange(k)
            shift = np.zeros(n + k, np.int64)
            shift[at] = 1
            src -= shift.cumsum()
            self._set(self._i.take(src, axis=0, mode="clip"), self._f.take(src, axis=0, mode="clip"))
            self._i[at] = add_i
            self._f[at] = add_f
            return
        parts_i, parts_f, prev = [], [], 0
        for j, p in enumerate(pos.tolist()):
            parts_i += (self._i[prev:p], add_i[j : j + 1])
            parts_f += (self._f[prev:p], add_f[j : j + 1])
            prev = p
        parts_i.append(self._i[prev:])
        parts_f.append(self._f[prev:])
        self._set(np.concatenate(parts_i), np.concatenate(parts_f))

    def _update(self, ck, owner, key, t, x, y, heard, conn, speed) -> None:
        """Upsert of distinct keys, sorted."""
        rows = self._rows(ck, owner, key, heard)
        r = np.hypot(x, y)
        fb = self._f[rows, :8]  # fst, lst, x, y, r, cos, sin, speed
        ib = self._i[rows, 3:]  # conn, traj_n, state
        old_r = fb[:, 4]
        state = ib[:, 2]
        state[r < old_r - _EPS] = APPROACHING
        state[r > old_r + _EPS] = LEAVING
        np.maximum(fb[:, 1], heard, out=fb[:, 1])
        fb[:, 2], fb[:, 3], fb[:, 4] = x, y, r
        # At r = 0 (a vehicle stopped with its front on the light) the bearing is
        # undefined: keep the last one, so the vehicle stays on the approach it came by.
        moved = r > 0
        safe = np.where(moved, r, 1.0)
        np.copyto(fb[:, 5], x / safe, where=moved)
        np.copyto(fb[:, 6], y / safe, where=moved)
        fb[:, 7] = np.nan if speed is None else speed
        if conn is not None:
            np.copyto(ib[:, 0], conn, where=conn >= 0)
        written = ib[:, 1]
        at = rows * self._width + (8 + written % self.depth)
        written += 1
        self._f[rows, :8] = fb
        self._i[rows, 3:] = ib
        flat = self._f.reshape(-1)
        flat[at] = t
        flat[at + self.depth] = x
        flat[at + 2 * self.depth] = y

    def _update_repeated(self, starts, ck, owner, key, t, x, y, heard, conn, speed) -> None:
        """Upsert of sorted keys some of which repeat (``starts``: first entry of each key)."""
        n = ck.size
        ends = np.empty_like(starts)
        ends[:-1] = starts[1:] - 1
        ends[-1] = n - 1
        count = ends - starts + 1
        gid = np.repeat(np.arange(starts.size), count)  # key of each entry
        idx = np.arange(n)
        rank = idx - starts[gid]  # entry's place among its key's
        rows = self._rows(ck[starts], owner[starts], key[starts], heard[starts])
        fb = self._f[rows, :8]
        ib = self._i[rows, 3:]  # conn, traj_n, state

        def last_where(mask):
            """Per key: its last entry where ``mask`` holds, and whether it has one."""
            at = np.maximum.accumulate(np.where(mask, idx, -1))[ends]
            return at, at >= starts

        r = np.hypot(x, y)
        # Each entry's distance trend against the one before (the record's own for the first).
        prev = np.empty(n)
        prev[1:] = r[:-1]
        prev[starts] = fb[:, 4]
        step = np.zeros(n, np.int64)
        step[r < prev - _EPS] = APPROACHING
        step[r > prev + _EPS] = LEAVING
        at, has = last_where(step != 0)
        ib[has, 2] = step[at[has]]
        np.maximum(fb[:, 1], np.maximum.reduceat(heard, starts), out=fb[:, 1])
        fb[:, 2], fb[:, 3], fb[:, 4] = x[ends], y[ends], r[ends]
        moved = r > 0
        safe = np.where(moved, r, 1.0)
        at, has = last_where(moved)
        a = at[has]
        fb[has, 5] = x[a] / safe[a]
        fb[has, 6] = y[a] / safe[a]
        fb[:, 7] = np.nan if speed is None else speed[ends]
        if conn is not None:
            at, has = last_where(conn >= 0)
            ib[has, 0] = conn[at[has]]
        # Entry k of a key goes to slot (n + k) % depth; of more than depth entries the last depth stay.
        keep = rank >= count[gid] - self.depth
        at = (rows * self._width + 8)[gid[keep]] + (ib[:, 1][gid[keep]] + rank[keep]) % self.depth
        ib[:, 1] += count
        self._f[rows, :8] = fb
        self._i[rows, 3:] = ib
        flat = self._f.reshape(-1)
        flat[at] = t[keep]
        flat[at + self.depth] = x[keep]
        flat[at + 2 * self.depth] = y[keep]

    def remove_rows(self, mask: np.ndarray) -> None:
        """Drop the records where ``mask`` is True."""
        mask = np.asarray(mask, bool)
        gone = int(np.count_nonzero(mask))
        if not gone:
            return
        self.version += 1
        kernels = compiled()
        if kernels is not None:  # in place, keeping the buffers' room
            m = len(self)
            kernels._compact(self._ibuf, self._fbuf, m, mask)
            self._set_rows(self._ibuf, self._fbuf, m - gone)
            return
        keep = ~mask
        self._set(self._i.compress(keep, axis=0), self._f.compress(keep, axis=0))

    def remove(self, owner, key) -> None:
        """Drop the records (owner, key) that exist."""
        rows = self.find(np.atleast_1d(owner), np.atleast_1d(key))
        rows = rows[rows >= 0]
        if rows.size:
            mask = np.zeros(len(self), bool)
            mask[rows] = True
            self.remove_rows(mask)

    def remove_columns(self, kernels, owner: np.ndarray, key: np.ndarray) -> None:
        """:meth:`remove` through the compiled loop (``owner``, ``key``: int64 arrays)."""
        m = len(self)
        if m:
            self.keep_rows(kernels.drop_records(self._ibuf, self._fbuf, m, owner, key))

    def remove_owners(self, owners: np.ndarray) -> None:
        """Drop every record of the given owners."""
        if len(self) and np.size(owners):
            self.remove_rows(_member(self.owner, owners))

    def expire(self, t: float, map_length: float) -> None:
        """Drop records not heard within ``map_length`` seconds before ``t``."""
        if len(self):
            kernels = compiled()
            if kernels is not None:
                self.keep_rows(kernels.expire(self._ibuf, self._fbuf, len(self), t - map_length - 1e-9))
            else:
                self.remove_rows(self._f[:, 1] < t - map_length - 1e-9)

    def synchronised(self, owners: np.ndarray, t: float, map_timeout: float) -> np.ndarray:
        """Per owner: every record was heard within ``map_timeout`` (True if it has none)."""
        owners = np.asarray(owners, np.int64)
        stale = self._i[:, 1][self._f[:, 1] < t - map_timeout - 1e-9]
        if stale.size == 0:
            return np.ones(owners.size, bool)
        return ~_member(owners, stale)

    def bounds(self, owners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and one-past-last row of each owner (the table is sorted by owner)."""
        owners = np.asarray(owners, np.int64)
        ck = self._i[:, 0]
        return ck.searchsorted(owners << _KEY_BITS), ck.searchsorted((owners + 1) << _KEY_BITS)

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


def _member(values: np.ndarray, among) -> np.ndarray:
    """``np.isin(values, among)`` for int64 arrays, by a binary search (isin's sorts cost more on small arrays)."""
    s = np.sort(np.asarray(among, np.int64).ravel())
    return s.take(s.searchsorted(values), mode="clip") == values
