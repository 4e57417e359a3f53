"""Values every layer may import: vehicle states, what a junction knows, messages, colours.

The layers of a run (traffic, comm, the V2I application protocol, control)
never import one another; what two of them exchange is defined here, so that
each side depends only on this module (and on :mod:`v2i.scenario`,
:mod:`v2i.params`, :mod:`v2i.errors`). The composer
(:mod:`v2i.simulation`) hands these values from one layer to the next.

* Traffic -> everyone: :class:`VehicleStates` (struct of numpy arrays) and the
  signal colours.
* Protocol / sources -> control: :class:`KnownVehicles`, :class:`KnownTable`
  (every junction's known vehicles in one table, for batch decisions) and
  :class:`JunctionView` (with :class:`Zones` and :class:`DetectorReadings`).
* Protocol <-> comm: message batches (:data:`MESSAGE_DTYPE`, :func:`messages`,
  :class:`Kind`), connection events (:data:`EVENT_DTYPE`, :class:`Event`),
  :class:`Delivered` and the node numbering (:data:`VEHICLE_BASE`).
"""

from __future__ import annotations

from enum import IntEnum

import attrs
import numpy as np

from . import validate as v
from .errors import ConfigError
from .scenario import Junction

# -- traffic -------------------------------------------------------------------

#: Signal colours, as in SUMO's state strings and the trace contract.
GREEN, YELLOW, RED = "G", "y", "r"
COLORS = (GREEN, YELLOW, RED)


@attrs.frozen(kw_only=True)
class VehicleStates:
    """Vehicles in the network at the current time (struct of arrays).

    Attributes
    ----------
    id : ndarray of int64
        Row of the vehicle in the run's :class:`~v2i.scenario.Trips`.
    x, y : ndarray of float
        m, position (front bumper).
    speed : ndarray of float
        m/s.
    edge : ndarray of int32
        Index of the current edge in ``network.edges``.
    pos : ndarray of float
        m from the start of the current edge.
    equipped : ndarray of bool
    depart_time : ndarray of float
        s, time the vehicle was inserted into the network.
    """

    id: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    edge: np.ndarray
    pos: np.ndarray
    equipped: np.ndarray
    depart_time: np.ndarray

    def __len__(self) -> int:
        return int(self.id.size)

    @classmethod
    def empty(cls) -> VehicleStates:
        """No vehicle (zero-length columns of the right dtypes)."""
        f = np.zeros(0)
        return cls(
            id=np.zeros(0, np.int64),
            x=f,
            y=f,
            speed=f,
            edge=np.zeros(0, np.int32),
            pos=f,
            equipped=np.zeros(0, bool),
            depart_time=f,
        )


#: The columns of :class:`VehicleStates` a reader may ask a traffic backend
#: for (``TrafficBackend.vehicles(columns=...)``); ``id``, ``equipped`` and
#: ``depart_time`` come with every read.
VEHICLE_COLUMNS = frozenset({"x", "y", "speed", "edge", "pos"})


# -- what a junction knows (sources and protocols -> controllers) -----------------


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
        """No known vehicle (zero-length columns of the right dtypes)."""
        z = np.zeros(0)
        return cls(
            id=np.zeros(0, np.int64),
            approach=np.zeros(0, int),
            distance=z,
            approaching=np.zeros(0, bool),
            speed=z,
            age=z,
        )

    def __len__(self) -> int:
        return int(self.id.size)


def _far(inst, attr, value) -> None:
    v.positive_or_inf(inst, attr, value)
    if value < inst.near:
        raise ConfigError(f"{attr.name} must be >= near ({inst.near:g} m), got {value!r}")


@attrs.frozen(kw_only=True)
class Zones:
    """Where along each approach a controller looks, in metres upstream of the stop line.

    The same zones apply to every information source, so that two sources
    differ only in what they know, not in where they look: the ``detectors``
    source places an induction loop ``near`` m upstream of the stop line and a
    lane-area detector over the last ``far`` m; ``perfect`` and ``v2i`` count
    the vehicles they know within the same distances.

    Attributes
    ----------
    near : float
        m, position of the induction loop upstream of the stop line; the
        *near* count is of vehicles between it and the stop line.
    far : float
        m, length of the lane-area detector (the *count* and *queue* zone);
        ``inf`` covers the whole edge.
    halt_speed : float
        m/s, a vehicle slower than this is halting (queued); 0.1 m/s is the
        threshold of SUMO's halting counts (``getLastStepHaltingNumber``).
    """

    near: float = attrs.field(default=40.0, validator=v.positive)  # m
    far: float = attrs.field(default=100.0, validator=_far)  # m
    halt_speed: float = attrs.field(default=0.1, validator=v.positive)  # m/s


@attrs.frozen(kw_only=True)
class DetectorReadings:
    """Per approach (``junction.incoming`` order), what the detectors of the ``detectors`` source report.

    Attributes
    ----------
    passages : ndarray of int64
        Vehicles that crossed the induction loop since the start of the run.
    gap : ndarray of float
        s since the loop was last occupied (0 while a vehicle is over it; inf
        if never).
    occupancy : ndarray of float
        Share of the traffic steps of the last ``window`` seconds during which
        the loop was occupied, in [0, 1].
    window : float
        s, averaging window of ``occupancy``.
    """

    passages: np.ndarray
    gap: np.ndarray
    occupancy: np.ndarray
    window: float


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
    count : ndarray of float, optional
        Per approach, vehicles approaching within ``zones.far`` of the stop line
        (known vehicles, or the lane-area detector's count).
    near : ndarray of float, optional
        Per approach, vehicles approaching within ``zones.near``.
    queue : ndarray of float, optional
        Per approach, halting vehicles within ``zones.far`` (veh).
    out_queue : ndarray of float, optional
        Per outgoing edge (``junction.outgoing`` order), halting vehicles
        within ``zones.far`` of that edge's end, i.e. the queue the junction's
        traffic joins downstream. None where the source cannot know it (the
        RSU hears nothing 500 m downstream).
    out_count : ndarray of float, optional
        Per outgoing edge, vehicles within ``zones.far`` of that edge's end,
        moving or not (None where ``out_queue`` is None).
    turning : ndarray of float, optional
        ``(incoming, outgoing)`` turning fractions (rows sum to 1 where the
        approach has an exit).
    detectors : DetectorReadings, optional
        Loop readings, with the ``detectors`` source only.
    zones : Zones, optional
        The zones ``count``, ``near`` and ``queue`` refer to.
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
    count: np.ndarray | None = None
    near: np.ndarray | None = None
    queue: np.ndarray | None = None
    out_queue: np.ndarray | None = None
    out_count: np.ndarray | None = None
    turning: np.ndarray | None = None
    detectors: DetectorReadings | None = None
    zones: Zones | None = None


@attrs.frozen(kw_only=True)
class KnownTable:
    """Every junction's known vehicles in one table (struct of arrays), for batch decisions.

    Rows are sorted by junction (``owner``); what :class:`KnownVehicles` gives
    of one junction, this gives of all at once, so a controller class that
    decides for many junctions in one call (``decide_batch``) needs no loop.

    Attributes
    ----------
    owner : ndarray of int64
        Index (into ``network.junctions``) of the junction that knows the vehicle.
    approach : ndarray of int
        Index into that junction's ``incoming`` (-1: none).
    distance : ndarray of float
        m, distance to the junction.
    approaching : ndarray of bool
    vehicle : ndarray of int64
        Trip row of the vehicle.
    synchronised : ndarray of bool
        Per junction of the network, as :attr:`JunctionView.synchronised`.
    """

    owner: np.ndarray
    approach: np.ndarray
    distance: np.ndarray
    approaching: np.ndarray
    vehicle: np.ndarray
    synchronised: np.ndarray

    def __len__(self) -> int:
        return int(self.owner.size)


# -- messages (protocols <-> comm) ------------------------------------------------

#: First node id of vehicles; RSU ids are below it.
VEHICLE_BASE = 1 << 20


class Kind(IntEnum):
    """Application message kinds of the V2I application protocols (docs/model.md, "The election loop"; docs/protocols.md)."""

    BEACON = 1  # RSU -> all, UDP: address and junction coordinates
    REPORT = 2  # vehicle -> RSU, TCP: timestamped position
    ELECTED = 3  # RSU -> vehicle, TCP: "you are elected"
    REQUEST = 4  # vehicle -> RSU, TCP: green for my edge
    DATA = 5  # anything else (validation traffic, user applications)
    BSM = 6  # vehicle -> all, UDP: Basic Safety Message (protocol ``bsm``)


MESSAGE_DTYPE = np.dtype(
    [
        ("kind", "i1"),
        ("src", "i8"),  # sending node
        ("dst", "i8"),  # receiving node (-1: broadcast)
        ("conn", "i8"),  # TCP connection id (-1: UDP)
        ("size", "i4"),  # B, application payload
        ("sent", "f8"),  # s, handed to the stack by the application
        ("recv", "f8"),  # s, handed to the peer application (set by the backend)
        ("x", "f8"),  # m, payload: a position
        ("y", "f8"),  # m
        ("stamp", "f8"),  # s, payload: GPS time of the position
        ("value", "i8"),  # payload: e.g. the edge of a request
        ("speed", "f8"),  # m/s, payload: the sender's speed (GPS), nan if not given
        # Authentication (v2i.security; zero when the run has none): the signer's node id, its
        # per-signer counter, and the simulated signature (0: unsigned).
        ("signer", "i8"),
        ("nonce", "i8"),
        ("token", "i8"),
    ]
)


class Event(IntEnum):
    """Connection life-cycle events."""

    ESTABLISHED = 1  # handshake done; both ends may send
    FAILED = 2  # handshake gave up (peer unreachable)
    CLOSED = 3  # closed by the peer, or broken (retransmissions exhausted, node gone)


EVENT_DTYPE = np.dtype([("conn", "i8"), ("event", "i1"), ("t", "f8"), ("src", "i8"), ("dst", "i8")])


def messages(n: int, **fields) -> np.ndarray:
    """A batch of ``n`` messages with the given fields (scalars broadcast).

    Unset fields: ``dst = conn = -1``, ``recv = speed = nan``, the rest zero.
    """
    out = UNSET.repeat(n)  # the unset row's bytes, n times: one copy, not one pass per default
    for k, val in fields.items():
        out[k] = val
    return out


#: One message with every field unset (:func:`messages`' defaults), to copy from.
UNSET = np.zeros(1, dtype=MESSAGE_DTYPE)
UNSET["dst"] = UNSET["conn"] = -1
UNSET["recv"] = UNSET["speed"] = np.nan


@attrs.frozen
class Delivered:
    """What :meth:`CommBackend.advance` hands back, each sorted by time.

    ``messages`` holds one row per (message, receiver): a broadcast heard by
    three nodes gives three rows, with ``dst`` set to each receiver.
    """

    messages: np.ndarray
    events: np.ndarray

    @classmethod
    def empty(cls) -> Delivered:
        """Nothing delivered (no message, no event)."""
        return cls(np.zeros(0, MESSAGE_DTYPE), np.zeros(0, EVENT_DTYPE))
