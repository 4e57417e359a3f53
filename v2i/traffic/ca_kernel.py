"""Compiled update rule of the cellular automaton (numba), for networks without lane connections.

:func:`rule` does in one loop over the vehicles what
:meth:`~v2i.traffic.ca.CellularAutomaton._gaps_and_leads`,
``_look_past_edge_end``, ``_nagel_schreckenberg`` and ``_edge_crossings``
do with some sixty numpy calls per tick: the gaps, what each lane's lead
vehicle sees past its edge's end (the light, the yellow rule, Gipps' safe
speed towards a closed line, the room on its next edge), the new speeds, and
which lead vehicles arrive or enter their next edge. :func:`move` then moves
them, as ``_move`` does up to the arrivals and insertions.

Both do the arithmetic of the numpy lines in their order (additions,
multiplications, divisions, ``sqrt`` and ``floor``, all correctly rounded
in IEEE 754 double, so the compiled and numpy values are the same to the
bit). The random draws stay numpy ``Generator`` draws made by the caller in
the same order: the dawdling draw of every vehicle is passed in as a mask,
and a merge (two entrants for one lane) is left to the caller, which draws
its priorities as the numpy code does. ``tests/traffic/test_ca_kernel.py``
runs both formulations on the same states and seeds.

Imported only when a run uses the compiled rule (see
``CellularAutomaton.compiled``): importing numba costs about 0.6 s of CPU,
and loading the cached kernels as much again, per process.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..routekernel import routes

_EPS = 1e-9


@njit(cache=True)
def _speed(v, a, vmax, gap, dawdles, dawdle):  # pragma: no cover - compiled
    """Cells per step of one vehicle: ``v + a`` capped by ``vmax`` and ``gap``, less ``a`` if it dawdles, at least 0."""
    s = v + a
    if vmax < s:
        s = vmax
    if gap < s:
        s = gap
    if dawdles:
        if dawdle:
            s -= a
        if s < 0:
            s = 0
    return s


@njit(cache=True)
def rule(
    key, lane, v, rp, pool, sig, prot, Lc, lane_off, lane_first, nlanes, lane_edge, vmax, cell_l, dawdle,
    dawdles, a, veh, dt, decel, big,
):  # fmt: skip
    """Gaps, lead vehicles' look past their edge's end, Nagel-Schreckenberg speeds and edge crossings.

    Parameters
    ----------
    key, lane, v, rp : ndarray
        The vehicles' state, sorted by (lane, position); at least one vehicle.
    pool, sig, prot, Lc, lane_off, lane_first, nlanes, lane_edge, vmax, cell_l : ndarray
        The routes, and per lane (per edge for ``lane_first``, ``nlanes``):
        signal code, protected cells, cells, offset, speed limit in cells,
        cell length (m).
    dawdle : ndarray of bool
        Per vehicle, whether it dawdles this tick.
    dawdles : bool
        Whether the dawdling rule applies (``dawdle_prob > 0``): it also
        takes every speed below 0 (a negative gap) to 0, as the numpy rule's
        ``maximum`` does.
    a, veh : int
        Acceleration (cells/tick) and vehicle length (cells).
    dt, decel : float
        s, tick; m/s^2, comfortable deceleration.
    big : int
        Gap of a vehicle leaving at its destination.

    Returns
    -------
    speed : ndarray
        New speed of every vehicle (cells/tick); crossing lead vehicles capped
        to their next lane's speed limit.
    lead_row, lead_last, lead_lane, to_end : ndarray
        Per occupied lane: its lead row, last row, the lane, cells to its end.
    arriving : ndarray of int64
        Lead indices that leave at their destination.
    goes, target : ndarray of int64
        Lead indices that enter their next edge (before merges), and the lane.
    merge : bool
        Whether two of ``goes`` target the same lane.
    """
    n = key.size
    # lead (most downstream) vehicle of each occupied lane
    nl = 0
    for i in range(n):
        if i == n - 1 or lane[i + 1] != lane[i]:
            nl += 1
    lead_row = np.empty(nl, np.int64)
    lead_last = np.empty(nl, np.int64)
    lead_lane = np.empty(nl, lane.dtype)
    j = 0
    for i in range(n):
        if i == n - 1 or lane[i + 1] != lane[i]:
            lead_row[j] = i
            lead_last[j] = 0 if j == 0 else lead_row[j - 1] + 1
            lead_lane[j] = lane[i]
            j += 1
    # free cells at the start of every lane, before the move
    space = np.empty(Lc.size, np.int64)
    for m in range(Lc.size):
        space[m] = Lc[m] - prot[m]
    for j in range(nl):
        ln = lead_lane[j]
        space[ln] = key[lead_last[j]] - lane_off[ln] - (veh - 1)
    speed = np.empty_like(v)
    # followers: brake to the leader's rear
    for i in range(n - 1):
        if lane[i + 1] == lane[i]:
            speed[i] = _speed(v[i], a, vmax[lane[i]], key[i + 1] - key[i] - veh, dawdles, dawdle[i])
    to_end = np.empty(nl, np.int64)
    target = np.full(nl, -1, np.int64)
    arriving = np.empty(nl, np.int64)
    goes = np.empty(nl, np.int64)
    n_arr = 0
    n_goes = 0
    b_dt = decel * dt
    for j in range(nl):
        r = lead_row[j]
        ln = lead_lane[j]
        lo = lane_off[ln]
        te = Lc[ln] - 1 - (key[r] - lo)
        to_end[j] = te
        ne = pool[rp[r] + 1]
        at_dest = ne < 0
        sg = sig[ln]
        ov = prot[ln]  # cells of this lane's start still under a vehicle that left it
        cell = cell_l[ln]
        blocked = sg == 2 or ov > 0
        yellow = sg == 1
        if yellow:
            speed_m = v[r] * cell / dt
            if speed_m * speed_m / (2.0 * decel) <= (te + 1) * cell + _EPS:
                blocked = True
        # the roomiest lane at the start of the next edge (lowest-numbered on a tie)
        best = -1
        room = 0
        if not at_dest:
            f = lane_first[ne]
            best = f
            room = space[f]
            for w in range(f + 1, f + nlanes[ne]):
                if space[w] > room:
                    room = space[w]
                    best = w
        if blocked:
            lg = te - ov
        else:
            lg = te + room
        if sg == 2 or (yellow and blocked):
            safe_m = b_dt * (math.sqrt(1.0 + 2.0 * te * cell / (b_dt * dt)) - 1.0)
            sc = math.floor(safe_m * dt / cell + _EPS)
            if sc < 1.0:
                sc = 1.0
            sci = np.int64(sc)
            if sci < lg:
                lg = sci
        if at_dest and ov == 0:
            lg = big
        s = _speed(v[r], a, vmax[ln], lg, dawdles, dawdle[r])
        if s > te:
            if at_dest:
                arriving[n_arr] = j
                n_arr += 1
            else:
                # enter the next edge at no more than its speed limit
                c = vmax[best]
                if s < c:
                    c = s
                if c < te:
                    c = te
                if c > te:
                    goes[n_goes] = j
                    target[n_goes] = best
                    n_goes += 1
                s = c
        speed[r] = s
    merge = False
    for p in range(n_goes):
        for q in range(p + 1, n_goes):
            if target[p] == target[q]:
                merge = True
    return (
        speed, lead_row, lead_last, lead_lane, to_end,
        arriving[:n_arr], goes[:n_goes], target[:n_goes], merge,
    )  # fmt: skip


@njit(cache=True)
def move(
    key,
    lane,
    rp,
    prev,
    speed,
    lead_row,
    lead_last,
    lead_lane,
    arriving,
    entering,
    entry_lane,
    lane_off,
    Lc,
    veh,
    first_new,
    prot,
):
    """Move every vehicle and put entrants on their new lane (``_move`` up to the arrivals).

    Returns the new keys and lanes; ``rp`` and ``prev`` are updated in place
    for the entrants, ``first_new`` (front cell of each lane's most upstream
    vehicle after the move) and ``prot`` (cells at the start of each lane
    still under a vehicle that left it, zeroed first) are written.
    """
    n = key.size
    key_new = np.empty_like(key)
    for i in range(n):
        key_new[i] = key[i] + speed[i]
    lane_new = lane.copy()
    nl = lead_row.size
    left = np.zeros(nl, np.bool_)
    for k in range(arriving.size):
        left[arriving[k]] = True
    for k in range(entering.size):
        j = entering[k]
        left[j] = True
        w = lead_row[j]
        fl = lead_lane[j]
        el = entry_lane[k]
        key_new[w] += lane_off[el] - (lane_off[fl] + Lc[fl])
        prev[w] = fl
        rp[w] += 1
        lane_new[w] = el
    prot[:] = 0
    # first vehicle of each lane after the move: an entrant, else the old
    # first if it is still there (only a lane's single vehicle can leave it)
    for j in range(nl):
        if left[j] and lead_last[j] == lead_row[j]:
            continue
        c = lead_last[j]
        ln = lead_lane[j]
        pos = np.int32(key_new[c] - lane_off[ln])
        first_new[ln] = pos
        if pos < veh - 1 and prev[c] >= 0:
            h = (veh - 1) - pos
            if h > prot[prev[c]]:
                prot[prev[c]] = h
    for k in range(entering.size):
        c = lead_row[entering[k]]
        ln = entry_lane[k]
        pos = np.int32(key_new[c] - lane_off[ln])
        first_new[ln] = pos
        if pos < veh - 1 and prev[c] >= 0:
            h = (veh - 1) - pos
            if h > prot[prev[c]]:
                prot[prev[c]] = h
    return key_new, lane_new


@njit(cache=True)
def travel_times(tt_free, lane, v, keep, lane_edge, cell_l, dt, length, vfree, nlanes, jam_speed, vehicle_length):
    """s, travel time of each edge for routing, as ``CellularAutomaton._travel_times``.

    ``keep``: the rows still in the network (all if empty and ``lane`` is
    empty too). The speed sums run over the rows in order, as
    ``np.bincount`` adds its weights.
    """
    n_e = tt_free.size
    tt = tt_free.copy()
    cnt = np.zeros(n_e, np.int64)
    spd = np.zeros(n_e, np.float64)
    for k in range(keep.size):
        i = keep[k]
        ln = lane[i]
        e = lane_edge[ln]
        cnt[e] += 1
        spd[e] += v[i] * cell_l[ln] / dt
    for e in range(n_e):
        c = cnt[e]
        if c == 0:
            continue
        vbar = spd[e] / c
        if vbar < jam_speed:
            vbar = jam_speed
        q = c * vehicle_length / nlanes[e]
        if length[e] < q:
            q = length[e]
        vf = vfree[e]
        tt[e] = (length[e] - q) / vf + q / (vbar if vbar < vf else vf)
    return tt


@njit(cache=True)
def insert(
    t, q_head, q_edge, q_ptr, q_end, q_dep, q_rows, first_new, Lc, prot, veh, t_orig, t_dest, lane_off,
    tt_free, lane, v, keep, all_rows, lane_edge, cell_l, dt, length, vfree, nlanes, jam_speed, vehicle_length,
    indptr, indices, ex, ey, pool, pool_n, log_in,
):  # fmt: skip
    """``CellularAutomaton._insert`` on a network of one-lane edges without depart rules, in one call.

    Every queue whose head is due by ``t`` and whose origin lane has room
    for a vehicle at its start inserts that head, in queue order: routed
    on the fastest path given the travel times of the ``keep`` rows (all
    rows if ``all_rows``; :func:`travel_times`,
    :func:`v2i.routekernel.routes`), its route appended to ``pool`` with a
    ``-1`` end marker, its insertion time written to ``log_in``, the queue's
    head moved on (``q_ptr``, ``q_head`` updated in place).

    Returns
    -------
    rows : ndarray of int64
        Trip rows inserted (empty if none).
    lanes, keys, speeds, rp, prev : ndarray
        Their state rows: lane, front cell (key, of ``lane_off``'s type),
        speed 0, route position in the pool, previous lane -1.
    pool : ndarray of int32
        The route pool (a larger copy if it had to grow).
    pool_n : int
        Pool entries used.
    """
    nq = q_head.size
    qi = np.empty(nq, np.int64)
    m = 0
    due = t + _EPS
    for q in range(nq):
        if q_head[q] <= due:
            e = q_edge[q]
            f = first_new[e]
            room = f - (veh - 1) if f >= 0 else Lc[e] - prot[e]
            if room >= veh:
                qi[m] = q
                m += 1
    rows = np.empty(m, np.int64)
    orig = np.empty(m, np.int64)
    dest = np.empty(m, np.int64)
    for i in range(m):
        r = q_rows[q_ptr[qi[i]]]
        rows[i] = r
        orig[i] = t_orig[r]
        dest[i] = t_dest[r]
    lanes = np.empty(m, np.int32)
    keys = np.empty(m, lane_off.dtype)
    rp = np.empty(m, np.int64)
    if m == 0:
        return rows, lanes, keys, np.zeros(0, lane_off.dtype), rp, np.zeros(0, np.int32), pool, pool_n
    if all_rows:
        keep = np.arange(lane.size)
    tt = travel_times(tt_free, lane, v, keep, lane_edge, cell_l, dt, length, vfree, nlanes, jam_speed, vehicle_length)
    flat, lens = routes(indptr, indices, tt, orig, dest, ex, ey)
    last = q_dep.size - 1
    for i in range(m):
        q = qi[i]
        p = q_ptr[q] + 1
        q_ptr[q] = p
        q_head[q] = q_dep[p if p < last else last] if p < q_end[q] else np.inf
    need = pool_n + flat.size + m
    if need > pool.size:
        grown = np.zeros(max(need, 2 * pool.size), np.int32)
        grown[:pool_n] = pool[:pool_n]
        pool = grown
    s = 0
    w = pool_n
    for i in range(m):
        rp[i] = w
        for h in range(lens[i]):
            pool[w] = flat[s + h]
            w += 1
        pool[w] = -1
        w += 1
        s += lens[i]
        log_in[rows[i]] = t
        lanes[i] = orig[i]
        keys[i] = lane_off[orig[i]] + (veh - 1)
    return rows, lanes, keys, np.zeros(m, lane_off.dtype), rp, np.full(m, -1, np.int32), pool, w


@njit(cache=True)
def finish(
    key, lane, speed, rp, prev, vid, lead_row, lead_last, lead_lane, arriving, entering, entry_lane, first_new,
    t_new, log_arr, q_head, q_edge, q_ptr, q_end, q_dep, q_rows, Lc, veh, t_orig, t_dest, lane_off,
    tt_free, lane_edge, cell_l, dt, length, vfree, nlanes, jam_speed, vehicle_length,
    indptr, indices, ex, ey, pool, pool_n, log_in,
):  # fmt: skip
    """The rest of a tick after :func:`rule` (and a merge's draw), in one call, where :func:`insert` applies.

    :func:`move`, then the arrivals (their time written to ``log_arr``),
    :func:`insert` at ``t_new``, and ``CellularAutomaton._assemble``: the
    rows still in the network, then the inserted ones, ordered by key with a
    stable sort when a vehicle entered a lane or was inserted and the keys
    are out of order.

    Returns
    -------
    vid, lane, key, v, rp, prev : ndarray
        The new state, one row per vehicle in (lane, position) order.
    prot : ndarray of int32
        Per lane, cells at its start still under a vehicle that left it.
    pool, pool_n
        The route pool and the entries used.
    n_arrived, n_inserted : int
    """
    prot = np.zeros(Lc.size, np.int32)
    key_new, lane_new = move(
        key, lane, rp, prev, speed, lead_row, lead_last, lead_lane, arriving, entering, entry_lane,
        lane_off, Lc, veh, first_new, prot,
    )  # fmt: skip
    n = key.size
    n_arr = arriving.size
    stay = np.ones(n, np.bool_)
    for k in range(n_arr):
        r = lead_row[arriving[k]]
        log_arr[vid[r]] = t_new
        stay[r] = False
    keep = np.flatnonzero(stay)
    rows, lanes, keys, speeds, rps, prevs, pool, pool_n = insert(
        t_new, q_head, q_edge, q_ptr, q_end, q_dep, q_rows, first_new, Lc, prot, veh, t_orig, t_dest, lane_off,
        tt_free, lane_new, speed, keep, False, lane_edge, cell_l, dt, length, vfree, nlanes, jam_speed,
        vehicle_length, indptr, indices, ex, ey, pool, pool_n, log_in,
    )  # fmt: skip
    nk = keep.size
    m = rows.size
    total = nk + m
    ck = np.empty(total, key_new.dtype)
    for i in range(nk):
        ck[i] = key_new[keep[i]]
    for i in range(m):
        ck[nk + i] = keys[i]
    ordered = True
    if (m > 0 or entering.size > 0) and total > 1:
        for i in range(total - 1):
            if not ck[i + 1] > ck[i]:
                ordered = False
                break
    order = np.arange(total) if ordered else np.argsort(ck, kind="mergesort")
    o_vid = np.empty(total, vid.dtype)
    o_lane = np.empty(total, lane_new.dtype)
    o_key = np.empty(total, key_new.dtype)
    o_v = np.empty(total, speed.dtype)
    o_rp = np.empty(total, rp.dtype)
    o_prev = np.empty(total, prev.dtype)
    for p in range(total):
        s = order[p]
        if s < nk:
            r = keep[s]
            o_vid[p] = vid[r]
            o_lane[p] = lane_new[r]
            o_v[p] = speed[r]
            o_rp[p] = rp[r]
            o_prev[p] = prev[r]
        else:
            r = s - nk
            o_vid[p] = rows[r]
            o_lane[p] = lanes[r]
            o_v[p] = speeds[r]
            o_rp[p] = rps[r]
            o_prev[p] = prevs[r]
        o_key[p] = ck[s]
    return o_vid, o_lane, o_key, o_v, o_rp, o_prev, prot, pool, pool_n, n_arr, m
