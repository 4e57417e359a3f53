"""Compiled steps of the statistical model's position update (numba): the node table's turnover.

At each position update the node table is rebuilt from the RSUs and the
vehicles present (sorted by id), and what the model carries from one update
to the next (frames counted per station, the MAC fixed point's last
solution) follows the nodes that stay. The numpy formulation is a
concatenation, a stable argsort, a set difference and a search per row;
:func:`renumber` does it as one pass over the two sorted id lists. Only
copies and comparisons: the same table and values as numpy
(``tests/comm/test_poskernels.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from v2i.sortedsearch import lower_bound


@njit(cache=True)
def _vehicle_order(rsu_ids, vehicle_ids):  # pragma: no cover - compiled
    """``(ok, order)``: the RSUs all come first, and the stable sorting permutation of ``vehicle_ids``.

    When the RSU ids are ascending and none exceeds a vehicle id, the stable
    sort of the RSUs then the vehicles is the RSUs followed by the vehicles'
    stable sort. That sort is a counting sort of the ids (stable, so the
    permutation of ``np.argsort(kind="stable")``) when their span is at most
    a few times their number, else numba's merge sort.
    """
    n_veh = vehicle_ids.size
    none = np.zeros(0, np.int64)
    for a in range(1, rsu_ids.size):
        if rsu_ids[a] < rsu_ids[a - 1]:
            return False, none
    if n_veh == 0:
        return True, none
    lo = vehicle_ids[0]
    hi = lo
    for a in range(n_veh):
        v = vehicle_ids[a]
        if v < lo:
            lo = v
        if v > hi:
            hi = v
    if rsu_ids.size and rsu_ids[rsu_ids.size - 1] > lo:
        return False, none
    span = hi - lo + 1
    if span > 4 * n_veh + 4096:
        return True, np.argsort(vehicle_ids, kind="mergesort")
    start = np.zeros(span + 1, np.int64)
    for a in range(n_veh):
        start[vehicle_ids[a] - lo + 1] += 1
    for k in range(span):
        start[k + 1] += start[k]
    order = np.empty(n_veh, np.int64)
    for a in range(n_veh):
        k = vehicle_ids[a] - lo
        order[start[k]] = a
        start[k] += 1
    return True, order


@njit(cache=True)
def renumber(old_ids, rsu_ids, rsu_xy, vehicle_ids, vehicle_xy, old_frames, old_p):  # pragma: no cover - compiled
    """The new node table and what each node carries over from the old one.

    Parameters
    ----------
    old_ids : sorted int64 array
        The node ids before the update.
    rsu_ids, rsu_xy, vehicle_ids, vehicle_xy : arrays
        The RSUs (first) and the vehicles present now, with their (n, 2)
        positions (m).
    old_frames, old_p : float arrays
        Per old node: frames counted, and the fixed point's collision
        probability (``old_p`` is ignored unless it has one value per old
        node).

    Returns
    -------
    ids, xy : arrays
        The nodes sorted by id (a stable sort of RSUs then vehicles, as
        ``np.argsort(kind="stable")``) and their positions.
    gone : int64 array
        The old ids no longer present, ascending (``np.setdiff1d``).
    frames, p0 : float arrays
        Per new node: the old value of the node, 0 for a new one.
    """
    n_rsu = rsu_ids.size
    n_veh = vehicle_ids.size
    n = n_rsu + n_veh
    ids = np.empty(n, np.int64)
    xy = np.empty((n, 2))
    ok, order = _vehicle_order(rsu_ids, vehicle_ids)
    if ok:
        # The usual case: the RSUs (sorted) come before every vehicle, then the vehicles in order.
        for a in range(n_rsu):
            ids[a] = rsu_ids[a]
            xy[a, 0] = rsu_xy[a, 0]
            xy[a, 1] = rsu_xy[a, 1]
        for a in range(n_veh):
            v = order[a]
            ids[n_rsu + a] = vehicle_ids[v]
            xy[n_rsu + a, 0] = vehicle_xy[v, 0]
            xy[n_rsu + a, 1] = vehicle_xy[v, 1]
    else:
        key = np.empty(n, np.int64)
        pos = np.empty((n, 2))
        for a in range(n_rsu):
            key[a] = rsu_ids[a]
            pos[a, 0] = rsu_xy[a, 0]
            pos[a, 1] = rsu_xy[a, 1]
        for a in range(n_veh):
            key[n_rsu + a] = vehicle_ids[a]
            pos[n_rsu + a, 0] = vehicle_xy[a, 0]
            pos[n_rsu + a, 1] = vehicle_xy[a, 1]
        every = np.argsort(key, kind="mergesort")
        for a in range(n):
            ids[a] = key[every[a]]
            xy[a, 0] = pos[every[a], 0]
            xy[a, 1] = pos[every[a], 1]
    frames = np.zeros(n)
    p0 = np.zeros(n)
    gone = np.empty(old_ids.size, np.int64)
    n_gone = 0
    # Both lists ascending: one merge. A new id equal to an old one takes its values (a repeated new
    # id too, as np.searchsorted gives it).
    x = 0
    matched = -1
    for a in range(n):
        v = ids[a]
        while x < old_ids.size and old_ids[x] < v:
            if x != matched:
                gone[n_gone] = old_ids[x]
                n_gone += 1
            x += 1
        if x < old_ids.size and old_ids[x] == v:
            frames[a] = old_frames[x]
            if old_p.size == old_ids.size:
                p0[a] = old_p[x]
            matched = x
    while x < old_ids.size:
        if x != matched:
            gone[n_gone] = old_ids[x]
            n_gone += 1
        x += 1
    return ids, xy, gone[:n_gone].copy(), frames, p0


@njit(cache=True)
def broken_by(gone, src, dst, state, broken, n, closed):  # pragma: no cover - compiled
    """Connections (rows ``< n``, ascending) not closed nor broken with an end among the sorted ids ``gone``.

    The rows ``np.flatnonzero((isin(src, gone) | isin(dst, gone)) & (state
    != closed) & ~broken)``: only the live connections are looked up.
    """
    out = np.empty(n, np.int64)
    m = 0
    for c in range(n):
        if state[c] == closed or broken[c]:
            continue
        hit = False
        for v in (src[c], dst[c]):
            lo = lower_bound(gone, v)
            if lo < gone.size and gone[lo] == v:
                hit = True
        if hit:
            out[m] = c
            m += 1
    return out[:m].copy()


@njit(cache=True)
def keep_heard(mi, ri, lam, q, q_min):  # pragma: no cover - compiled
    """The candidate receptions with ``q >= q_min``, in their order (four boolean-mask selections)."""
    m = 0
    for x in range(q.size):
        if q[x] >= q_min:
            m += 1
    o_mi = np.empty(m, np.int64)
    o_ri = np.empty(m, np.int64)
    o_lam = np.empty(m)
    o_q = np.empty(m)
    m = 0
    for x in range(q.size):
        if q[x] >= q_min:
            o_mi[m] = mi[x]
            o_ri[m] = ri[x]
            o_lam[m] = lam[x]
            o_q[m] = q[x]
            m += 1
    return o_mi, o_ri, o_lam, o_q


@njit(cache=True)
def row_starts(rows, n):  # pragma: no cover - compiled
    """``np.searchsorted(rows, np.arange(n + 1))`` for ascending ``rows``: where each row's run starts."""
    ptr = np.empty(n + 1, np.int64)
    x = 0
    for r in range(n + 1):
        while x < rows.size and rows[x] < r:
            x += 1
        ptr[r] = x
    return ptr


@njit(cache=True)
def gather_heard(ptr, s_idx, ri, lam, q):  # pragma: no cover - compiled
    """The candidates of each sender ``s_idx[k]`` as message row ``k``, in order.

    Sender ``s`` has the candidates from ``ptr[s]`` up to ``ptr[s + 1]``
    (:func:`row_starts`).
    """
    total = 0
    for k in range(s_idx.size):
        total += ptr[s_idx[k] + 1] - ptr[s_idx[k]]
    mi = np.empty(total, np.int64)
    o_ri = np.empty(total, np.int64)
    o_lam = np.empty(total)
    o_q = np.empty(total)
    m = 0
    for k in range(s_idx.size):
        for x in range(ptr[s_idx[k]], ptr[s_idx[k] + 1]):
            mi[m] = k
            o_ri[m] = ri[x]
            o_lam[m] = lam[x]
            o_q[m] = q[x]
            m += 1
    return mi, o_ri, o_lam, o_q


@njit(cache=True)
def hidden_exponent(lam, window, air, mi):  # pragma: no cover - compiled
    """``-lam * window * air[mi]`` (the exponent of a reception's hidden-terminal overlap), in that order."""
    out = np.empty(lam.size)
    for x in range(lam.size):
        out[x] = -lam[x] * window * air[mi[x]]
    return out
