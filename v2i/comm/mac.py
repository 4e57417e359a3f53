"""Analytic 802.11 MAC models: Bianchi's saturation fixed point and a finite-load variant.

Bianchi (2000)
--------------
G. Bianchi, "Performance analysis of the IEEE 802.11 distributed coordination
function", IEEE JSAC 18(3), 2000. ``n`` saturated stations, contention window
``W = CWmin + 1`` doubled on each failure up to ``2**m W``; each station
transmits in a generic slot with probability (eq. 7)::

    tau = 2 (1 - 2p) / ((1 - 2p)(W + 1) + p W (1 - (2p)**m))

and a transmission collides with probability (eq. 9) ``p = 1 - (1 - tau)**(n-1)``.
The pair is solved by bisection on ``p``. With ``P_tr = 1 - (1 - tau)**n``
and ``P_s = n tau (1 - tau)**(n-1) / P_tr`` the saturation throughput is
(eq. 13)::

    S = P_s P_tr E[P] / ((1 - P_tr) sigma + P_tr P_s T_s + P_tr (1 - P_s) T_c)

For 802.11p basic access with EDCA, the DIFS of the paper becomes the AIFS of
the access category: ``T_s = T_data + SIFS + T_ack + AIFS`` and
``T_c = T_data + AIFS`` (propagation delay neglected).

Finite load (the statistical model's MAC)
-----------------------------------------
Stations are not saturated in the V2I applications, so the statistical model
uses the common finite-load extension of Bianchi's chain (e.g. Malone, Duffy
and Leith, "Modeling the 802.11 distributed coordination function in
nonsaturated heterogeneous conditions", IEEE/ACM ToN 15(1), 2007, in its
simplest form): station ``i`` has a frame to send with probability
``rho_i = min(1, lambda_i E[S_i])`` (offered frame rate times mean service
time) and then behaves like a saturated station, so ``tau_i = rho_i
tau_Bianchi(p_i)``; ``p_i = 1 - prod_{j in CS(i)} (1 - tau_j)`` over the
stations ``j`` within carrier-sense range of ``i``; the mean slot seen by
``i`` is ``(1 - b_i) sigma + b_i T_busy`` with ``b_i`` the probability that
some neighbour transmits. :func:`finite_load_fixed_point` iterates these
equations over all stations at once (plainly while they contract, damped once
they stop doing so).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import validate as v
from ..blas import one_thread
from ..errors import ConfigError
from . import phy


def bianchi_tau(p, w: int, m: int) -> np.ndarray:
    """Transmission probability per slot of a saturated station (Bianchi 2000, eq. 7).

    At ``p = 1/2`` eq. 7 is 0/0; its limit ``2 / (W + 1 + m W / 2)`` is used there.
    """
    p = np.asarray(p, float)
    q = 1.0 - 2.0 * p
    near = np.abs(q) < 1e-6
    qs = np.where(near, 1.0, q)
    tau = 2.0 * qs / (qs * (w + 1.0) + p * w * (1.0 - (2.0 * p) ** m))
    return np.where(near, 2.0 / (w + 1.0 + m * w / 2.0), tau)


def bianchi_fixed_point(n: int, w: int, m: int) -> tuple[float, float]:
    """``(tau, p)`` of ``n`` saturated stations (Bianchi 2000, eq. 7 and 9), by bisection."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"stations must be an integer >= 1, got {n!r}")
    if n == 1:
        return float(bianchi_tau(0.0, w, m)), 0.0
    lo, hi = 0.0, 1.0 - 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        tau = float(bianchi_tau(mid, w, m))
        if 1.0 - (1.0 - tau) ** (n - 1) > mid:
            lo = mid
        else:
            hi = mid
    p = 0.5 * (lo + hi)
    return float(bianchi_tau(p, w, m)), p


def backoff_stages(ac: str) -> tuple[int, int]:
    """``(W, m)`` of an access category: ``W = CWmin + 1`` and ``CWmax + 1 = 2**m W``."""
    _, cwmin, cwmax = phy.EDCA[phy.check_ac(ac)]
    w = cwmin + 1
    m = int(round(math.log2((cwmax + 1) / w)))
    return w, m


def bianchi_saturation(
    n: int,
    payload_bytes: int,
    *,
    rate_bps: float = 27e6,
    basic_rate_bps: float = 6e6,
    ac: str = "AC_BE",
    transport: str = "udp",
) -> dict:
    """Bianchi's saturation throughput of ``n`` 802.11p stations sending unicast with ACKs.

    Returns
    -------
    dict
        ``throughput_bps`` (application bits delivered per second, all
        stations), ``collision_probability`` (``p``), ``tau``, and the slot
        durations used (s).
    """
    v.check("payload_bytes", payload_bytes, v.positive_int)
    w, m = backoff_stages(ac)
    tau, p = bianchi_fixed_point(n, w, m)
    t_data = float(phy.data_airtime_s(payload_bytes, transport, rate_bps))
    t_ack = phy.ack_airtime_s(basic_rate_bps)
    aifs = phy.aifs_s(ac)
    ts = t_data + phy.SIFS_S + t_ack + aifs
    tc = t_data + aifs
    ptr = 1.0 - (1.0 - tau) ** n
    ps = n * tau * (1.0 - tau) ** (n - 1) / ptr
    slot = (1.0 - ptr) * phy.SLOT_S + ptr * ps * ts + ptr * (1.0 - ps) * tc
    thr = ps * ptr * 8.0 * payload_bytes / slot
    return {"throughput_bps": thr, "collision_probability": p, "tau": tau, "ts_s": ts, "tc_s": tc, "slot_s": phy.SLOT_S}


def mean_backoff_slots(p, w: int, m: int, attempts: int) -> np.ndarray:
    """Mean backoff slots spent on one frame with per-attempt failure ``p``, up to ``attempts`` tries."""
    p = np.asarray(p, float)
    k = np.arange(attempts)
    wk = np.minimum(2.0**k * w, 2.0**m * w)
    return np.sum(p[..., None] ** k * (wk - 1.0) / 2.0, axis=-1)


def finite_load_fixed_point(
    rate_hz: np.ndarray,
    pair_i: np.ndarray,
    pair_j: np.ndarray,
    *,
    w: int,
    m: int,
    t_busy_s: float,
    attempts: int,
    iterations: int = 30,
    p0: np.ndarray | None = None,
    compiled: bool = False,
) -> dict:
    """Finite-load Bianchi fixed point over a carrier-sense graph (see module docstring).

    Parameters
    ----------
    rate_hz : (n,) array
        Frames offered per second by each station.
    pair_i, pair_j : int arrays
        Directed carrier-sense pairs: ``j`` is within carrier-sense range of ``i``.
    w, m : int
        Contention window and backoff stages (:func:`backoff_stages`).
    t_busy_s : float
        s, mean duration of a busy slot (a frame exchange plus AIFS).
    attempts : int
        Transmission attempts per frame (the retry limit).
    iterations : int
        Most iterations; the loop stops earlier once ``p`` moves by less than 1e-6.
    p0 : (n,) array, optional
        Starting collision probabilities (e.g. the solution at the previous
        position update, which moves little between updates: a warm start
        needs a few iterations instead of a dozen). Default: 0 (idle channel).
    compiled : bool
        Evaluate each station's response in one compiled loop (numba, the
        same arithmetic in the same order: the same result to the bit).

    Returns
    -------
    dict of (n,) arrays
        ``tau``, ``collision_probability``, ``busy_probability`` (some
        neighbour transmits in a slot), ``mean_slot_s``, ``rho`` and
        ``service_time_s`` (mean access delay from head of queue to the end
        of the successful attempt).
    """
    n = rate_hz.size
    if compiled:
        return _fixed_point_compiled(rate_hz, pair_i, pair_j, w, m, float(t_busy_s), attempts, iterations, p0)
    k = np.arange(attempts)
    # Mean backoff slots of attempt k (W_k - 1) / 2, as in mean_backoff_slots.
    half_w = (np.minimum(2.0**k * w, 2.0**m * w) - 1.0) / 2.0

    def respond(p):
        # A station facing collision probability p: its slot, service time, load and attempt rate.
        # sum_k p**k (W_k - 1) / 2 and sum_k p**k by Horner's rule (no power per station and attempt).
        backoff = np.full(n, half_w[-1])
        tries = np.ones(n)
        for c in half_w[-2::-1]:
            backoff = backoff * p + c
            tries = tries * p + 1.0
        slot = (1.0 - p) * phy.SLOT_S + p * t_busy_s
        service = backoff * slot + tries * t_busy_s
        rho = np.minimum(1.0, rate_hz * service)
        return slot, service, rho, rho * bianchi_tau(np.minimum(p, 1 - 1e-9), w, m)

    p = np.zeros(n) if p0 is None else np.clip(np.asarray(p0, float), 0.0, 1.0)
    slot, service, rho, tau = respond(p)
    # Plain iteration while it moves p steadily one way (light load: a few steps); damped by half
    # from the first step that turns back or grows, which keeps it from oscillating at high load.
    damped, last = False, None
    # The damping's dot products on one BLAS thread: their sums do not depend on the thread count.
    with one_thread(n):
        for _ in range(iterations):
            p_old = p
            log1m = np.log1p(-np.minimum(tau, 1 - 1e-12))
            s = np.bincount(pair_i, weights=log1m[pair_j], minlength=n) if pair_i.size else np.zeros(n)
            p_new = 1.0 - np.exp(s)
            if not damped:
                move = p_new - p_old
                if last is not None and (np.dot(move, last) < 0 or np.dot(move, move) > np.dot(last, last)):
                    damped = True
                last = move
            p = 0.5 * p + 0.5 * p_new if damped else p_new
            slot, service, rho, tau = respond(p)
            if np.max(np.abs(p - p_old), initial=0.0) < 1e-6:
                break
    return _solution(tau, p, slot, rho, service)


def _solution(tau, p, slot, rho, service) -> dict:
    """The fixed point's answer, by name (arrays per station)."""
    # A neighbour transmits in the slot: the same event as a collision for i.
    return {
        "tau": tau,
        "collision_probability": p,
        "busy_probability": p,
        "mean_slot_s": slot,
        "rho": rho,
        "service_time_s": service,
    }


@functools.lru_cache(maxsize=32)
def _half_windows(w: int, m: int, attempts: int) -> np.ndarray:
    """Mean backoff slots ``(W_k - 1) / 2`` of attempts ``k = 0 .. attempts - 1`` (as in :func:`mean_backoff_slots`)."""
    k = np.arange(attempts)
    return (np.minimum(2.0**k * w, 2.0**m * w) - 1.0) / 2.0


def _fixed_point_compiled(rate_hz, pair_i, pair_j, w, m, t_busy_s, attempts, iterations, p0) -> dict:
    """:func:`finite_load_fixed_point` with the arithmetic of each iteration in compiled loops (:func:`solve_graph`)."""
    from . import mackernels as mk  # numba: imported where first needed

    rate_hz = np.ascontiguousarray(rate_hz, float)
    pair_i = np.ascontiguousarray(pair_i, np.int64)
    pair_j = np.ascontiguousarray(pair_j, np.int64)
    none = pair_i[:0]
    act, place, ptr, nbr, _, _ = mk.active_graph(rate_hz.size, pair_i, pair_j, none, none, rate_hz, 0.0, 1.0)
    out, p = solve_graph(rate_hz, act, place, ptr, nbr, w, m, t_busy_s, attempts, iterations, p0, answer=True)
    return _solution(out[3], p, out[0], out[2], out[1])


def solve_graph(rate_hz, act, place, ptr, nbr, w, m, t_busy_s, attempts, iterations=30, p0=None, answer=False):
    """The iterations of :func:`finite_load_fixed_point` over the graph of :func:`~v2i.comm.mackernels.active_graph`.

    The same iterations in the same order (:mod:`~v2i.comm.mackernels`):
    ``log1p``, ``exp`` and eq. 7's power stay numpy calls on whole arrays
    (the logarithm and the power of the stations that offer frames), and
    the dot products that decide the damping stay ``np.dot``. An iteration
    computes only what the next one reads (``tau`` of the stations that
    offer frames); the response of every station to the solution is
    computed once, when ``answer`` is asked for. The dot products run on
    one BLAS thread (:func:`~v2i.blas.one_thread`): their sums, and so the
    damping, do not depend on the machine's thread count.

    Returns
    -------
    out : (5, n) array or None
        With ``answer``, rows: mean slot (s), service time (s), ``rho``,
        ``tau`` and ``-min(tau, 1 - 1e-12)``; else None.
    p : (n,) array
        The collision probabilities.
    """
    from . import mackernels as mk  # numba: imported where first needed

    n = rate_hz.size
    tau_half = 2.0 / (w + 1.0 + m * w / 2.0)
    half_w = _half_windows(w, m, attempts)
    slot_s = phy.SLOT_S
    na = act.size
    # The kernels write into buffers: the offering stations' min(p, P_CLIP), power base, power, log1p's
    # argument and logarithm, the neighbours' sums, and two of each iterate that outlives an iteration
    # (p and p_old, the move and the last one).
    pm, base, pw, arg, lg = np.empty((5, na))
    s = np.empty(n)
    if p0 is None:
        p = np.zeros(n)
        mk.clip_p(p, act, pm, base)
    else:
        p = np.empty(n)
        mk.start(np.ascontiguousarray(p0, float), p, act, pm, base)
    respond_args = (act, rate_hz, half_w, slot_s, t_busy_s, w, tau_half, arg)
    mk.respond_active(p, pm, np.power(base, m, out=pw), *respond_args)
    spare_p, move, last = np.empty(n), np.empty(n), None
    damped, mm_last = False, 0.0
    with one_thread(n):  # the dot products' sums must not depend on the BLAS thread count
        for k in range(iterations):
            p_old, p = p, spare_p
            e = np.exp(mk.neighbour_sum(ptr, nbr, np.log1p(arg, out=lg), s), out=s)
            moved = mk.step(e, p_old, damped, move, p, act, pm, base)
            if not damped:
                # np.dot(last, last) is the previous iteration's np.dot(move, move): the same call on the same values.
                mm = np.dot(move, move)
                if last is not None and (np.dot(move, last) < 0 or mm > mm_last):
                    damped = True
                    moved = mk.step(e, p_old, True, move, p, act, pm, base)
                if last is None:
                    last = np.empty(n)
                last, move, mm_last = move, last, mm
            spare_p = p_old
            if moved < 1e-6 or k == iterations - 1:  # the last iterate: no response needed for another one
                break
            mk.respond_active(p, pm, np.power(base, m, out=pw), *respond_args)
    if not answer:
        return None, p
    out = np.empty((5, n))
    mk.respond(p, pm, np.power(base, m, out=pw), place, *respond_args[1:7], p[:0], out, np.empty(na))
    return out, p
