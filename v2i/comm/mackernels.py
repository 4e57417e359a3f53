"""Compiled steps of the finite-load MAC fixed point (numba), between numpy's transcendental functions.

:func:`~v2i.comm.mac.finite_load_fixed_point` iterates ``p -> tau -> p`` over
the carrier-sense graph. Its numpy formulation spends a dozen small array
operations per iteration; with ``compiled=True`` each iteration is three
compiled loops around the three numpy calls it cannot do without, whose
compiled (libm) versions could round differently from numpy's vectorised
ones: ``log1p`` of ``-min(tau, 1 - 1e-12)``, ``exp`` of the neighbours' sum
and the power ``(2 min(p, 1 - 1e-9))**m`` of Bianchi's eq. 7 (the logarithm
and the power only for the stations that offer frames, :func:`offering`;
numpy's results do not depend on an element's place in the array). Every other
operation is an addition, multiplication, division or comparison done in
the order of the numpy code, so the iterates (and the number of iterations)
are the same to the bit (``tests/comm/test_mackernels.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Upper clips of the numpy formulation: ``p`` before Bianchi's eq. 7, ``tau`` before the logarithm.
P_CLIP = 1 - 1e-9
TAU_CLIP = 1 - 1e-12


@njit(cache=True)
def offering(rate, pair_i, pair_j):  # pragma: no cover - compiled
    """The stations that offer frames (``rate > 0``) and the pairs whose second end is one of them.

    A station offering no frames has ``tau = 0``, so its ``log1p(-tau)``
    (0) adds nothing to its neighbours' sums, and its power of eq. 7 is
    not needed: the iteration's logarithm and power run over the stations
    that offer frames only. Returns ``act`` (their rows, ascending),
    ``place`` (per station, its index in ``act``, -1 if none) and the pairs
    ``(i, place[j])`` with ``place[j] >= 0``, in their order (so each
    station's sum adds the same non-zero terms in the same order).
    """
    n = rate.size
    place = np.full(n, -1, np.int64)
    na = 0
    for x in range(n):
        if rate[x] > 0.0:
            place[x] = na
            na += 1
    act = np.empty(na, np.int64)
    for x in range(n):
        if place[x] >= 0:
            act[place[x]] = x
    k = 0
    for e in range(pair_i.size):
        if place[pair_j[e]] >= 0:
            k += 1
    ai = np.empty(k, np.int64)
    aj = np.empty(k, np.int64)
    k = 0
    for e in range(pair_i.size):
        pj = place[pair_j[e]]
        if pj >= 0:
            ai[k] = pair_i[e]
            aj[k] = pj
            k += 1
    return act, place, ai, aj


@njit(cache=True)
def clip_p(p, act, pm, base):  # pragma: no cover - compiled
    """``min(p, P_CLIP)`` and twice it (the argument of eq. 7 and the base of its power) for the stations ``act``.

    Written into ``pm`` and ``base``, one entry per station of ``act``.
    """
    for k in range(act.size):
        v = p[act[k]]
        if v > P_CLIP:  # np.minimum keeps a nan
            v = P_CLIP
        pm[k] = v
        base[k] = 2.0 * v


@njit(cache=True)
def respond(p, pm, pw, place, rate, half_w, slot_s, t_busy, w, tau_half, p_old, out, arg):  # pragma: no cover
    """The stations' response to ``p``, the logarithm's argument and how far ``p`` moved.

    ``pm`` and ``pw`` are ``min(p, P_CLIP)`` and ``(2 pm)**m`` (numpy's
    power) of the stations that offer frames, at their ``place``
    (:func:`offering`); ``tau_half`` is the limit of eq. 7 at ``p = 1/2``.
    Writes into the rows of ``out`` (5, n): the mean slot (s), the service
    time (s), ``rho``, ``tau`` (0 for a station offering no frames: ``rho``
    is 0 and eq. 7 positive) and ``-min(tau, TAU_CLIP)``; into ``arg``, per
    station offering frames, the latter (for numpy's ``log1p``). Returns
    ``max |p - p_old|`` (nan if a difference is nan, as ``np.max``; 0 when
    ``p_old`` is empty).
    """
    n = p.size
    last = half_w.size - 1
    for x in range(n):
        px = p[x]
        # sum_k p**k (W_k - 1) / 2 and sum_k p**k by Horner's rule.
        backoff = half_w[last]
        tries = 1.0
        for k in range(last - 1, -1, -1):
            backoff = backoff * px + half_w[k]
            tries = tries * px + 1.0
        s = (1.0 - px) * slot_s + px * t_busy
        sv = backoff * s + tries * t_busy
        r = rate[x] * sv
        if r > 1.0:
            r = 1.0
        a = place[x]
        t = 0.0
        if a >= 0:
            q = 1.0 - 2.0 * pm[a]
            if abs(q) < 1e-6:
                bt = tau_half
            else:
                bt = 2.0 * q / (q * (w + 1.0) + pm[a] * w * (1.0 - pw[a]))
            t = r * bt
        out[0, x] = s
        out[1, x] = sv
        out[2, x] = r
        out[3, x] = t
        out[4, x] = -(TAU_CLIP if t > TAU_CLIP else t)
        if a >= 0:
            arg[a] = out[4, x]
    moved = 0.0
    if p_old.size:
        for x in range(n):
            d = abs(p[x] - p_old[x])
            if d != d:
                moved = d
                break
            if d > moved:
                moved = d
    return moved


@njit(cache=True)
def neighbour_sum(n, pair_i, pair_j, v):  # pragma: no cover - compiled
    """``np.bincount(pair_i, weights=v[pair_j], minlength=n)``: the same sums, added in the same order."""
    out = np.zeros(n)
    for k in range(pair_i.size):
        out[pair_i[k]] += v[pair_j[k]]
    return out


@njit(cache=True)
def step(e, p_old, damped, move, p, act, pm, base):  # pragma: no cover - compiled
    """``p_new = 1 - e`` (``e``: numpy's ``exp`` of the sum), the move from ``p_old`` and the next ``p``.

    Written into ``move`` and ``p``: the next ``p`` is ``p_new``, or ``0.5
    p_old + 0.5 p_new`` when ``damped``; into ``pm`` and ``base`` for the
    stations ``act``: :func:`clip_p` of the next ``p``.
    """
    for x in range(e.size):
        pn = 1.0 - e[x]
        move[x] = pn - p_old[x]
        p[x] = 0.5 * p_old[x] + 0.5 * pn if damped else pn
    clip_p(p, act, pm, base)


@njit(cache=True)
def load_stretch(n, pair_i, pair_j, rate, half_busy, x_max):  # pragma: no cover - compiled
    """Frames/s heard around each station (:func:`neighbour_sum` of ``rate``) and its backoff stretch.

    The stretch is ``1 / (1 - min(load half_busy, x_max))``, ``half_busy``
    (s) being half a busy period.
    """
    load = neighbour_sum(n, pair_i, pair_j, rate)
    stretch = np.empty(n)
    for x in range(n):
        v = load[x] * half_busy
        if v > x_max:  # np.minimum keeps a nan
            v = x_max
        stretch[x] = 1.0 / (1.0 - v)
    return load, stretch
