"""The ``paper`` protocol: UDP advertisements, TCP position reports, election message and request.

The RSU of each equipped junction broadcasts its coordinates every
``beacon_interval`` (UDP); an equipped vehicle that hears an RSU it is
approaching within ``connect_distance`` opens a TCP connection to it and
reports its timestamped position every ``position_send_interval``; the RSU
keeps a dynamic map of the reports. When the controller elects a vehicle the
RSU sends it an "elected" message, and the vehicle answers with a request for
green on its current edge, which the composer hands to the signal head. The
vehicle closes its connection once it has passed the junction and is
``disconnect_distance`` away (docs/model.md, the V2I protocol).

The two sides are :class:`~v2i.protocols.paper.vehicle.VehicleApp` (every
OBU) and :class:`~v2i.protocols.paper.intersection.IntersectionApp` (every
RSU); this class runs them in the order the results of the paper's model
depend on (RSUs before vehicles within a tick, vehicles before RSUs on a
delivery).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...params import V2IParams
from ...scenario import Network
from ...types import UNSET, VEHICLE_BASE, Delivered, Event, Kind, VehicleStates
from ..base import RsuMapViews
from ..screen import screen_tables
from .dynamic_map import _EPS as MAP_EPS
from .dynamic_map import APPROACHING, LEAVING, CompileBudget, check_compiled, compiled
from .intersection import IntersectionApp
from .vehicle import IDLE, OPEN, VehicleApp

_BEACON, _REPORT, _ELECTED, _REQUEST = int(Kind.BEACON), int(Kind.REPORT), int(Kind.ELECTED), int(Kind.REQUEST)
_ESTABLISHED = int(Event.ESTABLISHED)


class PaperProtocol(RsuMapViews):
    """The V2I application protocol of the paper (the default)."""

    name = "paper"
    _rsu_side = "rsu_app"
    #: The vehicle columns :meth:`observe` reads (the traffic backend reads no other for it):
    #: positions (and the radio's), edges (the requests for green), speeds (the reports).
    reads = frozenset({"x", "y", "edge", "speed"})

    def __init__(self, compiled: bool | None = None) -> None:
        #: True: the run loads numba for the compiled kernels at once; None: once the run has repaid
        #: it (CompileBudget); False: never loaded for them (docs/protocols.md, "Compiled kernels").
        self.compiled = check_compiled(compiled)
        self._budget = CompileBudget(False)  # when the run loads numba (set at attach)

    def __repr__(self) -> str:
        return "PaperProtocol()" if self.compiled is None else f"PaperProtocol(compiled={self.compiled})"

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
        """Start fresh: RSUs at the junctions ``equipped`` (indices), ``n_trips`` possible vehicles, application tick ``tick`` (s)."""
        self.vehicle_app = VehicleApp(n_trips, params, tick=tick, rng=app_rng)
        self.rsu_app = IntersectionApp(network, equipped, params, rng=rng, tick=tick)
        # Counted from the first tick and delivery: a run whose controllers do not read the protocol loads nothing.
        self._budget = CompileBudget(self.compiled)
        self._tick = tick

    def expect_duration(self, duration_s: float) -> None:
        """The run lasts ``duration_s`` (s): the compiled kernels may start early (CompileBudget.expect)."""
        self._budget.expect(int(duration_s / self._tick))

    def observe(self, vehicles: VehicleStates, t: float) -> None:
        """Take the GPS fixes at ``t`` (s) of the vehicles now in the network (positions in m, speeds in m/s)."""
        self.vehicle_app.observe_states(vehicles)

    def tick(self, comm: Any, t: float) -> None:
        """Do the periodic work at ``t`` (s): RSU advertisements, the OBUs' messages due within the tick."""
        self._budget.tick()
        self.rsu_app.tick(comm, t)
        self.vehicle_app.tick(comm, t)

    def receive(self, delivered: Delivered, comm: Any, t: float) -> None:
        """Handle what the comm backend delivered by ``t`` (s): the vehicles' side, then the RSUs'."""
        msgs, events = delivered.messages, delivered.events
        self._budget.handed(msgs.size)
        kernels = compiled()
        if kernels is None:
            self.vehicle_app.receive(msgs, events, comm, t)
            self.rsu_app.receive(msgs, events)
            return
        # Both sides' selections in one compiled call (each side's state is its own, so reading
        # the RSUs' part before the vehicles' map update changes nothing), then each side's updates.
        va, ra = self.vehicle_app, self.rsu_app
        n = max(msgs.size, events.size)
        v_si, v_sf = va.scratch(n)
        r_si, r_sf = ra.scratch(n)
        sc = ra.screen
        kinds, positioned, tcp = screen_tables()
        nb, answers, n_open, sc._peer, nr, nq, nd = kernels.paper_receive(
            msgs,
            events,
            va._at,
            va.x,
            va.y,
            va.edge,
            va.state,
            va.conn,
            va.target,
            va.next_report,
            va.p.report_phase == "random",
            v_si,
            v_sf,
            sc._peer,
            sc.limit,
            kinds,
            positioned,
            tcp,
            ra._jx,
            ra._jy,
            sc._counts,
            r_si,
            r_sf,
            VEHICLE_BASE,
            _BEACON,
            _ELECTED,
            _REQUEST,
            _REPORT,
            _ESTABLISHED,
            OPEN,
            IDLE,
            va.p.payload_bytes,
            t,
            UNSET,
        )
        mapped = bool(nb and nr)
        if mapped:  # both maps change: their upserts in one compiled call, the distances numpy's
            vm, rm = va.map, ra.map
            v_r = np.hypot(v_sf[1, :nb], v_sf[2, :nb])
            r_r = np.hypot(r_sf[1, :nr], r_sf[2, :nr])
            vi, vf, v_m, ri, rf, r_m = kernels.upsert_delivery(
                vm._ibuf,
                vm._fbuf,
                len(vm),
                vm.depth,
                v_si,
                v_sf,
                nb,
                v_r,
                rm._ibuf,
                rm._fbuf,
                len(rm),
                rm.depth,
                r_si,
                r_sf,
                nr,
                r_r,
                MAP_EPS,
                APPROACHING,
                LEAVING,
            )
            vm.took(vi, vf, v_m)
            rm.took(ri, rf, r_m)
        va.received(kernels, nb, answers, n_open, comm, t, mapped)
        ra.received(kernels, nr, nq, nd, mapped)

    def elected(self, comm: Any, junctions: np.ndarray, vehicles: np.ndarray, t: float) -> None:
        """Tell vehicle ``vehicles[i]`` (trip row) it was elected at junction ``junctions[i]`` at ``t`` (s)."""
        self.rsu_app.send_elected(comm, junctions, vehicles, t)

    def take_requests(self) -> list[tuple[int, int, float]]:
        """Green requests since the last call: (junction index, incoming edge index, time in s)."""
        return self.rsu_app.take_requests()

    def stats(self) -> dict[str, Any]:
        """No counters of its own: the paper protocol's are the comm backend's (TCP reports, connections)."""
        return {}  # its counters are the comm backend's (TCP reports, connections)
