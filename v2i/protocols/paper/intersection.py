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
from ...types import VEHICLE_BASE, Event, Kind, KnownTable, KnownVehicles, messages
from ..screen import MAX_PAYLOAD_BYTES, Screen
from .dynamic_map import APPROACHING, DynamicMap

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
        self._snap_key = None
        self._snap = None
        self.requests: list[tuple[int, int, float]] = []  # (junction index, edge index, t)
        #: Rejects malformed messages before they reach the map (docs/faults.md).
        self.screen = Screen(max(MAX_PAYLOAD_BYTES, params.payload_bytes))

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
        due = np.flatnonzero(self.next_beacon < t + self.tick_length - 1e-9)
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
        if msgs.size == 0 and events.size == 0:
            return
        self.screen.learn(events)
        keep = self.screen.keep(msgs)
        if not keep.all():
            msgs = msgs[keep]
        dst, kind = msgs["dst"], msgs["kind"]
        to_rsu = (dst >= 0) & (dst < VEHICLE_BASE)
        sel = np.flatnonzero(to_rsu & (kind == _REPORT))
        if sel.size:
            j = dst[sel]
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
        sel = np.flatnonzero(to_rsu & (kind == _REQUEST))
        for j, edge, t in zip(dst[sel].tolist(), msgs["value"][sel].tolist(), msgs["recv"][sel].tolist()):
            self.requests.append((j, edge, t))
        down = events[(events["dst"] < VEHICLE_BASE) & (events["event"] != _ESTABLISHED)]
        if down.size:
            self.map.remove(down["dst"], down["src"])

    def take_requests(self) -> list[tuple[int, int, float]]:
        """Green requests since the last call: (junction index, incoming edge index, time in s)."""
        out, self.requests = self.requests, []
        return out

    def synchronised(self, junction: int, t: float) -> bool:
        """Whether every record of the junction's map is recent enough at ``t`` (s) to decide on."""
        return bool(self._snapshot(t)[0][junction])

    def _snapshot(self, t: float):
        """Per-row observation fields of every map at ``t``, computed once per map state.

        Every junction's view is a slice of these arrays, so the per-junction
        work in a tick is a few slicing operations.
        """
        key = (t, self.map.version)
        if self._snap_key == key:
            return self._snap
        m = self.map
        n_j = len(self.network.junctions)
        if len(m):
            dirs = self._dirs_padded[m.owner]  # (rows, approaches, 2)
            score = dirs[:, :, 0] * m.cos[:, None] + dirs[:, :, 1] * m.sin[:, None]
            approach = np.argmax(np.where(self._dirs_valid[m.owner], score, -np.inf), axis=1)
        else:
            approach = np.zeros(0, int)
        sync = self.map.synchronised(np.arange(n_j), t, self.p.map_timeout)
        lo, hi = m.bounds(np.arange(n_j))
        self._snap = (sync, lo, hi, approach, self._speeds(), t - m.lst)
        self._snap_key = key
        return self._snap

    def table(self, t: float) -> KnownTable:
        """Every map row at ``t`` (junction, approach, distance, approaching, vehicle) and per-junction sync."""
        sync, _, _, approach, _, _ = self._snapshot(t)
        m = self.map
        return KnownTable(
            owner=m.owner,
            approach=approach,
            distance=m.r,
            approaching=m.state == APPROACHING,
            vehicle=m.key - VEHICLE_BASE,
            synchronised=sync,
        )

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
        junctions = np.asarray(junctions, np.int64)
        vehicles = np.asarray(vehicles, np.int64) + VEHICLE_BASE
        rows = self.map.find(junctions, vehicles)
        ok = rows >= 0
        ok[ok] = self.map.conn[rows[ok]] >= 0
        if ok.any():
            comm.send(
                messages(
                    int(ok.sum()),
                    kind=_ELECTED,
                    src=junctions[ok],
                    dst=vehicles[ok],
                    conn=self.map.conn[rows[ok]],
                    size=self.p.payload_bytes,
                    sent=t,
                    stamp=t,
                ),
                t,
            )
        return int(ok.sum())
