"""Compiled (numba) bookkeeping of the statistical model's per-instant batch.

:class:`~v2i.comm.statistical.Statistical80211p` draws each instant's frame
exchanges as a few numpy operations on arrays of tens to hundreds of rows, so
most of its time went to the overhead of the calls, not to the work. The
kernels here run the parts that use only additions, multiplications,
comparisons and sorting (the TCP in-order release, the broadcasts'
outcomes; the unicast MAC attempts are in :mod:`~v2i.comm.linkkernels`) as
one compiled loop each, in the order of the numpy
formulation they replace, so that every result is the same to the bit. The
reception probabilities and the hidden-terminal terms (``exp``) stay in
numpy: a compiled ``exp`` may differ in the last bit. Imported where first
needed, so that ``import v2i`` does not load numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from v2i.comm.pending import HANDSHAKE_DTYPE, SEGMENT_DTYPE
from v2i.sortedsearch import lower_bound
from v2i.types import EVENT_DTYPE, MESSAGE_DTYPE


@njit(cache=True)
def release(cd, seq, arr, broken, next_exp, last_rel, until):  # pragma: no cover - compiled
    """TCP in-order release of the pooled segments; ``next_exp`` and ``last_rel`` updated in place.

    Parameters
    ----------
    cd, seq, arr : arrays
        Per pooled segment: connection-direction, sequence number, s of arrival.
    broken : bool array
        Per connection: broken (its segments are dropped).
    next_exp, last_rel : float arrays
        Per connection-direction: next sequence number expected, s of the last release.
    until : float
        s, release what is releasable by then.

    Returns
    -------
    out_rows : int array
        The pool's rows released now, sorted by connection-direction then sequence number.
    out_rel : float array
        s, their release times (the latest arrival among the segment and those before it).
    held : int array
        The pool's live rows held, in the same order.
    wake : float
        s, the earliest arrival after ``until`` among the rows held (inf: none).
    dead : int
        Segments of broken connections, dropped.
    """
    n = cd.size
    alive = np.empty(n, np.int64)
    na = 0
    for x in range(n):
        if not broken[cd[x] // 2]:
            alive[na] = x
            na += 1
    alive = alive[:na]
    key = np.empty(na, np.int64)
    for y in range(na):
        x = alive[y]
        key[y] = cd[x] * 2147483648 + seq[x]  # by cd, then seq: np.lexsort((seq, cd))
    order = alive[np.argsort(key, kind="mergesort")]
    go = np.zeros(na, np.bool_)
    rel = np.empty(na)
    span = 1e7  # s: the numpy formulation's offset between groups in one running maximum
    run = -np.inf
    grp = -1
    prev = -1
    rank = 0
    gap = False
    for y in range(na):
        x = order[y]
        c = cd[x]
        if c != prev:
            grp += 1
            prev = c
            rank = 0
            gap = False
        else:
            rank += 1
        if seq[x] - np.int64(next_exp[c]) != rank:
            gap = True
        base = last_rel[c]
        if base < 0.0:
            base = 0.0
        v = arr[x] if arr[x] > base else base
        v = v + grp * span
        if y == 0 or v > run:
            run = v
        r = run - grp * span
        rel[y] = r
        go[y] = (not gap) and r <= until
    n_go = 0
    for y in range(na):
        if go[y]:
            n_go += 1
            c = cd[order[y]]
            next_exp[c] += 1.0
            if rel[y] > last_rel[c]:
                last_rel[c] = rel[y]
    out_rows = np.empty(n_go, np.int64)
    out_rel = np.empty(n_go)
    held = np.empty(na - n_go, np.int64)
    wake = np.inf
    a = 0
    b = 0
    for y in range(na):
        x = order[y]
        if go[y]:
            out_rows[a] = x
            out_rel[a] = rel[y]
            a += 1
        else:
            held[b] = x
            b += 1
            if arr[x] > until and arr[x] < wake:
                wake = arr[x]
    return out_rows, out_rel, held, wake, n - na


@njit(cache=True)
def broadcast_outcome(
    u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, cw, slot_s, frames_now
):  # pragma: no cover
    """Receptions of one batch of broadcasts from its uniforms; ``frames_now`` counts the frames, in place.

    ``u`` holds, for ``nm`` messages and ``k`` candidate pairs, ``[0, nm)``
    the collision of each frame, ``[nm, 2 nm)`` its backoff, then per pair
    the fading and the hidden-terminal trial. ``mi``, ``ri``: message and
    receiver row of each pair; ``q``, ``hid``: its reception and
    hidden-terminal probabilities; ``p_tx``, ``wait``, ``stretch``, ``air``:
    per message, its sender's collision probability, first wait (s), backoff
    stretch and its airtime (s); ``cw``: CWmin + 1.

    Returns ``(message row, receiver row, s of reception)`` of each pair
    received, the frames that collided and the messages heard by at least
    one node.
    """
    nm = at.size
    k = mi.size
    clash = np.empty(nm, np.bool_)
    delay = np.empty(nm)
    nclash = 0
    for x in range(nm):
        clash[x] = u[x] < p_tx[x]
        if clash[x]:
            nclash += 1
        delay[x] = wait[x] + np.floor(u[nm + x] * cw) * slot_s * stretch[x] + air[x]
        frames_now[s_idx[x]] += 1.0
    rows = np.empty(k, np.int64)
    rcv = np.empty(k, np.int64)
    recv = np.empty(k)
    heard = np.zeros(nm, np.bool_)
    m = 0
    for y in range(k):
        x = mi[y]
        if (u[2 * nm + y] < q[y]) and not clash[x] and not (u[2 * nm + k + y] < hid[y]):
            rows[m] = x
            rcv[m] = ri[y]
            recv[m] = at[x] + delay[x]
            heard[x] = True
            m += 1
    nheard = 0
    for x in range(nm):
        if heard[x]:
            nheard += 1
    return rows[:m], rcv[:m], recv[:m], nclash, nheard


@njit(cache=True)
def send_rows(
    conn, src, size, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base
):  # pragma: no cover
    """The TCP messages of one hand-over that can be sent: checks, addressee and sequence numbers.

    A row is sent when its size fits one segment and its connection exists,
    is open and has its sender at one end. Returns ``(rows, dst, cd, seq,
    bytes sent by vehicles, oversize rows, unusable rows)``; ``cd`` is the
    connection-direction (``2 conn + 1`` from the connection's destination
    end), ``seq`` numbered per connection-direction in row order from
    ``next_seq``, which is advanced in place.
    """
    n = conn.size
    rows = np.empty(n, np.int64)
    dst = np.empty(n, np.int64)
    cd = np.empty(n, np.int64)
    seq = np.empty(n, np.int64)
    vb = 0
    oversize = 0
    unusable = 0
    m = 0
    for x in range(n):
        s = src[x]
        if s >= vehicle_base:
            vb += size[x]
        if size[x] < 0 or size[x] > max_payload:
            oversize += 1
            continue
        c = conn[x]
        if c < 0 or c >= n_conns or c_state[c] != open_state or (c_src[c] != s and c_dst[c] != s):
            unusable += 1
            continue
        back = 1 if s == c_dst[c] else 0
        rows[m] = x
        dst[m] = c_src[c] if back else c_dst[c]
        k = 2 * c + back
        cd[m] = k
        seq[m] = np.int64(next_seq[k])
        next_seq[k] += 1.0
        m += 1
    return rows[:m], dst[:m], cd[:m], seq[:m], vb, oversize, unusable


@njit(cache=True)
def index(sorted_ids, ids):  # pragma: no cover - compiled
    """``(present, row)`` of each of ``ids`` in ``sorted_ids``: ``np.searchsorted`` clipped to the last row."""
    n = sorted_ids.size
    ok = np.zeros(ids.size, np.bool_)
    rows = np.zeros(ids.size, np.int64)
    if n == 0:
        return ok, rows
    for x in range(ids.size):
        v = ids[x]
        lo = lower_bound(sorted_ids, v)
        if lo > n - 1:
            lo = n - 1
        rows[x] = lo
        ok[x] = sorted_ids[lo] == v
    return ok, rows


@njit(cache=True)
def handover_split(sent, t):  # pragma: no cover - compiled
    """Rows of a batch given at ``t`` (s) with a nan ``sent``, and rows handed over later (``sent > t``)."""
    nan = 0
    later = 0
    for x in range(sent.size):
        s = sent[x]
        if s != s:
            nan += 1
        elif s > t:
            later += 1
    return nan, later


@njit(cache=True)
def apply_events(conn, kind, t, state, established, failed, opening, open_state, closed):  # pragma: no cover
    """Connection events due: the table's states updated in place, and the rows handed to the application.

    An ESTABLISHED event opens a connection still OPENING (it is dropped
    otherwise: the connection failed or was closed meanwhile); a FAILED one
    closes it. All tests read the states from before the batch, as the numpy
    formulation does. Returns the rows kept, sorted by time (stable), and
    the counts of connections established and failed.
    """
    n = conn.size
    live = np.empty(n, np.bool_)
    for x in range(n):
        live[x] = kind[x] == established and state[conn[x]] == opening
    n_est = 0
    n_failed = 0
    for x in range(n):
        if live[x]:
            state[conn[x]] = open_state
            n_est += 1
    for x in range(n):
        if kind[x] == failed:
            state[conn[x]] = closed
            n_failed += 1
    keep = np.empty(n, np.int64)
    m = 0
    for x in range(n):
        if kind[x] != established or live[x]:
            keep[m] = x
            m += 1
    keep = keep[:m]
    tk = np.empty(m)
    for y in range(m):
        tk[y] = t[keep[y]]
    return keep[np.argsort(tk, kind="mergesort")], n_est, n_failed


@njit(cache=True)
def segments_outcome(
    ok, rd, ad, ra, aa, arrived, at, tries, cd, srtt, rttvar, initial_rto, min_rto, max_rto
):  # pragma: no cover
    """Outcome of one TCP transmission of each segment: RFC 6298 RTT samples applied to ``srtt``, ``rttvar`` in place.

    ``ok``: the segment's two ends were present and its connection alive;
    ``rd``, ``ad`` (``ra``, ``aa``): per segment sent, whether its data frame
    (its TCP ACK) reached the peer and when (s after ``at``). The TCP ACK
    counts only if the data arrived. Returns the segments that arrived for
    the first time and their arrival times (s) with the earliest of them,
    the segments to retransmit with their RTO before backoff (s), the
    segments' arrived flags after this transmission, and how many were not
    sent. RTT samples come only from segments sent once (Karn's rule); the
    samples of one batch read the estimates from before it, as the numpy
    formulation does.
    """
    n = ok.size
    data = np.zeros(n, np.bool_)
    acked = np.zeros(n, np.bool_)
    d_data = np.zeros(n)
    d_ack = np.zeros(n)
    y = 0
    n_not_ok = 0
    for x in range(n):
        if ok[x]:
            data[x] = rd[y]
            d_data[x] = ad[y]
            acked[x] = ra[y] and rd[y]
            d_ack[x] = aa[y]
            y += 1
        else:
            n_not_ok += 1
    first = np.empty(n, np.int64)
    first_arr = np.empty(n)
    first_min = np.inf
    nf = 0
    arrived_new = np.empty(n, np.bool_)
    for x in range(n):
        if data[x] and not arrived[x]:
            first[nf] = x
            v = at[x] + d_data[x]
            first_arr[nf] = v
            if v < first_min:
                first_min = v
            nf += 1
        arrived_new[x] = arrived[x] or data[x]
    # RFC 6298 (2.2)/(2.3), from the estimates before the batch, written in row order.
    s_new = np.empty(n)
    v_new = np.empty(n)
    for x in range(n):
        if acked[x] and tries[x] == 0:
            c = cd[x]
            sample = d_data[x] + d_ack[x]
            s = srtt[c]
            if s != s:
                v_new[x] = sample / 2.0
                s_new[x] = sample
            else:
                v_new[x] = 0.75 * rttvar[c] + 0.25 * abs(s - sample)
                s_new[x] = 0.875 * s + 0.125 * sample
    for x in range(n):
        if acked[x] and tries[x] == 0:
            srtt[cd[x]] = s_new[x]
            rttvar[cd[x]] = v_new[x]
    lost = np.empty(n, np.int64)
    base = np.empty(n)
    nl = 0
    for x in range(n):
        if ok[x] and not acked[x]:
            c = cd[x]
            s = srtt[c]
            if s != s:
                r = initial_rto
            else:
                kv = 4.0 * rttvar[c]
                r = s + (kv if kv > 1e-3 else 1e-3)
            if r < min_rto:
                r = min_rto
            if r > max_rto:
                r = max_rto
            lost[nl] = x
            base[nl] = r
            nl += 1
    return first[:nf], first_arr[:nf], first_min, lost[:nl], base[:nl], arrived_new, n_not_ok


@njit(cache=True)
def free_space_series(d, k, c, factor, scaled, m):  # pragma: no cover - compiled
    """``(-y, sum_{j<m} y**j / j!)`` per distance ``d`` (m), ``y = m x`` with ``x`` Friis' fading threshold.

    ``x = c (k max(d, 1e-3))**2`` (times ``factor`` if ``scaled``): the
    arithmetic of ``Statistical80211p._threshold`` and ``_reception``; the
    reception probability is ``exp(-y)`` (numpy) times the sum.
    """
    n = d.size
    neg_y = np.empty(n)
    acc = np.empty(n)
    for i in range(n):
        di = d[i]
        x = k * (di if di > 1e-3 else 1e-3)
        thr = c * x * x
        if scaled:
            thr = thr * factor
        y = m * thr
        term = 1.0
        a = 1.0
        for j in range(1, m):
            term = term * y / j
            a += term
        neg_y[i] = -y
        acc[i] = a
    return neg_y, acc


@njit(cache=True)
def count_links(s_idx, r_idx, tries, delivered, clashes, sent, frames_now):  # pragma: no cover - compiled
    """Counters of the unicast frames sent; their attempts and MAC ACKs added to ``frames_now`` in place.

    Returns ``(frames sent, attempts, acknowledged, collisions)``. The
    counts are integers, so their sums do not depend on the order.
    """
    n = 0
    nt = 0
    nd = 0
    nc = 0
    for x in range(s_idx.size):
        if not sent[x]:
            continue
        n += 1
        nt += tries[x]
        nc += clashes[x]
        frames_now[s_idx[x]] += tries[x]
        if delivered[x]:
            nd += 1
            frames_now[r_idx[x]] += 1.0
    return n, nt, nd, nc


@njit(cache=True)
def _row_of(sorted_ids, v):  # pragma: no cover - compiled
    """Row of ``v`` in ``sorted_ids`` (binary search), -1 if absent."""
    lo = lower_bound(sorted_ids, v)
    if lo < sorted_ids.size and sorted_ids[lo] == v:
        return lo
    return -1


@njit(cache=True)
def _present_pairs(ids, src, dst, keep):  # pragma: no cover - compiled
    """The pairs ``(src[x], dst[x])`` with ``keep[x]`` whose two ends are among ``ids`` (sorted).

    Returns their mask, their sender and receiver rows in ``ids`` (the first
    ``count`` entries, in order) and ``count``.
    """
    ok = np.zeros(src.size, np.bool_)
    s_rows = np.empty(src.size, np.int64)
    d_rows = np.empty(src.size, np.int64)
    count = 0
    for x in range(src.size):
        if keep[x]:
            s = _row_of(ids, src[x])
            d = _row_of(ids, dst[x])
            if s >= 0 and d >= 0:
                ok[x] = True
                s_rows[count] = s
                d_rows[count] = d
                count += 1
    return ok, s_rows, d_rows, count


@njit(cache=True)
def unicast_frames(ids, h_conn, c_src, c_dst, g_msg, g_cd, broken, u_msg, air_tcp, air_udp, t_ack):  # noqa: PLR0913  # pragma: no cover
    """The unicast frames of one flush: sender, receiver and airtime rows, kind by kind.

    Per handshake ``h_conn`` whose two ends are among the node ids ``ids``
    (sorted): a SYN and a SYN-ACK; per segment (rows ``g_msg``, connection
    directions ``g_cd``) between present nodes of a connection not
    ``broken``: its data frame and its TCP ACK; per datagram ``u_msg``
    between present nodes: one frame. The rows are ``[SYN..., SYN-ACK...,
    data..., TCP ACK..., datagram...]``; airtimes (s) from the per-size
    tables ``air_tcp``, ``air_udp`` and ``t_ack`` for the TCP ACKs, SYNs and
    SYN-ACKs. Returns the rows, the masks of the handshakes, segments and
    datagrams sent, and how many of each.
    """
    hs_ok, hs_s, hs_d, nh = _present_pairs(ids, c_src[h_conn], c_dst[h_conn], np.ones(h_conn.size, np.bool_))
    g_ok, g_s, g_d, ng = _present_pairs(ids, g_msg["src"], g_msg["dst"], np.logical_not(broken[g_cd // 2]))
    u_ok, u_s, u_d, nu = _present_pairs(ids, u_msg["src"], u_msg["dst"], np.ones(u_msg.size, np.bool_))
    n = 2 * nh + 2 * ng + nu
    s_idx = np.empty(n, np.int64)
    r_idx = np.empty(n, np.int64)
    air = np.empty(n)
    for y in range(nh):
        s_idx[y] = hs_s[y]
        r_idx[y] = hs_d[y]
        s_idx[nh + y] = hs_d[y]
        r_idx[nh + y] = hs_s[y]
        air[y] = t_ack
        air[nh + y] = t_ack
    a = 2 * nh
    y = 0
    for x in range(g_msg.size):
        if g_ok[x]:
            s_idx[a + y] = g_s[y]
            r_idx[a + y] = g_d[y]
            s_idx[a + ng + y] = g_d[y]
            r_idx[a + ng + y] = g_s[y]
            air[a + y] = air_tcp[g_msg[x]["size"]]
            air[a + ng + y] = t_ack
            y += 1
    a += 2 * ng
    y = 0
    for x in range(u_msg.size):
        if u_ok[x]:
            s_idx[a + y] = u_s[y]
            r_idx[a + y] = u_d[y]
            air[a + y] = air_udp[u_msg[x]["size"]]
            y += 1
    return s_idx, r_idx, air, hs_ok, g_ok, u_ok, nh, ng, nu


@njit(cache=True)
def handshake_outcome(conn, at, tries, ok, reached, arrival, initial_rto, max_rto, syn_retries):  # pragma: no cover
    """Outcome of one SYN + SYN-ACK exchange per handshake (the frames of :func:`unicast_frames`).

    ``ok``: the handshake's frames were sent (rows ``[0, nh)`` SYNs, ``[nh,
    2 nh)`` SYN-ACKs of ``reached``, ``arrival``, s after ``at``). Returns the
    handshakes established with their times (s), those given up with theirs
    (after ``syn_retries`` retransmissions), and the SYN retransmissions:
    connection, due time (s: the initial RTO doubled per retransmission,
    capped at ``max_rto``, as :func:`~v2i.comm.tcp.backed_off`) and attempt.
    """
    n = conn.size
    nh = 0
    for x in range(n):
        if ok[x]:
            nh += 1
    est_c = np.empty(n, np.int64)
    est_t = np.empty(n)
    fail_c = np.empty(n, np.int64)
    fail_t = np.empty(n)
    re_c = np.empty(n, np.int64)
    re_t = np.empty(n)
    re_k = np.empty(n, np.int64)
    ne = 0
    nf = 0
    nr = 0
    y = 0
    for x in range(n):
        good = False
        if ok[x]:
            good = reached[y] and reached[nh + y]
            dly = arrival[y] + arrival[nh + y]
            y += 1
        if good:
            est_c[ne] = conn[x]
            est_t[ne] = at[x] + dly
            ne += 1
            continue
        tr = tries[x]
        p = 1.0
        for _ in range(tr):
            p *= 2.0
        wait = initial_rto * p
        if wait > max_rto:
            wait = max_rto
        if tr + 1 > syn_retries:
            fail_c[nf] = conn[x]
            fail_t[nf] = at[x] + wait
            nf += 1
        else:
            re_c[nr] = conn[x]
            re_t[nr] = at[x] + wait
            re_k[nr] = tr + 1
            nr += 1
    return est_c[:ne], est_t[:ne], fail_c[:nf], fail_t[:nf], re_c[:nr], re_t[:nr], re_k[:nr]


@njit(cache=True)
def handover_rows(sent, t):  # pragma: no cover - compiled
    """Rows of a batch given at ``t`` (s) handed over now, and those handed over later with their times.

    A row is handed over at ``max(t, sent)`` (a nan ``sent``: at ``t``).
    Returns the rows now, the rows later (finite times only) and their
    hand-over times (s), and the rows with an infinite ``sent`` (dropped).
    """
    n = sent.size
    now = np.empty(n, np.int64)
    later = np.empty(n, np.int64)
    tau = np.empty(n)
    a = 0
    b = 0
    invalid = 0
    for x in range(n):
        s = sent[x]
        if not s > t:  # nan or not later
            now[a] = x
            a += 1
        elif s == np.inf:
            invalid += 1
        else:
            later[b] = x
            tau[b] = s
            b += 1
    return now[:a], later[:b], tau[:b], invalid


@njit(cache=True)
def time_order(t):  # pragma: no cover - compiled
    """The stable order of the times ``t`` (s), or an empty array when they are already non-decreasing.

    The order of ``np.argsort(t, kind="stable")`` (a stable sort's order
    is unique), computed only when some time is below the one before it.
    """
    for x in range(1, t.size):
        if t[x] < t[x - 1]:
            return np.argsort(t, kind="mergesort")
    return np.empty(0, np.int64)


@njit(cache=True)
def outside(v, hi):  # pragma: no cover - compiled
    """How many of the integers ``v`` lie outside ``[0, hi]``."""
    n = 0
    for x in range(v.size):
        if v[x] < 0 or v[x] > hi:
            n += 1
    return n


@njit(cache=True)
def release_present(cd, seq, arr, dst, size, ids, broken, next_exp, last_rel, until, vehicle_base):  # noqa: PLR0913  # pragma: no cover
    """:func:`release`, then the segments released to a node not among ``ids`` (sorted) dropped.

    ``dst``, ``size``: per pooled segment, its addressee and payload (bytes).
    Returns ``(rows, release times, held, wake, dead, absent, bytes
    released to RSUs)``: the rows and times of :func:`release` whose
    addressee is present, in its order; ``absent`` counts the others
    (released, so the connection's next expected number moves on, but
    dropped); RSUs are the ids below ``vehicle_base``.
    """
    rows, rel, held, wake, dead = release(cd, seq, arr, broken, next_exp, last_rel, until)
    keep = np.empty(rows.size, np.int64)
    m = 0
    rsu_bytes = 0
    for y in range(rows.size):
        d = dst[rows[y]]
        if _row_of(ids, d) >= 0:
            keep[m] = y
            m += 1
            if d < vehicle_base:
                rsu_bytes += size[rows[y]]
    if m == rows.size:
        return rows, rel, held, wake, dead, 0, rsu_bytes
    keep = keep[:m]
    return rows[keep], rel[keep], held, wake, dead, rows.size - m, rsu_bytes


@njit(cache=True)
def delivery_order(ids, u_dst, u_recv, t_recv):  # pragma: no cover - compiled
    """The datagrams of ``u_dst`` to nodes among ``ids`` (sorted), and the order of one instant's deliveries.

    Returns the rows of the datagrams kept (those whose addressee is
    present, in order) and the stable order by reception time (s) of those
    datagrams followed by the TCP messages of ``t_recv`` (empty when already
    in order, as :func:`time_order`).
    """
    nu = u_dst.size
    keep = np.empty(nu, np.int64)
    m = 0
    for x in range(nu):
        if _row_of(ids, u_dst[x]) >= 0:
            keep[m] = x
            m += 1
    keep = keep[:m]
    recv = np.empty(m + t_recv.size)
    for y in range(m):
        recv[y] = u_recv[keep[y]]
    for y in range(t_recv.size):
        recv[m + y] = t_recv[y]
    return keep, time_order(recv)


@njit(cache=True)
def send_segments(
    conn, src, size, at, t0, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base
):  # noqa: PLR0913  # pragma: no cover
    """:func:`send_rows`, with each segment's hand-over time and its first transmission's state.

    ``at``: s, hand-over time per row, or empty for ``t0`` (s) for every
    row. Returns ``(rows, dst, cd, seq, at of the rows, tries (0), arrived
    (False), bytes sent by vehicles, oversize rows, unusable rows)``.
    """
    rows, dst, cd, seq, vb, oversize, unusable = send_rows(
        conn, src, size, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base
    )
    m = rows.size
    at_out = np.empty(m)
    if at.size:
        for y in range(m):
            at_out[y] = at[rows[y]]
    else:
        at_out[:] = t0
    return rows, dst, cd, seq, at_out, np.zeros(m, np.int64), np.zeros(m, np.bool_), vb, oversize, unusable


@njit(cache=True)
def _span(t):  # pragma: no cover - compiled
    """Smallest and largest of the times ``t`` (s); ``(inf, -inf)`` for none."""
    lo = np.inf
    hi = -np.inf
    for x in range(t.size):
        if t[x] < lo:
            lo = t[x]
        if t[x] > hi:
            hi = t[x]
    return lo, hi


@njit(cache=True)
def handshake_settle(conn, at, tries, ok, reached, arrival, initial_rto, max_rto, syn_retries, established, failed):  # noqa: PLR0913  # pragma: no cover
    """:func:`handshake_outcome` as the rows the model queues: its connection events and SYN retransmissions.

    Returns ``(event connections, event kinds (int8: ``established`` for
    the handshakes established, then ``failed`` for those given up), event
    times (s), their smallest and largest, retransmitted connections, due
    times (s), attempts, the smallest and largest due time)``.
    """
    est_c, est_t, fail_c, fail_t, re_c, re_t, re_k = handshake_outcome(
        conn, at, tries, ok, reached, arrival, initial_rto, max_rto, syn_retries
    )
    ne, nf = est_c.size, fail_c.size
    ev_c = np.empty(ne + nf, np.int64)
    ev_k = np.empty(ne + nf, np.int8)
    ev_t = np.empty(ne + nf)
    for x in range(ne):
        ev_c[x] = est_c[x]
        ev_k[x] = established
        ev_t[x] = est_t[x]
    for x in range(nf):
        ev_c[ne + x] = fail_c[x]
        ev_k[ne + x] = failed
        ev_t[ne + x] = fail_t[x]
    ev_lo, ev_hi = _span(ev_t)
    re_lo, re_hi = _span(re_t)
    return ev_c, ev_k, ev_t, ev_lo, ev_hi, re_c, re_t, re_k, re_lo, re_hi


@njit(cache=True)
def segments_settle(
    ok, rd, ad, ra, aa, arrived, at, tries, cd, seq, srtt, rttvar, initial_rto, min_rto, max_rto, max_retx, n_conns
):  # noqa: PLR0913  # pragma: no cover
    """:func:`segments_outcome` as the rows the model queues: in-order pool, retransmissions, broken connections.

    A segment lost is retransmitted after its RTO doubled per earlier
    retransmission and capped at ``max_rto`` (:func:`~v2i.comm.tcp.backed_off`;
    the doubling is exact); one past ``max_retx`` retransmissions breaks its
    connection instead, at the time it would have been due.

    Returns ``(rows arrived for the first time, their arrival times (s) with
    the smallest and largest, their connection-directions and sequence
    numbers; rows retransmitted, their connection-directions, sequence
    numbers, due times (s), attempts, arrived flags, smallest and largest due
    time; connections broken (sorted), the time they break (s); segments not
    sent)``.
    """
    first, arr, first_min, lost, base, arrived_new, not_ok = segments_outcome(
        ok, rd, ad, ra, aa, arrived, at, tries, cd, srtt, rttvar, initial_rto, min_rto, max_rto
    )
    nf = first.size
    f_cd = np.empty(nf, np.int64)
    f_seq = np.empty(nf, np.int64)
    for y in range(nf):
        f_cd[y] = cd[first[y]]
        f_seq[y] = seq[first[y]]
    arr_lo, arr_hi = _span(arr)
    nl = lost.size
    r_rows = np.empty(nl, np.int64)
    r_cd = np.empty(nl, np.int64)
    r_seq = np.empty(nl, np.int64)
    r_due = np.empty(nl)
    r_k = np.empty(nl, np.int64)
    r_arr = np.empty(nl, np.bool_)
    gone = np.zeros(n_conns, np.bool_)
    n_gone = 0
    t_break = np.inf
    m = 0
    for y in range(nl):
        x = lost[y]
        k = tries[x]
        p = 1.0
        for _ in range(k):
            p *= 2.0
        wait = base[y] * p
        if wait > max_rto:
            wait = max_rto
        due = at[x] + wait
        if k + 1 > max_retx:
            c = cd[x] // 2
            if not gone[c]:
                gone[c] = True
                n_gone += 1
            if due < t_break:
                t_break = due
            continue
        r_rows[m] = x
        r_cd[m] = cd[x]
        r_seq[m] = seq[x]
        r_due[m] = due
        r_k[m] = k + 1
        r_arr[m] = arrived_new[x]
        m += 1
    broken = np.empty(n_gone, np.int64)
    b = 0
    if n_gone:
        for c in range(n_conns):
            if gone[c]:
                broken[b] = c
                b += 1
    r_due = r_due[:m]
    due_lo, due_hi = _span(r_due)
    return (
        first,
        arr,
        arr_lo,
        arr_hi,
        f_cd,
        f_seq,
        r_rows[:m],
        r_cd[:m],
        r_seq[:m],
        r_due,
        r_k[:m],
        r_arr[:m],
        due_lo,
        due_hi,
        broken,
        t_break,
        not_ok,
    )


@njit(cache=True)
def live_rows(conn, due, broken, state, opening):  # pragma: no cover - compiled
    """Rows of retransmissions due whose connection ``conn`` is not ``broken`` (and, if ``opening`` >= 0, is in that state).

    Returns the rows (in order) and their earliest ``due`` time (s; inf: none).
    """
    rows = np.empty(conn.size, np.int64)
    lo = np.inf
    m = 0
    for x in range(conn.size):
        c = conn[x]
        if broken[c] or (opening >= 0 and state[c] != opening):
            continue
        rows[m] = x
        m += 1
        if due[x] < lo:
            lo = due[x]
    return rows[:m], lo


@njit(cache=True)
def broadcast_rows(u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, cw, slot_s, frames_now, ids):  # noqa: PLR0913  # pragma: no cover
    """:func:`broadcast_outcome`, with the receivers' ids (of the node rows ``ids``) and the span of the reception times.

    Returns ``(message row, receiver id, s of reception)`` per reception,
    the earliest and latest reception (s), the frames that collided and the
    messages heard by at least one node.
    """
    rows, rcv, recv, nclash, nheard = broadcast_outcome(
        u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, cw, slot_s, frames_now
    )
    dst = np.empty(rcv.size, np.int64)
    for y in range(rcv.size):
        dst[y] = ids[rcv[y]]
    lo, hi = _span(recv)
    return rows, dst, recv, lo, hi, nclash, nheard


@njit(cache=True)
def present_rows(sorted_ids, ids):  # pragma: no cover - compiled
    """``(rows of ids present in sorted_ids, their node rows, how many are absent)``; every row is kept when all are present."""
    rows = np.empty(ids.size, np.int64)
    node = np.empty(ids.size, np.int64)
    m = 0
    for x in range(ids.size):
        r = _row_of(sorted_ids, ids[x])
        if r >= 0:
            rows[m] = x
            node[m] = r
            m += 1
    return rows[:m], node[:m], ids.size - m


@njit(cache=True)
def event_rows(conn, kind, t, state, established, failed, opening, open_state, closed, c_src, c_dst, out):  # noqa: PLR0913  # pragma: no cover
    """:func:`apply_events`, writing the events handed to the application into ``out`` (:data:`~v2i.comm.base.EVENT_DTYPE`, zeroed, at least ``conn.size`` rows).

    Returns ``(rows of out written, connections established, connections
    failed)``; each event gets its connection's two ends from ``c_src``,
    ``c_dst``.
    """
    rows, n_est, n_failed = apply_events(conn, kind, t, state, established, failed, opening, open_state, closed)
    for y in range(rows.size):
        x = rows[y]
        c = conn[x]
        out[y]["conn"] = c
        out[y]["event"] = kind[x]
        out[y]["t"] = t[x]
        out[y]["src"] = c_src[c]
        out[y]["dst"] = c_dst[c]
    return rows.size, n_est, n_failed


# -- segments as record rows (a message array and a SEGMENT_DTYPE array per batch) ----------------------
# Each kernel below is the kernels above followed by the ``take`` of the rows they select, done in
# the same loop: a record is copied whole (``out[y] = msgs[x]``: the same bytes as ``ndarray.take``),
# so one array comes back where the columns and a numpy ``take`` per column did.


@njit(cache=True)
def _segment_rows(msgs, rows, cd, seq, at, tries, arrived):  # pragma: no cover - compiled
    """``msgs.take(rows)`` and the SEGMENT_DTYPE rows ``(cd, seq, at, tries, arrived)`` (one value per row)."""
    m = rows.size
    out = np.empty(m, MESSAGE_DTYPE)
    meta = np.empty(m, SEGMENT_DTYPE)
    for y in range(m):
        out[y] = msgs[rows[y]]
        meta[y]["cd"] = cd[y]
        meta[y]["seq"] = seq[y]
        meta[y]["at"] = at[y]
        meta[y]["tries"] = tries[y]
        meta[y]["arrived"] = arrived[y]
    return out, meta


@njit(cache=True)
def send_batch(msgs, at, t0, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base):  # noqa: PLR0913  # pragma: no cover
    """:func:`send_segments` as rows: the segments' messages (addressee set) and their SEGMENT_DTYPE rows.

    Returns ``(messages, segments, bytes sent by vehicles, oversize rows,
    unusable rows)``.
    """
    rows, dst, cd, seq, at_out, tries, arrived, vb, oversize, unusable = send_segments(
        msgs["conn"],
        msgs["src"],
        msgs["size"],
        at,
        t0,
        max_payload,
        n_conns,
        c_src,
        c_dst,
        c_state,
        open_state,
        next_seq,
        vehicle_base,
    )
    out, meta = _segment_rows(msgs, rows, cd, seq, at_out, tries, arrived)
    for y in range(rows.size):
        out[y]["dst"] = dst[y]
    return out, meta, vb, oversize, unusable


@njit(cache=True)
def segments_rows(ok, rd, ad, ra, aa, msgs, meta, srtt, rttvar, initial_rto, min_rto, max_rto, max_retx, n_conns):  # noqa: PLR0913  # pragma: no cover
    """:func:`segments_settle` of the segments ``msgs``, ``meta`` (SEGMENT_DTYPE), as rows.

    Returns ``(in-order pool messages, their rows (``at``: arrival, s), the
    smallest and largest arrival, retransmitted messages, their rows
    (``at``: due, s), the smallest and largest due time, connections broken
    (sorted), the time they break (s), segments not sent)``.
    """
    (
        first,
        arr,
        a_lo,
        a_hi,
        f_cd,
        f_seq,
        lost,
        r_cd,
        r_seq,
        r_due,
        r_k,
        r_arr,
        d_lo,
        d_hi,
        broken,
        t_break,
        not_ok,
    ) = segments_settle(
        ok,
        rd,
        ad,
        ra,
        aa,
        meta["arrived"],
        meta["at"],
        meta["tries"],
        meta["cd"],
        meta["seq"],
        srtt,
        rttvar,
        initial_rto,
        min_rto,
        max_rto,
        max_retx,
        n_conns,
    )
    p_msg, p_meta = _segment_rows(
        msgs, first, f_cd, f_seq, arr, np.zeros(first.size, np.int64), np.ones(first.size, np.bool_)
    )
    r_msg, r_meta = _segment_rows(msgs, lost, r_cd, r_seq, r_due, r_k, r_arr)
    return p_msg, p_meta, a_lo, a_hi, r_msg, r_meta, d_lo, d_hi, broken, t_break, not_ok


@njit(cache=True)
def live_segments(meta, broken):  # pragma: no cover - compiled
    """:func:`live_rows` of segment rows (SEGMENT_DTYPE): those whose connection is not ``broken``."""
    rows = np.empty(meta.size, np.int64)
    lo = np.inf
    m = 0
    for x in range(meta.size):
        if broken[meta[x]["cd"] // 2]:
            continue
        rows[m] = x
        m += 1
        due = meta[x]["at"]
        if due < lo:
            lo = due
    return rows[:m], lo


@njit(cache=True)
def release_rows(msgs, meta, ids, broken, next_exp, last_rel, until, vehicle_base):  # noqa: PLR0913  # pragma: no cover
    """:func:`release_present` of the in-order pool ``msgs``, ``meta`` (SEGMENT_DTYPE, ``at``: arrival), as rows.

    Returns ``(messages released, with their release time as ``recv``;
    their delays (s, release minus ``sent``); messages held and their rows;
    the smallest and largest arrival held; wake; dead; absent; bytes
    released to RSUs)``.
    """
    rows, rel, held, wake, dead, absent, rsu_bytes = release_present(
        meta["cd"],
        meta["seq"],
        meta["at"],
        msgs["dst"],
        msgs["size"],
        ids,
        broken,
        next_exp,
        last_rel,
        until,
        vehicle_base,
    )
    m = rows.size
    out = np.empty(m, MESSAGE_DTYPE)
    delay = np.empty(m)
    for y in range(m):
        out[y] = msgs[rows[y]]
        out[y]["recv"] = rel[y]
        delay[y] = rel[y] - out[y]["sent"]
    nh = held.size
    h_msg = np.empty(nh, MESSAGE_DTYPE)
    h_meta = np.empty(nh, SEGMENT_DTYPE)
    lo = np.inf
    hi = -np.inf
    for y in range(nh):
        h_msg[y] = msgs[held[y]]
        h_meta[y] = meta[held[y]]
        v = h_meta[y]["at"]
        if v < lo:
            lo = v
        if v > hi:
            hi = v
    return out, delay, h_msg, h_meta, lo, hi, wake, dead, absent, rsu_bytes


@njit(cache=True)
def deliveries(ids, u, tcp):  # pragma: no cover - compiled
    """One instant's deliveries: the datagrams ``u`` to nodes among ``ids`` (sorted), then the TCP messages ``tcp``, in the stable order of their ``recv``.

    The rows of :func:`delivery_order` taken from the two batches joined.
    Returns the messages and how many datagrams were dropped.
    """
    keep, order = delivery_order(ids, u["dst"], u["recv"], tcp["recv"])
    m = keep.size
    n = m + tcp.size
    out = np.empty(n, MESSAGE_DTYPE)
    if order.size == 0:
        for y in range(m):
            out[y] = u[keep[y]]
        for y in range(tcp.size):
            out[m + y] = tcp[y]
    else:
        for z in range(n):
            j = order[z]
            if j < m:
                out[z] = u[keep[j]]
            else:
                out[z] = tcp[j - m]
    return out, u.size - m


# -- handshakes and connection events as record rows ------------------------------------------------


@njit(cache=True)
def _event_records(conn, kind, t):  # pragma: no cover - compiled
    """EVENT_DTYPE rows ``(conn, kind, t)`` with both ends 0 (the pool's rows; :func:`event_records` fills the ends)."""
    out = np.empty(conn.size, EVENT_DTYPE)
    for x in range(conn.size):
        out[x]["conn"] = conn[x]
        out[x]["event"] = kind[x]
        out[x]["t"] = t[x]
        out[x]["src"] = 0
        out[x]["dst"] = 0
    return out


@njit(cache=True)
def handshake_rows(hs, ok, reached, arrival, initial_rto, max_rto, syn_retries, established, failed):  # noqa: PLR0913  # pragma: no cover
    """:func:`handshake_settle` of the handshakes ``hs`` (HANDSHAKE_DTYPE, ``due``: hand-over), as rows.

    Returns ``(connection events (EVENT_DTYPE, ends 0), their smallest and
    largest time, SYN retransmissions (HANDSHAKE_DTYPE), their smallest and
    largest due time)``.
    """
    ev_c, ev_k, ev_t, ev_lo, ev_hi, re_c, re_t, re_k, re_lo, re_hi = handshake_settle(
        hs["conn"], hs["due"], hs["tries"], ok, reached, arrival, initial_rto, max_rto, syn_retries, established, failed
    )
    re = np.empty(re_c.size, HANDSHAKE_DTYPE)
    for y in range(re_c.size):
        re[y]["conn"] = re_c[y]
        re[y]["due"] = re_t[y]
        re[y]["tries"] = re_k[y]
    return _event_records(ev_c, ev_k, ev_t), ev_lo, ev_hi, re, re_lo, re_hi


@njit(cache=True)
def live_handshakes(hs, broken, state, opening):  # pragma: no cover - compiled
    """:func:`live_rows` of handshake rows (HANDSHAKE_DTYPE): those whose connection is still ``opening``."""
    rows = np.empty(hs.size, np.int64)
    lo = np.inf
    m = 0
    for x in range(hs.size):
        c = hs[x]["conn"]
        if broken[c] or state[c] != opening:
            continue
        rows[m] = x
        m += 1
        due = hs[x]["due"]
        if due < lo:
            lo = due
    return rows[:m], lo


@njit(cache=True)
def event_records(ev, state, established, failed, opening, open_state, closed, c_src, c_dst):  # noqa: PLR0913  # pragma: no cover
    """:func:`event_rows` of pooled events ``ev`` (EVENT_DTYPE): the events handed to the application, with their ends.

    Returns ``(events, connections established, connections failed)``.
    """
    n = ev.size
    out = np.empty(n, EVENT_DTYPE)
    m, n_est, n_failed = event_rows(
        ev["conn"], ev["event"], ev["t"], state, established, failed, opening, open_state, closed, c_src, c_dst, out
    )
    return out[:m], n_est, n_failed


@njit(cache=True)
def close_rows(conns, n_conns, state, closed, closed_event, t):  # pragma: no cover - compiled
    """Close the connections ``conns`` that exist and are not closed yet (``state`` set in place).

    Every test reads the states from before the call (a connection named
    twice gives two events, as numpy's masks did). Returns their CLOSED
    events (EVENT_DTYPE, ends 0, at ``t``).
    """
    n = conns.size
    rows = np.empty(n, np.int64)
    m = 0
    for x in range(n):
        c = conns[x]
        if c >= 0 and c < n_conns and state[c] != closed:
            rows[m] = c
            m += 1
    out = np.empty(m, EVENT_DTYPE)
    for y in range(m):
        state[rows[y]] = closed
        out[y]["conn"] = rows[y]
        out[y]["event"] = closed_event
        out[y]["t"] = t
        out[y]["src"] = 0
        out[y]["dst"] = 0
    return out


@njit(cache=True)
def broadcast_messages(msgs, u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, cw, slot_s, frames_now, ids):  # noqa: PLR0913  # pragma: no cover
    """:func:`broadcast_rows` as the messages received: a copy of the row of ``msgs`` per reception, with its receiver id as ``dst`` and its time as ``recv``.

    Returns ``(messages, earliest and latest reception (s), frames that
    collided, messages heard by at least one node)``.
    """
    rows, dst, recv, lo, hi, nclash, nheard = broadcast_rows(
        u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, cw, slot_s, frames_now, ids
    )
    out = np.empty(rows.size, MESSAGE_DTYPE)
    for y in range(rows.size):
        out[y] = msgs[rows[y]]
        out[y]["dst"] = dst[y]
        out[y]["recv"] = recv[y]
    return out, lo, hi, nclash, nheard


@njit(cache=True)
def handover_batch(msgs, t):  # pragma: no cover - compiled
    """:func:`handover_rows` as rows: the messages handed over now (a nan ``sent`` set to ``t``), those later.

    Returns ``(messages now, messages later, their hand-over times (s), the
    smallest and largest of them, rows dropped for an infinite ``sent``)``.
    """
    now, later, tau, invalid = handover_rows(msgs["sent"], t)
    out = np.empty(now.size, MESSAGE_DTYPE)
    for y in range(now.size):
        out[y] = msgs[now[y]]
        s = out[y]["sent"]
        if s != s:
            out[y]["sent"] = t
    rest = np.empty(later.size, MESSAGE_DTYPE)
    for y in range(later.size):
        rest[y] = msgs[later[y]]
    lo, hi = _span(tau)
    return out, rest, tau, lo, hi, invalid


# -- the rows of a pool's part that straddles a time --------------------------------------------------


@njit(cache=True)
def _split_count(key, until):  # pragma: no cover - compiled
    m = 0
    for x in range(key.size):
        if key[x] <= until:
            m += 1
    return m


@njit(cache=True)
def split_rows(a, key, until):  # pragma: no cover - compiled
    """The rows of ``a`` whose ``key`` is at most ``until`` and the others, each in order, with the others' smallest and largest key.

    ``a.compress(key <= until)``, ``a.compress(key > until)`` and the
    bounds of ``key[key > until]`` (the same rows, copied whole).
    """
    m = _split_count(key, until)
    due = np.empty(m, a.dtype)
    rest = np.empty(key.size - m, a.dtype)
    i = 0
    j = 0
    lo = np.inf
    hi = -np.inf
    for x in range(key.size):
        k = key[x]
        if k <= until:
            due[i] = a[x]
            i += 1
        else:
            rest[j] = a[x]
            j += 1
            if k < lo:
                lo = k
            if k > hi:
                hi = k
    return due, rest, lo, hi


@njit(cache=True)
def split_rows2(a, b, key, until):  # pragma: no cover - compiled
    """:func:`split_rows` of two arrays of the same rows: ``(a due, b due, a rest, b rest, lo, hi)``."""
    m = _split_count(key, until)
    a_due = np.empty(m, a.dtype)
    b_due = np.empty(m, b.dtype)
    a_rest = np.empty(key.size - m, a.dtype)
    b_rest = np.empty(key.size - m, b.dtype)
    i = 0
    j = 0
    lo = np.inf
    hi = -np.inf
    for x in range(key.size):
        k = key[x]
        if k <= until:
            a_due[i] = a[x]
            b_due[i] = b[x]
            i += 1
        else:
            a_rest[j] = a[x]
            b_rest[j] = b[x]
            j += 1
            if k < lo:
                lo = k
            if k > hi:
                hi = k
    return a_due, b_due, a_rest, b_rest, lo, hi


@njit(cache=True)
def send_call(msgs, t, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base):  # noqa: PLR0913  # pragma: no cover
    """A ``send`` call at ``t`` (s) in one pass: :func:`handover_batch`, then :func:`send_batch` of the rows handed over now.

    Returns ``(messages, segments, rows handed over now, rows handed over
    later, their hand-over times (s), the smallest and largest of them,
    rows with an infinite ``sent``, bytes sent by vehicles, oversize rows,
    unusable rows)``.
    """
    at = np.empty(0)
    nan, later = handover_split(msgs["sent"], t)
    if nan == 0 and later == 0:  # every row handed over now: the usual case
        out, seg, vb, oversize, unusable = send_batch(
            msgs, at, t, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base
        )
        return out, seg, msgs.size, msgs[:0].copy(), at, np.inf, -np.inf, 0, vb, oversize, unusable
    now, rest, tau, lo, hi, invalid = handover_batch(msgs, t)
    out, seg, vb, oversize, unusable = send_batch(
        now, at, t, max_payload, n_conns, c_src, c_dst, c_state, open_state, next_seq, vehicle_base
    )
    return out, seg, now.size, rest, tau, lo, hi, invalid, vb, oversize, unusable


@njit(cache=True)
def unicast_settle(  # noqa: PLR0913
    s_idx, r_idx, tries, delivered, clashes, reached, arrival, nh, ng, frames_now,
    hs, hs_ok, initial_rto, max_rto, syn_retries, established, failed,
    msgs, seg, g_ok, srtt, rttvar, min_rto, max_retx, n_conns,
):  # fmt: skip  # pragma: no cover - compiled
    """The outcome of one flush's unicast frames (rows of :func:`unicast_frames`), in one pass.

    A TCP ACK counts as sent only for a data frame that reached the peer;
    then :func:`count_links`, :func:`handshake_rows` of the handshakes
    ``hs`` (``hs_ok``: those whose frames were drawn) and
    :func:`segments_rows` of the segments ``msgs``, ``seg`` (``g_ok``), in
    that order. Returns the four counts of :func:`count_links`, then what
    the other two return.
    """
    n = s_idx.size
    sent = np.ones(n, np.bool_)
    a = 2 * nh
    for y in range(ng):
        sent[a + ng + y] = reached[a + y]
    n_sent, nt, nd, ncl = count_links(s_idx, r_idx, tries, delivered, clashes, sent, frames_now)
    ev, ev_lo, ev_hi, re, re_lo, re_hi = handshake_rows(
        hs, hs_ok, reached, arrival, initial_rto, max_rto, syn_retries, established, failed
    )
    p_msg, p_seg, a_lo, a_hi, r_msg, r_seg, d_lo, d_hi, broken, t_break, not_ok = segments_rows(
        g_ok,
        reached[a : a + ng],
        arrival[a : a + ng],
        reached[a + ng : a + 2 * ng],
        arrival[a + ng : a + 2 * ng],
        msgs,
        seg,
        srtt,
        rttvar,
        initial_rto,
        min_rto,
        max_rto,
        max_retx,
        n_conns,
    )
    return (
        n_sent, nt, nd, ncl,
        ev, ev_lo, ev_hi, re, re_lo, re_hi,
        p_msg, p_seg, a_lo, a_hi, r_msg, r_seg, d_lo, d_hi, broken, t_break, not_ok,
    )  # fmt: skip


@njit(cache=True)
def deliver(  # noqa: PLR0913
    ev, u, p_msg, p_seg, release, state, established, failed, opening, open_state, closed, c_src, c_dst,
    ids, broken, next_exp, last_rel, until, vehicle_base,
):  # fmt: skip  # pragma: no cover - compiled
    """What one ``advance`` hands over, in one pass.

    The connection events ``ev`` due (:func:`event_records`), the in-order
    release of the pool ``p_msg``, ``p_seg`` when ``release``
    (:func:`release_rows`), and the datagrams ``u`` and the released
    messages in delivery order (:func:`deliveries`).

    Returns ``(events, connections established, connections failed,
    messages, datagrams dropped, then what release_rows returns but its
    messages (empty and ``wake`` inf when not ``release``), and the number of
    TCP messages released)``.
    """
    events, n_est, n_failed = event_records(ev, state, established, failed, opening, open_state, closed, c_src, c_dst)
    if release:
        out, delay, h_msg, h_seg, h_lo, h_hi, wake, dead, absent, rsu_bytes = release_rows(
            p_msg, p_seg, ids, broken, next_exp, last_rel, until, vehicle_base
        )
    else:
        out = np.empty(0, MESSAGE_DTYPE)
        delay = np.empty(0)
        h_msg = np.empty(0, MESSAGE_DTYPE)
        h_seg = np.empty(0, SEGMENT_DTYPE)
        h_lo = np.inf
        h_hi = -np.inf
        wake = np.inf
        dead = 0
        absent = 0
        rsu_bytes = 0
    if u.size == 0 and out.size == 0:
        msgs = np.empty(0, MESSAGE_DTYPE)
        lost = 0
    else:
        msgs, lost = deliveries(ids, u, out)
    return (
        events, n_est, n_failed, msgs, lost,
        delay, h_msg, h_seg, h_lo, h_hi, wake, dead, absent, rsu_bytes, out.size,
    )  # fmt: skip


@njit(cache=True)
def deliver_datagrams(ev, u, state, established, failed, opening, open_state, closed, c_src, c_dst, ids):  # noqa: PLR0913  # pragma: no cover
    """:func:`deliver` of an ``advance`` that releases nothing from the in-order pool, in one pass.

    Returns ``(events, connections established, connections failed,
    messages, datagrams dropped)``: the same rows as :func:`deliver` with
    ``release`` false, without its empty arrays of the release.
    """
    events, n_est, n_failed = event_records(ev, state, established, failed, opening, open_state, closed, c_src, c_dst)
    if u.size == 0:
        return events, n_est, n_failed, np.empty(0, MESSAGE_DTYPE), 0
    msgs, lost = deliveries(ids, u, u[:0])
    return events, n_est, n_failed, msgs, lost


@njit(cache=True)
def time_sorted(msgs, tau):  # pragma: no cover - compiled
    """The rows ``msgs`` and their times ``tau`` (s) in the stable order of ``tau``, in one pass.

    :func:`time_order` and the two ``take`` it is followed by: the rows
    themselves (not copies) when the times are already non-decreasing.
    """
    order = time_order(tau)
    n = order.size
    if n == 0:
        return msgs, tau
    out = np.empty(n, msgs.dtype)
    t = np.empty(n)
    for y in range(n):
        x = order[y]
        out[y] = msgs[x]
        t[y] = tau[x]
    return out, t
