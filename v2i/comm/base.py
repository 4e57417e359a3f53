"""The communication-backend contract, messages as columnar batches.

Nodes are integers. The Simulation numbers RSUs ``0 .. n_rsu - 1`` (the index
of their junction) and vehicles ``VEHICLE_BASE + trip row``. A node exists
from the first :meth:`CommBackend.update_positions` that lists it until the
first one that does not (the vehicle left the network); frames to or from a
node that does not exist are counted as dropped, never an error.

Application messages travel as rows of a structured numpy array of dtype
:data:`MESSAGE_DTYPE`. The backend reads ``src``, ``dst``, ``conn``, ``size``
and ``sent``, fills ``recv`` on delivery, and carries the other fields
(the payload) untouched. Connection life-cycle events come back as rows of
:data:`EVENT_DTYPE`.

Per-row send times
------------------
Applications with independent timers (an on-board unit reporting every
0.5 s from the moment its connection was established, an RSU beaconing at
a fixed phase) hand a batch at the call's time ``t`` in which a row's
``sent`` may be *later* than ``t``, by less than one application tick. The
row is handed to the stack at ``max(t, row["sent"])``, its *hand-over time*:

* :meth:`CommBackend.broadcast`, :meth:`CommBackend.unicast` and
  :meth:`CommBackend.send` queue each row until its hand-over time; the
  radio sees it (and the counters of :class:`CommStats` count it) only then,
  with the positions and connection states of that moment. A connection
  closed, or a node gone, before the hand-over time drops the row (counted).
* Rows with ``sent < t`` are taken at ``t``; a ``sent`` of nan is taken at
  ``t`` and set to ``t`` (so TCP delays stay defined); an infinite one is a
  counted drop.
* :meth:`CommBackend.advance` returns only what is delivered by ``until``:
  a row whose hand-over time is after ``until`` waits for a later call,
  even on the ideal channel (whose ``recv`` equals the hand-over time).
* Over one TCP connection and direction, messages reach the peer in the
  order of their hand-over times (ties: call order, then row order).
* The TCP delay counted is ``recv - sent``.

Calls themselves still come in time order (non-decreasing ``t``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import attrs
import numpy as np

# Messages, events and node numbering are shared with the V2I application
# protocols: they live in v2i.types and are re-exported here.
from ..types import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, Delivered, Event, Kind, messages

__all__ = [
    "EVENT_DTYPE",
    "MESSAGE_DTYPE",
    "VEHICLE_BASE",
    "CommBackend",
    "CommStats",
    "Delivered",
    "Event",
    "Kind",
    "handover_times",
    "messages",
]


def handover_times(msgs: np.ndarray, t: float) -> np.ndarray:
    """s, when each row of a batch given at ``t`` is handed to the stack: ``max(t, sent)``.

    A nan ``sent`` is taken at ``t`` (``fmax`` ignores nan); an infinite one stays
    infinite, which the backends count as a drop.
    """
    return np.fmax(float(t), msgs["sent"])


@attrs.define(kw_only=True)
class CommStats:
    """Counters of a comm backend since :meth:`CommBackend.attach`.

    Application-level counters (what the indicators of docs/indicators.md use):

    Attributes
    ----------
    udp_sent : int
        Datagrams handed to UDP by applications (a broadcast counts once),
        counted at their hand-over time ``max(t, sent)``, as are the other
        ``*_sent`` counters.
    udp_received : int
        Datagram receptions (a broadcast heard by three nodes counts three).
    tcp_sent, tcp_delivered : int
        Application messages handed to TCP / delivered in order to the peer.
    tcp_delay_sum : float
        s, sum over delivered TCP messages of (delivered - sent).
    tcp_bytes_sent_by_vehicles : int
        B, TCP application payload sent by vehicles.
    tcp_bytes_received_by_rsus : int
        B, TCP application payload delivered to RSUs.
    connections_opened, connections_established, connections_failed : int
    dropped : int
        Messages dropped without a reception (out of range, lost, no node, ...).
    extra : dict
        Model-specific counters (frames, collisions, retries, events, ...).
    """

    udp_sent: int = 0
    udp_received: int = 0
    tcp_sent: int = 0
    tcp_delivered: int = 0
    tcp_delay_sum: float = 0.0
    tcp_bytes_sent_by_vehicles: int = 0
    tcp_bytes_received_by_rsus: int = 0
    connections_opened: int = 0
    connections_established: int = 0
    connections_failed: int = 0
    dropped: int = 0
    extra: dict = attrs.field(factory=dict)


@runtime_checkable
class CommBackend(Protocol):
    """A model of the radio channel and the network stack (UDP, TCP).

    Calls come in time order: the Simulation calls ``update_positions`` then
    the send methods at time ``t``, then ``advance(t')`` for ``t' >= t`` to
    collect what has arrived by ``t'``. Rows of the send methods may carry a
    ``sent`` later than ``t`` (see the module docstring: they are handed to
    the stack at ``max(t, sent)``).

    Optional: a backend may define ``next_due() -> float`` (s), a time such
    that ``advance(until)`` for every ``until`` below it delivers nothing and
    changes nothing (no hand-over, no draw, no counter). The Simulation then
    skips the calls it knows to be empty; a backend without it, or one whose
    ``advance`` is overridden by a subclass or an instance attribute that does
    not define ``next_due`` too, gets every call. It is not a member of this
    Protocol, so backends written without it still satisfy ``isinstance``.
    """

    name: str
    #: e.g. ``{"range", "loss", "delay", "contention"}``.
    capabilities: frozenset[str]

    def attach(self, rsu_ids: np.ndarray, rsu_xy: np.ndarray, params, rng: np.random.Generator) -> None:
        """Start fresh with fixed RSU nodes (ids, (n, 2) positions in m)."""
        ...

    def update_positions(self, ids: np.ndarray, xy: np.ndarray, t: float) -> None:
        """The vehicle nodes present at ``t`` and their positions (m); absent ones are gone."""
        ...

    def broadcast(self, msgs: np.ndarray, t: float) -> None:
        """UDP broadcast of each row from ``msgs['src']`` to every node that hears it.

        Each row is handed to the stack at ``max(t, row['sent'])`` (s).
        """
        ...

    def unicast(self, msgs: np.ndarray, t: float) -> None:
        """UDP unicast of each row to ``msgs['dst']``, handed over at ``max(t, row['sent'])`` (s)."""
        ...

    def connect(self, src: np.ndarray, dst: np.ndarray, t: float) -> np.ndarray:
        """Open TCP connections ``src[i] -> dst[i]``; returns their ids (int64).

        An :attr:`Event.ESTABLISHED` (or ``FAILED``) event follows from
        :meth:`advance` once the handshake is over.
        """
        ...

    def send(self, msgs: np.ndarray, t: float) -> None:
        """Send each row over TCP connection ``msgs['conn']`` from ``msgs['src']`` to its peer.

        Each row is handed to TCP at ``max(t, row['sent'])`` (s); the rows of
        one connection and direction reach the peer in the order of those
        times (ties: call order, then row order).
        """
        ...

    def close(self, conns: np.ndarray, t: float) -> None:
        """Close connections (FIN); the peer gets an :attr:`Event.CLOSED`."""
        ...

    def advance(self, until: float) -> Delivered:
        """Run the model up to ``until`` (s); return what was delivered meanwhile.

        Nothing delivered after ``until`` is returned: rows still waiting
        for their hand-over time, or on the air, come with a later call.
        """
        ...

    def stats(self) -> CommStats:
        """Counters of the run so far (:class:`CommStats`: messages, bytes, delays in s, connections)."""
        ...
