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

from numba import njit

SENSED, INTF, RXPOW, IDLE_SINCE = range(4)
TXING, BUSY, HAS_CONT = range(3)
TXING_LOCK = -2  # rx_lock of a node that is transmitting: it locks on nothing


@njit(cache=True)
def frame_start(nb, rx, real, flag, rx_lock, s, fid, sens_mw, cs_mw, out):  # pragma: no cover - compiled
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
    out : (2, cap + 1) int64 array
        Output buffer (results are written, not returned: returning arrays
        costs more than this kernel's work).

    Returns
    -------
    int
        ``m``: ``out[1, :m]`` are the nodes that turned busy and have a frame
        waiting (their backoff freezes), the sender first, then in near-set
        order. The nodes that locked on the frame are those of ``nb`` whose
        ``rx_lock`` is ``fid``.
    """
    sensed = real[SENSED]
    intf = real[INTF]
    rxpow = real[RXPOW]
    busy = flag[BUSY]
    has_cont = flag[HAS_CONT]
    changed = out[1]
    n = nb.size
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
        else:
            intf[j] += r
        if sn >= cs_mw and not busy[j]:
            busy[j] = True
            if has_cont[j]:
                changed[nch] = j
                nch += 1
    return nch


@njit(cache=True)
def frame_end(
    nb, rx, real, flag, rx_lock, s, fid, dst, t, cs_mw, empty, sinr, noise_mw, far_bound, out, decisions, need
):  # pragma: no cover - compiled
    """Take frame ``fid`` of sender slot ``s`` off the air at ``t`` (s): its receptions, then the medium.

    Parameters
    ----------
    nb, rx : arrays
        The frame's near set and received powers (mW), as given to :func:`frame_start`.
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
    out : (2, cap + 1) int64 array
        Output: ``out[0, :k]`` the receivers that decide, ``out[1, :m]`` the
        nodes whose backoff resumes.
    decisions : (2, cap + 1) bool array
        Output: ``decisions[0, :k]`` decoded even if every far sender added
        its most; ``decisions[1, :k]`` decoded on the near interference
        alone but not with the far bound (the far sum decides).
    need : (cap + 1,) float64 array
        Output: ``need[:k]``, mW, ``sinr * (noise_mw + intf)``, the power the
        signal must reach before the far part.

    Returns
    -------
    k : int
        Receivers that decide: for a broadcast, the nodes still locked on
        the frame (not lost to their own sending), in near-set order; for a
        unicast, its addressee if it is still locked on it, else none. All
        the frame's locks are released.
    n_ok, n_open : int
        How many of them are decoded for sure, and how many are open.
    m : int
        Nodes that turned idle and have a frame waiting (their backoff
        resumes): the sender first, then in near-set order.
    """
    sensed = real[SENSED]
    intf = real[INTF]
    rxpow = real[RXPOW]
    idle = real[IDLE_SINCE]
    txing = flag[TXING]
    busy = flag[BUSY]
    has_cont = flag[HAS_CONT]
    rcv = out[0]
    changed = out[1]
    n = nb.size
    # Receptions: who is still locked on the frame decides (before the locks are released).
    n_rcv = 0
    if dst == -2:
        for k in range(n):
            if rx_lock[nb[k]] == fid:
                rcv[n_rcv] = nb[k]
                n_rcv += 1
    elif dst >= 0 and rx_lock[dst] == fid:
        rcv[0] = dst
        n_rcv = 1
    for k in range(n):
        if rx_lock[nb[k]] == fid:
            rx_lock[nb[k]] = -1
    n_ok = 0
    n_open = 0
    for k in range(n_rcv):
        j = rcv[k]
        sig = rxpow[j]
        nd = sinr * (noise_mw + intf[j])
        need[k] = nd
        ok = sig >= nd + far_bound
        op = (sig >= nd) and not ok
        decisions[0, k] = ok
        decisions[1, k] = op
        if ok:
            n_ok += 1
        if op:
            n_open += 1
    # The medium: the frame's power off the air.
    if empty:
        for k in range(n):
            sensed[nb[k]] = 0.0
    else:
        for k in range(n):
            sensed[nb[k]] = sensed[nb[k]] - rx[k]
    txing[s] = False
    rx_lock[s] = -1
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
    return n_rcv, n_ok, n_open, nch
