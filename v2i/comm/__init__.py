"""Communication backends (radio channel + UDP/TCP stack) and their registry."""

from __future__ import annotations

from collections.abc import Callable

from ..errors import unknown_name
from .base import (
    EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommBackend, CommStats, Delivered, Event, Kind, messages,
)
from .event import EventLevel80211p
from .ideal import IdealComm
from .statistical import Statistical80211p

BACKENDS: dict[str, Callable[..., CommBackend]] = {"ideal": IdealComm}
BACKENDS["statistical"] = Statistical80211p
BACKENDS["event"] = EventLevel80211p


def _lookup(name: str):
    if name not in BACKENDS:
        from ..plugins import load_plugins

        load_plugins()
    try:
        return BACKENDS[name]
    except KeyError:
        raise unknown_name("comm backend", name, BACKENDS) from None


def backend_class(name: str) -> type:
    """The class registered as ``name``."""
    return _lookup(name)


def make_backend(name: str, **kwargs) -> CommBackend:
    """Instantiate the comm backend registered as ``name``."""
    factory = _lookup(name)
    return factory(**kwargs)


__all__ = [
    "BACKENDS", "EVENT_DTYPE", "backend_class", "MESSAGE_DTYPE", "VEHICLE_BASE", "CommBackend", "CommStats", "Delivered",
    "Event", "EventLevel80211p", "IdealComm", "Statistical80211p", "Kind", "make_backend", "messages",
]
