"""The road-side unit application of the ``paper`` protocol, for all equipped junctions.

docs/model.md, "The election loop", steps 1 and 5-8 (intervals in s):

* Advertise: broadcast the junction's coordinates every ``beacon_interval``.
* Keep the RSU map (one :class:`~v2i.protocols.paper.dynamic_map.DynamicMap` table for
  all junctions), fed by the position reports, keyed by vehicle, coordinates
  relative to the light; records not refreshed within ``map_length`` are
  dropped, and a vehicle's record goes when its connection closes (it has
  left: the RSU need not wait for the record to age).
* Tell whether the map is synchronised (every record heard within
  ``map_timeout``) and build the controller's :class:`JunctionView`.
* Send "elected" to the vehicle the controller elects, and hand that
  vehicle's request to the signal head.

The approach of a vehicle is read from its direction seen from the light:
the incoming edge whose upstream direction is closest to ``(cos, sin)``.
"""

from __future__ import annotations

import numpy as np

from ...params import V2IParams
from ...scenario import Network
from ...types import UNSET, VEHICLE_BASE, Event, Kind, KnownTable, KnownVehicles, messages
from ..screen import MAX_PAYLOAD_BYTES, Screen, screen_tables, to_rsus
from .dynamic_map import APPROACHING, DynamicMap, compiled

# Plain ints: comparing arrays with IntEnum members goes through slow enum lookups.
_BEACON, _REPORT, _ELECTED, _REQUEST = int(Kind.BEACON), int(Kind.REPORT), int(Kind.ELECTED), int(Kind.REQUEST)
_ESTABLISHED = int(Event.ESTABLISHED)


class IntersectionApp:
    """RSUs of the equipped junctions.

    Parameters
    ----------
    network : Network
    equipped : array of int
        Indices (into ``network.junctions``) of the junctions with an RSU; an
        RSU's node id is its junction index.
    params : V2IParams
    """

    def __init__(
        self,
        network: Network,
        equipped: np.ndarray,
        params: V2IParams,
        rng: np.random.Generator | None = None,
        tick: float | None = None,
    ) -> None:
        self.network = network
        self.p = params
        self.rsus = np.asarray(sorted(equipped), np.int64)
        self.xy = np.array([[network.junctions[j].x, network.junctions[j].y] for j in self.rsus]).reshape(-1, 2)
        self.map = DynamicMap(depth=max(2, int(params.map_length / params.position_send_interval) + 1))
        # Each RSU beacons on its own clock: a phase in [0, beacon_interval)
        # drawn once (RSUs are not synchronised with each other).
        rng = rng if rng is not None else np.random.default_rng(0)
        self.next_beacon = rng.uniform(0.0, params.beacon_interval, self.rsus.size)
        self.tick_length = tick if tick is not None else params.beacon_interval
        self._jx = np.array([j.x for j in network.junctions])
        self._jy = np.array([j.y for j in network.junctions])
        dirs = [self._approach_directions(network, j) for j in network.junctions]
        width = max((d.shape[0] for d in dirs), default=1)
        # Junctions have different numbers of approaches: pad, and mask the padding.
        self._dirs_padded = np.zeros((len(dirs), width, 2))
        self._dirs_valid = np.zeros((len(dirs), width), bool)
        for k, d in enumerate(dirs):
            self._dirs_padded[k, : d.shape[0]] = d
            self._dirs_valid[k, : d.shape[0]] = True
        # Per junction: the approaches' x and y components and 0 (an approach) or -inf (padding),
        # so a row's scores are one gather and a few operations.
        self._dirs_score = np.stack(
            [self._dirs_padded[:, :, 0], self._dirs_padded[:, :, 1], np.where(self._dirs_valid, 0.0, -np.inf)], axis=1
        )
        self._junctions = np.arange(len(network.junctions))
        # Views of the map, each kept until the map changes (version) or the time moves.
        self._approach_key = self._sync_key = self._snap_key = self._table_key = None
        self._approach = self._sync = self._snap = self._table = None
        self.requests: list[tuple[int, int, float]] = []  # (junction index, edge index, t)
        #: Rejects malformed messages before they reach the map (docs/faults.md).
        self.screen = Screen(max(MAX_PAYLOAD_BYTES, params.payload_bytes))
        # What the compiled receive selects of a delivery (reports: RSU, sender, connection; requests:
        # RSU, edge; closes: RSU, vehicle | reports: stamp, dx, dy, heard, speed; requests: time).
        self._si = np.zeros((7, 0), np.int64)
        self._sf = np.zeros((6, 0))

    def scratch(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The blocks the compiled receive writes a delivery of up to ``n`` rows into."""
        if self._si.shape[1] < n:
            self._si = np.zeros((7, 2 * n), np.int64)
            self._sf = np.zeros((6, 2 * n))
        return self._si, self._sf

    @staticmethod
    def _approach_directions(network: Network, junction) -> np.ndarray:
        """Unit vectors from the light towards the upstream side of each approach."""
        out = []
        for eid in junction.incoming:
            e = network.edge(eid)
            back = min(e.length, 30.0)  # direction of the last stretch before the stop line
            x, y = e.point_at(np.array([e.length - back]))
            d = np.array([x[0] - junction.x, y[0] - junction.y])
            out.append(d / (np.hypot(*d) or 1.0))
        return np.array(out).reshape(-1, 2)

    # -- protocol --------------------------------------------------------------
    def tick(self, comm, t: float) -> None:
        """Beacons when due, and expiry of the maps."""
        kernels = compiled()
        if kernels is not None:  # the same beacons and clocks, and the expiry, in one compiled loop
            m = self.map
            out, left = kernels.rsu_tick(
                self.next_beacon,
                self.rsus,
                self.xy,
                t,
                t + self.tick_length - 1e-9,
                self.p.beacon_interval,
                self.p.payload_bytes,
                _BEACON,
                UNSET,
                m._ibuf,
                m._fbuf,
                len(m),
                t - self.p.map_length - 1e-9,
            )
            if out.size:
                comm.broadcast(out, t)
            m.keep_rows(left)
            return
        due = (self.next_beacon < t + self.tick_length - 1e-9).nonzero()[0]
        if due.size:
            sent = np.maximum(self.next_beacon[due], t)
            rsu = self.rsus[due]
            comm.broadcast(
                messages(
                    due.size,
                    kind=_BEACON,
                    src=rsu,
                    size=self.p.payload_bytes,
                    sent=sent,
                    x=self.xy[due, 0],
                    y=self.xy[due, 1],
                    stamp=sent,
                ),
                t,
            )
            self.next_beacon[due] = np.maximum(
                self.next_beacon[due] + self.p.beacon_interval, sent + self.p.beacon_interval - 1e-9
            )
        self.map.expire(t, self.p.map_length)

    def receive(self, msgs: np.ndarray, events: np.ndarray) -> None:
        """Reports update the map; requests are queued for the signal heads; closes drop records."""
        kernels = compiled()
        if kernels is not None:
            self._receive_compiled(kernels, msgs, events)
            return
        if events.size:
            self.screen.learn(events)
        if msgs.size:
            # The rows to RSUs that are well formed (the others are rejected, and counted).
            rows = self.screen.accepted(msgs, to_rsus(msgs))
            if rows.size:
                kind = msgs["kind"][rows]
                sel = rows[kind == _REPORT]
                if sel.size:
                    j = msgs["dst"][sel]
                    self.map.upsert(
                        j,
                        msgs["src"][sel],
                        msgs["stamp"][sel],
                        msgs["x"][sel] - self._jx[j],
                        msgs["y"][sel] - self._jy[j],
                        heard=msgs["recv"][sel],
                        conn=msgs["conn"][sel],
                        speed=msgs["speed"][sel],
                    )
                sel = rows[kind == _REQUEST]
                for j, edge, t in zip(
                    msgs["dst"][sel].tolist(), msgs["value"][sel].tolist(), msgs["recv"][sel].tolist()
                ):
                    self.requests.append((j, edge, t))
        if events.size:
            down = events[(events["dst"] < VEHICLE_BASE) & (events["event"] != _ESTABLISHED)]
            if down.size:
                self.map.remove(down["dst"], down["src"])

    def _receive_compiled(self, kernels, msgs: np.ndarray, events: np.ndarray) -> None:
        """:meth:`receive` through the compiled loops (the same maps, requests and counts)."""
        si, sf = self.scratch(max(msgs.size, events.size))
        sc = self.screen
        sc._peer, nr, nq, nd = kernels.rsu_receive(
            msgs,
            events,
            sc._peer,
            sc.limit,
            *screen_tables(),
            self._jx,
            self._jy,
            VEHICLE_BASE,
            _REPORT,
            _REQUEST,
            _ESTABLISHED,
            sc._counts,
            si,
            sf,
        )
        self.received(kernels, nr, nq, nd)

    def received(self, kernels, nr: int, nq: int, nd: int, mapped: bool = False) -> None:
        """After the compiled receive: the ``nr`` reports into the map (unless ``mapped``), the ``nq`` requests queued, the ``nd`` closes."""
        self.screen.count_rejected()
        si, sf = self._si, self._sf
        if nr and not mapped:
            self.map.upsert_columns(
                kernels, si[0, :nr], si[1, :nr], sf[0, :nr], sf[1, :nr], sf[2, :nr], sf[3, :nr], si[2, :nr], sf[4, :nr]
            )
        if nq:
            self.requests += zip(si[3, :nq].tolist(), si[4, :nq].tolist(), sf[5, :nq].tolist())
        if nd:
            self.map.remove_columns(kernels, si[5, :nd], si[6, :nd])

    def take_requests(self) -> list[tuple[int, int, float]]:
        """Green requests since the last call: (junction index, incoming edge index, time in s)."""
        out, self.requests = self.requests, []
        return out

    def synchronised(self, junction: int, t: float) -> bool:
        """Whether every record of the junction's map is recent enough at ``t`` (s) to decide on."""
        return bool(self._synchronised(t)[junction])

    def _approaches(self) -> np.ndarray:
        """Approach of every map row: the one whose upstream direction is closest to the row's bearing."""
        m = self.map
        if self._approach_key != m.version:
            kernels = compiled()
            if kernels is not None:
                self._approach = kernels.approaches(m._i, m._f, self._dirs_score)
            elif len(m):
                d = self._dirs_score[m.owner]  # (rows, [x, y, padding], approaches)
                score = d[:, 0] * m.cos[:, None] + d[:, 1] * m.sin[:, None] + d[:, 2]
                self._approach = score.argmax(axis=1)
            else:
                self._approach = np.zeros(0, int)
            self._approach_key = m.version
        return self._approach

    def _synchronised(self, t: float) -> np.ndarray:
        """Per junction of the network: whether its map is synchronised at ``t``."""
        key = (t, self.map.version)
        if self._sync_key != key:
            kernels = compiled()
            if kernels is not None:  # the map's rule (DynamicMap.synchronised), for every junction in one loop
                m = self.map
                self._sync = kernels.synchronised(m._i, m._f, self._junctions.size, t - self.p.map_timeout - 1e-9)
            else:
                self._sync = self.map.synchronised(self._junctions, t, self.p.map_timeout)
            self._sync_key = key
        return self._sync

    def _snapshot(self, t: float):
        """Per-row observation fields of every map at ``t``, computed once per map state.

        Every junction's view is a slice of these arrays, so the per-junction
        work in a tick is a few slicing operations.
        """
        key = (t, self.map.version)
        if self._snap_key == key:
            return self._snap
        m = self.map
        lo, hi = m.bounds(self._junctions)
        self._snap = (self._synchronised(t), lo, hi, self._approaches(), self._speeds(), t - m.lst)
        self._snap_key = key
        return self._snap

    def table(self, t: float) -> KnownTable:
        """Every map row at ``t`` (junction, approach, distance, approaching, vehicle) and per-junction sync."""
        key = (t, self.map.version)
        if self._table_key != key:
            m = self.map
            kernels = compiled()
            if kernels is not None:  # the same columns in one compiled loop; its views kept as theirs
                cutoff = t - self.p.map_timeout - 1e-9
                approach, approaching, vehicle, sync = kernels.table_columns(
                    m._i, m._f, self._dirs_score, self._junctions.size, cutoff, APPROACHING, VEHICLE_BASE
                )
                self._approach, self._approach_key = approach, m.version
                self._sync, self._sync_key = sync, key
                self._table = KnownTable(
                    owner=m.owner,
                    approach=approach,
                    distance=m.r,
                    approaching=approaching,
                    vehicle=vehicle,
                    synchronised=sync,
                )
                self._table_key = key
                return self._table
            self._table = KnownTable(
                owner=m.owner,
                approach=self._approaches(),
                distance=m.r,
                approaching=m.state == APPROACHING,
                vehicle=m.key - VEHICLE_BASE,
                synchronised=self._synchronised(t),
            )
            self._table_key = key
        return self._table

    def known_vehicles(self, junction: int, t: float) -> KnownVehicles:
        """The RSU map of ``junction`` as the controller's observation."""
        _, lo, hi, approach, speed, age = self._snapshot(t)
        s = slice(int(lo[junction]), int(hi[junction]))
        if s.stop == s.start:
            return KnownVehicles.empty()
        m = self.map
        return KnownVehicles(
            id=m.key[s] - VEHICLE_BASE,
            approach=approach[s],
            distance=m.r[s],
            approaching=m.state[s] == APPROACHING,
            speed=speed[s],
            age=age[s],
        )

    def _speeds(self) -> np.ndarray:
        """m/s per record: the reported speed, else from the trajectory (nan with one entry).

        The trajectory estimate spans the record's whole window ``T``: two
        reports may carry the same position (a GPS fix per traffic step).
        """
        m = self.map
        n = m.traj_n
        last = (n - 1) % m.depth
        first = np.where(n > m.depth, n % m.depth, 0)
        rows = np.arange(len(m))
        dt = m.traj_t[rows, last] - m.traj_t[rows, first]
        dx = np.hypot(m.traj_x[rows, last] - m.traj_x[rows, first], m.traj_y[rows, last] - m.traj_y[rows, first])
        with np.errstate(invalid="ignore", divide="ignore"):
            est = np.where((n >= 2) & (dt > 0), dx / dt, np.nan)
        return np.where(np.isnan(m.speed), est, m.speed)

    def send_elected(self, comm, junctions: np.ndarray, vehicles: np.ndarray, t: float) -> int:
        """Send "elected" to each ``vehicles[i]`` (trip row) from ``junctions[i]`` over its connection.

        Returns the number sent (a vehicle without a connection is skipped).
        """
        m = self.map
        if len(m) == 0:
            return 0
        junctions = np.asarray(junctions, np.int64)
        vehicles = np.asarray(vehicles, np.int64) + VEHICLE_BASE
        kernels = compiled()
        if kernels is not None:  # the same rows, found and built in one compiled loop
            out = kernels.elected_messages(m._i, junctions, vehicles, t, self.p.payload_bytes, _ELECTED, UNSET)
            if out.size:
                comm.send(out, t)
            return int(out.size)
        rows = m.find(junctions, vehicles)
        conn = m.conn[rows]  # rows -1 (absent) are masked below
        ok = (rows >= 0) & (conn >= 0)
        n = int(np.count_nonzero(ok))
        if n:
            if n < ok.size:
                junctions, vehicles, conn = junctions[ok], vehicles[ok], conn[ok]
            comm.send(
                messages(
                    n,
                    kind=_ELECTED,
                    src=junctions,
                    dst=vehicles,
                    conn=conn,
                    size=self.p.payload_bytes,
                    sent=t,
                    stamp=t,
                ),
                t,
            )
        return n
