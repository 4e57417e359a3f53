"""The batch election as one compiled loop (numba), where numba is loaded already.

:func:`~v2i.control.election.elect_batch` in numpy is some thirty array
operations per decision instant, for a table of a hundred rows;
:func:`elect_batch` makes the same choices in one call: per deciding
junction and class of approach (the priority phase's, the others'), the
closest row, ties to the lowest approach, then the lowest vehicle id (the
numpy code's sort), then Algorithm 1 with the same comparisons. It only
compares and multiplies (``alpha * d_min``), so its answers are those of the
numpy code.

Importing numba costs about a second of CPU in a fresh process: the election
uses this module only where numba is loaded already (by the comm model), see
:func:`v2i.control.election.elect_batch`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def elect_batch(
    owner, approach, distance, approaching, vehicle, junctions, phase_of, priority, synchronised, d_min, alpha
):  # pragma: no cover - compiled
    """:func:`v2i.control.election.elect_batch`, same arguments and answers."""
    n_j = phase_of.shape[0]
    k = junctions.size
    place = np.full(n_j, -1, np.int64)
    for q in range(k):
        place[junctions[q]] = q
    # Per (place, class): the lead's id, distance, approach and phase (-1: none).
    lead = np.full(2 * k, -1, np.int64)
    lead_d = np.full(2 * k, np.inf)
    lead_a = np.full(2 * k, -1, np.int64)
    lead_ph = np.full(2 * k, -1, np.int64)
    for i in range(owner.size):
        a = approach[i]
        d = distance[i]
        if not approaching[i] or a < 0 or not np.isfinite(d):
            continue
        q = place[owner[i]]
        if q < 0:
            continue
        ph = phase_of[owner[i], a]
        if ph < 0:
            continue
        g = 2 * q + (1 if ph != priority[q] else 0)
        v = vehicle[i]
        if lead_a[g] < 0 or d < lead_d[g] or (d == lead_d[g] and (a < lead_a[g] or (a == lead_a[g] and v < lead[g]))):
            lead[g], lead_d[g], lead_a[g], lead_ph[g] = v, d, a, ph
    winner = np.full(k, -1, np.int64)
    phase = np.full(k, -1, np.int64)
    for q in range(k):
        p, v = lead[2 * q], lead[2 * q + 1]
        d_p, d_v = lead_d[2 * q], lead_d[2 * q + 1]
        choose_v = v >= 0 and d_v < d_min and (p < 0 or d_p > alpha * d_min)
        w = v if choose_v else p
        ph = lead_ph[2 * q + 1] if choose_v else lead_ph[2 * q]
        multi = False  # a light with one phase has nothing to elect for
        for a in range(phase_of.shape[1]):
            if phase_of[junctions[q], a] >= 1:
                multi = True
        if w >= 0 and synchronised[q] and multi:
            winner[q], phase[q] = w, ph
    return winner, phase


@njit(cache=True)
def elect_on_program(
    owner,
    approach,
    distance,
    approaching,
    vehicle,
    junctions,
    phase_of,
    period,
    n_phases,
    t,
    synchronised,
    d_min,
    alpha,
):  # pragma: no cover - compiled
    """:func:`elect_batch` on the program's priority clock at ``t`` (s), from the maps' synchronisation of every junction.

    Junction ``junctions[q]``'s priority phase is ``floor(t / period[q] +
    1e-9) mod n_phases[q]`` and its synchronisation ``synchronised[junctions[q]]``,
    as :meth:`Election.decide_batch <v2i.control.election.Election.decide_batch>`
    computes them in numpy (a quotient, a sum and a floor: the same to the bit).
    """
    k = junctions.size
    priority = np.empty(k, np.int64)
    sync = np.empty(k, np.bool_)
    for q in range(k):
        priority[q] = np.int64(np.floor(t / period[q] + 1e-9)) % n_phases[q]
        sync[q] = synchronised[junctions[q]]
    return elect_batch(
        owner, approach, distance, approaching, vehicle, junctions, phase_of, priority, sync, d_min, alpha
    )
