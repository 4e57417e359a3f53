"""Open-loop fixed-cycle control: the scenario's own program, no observation."""

from __future__ import annotations

import math

from ..scenario import Junction
from .base import Decision, JunctionView, SignalTiming, program_timing


class FixedCycle:
    """Runs the junction's program (docs/scenarios.md: 42 s green + 3 s yellow per approach, 90 s cycle).

    Each state lasts exactly its programmed duration: the signal head's
    automatic switch at the maximum does all the work and :meth:`decide` is
    never called (``interval = inf``).
    """

    interval = math.inf
    sources = frozenset({"none"})
    default_source = "none"

    def __init__(self, junction: Junction, params=None) -> None:
        self.junction = junction
        self.timing: SignalTiming = program_timing(junction)

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """None: the open-loop program runs each state to its maximum duration (s)."""
        return None
