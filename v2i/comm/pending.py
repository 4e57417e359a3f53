"""Rows waiting for a time, and joining row arrays: what the columnar comm models share.

* :func:`join`: one array from many (structured rows copied by slices);
  :func:`copy_rows`: a copy of structured rows as bytes.
* :class:`RowPool`: a column store of rows queued by a time column
  (deliveries, retransmissions, connection events of the statistical model).
* :class:`PendingRows`: application rows waiting for their hand-over time
  (see :mod:`v2i.comm.base`). A batch given at ``t`` may hold rows whose
  ``sent`` is later than ``t``; the columnar models (ideal, statistical) keep
  those here and take them, as batches with a hand-over time per row, when
  the model's clock reaches them.
"""

from __future__ import annotations

import math

import numpy as np

from .base import MESSAGE_DTYPE, handover_times

#: The reductions of ``ndarray.min``/``max`` without their Python wrappers (microseconds per pool part).
_MIN, _MAX = np.minimum.reduce, np.maximum.reduce

#: Operations a row can wait for.
BROADCAST, UNICAST, SEND = 0, 1, 2

#: The TCP state of a segment, one record per message row (the statistical model's segments, pending
#: retransmissions and in-order pool): connection-direction (``2 conn + 1`` from the connection's
#: destination end), sequence number, a time (s: hand-over, retransmission due or arrival, by where the
#: row waits), retransmissions so far, and whether it has reached the peer. One record array moves with
#: one copy where five columns took five.
SEGMENT_DTYPE = np.dtype([("cd", "i8"), ("seq", "i8"), ("at", "f8"), ("tries", "i8"), ("arrived", "?")])

#: A pending SYN (re)transmission of the statistical model: connection, due time (s), attempts so far.
HANDSHAKE_DTYPE = np.dtype([("conn", "i8"), ("due", "f8"), ("tries", "i8")])


def join(parts: list[np.ndarray], dtype=None) -> np.ndarray:
    """The rows of ``parts`` (arrays of one dtype) in one array, in order.

    ``np.concatenate`` promotes a structured dtype field by field for each
    part (hundreds of us for many small parts), so structured rows are joined
    as opaque records of the same size (the same bytes). One part is returned
    as it is; no part gives an empty array of ``dtype``.
    """
    if not parts:
        return np.zeros(0, dtype)
    if len(parts) == 1:
        return parts[0]
    dt = parts[0].dtype
    if dt.names is None:
        return np.concatenate(parts)
    v = _OPAQUE.get(dt)
    if v is None:
        v = _OPAQUE[dt] = np.dtype((np.void, dt.itemsize))
    return np.concatenate([p.view(v) for p in parts]).view(dt)


#: The opaque record dtype of each structured dtype :func:`join` met (built once, not per call).
_OPAQUE: dict[np.dtype, np.dtype] = {}


def take_rows(rows: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``rows[idx]`` (an index array, or a boolean mask as long as ``rows``) for structured ``rows``.

    numpy's indexing copies the selected rows of a packed structured dtype
    field by field (about 80 ns a row of :data:`~v2i.comm.base.MESSAGE_DTYPE`,
    14 us for 150 rows); ``take`` and ``compress`` copy each row as one
    block of bytes (the same bytes, about 2 us).
    """
    return rows.compress(idx) if idx.dtype == np.bool_ else rows.take(idx)


def copy_rows(rows: np.ndarray) -> np.ndarray:
    """A copy of the structured ``rows``, made as one byte copy.

    ``ndarray.copy`` moves a structured dtype field by field (about 8 us for
    one row of :data:`~v2i.comm.base.MESSAGE_DTYPE`, whatever the row
    count); the bytes are the same through a view as opaque records of the
    same size (about a third of that).
    """
    dt = rows.dtype
    return rows.view(np.dtype((np.void, dt.itemsize))).copy().view(dt)


class RowPool:
    """Column store of queued rows, appended in batches (parts), queried by a time column.

    Parameters
    ----------
    key : str
        The time column (s) the pool is queried by: a column name, or
        ``"column.field"`` for a field of a structured column.
    split : callable, optional
        ``split(cols, key, until)`` splits one part's columns by their key
        (see :meth:`take_due`); numpy's masks by default.
    **dtypes
        Column name -> dtype.
    """

    def __init__(self, key: str, split=None, **dtypes) -> None:
        #: ``split(cols, key, until)``: ``(due columns, rest columns, rest's smallest key, largest key)`` of one
        #: part (a compiled one gives the rows of the numpy masks below); None: numpy's masks.
        self._split = split
        self._names = tuple(dtypes)
        self._dtypes = tuple(np.dtype(dt) for dt in dtypes.values())
        # Each part: a tuple of columns (in the order of ``_names``), with its smallest and largest key,
        # so that take_due copies or masks only the parts that straddle ``until``.
        self._parts: list[tuple[np.ndarray, ...]] = []
        self._lo: list[float] = []
        self._hi: list[float] = []
        col, _, field = key.partition(".")
        self._key_i, self._key_field = self._names.index(col), field or None
        #: Smallest value of the key column (a time) among the queued rows: lets callers skip the pool.
        self.min_key = math.inf

    def _key_of(self, cols: tuple) -> np.ndarray:
        a = cols[self._key_i]
        return a[self._key_field] if self._key_field else a

    def put(self, *cols: np.ndarray, lo: float | None = None, hi: float | None = None) -> None:
        """Append rows given as one array per column, in the pool's column order and dtypes.

        ``lo``, ``hi``: the smallest and largest key of the rows (s), when the
        caller knows them; no rows is a no-op.
        """
        if not cols[0].size:
            return
        if lo is None or hi is None:
            key = self._key_of(cols)
            lo, hi = float(_MIN(key)), float(_MAX(key))
        self._parts.append(cols)
        self._lo.append(lo)
        self._hi.append(hi)
        if lo < self.min_key:
            self.min_key = lo

    def add(self, **cols) -> None:
        """Append rows: every column an array of the same length (a scalar is repeated)."""
        key = cols[self._names[self._key_i]]
        if self._key_field:
            key = key[self._key_field]
        n = (
            key.size
            if isinstance(key, np.ndarray)
            else max((np.size(v) for v in cols.values() if np.ndim(v)), default=0)
        )
        if not n:
            return
        out = []
        for k, dt in zip(self._names, self._dtypes):
            a = cols[k]
            if dt.names is None:
                if not isinstance(a, np.ndarray) or a.dtype != dt:
                    a = np.asarray(a, dt)
                if a.ndim == 0:
                    a = np.full(n, a)
            out.append(a)
        self.put(*out)

    def _columns(self, parts: list[tuple]) -> dict[str, np.ndarray]:
        if len(parts) == 1:
            return dict(zip(self._names, parts[0]))
        return {k: join([p[i] for p in parts], dt) for i, (k, dt) in enumerate(zip(self._names, self._dtypes))}

    def take(self) -> dict[str, np.ndarray]:
        """Every queued row, column by column, in the order they were added; the pool is left empty."""
        parts = self._parts
        self._parts, self._lo, self._hi = [], [], []
        self.min_key = math.inf
        if not parts:
            return {k: np.zeros(0, dt) for k, dt in zip(self._names, self._dtypes)}
        return self._columns(parts)

    def take_due(self, until: float) -> dict[str, np.ndarray]:
        """The rows whose key is at most ``until`` (s), column by column in the order they were added.

        The others stay queued, in their order: a part wholly later stays as
        it is, a part that straddles ``until`` keeps its later rows.
        """
        lows, highs = self._lo, self._hi
        if not lows or self.min_key > until:
            return {k: np.zeros(0, dt) for k, dt in zip(self._names, self._dtypes)}
        parts = self._parts
        if max(highs) <= until:  # every part wholly due: the usual case
            self._parts, self._lo, self._hi = [], [], []
            self.min_key = math.inf
            return self._columns(parts)
        due, rest, r_lo, r_hi = [], [], [], []
        for cols, lo, hi in zip(parts, lows, highs):
            if hi <= until:
                due.append(cols)
            elif lo > until:
                rest.append(cols)
                r_lo.append(lo)
                r_hi.append(hi)
            elif self._split is not None:  # straddles: split its rows (in their order)
                d, r, lo, hi = self._split(cols, self._key_of(cols), until)
                due.append(d)
                rest.append(r)
                r_lo.append(lo)
                r_hi.append(hi)
            else:
                kv = self._key_of(cols)
                now = kv <= until
                later = ~now
                due.append(tuple(c.compress(now) for c in cols))
                rest.append(tuple(c.compress(later) for c in cols))
                kl = kv[later]
                r_lo.append(float(_MIN(kl)))
                r_hi.append(float(_MAX(kl)))
        if len(rest) > 8:  # keep the parts few: join what stays
            rest = [tuple(join([p[i] for p in rest], dt) for i, dt in enumerate(self._dtypes))]
            r_lo, r_hi = [min(r_lo)], [max(r_hi)]
        self._parts, self._lo, self._hi = rest, r_lo, r_hi
        self.min_key = min(r_lo)
        return self._columns(due)  # not empty: some part holds the smallest key, at most ``until``

    def put_back(self, cols: dict[str, np.ndarray], mask: np.ndarray) -> None:
        """Queue again the rows of ``cols`` (as :meth:`take` gave them) where ``mask`` holds."""
        if mask.any():
            self.put(*(take_rows(cols[k], mask) if cols[k].dtype.names else cols[k][mask] for k in self._names))

    def size(self) -> int:
        """The number of rows queued."""
        return sum(p[0].size for p in self._parts)


def split(msgs: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Split a batch given at ``t`` (s) by hand-over time.

    Returns
    -------
    now : ndarray
        Rows handed over at ``t`` (``sent <= t`` or nan; a nan ``sent`` is set to ``t``).
    later, later_tau : ndarray
        Rows handed over after ``t`` and their hand-over times (s).
    invalid : int
        Rows with an infinite ``sent`` (dropped by the caller).
    """
    tau = handover_times(msgs, t)
    nan = np.isnan(msgs["sent"])
    if nan.any():
        msgs = msgs.copy()
        msgs["sent"][nan] = t
    later = tau > t
    if not later.any():
        return msgs, msgs[:0], np.zeros(0), 0
    finite = np.isfinite(tau)
    keep = later & finite
    return msgs[~later], msgs[keep], tau[keep], int((~finite).sum())


def time_order(t: np.ndarray) -> np.ndarray | None:
    """The stable order of the times ``t`` (s), or None when they are already non-decreasing."""
    if t.size > 1 and (np.diff(t) < 0).any():
        return np.argsort(t, kind="stable")
    return None


class PendingRows:
    """Rows queued until their hand-over time, per operation, in arrival order (a :class:`RowPool` each).

    Parameters
    ----------
    order : callable, optional
        ``order(t)``: the stable order of the hand-over times ``t`` (s), or
        None (or an empty array) when they are in order already;
        :func:`time_order` by default (a compiled one gives the same order).
    split : callable, optional
        The pools' ``split`` (:class:`RowPool`).
    sort : callable, optional
        ``sort(rows, t)``: the rows and their hand-over times ``t`` (s) in the
        stable order of ``t`` (a compiled one does the order and the two
        ``take`` in one call); ``order`` and ``take`` when not given.
    """

    def __init__(self, order=None, split=None, sort=None) -> None:
        self._pools = [RowPool("tau", split, msg=MESSAGE_DTYPE, tau=float) for _ in (BROADCAST, UNICAST, SEND)]
        self._order = order or time_order
        self._sort = sort
        self.min_tau = math.inf
        """s, earliest hand-over time waiting (inf: none): lets callers skip :meth:`take`."""

    def __len__(self) -> int:
        return sum(p.size() for p in self._pools)

    def add(self, op: int, msgs: np.ndarray, tau: np.ndarray, lo: float | None = None, hi: float | None = None) -> None:
        """Queue rows ``msgs`` for operation ``op`` (broadcast, unicast, send), to be handed over at ``tau`` (s).

        ``lo``, ``hi``: the smallest and largest of ``tau``, when the caller knows them.
        """
        if msgs.size:
            pool = self._pools[op]
            pool.put(msgs, np.asarray(tau, float), lo=lo, hi=hi)
            self.min_tau = min(self.min_tau, pool.min_key)

    def take(self, until: float) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The rows due by ``until`` (s) as ``(op, rows, hand-over times)``, by operation, each sorted by time.

        The sort is stable, so rows due at the same instant keep their call
        and row order; that is the order TCP numbers them in.
        """
        if self.min_tau > until:
            return []
        out = []
        for op, pool in enumerate(self._pools):
            if pool.min_key > until:
                continue
            cols = pool.take_due(until)
            mo, to = cols["msg"], cols["tau"]
            if self._sort is not None:
                mo, to = self._sort(mo, to)
            else:
                order = self._order(to)
                if order is not None and order.size:
                    mo, to = mo.take(order), to.take(order)
            out.append((op, mo, to))
        self.min_tau = min(p.min_key for p in self._pools)
        return out
