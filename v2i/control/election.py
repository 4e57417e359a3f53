"""The election controller: the paper's Algorithm 1 (docs/model.md, section "7. The election").

Every ``election_interval`` the RSU, if its map is synchronised, finds the
lead (closest approaching) vehicle of each approach, picks the *priority*
lead ``p`` and the best *challenger* ``v``, and elects one with
:func:`elect`. The elected vehicle is sent a message; its answer (a request
for green on its edge) is applied by the signal head within
``min_state_duration`` / ``max_state_duration``.

Generalisation beyond two approaches (docs/model.md, section "The election" of the decisions):
priority rotates over the *phases*, one phase every
``cycle_duration / n_phases`` (every half cycle with two phases, as in the
paper); ``p`` is the closest lead among the approaches of the priority phase
and ``v`` the closest lead among the approaches of all other phases.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ..params import V2IParams, reading_defaults
from ..scenario import Junction
from ..types import KnownTable
from .base import Decision, JunctionView, SignalTiming

#: Run :func:`elect_batch` as one compiled loop (:mod:`v2i.control.compiled`) where numba is
#: loaded already; False keeps to numpy (the same answers; the tests compare the two).
USE_COMPILED = True
_compiled = None


def _kernels():
    """:mod:`v2i.control.compiled` where numba is loaded already (by the comm model) and ``USE_COMPILED``, else None.

    Importing numba would cost more than the loop saves on a small run.
    """
    global _compiled
    if not USE_COMPILED or "numba" not in sys.modules:
        return None
    if _compiled is None:
        from . import compiled

        _compiled = compiled
    return _compiled


def elect(p, v, d_p: float, d_v: float, d_min: float, alpha: float):
    """Algorithm 1: which lead vehicle gets to set the light.

    Parameters
    ----------
    p, v
        The lead on the priority approach and the challenger (None if absent).
    d_p, d_v : float
        m, their distances to the junction (ignored where the vehicle is None).
    d_min : float
        m, a challenger closer than this may be elected.
    alpha : float
        The priority lead counts as far beyond ``alpha * d_min``.

    Returns
    -------
    The elected vehicle, or None when the election fails (``p`` is None and
    the challenger is absent or not close enough).
    """
    if v is not None and d_v < d_min and (p is None or d_p > alpha * d_min):
        return v
    return p


def leads(view: JunctionView, rule: str = "approaching", d_min: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Per approach of the junction: the lead vehicle's id (-1 if none) and distance (m, inf if none).

    Parameters
    ----------
    view : JunctionView
    rule : str
        What counts as a lead (``V2IParams.lead``, docs/model.md "Readings of
        the algorithm"): ``"approaching"`` the closest vehicle still
        approaching; ``"closest"`` the closest vehicle of the approach,
        approaching or not; ``"within_d_min"`` the closest approaching vehicle
        nearer than ``d_min``.
    d_min : float
        m, used by ``"within_d_min"`` only.

    Returns
    -------
    ids, dist : ndarray
        Per approach (``junction.incoming`` order).
    """
    n = len(view.junction.incoming)
    ids = np.full(n, -1, np.int64)
    dist = np.full(n, np.inf)
    kv = view.vehicles
    ok = kv.approach >= 0
    if rule != "closest":
        ok = ok & kv.approaching
    if rule == "within_d_min":
        ok = ok & (kv.distance < d_min)
    if ok.any():
        a, d, vid = kv.approach[ok], kv.distance[ok], kv.id[ok]
        order = np.lexsort((vid, d, a))  # by approach, then distance (ties: lowest id)
        a, d, vid = a[order], d[order], vid[order]
        first = np.r_[True, a[1:] != a[:-1]]
        ids[a[first]] = vid[first]
        dist[a[first]] = d[first]
    return ids, dist


def stale_approaches(view: JunctionView, map_timeout: float) -> np.ndarray:
    """Per approach: some vehicle of it in the map was not heard within ``map_timeout`` (s)."""
    kv = view.vehicles
    stale = np.zeros(len(view.junction.incoming), bool)
    late = (kv.age > map_timeout + 1e-9) & (kv.approach >= 0)  # the map's own rule (DynamicMap.synchronised)
    stale[kv.approach[late]] = True
    return stale


class Election:
    """The paper's election controller for one junction.

    Parameters
    ----------
    junction : Junction
    params : V2IParams
        Uses ``election_interval``, ``cycle_duration``, ``d_min``, ``alpha``,
        ``min_state_duration``, ``max_state_duration``, ``yellow_duration``,
        ``all_red_duration``, ``map_timeout`` and the readings
        ``priority_clock``, ``lead``, ``map_sync``, ``on_failure``.

    Attributes
    ----------
    clock_offset : float
        s, shift of the priority clock (``priority_clock="offset"``; the
        simulation draws it per junction from the seed's ``priority`` stream).
    """

    sources = frozenset({"v2i", "perfect"})
    default_source = "v2i"

    def __init__(self, junction: Junction, params: V2IParams | None = None) -> None:
        params = params or V2IParams()
        self.junction = junction
        self.params = params
        self.interval = params.election_interval
        n = len(junction.phases)
        self.timing = SignalTiming(
            min_state=params.min_state_duration,
            max_state=(params.max_state_duration,) * n,
            yellow=params.yellow_duration,
            all_red=params.all_red_duration,
        )
        self._phase_of = np.array([junction.phase_of(e) for e in junction.incoming])
        self._period = params.cycle_duration / n
        self.clock_offset = 0.0
        # The batch decision implements today's readings only; another
        # reading decides junction by junction from the full view.
        if any(getattr(params, name) != value for name, value in reading_defaults().items()):
            self.decide_batch = None

    def __init_subclass__(cls, **kwargs) -> None:
        # A subclass that changes the decision no longer matches the batch
        # decision; it offers one again only by defining its own.
        super().__init_subclass__(**kwargs)
        if "decide" in cls.__dict__ and "decide_batch" not in cls.__dict__:
            cls.decide_batch = None

    @classmethod
    def decide_batch(
        cls, controllers, junctions: np.ndarray, table: KnownTable, t: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`decide` for many junctions in one pass (same answers).

        Parameters
        ----------
        controllers : sequence of Election
            The controllers of ``junctions``, in the same order.
        junctions : ndarray of int
            Indices (into ``network.junctions``, as ``table.owner``) of the
            junctions that decide now.
        table : KnownTable
            Every junction's known vehicles.
        t : float
            s.

        Returns
        -------
        elect, phase : ndarray of int
            Per junction, the elected vehicle and its phase (-1: none).
        """
        junctions = np.asarray(junctions, np.int64)
        if junctions.size == 0:
            return np.full(0, -1, np.int64), np.full(0, -1, np.int64)
        # The same junctions decide together at every interval: their phase table
        # and parameter groups are kept on the first controller.
        key = (tuple(junctions.tolist()), table.synchronised.size)
        cached = controllers[0].__dict__.get("_batch_plan")
        if cached is None or cached[0] != key:
            width = max(c._phase_of.size for c in controllers)
            phase_of = np.full((table.synchronised.size, width), -1, np.int64)
            for j, c in zip(junctions.tolist(), controllers):
                phase_of[j, : c._phase_of.size] = c._phase_of
            # Controllers with different d_min / alpha are decided in separate passes.
            rule = [(c.params.d_min, c.params.alpha) for c in controllers]
            groups = [
                (d_min, alpha, np.array([r == (d_min, alpha) for r in rule])) for d_min, alpha in dict.fromkeys(rule)
            ]
            # The program's priority clock of each junction (the batch runs today's readings only), in
            # one operation where no controller has a clock of its own.
            clock = None
            if all(
                type(c).priority_phase is Election.priority_phase and c.params.priority_clock == "program"
                for c in controllers
            ):
                clock = (
                    np.array([c._period for c in controllers]),
                    np.array([len(c.junction.phases) for c in controllers], np.int64),
                )
            cached = controllers[0]._batch_plan = (key, phase_of, groups, clock)
        _, phase_of, groups, clock = cached
        rows = (table.owner, table.approach, table.distance, table.approaching, table.vehicle)
        kernels = _kernels()
        if kernels is not None and clock is not None and len(groups) == 1:
            # The priority clocks, the maps' synchronisation and the election in one compiled loop.
            d_min, alpha, _ = groups[0]
            return kernels.elect_on_program(*rows, junctions, phase_of, *clock, t, table.synchronised, d_min, alpha)
        if clock is None:
            prio = np.array([c.priority_phase(t) for c in controllers])
        else:
            period, n_phases = clock
            prio = np.floor(t / period + 1e-9).astype(np.int64) % n_phases
        if len(groups) == 1:
            d_min, alpha, _ = groups[0]
            return elect_batch(*rows, junctions, phase_of, prio, table.synchronised[junctions], d_min, alpha)
        elect_out = np.full(junctions.size, -1, np.int64)
        phase_out = np.full(junctions.size, -1, np.int64)
        for d_min, alpha, sel in groups:
            j = junctions[sel]
            elect_out[sel], phase_out[sel] = elect_batch(
                *rows, j, phase_of, prio[sel], table.synchronised[j], d_min, alpha
            )
        return elect_out, phase_out

    def priority_phase(self, t: float, view: JunctionView | None = None) -> int:
        """Phase whose approaches have priority at time ``t`` (s).

        With ``priority_clock="restart"`` the clock restarts at the current
        state's green onset (``view.phase_age`` before ``t``) and priority goes
        first to the phase after ``view.phase``; without a view it is the
        program's clock.
        """
        n = len(self.junction.phases)
        clock = self.params.priority_clock
        if clock == "restart" and view is not None:
            return (view.phase + 1 + int(math.floor(view.phase_age / self._period + 1e-9))) % n
        if clock == "offset":
            t = t + self.clock_offset
        return int(math.floor(t / self._period + 1e-9)) % n

    def program_phase(self, t: float) -> int:
        """Phase the open-loop program shows at ``t`` (s): equal shares of ``cycle_duration`` from t = 0."""
        return int(math.floor(t / self._period + 1e-9)) % len(self.junction.phases)

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """Algorithm 1 at one junction under the run's readings (docs/model.md, section 7).

        Parameters
        ----------
        view : JunctionView
        t : float
            s.

        Returns
        -------
        Decision or None
            The elected vehicle and its phase; on a failed election None (the
            light keeps its state) or, with ``on_failure="program"``, the
            program's phase.
        """
        if len(self.junction.phases) < 2:
            return None  # a light with one phase has nothing to elect for
        p_ = self.params
        if p_.map_sync == "all" and not view.synchronised:
            return self._failed(t)
        ids, dist = leads(view, p_.lead, p_.d_min)
        if p_.map_sync == "approach":
            stale = stale_approaches(view, p_.map_timeout)
            ids[stale], dist[stale] = -1, np.inf
        prio = self._phase_of == self.priority_phase(t, view)
        p, d_p = _closest(ids, dist, prio)
        v, d_v = _closest(ids, dist, ~prio)
        winner = elect(p, v, d_p, d_v, p_.d_min, p_.alpha)
        if winner is None:
            return self._failed(t)
        approach = int(np.nonzero(ids == winner)[0][0])
        return Decision(elect=int(winner), phase=int(self._phase_of[approach]))

    def _failed(self, t: float) -> Decision | None:
        if self.params.on_failure == "program":
            return Decision(phase=self.program_phase(t))
        return None


def _closest(ids: np.ndarray, dist: np.ndarray, mask: np.ndarray):
    cand = mask & (ids >= 0)
    if not cand.any():
        return None, math.inf
    k = np.flatnonzero(cand)[np.argmin(dist[cand])]
    return int(ids[k]), float(dist[k])


def elect_batch(
    owner: np.ndarray,
    approach: np.ndarray,
    distance: np.ndarray,
    approaching: np.ndarray,
    vehicle: np.ndarray,
    junctions: np.ndarray,
    phase_of: np.ndarray,
    priority: np.ndarray,
    synchronised: np.ndarray,
    d_min: float,
    alpha: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`Election.decide` for many junctions at once (same answers, one pass).

    Parameters
    ----------
    owner, approach, distance, approaching, vehicle : ndarray
        The rows of every junction's map: junction index, approach index, m,
        bool, vehicle id.
    junctions : ndarray of int
        Junctions that decide now.
    phase_of : ndarray of int, shape (n_junctions, max_approaches)
        Phase of each approach; -1 pads junctions with fewer approaches.
    priority : ndarray of int
        Priority phase of each deciding junction.
    synchronised : ndarray of bool
        Whether each deciding junction's map is synchronised.
    d_min : float
        m, a challenger closer than this may be elected (as in :func:`elect`).
    alpha : float
        The priority lead counts as far beyond ``alpha * d_min`` (dimensionless, > 1).

    Returns
    -------
    winner, phase : ndarray of int
        Per deciding junction, the elected vehicle and its phase (-1: the
        election failed).
    """
    kernels = _kernels()
    if kernels is not None:  # the same choices in one compiled loop
        return kernels.elect_batch(
            owner, approach, distance, approaching, vehicle, junctions, phase_of, priority, synchronised, d_min, alpha
        )
    n_j = phase_of.shape[0]
    k = junctions.size
    # Each deciding junction's place in ``junctions`` (-1: not deciding) and priority phase.
    place = np.full(n_j, -1, np.int64)
    place[junctions] = np.arange(k)
    ok = approaching & (approach >= 0) & np.isfinite(distance)
    ok &= place[owner] >= 0
    rows = ok.nonzero()[0]
    a = approach[rows]
    at = place[owner[rows]]
    ph = phase_of[junctions[at], a]
    # Each row's group: (its junction's place, 0 on an approach of the priority phase, else 1).
    grp = 2 * at + (ph != priority[at])
    use = ph >= 0
    if not use.all():
        rows, a, ph, grp = rows[use], a[use], ph[use], grp[use]
    lead = np.full(2 * k, -1, np.int64)
    lead_d = np.full(2 * k, np.inf)
    lead_ph = np.full(2 * k, -1, np.int64)
    if rows.size:
        d, vid = distance[rows], vehicle[rows]
        # The closest row of each group, ties to the lowest approach, then the lowest id: the
        # lead of each approach (closest approaching vehicle, ties lowest id) and, of the
        # leads, the closest (ties: the first approach), as Election.decide takes them.
        order = np.lexsort((vid, a, d, grp))
        g = grp[order]
        first = np.empty(g.size, bool)
        first[0] = True
        np.not_equal(g[1:], g[:-1], out=first[1:])
        at = order[first]
        g = g[first]
        lead[g], lead_d[g], lead_ph[g] = vid[at], d[at], ph[at]
    p, v, d_p, d_v = lead[0::2], lead[1::2], lead_d[0::2], lead_d[1::2]
    choose_v = (v >= 0) & (d_v < d_min) & ((p < 0) | (d_p > alpha * d_min))
    winner = np.where(choose_v, v, p)
    phase = np.where(choose_v, lead_ph[1::2], lead_ph[0::2])
    fail = (winner < 0) | ~synchronised | (phase_of[junctions].max(axis=1) < 1)  # one phase: nothing to elect for
    return np.where(fail, -1, winner), np.where(fail, -1, phase)
