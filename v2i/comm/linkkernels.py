"""Compiled steps (numba) of the statistical model's unicast link draws.

:meth:`~v2i.comm.statistical.Statistical80211p._links` draws a batch of
unicast frames with their MAC ACKs and retries. Between numpy's ``np.hypot``
and ``np.exp`` (whose compiled versions could round differently) and the
``Generator``'s uniforms (drawn in numpy, in the order of the numpy
formulation), the arithmetic runs in two compiled passes:
:func:`first_pass` (the frames' collision probabilities and their first
attempt) and :func:`last_pass` (the retries of the frames not acknowledged
at the first, the delays and the arrivals). Only additions,
multiplications, comparisons and ``floor``: the numpy formulation's results
to the bit (``tests/comm/test_linkkernels.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .statkernels import free_space_series


@njit(cache=True)
def first_attempts(u, q, pc, cw1_0, delivered, reach, tries, slots, reach_slots, clashes):  # pragma: no cover
    """The first attempt of each unicast frame, from its uniforms ``u`` (n, 4), into the arrays given.

    Columns of ``u``: fading of the frame, collision, backoff, fading of the
    MAC ACK. Writes ``delivered`` (acknowledged), ``reach`` (attempt at
    which the frame first reached the addressee, 0: not yet), ``tries``
    (attempts made), ``slots`` (backoff slots so far), ``reach_slots`` (the
    slots up to the attempt that reached) and ``clashes`` (the attempts
    that collided).
    """
    n = q.size
    for x in range(n):
        clash = u[x, 1] < pc[x]
        hit = (u[x, 0] < q[x]) and not clash
        delivered[x] = hit and (u[x, 3] < q[x])
        reach[x] = 1 if hit else 0
        tries[x] = 1
        s = np.floor(u[x, 2] * cw1_0)
        slots[x] = s
        reach_slots[x] = s if hit else 0.0
        clashes[x] = 1 if clash else 0


@njit(cache=True)
def retries(u, rest, q, pc, cw1, delivered, reach, tries, slots, reach_slots, clashes):  # pragma: no cover
    """Attempts 2 .. ``retry_limit`` of the frames ``rest`` not acknowledged at the first, in place.

    ``u`` (4, m, b): per kind of draw (fading, collision, backoff, ACK
    fading), one row of ``b = retry_limit - 1`` attempts per frame of
    ``rest``; ``cw1`` the contention window + 1 of every attempt. The
    attempts stop at the first acknowledged one; the backoff slots add up
    in attempt order (the cumulative sum of the numpy formulation).
    """
    m, b = u.shape[1], u.shape[2]
    cum = np.empty(b)
    for y in range(m):
        x = rest[y]
        qx, px = q[x], pc[x]
        more = b
        got = False
        for k in range(b):
            if (u[0, y, k] < qx) and not (u[1, y, k] < px) and (u[3, y, k] < qx):
                more = k + 1
                got = True
                break
        acc = 0.0
        for k in range(b):
            acc += np.floor(u[2, y, k] * cw1[1 + k])
            cum[k] = acc
        first_hit = -1
        nclash = 0
        for k in range(more):
            clash = u[1, y, k] < px
            if clash:
                nclash += 1
            elif first_hit < 0 and u[0, y, k] < qx:
                first_hit = k
        if first_hit >= 0 and reach[x] == 0:
            reach[x] = 2 + first_hit
            reach_slots[x] = slots[x] + cum[first_hit]
        delivered[x] = got
        tries[x] += more
        slots[x] += cum[more - 1]
        clashes[x] += nclash


@njit(cache=True)
def timings(
    tries, reach, slots, reach_slots, airtime, load, stretch, s_idx, busy_k, aifs, half_slot, slot_s, retry_gap,
    delay, arrival,
):  # fmt: skip  # noqa: PLR0913  # pragma: no cover
    """s, per frame, into ``delay`` and ``arrival``: to the end of the last attempt, and of the attempt that reached.

    ``load`` and ``stretch`` are per node (indexed by the sender row
    ``s_idx``): the heard frame rate (frames/s) and the backoff stretch;
    ``busy_k`` (s) is half a busy period (see ``_first_wait``).
    """  # pragma: no cover - compiled
    n = tries.size
    for x in range(n):
        busy = load[s_idx[x]] * busy_k
        if busy > 1.0:
            busy = 1.0
        wait = busy * aifs + (1.0 - busy) * half_slot
        st = slot_s * stretch[s_idx[x]]
        t = tries[x]
        r = reach[x]
        delay[x] = wait + t * airtime[x] + (t - 1) * retry_gap + slots[x] * st
        r1 = r - 1 if r > 1 else 0
        arrival[x] = wait + r * airtime[x] + r1 * retry_gap + reach_slots[x] * st


@njit(cache=True)
def series_terms(work, k, c, m):  # pragma: no cover - compiled
    """The free-space reception series of the distances in ``work[0]``: ``-y`` into ``work[2]``, the sum into ``work[1]``.

    :func:`~v2i.comm.statkernels.free_space_series` (the arithmetic of
    ``Statistical80211p._reception``, free space with an integer shape
    ``m``), written where :meth:`~v2i.comm.statistical.Statistical80211p._links`
    takes one ``exp`` of ``work[2:]``: the series' exponent and the
    hidden-terminal one (``work[3]``) together.
    """
    neg_y, acc = free_space_series(work[0], k, c, 1.0, False, m)
    for x in range(neg_y.size):
        work[2, x] = neg_y[x]
        work[1, x] = acc[x]


@njit(cache=True)
def first_pass(u, q, acc, e_hidden, s_idx, r_idx, p_node, cw1_0, flt, ints, flags):  # pragma: no cover - compiled
    """The collision probability of each frame and its first attempt (:func:`first_attempts`).

    In place: ``q`` (the reception probabilities; times ``acc`` first when
    ``acc`` is not empty: ``exp(-y)`` times the series of
    :func:`series_terms`) becomes 0 for a frame to its own sender, and
    ``e_hidden`` (``exp`` of the hidden-terminal exponent) the frame's
    collision probability ``1 - (1 - p[s]) (1 - h)`` with ``h = 1 -
    e_hidden`` (``p_node``: the fixed point's per node). Writes
    :func:`first_attempts`' arrays into the rows of ``flt`` (slots,
    reach_slots), ``ints`` (reach, tries, clashes) and ``flags``
    (delivered); returns the frames not acknowledged (ascending).
    """
    n = q.size
    scaled = acc.size > 0
    for x in range(n):
        if scaled:
            q[x] = q[x] * acc[x]
        if s_idx[x] == r_idx[x]:
            q[x] = 0.0
        h = 1.0 - e_hidden[x]
        e_hidden[x] = 1.0 - (1.0 - p_node[s_idx[x]]) * (1.0 - h)
    delivered = flags[0]
    first_attempts(u, q, e_hidden, cw1_0, delivered, ints[0], ints[1], flt[0], flt[1], ints[2])
    m = 0
    for x in range(n):
        if not delivered[x]:
            m += 1
    rest = np.empty(m, np.int64)
    m = 0
    for x in range(n):
        if not delivered[x]:
            rest[m] = x
            m += 1
    return rest


@njit(cache=True)
def last_pass(  # noqa: PLR0913
    u, rest, q, pc, cw1, flt, ints, flags, airtime, load, stretch, s_idx, busy_k, aifs, half_slot, slot_s, retry_gap,
):  # fmt: skip  # pragma: no cover - compiled
    """The retries (:func:`retries`, when ``u`` holds any), then :func:`timings` and the frames that reached.

    ``flt``, ``ints`` and ``flags`` as :func:`first_pass` left them; writes
    the delays and arrivals (s) into ``flt[2]`` and ``flt[3]``, whether the
    frame reached into ``flags[1]``.
    """
    delivered, reach, tries, clashes = flags[0], ints[0], ints[1], ints[2]
    slots, reach_slots = flt[0], flt[1]
    if u.size:
        retries(u, rest, q, pc, cw1, delivered, reach, tries, slots, reach_slots, clashes)
    timings(
        tries, reach, slots, reach_slots, airtime, load, stretch, s_idx, busy_k, aifs, half_slot, slot_s, retry_gap,
        flt[2], flt[3],
    )  # fmt: skip
    reached = flags[1]
    for x in range(reach.size):
        reached[x] = reach[x] > 0
