"""Compiled steps of the finite-load MAC fixed point (numba), between numpy's transcendental functions.

:func:`~v2i.comm.mac.finite_load_fixed_point` iterates ``p -> tau -> p`` over
the carrier-sense graph. Its numpy formulation spends a dozen small array
operations per iteration; with ``compiled=True`` each iteration is three
compiled loops around the three numpy calls it cannot do without, whose
compiled (libm) versions could round differently from numpy's vectorised
ones: ``log1p`` of ``-min(tau, 1 - 1e-12)``, ``exp`` of the neighbours' sum
and the power ``(2 min(p, 1 - 1e-9))**m`` of Bianchi's eq. 7. Every other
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
def clip_p(p):  # pragma: no cover - compiled
    """``(min(p, P_CLIP), 2 min(p, P_CLIP))``: the argument of eq. 7 and the base of its power."""
    n = p.size
    pm = np.empty(n)
    base = np.empty(n)
    for x in range(n):
        v = p[x]
        if v > P_CLIP:  # np.minimum keeps a nan
            v = P_CLIP
        pm[x] = v
        base[x] = 2.0 * v
    return pm, base


@njit(cache=True)
def respond(p, pm, pw, rate, half_w, slot_s, t_busy, w, tau_half, p_old, out):  # pragma: no cover - compiled
    """The stations' response to ``p``, the logarithm's argument and how far ``p`` moved.

    ``pm`` and ``pw`` are ``min(p, P_CLIP)`` and ``(2 pm)**m`` (numpy's
    power); ``tau_half`` is the limit of eq. 7 at ``p = 1/2``. Writes into
    the rows of ``out`` (5, n): the mean slot (s), the service time (s),
    ``rho``, ``tau`` and ``-min(tau, TAU_CLIP)`` (for numpy's ``log1p``);
    returns ``max |p - p_old|`` (nan if a difference is nan, as ``np.max``;
    0 when ``p_old`` is empty).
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
        q = 1.0 - 2.0 * pm[x]
        if abs(q) < 1e-6:
            bt = tau_half
        else:
            bt = 2.0 * q / (q * (w + 1.0) + pm[x] * w * (1.0 - pw[x]))
        t = r * bt
        out[0, x] = s
        out[1, x] = sv
        out[2, x] = r
        out[3, x] = t
        out[4, x] = -(TAU_CLIP if t > TAU_CLIP else t)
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
def step(e, p_old, damped, move, p, pm, base):  # pragma: no cover - compiled
    """``p_new = 1 - e`` (``e``: numpy's ``exp`` of the sum), the move from ``p_old`` and the next ``p``.

    Written into ``move`` and ``p``: the next ``p`` is ``p_new``, or ``0.5
    p_old + 0.5 p_new`` when ``damped``; into ``pm`` and ``base``:
    ``min(p, P_CLIP)`` and twice it (see :func:`clip_p`).
    """
    for x in range(e.size):
        pn = 1.0 - e[x]
        move[x] = pn - p_old[x]
        v = 0.5 * p_old[x] + 0.5 * pn if damped else pn
        p[x] = v
        if v > P_CLIP:
            v = P_CLIP
        pm[x] = v
        base[x] = 2.0 * v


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
