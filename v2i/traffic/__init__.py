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


def _lookup(name: str):
    if name not in BACKENDS:
        from ..plugins import load_plugins

        load_plugins()
    try:
        return BACKENDS[name]
    except KeyError:
        raise unknown_name("traffic backend", name, BACKENDS) from None


def backend_class(name: str) -> type:
    """The class registered as ``name`` (imports it: the heavy import happens here)."""
    factory = _lookup(name)
    if isinstance(factory, type):
        return factory
    if factory is _ca:
        from .ca import CellularAutomaton

        return CellularAutomaton
    if factory is _sumo:
        from .sumo import SumoBackend

        return SumoBackend
    return factory


def make_backend(name: str, **kwargs) -> TrafficBackend:
    """Instantiate the traffic backend registered as ``name``."""
    factory = _lookup(name)
    return factory(**kwargs)


__all__ = [
    "BACKENDS", "COLORS", "GREEN", "RED", "YELLOW", "TrafficBackend", "TrafficCounts", "TripLog",
    "VehicleStates", "backend_class", "make_backend",
]
