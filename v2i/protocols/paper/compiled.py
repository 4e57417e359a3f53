"""The paper protocol's per-instant work as compiled loops (numba), where numba is loaded already.

Written in numpy, each step of an application instant is some ten to eighty
small array operations, so the protocol layer's cost was their call
overhead, not their work. Each function here does one such step in one call,
with the numpy code's comparisons, assignments and arithmetic in its order
(additions, products and quotients only; the distances come from numpy's
``hypot``), so what it leaves is the same to the bit:

* :func:`upsert` (with :func:`lex_order`, numpy's ``lexsort``) the dynamic
  map's upsert, :func:`expire` and :func:`drop_records` its deletions;
* :func:`vehicle_observe` the vehicles' fixes; :func:`vehicle_receive` what a
  vehicle reads of a delivery (beacons, "elected" messages and its answers,
  connection events); :func:`plan_connections` and :func:`due_reports` its
  tick (and :func:`vehicle_tick`, the map's expiry and both);
* :func:`rsu_receive` what an RSU reads (the connection events, the RSU
  screen's check and the reports and requests it lets through), and
  :func:`paper_receive` both sides in one call (and :func:`upsert_delivery`
  both maps' updates); :func:`beacons` its tick
  (and :func:`rsu_tick`, with the map's expiry); :func:`elected_messages`
  its elections; :func:`approaches` and :func:`synchronised` (and
  :func:`table_columns`, the two and the rest at once) its table;
* :func:`screened` (the screen alone), :func:`bsm_inbox` and
  :func:`bsm_broadcasts` the ``bsm`` protocol's RSUs and vehicles (its
  headings' trigonometry stays numpy).

The loops that send build their message rows themselves, from the unset row
of :func:`v2i.types.messages`. The loops that read a delivery write what they
select into the rows of scratch blocks their caller keeps (one integer, one
float block per side, grown with the deliveries) and return how many they
wrote: an array handed back from compiled code costs about half a
microsecond, a view of the scratch a fraction of that.

Importing numba costs about a second of CPU in a fresh process, more than
the kernels save on a small run; the protocol uses this module only where
numba is loaded already (by the comm model: :mod:`v2i.comm.neighbours`,
:mod:`v2i.comm.hidden`), see :func:`v2i.protocols.paper.dynamic_map.compiled`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from v2i.sortedsearch import lower_bound


@njit(cache=True)
def lex_order(ck, t):  # pragma: no cover - compiled
    """``np.lexsort((t, ck))``: the entries by ``ck``, then ``t`` (nan last), ties in their order.

    A stable sort by ``ck`` (numba's merge sort), then each run of equal
    ``ck`` (rarely more than one entry) sorted by ``t`` by insertion, which is
    stable too: the permutation is lexsort's.
    """
    order = np.argsort(ck, kind="mergesort")
    n = ck.size
    lo = 0
    while lo < n:
        hi = lo + 1
        c = ck[order[lo]]
        while hi < n and ck[order[hi]] == c:
            hi += 1
        for i in range(lo + 1, hi):
            e = order[i]
            te = t[e]
            j = i - 1
            while j >= lo:
                tp = t[order[j]]
                if te < tp or (tp != tp and te == te):  # strictly before: nan times last
                    order[j + 1] = order[j]
                    j -= 1
                else:
                    break
            order[j + 1] = e
        lo = hi
    return order


@njit(cache=True)
def upsert(
    ints, floats, m, depth, owner, key, t, x, y, heard, conn, speed, r, eps, app, leaving
):  # pragma: no cover - compiled
    """The upsert of :class:`~v2i.protocols.paper.dynamic_map.DynamicMap` on its blocks; returns the blocks and their rows.

    ``ints`` and ``floats`` are the blocks' buffers, of which the first ``m``
    rows hold the table; new records are inserted in place (the rows after
    them moved down), in new buffers of twice the size only where the
    buffers are full. ``conn`` and ``speed`` are empty where not given; ``r``
    is each entry's distance (numpy's ``hypot``). The batch is taken by
    record, then time (:func:`lex_order`); the bearing is ``x / r``, ``y / r``
    where ``r > 0``.
    """
    n = owner.size
    ck = (owner << 32) | key
    order = lex_order(ck, t)
    # The records absent from the table, once each, in key order, with their first entry: the
    # batch is sorted, so one walk along the table finds them.
    new_pos = np.empty(n, np.int64)
    new_entry = np.empty(n, np.int64)
    k = 0
    p = 0
    for e in range(n):
        i = order[e]
        if e > 0 and ck[i] == ck[order[e - 1]]:
            continue
        c = ck[i]
        while p < m and ints[p, 0] < c:
            p += 1
        if p < m and ints[p, 0] == c:
            continue
        new_pos[k] = p
        new_entry[k] = i
        k += 1
    if k:
        if m + k > ints.shape[0]:  # full: new buffers, the table copied over
            cap = max(2 * (m + k), 16)
            grown_i = np.empty((cap, ints.shape[1]), np.int64)
            grown_f = np.empty((cap, floats.shape[1]))
            grown_i[:m] = ints[:m]
            grown_f[:m] = floats[:m]
            ints, floats = grown_i, grown_f
        end = m
        for q in range(k - 1, -1, -1):  # from the last insertion point up, each row moved once
            p = new_pos[q]
            for row in range(end - 1, p - 1, -1):
                ints[row + q + 1] = ints[row]
                floats[row + q + 1] = floats[row]
            end = p
            at = p + q
            i = new_entry[q]
            # A new record (DynamicMap._new_i, _new_f): conn -1, no entry, approaching; heard
            # first and last at its first entry; r = inf until that entry is written.
            ints[at, 0], ints[at, 1], ints[at, 2] = ck[i], owner[i], key[i]
            ints[at, 3], ints[at, 4], ints[at, 5] = -1, 0, app
            floats[at, :] = np.nan
            floats[at, 0] = floats[at, 1] = heard[i]
            floats[at, 2], floats[at, 3], floats[at, 4] = 0.0, 0.0, np.inf
            floats[at, 5], floats[at, 6] = 1.0, 0.0
        m += k
    has_conn, has_speed = conn.size > 0, speed.size > 0
    row = 0
    for e in range(n):
        i = order[e]
        c = ck[i]
        while ints[row, 0] < c:  # every key of the batch is in the table now
            row += 1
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
            floats[row, 5], floats[row, 6] = x[i] / d, y[i] / d
        floats[row, 7] = speed[i] if has_speed else np.nan
        if has_conn and conn[i] >= 0:
            ints[row, 3] = conn[i]
        slot = ints[row, 4] % depth
        ints[row, 4] += 1
        floats[row, 8 + slot] = t[i]
        floats[row, 8 + depth + slot] = x[i]
        floats[row, 8 + 2 * depth + slot] = y[i]
    return ints, floats, m


@njit(cache=True)
def vehicle_observe(
    vid, equipped, x, y, edge, speed, at, old, state, target, conn, idle
):  # pragma: no cover - compiled
    """:meth:`VehicleApp.observe <v2i.protocols.paper.vehicle.VehicleApp.observe>` of the equipped rows of a vehicle read.

    Of the rows where ``equipped``: the trip rows ``vid`` sorted (they are
    distinct, so any sort gives numpy's permutation) and their ``x``, ``y``,
    ``edge``, ``speed`` in that order; ``at`` (trip -> index) moved from the
    vehicles present before (``old``) to these, and the vehicles gone made
    idle. Returns the five columns and the number of vehicles gone.
    """
    n = 0
    for i in range(vid.size):
        if equipped[i]:
            n += 1
    rows = np.empty(n, np.int64)
    ids = np.empty(n, np.int64)
    k = 0
    for i in range(vid.size):
        if equipped[i]:
            rows[k], ids[k] = i, vid[i]
            k += 1
    order = np.argsort(ids, kind="mergesort")  # faster than numba's quicksort on a read in lane order
    for q in range(old.size):
        at[old[q]] = -1
    out_id = np.empty(n, np.int64)
    out_x = np.empty(n)
    out_y = np.empty(n)
    out_edge = np.empty(n, np.int64)
    out_speed = np.empty(n)
    for q in range(n):
        i = rows[order[q]]
        out_id[q] = ids[order[q]]
        at[out_id[q]] = q
        out_x[q], out_y[q], out_edge[q], out_speed[q] = x[i], y[i], edge[i], speed[i]
    gone = 0
    for q in range(old.size):
        v = old[q]
        if at[v] < 0:
            state[v], target[v], conn[v] = idle, -1, -1
            gone += 1
    return out_id, out_x, out_y, out_edge, out_speed, gone


@njit(cache=True)
def upsert_delivery(
    v_ints,
    v_floats,
    v_m,
    v_depth,
    v_si,
    v_sf,
    nb,
    v_r,
    r_ints,
    r_floats,
    r_m,
    r_depth,
    r_si,
    r_sf,
    nr,
    r_r,
    eps,
    app,
    leaving,
):  # pragma: no cover - compiled
    """Both maps' :func:`upsert` of what :func:`paper_receive` selected, in one call.

    The vehicles' map takes the ``nb`` beacons of ``v_si``, ``v_sf`` (trip,
    RSU; reception time, position), the RSUs' map the ``nr`` reports of
    ``r_si``, ``r_sf`` (RSU, sender, connection; stamp, position, reception
    time, speed); ``v_r`` and ``r_r`` are their distances (numpy's
    ``hypot``). Returns each map's buffers and rows.
    """
    none_i = np.empty(0, np.int64)
    none_f = np.empty(0)
    heard = v_sf[0, :nb]
    v_ints, v_floats, v_m = upsert(
        v_ints,
        v_floats,
        v_m,
        v_depth,
        v_si[0, :nb],
        v_si[1, :nb],
        heard,
        v_sf[1, :nb],
        v_sf[2, :nb],
        heard,
        none_i,
        none_f,
        v_r,
        eps,
        app,
        leaving,
    )
    r_ints, r_floats, r_m = upsert(
        r_ints,
        r_floats,
        r_m,
        r_depth,
        r_si[0, :nr],
        r_si[1, :nr],
        r_sf[0, :nr],
        r_sf[1, :nr],
        r_sf[2, :nr],
        r_sf[3, :nr],
        r_si[2, :nr],
        r_sf[4, :nr],
        r_r,
        eps,
        app,
        leaving,
    )
    return v_ints, v_floats, v_m, r_ints, r_floats, r_m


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
        lo = lower_bound(ints[:, 0], c)  # first row with a key >= c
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


@njit(cache=True)
def _vehicle_inbox(
    msgs, at, vx, vy, edge, state, conns, base, beacon, elected, request, opened, payload, t, unset, si, sf
):  # pragma: no cover - compiled
    """What :meth:`VehicleApp.receive <v2i.protocols.paper.vehicle.VehicleApp.receive>` reads of a delivery's messages.

    ``msgs`` are :data:`~v2i.types.MESSAGE_DTYPE` rows; ``at`` the index of each
    trip among the vehicles present (-1: absent), ``vx``, ``vy``, ``edge``
    their positions and edges; ``state`` and ``conns`` the trips' connection
    states and ids. Writes the beacons heard by vehicles present, in delivery
    order, into the scratch rows (``si[0]`` trip, ``si[1]`` RSU, ``sf[0]``
    reception time, ``sf[1]``, ``sf[2]`` the RSU's position relative to the
    vehicle) and returns their number, and the answers to the "elected"
    messages (step 8: a request for green on the vehicle's edge, from a
    vehicle present, elected over its open connection), as message rows built
    from ``unset`` (:func:`v2i.types.messages`' unset row) at ``t`` (s).
    """
    n = msgs.size
    e_row = np.empty(n, np.int64)
    nb = ne = 0
    for i in range(n):
        dst = msgs[i]["dst"]
        if dst < base:
            continue
        kind = msgs[i]["kind"]
        trip = dst - base
        if trip >= at.size:
            continue
        k = at[trip]
        if kind == beacon:
            if k < 0:
                continue
            si[0, nb], si[1, nb], sf[0, nb] = trip, msgs[i]["src"], msgs[i]["recv"]
            sf[1, nb], sf[2, nb] = msgs[i]["x"] - vx[k], msgs[i]["y"] - vy[k]
            nb += 1
        elif kind == elected and k >= 0 and state[trip] == opened and conns[trip] == msgs[i]["conn"]:
            e_row[ne] = i
            ne += 1
    answers = np.empty(ne, dtype=unset.dtype)
    for q in range(ne):
        i = e_row[q]
        trip = msgs[i]["dst"] - base
        k = at[trip]
        answers[q] = unset[0]
        a = answers[q]
        a["kind"], a["src"], a["conn"], a["size"] = request, trip + base, msgs[i]["conn"], payload
        a["sent"], a["x"], a["y"], a["stamp"], a["value"] = t, vx[k], vy[k], t, edge[k]
    return nb, answers


@njit(cache=True)
def _vehicle_events(
    events, state, conn, target, next_report, base, established, opened, idle, draw, out
):  # pragma: no cover
    """The connection events of :meth:`VehicleApp._events <v2i.protocols.paper.vehicle.VehicleApp._events>`.

    Events of the run's vehicles on their current connection: established
    ones open it (the report clock starts at the event's time unless
    ``draw``), the others close it. Writes the trips whose connection opened
    (in event order) into ``out`` and returns their number; the caller draws
    their report phases when ``draw``.
    """
    n, n_trips = events.size, state.size
    trip = np.empty(n, np.int64)
    cur = np.zeros(n, np.bool_)
    for i in range(n):  # on the connections as they were before any of these events
        src = events[i]["src"]
        if src >= base and src < base + n_trips:
            trip[i] = src - base
            cur[i] = conn[trip[i]] == events[i]["conn"]
    k = 0
    for i in range(n):
        if cur[i] and events[i]["event"] == established:
            state[trip[i]] = opened
            if not draw:
                next_report[trip[i]] = events[i]["t"]
            out[k] = trip[i]
            k += 1
    for i in range(n):
        if cur[i] and events[i]["event"] != established:
            v = trip[i]
            state[v], conn[v], target[v] = idle, -1, -1
    return k


@njit(cache=True)
def vehicle_receive(
    msgs,
    events,
    at,
    vx,
    vy,
    edge,
    state,
    conns,
    target,
    next_report,
    draw,
    base,
    beacon,
    elected,
    request,
    established,
    opened,
    idle,
    payload,
    t,
    unset,
    si,
    sf,
):  # pragma: no cover - compiled
    """:func:`_vehicle_inbox` on a delivery's messages, then :func:`_vehicle_events` on its events.

    Returns the beacons heard (in ``si[0:2]``, ``sf[0:3]``), the answers to
    send, and the trips whose connection opened (in ``si[2]``).
    """
    nb = 0
    answers = np.empty(0, dtype=unset.dtype)
    if msgs.size:
        nb, answers = _vehicle_inbox(
            msgs, at, vx, vy, edge, state, conns, base, beacon, elected, request, opened, payload, t, unset, si, sf
        )
    n_open = 0
    if events.size:
        n_open = _vehicle_events(
            events, state, conns, target, next_report, base, established, opened, idle, draw, si[2]
        )
    return nb, answers, n_open


@njit(cache=True)
def _screen_reason(msgs, i, peer, limit, kinds, positioned, tcp):  # pragma: no cover - compiled
    """The first check of :meth:`Screen.accepted <v2i.protocols.screen.Screen.accepted>` row ``i`` breaks, or -1.

    0: a kind the RSU does not read; 1: a positioned kind with a non-finite
    position or stamp; 2: a size outside ``[0, limit]``; 3: a TCP kind not
    on the sender's open connection to that RSU (``peer``).
    """
    kind = np.intp(msgs[i]["kind"]) + 128
    if not kinds[kind]:
        return 0
    if positioned[kind] and not (
        np.isfinite(msgs[i]["x"]) and np.isfinite(msgs[i]["y"]) and np.isfinite(msgs[i]["stamp"])
    ):
        return 1
    size = msgs[i]["size"]
    if size < 0 or size > limit:
        return 2
    src, dst, conn = msgs[i]["src"], msgs[i]["dst"], msgs[i]["conn"]
    if tcp[kind] and not (conn >= 0 and conn < peer.shape[0] and peer[conn, 0] == src and peer[conn, 1] == dst):
        return 3
    return -1


@njit(cache=True)
def _rsu_inbox(
    msgs, peer, limit, kinds, positioned, tcp, jx, jy, base, report, request, rejected, si, sf
):  # pragma: no cover
    """What :meth:`IntersectionApp.receive <v2i.protocols.paper.intersection.IntersectionApp.receive>` reads of a delivery's messages.

    The check of :meth:`Screen.accepted <v2i.protocols.screen.Screen.accepted>`
    on every row addressed to an RSU (``kinds``, ``positioned``, ``tcp``: its
    membership tables by ``kind + 128``; ``peer``: its connections), each
    rejected row counted in ``rejected`` under the first reason it breaks.
    Writes the accepted reports, in delivery order, into the scratch rows
    (``si[0]`` RSU, ``si[1]`` sender, ``si[2]`` connection; ``sf[0]`` stamp,
    ``sf[1]``, ``sf[2]`` the position relative to the light, ``sf[3]``
    reception time, ``sf[4]`` speed) and the requests (``si[3]`` RSU,
    ``si[4]`` edge, ``sf[5]`` reception time); returns their numbers.
    """
    n = msgs.size
    nr = nq = 0
    for i in range(n):
        dst = msgs[i]["dst"]
        if dst < 0 or dst >= base:
            continue
        reason = _screen_reason(msgs, i, peer, limit, kinds, positioned, tcp)
        if reason >= 0:
            rejected[reason] += 1
            continue
        k = np.intp(msgs[i]["kind"])
        if k == report:
            si[0, nr], si[1, nr], si[2, nr] = dst, msgs[i]["src"], msgs[i]["conn"]
            sf[0, nr], sf[1, nr], sf[2, nr] = msgs[i]["stamp"], msgs[i]["x"] - jx[dst], msgs[i]["y"] - jy[dst]
            sf[3, nr], sf[4, nr] = msgs[i]["recv"], msgs[i]["speed"]
            nr += 1
        elif k == request:
            si[3, nq], si[4, nq], sf[5, nq] = dst, msgs[i]["value"], msgs[i]["recv"]
            nq += 1
    return nr, nq


@njit(cache=True)
def approaches(ints, floats, dirs_score):  # pragma: no cover - compiled
    """Approach of every row of an RSU map's blocks (:meth:`IntersectionApp._approaches <v2i.protocols.paper.intersection.IntersectionApp._approaches>`).

    ``dirs_score[j]`` holds junction ``j``'s approaches' x and y components
    and 0 (or -inf: padding); a row's approach is the first of the highest
    ``x * cos + y * sin + pad`` (numpy's ``argmax``: a nan wins).
    """
    m, w = ints.shape[0], dirs_score.shape[2]
    out = np.empty(m, np.int64)
    for row in range(m):
        o = ints[row, 1]
        c, s = floats[row, 5], floats[row, 6]
        best = 0
        top = dirs_score[o, 0, 0] * c + dirs_score[o, 1, 0] * s + dirs_score[o, 2, 0]
        for a in range(1, w):
            if top != top:
                break
            v = dirs_score[o, 0, a] * c + dirs_score[o, 1, a] * s + dirs_score[o, 2, a]
            if v > top or v != v:
                best, top = a, v
        out[row] = best
    return out


@njit(cache=True)
def synchronised(ints, floats, n_owners, cutoff):  # pragma: no cover - compiled
    """Per owner, ``0`` to ``n_owners - 1``: whether no record was last heard before ``cutoff`` (s)."""
    out = np.ones(n_owners, np.bool_)
    for row in range(ints.shape[0]):
        o = ints[row, 1]
        if floats[row, 1] < cutoff and o >= 0 and o < n_owners:
            out[o] = False
    return out


@njit(cache=True)
def table_columns(ints, floats, dirs_score, n_owners, cutoff, approaching, base):  # pragma: no cover - compiled
    """The columns of :meth:`IntersectionApp.table <v2i.protocols.paper.intersection.IntersectionApp.table>` in one call.

    Each row's :func:`approaches`, whether its state is ``approaching``, its
    vehicle (key less ``base``: a trip row), and per owner :func:`synchronised`
    at ``cutoff`` (s).
    """
    m = ints.shape[0]
    approach = approaches(ints, floats, dirs_score)
    sync = synchronised(ints, floats, n_owners, cutoff)
    towards = np.empty(m, np.bool_)
    vehicle = np.empty(m, np.int64)
    for row in range(m):
        towards[row] = ints[row, 5] == approaching
        vehicle[row] = ints[row, 2] - base
    return approach, towards, vehicle, sync


@njit(cache=True)
def due_reports(
    ids,
    state,
    next_report,
    t,
    end,
    interval,
    catch_up,
    opened,
    conns,
    vx,
    vy,
    edge,
    speed,
    base,
    payload,
    report,
    unset,
):  # pragma: no cover - compiled
    """Step 4 of :meth:`VehicleApp.tick <v2i.protocols.paper.vehicle.VehicleApp.tick>`: the reports due within the tick.

    Of the vehicles ``ids`` (trip rows, increasing) with an open connection,
    those whose report clock falls before ``end`` (s); with ``catch_up`` (the
    random phases) a clock behind ``t`` first skips whole intervals, and a
    vehicle then no longer due waits. Returns the reports (message rows built
    from ``unset``, each sent at its clock or ``t``, with the position, edge
    and speed of ``vx``, ``vy``, ``edge``, ``speed``: one entry per ``ids``),
    and moves their clocks on by an interval, as the numpy code does
    (``np.maximum``'s choices, its nan included).
    """
    n = ids.size
    k = np.empty(n, np.int64)
    nk = 0
    behind = False
    for q in range(n):
        v = ids[q]
        if state[v] == opened and next_report[v] < end:
            k[nk] = q
            nk += 1
            if next_report[v] < t:
                behind = True
    if catch_up and behind:
        kept = 0
        for e in range(nk):
            v = ids[k[e]]
            nr = next_report[v]
            c = np.ceil((t - nr) / interval - 1e-9)
            if 0.0 >= c:  # np.maximum(0.0, c)
                c = 0.0
            on_time = nr + c * interval
            next_report[v] = on_time
            if on_time < end:
                k[kept] = k[e]
                kept += 1
        nk = kept
    out = np.empty(nk, dtype=unset.dtype)
    for e in range(nk):
        q = k[e]
        v = ids[q]
        nr = next_report[v]
        s = nr if (nr >= t or nr != nr) else t  # np.maximum(nr, t)
        a, b = nr + interval, s + interval - 1e-9
        next_report[v] = a if (a >= b or a != a) else b
        out[e] = unset[0]
        r = out[e]
        r["kind"], r["src"], r["conn"], r["size"], r["sent"] = report, v + base, conns[v], payload, s
        r["x"], r["y"], r["stamp"], r["value"], r["speed"] = vx[q], vy[q], s, edge[q], speed[q]
    return out


@njit(cache=True)
def vehicle_tick(
    ints,
    floats,
    m,
    cutoff,
    ids,
    state,
    target,
    conn,
    next_report,
    disconnect,
    connect,
    idle,
    leaving,
    t,
    end,
    interval,
    catch_up,
    opened,
    vx,
    vy,
    edge,
    speed,
    base,
    payload,
    report,
    unset,
):  # pragma: no cover - compiled
    """:meth:`VehicleApp.tick <v2i.protocols.paper.vehicle.VehicleApp.tick>` up to the radio's calls, in one call.

    The map's expiry (:func:`expire`, in place on its first ``m`` rows),
    :func:`plan_connections`, the leaving vehicles made idle, and
    :func:`due_reports` (which the connections about to open do not change:
    their vehicles are idle, not open). Returns the rows left in the map, the
    leaving vehicles and the connections they close, the vehicles that
    connect and their RSUs, and the reports: the caller closes, connects and
    sends, in that order.
    """
    m = expire(ints, floats, m, cutoff)
    if ids.size == 0:
        none = np.empty(0, np.int64)
        return m, none, none, none, none, np.empty(0, dtype=unset.dtype)
    drop, veh, rsu = plan_connections(ids, state, target, ints[:m], floats[:m], disconnect, connect, idle, leaving)
    closed = np.empty(drop.size, np.int64)
    for q in range(drop.size):  # 9. (as VehicleApp._leave)
        v = drop[q]
        closed[q] = conn[v]
        state[v], conn[v], target[v] = idle, -1, -1
    reports = due_reports(
        ids,
        state,
        next_report,
        t,
        end,
        interval,
        catch_up,
        opened,
        conn,
        vx,
        vy,
        edge,
        speed,
        base,
        payload,
        report,
        unset,
    )
    return m, drop, closed, veh, rsu, reports


@njit(cache=True)
def _rsu_events(events, peer, base, established, down_j, down_v):  # pragma: no cover - compiled
    """The connection events an RSU side reads: :meth:`Screen.learn <v2i.protocols.screen.Screen.learn>` and the closes.

    Writes each connection established to an RSU into ``peer`` (connection
    id -> vehicle node, RSU node), grown as :meth:`Screen.learn` grows it,
    and the (RSU, vehicle) of every other event at an RSU, in event order,
    into ``down_j``, ``down_v``; returns ``peer`` and their number.
    """
    n = events.size
    top = 0
    for i in range(n):
        dst = events[i]["dst"]
        if events[i]["event"] == established and dst >= 0 and dst < base:
            top = max(top, events[i]["conn"] + 1)
    if top > peer.shape[0]:
        grown = np.full((max(top, 2 * peer.shape[0]), 2), -1, np.int64)
        grown[: peer.shape[0]] = peer
        peer = grown
    nd = 0
    for i in range(n):
        dst = events[i]["dst"]
        if events[i]["event"] == established:
            c = events[i]["conn"]
            if dst >= 0 and dst < base and c >= 0:
                peer[c, 0], peer[c, 1] = events[i]["src"], dst
        elif dst < base:
            down_j[nd], down_v[nd] = dst, events[i]["src"]
            nd += 1
    return peer, nd


@njit(cache=True)
def rsu_receive(
    msgs, events, peer, limit, kinds, positioned, tcp, jx, jy, base, report, request, established, rejected, si, sf
):  # pragma: no cover - compiled
    """:func:`_rsu_events` on a delivery's events, then :func:`_rsu_inbox` on its messages.

    Returns the screen's connections (``peer``, grown where needed), the
    reports and requests (as :func:`_rsu_inbox` writes them) and the closes
    (``si[5]`` RSU, ``si[6]`` vehicle node): ``peer, nr, nq, nd``.
    """
    nd = nr = nq = 0
    if events.size:
        peer, nd = _rsu_events(events, peer, base, established, si[5], si[6])
    if msgs.size:
        nr, nq = _rsu_inbox(msgs, peer, limit, kinds, positioned, tcp, jx, jy, base, report, request, rejected, si, sf)
    return peer, nr, nq, nd


@njit(cache=True)
def paper_receive(
    msgs,
    events,
    at,
    vx,
    vy,
    edge,
    state,
    conns,
    target,
    next_report,
    draw,
    v_si,
    v_sf,
    peer,
    limit,
    kinds,
    positioned,
    tcp,
    jx,
    jy,
    rejected,
    r_si,
    r_sf,
    base,
    beacon,
    elected,
    request,
    report,
    established,
    opened,
    idle,
    payload,
    t,
    unset,
):  # pragma: no cover - compiled
    """:func:`vehicle_receive` then :func:`rsu_receive`, in one call: ``nb, answers, n_open, peer, nr, nq, nd``."""
    nb, answers, n_open = vehicle_receive(
        msgs,
        events,
        at,
        vx,
        vy,
        edge,
        state,
        conns,
        target,
        next_report,
        draw,
        base,
        beacon,
        elected,
        request,
        established,
        opened,
        idle,
        payload,
        t,
        unset,
        v_si,
        v_sf,
    )
    peer, nr, nq, nd = rsu_receive(
        msgs,
        events,
        peer,
        limit,
        kinds,
        positioned,
        tcp,
        jx,
        jy,
        base,
        report,
        request,
        established,
        rejected,
        r_si,
        r_sf,
    )
    return nb, answers, n_open, peer, nr, nq, nd


@njit(cache=True)
def drop_records(ints, floats, m, owner, key):  # pragma: no cover - compiled
    """Drop the records ``(owner, key)`` that exist from the first ``m`` rows of the blocks, in place; returns the rows left."""
    gone = np.zeros(m, np.bool_)
    k = 0
    for q in range(owner.size):
        c = (owner[q] << 32) | key[q]
        lo = lower_bound(ints[:m, 0], c)
        if lo < m and ints[lo, 0] == c and not gone[lo]:
            gone[lo] = True
            k += 1
    if k:
        _compact(ints, floats, m, gone)
    return m - k


@njit(cache=True)
def _compact(ints, floats, m, gone):  # pragma: no cover - compiled
    """Move the rows of the first ``m`` not ``gone`` up, in order, in place."""
    row = 0
    for i in range(m):
        if not gone[i]:
            if row != i:
                ints[row] = ints[i]
                floats[row] = floats[i]
            row += 1


@njit(cache=True)
def expire(ints, floats, m, cutoff):  # pragma: no cover - compiled
    """Drop the records last heard before ``cutoff`` (s) from the first ``m`` rows of the blocks, in place; returns the rows left."""
    gone = np.zeros(m, np.bool_)
    k = 0
    for i in range(m):
        if floats[i, 1] < cutoff:
            gone[i] = True
            k += 1
    if k:
        _compact(ints, floats, m, gone)
    return m - k


@njit(cache=True)
def elected_messages(ints, junctions, vehicles, t, payload, kind, unset):  # pragma: no cover - compiled
    """The "elected" messages of :meth:`IntersectionApp.send_elected <v2i.protocols.paper.intersection.IntersectionApp.send_elected>`.

    One row (built from ``unset``) per ``(junctions[i], vehicles[i])`` (RSU,
    vehicle node) with a record in the map's integer block ``ints`` and a
    connection in it, in order.
    """
    n, m = junctions.size, ints.shape[0]
    row_of = np.empty(n, np.int64)
    k = 0
    for q in range(n):
        c = (junctions[q] << 32) | vehicles[q]
        lo = lower_bound(ints[:, 0], c)
        row_of[q] = lo if (lo < m and ints[lo, 0] == c and ints[lo, 3] >= 0) else -1
        if row_of[q] >= 0:
            k += 1
    out = np.empty(k, dtype=unset.dtype)
    e = 0
    for q in range(n):
        if row_of[q] < 0:
            continue
        out[e] = unset[0]
        r = out[e]
        r["kind"], r["src"], r["dst"], r["conn"] = kind, junctions[q], vehicles[q], ints[row_of[q], 3]
        r["size"], r["sent"], r["stamp"] = payload, t, t
        e += 1
    return out


@njit(cache=True)
def beacons(next_beacon, rsus, xy, t, end, interval, payload, kind, unset):  # pragma: no cover - compiled
    """The RSUs' advertisements due before ``end`` (s), as message rows; their clocks move on by ``interval``.

    As :meth:`IntersectionApp.tick <v2i.protocols.paper.intersection.IntersectionApp.tick>`:
    each sent at its clock or ``t``, whichever is later (``np.maximum``'s choices).
    """
    k = 0
    for q in range(rsus.size):
        if next_beacon[q] < end:
            k += 1
    out = np.empty(k, dtype=unset.dtype)
    e = 0
    for q in range(rsus.size):
        nb = next_beacon[q]
        if not nb < end:
            continue
        s = nb if (nb >= t or nb != nb) else t
        a, b = nb + interval, s + interval - 1e-9
        next_beacon[q] = a if (a >= b or a != a) else b
        out[e] = unset[0]
        r = out[e]
        r["kind"], r["src"], r["size"], r["sent"] = kind, rsus[q], payload, s
        r["x"], r["y"], r["stamp"] = xy[q, 0], xy[q, 1], s
        e += 1
    return out


@njit(cache=True)
def rsu_tick(
    next_beacon, rsus, xy, t, end, interval, payload, kind, unset, ints, floats, m, cutoff
):  # pragma: no cover
    """:meth:`IntersectionApp.tick <v2i.protocols.paper.intersection.IntersectionApp.tick>` in one call.

    The :func:`beacons` due, and the map's :func:`expire` (in place on its
    first ``m`` rows); returns the beacons and the rows left.
    """
    out = beacons(next_beacon, rsus, xy, t, end, interval, payload, kind, unset)
    return out, expire(ints, floats, m, cutoff)


@njit(cache=True)
def screened(msgs, peer, limit, kinds, positioned, tcp, base, rejected):  # pragma: no cover - compiled
    """:meth:`Screen.accepted <v2i.protocols.screen.Screen.accepted>` of every row addressed to an RSU.

    Returns the indices of the rows to read (increasing); the others to RSUs
    are counted in ``rejected`` under the first reason they break (the same
    checks as :func:`rsu_inbox`).
    """
    n = msgs.size
    rows = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        dst = msgs[i]["dst"]
        if dst < 0 or dst >= base:
            continue
        reason = _screen_reason(msgs, i, peer, limit, kinds, positioned, tcp)
        if reason >= 0:
            rejected[reason] += 1
        else:
            rows[k] = i
            k += 1
    return rows[:k]


@njit(cache=True)
def bsm_broadcasts(
    ids, next_bsm, xy, speed, heading, t, end, interval, fix_time, size, base, kind, unset
):  # pragma: no cover - compiled
    """The BSMs of :meth:`BsmProtocol.tick <v2i.protocols.bsm.BsmProtocol.tick>` due before ``end`` (s), as message rows.

    Each vehicle ``ids[q]`` (row ``q`` of ``xy`` and ``speed``) sends every
    ``interval`` from its clock or ``t``, whichever is later; its clock moves
    past the last one. With none due, nothing moves (as the numpy code).
    """
    n = ids.size
    start = np.empty(n)
    count = np.empty(n, np.int64)
    total = 0
    for q in range(n):
        nb = next_bsm[ids[q]]
        s = nb if (nb >= t or nb != nb) else t  # np.maximum
        c = np.ceil((end - s) / interval)
        c = c if (c >= 0.0 or c != c) else 0.0
        start[q], count[q] = s, np.int64(c)
        total += count[q]
    out = np.empty(total, dtype=unset.dtype)
    if total == 0:
        return out
    e = 0
    for q in range(n):
        v = ids[q]
        for nth in range(count[q]):
            out[e] = unset[0]
            r = out[e]
            r["kind"], r["src"], r["size"], r["sent"] = kind, v + base, size, start[q] + nth * interval
            r["x"], r["y"], r["stamp"], r["speed"], r["value"] = xy[q, 0], xy[q, 1], fix_time, speed[q], heading[v]
            e += 1
        next_bsm[v] = start[q] + count[q] * interval
    return out


@njit(cache=True)
def bsm_inbox(msgs, rows, jx, jy, bsm):  # pragma: no cover - compiled
    """The BSMs of :meth:`_BsmRsus.hear <v2i.protocols.bsm._BsmRsus.hear>` (every distance mapped).

    Of the rows ``rows`` (increasing), those of BSMs (returned, as heard),
    and of each (RSU, sender) the last one heard (``np.lexsort`` by RSU,
    sender, reception time), in that order: its RSU, sender, position
    relative to the light, stamp, reception time, speed and heading.
    """
    n = rows.size
    heard = np.empty(n, np.int64)
    k = 0
    for q in range(n):
        if msgs[rows[q]]["kind"] == bsm:
            heard[k] = rows[q]
            k += 1
    heard = heard[:k]
    ck = np.empty(k, np.int64)
    recv = np.empty(k)
    for q in range(k):
        ck[q] = (msgs[heard[q]]["dst"] << 32) | msgs[heard[q]]["src"]
        recv[q] = msgs[heard[q]]["recv"]
    order = lex_order(ck, recv)
    m = 0
    for e in range(k):
        if e == k - 1 or ck[order[e + 1]] != ck[order[e]]:
            m += 1
    j = np.empty(m, np.int64)
    src = np.empty(m, np.int64)
    value = np.empty(m, np.int64)
    x = np.empty(m)
    y = np.empty(m)
    stamp = np.empty(m)
    t = np.empty(m)
    speed = np.empty(m)
    w = 0
    for e in range(k):
        if e == k - 1 or ck[order[e + 1]] != ck[order[e]]:
            r = msgs[heard[order[e]]]
            d = r["dst"]
            j[w], src[w], value[w] = d, r["src"], r["value"]
            x[w], y[w] = r["x"] - jx[d], r["y"] - jy[d]
            stamp[w], t[w], speed[w] = r["stamp"], r["recv"], r["speed"]
            w += 1
    return heard, j, src, x, y, stamp, t, speed, value
