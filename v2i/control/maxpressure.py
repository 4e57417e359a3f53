"""Max-pressure control (Varaiya 2013).

P. Varaiya, "Max pressure control of a network of signalized intersections",
*Transportation Research Part C* 36 (2013) 177-195. At each decision the
junction serves the phase of largest *pressure*: the sum over the movements
it serves of upstream queue minus the downstream queue the movement feeds,

    w_i = q_i - sum_o r_io q_o,       pressure(k) = sum over approaches i green in k of w_i,

with ``q_i`` the queue on approach ``i``, ``q_o`` the queue on exit ``o`` and
``r_io`` the turning fractions (uniform over the allowed movements, see
:func:`v2i.control.sources.turning_fractions`). Saturation flows are taken
equal (every edge of the built-in scenarios has one lane). The policy needs
only local queues, which is what makes it decentralised and throughput
optimal in Varaiya's store-and-forward model.

What a queue is (``queue`` parameter): Varaiya's ``q`` is the number of
vehicles on the link, all of them queued in his store-and-forward model. By
default (``"vehicles"``) ``q`` is the count of vehicles within ``far`` of the
stop line, moving or not (the whole link with ``far = inf``). The reading
``"halting"`` counts only the vehicles slower than ``zones.halt_speed``
(0.1 m/s), as v2i did before: it reads a queue that creeps forward as
empty, and on SUMO, whose Krauss drivers creep up a queue at 0.1-1 m/s, it
misses about half the queued vehicles under max-pressure's short greens
(docs/conclusions.md, "Conclusions that flip between traffic backends").

Deviations, written down: the phase is re-chosen every ``interval`` seconds
(not in fixed slots) and kept at least ``min_green`` (the issue's and every
field implementation's guard against switching too fast); a tie keeps the
current phase. With the ``v2i`` source the downstream queues are unknown (the
RSU hears nothing at the far end of its exits), so the pressure reduces to
the upstream queue of equipped vehicles heard.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .. import validate as v
from .actuated import ActuatedController, check_window
from .base import Decision, JunctionView, phase_pressure


#: Readings of a queue (``MaxPressureParams.queue``).
QUEUE_READINGS = ("vehicles", "halting")


@attrs.frozen(kw_only=True)
class MaxPressureParams:
    """Parameters of :class:`MaxPressure`.

    Attributes
    ----------
    min_green : float
        s, shortest green.
    max_green : float
        s, longest green; ``inf`` (the default) for none, as in Varaiya's policy.
    far : float
        m, queues are counted within this distance of the stop line; ``inf``
        (the default) is the whole edge (Varaiya's link queue; with the
        ``detectors`` source a lane-area detector over the whole lane).
    near : float
        m, induction loop position (detectors; not used by the policy).
    interval : float
        s, period of the decisions.
    queue : str
        What counts in a queue: ``"vehicles"`` (the default, Varaiya's
        vehicles on the link) or ``"halting"`` (only those slower than
        0.1 m/s; v2i's reading before, kept to reproduce earlier results).
    """

    min_green: float = attrs.field(default=10.0, validator=v.positive)  # s
    max_green: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # s
    far: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # m
    near: float = attrs.field(default=40.0, validator=v.positive)  # m
    interval: float = attrs.field(default=1.0, validator=v.positive)  # s
    queue: str = attrs.field(default="vehicles", validator=v.one_of(*QUEUE_READINGS))

    def __attrs_post_init__(self) -> None:
        check_window(self)


def pressures(view: JunctionView, n_phases: int, phase_of: np.ndarray, queue: str = "vehicles") -> np.ndarray:
    """Pressure of every phase (veh) from the view's queues (see the module docstring).

    ``queue`` is ``"vehicles"`` (the view's ``count`` and ``out_count``) or
    ``"halting"`` (its ``queue`` and ``out_queue``).
    """
    up, down = (view.count, view.out_count) if queue == "vehicles" else (view.queue, view.out_queue)
    q = up if up is not None else np.zeros(phase_of.size)
    w = np.asarray(q, float).copy()
    if down is not None and view.turning is not None and view.turning.size:
        w -= view.turning @ np.asarray(down, float)
    if view.junction.links:  # a SUMO program: an approach may be green in several phases
        return phase_pressure(view.junction, w)
    return np.bincount(phase_of, weights=w, minlength=n_phases)


class MaxPressure(ActuatedController):
    """Max-pressure control of one junction (see the module docstring).

    Parameters
    ----------
    junction : Junction
    params : V2IParams
        Uses ``yellow_duration`` and ``all_red_duration``.
    **options
        Fields of :class:`MaxPressureParams`.
    """

    Params = MaxPressureParams
    sources = frozenset({"perfect", "detectors", "v2i"})
    default_source = "detectors"

    @property
    def reads(self) -> frozenset[str]:
        """The view's aggregates :func:`pressures` reads (the detectors compute only those)."""
        return frozenset({"count", "out_count"} if self.p.queue == "vehicles" else {"queue", "out_queue"})

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """The phase of largest pressure at ``t`` (s) if it beats the current phase's, else None (hold)."""
        if view.in_clearance:
            return None
        pr = pressures(view, len(self.junction.phases), self._phase_of, self.p.queue)
        best = int(np.argmax(pr))  # lowest index among ties
        if pr[best] <= pr[view.phase]:
            return None  # the current phase is (one of) the largest: hold
        return Decision(phase=best)
