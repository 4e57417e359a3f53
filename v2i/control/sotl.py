"""Self-organising traffic lights (SOTL), the *platoon* variant.

C. Gershenson, "Self-organizing traffic lights", *Complex Systems* 16 (2005)
29-53 (methods sotl-request, sotl-phase, sotl-platoon), and S.-B. Cools,
C. Gershenson, B. D'Hooghe, "Self-organizing traffic lights: a realistic
simulation", in *Advances in Applied Self-Organizing Systems*, Springer
(2008) 41-50 (the rules in metres and seconds). Every ``interval`` seconds:

1. each red phase's counter ``kappa`` grows by the number of vehicles
   approaching its red approaches within ``far`` m, times ``interval``
   (vehicle-seconds); when a counter reaches ``threshold`` the light switches
   to that phase (the largest counter if several), and the counter is reset
   when its phase turns green;
2. a green lasts at least ``min_green`` (the signal head enforces it);
3. platoon rule: no switch while a few vehicles (more than zero, at most
   ``platoon_size``) approach the green within ``near`` m, so the tail of a
   platoon is not cut; a larger group does not hold the light;
4. if no vehicle approaches the green within ``far`` m and one approaches a
   red, switch at once (after the minimum).

Cools et al.'s rules 5 and 6 (switch when the exit is blocked just beyond the
junction; all red when both are) are not implemented: the signal head has no
all-red hold state. The counter counts each vehicle every ``interval``, as
Gershenson counts cars every time step.

Sources: ``detectors`` (the lane-area detector of each approach counts over
``far``, a second one over ``near``), ``perfect`` and ``v2i`` (the vehicles
known within the same distances).
"""

from __future__ import annotations

import attrs
import numpy as np

from .. import validate as v
from ..params import V2IParams
from ..scenario import Junction
from .actuated import ActuatedController, check_window
from .base import Decision, JunctionView


@attrs.frozen(kw_only=True)
class SOTLParams:
    """Parameters of :class:`SOTL`.

    Attributes
    ----------
    threshold : float
        veh*s, counter value that switches the light (Gershenson's theta).
    min_green : float
        s, shortest green (phi_min; Cools et al.'s u).
    max_green : float
        s, longest green; ``inf`` (the default) for none, as in SOTL.
    far : float
        m, vehicles approaching within this distance are counted (Cools et
        al.'s d).
    near : float
        m, the platoon-rule distance (Cools et al.'s r, Gershenson's omega).
    platoon_size : int
        veh, at most this many vehicles near the green hold it (m / mu).
    interval : float
        s, period of the decisions (and of the counting).
    """

    threshold: float = attrs.field(default=40.0, validator=v.non_negative)  # veh*s
    min_green: float = attrs.field(default=10.0, validator=v.positive)  # s
    max_green: float = attrs.field(default=float("inf"), validator=v.positive_or_inf)  # s
    far: float = attrs.field(default=100.0, validator=v.positive_or_inf)  # m
    near: float = attrs.field(default=25.0, validator=v.positive)  # m
    platoon_size: int = attrs.field(default=3, validator=v.non_negative_int)  # veh
    interval: float = attrs.field(default=1.0, validator=v.positive)  # s

    def __attrs_post_init__(self) -> None:
        check_window(self)


class SOTL(ActuatedController):
    """Self-organising (sotl-platoon) control of one junction (see the module docstring).

    Parameters
    ----------
    junction : Junction
    params : V2IParams
        Uses ``yellow_duration`` and ``all_red_duration``.
    **options
        Fields of :class:`SOTLParams`.
    """

    Params = SOTLParams
    sources = frozenset({"detectors", "perfect", "v2i"})
    default_source = "detectors"
    #: The view's aggregates it reads (the detectors compute only those).
    reads = frozenset({"count", "near"})

    def __init__(self, junction: Junction, params: V2IParams | None = None, **options) -> None:
        super().__init__(junction, params, **options)
        #: veh*s per phase, reset when the phase turns green.
        self.kappa = np.zeros(len(junction.phases))
        self._green = None

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """Apply the SOTL rules at ``t`` (s): the red phases' counters (veh*s) against ``threshold``, or None."""
        n = len(self.junction.phases)
        if view.phase != self._green:  # a new green: its counter starts again
            self._green = view.phase
            self.kappa[view.phase] = 0.0
        count = view.count if view.count is not None else np.zeros(self._phase_of.size)
        near = view.near if view.near is not None else np.zeros(self._phase_of.size)
        per_phase = np.bincount(self._phase_of, weights=count, minlength=n)
        red = np.arange(n) != view.phase
        self.kappa[red] += per_phase[red] * self.interval
        if view.in_clearance or view.phase_age < self.p.min_green:
            return None
        green_near = near[self._phase_of == view.phase].sum()
        green_far = per_phase[view.phase]
        waiting = red & (per_phase > 0)
        # rule 4: an empty green gives way to any vehicle at a red
        if green_far == 0 and waiting.any():
            return Decision(phase=self._pick(red, per_phase))
        # rule 3: do not cut a small platoon crossing on green
        if 0 < green_near <= self.p.platoon_size:
            return None
        due = red & (self.kappa >= self.p.threshold)
        if due.any():
            return Decision(phase=self._pick(due, self.kappa))
        return None

    @staticmethod
    def _pick(mask: np.ndarray, score: np.ndarray) -> int:
        """The phase among ``mask`` with the largest ``score`` (lowest index among ties)."""
        s = np.where(mask, score, -np.inf)
        return int(np.argmax(s))
