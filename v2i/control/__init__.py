"""Signal controllers and their registry.

``CONTROLLERS`` maps a name to a factory ``(junction, params, **options) ->
Controller``; a new controller is one class plus one line here.
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import unknown_name
from .base import Controller, Decision, JunctionView, KnownVehicles, SignalTiming, program_timing
from .election import Election, elect, leads
from .fixed import FixedCycle
from .signal import SignalHead

CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "fixed": FixedCycle,
    "election": Election,
}


def controller_class(name: str):
    """The factory registered as ``name`` (UnknownBackend with a suggestion otherwise)."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise unknown_name("controller", name, CONTROLLERS) from None


__all__ = [
    "CONTROLLERS", "Controller", "Decision", "Election", "FixedCycle", "JunctionView", "KnownVehicles",
    "SignalHead", "SignalTiming", "controller_class", "elect", "leads", "program_timing",
]
