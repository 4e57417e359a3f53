"""The contract of a V2I application protocol: what the composer calls, what it hands controllers.

A protocol is the software of the on-board units (OBUs) of the equipped
vehicles and of the road-side units (RSUs) of the equipped junctions: which
messages they exchange over the comm backend, and how an RSU builds its map
of the vehicles around it. The composer (:class:`v2i.simulation.Simulation`)
drives it, one application tick at a time (every ``Simulation.tick`` s):

1. :meth:`V2IProtocol.observe` with the vehicles' GPS fixes of the tick;
2. :meth:`V2IProtocol.receive` with what the comm backend delivered, then
   :meth:`V2IProtocol.tick` (periodic sends), then :meth:`receive` again with
   what that caused within the instant;
3. the controllers of the equipped junctions read the RSU maps through
   :meth:`known_vehicles` / :meth:`synchronised` (the ``v2i`` information
   source), or all maps at once through :meth:`table` (batch decisions);
4. a controller that elects a vehicle hands the election to
   :meth:`elected`; whatever green requests the protocol derives from it
   (at once, or when a message arrives) come out of :meth:`take_requests`
   and go to the signal heads.

Nodes are numbered as in :mod:`v2i.types`: RSU ``j`` is node ``j`` (its
junction index), vehicle ``i`` (trip row) is node ``VEHICLE_BASE + i``.
Every array is columnar (one row per vehicle or message), never one Python
object per vehicle. A protocol imports only :mod:`v2i.types` and the other
shared modules (parameters, scenario), never a traffic, comm or control
module: the comm backend it sends through is passed to each call.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..params import V2IParams
from ..scenario import Network
from ..types import Delivered, KnownTable, KnownVehicles, VehicleStates


@runtime_checkable
class V2IProtocol(Protocol):
    """The OBU and RSU applications of one run.

    Attributes
    ----------
    name : str
        Registry name (``"paper"``, ``"bsm"``), recorded in the result.

    Notes
    -----
    A protocol may say which columns of :class:`~v2i.types.VehicleStates`
    its :meth:`observe` reads with a class attribute ``reads`` (a frozenset
    of ``x``, ``y``, ``speed``, ``edge``, ``pos``): the traffic backend is
    then asked for those only (and the positions, for the radio), so SUMO
    reads less; the other columns hold nan (``edge``: -1). A protocol that
    does not define it, or a subclass that does not define it again, gets
    every column (:func:`v2i.simulation.protocol_reads`).

    A protocol may also define ``expect_duration(duration_s)``: the
    Simulation calls it after :meth:`attach` with the run's duration (s),
    which the built-in protocols use to start their compiled kernels early
    in a run long enough to repay them (docs/protocols.md, "Compiled
    kernels"). It is not a member of the Protocol, so a protocol without
    it is still one.
    """

    name: str

    def attach(
        self,
        network: Network,
        equipped: np.ndarray,
        n_trips: int,
        params: V2IParams,
        rng: np.random.Generator,
        tick: float,
        *,
        app_rng: np.random.Generator | None = None,
    ) -> None:
        """Start fresh: RSUs at the junctions ``equipped`` (indices), ``n_trips`` possible vehicles.

        ``rng`` is the control stream (RSU timers); ``app_rng``, when given,
        the application stream of the vehicles' own timers (report phases).

        ``tick`` (s) is the composer's application tick: a message due within a
        tick is handed to the comm backend with its own ``sent`` time.
        """
        ...

    def observe(self, vehicles: VehicleStates, t: float) -> None:
        """GPS fixes at ``t`` (s) of the vehicles now in the network (rows with ``equipped`` run an OBU)."""
        ...

    def tick(self, comm: Any, t: float) -> None:
        """Periodic work at ``t``: beacons, reports, connections, expiry of the maps."""
        ...

    def receive(self, delivered: Delivered, comm: Any, t: float) -> None:
        """Handle what the comm backend delivered by ``t`` (answers go out through ``comm``)."""
        ...

    def elected(self, comm: Any, junctions: np.ndarray, vehicles: np.ndarray, t: float) -> None:
        """The controllers of ``junctions[i]`` elected vehicle ``vehicles[i]`` (trip row) at ``t``."""
        ...

    def take_requests(self) -> list[tuple[int, int, float]]:
        """Green requests since the last call: (junction index, incoming edge index, time s)."""
        ...

    def known_vehicles(self, junction: int, t: float) -> KnownVehicles:
        """The RSU map of ``junction`` as a controller's observation."""
        ...

    def synchronised(self, junction: int, t: float) -> bool:
        """Whether every record of the junction's map is recent enough to decide on."""
        ...

    def table(self, t: float) -> KnownTable:
        """Every RSU map in one table (for controllers that decide for all junctions at once)."""
        ...

    def stats(self) -> dict[str, Any]:
        """Application-level counters (JSON-able), recorded as ``protocol_extra`` in the result."""
        ...


class RsuMapViews:
    """The controller-facing views of a protocol whose RSUs are one :class:`~v2i.protocols.paper.intersection.IntersectionApp`.

    Both shipped protocols keep every RSU's map in one such object (its
    attribute name is the protocol's ``_rsu_side``); the controllers' views
    of those maps are the same whatever messages filled them, so they are
    written once here.
    """

    _rsu_side: str

    def _rsus(self) -> Any:
        return getattr(self, self._rsu_side)

    def known_vehicles(self, junction: int, t: float) -> KnownVehicles:
        """The RSU map of ``junction`` at ``t`` (s) as a controller's observation."""
        return self._rsus().known_vehicles(junction, t)

    def synchronised(self, junction: int, t: float) -> bool:
        """Whether every record of the junction's map is recent enough at ``t`` (s) to decide on."""
        return self._rsus().synchronised(junction, t)

    def table(self, t: float) -> KnownTable:
        """Every RSU map at ``t`` (s) in one table (for controllers that decide for all junctions at once)."""
        return self._rsus().table(t)

    def malformed_rejected(self) -> dict[str, int]:
        """Malformed messages the RSUs rejected, by reason (:mod:`v2i.protocols.screen`)."""
        return self._rsus().screen.counts()
