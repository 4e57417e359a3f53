"""Compiled steps of the finite-load MAC fixed point (numba), between numpy's transcendental functions.

:func:`~v2i.comm.mac.finite_load_fixed_point` iterates ``p -> tau -> p`` over
the carrier-sense graph. Its numpy formulation spends a dozen small array
operations per iteration; with ``compiled=True`` each iteration is three
compiled loops around the three numpy calls it cannot do without, whose
compiled (libm) versions could round differently from numpy's vectorised
ones: ``log1p`` of ``-min(tau, 1 - 1e-12)``, ``exp`` of the neighbours' sum
and the power ``(2 min(p, 1 - 1e-9))**m`` of Bianchi's eq. 7 (the logarithm
and the power only for the stations that offer frames, :func:`active_graph`;
numpy's results do not depend on an element's place in the array). Every other
operation is an addition, multiplication, division or comparison done in
the order of the numpy code, so the iterates (and the number of iterations)
are the same to the bit (``tests/comm/test_mackernels.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .neighbours import _pairs_dxy

#: Upper clips of the numpy formulation: ``p`` before Bianchi's eq. 7, ``tau`` before the logarithm.
P_CLIP = 1 - 1e-9
TAU_CLIP = 1 - 1e-12


@njit(cache=True)
def active_graph(n, src, dst, src2, dst2, rate, half_busy, x_max):  # pragma: no cover - compiled
    """Each station's neighbours that offer frames, as rows of a CSR, and the frames/s heard around it.

    The directed pairs are ``(src[k], dst[k])`` for every ``k``, then
    ``(src2[k], dst2[k])`` (empty, or the same pairs the other way round:
    the undirected pairs of a search taken both ways without writing the
    reversed copy). A station offering no frames has ``tau = 0``, so its
    ``log1p(-tau)`` (0) adds nothing to its neighbours' sums, and its power
    of eq. 7 is not needed: the iteration's logarithm and power run over
    the stations that offer frames only. Returns ``act`` (their rows,
    ascending), ``place`` (per station, its index in ``act``, -1 if none),
    ``ptr`` and ``nbr`` (row ``x`` of the CSR: the ``place`` of each
    neighbour of ``x`` offering frames, in the order of the pairs, so that
    a row's sum adds the non-zero terms of ``np.bincount(pair_i,
    weights=v[pair_j])`` in its order), the frames/s heard around each
    station (that sum of ``rate``: the pairs to stations offering none add
    exact zeros to a non-negative sum) and the backoff stretch ``1 / (1 -
    min(load half_busy, x_max))``, ``half_busy`` (s) being half a busy
    period.
    """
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
    ptr = np.zeros(n + 1, np.int64)
    for e in range(src.size):
        if place[dst[e]] >= 0:
            ptr[src[e] + 1] += 1
    for e in range(src2.size):
        if place[dst2[e]] >= 0:
            ptr[src2[e] + 1] += 1
    for x in range(n):
        ptr[x + 1] += ptr[x]
    fill = ptr[:n].copy()
    nbr = np.empty(ptr[n], np.int64)
    for e in range(src.size):
        pj = place[dst[e]]
        if pj >= 0:
            nbr[fill[src[e]]] = pj
            fill[src[e]] += 1
    for e in range(src2.size):
        pj = place[dst2[e]]
        if pj >= 0:
            nbr[fill[src2[e]]] = pj
            fill[src2[e]] += 1
    load = np.empty(n)
    stretch = np.empty(n)
    for x in range(n):
        acc = 0.0
        for e in range(ptr[x], ptr[x + 1]):
            acc += rate[act[nbr[e]]]
        load[x] = acc
        v = acc * half_busy
        if v > x_max:  # np.minimum keeps a nan
            v = x_max
        stretch[x] = 1.0 / (1.0 - v)
    return act, place, ptr, nbr, load, stretch


@njit(cache=True)
def cs_graph(xy, r, rate, half_busy, x_max):  # pragma: no cover - compiled
    """:func:`active_graph` of the pairs within ``r`` (m) of the positions ``xy``, each both ways.

    The pairs of :func:`~v2i.comm.neighbours.pairs_within_directed` (those of
    the search, then the same the other way round) without writing them
    out, nor those between two stations offering no frames (they add
    nothing); also returns how many pairs the search found.
    """
    pi, pj, _, _, found = _pairs_dxy(xy, r, rate > 0.0, False)
    act, place, ptr, nbr, load, stretch = active_graph(xy.shape[0], pi, pj, pj, pi, rate, half_busy, x_max)
    return found, act, place, ptr, nbr, load, stretch


@njit(cache=True)
def start(p0, p, act, pm, base):  # pragma: no cover - compiled
    """``np.clip(p0, 0, 1)`` into ``p`` (a nan and -0.0 kept, as numpy's), then :func:`clip_p` of it."""
    for x in range(p0.size):
        v = p0[x]
        if v < 0.0:
            v = 0.0
        elif v > 1.0:
            v = 1.0
        p[x] = v
    clip_p(p, act, pm, base)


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


@njit(cache=True, inline="always")
def _response(px, rate_x, pmx, pwx, active, half_w, slot_s, t_busy, w, tau_half):  # pragma: no cover - compiled
    """One station's mean slot (s), service time (s), ``rho`` and ``tau`` at collision probability ``px``."""
    last = half_w.size - 1
    # sum_k p**k (W_k - 1) / 2 and sum_k p**k by Horner's rule.
    backoff = half_w[last]
    tries = 1.0
    for k in range(last - 1, -1, -1):
        backoff = backoff * px + half_w[k]
        tries = tries * px + 1.0
    s = (1.0 - px) * slot_s + px * t_busy
    sv = backoff * s + tries * t_busy
    r = rate_x * sv
    if r > 1.0:
        r = 1.0
    t = 0.0
    if active:
        q = 1.0 - 2.0 * pmx
        if abs(q) < 1e-6:
            bt = tau_half
        else:
            bt = 2.0 * q / (q * (w + 1.0) + pmx * w * (1.0 - pwx))
        t = r * bt
    return s, sv, r, t


@njit(cache=True)
def respond(p, pm, pw, place, rate, half_w, slot_s, t_busy, w, tau_half, p_old, out, arg):  # pragma: no cover
    """The stations' response to ``p``, the logarithm's argument and how far ``p`` moved.

    ``pm`` and ``pw`` are ``min(p, P_CLIP)`` and ``(2 pm)**m`` (numpy's
    power) of the stations that offer frames, at their ``place``
    (:func:`active_graph`); ``tau_half`` is the limit of eq. 7 at ``p = 1/2``.
    Writes into the rows of ``out`` (5, n): the mean slot (s), the service
    time (s), ``rho``, ``tau`` (0 for a station offering no frames: ``rho``
    is 0 and eq. 7 positive) and ``-min(tau, TAU_CLIP)``; into ``arg``, per
    station offering frames, the latter (for numpy's ``log1p``). Returns
    ``max |p - p_old|`` (nan if a difference is nan, as ``np.max``; 0 when
    ``p_old`` is empty).
    """
    n = p.size
    for x in range(n):
        a = place[x]
        pmx, pwx = (pm[a], pw[a]) if a >= 0 else (0.0, 0.0)
        s, sv, r, t = _response(p[x], rate[x], pmx, pwx, a >= 0, half_w, slot_s, t_busy, w, tau_half)
        out[0, x] = s
        out[1, x] = sv
        out[2, x] = r
        out[3, x] = t
        out[4, x] = -(TAU_CLIP if t > TAU_CLIP else t)
        if a >= 0:
            arg[a] = out[4, x]
    return _moved(p, p_old)


@njit(cache=True)
def respond_active(p, pm, pw, act, rate, half_w, slot_s, t_busy, w, tau_half, arg):  # pragma: no cover
    """:func:`respond`'s ``arg`` alone: ``-min(tau, TAU_CLIP)`` of each station of ``act`` (they offer frames).

    What the next iteration needs; the other stations' ``tau`` is 0, and
    the slots, service times and loads only make the answer, computed once
    at the end (:func:`respond`).
    """
    for k in range(act.size):
        x = act[k]
        t = _response(p[x], rate[x], pm[k], pw[k], True, half_w, slot_s, t_busy, w, tau_half)[3]
        arg[k] = -(TAU_CLIP if t > TAU_CLIP else t)


@njit(cache=True, inline="always")
def _moved(p, p_old):  # pragma: no cover - compiled
    """``np.max(np.abs(p - p_old))`` (nan if a difference is nan; 0 when ``p_old`` is empty)."""
    moved = 0.0
    for x in range(p_old.size):
        d = abs(p[x] - p_old[x])
        if d != d:
            return d
        if d > moved:
            moved = d
    return moved


@njit(cache=True)
def neighbour_sum(ptr, nbr, v, out):  # pragma: no cover - compiled
    """Row sums of the CSR of :func:`active_graph` over ``v`` (one entry per station offering frames), into ``out``.

    Each row adds its terms in the order of the pairs, from 0: the sums of
    ``np.bincount(pair_i, weights=v[pair_j])`` over all the pairs, those to
    stations without frames contributing nothing.
    """
    for x in range(out.size):
        acc = 0.0
        for e in range(ptr[x], ptr[x + 1]):
            acc += v[nbr[e]]
        out[x] = acc
    return out


@njit(cache=True)
def step(e, p_old, damped, move, p, act, pm, base):  # pragma: no cover - compiled
    """``p_new = 1 - e`` (``e``: numpy's ``exp`` of the sum), the move from ``p_old`` and the next ``p``.

    Written into ``move`` and ``p``: the next ``p`` is ``p_new``, or ``0.5
    p_old + 0.5 p_new`` when ``damped``; into ``pm`` and ``base`` for the
    stations ``act``: :func:`clip_p` of the next ``p``. Returns ``max |p -
    p_old|`` (:func:`respond`'s).
    """
    for x in range(e.size):
        pn = 1.0 - e[x]
        move[x] = pn - p_old[x]
        p[x] = 0.5 * p_old[x] + 0.5 * pn if damped else pn
    clip_p(p, act, pm, base)
    return _moved(p, p_old)
