"""The traffic-backend contract: what every traffic model offers the Simulation.

State is columnar: :class:`VehicleStates` is a struct of numpy arrays, one row
per vehicle in the network, never one Python object per vehicle.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import attrs
import numpy as np

from ..scenario import Scenario, Trips

# Vehicle states and colours are read by every layer: they live in v2i.types.
from ..types import COLORS, GREEN, RED, VEHICLE_COLUMNS, YELLOW, VehicleStates

__all__ = [
    "COLORS",
    "GREEN",
    "RED",
    "YELLOW",
    "TrafficBackend",
    "TrafficCounts",
    "VEHICLE_COLUMNS",
    "TripLog",
    "VehicleStates",
]


@attrs.frozen(kw_only=True)
class TrafficCounts:
    """Vehicle counts at the current time.

    ``inserted = ended + running`` at every step (conservation); ``waiting``
    counts vehicles whose departure time has passed but that could not enter.
    """

    inserted: int
    ended: int
    running: int
    waiting: int


@attrs.frozen(kw_only=True)
class TripLog:
    """Per-trip times, one row per row of the run's Trips (nan where not yet).

    Attributes
    ----------
    inserted : ndarray of float
        s, insertion time (>= the scheduled departure).
    arrived : ndarray of float
        s, arrival time (the vehicle left the network at its destination's end).
    """

    inserted: np.ndarray
    arrived: np.ndarray


@runtime_checkable
class TrafficBackend(Protocol):
    """A traffic model the Simulation can drive.

    Lifecycle: ``load`` once, then ``set_signal``/``step``/``vehicles`` in a
    loop, then ``close``. Times are simulated seconds from 0.
    """

    name: str
    #: What the backend can do, e.g. ``{"detectors", "lane_change", "routing"}``.
    capabilities: frozenset[str]

    def load(self, scenario: Scenario, trips: Trips, rng: np.random.Generator) -> None:
        """Build the network and schedule the trips; time is 0 after this."""
        ...

    @property
    def time(self) -> float:
        """s, current simulated time."""
        ...

    def step(self, dt: float) -> None:
        """Advance the traffic by ``dt`` seconds (insertions, moves, arrivals)."""
        ...

    def vehicles(self, columns: frozenset[str] | None = None, *, equipped_only: bool = False) -> VehicleStates:
        """Vehicles in the network now.

        What the caller will read, so that a backend whose reads cost (SUMO)
        reads only that: ``columns``, a subset of :data:`VEHICLE_COLUMNS`
        (None: all), and ``equipped_only``, only the equipped vehicles' rows.
        Both are a floor, not a ceiling: a backend that holds the whole
        state (the automaton) may return every column and every row, and a
        column not asked for may hold anything (nan). Callers select rows
        by ``equipped`` themselves. A backend written before these
        arguments existed (``vehicles(self)``) is called without them.
        """
        ...

    def set_signal(self, junction: str, state: Mapping[str, str], links: str | None = None) -> None:
        """Show ``state`` (incoming edge id -> ``"G"``/``"y"``/``"r"``) at ``junction``.

        ``links`` is given for a light read from a SUMO network: its state
        string over ``Junction.links`` (SUMO's letters); a backend may use it
        for per-movement signals, or go by ``state``.
        """
        ...

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far (:class:`TrafficCounts`)."""
        ...

    def trip_log(self) -> TripLog:
        """Insertion and arrival times (s) of every trip so far (:class:`TripLog`, nan where not yet)."""
        ...

    def close(self) -> None:
        """Release resources; safe to call twice."""
        ...
