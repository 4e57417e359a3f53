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

from ..scenario import Junction


@attrs.frozen(kw_only=True)
class KnownVehicles:
    """Vehicles a junction knows of (struct of arrays), from one information source.

    Attributes
    ----------
    id : ndarray of int64
        Trip row of each vehicle.
    approach : ndarray of int
        Index into ``junction.incoming`` of the approach the vehicle is on or
        closest to by direction (-1: none).
    distance : ndarray of float
        m, distance to the junction (the traffic light).
    approaching : ndarray of bool
        True while the vehicle comes closer, False once it leaves.
    speed : ndarray of float
        m/s, nan where the source does not say.
    age : ndarray of float
        s, age of the information (0 for ground truth).
    """

    id: np.ndarray
    approach: np.ndarray
    distance: np.ndarray
    approaching: np.ndarray
    speed: np.ndarray
    age: np.ndarray

    @classmethod
    def empty(cls) -> KnownVehicles:
        z = np.zeros(0)
        return cls(id=np.zeros(0, np.int64), approach=np.zeros(0, int), distance=z,
                   approaching=np.zeros(0, bool), speed=z, age=z)

    def __len__(self) -> int:
        return int(self.id.size)


@attrs.frozen(kw_only=True)
class JunctionView:
    """What a controller sees of its junction at time ``t``.

    Attributes
    ----------
    junction : Junction
    t : float
        s, current time.
    phase : int
        Index of the current state's phase (during a clearance, the phase
        being cleared).
    phase_age : float
        s since the current state's green onset.
    in_clearance : bool
        A yellow / all-red towards ``next_phase`` is running.
    next_phase : int or None
    vehicles : KnownVehicles
    synchronised : bool
        For the ``v2i`` source: every vehicle in the RSU map was heard within
        ``map_timeout``. Always True for ground truth.
    source : str
        Name of the information source (``"v2i"``, ``"perfect"``, ...).
    """

    junction: Junction
    t: float
    phase: int
    phase_age: float
    in_clearance: bool
    next_phase: int | None
    vehicles: KnownVehicles
    synchronised: bool = True
    source: str = "v2i"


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
    """

    min_state: float
    max_state: tuple[float, ...] = attrs.field(converter=tuple)
    yellow: float
    all_red: float = 0.0

    @property
    def clearance(self) -> float:
        return self.yellow + self.all_red


@runtime_checkable
class Controller(Protocol):
    """Drives one junction's light."""

    #: s, period of :meth:`decide` calls (inf: never called, open loop).
    interval: float
    timing: SignalTiming
    #: Information sources this controller can read.
    sources: frozenset[str]

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        ...


def program_timing(junction: Junction) -> SignalTiming:
    """The junction's open-loop program as timing rules (each state runs to its end)."""
    first = junction.phases[0]
    return SignalTiming(
        min_state=min(p.state_duration for p in junction.phases),
        max_state=tuple(p.state_duration for p in junction.phases),
        yellow=first.yellow,
        all_red=first.all_red,
    )
