"""The event-level model's shared medium, compiled (numba): a frame's start and end on the per-node state.

Why compiled: every frame on the air of :class:`~v2i.comm.event.EventLevel80211p`
updates the sensed power, interference, locks and busy flags of the nodes
of its near set (10 to 300 receivers on the paper's grid) at its start and
again at its end. Written as numpy it is some fifteen fancy-indexing
operations per frame on arrays that small, each costing its call more than
its work: half of an event-level run. Each kernel here is one loop over the
near set doing, per node, the arithmetic of those numpy lines in their
order (additions, subtractions, multiplications and comparisons only), so
the state it leaves is the same to the bit (``tests/comm/test_medium.py``
compares it with the numpy formulation).

The per-node state is held in three arrays indexed by node slot:

``real`` (4, cap) float64
    rows :data:`SENSED` (mW, summed power of the frames on the air),
    :data:`INTF` (mW, near interference summed over the reception a node is
    locked on), :data:`RXPOW` (mW, power of the frame it is locked on),
    :data:`IDLE_SINCE` (s, when its medium last turned idle);
``flag`` (3, cap) bool
    rows :data:`TXING` (transmitting), :data:`BUSY` (medium sensed busy),
    :data:`HAS_CONT` (a frame waits in its MAC queue);
``rx_lock`` (cap,) int64
    the frame id a node is locked on, -1 when idle, :data:`TXING_LOCK` while
    it transmits (half duplex).
"""

from __future__ import annotations

import numpy as np
from numba import njit

SENSED, INTF, RXPOW, IDLE_SINCE = range(4)
TXING, BUSY, HAS_CONT = range(3)
TXING_LOCK = -2  # rx_lock of a node that is transmitting: it locks on nothing


@njit(cache=True)
def frame_start(nb, rx, real, flag, rx_lock, s, fid, sens_mw, cs_mw):  # pragma: no cover - compiled
    """Put frame ``fid`` of sender slot ``s`` on the air.

    Parameters
    ----------
    nb : (k,) int64 array
        Slots of the sender's near set (distinct, without ``s``).
    rx : (k,) float64 array
        mW, the frame's received power at each of them (faded).
    real, flag, rx_lock : arrays
        The per-node state (module docstring), updated in place.
    s, fid : int
        Sender slot, frame id.
    sens_mw, cs_mw : float
        mW, the sensitivity (an idle node at or above it locks on the frame)
        and the carrier-sense threshold (a node at or above it turns busy).

    Returns
    -------
    cand : (c,) int64 array
        The near nodes that locked on the frame, in near-set order.
    changed : (m,) int64 array
        The nodes that turned busy and have a frame waiting (their backoff
        freezes): the sender first, then in near-set order.
    """
    sensed = real[SENSED]
    intf = real[INTF]
    rxpow = real[RXPOW]
    busy = flag[BUSY]
    has_cont = flag[HAS_CONT]
    n = nb.size
    cand = np.empty(n, np.int64)
    changed = np.empty(n + 1, np.int64)
    nc = 0
    nch = 0
    flag[TXING, s] = True
    rx_lock[s] = TXING_LOCK
    if not busy[s]:
        busy[s] = True
        if has_cont[s]:
            changed[0] = s
            nch = 1
    for k in range(n):
        j = nb[k]
        r = rx[k]
        sn = sensed[j] + r
        sensed[j] = sn
        if r >= sens_mw and rx_lock[j] == -1:
            # A new reception: the frames already on the air in the near set are its interference.
            rx_lock[j] = fid
            rxpow[j] = r
            intf[j] = sn - r
            cand[nc] = j
            nc += 1
        else:
            intf[j] += r
        if sn >= cs_mw and not busy[j]:
            busy[j] = True
            if has_cont[j]:
                changed[nch] = j
                nch += 1
    return cand[:nc], changed[:nch]


@njit(cache=True)
def frame_end(
    nb, rx, cand, real, flag, rx_lock, s, fid, dst, t, cs_mw, empty, sinr, noise_mw, far_bound
):  # pragma: no cover - compiled
    """Take frame ``fid`` of sender slot ``s`` off the air at ``t`` (s): its receptions, then the medium.

    Parameters
    ----------
    nb, rx : arrays
        The frame's near set and received powers (mW), as given to :func:`frame_start`.
    cand : (c,) int64 array
        The nodes that locked on it (:func:`frame_start`).
    real, flag, rx_lock : arrays
        The per-node state (module docstring), updated in place.
    s, fid : int
        Sender slot, frame id.
    dst : int
        Slot of a unicast's addressee (-1: gone), or -2 for a broadcast
        (every receiver still locked decides).
    t : float
        s, the end of the frame.
    cs_mw : float
        mW, the carrier-sense threshold.
    empty : bool
        No other frame is on the air: the near set's sensed power is reset
        to 0 (clearing rounding residue) instead of subtracting the frame's.
    sinr : float
        The frame's minimum SINR (linear).
    noise_mw : float
        mW, the noise floor.
    far_bound : float
        mW, ``sinr`` times the most the far senders of the overlapping
        frames can add (0 when there are none).

    Returns
    -------
    rcv : (k,) int64 array
        The receivers that decide: for a broadcast, the candidates still
        locked on the frame (not lost to their own sending); for a unicast,
        its addressee if it is still locked on it, else none. All are unlocked.
    ok : (k,) bool array
        Decoded even if every far sender added its most.
    open_ : (k,) bool array
        Decoded on the near interference alone but not with the far bound:
        the far sum decides.
    need : (k,) float64 array
        mW, ``sinr * (noise_mw + intf)``, the power the signal must reach before the far part.
    changed : (m,) int64 array
        The nodes that turned idle and have a frame waiting (their backoff
        resumes): the sender first, then in near-set order.
    """
    sensed = real[SENSED]
    intf = real[INTF]
    rxpow = real[RXPOW]
    idle = real[IDLE_SINCE]
    txing = flag[TXING]
    busy = flag[BUSY]
    has_cont = flag[HAS_CONT]
    # Receptions: who is still locked on the frame decides (before the locks are released).
    if dst == -2:
        rcv = np.empty(cand.size, np.int64)
        m = 0
        for k in range(cand.size):
            if rx_lock[cand[k]] == fid:
                rcv[m] = cand[k]
                m += 1
        rcv = rcv[:m]
    elif dst >= 0 and rx_lock[dst] == fid:
        rcv = np.full(1, dst, np.int64)
    else:
        rcv = np.empty(0, np.int64)
    for k in range(cand.size):
        if rx_lock[cand[k]] == fid:
            rx_lock[cand[k]] = -1
    n_rcv = rcv.size
    ok = np.empty(n_rcv, np.bool_)
    open_ = np.empty(n_rcv, np.bool_)
    need = np.empty(n_rcv, np.float64)
    for k in range(n_rcv):
        j = rcv[k]
        sig = rxpow[j]
        nd = sinr * (noise_mw + intf[j])
        need[k] = nd
        ok[k] = sig >= nd + far_bound
        open_[k] = (sig >= nd) and not ok[k]
    # The medium: the frame's power off the air.
    n = nb.size
    if empty:
        for k in range(n):
            sensed[nb[k]] = 0.0
    else:
        for k in range(n):
            sensed[nb[k]] = sensed[nb[k]] - rx[k]
    txing[s] = False
    rx_lock[s] = -1
    changed = np.empty(n + 1, np.int64)
    nch = 0
    # The frame only removed power: only busy nodes can turn idle.
    if busy[s] and sensed[s] < cs_mw:
        busy[s] = False
        idle[s] = t
        if has_cont[s]:
            changed[0] = s
            nch = 1
    for k in range(n):
        j = nb[k]
        if busy[j] and (empty or sensed[j] < cs_mw) and not txing[j]:
            busy[j] = False
            idle[j] = t
            if has_cont[j]:
                changed[nch] = j
                nch += 1
    return rcv, ok, open_, need, changed[:nch]
