"""Actuated control with gap-out: extend the green while vehicles keep arriving.

The standard fully actuated logic of a signal controller (see e.g. the
*Traffic Signal Timing Manual*, FHWA-HOP-08-024, 2008, ch. 5, "minimum
green", "passage time", "maximum green"): each green lasts at least
``min_green``; after that it is extended while vehicles keep arriving less
than ``passage_time`` apart, and ends ("gaps out") at the first longer gap,
provided another phase has a call. It never lasts more than ``max_green``
("max-out", enforced by the signal head). With no call elsewhere the green
rests.

What "a vehicle arrives" means depends on the information source:

* ``detectors``: the induction loop of the approach, ``near`` m upstream of
  the stop line, was occupied less than ``passage_time`` s ago (its gap, as a
  controller cabinet measures it). A call is a vehicle in a red approach's
  lane-area detector.
* ``v2i`` / ``perfect``: the vehicle-level analogue. A known approaching
  vehicle on a green approach within ``far`` m of the stop line that will
  reach the stop line within ``passage_time`` s (distance / speed), or that
  is halting there (a queue being discharged), extends the green. A call is
  a known vehicle approaching a red approach within ``far`` m. With ``v2i``
  only equipped vehicles the RSU heard count: an unequipped platoon does not
  hold the green.
"""

from __future__ import annotations

import attrs
import numpy as np

from .. import validate as v
from .actuated import ActuatedController, check_window
from .base import Decision, JunctionView


@attrs.frozen(kw_only=True)
class GapOutParams:
    """Parameters of :class:`GapOut`.

    Attributes
    ----------
    min_green : float
        s, shortest green.
    max_green : float
        s, longest green (max-out); ``inf`` for none.
    passage_time : float
        s, the gap (unit extension): a green is extended while vehicles arrive
        less than this apart.
    near : float
        m, induction loop position upstream of the stop line (detectors).
    far : float
        m, the zone where calls (and, for vehicle sources, extending
        vehicles) are looked for.
    interval : float
        s, period of the decisions.
    """

    min_green: float = attrs.field(default=10.0, validator=v.positive)  # s
    max_green: float = attrs.field(default=42.0, validator=v.positive_or_inf)  # s
    passage_time: float = attrs.field(default=3.0, validator=v.non_negative)  # s
    near: float = attrs.field(default=40.0, validator=v.positive)  # m
    far: float = attrs.field(default=100.0, validator=v.positive_or_inf)  # m
    interval: float = attrs.field(default=1.0, validator=v.positive)  # s

    def __attrs_post_init__(self) -> None:
        check_window(self)


class GapOut(ActuatedController):
    """Actuated gap-out control of one junction (see the module docstring).

    Parameters
    ----------
    junction : Junction
    params : V2IParams
        Uses ``yellow_duration`` and ``all_red_duration``.
    **options
        Fields of :class:`GapOutParams`.
    """

    Params = GapOutParams
    sources = frozenset({"detectors", "v2i", "perfect"})
    default_source = "detectors"
    #: The view's aggregates it reads: the loops' gaps and the counts (the detectors compute only those).
    reads = frozenset({"count", "detectors"})

    def extending(self, view: JunctionView) -> np.ndarray:
        """Per approach: whether a vehicle arriving within ``passage_time`` (s) holds the green."""
        if view.detectors is not None:
            return view.detectors.gap < self.p.passage_time
        kv = view.vehicles
        n = len(view.junction.incoming)
        ok = kv.approaching & (kv.approach >= 0) & (kv.distance <= self.p.far)
        with np.errstate(invalid="ignore", divide="ignore"):
            halting = kv.speed < self.zones.halt_speed
            soon = kv.distance / kv.speed <= self.p.passage_time
        hit = ok & (halting | soon)  # nan speed (a single report): neither
        return np.bincount(kv.approach[hit].astype(np.int64), minlength=n) > 0

    def calls(self, view: JunctionView) -> np.ndarray:
        """Per approach: whether a vehicle is waiting for (or approaching) it within ``far`` (m)."""
        if view.count is not None:
            return view.count > 0
        return np.zeros(len(view.junction.incoming), bool)

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """Switch to the next called phase when the green has run its ``min_green`` (s) and gapped out, else None."""
        if view.in_clearance or view.phase_age < self.p.min_green:
            return None
        green = self._phase_of == view.phase
        if (self.extending(view) & green).any():
            return None
        called = self.calls(view) & ~green
        if not called.any():
            return None  # rest in green
        n = len(self.junction.phases)
        # serve the next phase with a call, in cyclic order
        order = [(view.phase + k) % n for k in range(1, n)]
        for k in order:
            if called[self._phase_of == k].any():
                return Decision(phase=k)
        return None
