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
    """

    min_green: float = attrs.field(default=10.0, validator=v.positive)  # s
    max_green: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # s
    far: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # m
    near: float = attrs.field(default=40.0, validator=v.positive)  # m
    interval: float = attrs.field(default=1.0, validator=v.positive)  # s

    def __attrs_post_init__(self) -> None:
        check_window(self)


def pressures(view: JunctionView, n_phases: int, phase_of: np.ndarray) -> np.ndarray:
    """Pressure of every phase (veh) from the view's queues (see the module docstring)."""
    q = view.queue if view.queue is not None else np.zeros(phase_of.size)
    w = np.asarray(q, float).copy()
    if view.out_queue is not None and view.turning is not None and view.turning.size:
        w -= view.turning @ np.asarray(view.out_queue, float)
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

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """The phase of largest pressure at ``t`` (s) if it beats the current phase's, else None (hold)."""
        if view.in_clearance:
            return None
        pr = pressures(view, len(self.junction.phases), self._phase_of)
        best = int(np.argmax(pr))  # lowest index among ties
        if pr[best] <= pr[view.phase]:
            return None  # the current phase is (one of) the largest: hold
        return Decision(phase=best)
