"""The dynamic map's upsert as one compiled loop (numba), where numba is loaded already.

:meth:`DynamicMap.upsert <v2i.protocols.paper.dynamic_map.DynamicMap.upsert>`
is written in numpy: a batch of some fifty positions costs it some eighty
array operations, most of the per-message cost of the protocol layer.
:func:`upsert` does the same with one call: it takes the batch in the order
the numpy code sorts it (computed by numpy), merges the new records into the
table as that code does, and applies each entry to its record in turn with
the same comparisons and assignments (distances and bearings computed by
numpy), so the table it leaves is the same to the bit.

Importing numba costs about a second of CPU in a fresh process, more than
the kernel saves on a small run; the map uses this module only where numba
is loaded already (by the comm model: :mod:`v2i.comm.neighbours`,
:mod:`v2i.comm.hidden`), see :func:`v2i.protocols.paper.dynamic_map.compiled`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def upsert(
    ints, floats, depth, ck, order, owner, key, t, x, y, heard, conn, speed, r, cos, sin, eps, app, leaving
):  # pragma: no cover - compiled
    """The upsert of :class:`~v2i.protocols.paper.dynamic_map.DynamicMap` on its blocks; returns the new blocks.

    ``order`` is the batch's order (by record, then time); ``conn`` and
    ``speed`` are empty where not given; ``r``, ``cos`` and ``sin`` are each
    entry's distance and bearing.
    """
    n = ck.size
    table = ints[:, 0]
    m = table.size
    # The records absent from the table, once each, in key order, with their first entry.
    new_pos = np.empty(n, np.int64)
    new_entry = np.empty(n, np.int64)
    k = 0
    for e in range(n):
        i = order[e]
        if e > 0 and ck[i] == ck[order[e - 1]]:
            continue
        p = np.searchsorted(table, ck[i])
        if p < m and table[p] == ck[i]:
            continue
        new_pos[k] = p
        new_entry[k] = i
        k += 1
    if k:
        w_i, w_f = ints.shape[1], floats.shape[1]
        ints2 = np.empty((m + k, w_i), np.int64)
        floats2 = np.empty((m + k, w_f))
        src = 0
        for q in range(k):
            p, at = new_pos[q], new_pos[q] + q
            ints2[src + q : at] = ints[src:p]
            floats2[src + q : at] = floats[src:p]
            src = p
            i = new_entry[q]
            # A new record (DynamicMap._new_i, _new_f): conn -1, no entry, approaching; heard
            # first and last at its first entry; r = inf until that entry is written.
            ints2[at, 0], ints2[at, 1], ints2[at, 2] = ck[i], owner[i], key[i]
            ints2[at, 3], ints2[at, 4], ints2[at, 5] = -1, 0, app
            floats2[at, :] = np.nan
            floats2[at, 0] = floats2[at, 1] = heard[i]
            floats2[at, 2], floats2[at, 3], floats2[at, 4] = 0.0, 0.0, np.inf
            floats2[at, 5], floats2[at, 6] = 1.0, 0.0
        ints2[src + k :] = ints[src:]
        floats2[src + k :] = floats[src:]
        ints, floats = ints2, floats2
        table = ints[:, 0]
    has_conn, has_speed = conn.size > 0, speed.size > 0
    row = 0
    for e in range(n):
        i = order[e]
        if e == 0 or ck[i] != ck[order[e - 1]]:
            row = np.searchsorted(table, ck[i])
        d = r[i]
        if d < floats[row, 4] - eps:
            ints[row, 5] = app
        elif d > floats[row, 4] + eps:
            ints[row, 5] = leaving
        h = heard[i]
        if h > floats[row, 1] or h != h:  # np.maximum: nan wins
            floats[row, 1] = h
        floats[row, 2], floats[row, 3], floats[row, 4] = x[i], y[i], d
        if d > 0:
            floats[row, 5], floats[row, 6] = cos[i], sin[i]
        floats[row, 7] = speed[i] if has_speed else np.nan
        if has_conn and conn[i] >= 0:
            ints[row, 3] = conn[i]
        slot = ints[row, 4] % depth
        ints[row, 4] += 1
        floats[row, 8 + slot] = t[i]
        floats[row, 8 + depth + slot] = x[i]
        floats[row, 8 + 2 * depth + slot] = y[i]
    return ints, floats


@njit(cache=True)
def plan_connections(ids, state, target, ints, floats, disconnect, connect, idle, leaving):  # pragma: no cover
    """Steps 9 and 2-3 of :meth:`VehicleApp.tick <v2i.protocols.paper.vehicle.VehicleApp.tick>` on its map's blocks.

    Returns the vehicles (trip rows, increasing) that leave their RSU (no
    record of it, or leaving and ``disconnect`` m away), and the vehicles
    (increasing) idle then with a record approached within ``connect`` m,
    with the RSU each connects to: its closest (ties: the lowest id).
    """
    n, m = ids.size, ints.shape[0]
    drop = np.empty(n, np.int64)
    n_drop = 0
    for q in range(n):
        v = ids[q]
        if state[v] == idle:
            continue
        c = (v << 32) | target[v]
        lo, hi = 0, m  # first row with a key >= c
        while lo < hi:
            mid = (lo + hi) // 2
            if ints[mid, 0] < c:
                lo = mid + 1
            else:
                hi = mid
        if lo == m or ints[lo, 0] != c or (ints[lo, 5] == leaving and floats[lo, 4] >= disconnect):
            drop[n_drop] = v
            n_drop += 1
    veh = np.empty(m, np.int64)
    rsu = np.empty(m, np.int64)
    best = np.empty(m)
    n_veh = 0
    d = 0  # the dropped vehicles are idle from now on (drop and the rows are both by vehicle)
    for row in range(m):
        o = ints[row, 1]
        r = floats[row, 4]
        if ints[row, 5] == leaving or not r <= connect:
            continue
        while d < n_drop and drop[d] < o:
            d += 1
        if state[o] != idle and not (d < n_drop and drop[d] == o):
            continue
        if n_veh and veh[n_veh - 1] == o:
            if r < best[n_veh - 1]:  # the rows of a vehicle are by RSU id: ties keep the lowest
                rsu[n_veh - 1], best[n_veh - 1] = ints[row, 2], r
        else:
            veh[n_veh], rsu[n_veh], best[n_veh] = o, ints[row, 2], r
            n_veh += 1
    return drop[:n_drop], veh[:n_veh], rsu[:n_veh]
