"""The statistical model's compiled kernels give the numpy formulations' results, bit for bit.

Each reference below is the numpy code a kernel replaced, kept here to pin
the kernel to it on random inputs (ties, duplicates and edge values
included).
"""

import numpy as np
import pytest

from v2i.comm import mac, phy
from v2i.comm import statkernels as sk
from v2i.comm.base import MESSAGE_DTYPE
from v2i.comm.connections import CLOSED, OPEN, OPENING
from v2i.comm.nodes import NodePositions
from v2i.types import Event


def release_numpy(cd, seq, arr, broken, next_exp, last_rel, until):
    """The in-order release of ``Statistical80211p._release`` as numpy did it (``next_exp``, ``last_rel`` in place)."""
    dead = broken[cd // 2]
    rows = np.flatnonzero(~dead)
    cd, seq, arr = cd[rows], seq[rows], arr[rows]
    order = np.lexsort((seq, cd))
    cd, seq, arr, rows = cd[order], seq[order], arr[order], rows[order]
    start = np.concatenate([[0], np.flatnonzero(np.diff(cd)) + 1]) if cd.size else np.zeros(0, np.int64)
    counts = np.diff(np.append(start, cd.size))
    rank = np.arange(cd.size) - np.repeat(start, counts)
    contiguous = seq - next_exp[cd].astype(np.int64) == rank
    grp = np.repeat(np.arange(start.size), counts)
    rel = np.maximum(arr, np.maximum(last_rel[cd], 0.0))
    span = 1e7
    rel = np.maximum.accumulate(rel + grp * span) - grp * span
    broken_prefix = np.maximum.accumulate(np.where(contiguous, 0, 1) + grp * 2) - grp * 2
    go = (broken_prefix == 0) & (rel <= until)
    if go.any():
        np.add.at(next_exp, cd[go], 1)
        np.maximum.at(last_rel, cd[go], rel[go])
    later = arr[~go]
    later = later[later > until]
    wake = float(later.min()) if later.size else np.inf
    return rows[go], rel[go], rows[~go], wake, int(dead.sum())


@pytest.mark.parametrize("seed", range(8))
def test_release_is_the_numpy_release(seed):
    rng = np.random.default_rng(seed)
    n, n_cd = 300, 40
    cd = rng.integers(0, n_cd, n)
    seq = rng.integers(0, 12, n)
    arr = np.round(rng.uniform(0, 10, n), 1)  # ties in time
    broken = rng.random(n_cd // 2) < 0.2
    next_exp = rng.integers(0, 3, n_cd).astype(float)
    last_rel = np.where(rng.random(n_cd) < 0.5, -np.inf, rng.uniform(0, 5, n_cd))
    ne, lr = next_exp.copy(), last_rel.copy()
    want = release_numpy(cd, seq, arr, broken, ne, lr, 6.0)
    got = sk.release(cd, seq, arr, broken, next_exp, last_rel, 6.0)
    for w, g in zip(want, got):
        assert np.array_equal(w, g)
    assert np.array_equal(ne, next_exp) and np.array_equal(lr, last_rel)


def test_broadcast_outcome_is_the_numpy_draw():
    rng = np.random.default_rng(3)
    nm, n_nodes = 16, 50
    s_idx = rng.permutation(n_nodes)[:nm]
    cnt = rng.integers(0, 8, nm)
    mi = np.repeat(np.arange(nm), cnt)
    ri = rng.integers(0, n_nodes, mi.size)
    q, hid = rng.random(mi.size), rng.random(mi.size) * 0.3
    p_tx, wait, stretch = rng.random(nm) * 0.2, rng.uniform(0, 1e-4, nm), rng.uniform(1, 3, nm)
    air, at = rng.uniform(1e-4, 5e-4, nm), np.full(nm, 12.5)
    u = rng.random(2 * nm + 2 * mi.size)
    k = mi.size
    clash_tx = u[:nm] < p_tx
    ok = (u[2 * nm : 2 * nm + k] < q) & ~clash_tx[mi] & ~(u[2 * nm + k :] < hid)
    delay = wait + np.floor(u[nm : 2 * nm] * 16) * phy.SLOT_S * stretch + air
    frames = np.arange(n_nodes, dtype=float)
    want_frames = frames + np.bincount(s_idx, minlength=n_nodes)
    rows, rcv, recv, nclash, nheard = sk.broadcast_outcome(
        u, at, s_idx, mi, ri, q, hid, p_tx, wait, stretch, air, 16.0, phy.SLOT_S, frames
    )
    assert np.array_equal(rows, mi[ok]) and np.array_equal(rcv, ri[ok])
    assert np.array_equal(recv, at[mi[ok]] + delay[mi[ok]])
    assert nclash == clash_tx.sum() and nheard == np.unique(mi[ok]).size
    assert np.array_equal(frames, want_frames)


def test_send_rows_checks_and_numbers_like_numpy():
    rng = np.random.default_rng(4)
    n_conn, n = 30, 200
    c_src = rng.integers(0, 10, n_conn)
    c_dst = 10**9 + rng.integers(0, 10, n_conn)
    state = rng.choice([OPENING, OPEN, CLOSED], n_conn, p=[0.1, 0.8, 0.1]).astype(np.int8)
    conn = rng.integers(-2, n_conn + 2, n)
    ends = np.where(rng.random(n) < 0.5, c_src[np.clip(conn, 0, n_conn - 1)], c_dst[np.clip(conn, 0, n_conn - 1)])
    src = np.where(rng.random(n) < 0.9, ends, 7)
    size = rng.choice([-1, 10, 1200, 1460, 5000], n).astype(np.int32)
    nxt = rng.integers(0, 5, 2 * n_conn).astype(float)
    want_nxt = nxt.copy()
    rows, dst, cd, seq, vb, oversize, unusable = sk.send_rows(
        conn, src, size, 1460, n_conn, c_src, c_dst, state, OPEN, nxt, 10**9
    )
    ok = (size >= 0) & (size <= 1460)
    valid = (conn >= 0) & (conn < n_conn)
    c = np.where(valid, conn, 0)
    usable = ok & valid & (state[c] == OPEN) & ((c_src[c] == src) | (c_dst[c] == src))
    assert np.array_equal(rows, np.flatnonzero(usable))
    back = src[usable] == c_dst[c[usable]]
    assert np.array_equal(dst, np.where(back, c_src[c[usable]], c_dst[c[usable]]))
    assert np.array_equal(cd, 2 * c[usable] + back)
    order = np.argsort(cd, kind="stable")
    scd = cd[order]
    start = np.concatenate([[0], np.flatnonzero(np.diff(scd)) + 1])
    rank = np.arange(scd.size) - np.repeat(start, np.diff(np.append(start, scd.size)))
    want_seq = np.empty(cd.size, np.int64)
    want_seq[order] = want_nxt[scd].astype(np.int64) + rank
    np.add.at(want_nxt, cd, 1)
    assert np.array_equal(seq, want_seq) and np.array_equal(nxt, want_nxt)
    assert vb == int(size[src >= 10**9].sum()) and oversize == (~ok).sum() and unusable == (ok & ~usable).sum()


@pytest.mark.parametrize("seed", range(4))
def test_fixed_point_compiled_is_numpy(seed):
    rng = np.random.default_rng(seed)
    n = 120
    xy = rng.uniform(0, 600, (n, 2))
    from v2i.comm.statistical import pairs_within

    pairs = pairs_within(xy, 150.0)
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    rate = rng.choice([0.0, 2.0, 20.0, 400.0], n)
    p0 = rng.random(n) * 0.3 if seed % 2 else None
    kw = dict(w=16, m=6, t_busy_s=4.3e-4, attempts=7, p0=p0)
    want = mac.finite_load_fixed_point(rate, i, j, **kw)
    got = mac.finite_load_fixed_point(rate, i, j, compiled=True, **kw)
    for key in want:
        assert np.array_equal(want[key], got[key]), key


def test_index_is_searchsorted():
    ids = np.array([3, 5, 9, 10**9 + 2], np.int64)
    q = np.array([0, 3, 4, 5, 9, 10, 10**9 + 2, 10**10], np.int64)
    ok, rows = sk.index(ids, q)
    k = np.minimum(np.searchsorted(ids, q), ids.size - 1)
    assert np.array_equal(rows, k) and np.array_equal(ok, ids[k] == q)
    ok, rows = sk.index(np.zeros(0, np.int64), q)
    assert not ok.any() and not rows.any()


def test_handover_split_counts():
    sent = np.array([1.0, np.nan, 2.0, 2.5, np.inf, -np.inf])
    assert sk.handover_split(sent, 2.0) == (1, 2)


def test_apply_events_like_numpy():
    rng = np.random.default_rng(5)
    n_conn, n = 20, 60
    state = rng.choice([OPENING, OPEN, CLOSED], n_conn).astype(np.int8)
    conn = rng.integers(0, n_conn, n)  # duplicates: states are read from before the batch
    kind = rng.choice([int(Event.ESTABLISHED), int(Event.FAILED), int(Event.CLOSED)], n).astype(np.int8)
    t = np.round(rng.uniform(0, 3, n), 1)
    want_state = state.copy()
    est = kind == Event.ESTABLISHED
    live = est & (want_state[conn] == OPENING)
    want_state[conn[live]] = OPEN
    failed = kind == Event.FAILED
    want_state[conn[failed]] = CLOSED
    keep = np.flatnonzero(~est | live)
    want_rows = keep[np.argsort(t[keep], kind="stable")]
    rows, n_est, n_failed = sk.apply_events(
        conn, kind, t, state, int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED
    )
    assert np.array_equal(rows, want_rows) and np.array_equal(state, want_state)
    assert n_est == live.sum() and n_failed == failed.sum()


@pytest.mark.parametrize("seed", range(4))
def test_compiled_within_is_the_matrix(seed):
    rng = np.random.default_rng(seed)
    xy = np.round(rng.uniform(0, 500, (300, 2)) / 50.0) * 50.0  # pairs exactly r apart, coincident nodes
    nodes = NodePositions(np.arange(16), xy[:16])
    nodes.update(10**9 + np.arange(284), xy[16:])
    rows = rng.permutation(nodes.ids.size)[:16]
    for r in (50.0, 100.0, 141.4213562373095):
        want = nodes.within(rows, r)
        got = nodes.within(rows, r, compiled=True)
        for w, g in zip(want, got):
            assert np.array_equal(w, g)


def test_messages_dtype_fields_the_kernels_read():
    m = np.zeros(3, MESSAGE_DTYPE)
    ok, _ = sk.index(np.array([0, 1], np.int64), m["src"])  # a strided field view
    assert ok.all()


@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_free_space_series_is_the_numpy_reception(m):
    rng = np.random.default_rng(m)
    d = np.concatenate([[0.0, 1e-3, 5e-4], rng.uniform(0, 2000, 500)])
    k, c = 4.0 * np.pi / 0.0508, 10.0 ** ((-85.0 - 20.0) / 10.0)
    for shift in (0.0, 3.0):
        x = k * np.maximum(d, 1e-3)
        thr = c * x * x
        if shift:
            thr = thr * 10.0 ** (shift / 10.0)
        y = m * thr
        term, acc = np.ones_like(y), np.ones_like(y)
        for j in range(1, m):
            term = term * y / j
            acc += term
        neg_y, a = sk.free_space_series(d, k, c, 10.0 ** (shift / 10.0) if shift else 1.0, bool(shift), m)
        assert np.array_equal(np.exp(neg_y) * a, np.exp(-y) * acc)


def unicast_frames_numpy(ids, h_conn, c_src, c_dst, g_msg, g_cd, broken, u_msg, air_tcp, air_udp, t_ack):
    """The frames of one flush as ``Statistical80211p`` built them with numpy (handshakes, segments, datagrams)."""
    hs_ok, hs_s = sk.index(ids, c_src[h_conn])
    d_ok, hs_d = sk.index(ids, c_dst[h_conn])
    hs_ok &= d_ok
    hs_s, hs_d = hs_s[hs_ok], hs_d[hs_ok]
    g_ok, g_s = sk.index(ids, g_msg["src"])
    d_ok, g_d = sk.index(ids, g_msg["dst"])
    g_ok &= d_ok & ~broken[g_cd // 2]
    so, do = g_s[g_ok], g_d[g_ok]
    u_ok, u_s = sk.index(ids, u_msg["src"])
    d_ok, u_d = sk.index(ids, u_msg["dst"])
    u_ok &= d_ok
    s = np.concatenate([hs_s, hs_d, so, do, u_s[u_ok]])
    r = np.concatenate([hs_d, hs_s, do, so, u_d[u_ok]])
    air = np.concatenate(
        [
            np.full(2 * hs_s.size, t_ack),
            air_tcp[g_msg["size"][g_ok]],
            np.full(so.size, t_ack),
            air_udp[u_msg["size"][u_ok]],
        ]
    )
    return s, r, air, hs_ok, g_ok, u_ok, hs_s.size, so.size, int(u_ok.sum())


@pytest.mark.parametrize("seed", range(6))
def test_unicast_frames_are_the_numpy_batch(seed):
    rng = np.random.default_rng(seed)
    ids = np.unique(rng.choice(np.arange(40), 25, replace=False))
    nc = 30
    c_src, c_dst = rng.integers(0, 45, nc), rng.integers(0, 45, nc)
    broken = rng.random(nc) < 0.2
    h_conn = rng.integers(0, nc, rng.integers(0, 12))
    g_msg = np.zeros(rng.integers(0, 40), MESSAGE_DTYPE)
    g_msg["src"], g_msg["dst"] = rng.integers(0, 45, g_msg.size), rng.integers(0, 45, g_msg.size)
    g_msg["size"] = rng.integers(0, 11, g_msg.size)
    g_cd = rng.integers(0, 2 * nc, g_msg.size)
    u_msg = np.zeros(rng.integers(0, 10), MESSAGE_DTYPE)
    u_msg["src"], u_msg["dst"] = rng.integers(0, 45, u_msg.size), rng.integers(0, 45, u_msg.size)
    u_msg["size"] = rng.integers(0, 11, u_msg.size)
    air_tcp, air_udp = rng.uniform(1e-4, 1e-3, 11), rng.uniform(1e-4, 1e-3, 11)
    args = (ids, h_conn, c_src, c_dst, g_msg, g_cd, broken, u_msg, air_tcp, air_udp, 5e-5)
    for w, g in zip(unicast_frames_numpy(*args), sk.unicast_frames(*args)):
        if isinstance(w, int):
            assert w == g
        else:
            assert w.dtype == g.dtype and np.array_equal(w, g)


def handshake_outcome_numpy(conns, at, tries, ok, reached, arrival, initial_rto, max_rto, syn_retries):
    """``Statistical80211p._handshake_done`` as numpy did it: established, given up, retransmitted."""
    nh = int(ok.sum())
    good = np.zeros(conns.size, bool)
    delay = np.zeros(conns.size)
    good[ok] = reached[:nh] & reached[nh : 2 * nh]
    delay[ok] = arrival[:nh] + arrival[nh : 2 * nh]
    again = ~good
    c, a, tr = conns[again], at[again], tries[again]
    wait = np.minimum(np.full(tr.size, initial_rto) * 2.0 ** np.asarray(tr), max_rto)
    give_up = tr + 1 > syn_retries
    stay = ~give_up
    return (
        conns[good],
        at[good] + delay[good],
        c[give_up],
        a[give_up] + wait[give_up],
        c[stay],
        a[stay] + wait[stay],
        tr[stay] + 1,
    )


@pytest.mark.parametrize("seed", range(6))
def test_handshake_outcome_is_the_numpy_outcome(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 30))
    conns = rng.integers(0, 100, n)
    at, tries = rng.uniform(0, 900, n), rng.integers(0, 7, n)
    ok = rng.random(n) < 0.7
    nh = int(ok.sum())
    reached = rng.random(2 * nh + 5) < 0.8  # frames of other kinds follow the handshakes'
    arrival = rng.uniform(1e-4, 5e-3, 2 * nh + 5)
    args = (conns, at, tries, ok, reached, arrival, 1.0, 60.0, 5)
    for w, g in zip(handshake_outcome_numpy(*args), sk.handshake_outcome(*args)):
        assert w.dtype == g.dtype and np.array_equal(w, g)


def test_handover_rows_is_the_split():
    from v2i.comm.pending import split

    sent = np.array([np.nan, 1.0, 3.0, np.inf, 2.0, 2.5, -np.inf, np.nan])
    msgs = np.zeros(sent.size, MESSAGE_DTYPE)
    msgs["sent"], msgs["src"] = sent, np.arange(sent.size)
    now_rows, later_rows, tau, invalid = sk.handover_rows(sent, 2.0)
    now, later, want_tau, want_invalid = split(msgs, 2.0)
    assert now["src"].tolist() == now_rows.tolist() and later["src"].tolist() == later_rows.tolist()
    assert np.array_equal(tau, want_tau) and invalid == want_invalid == 1


def test_time_order_is_the_stable_argsort():
    rng = np.random.default_rng(7)
    t = np.round(rng.uniform(0, 2, 200), 1)  # ties
    assert np.array_equal(sk.time_order(t), np.argsort(t, kind="stable"))
    assert sk.time_order(np.sort(t)).size == 0 and sk.time_order(np.zeros(0)).size == 0
    assert sk.time_order(np.array([1.0, np.inf, np.inf])).size == 0
    m = np.zeros(5, MESSAGE_DTYPE)
    m["recv"] = [3.0, 1.0, 2.0, 1.0, 0.5]
    assert np.array_equal(sk.time_order(m["recv"]), np.argsort(m["recv"], kind="stable"))  # a strided field


def test_outside_counts():
    assert sk.outside(np.array([-1, 0, 5, 6, 1460], np.int32), 5) == 3


def test_release_present_is_release_then_the_addressee_check():
    rng = np.random.default_rng(8)
    n, n_cd = 200, 30
    cd, seq = rng.integers(0, n_cd, n), rng.integers(0, 8, n)
    arr = np.round(rng.uniform(0, 10, n), 1)
    broken = rng.random(n_cd // 2) < 0.2
    next_exp = rng.integers(0, 3, n_cd).astype(float)
    last_rel = np.where(rng.random(n_cd) < 0.5, -np.inf, rng.uniform(0, 5, n_cd))
    ids = np.array([1, 2, 3, 10**9, 10**9 + 1], np.int64)
    dst = rng.choice([1, 2, 4, 10**9, 10**9 + 7], n)
    size = rng.integers(0, 1400, n).astype(np.int32)
    ne, lr = next_exp.copy(), last_rel.copy()
    rows, rel, held, wake, dead = sk.release(cd, seq, arr, broken, ne, lr, 6.0)
    ok, _ = sk.index(ids, dst[rows])
    got = sk.release_present(cd, seq, arr, dst, size, ids, broken, next_exp, last_rel, 6.0, 10**9)
    assert np.array_equal(got[0], rows[ok]) and np.array_equal(got[1], rel[ok]) and np.array_equal(got[2], held)
    assert got[3:6] == (wake, dead, int((~ok).sum())) and got[6] == int(size[rows[ok]][dst[rows[ok]] < 10**9].sum())
    assert np.array_equal(ne, next_exp) and np.array_equal(lr, last_rel)


def test_delivery_order_is_the_joined_sort():
    rng = np.random.default_rng(9)
    ids = np.array([1, 2, 3], np.int64)
    u_dst, u_recv = rng.integers(0, 5, 40), np.round(rng.uniform(0, 1, 40), 1)
    t_recv = np.round(rng.uniform(0, 1, 25), 1)
    keep, order = sk.delivery_order(ids, u_dst, u_recv, t_recv)
    ok, _ = sk.index(ids, u_dst)
    assert np.array_equal(keep, np.flatnonzero(ok))
    assert np.array_equal(order, np.argsort(np.concatenate([u_recv[ok], t_recv]), kind="stable"))
    keep, order = sk.delivery_order(ids, np.array([1, 3]), np.array([0.1, 0.2]), np.array([0.3]))
    assert keep.tolist() == [0, 1] and order.size == 0


def test_send_segments_is_send_rows_with_times():
    rng = np.random.default_rng(10)
    n_conn, n = 10, 50
    c_src, c_dst = rng.integers(0, 5, n_conn), 10**9 + rng.integers(0, 5, n_conn)
    state = np.full(n_conn, OPEN, np.int8)
    conn = rng.integers(0, n_conn, n)
    src = np.where(rng.random(n) < 0.5, c_src[conn], c_dst[conn])
    size = rng.choice([10, 5000], n).astype(np.int32)
    at = np.sort(rng.uniform(0, 1, n))
    args = (1460, n_conn, c_src, c_dst, state, OPEN)
    nxt0 = np.zeros(2 * n_conn)
    want = sk.send_rows(conn, src, size, *args, nxt0, 10**9)
    for a, t0, want_at in ((at, np.nan, at[want[0]]), (np.zeros(0), 4.5, np.full(want[0].size, 4.5))):
        nxt = np.zeros(2 * n_conn)
        got = sk.send_segments(conn, src, size, a, t0, *args, nxt, 10**9)
        assert all(np.array_equal(w, g) for w, g in zip(want[:4], got[:4])) and got[7:] == want[4:]
        assert np.array_equal(got[4], want_at) and not got[5].any() and not got[6].any()
        assert got[5].dtype == np.int64 and got[6].dtype == np.bool_ and np.array_equal(nxt, nxt0)


@pytest.mark.parametrize("seed", range(4))
def test_handshake_settle_is_the_outcome_as_queued(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 30))
    conns, at, tries = rng.integers(0, 100, n), rng.uniform(0, 900, n), rng.integers(0, 7, n)
    ok = rng.random(n) < 0.7
    nh = int(ok.sum())
    reached, arrival = rng.random(2 * nh + 3) < 0.8, rng.uniform(1e-4, 5e-3, 2 * nh + 3)
    args = (conns, at, tries, ok, reached, arrival, 1.0, 60.0, 5)
    est_c, est_t, fail_c, fail_t, re_c, re_t, re_k = sk.handshake_outcome(*args)
    ev_c, ev_k, ev_t, ev_lo, ev_hi, g_c, g_t, g_k, re_lo, re_hi = sk.handshake_settle(*args, 3, 4)
    assert np.array_equal(ev_c, np.concatenate([est_c, fail_c])) and np.array_equal(
        ev_t, np.concatenate([est_t, fail_t])
    )
    assert ev_k.dtype == np.int8 and ev_k.tolist() == [3] * est_c.size + [4] * fail_c.size
    assert np.array_equal(g_c, re_c) and np.array_equal(g_t, re_t) and np.array_equal(g_k, re_k)
    if ev_t.size:
        assert (ev_lo, ev_hi) == (ev_t.min(), ev_t.max())
    if re_t.size:
        assert (re_lo, re_hi) == (re_t.min(), re_t.max())


@pytest.mark.parametrize("seed", range(4))
def test_segments_settle_is_the_numpy_retransmission(seed):
    from v2i.comm import tcp as tcpm

    rng = np.random.default_rng(seed)
    n, n_conn = 60, 12
    ok = rng.random(n) < 0.9
    k = int(ok.sum())
    rd, ra = rng.random(k) < 0.7, rng.random(k) < 0.7
    ad, aa = rng.uniform(1e-4, 5e-3, k), rng.uniform(1e-4, 5e-3, k)
    arrived = rng.random(n) < 0.2
    at, tries = np.sort(rng.uniform(0, 100, n)), rng.integers(0, 10, n)
    cd, seq = rng.integers(0, 2 * n_conn, n), rng.integers(0, 50, n)
    srtt = np.where(rng.random(2 * n_conn) < 0.5, np.nan, rng.uniform(0.001, 0.5, 2 * n_conn))
    rttvar = rng.uniform(0, 0.1, 2 * n_conn)
    tp = tcpm.TcpParams()
    lims = (float(tp.initial_rto_s), float(tp.min_rto_s), float(tp.max_rto_s))
    s1, v1, s2, v2 = srtt.copy(), rttvar.copy(), srtt.copy(), rttvar.copy()
    first, arr, first_min, lost, base, arr_new, not_ok = sk.segments_outcome(
        ok, rd, ad, ra, aa, arrived, at, tries, cd, s1, v1, *lims
    )
    got = sk.segments_settle(
        ok, rd, ad, ra, aa, arrived, at, tries, cd, seq, s2, v2, *lims, int(tp.max_retransmissions), n_conn
    )
    # The numpy steps the kernel replaced (Statistical80211p._segments_done).
    due = at[lost] + tcpm.backed_off(base, tries[lost], tp)
    nxt = tries[lost] + 1
    give_up = nxt > tp.max_retransmissions
    keep = lost[~give_up]
    want = (first, arr, cd[first], seq[first], keep, cd[keep], seq[keep], due[~give_up], nxt[~give_up], arr_new[keep])
    for w, g in zip(want, (*got[:2], *got[4:12])):
        assert w.dtype == g.dtype and np.array_equal(w, g)
    assert got[2] == (arr.min() if arr.size else np.inf) and got[3] == (arr.max() if arr.size else -np.inf)
    broken = np.zeros(n_conn, bool)
    broken[cd[lost[give_up]] // 2] = True
    assert np.array_equal(got[14], np.flatnonzero(broken)) and got[16] == not_ok
    assert got[15] == (due[give_up].min() if give_up.any() else np.inf)
    assert np.array_equal(s1, s2, equal_nan=True) and np.array_equal(v1, v2)


def test_live_rows():
    conn = np.array([0, 1, 2, 3, 1])
    due = np.array([5.0, 4.0, 3.0, 2.0, 1.0])
    broken = np.array([False, False, True, False])
    state = np.array([OPENING, OPEN, OPENING, OPENING], np.int8)
    rows, lo = sk.live_rows(conn, due, broken, state, OPENING)
    assert rows.tolist() == [0, 3] and lo == 2.0
    rows, lo = sk.live_rows(conn, due, broken, state, -1)
    assert rows.tolist() == [0, 1, 3, 4] and lo == 1.0
    assert sk.live_rows(conn[:0], due[:0], broken, state, -1)[1] == np.inf


def _broadcast_inputs(rng):
    """A batch of 8 broadcasts among 20 nodes, 3 candidate receivers each: what broadcast_rows draws from."""
    nm, n_nodes = 8, 20
    ids = np.sort(rng.choice(10**6, n_nodes, replace=False)).astype(np.int64)
    s_idx = rng.permutation(n_nodes)[:nm]
    mi = np.repeat(np.arange(nm), 3)
    ri = rng.integers(0, n_nodes, mi.size)
    q, hid = rng.random(mi.size), rng.random(mi.size) * 0.3
    per = (rng.random(nm) * 0.2, rng.uniform(0, 1e-4, nm), rng.uniform(1, 3, nm), rng.uniform(1e-4, 5e-4, nm))
    u, at = rng.random(2 * nm + 2 * mi.size), rng.uniform(0, 1, nm)
    return nm, n_nodes, ids, s_idx, mi, ri, q, hid, per, u, at


def test_broadcast_rows_and_present_rows():
    rng = np.random.default_rng(11)
    nm, n_nodes, ids, s_idx, mi, ri, q, hid, per, u, at = _broadcast_inputs(rng)
    f1, f2 = np.zeros(n_nodes), np.zeros(n_nodes)
    rows, rcv, recv, nclash, nheard = sk.broadcast_outcome(u, at, s_idx, mi, ri, q, hid, *per, 16.0, phy.SLOT_S, f1)
    got = sk.broadcast_rows(u, at, s_idx, mi, ri, q, hid, *per, 16.0, phy.SLOT_S, f2, ids)
    assert np.array_equal(got[0], rows) and np.array_equal(got[1], ids[rcv]) and np.array_equal(got[2], recv)
    assert got[3:] == (recv.min(), recv.max(), nclash, nheard) and np.array_equal(f1, f2)
    q_ids = np.concatenate([ids[[3, 0]], [7, ids[5] + 1], ids[[5]]])
    keep, node, absent = sk.present_rows(ids, q_ids)
    ok, k = sk.index(ids, q_ids)
    assert np.array_equal(keep, np.flatnonzero(ok)) and np.array_equal(node, k[ok]) and absent == (~ok).sum()


def test_event_rows_are_the_events_applied():
    from v2i.comm.base import EVENT_DTYPE

    rng = np.random.default_rng(12)
    n_conn, n = 15, 40
    state = rng.choice([OPENING, OPEN, CLOSED], n_conn).astype(np.int8)
    c_src, c_dst = rng.integers(0, 9, n_conn), 10**9 + rng.integers(0, 9, n_conn)
    conn = rng.integers(0, n_conn, n)
    kind = rng.choice([int(Event.ESTABLISHED), int(Event.FAILED), int(Event.CLOSED)], n).astype(np.int8)
    t = np.round(rng.uniform(0, 3, n), 1)
    codes = (int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED)
    s1, s2 = state.copy(), state.copy()
    rows, n_est, n_failed = sk.apply_events(conn, kind, t, s1, *codes)
    out = np.zeros(n, EVENT_DTYPE)
    assert sk.event_rows(conn, kind, t, s2, *codes, c_src, c_dst, out) == (rows.size, n_est, n_failed)
    want = np.zeros(rows.size, EVENT_DTYPE)
    c = conn[rows]
    want["conn"], want["event"], want["t"], want["src"], want["dst"] = c, kind[rows], t[rows], c_src[c], c_dst[c]
    assert (
        out[: rows.size].tobytes() == want.tobytes() and not any(out[rows.size :].tobytes()) and np.array_equal(s1, s2)
    )


# -- segments as record rows: each kernel against the kernel it wraps followed by numpy's take ----------


def _messages(rng, n):
    from v2i.types import messages

    m = messages(n, src=rng.integers(0, 6, n), dst=rng.integers(0, 6, n), size=rng.integers(0, 100, n))
    m["sent"] = np.round(rng.uniform(0, 5, n), 1)
    m["x"], m["value"] = rng.normal(size=n), rng.integers(-9, 9, n)
    return m


def _segments(rng, n, n_cd):
    from v2i.comm.pending import SEGMENT_DTYPE

    seg = np.zeros(n, SEGMENT_DTYPE)
    seg["cd"], seg["seq"] = rng.integers(0, n_cd, n), rng.integers(0, 8, n)
    seg["at"], seg["tries"] = np.round(rng.uniform(0, 10, n), 1), rng.integers(0, 10, n)
    seg["arrived"] = rng.random(n) < 0.2
    return seg


def test_send_batch_is_send_segments_taken():
    rng = np.random.default_rng(11)
    n_conn, n = 10, 50
    c_src, c_dst = rng.integers(0, 5, n_conn), 10**9 + rng.integers(0, 5, n_conn)
    state = np.where(rng.random(n_conn) < 0.8, OPEN, OPENING).astype(np.int8)
    msgs = _messages(rng, n)
    msgs["conn"] = rng.integers(-1, n_conn + 1, n)
    c = np.clip(msgs["conn"], 0, n_conn - 1)
    msgs["src"] = np.where(rng.random(n) < 0.5, c_src[c], c_dst[c])
    msgs["size"] = rng.choice([10, 5000], n)
    at = np.sort(rng.uniform(0, 1, n))
    args = (1460, n_conn, c_src, c_dst, state, OPEN)
    for a, t0 in ((at, np.nan), (np.zeros(0), 4.5)):
        nxt0, nxt = np.zeros(2 * n_conn), np.zeros(2 * n_conn)
        want = sk.send_segments(msgs["conn"], msgs["src"], msgs["size"], a, t0, *args, nxt0, 10**9)
        out, seg, *counts = sk.send_batch(msgs, a, t0, *args, nxt, 10**9)
        ref = msgs.take(want[0])
        ref["dst"] = want[1]
        assert out.dtype == MESSAGE_DTYPE and out.tobytes() == ref.tobytes() and tuple(counts) == want[7:]
        for name, w in zip(("cd", "seq", "at", "tries", "arrived"), want[2:7]):
            assert np.array_equal(seg[name], w)
        assert np.array_equal(nxt, nxt0)


@pytest.mark.parametrize("seed", range(4))
def test_segments_rows_is_segments_settle_taken(seed):
    from v2i.comm import tcp as tcpm

    rng = np.random.default_rng(seed)
    n, n_conn = 60, 12
    ok = rng.random(n) < 0.9
    k = int(ok.sum())
    rd, ra = rng.random(k) < 0.7, rng.random(k) < 0.7
    ad, aa = rng.uniform(1e-4, 5e-3, k), rng.uniform(1e-4, 5e-3, k)
    msgs, seg = _messages(rng, n), _segments(rng, n, 2 * n_conn)
    srtt = np.where(rng.random(2 * n_conn) < 0.5, np.nan, rng.uniform(0.001, 0.5, 2 * n_conn))
    rttvar = rng.uniform(0, 0.1, 2 * n_conn)
    tp = tcpm.TcpParams()
    lims = (float(tp.initial_rto_s), float(tp.min_rto_s), float(tp.max_rto_s), int(tp.max_retransmissions), n_conn)
    s1, v1, s2, v2 = srtt.copy(), rttvar.copy(), srtt.copy(), rttvar.copy()
    cols = (seg["arrived"], seg["at"], seg["tries"], seg["cd"], seg["seq"])
    want = sk.segments_settle(ok, rd, ad, ra, aa, *(c.copy() for c in cols), s1, v1, *lims)
    got = sk.segments_rows(ok, rd, ad, ra, aa, msgs, seg, s2, v2, *lims)
    first, arr, a_lo, a_hi, f_cd, f_seq, lost, r_cd, r_seq, r_due, r_k, r_arr = want[:12]
    assert got[0].tobytes() == msgs.take(first).tobytes() and got[4].tobytes() == msgs.take(lost).tobytes()
    for name, w in zip(("cd", "seq", "at"), (f_cd, f_seq, arr)):
        assert np.array_equal(got[1][name], w)
    for name, w in zip(("cd", "seq", "at", "tries", "arrived"), (r_cd, r_seq, r_due, r_k, r_arr)):
        assert np.array_equal(got[5][name], w)
    assert got[2:4] == (a_lo, a_hi) and got[6:8] == want[12:14]
    assert np.array_equal(got[8], want[14]) and got[9:] == want[15:]
    assert np.array_equal(s1, s2, equal_nan=True) and np.array_equal(v1, v2)


def test_live_segments_is_live_rows():
    rng = np.random.default_rng(12)
    seg = _segments(rng, 40, 20)
    broken = rng.random(10) < 0.3
    state = np.zeros(10, np.int8)
    rows, lo = sk.live_segments(seg, broken)
    want = sk.live_rows(seg["cd"] // 2, seg["at"], broken, state, -1)
    assert np.array_equal(rows, want[0]) and lo == want[1]
    assert sk.live_segments(seg[:0], broken)[1] == np.inf


@pytest.mark.parametrize("seed", range(3))
def test_release_rows_is_release_present_taken(seed):
    rng = np.random.default_rng(seed)
    n, n_cd = 120, 30
    msgs, seg = _messages(rng, n), _segments(rng, n, n_cd)
    msgs["dst"] = rng.choice([1, 2, 4, 10**9, 10**9 + 7], n)
    ids = np.array([1, 2, 3, 10**9, 10**9 + 1], np.int64)
    broken = rng.random(n_cd // 2) < 0.2
    next_exp = rng.integers(0, 3, n_cd).astype(float)
    last_rel = np.where(rng.random(n_cd) < 0.5, -np.inf, rng.uniform(0, 5, n_cd))
    ne, lr = next_exp.copy(), last_rel.copy()
    rows, rel, held, wake, dead, absent, rsu_bytes = sk.release_present(
        seg["cd"], seg["seq"], seg["at"], msgs["dst"], msgs["size"], ids, broken, ne, lr, 6.0, 10**9
    )
    got = sk.release_rows(msgs, seg, ids, broken, next_exp, last_rel, 6.0, 10**9)
    out = msgs.take(rows)
    out["recv"] = rel
    assert got[0].tobytes() == out.tobytes() and np.array_equal(got[1], rel - out["sent"])
    assert got[2].tobytes() == msgs.take(held).tobytes() and got[3].tobytes() == seg.take(held).tobytes()
    h = seg["at"][held]
    assert got[4:6] == ((h.min(), h.max()) if h.size else (np.inf, -np.inf))
    assert got[6:] == (wake, dead, absent, rsu_bytes)
    assert np.array_equal(ne, next_exp) and np.array_equal(lr, last_rel)


@pytest.mark.parametrize("seed", range(3))
def test_deliveries_is_the_joined_sort_taken(seed):
    from v2i.comm.pending import join

    rng = np.random.default_rng(seed)
    ids = np.array([1, 2, 3], np.int64)
    u, tcp = _messages(rng, 40), _messages(rng, int(rng.integers(0, 25)))
    u["recv"], tcp["recv"] = np.round(rng.uniform(0, 1, u.size), 1), np.round(rng.uniform(0, 1, tcp.size), 1)
    for uu in (u, u[:0], np.sort(u[np.isin(u["dst"], ids)], order="recv")):
        keep, order = sk.delivery_order(ids, uu["dst"], uu["recv"], tcp["recv"])
        want = join([uu.take(keep), tcp], MESSAGE_DTYPE)
        if order.size:
            want = want.take(order)
        got, lost = sk.deliveries(ids, uu, tcp)
        assert got.dtype == MESSAGE_DTYPE and got.tobytes() == want.tobytes() and lost == uu.size - keep.size


# -- handshakes, connection events and broadcasts as record rows ---------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_handshake_rows_is_handshake_settle_as_records(seed):
    from v2i.comm.base import EVENT_DTYPE
    from v2i.comm.pending import HANDSHAKE_DTYPE

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 30))
    hs = np.zeros(n, HANDSHAKE_DTYPE)
    hs["conn"], hs["due"], hs["tries"] = rng.integers(0, 100, n), rng.uniform(0, 900, n), rng.integers(0, 7, n)
    ok = rng.random(n) < 0.7
    nh = int(ok.sum())
    reached, arrival = rng.random(2 * nh + 3) < 0.8, rng.uniform(1e-4, 5e-3, 2 * nh + 3)
    rest = (ok, reached, arrival, 1.0, 60.0, 5, 3, 4)
    ev_c, ev_k, ev_t, ev_lo, ev_hi, re_c, re_t, re_k, re_lo, re_hi = sk.handshake_settle(
        hs["conn"].copy(), hs["due"].copy(), hs["tries"].copy(), *rest
    )
    ev, lo, hi, re, r_lo, r_hi = sk.handshake_rows(hs, *rest)
    want = np.zeros(ev_c.size, EVENT_DTYPE)
    want["conn"], want["event"], want["t"] = ev_c, ev_k, ev_t
    assert ev.tobytes() == want.tobytes() and (lo, hi, r_lo, r_hi) == (ev_lo, ev_hi, re_lo, re_hi)
    assert re.dtype == HANDSHAKE_DTYPE and np.array_equal(re["conn"], re_c)
    assert np.array_equal(re["due"], re_t) and np.array_equal(re["tries"], re_k)


def test_live_handshakes_is_live_rows():
    from v2i.comm.pending import HANDSHAKE_DTYPE

    hs = np.zeros(5, HANDSHAKE_DTYPE)
    hs["conn"], hs["due"] = [0, 1, 2, 3, 1], [5.0, 4.0, 3.0, 2.0, 1.0]
    broken = np.array([False, False, True, False])
    state = np.array([OPENING, OPEN, OPENING, OPENING], np.int8)
    rows, lo = sk.live_handshakes(hs, broken, state, OPENING)
    want = sk.live_rows(hs["conn"], hs["due"], broken, state, OPENING)
    assert np.array_equal(rows, want[0]) and rows.tolist() == [0, 3] and lo == want[1] == 2.0
    assert sk.live_handshakes(hs[:0], broken, state, OPENING)[1] == np.inf


def test_event_records_is_event_rows():
    from v2i.comm.base import EVENT_DTYPE

    rng = np.random.default_rng(13)
    n_conn, n = 15, 40
    state = rng.choice([OPENING, OPEN, CLOSED], n_conn).astype(np.int8)
    c_src, c_dst = rng.integers(0, 9, n_conn), 10**9 + rng.integers(0, 9, n_conn)
    ev = np.zeros(n, EVENT_DTYPE)
    ev["conn"] = rng.integers(0, n_conn, n)
    ev["event"] = rng.choice([int(Event.ESTABLISHED), int(Event.FAILED), int(Event.CLOSED)], n)
    ev["t"] = np.round(rng.uniform(0, 3, n), 1)
    codes = (int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED)
    s1, s2 = state.copy(), state.copy()
    out = np.zeros(n, EVENT_DTYPE)
    m, n_est, n_failed = sk.event_rows(ev["conn"], ev["event"], ev["t"], s1, *codes, c_src, c_dst, out)
    got, g_est, g_failed = sk.event_records(ev, s2, *codes, c_src, c_dst)
    assert got.tobytes() == out[:m].tobytes() and (g_est, g_failed) == (n_est, n_failed) and np.array_equal(s1, s2)


def test_close_rows_are_the_numpy_masks():
    rng = np.random.default_rng(14)
    n_conn = 12
    for _ in range(5):
        state = rng.choice([OPENING, OPEN, CLOSED], 20).astype(np.int8)
        conns = rng.integers(-2, n_conn + 2, 9)  # duplicates, ids out of range
        s1, s2 = state.copy(), state.copy()
        c = conns[(conns >= 0) & (conns < n_conn)]
        c = c[s1[c] != CLOSED]
        s1[c] = CLOSED
        ev = sk.close_rows(conns, n_conn, s2, CLOSED, int(Event.CLOSED), 7.5)
        assert np.array_equal(ev["conn"], c) and (ev["event"] == int(Event.CLOSED)).all() and (ev["t"] == 7.5).all()
        assert not ev["src"].any() and not ev["dst"].any() and np.array_equal(s1, s2)


def test_broadcast_messages_is_broadcast_rows_taken():
    rng = np.random.default_rng(15)
    nm, n_nodes, ids, s_idx, mi, ri, q, hid, per, u, at = _broadcast_inputs(rng)
    msgs = _messages(rng, nm)
    f1, f2 = np.zeros(n_nodes), np.zeros(n_nodes)
    rows, dst, recv, *rest = sk.broadcast_rows(u, at, s_idx, mi, ri, q, hid, *per, 16.0, phy.SLOT_S, f1, ids)
    out, *got = sk.broadcast_messages(msgs, u, at, s_idx, mi, ri, q, hid, *per, 16.0, phy.SLOT_S, f2, ids)
    want = msgs.take(rows)
    want["dst"], want["recv"] = dst, recv
    assert out.tobytes() == want.tobytes() and tuple(got) == tuple(rest) and np.array_equal(f1, f2)


@pytest.mark.parametrize("seed", range(4))
def test_split_rows_are_the_masks(seed):
    from v2i.comm.base import EVENT_DTYPE
    from v2i.comm.pending import SEGMENT_DTYPE

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 30))
    msgs, seg = _messages(rng, n), _segments(rng, n, 20)
    ev = np.zeros(n, EVENT_DTYPE)
    ev["t"] = seg["at"]
    for until in (-1.0, 3.0, 5.0, 99.0):
        key = seg["at"]
        now, later = key <= until, key > until
        bounds = (key[later].min(), key[later].max()) if later.any() else (np.inf, -np.inf)
        for a in (msgs, ev, key.copy()):
            due, rest, lo, hi = sk.split_rows(a, key, until)
            assert due.dtype == a.dtype and due.tobytes() == a.compress(now).tobytes()
            assert rest.tobytes() == a.compress(later).tobytes() and (lo, hi) == bounds
        a_due, b_due, a_rest, b_rest, lo, hi = sk.split_rows2(msgs, seg, key, until)
        assert a_due.tobytes() == msgs.compress(now).tobytes() and b_due.tobytes() == seg.compress(now).tobytes()
        assert a_rest.tobytes() == msgs.compress(later).tobytes() and b_rest.dtype == SEGMENT_DTYPE
        assert b_rest.tobytes() == seg.compress(later).tobytes() and (lo, hi) == bounds


@pytest.mark.parametrize("late", [False, True])
def test_send_call_is_handover_then_send_batch(late):
    rng = np.random.default_rng(16)
    n_conn, n = 10, 40
    c_src, c_dst = rng.integers(0, 5, n_conn), 10**9 + rng.integers(0, 5, n_conn)
    state = np.where(rng.random(n_conn) < 0.8, OPEN, OPENING).astype(np.int8)
    msgs = _messages(rng, n)
    msgs["conn"] = rng.integers(0, n_conn, n)
    msgs["src"] = np.where(rng.random(n) < 0.5, c_src[msgs["conn"]], c_dst[msgs["conn"]])
    msgs["sent"] = rng.choice([np.nan, 1.0, 2.0, 3.0, np.inf], n) if late else rng.choice([1.0, 2.0], n)
    args = (1460, n_conn, c_src, c_dst, state, OPEN)
    nxt0, nxt = np.zeros(2 * n_conn), np.zeros(2 * n_conn)
    now, later, tau, lo, hi, invalid = sk.handover_batch(msgs, 2.0)
    want = sk.send_batch(now, np.zeros(0), 2.0, *args, nxt0, 10**9)
    got = sk.send_call(msgs, 2.0, *args, nxt, 10**9)
    assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()
    assert got[2] == now.size and got[3].tobytes() == later.tobytes() and np.array_equal(got[4], tau)
    assert got[5:8] == ((lo, hi, invalid) if late else (np.inf, -np.inf, 0)) and got[8:] == want[2:]
    assert np.array_equal(nxt, nxt0) and got[3].dtype == MESSAGE_DTYPE


@pytest.mark.parametrize("seed", range(4))
def test_unicast_settle_is_the_three_steps(seed):
    from v2i.comm import tcp as tcpm
    from v2i.comm.pending import HANDSHAKE_DTYPE

    rng = np.random.default_rng(seed)
    n_conn, n_nodes = 12, 15
    hs = np.zeros(int(rng.integers(0, 6)), HANDSHAKE_DTYPE)
    hs["conn"], hs["due"], hs["tries"] = rng.integers(0, n_conn, hs.size), rng.uniform(0, 9, hs.size), 0
    hs_ok = rng.random(hs.size) < 0.8
    msgs = _messages(rng, int(rng.integers(0, 20)))
    seg = _segments(rng, msgs.size, 2 * n_conn)
    g_ok = rng.random(msgs.size) < 0.9
    nh, ng = int(hs_ok.sum()), int(g_ok.sum())
    n = 2 * nh + 2 * ng + 3  # and three datagrams
    s_idx, r_idx = rng.integers(0, n_nodes, n), rng.integers(0, n_nodes, n)
    tries, clashes = rng.integers(1, 4, n), rng.integers(0, 2, n)
    delivered, reached, arrival = rng.random(n) < 0.8, rng.random(n) < 0.85, rng.uniform(1e-4, 5e-3, n)
    srtt = np.where(rng.random(2 * n_conn) < 0.5, np.nan, rng.uniform(0.001, 0.5, 2 * n_conn))
    rttvar = rng.uniform(0, 0.1, 2 * n_conn)
    tp = tcpm.TcpParams()
    ini, lo_rto, hi_rto, retx = float(tp.initial_rto_s), float(tp.min_rto_s), float(tp.max_rto_s), 3
    f1, f2, s1, v1, s2, v2 = (
        np.zeros(n_nodes),
        np.zeros(n_nodes),
        srtt.copy(),
        rttvar.copy(),
        srtt.copy(),
        rttvar.copy(),
    )
    sent = np.ones(n, bool)
    a = 2 * nh
    sent[a + ng : a + 2 * ng] = reached[a : a + ng]
    want = (
        *sk.count_links(s_idx, r_idx, tries, delivered, clashes, sent, f1),
        *sk.handshake_rows(hs, hs_ok, reached, arrival, ini, hi_rto, 5, 3, 4),
        *sk.segments_rows(
            g_ok, reached[a : a + ng], arrival[a : a + ng], reached[a + ng : a + 2 * ng],
            arrival[a + ng : a + 2 * ng], msgs, seg, s1, v1, ini, lo_rto, hi_rto, retx, n_conn,
        ),
    )  # fmt: skip
    got = sk.unicast_settle(
        s_idx, r_idx, tries, delivered, clashes, reached, arrival, nh, ng, f2,
        hs, hs_ok, ini, hi_rto, 5, 3, 4, msgs, seg, g_ok, s2, v2, lo_rto, retx, n_conn,
    )  # fmt: skip
    assert len(got) == len(want)
    for w, g in zip(want, got):
        assert (w.tobytes() == g.tobytes() and w.dtype == g.dtype) if isinstance(w, np.ndarray) else w == g
    assert np.array_equal(f1, f2) and np.array_equal(s1, s2, equal_nan=True) and np.array_equal(v1, v2)


@pytest.mark.parametrize("seed", range(4))
def test_deliver_is_events_release_and_deliveries(seed):
    from v2i.comm.base import EVENT_DTYPE

    rng = np.random.default_rng(seed)
    n_conn, n = 15, 60
    state = rng.choice([OPENING, OPEN, CLOSED], n_conn).astype(np.int8)
    c_src, c_dst = rng.integers(0, 4, n_conn), 10**9 + rng.integers(0, 2, n_conn)
    ev = np.zeros(int(rng.integers(0, 10)), EVENT_DTYPE)
    ev["conn"], ev["event"] = rng.integers(0, n_conn, ev.size), int(Event.ESTABLISHED)
    ev["t"] = np.round(rng.uniform(0, 3, ev.size), 1)
    codes = (int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED, c_src, c_dst)
    msgs, seg = _messages(rng, n), _segments(rng, n, 2 * n_conn)
    msgs["dst"] = rng.choice([1, 2, 4, 10**9, 10**9 + 7], n)
    u = _messages(rng, int(rng.integers(0, 30)))
    u["recv"] = np.round(rng.uniform(0, 9, u.size), 1)
    ids = np.array([1, 2, 3, 10**9, 10**9 + 1], np.int64)
    broken = rng.random(n_conn) < 0.2
    next_exp = rng.integers(0, 3, 2 * n_conn).astype(float)
    last_rel = np.where(rng.random(2 * n_conn) < 0.5, -np.inf, rng.uniform(0, 5, 2 * n_conn))
    for release in (True, False):
        s1, s2, e1, e2, l1, l2 = (
            state.copy(),
            state.copy(),
            next_exp.copy(),
            next_exp.copy(),
            last_rel.copy(),
            last_rel.copy(),
        )
        events, n_est, n_failed = sk.event_records(ev, s1, *codes)
        if release:
            rel = sk.release_rows(msgs, seg, ids, broken, e1, l1, 6.0, 10**9)
        else:
            rel = (msgs[:0], np.zeros(0), msgs[:0], seg[:0], np.inf, -np.inf, np.inf, 0, 0, 0)
        out, lost = sk.deliveries(ids, u, rel[0])
        got = sk.deliver(ev, u, msgs, seg, release, s2, *codes, ids, broken, e2, l2, 6.0, 10**9)
        want = (events, n_est, n_failed, out, lost, *rel[1:], rel[0].size)
        assert len(got) == len(want)
        for w, g in zip(want, got):
            assert (w.tobytes() == g.tobytes() and w.dtype == g.dtype) if isinstance(w, np.ndarray) else w == g
        assert np.array_equal(s1, s2) and np.array_equal(e1, e2) and np.array_equal(l1, l2)
        if not release:  # the advance without a release: deliver_datagrams, the same rows and table
            s3 = state.copy()
            alone = sk.deliver_datagrams(ev, u, s3, *codes, ids)
            assert len(alone) == 5
            for w, g in zip(got[:5], alone):
                assert (w.tobytes() == g.tobytes() and w.dtype == g.dtype) if isinstance(w, np.ndarray) else w == g
            assert np.array_equal(s2, s3)
    empty = sk.deliver_datagrams(ev[:0], u[:0], state.copy(), *codes, ids)
    assert (
        empty[0].size == empty[3].size == 0 and empty[3].dtype == MESSAGE_DTYPE and empty[1:3] + empty[4:] == (0, 0, 0)
    )


@pytest.mark.parametrize("seed", range(4))
def test_time_sorted_is_time_order_taken(seed):
    rng = np.random.default_rng(seed)
    for n in (0, 1, 2, 7, 40):
        msgs = _messages(rng, n)
        tau = np.round(rng.uniform(0, 2, n), 1)  # ties: the stable order keeps their row order
        for t in (tau, np.sort(tau)):
            order = sk.time_order(t)
            want_m, want_t = (msgs.take(order), t.take(order)) if order.size else (msgs, t)
            got_m, got_t = sk.time_sorted(msgs, t)
            assert got_m.dtype == msgs.dtype and got_m.tobytes() == want_m.tobytes()
            assert got_t.tobytes() == want_t.tobytes()
