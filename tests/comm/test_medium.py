"""The medium's compiled kernels leave the per-node state the numpy formulation leaves, to the bit."""

import numpy as np
import pytest

from v2i.comm import medium as k

SENS, CS = 10.0 ** (-89 / 10), 10.0 ** (-85 / 10)  # mW


def _state(rng, cap):
    real = rng.uniform(0.0, 4 * CS, (4, cap))
    real[k.RXPOW] = rng.uniform(0.0, 10 * SENS, cap)
    flag = rng.random((3, cap)) < 0.4
    rx_lock = rng.choice([-1, -1, -1, 3, 7, k.TXING_LOCK], cap).astype(np.int64)
    return real, flag, rx_lock


def _start_numpy(nb, rx, real, flag, rx_lock, s, fid):
    """The numpy lines the kernel replaces (EventLevel80211p._tx_start)."""
    sensed, intf, rxpow = real[k.SENSED], real[k.INTF], real[k.RXPOW]
    txing, busy, has_cont = flag[k.TXING], flag[k.BUSY], flag[k.HAS_CONT]
    txing[s] = True
    rx_lock[s] = k.TXING_LOCK
    changed = []
    if not busy[s]:
        busy[s] = True
        if has_cont[s]:
            changed = [s]
    sn = sensed[nb] + rx
    sensed[nb] = sn
    intf[nb] += rx
    lock = (rx >= SENS) & (rx_lock[nb] == -1)
    cand = nb[lock]
    rc = rx[lock]
    rx_lock[cand] = fid
    rxpow[cand] = rc
    intf[cand] = sn[lock] - rc
    newly = nb[(sn >= CS) > busy[nb]]
    busy[newly] = True
    return cand, changed + newly[has_cont[newly]].tolist()


def _end_numpy(nb, rx, cand, real, flag, rx_lock, s, fid, dst, t, empty, sinr, noise, bound):
    """The numpy lines the kernel replaces (EventLevel80211p._receptions, _decoded and _release_medium)."""
    sensed, idle = real[k.SENSED], real[k.IDLE_SINCE]
    txing, busy, has_cont = flag[k.TXING], flag[k.BUSY], flag[k.HAS_CONT]
    mine = cand[rx_lock[cand] == fid]
    if dst == -2:
        rcv = mine
    else:
        rcv = np.array([dst] if dst >= 0 and rx_lock[dst] == fid else [], np.int64)
    rx_lock[mine] = -1
    sig = real[k.RXPOW][rcv]
    need = sinr * (noise + real[k.INTF][rcv])
    ok = sig >= need + bound
    open_ = (sig >= need) & ~ok
    sn = None
    if empty:
        sensed[nb] = 0.0
    else:
        sn = sensed[nb] - rx
        sensed[nb] = sn
    txing[s] = False
    rx_lock[s] = -1
    changed = []
    if busy[s] and sensed[s] < CS:
        busy[s] = False
        idle[s] = t
        if has_cont[s]:
            changed = [s]
    quiet = busy[nb] if sn is None else busy[nb] & (sn < CS)
    freed = nb[quiet > txing[nb]]
    busy[freed] = False
    idle[freed] = t
    return rcv, ok, open_, need, changed + freed[has_cont[freed]].tolist()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("empty", [False, True])
def test_frame_start_and_end_match_numpy(seed, empty):
    rng = np.random.default_rng(seed)
    cap = 300
    state = _state(rng, cap)
    ref = tuple(x.copy() for x in state)
    s = int(rng.integers(cap))
    others = np.setdiff1d(np.arange(cap), [s])
    nb = np.sort(rng.choice(others, int(rng.integers(0, 120)), replace=False)).astype(np.int64)
    rx = rng.uniform(0.0, 3 * CS, nb.size) * rng.gamma(3.0, 1 / 3.0, nb.size)
    out = np.full((2, cap + 1), -7, np.int64)
    nch = k.frame_start(nb, rx, *state, s, 11, SENS, CS, out)
    cand_ref, changed_ref = _start_numpy(nb, rx, *ref, s, 11)
    assert out[1, :nch].tolist() == changed_ref
    assert np.array_equal(nb[state[2][nb] == 11], cand_ref)  # the locks on the frame are its candidates
    for a, b in zip(state, ref):
        assert np.array_equal(a, b)
    sinr, noise = 10.0**0.5, 10.0 ** (-99 / 10)
    for dst in (-2, -1, int(cand_ref[0]) if cand_ref.size else -1, int(nb[0]) if nb.size else -1):
        st, rf = tuple(x.copy() for x in state), tuple(x.copy() for x in ref)
        for bound in (0.0, sinr * 3e-10):
            args = (s, 11, dst, 2.5)
            dec, need = np.zeros((2, cap + 1), bool), np.zeros(cap + 1)
            n, n_ok, n_open, nch = k.frame_end(nb, rx, *st, *args, CS, empty, sinr, noise, bound, out, dec, need)
            rcv, ok, open_, need_ref, changed = _end_numpy(nb, rx, cand_ref, *rf, *args, empty, sinr, noise, bound)
            assert np.array_equal(out[0, :n], rcv) and out[1, :nch].tolist() == changed
            assert np.array_equal(dec[0, :n], ok) and np.array_equal(dec[1, :n], open_)
            assert np.array_equal(need[:n], need_ref)
            assert (n_ok, n_open) == (ok.sum(), open_.sum())
            for a, b in zip(st, rf):
                assert np.array_equal(a, b)
