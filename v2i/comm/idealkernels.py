"""The ideal channel's per-call work as compiled loops (numba), where numba is loaded already.

:class:`~v2i.comm.ideal.IdealComm` runs these in place of its numpy code
once numba is in the process (loaded by another layer: the statistical or
event-level radio, or the V2I protocol on a large run, docs/performance.md):
each replaces some ten to twenty numpy calls on batches of a few to a few
hundred rows, and does only comparisons, assignments and integer sums, in
the numpy code's order, so the rows, events and counters are the same to the
bit (``tests/comm/test_idealkernels.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# The candidates of NodePositions.within(compiled=True) and their coordinate differences, whose
# np.hypot keep_receivers tests: neighbours.near_within's steps, with the receivers kept per sender.
from ..sortedsearch import lower_bound
from .neighbours import _near_dxy as near_dxy  # noqa: F401


@njit(cache=True)
def _row_of(ids, x):  # pragma: no cover - compiled
    """Row of ``x`` in the sorted ``ids``, or -1 when absent."""
    lo = lower_bound(ids, x)
    return lo if lo < ids.size and ids[lo] == x else -1


@njit(cache=True)
def sender_rows(ids, src, count):  # pragma: no cover - compiled
    """Node row of each sender (-1: absent), and how many present senders have no receivers searched yet."""
    rows = np.empty(src.size, np.int64)
    todo = 0
    for q in range(src.size):
        r = _row_of(ids, src[q])
        rows[q] = r
        if r >= 0 and count[r] < 0:
            todo += 1
    return rows, todo


@njit(cache=True)
def broadcast_rows(msgs, rows, tau, ids, count, start, nb_rows):  # pragma: no cover - compiled
    """Each message of a broadcast once per receiver (its ``dst`` and ``recv`` set), sender by sender.

    ``rows`` are the senders' node rows (-1: absent), whose receivers are
    ``nb_rows[start[r] : start[r] + count[r]]``; returns the rows and how
    many messages were heard by someone.
    """
    total = 0
    heard = 0
    for q in range(rows.size):
        r = rows[q]
        if r >= 0 and count[r] > 0:
            total += count[r]
            heard += 1
    out = np.empty(total, dtype=msgs.dtype)
    e = 0
    for q in range(rows.size):
        r = rows[q]
        if r < 0:
            continue
        for x in range(start[r], start[r] + count[r]):
            out[e] = msgs[q]
            out[e]["dst"] = ids[nb_rows[x]]
            out[e]["recv"] = tau[q]
            e += 1
    return out, heard


@njit(cache=True)
def send_rows(msgs, tau, c_src, c_dst, c_state, n_conn, reach, open_state, vehicle_base):  # noqa: PLR0913  # pragma: no cover
    """The TCP rows of :meth:`IdealComm._send <v2i.comm.ideal.IdealComm._send>` that reach their peer.

    A row goes over its connection when that is open, the row's sender is
    one of its ends and the ends are within range (``reach``, per
    connection); it is delivered to the other end at ``tau``. Returns the
    delivered rows, each row's fate (0 not sent, 1 delivered, 2 its
    connection broken), how many broke, the bytes sent by vehicles and the
    bytes delivered to RSUs.
    """
    m = msgs.size
    fate = np.zeros(m, np.int8)
    peer = np.empty(m, np.int64)
    n_out = 0
    n_broken = 0
    by_vehicles = 0
    for q in range(m):
        src = msgs[q]["src"]
        if src >= vehicle_base:
            by_vehicles += msgs[q]["size"]
        c = msgs[q]["conn"]
        if c < 0 or c >= n_conn or c_state[c] != open_state:
            continue
        if c_src[c] == src:
            peer[q] = c_dst[c]
        elif c_dst[c] == src:
            peer[q] = c_src[c]
        else:
            continue
        if reach[c]:
            fate[q] = 1
            n_out += 1
        else:
            fate[q] = 2
            n_broken += 1
    out = np.empty(n_out, dtype=msgs.dtype)
    to_rsus = 0
    e = 0
    for q in range(m):
        if fate[q] == 1:
            out[e] = msgs[q]
            out[e]["dst"] = peer[q]
            out[e]["recv"] = tau[q]
            if peer[q] < vehicle_base:
                to_rsus += msgs[q]["size"]
            e += 1
    return out, fate, n_broken, by_vehicles, to_rsus


@njit(cache=True)
def split_rows(msgs, t):  # pragma: no cover - compiled
    """:func:`v2i.comm.pending.split` of a batch given at ``t`` (s): ``(now, later, later_tau, invalid)``.

    A row is handed over at ``max(t, sent)`` (``np.fmax``: a nan ``sent`` is
    ``t``, and is set to ``t`` in ``now``); rows handed over after ``t`` are
    ``later`` unless that time is infinite (counted in ``invalid``).
    """
    n = msgs.size
    n_now = 0
    n_later = 0
    for q in range(n):
        s = msgs[q]["sent"]
        if s > t:
            if np.isfinite(s):
                n_later += 1
        else:
            n_now += 1
    now = np.empty(n_now, dtype=msgs.dtype)
    later = np.empty(n_later, dtype=msgs.dtype)
    tau = np.empty(n_later)
    a = 0
    b = 0
    for q in range(n):
        s = msgs[q]["sent"]
        if s > t:
            if np.isfinite(s):
                later[b] = msgs[q]
                tau[b] = s
                b += 1
        else:
            now[a] = msgs[q]
            if np.isnan(s):
                now[a]["sent"] = t
            a += 1
    return now, later, tau, n - n_now - n_later


@njit(cache=True)
def time_order(t):  # pragma: no cover - compiled
    """The stable order of the times ``t`` (s), or an empty array when they are already non-decreasing."""
    for x in range(1, t.size):
        if t[x] < t[x - 1]:
            return np.argsort(t, kind="mergesort")
    return np.empty(0, np.int64)


@njit(cache=True)
def link_terms(ids, xy, src, dst):  # pragma: no cover - compiled
    """Whether both ends of each link are present and distinct, and their coordinate differences (m).

    As :meth:`IdealComm._reachable <v2i.comm.ideal.IdealComm._reachable>`:
    the differences are the source's position minus the destination's
    (nan where an end is absent), whose ``np.hypot`` the caller compares with
    the range.
    """
    n = src.size
    ok = np.zeros(n, np.bool_)
    dx = np.full(n, np.nan)
    dy = np.full(n, np.nan)
    for q in range(n):
        a = _row_of(ids, src[q])
        b = _row_of(ids, dst[q])
        if a >= 0 and b >= 0:
            ok[q] = src[q] != dst[q]
            dx[q] = xy[a, 0] - xy[b, 0]
            dy[q] = xy[a, 1] - xy[b, 1]
    return ok, dx, dy


@njit(cache=True)
def receivers_todo(rows, count, rsu_rows):  # pragma: no cover - compiled
    """The sorted distinct node rows among ``rows`` (and ``rsu_rows``) whose receivers are not searched yet."""
    mark = np.zeros(count.size, np.bool_)
    n = 0
    for src in (rows, rsu_rows):
        for q in range(src.size):
            r = src[q]
            if r >= 0 and count[r] < 0 and not mark[r]:
                mark[r] = True
                n += 1
    out = np.empty(n, np.int64)
    e = 0
    for r in range(count.size):
        if mark[r]:
            out[e] = r
            e += 1
    return out


@njit(cache=True)
def keep_receivers(k, j, d, r, todo, count, start, nb_rows):  # noqa: PLR0913  # pragma: no cover - compiled
    """The pairs ``(k, j)`` with ``d <= r`` (m) as the receivers of the senders ``todo[k]``; returns the grown ``nb_rows``.

    ``count`` and ``start`` of each sender row are set: its receivers are
    ``nb_rows[start : start + count]``, in the order of ``j``.
    """
    m = 0
    for x in range(d.size):
        if d[x] <= r:
            m += 1
    out = np.empty(nb_rows.size + m, np.int64)
    out[: nb_rows.size] = nb_rows
    for q in range(todo.size):
        count[todo[q]] = 0
    e = nb_rows.size
    prev = -1
    for x in range(d.size):
        if d[x] <= r:
            if k[x] != prev:
                start[todo[k[x]]] = e
                prev = k[x]
            count[todo[k[x]]] += 1
            out[e] = j[x]
            e += 1
    return out
