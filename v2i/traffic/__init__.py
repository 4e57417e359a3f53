"""Traffic backends and their registry.

``BACKENDS`` maps a name to a zero-argument factory (a class, or a function
that imports a heavy dependency lazily), so ``import v2i`` stays light.
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import unknown_name
from .base import COLORS, GREEN, RED, YELLOW, TrafficBackend, TrafficCounts, TripLog, VehicleStates


def _ca(**kwargs) -> TrafficBackend:
    from .ca import CellularAutomaton

    return CellularAutomaton(**kwargs)


def _sumo(**kwargs) -> TrafficBackend:
    from .sumo import SumoBackend

    return SumoBackend(**kwargs)


BACKENDS: dict[str, Callable[..., TrafficBackend]] = {"ca": _ca, "sumo": _sumo}


def make_backend(name: str, **kwargs) -> TrafficBackend:
    """Instantiate the traffic backend registered as ``name``."""
    try:
        factory = BACKENDS[name]
    except KeyError:
        raise unknown_name("traffic backend", name, BACKENDS) from None
    return factory(**kwargs)


__all__ = [
    "BACKENDS", "COLORS", "GREEN", "RED", "YELLOW", "TrafficBackend", "TrafficCounts", "TripLog",
    "VehicleStates", "make_backend",
]
