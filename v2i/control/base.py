"""The controller contract: an observation in, a decision out.

A controller instance drives one junction. The Simulation asks it to
:meth:`Controller.decide` every :attr:`Controller.interval` seconds with a
:class:`JunctionView`; the answer is applied by the junction's
:class:`~v2i.control.signal.SignalHead`, which enforces the minimum and
maximum state durations and the yellow / all-red clearance, so no controller
can break safety (P1) or the timing rules.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import attrs
import numpy as np

# The values a controller reads live in v2i.types (shared with the sources and
# the protocols); they are re-exported here for the controllers' authors.
from ..scenario import Junction
from ..types import DetectorReadings, JunctionView, KnownVehicles, Zones

__all__ = [
    "Controller",
    "Decision",
    "DetectorReadings",
    "JunctionView",
    "KnownVehicles",
    "SignalTiming",
    "Zones",
    "approach_phases",
    "green_timing",
    "program_timing",
]


@attrs.frozen(kw_only=True)
class Decision:
    """A controller's answer.

    Attributes
    ----------
    phase : int or None
        Phase that should be green (switch to it if the rules allow; the
        current one means hold).
    elect : int or None
        Election protocol only: the vehicle (trip row) to which the RSU sends
        the "elected" message; that vehicle's request then sets the phase.
    """

    phase: int | None = None
    elect: int | None = None


@attrs.frozen(kw_only=True)
class SignalTiming:
    """Timing rules a :class:`~v2i.control.signal.SignalHead` enforces.

    Attributes
    ----------
    min_state : float
        s, a state (green onset to next green onset) lasts at least this long.
    max_state : tuple of float
        s, per phase: a state this old is switched to the next phase.
    yellow, all_red : float
        s, clearance between two greens.
    yellows, all_reds : tuple of float, optional
        s, per phase: the clearance after that phase's green, where it differs
        between phases (a SUMO program's own yellows); overrides ``yellow`` /
        ``all_red``.
    """

    min_state: float
    max_state: tuple[float, ...] = attrs.field(converter=tuple)
    yellow: float
    all_red: float = 0.0
    yellows: tuple[float, ...] | None = None
    all_reds: tuple[float, ...] | None = None

    @property
    def clearance(self) -> float:
        """s, yellow plus all-red between two states."""
        return self.yellow + self.all_red

    def yellow_after(self, phase: int) -> float:
        """s, yellow after phase ``phase``'s green."""
        return self.yellow if self.yellows is None else self.yellows[phase]

    def all_red_after(self, phase: int) -> float:
        """s, all-red after phase ``phase``'s yellow."""
        return self.all_red if self.all_reds is None else self.all_reds[phase]

    def clearance_after(self, phase: int) -> float:
        """s, yellow plus all-red after phase ``phase``."""
        return self.yellow_after(phase) + self.all_red_after(phase)


@runtime_checkable
class Controller(Protocol):
    """Drives one junction's light."""

    #: s, period of :meth:`decide` calls (inf: never called, open loop).
    interval: float
    timing: SignalTiming
    #: Information sources this controller can read.
    sources: frozenset[str]
    # Optional: ``reads``, the aggregates of the view among
    # v2i.control.sources.SOURCE_FIELDS the controller reads (None or absent:
    # all). The ``detectors`` source computes only those (docs/controllers.md).

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """The decision at ``t`` (s) from the junction's ``view``, or None to keep the light as it runs."""
        ...


def phase_pressure(junction: Junction, weights: np.ndarray) -> np.ndarray:
    """Per phase, the sum of ``weights`` (one per approach) over the approaches green in it.

    An approach green in several phases (a SUMO program's turn phases)
    counts in each.
    """
    w = np.asarray(weights, float)
    if not junction.links:  # each approach in exactly one phase
        return np.bincount(approach_phases(junction), weights=w, minlength=len(junction.phases))
    return junction.green_matrix.astype(float) @ w


def approach_phases(junction: Junction) -> np.ndarray:
    """Index of the phase that gives each approach (``junction.incoming`` order) green."""
    return np.array([junction.phase_of(e) for e in junction.incoming], dtype=np.int64)


def green_timing(
    junction: Junction, min_green: float, max_green: float, yellow: float, all_red: float = 0.0
) -> SignalTiming:
    """Timing rules from green times: a state is its green plus the clearance.

    Parameters
    ----------
    min_green, max_green : float
        s, shortest and longest green (``max_green`` may be ``inf``).
    yellow, all_red : float
        s, clearance after each green.
    """
    clearance = yellow + all_red
    return SignalTiming(
        min_state=min_green + clearance,
        max_state=(max_green + clearance,) * len(junction.phases),
        yellow=yellow,
        all_red=all_red,
    )


def program_timing(junction: Junction) -> SignalTiming:
    """The junction's open-loop program as timing rules (each state runs to its end)."""
    first = junction.phases[0]
    per_phase = any((p.yellow, p.all_red) != (first.yellow, first.all_red) for p in junction.phases)
    return SignalTiming(
        min_state=min(p.state_duration for p in junction.phases),
        max_state=tuple(p.state_duration for p in junction.phases),
        yellow=first.yellow,
        all_red=first.all_red,
        yellows=tuple(p.yellow for p in junction.phases) if per_phase else None,
        all_reds=tuple(p.all_red for p in junction.phases) if per_phase else None,
    )
