"""The on-board unit application (docs/model.md, "The election loop", steps 2-4, 8 and 9), for all vehicles at once.

Per equipped vehicle (arrays indexed by trip row):

* keep a dynamic map of the RSUs heard (beacons), relative to the vehicle;
* elect the closest RSU it is approaching and, when within
  ``connect_distance``, open a TCP connection to it;
* once connected, send a timestamped position report every
  ``position_send_interval``;
* answer an "elected" message with a request: green for its current edge;
* once it has passed the junction (the RSU's distance grows) and is
  ``disconnect_distance`` away, close the connection and start again with the
  next RSU on its way.
"""

from __future__ import annotations

import numpy as np

from ...params import V2IParams
from ...types import VEHICLE_BASE, Event, Kind, messages
from .dynamic_map import LEAVING, DynamicMap

# Plain ints: comparing arrays with IntEnum members goes through slow enum lookups.
_BEACON, _REPORT, _ELECTED, _REQUEST = int(Kind.BEACON), int(Kind.REPORT), int(Kind.ELECTED), int(Kind.REQUEST)
_ESTABLISHED = int(Event.ESTABLISHED)

IDLE, OPENING, OPEN = 0, 1, 2


class VehicleApp:
    """OBUs of every equipped vehicle of a run.

    Parameters
    ----------
    n_trips : int
        Rows of the run's Trips (vehicle ``i`` is node ``VEHICLE_BASE + i``).
    params : V2IParams
    rng : numpy.random.Generator, optional
        Draws the report phases (``params.report_phase`` "random").
    """

    def __init__(
        self, n_trips: int, params: V2IParams, tick: float | None = None, rng: np.random.Generator | None = None
    ) -> None:
        self.p = params
        self.rng = rng if rng is not None else np.random.default_rng(0)
        #: s, application tick; a message due within a tick is handed to the
        #: stack at its own time (its ``sent``), not at the tick.
        self.tick_length = tick if tick is not None else params.position_send_interval
        self.map = DynamicMap(depth=max(2, int(params.map_length / params.beacon_interval) + 1))
        self.state = np.zeros(n_trips, np.int8)
        self.target = np.full(n_trips, -1, np.int64)
        self.conn = np.full(n_trips, -1, np.int64)
        self.next_report = np.zeros(n_trips)
        # Latest known state of the vehicles present (set by :meth:`observe`).
        self.ids = np.zeros(0, np.int64)
        self.xy = np.zeros((0, 2))
        self.edge = np.zeros(0, np.int64)
        self.speed = np.zeros(0)
        self.connections_opened = 0

    # -- inputs ----------------------------------------------------------------
    def observe(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, edge: np.ndarray, speed: np.ndarray | None = None
    ) -> None:
        """Positions and speeds (GPS) of the equipped vehicles present now; forget those gone."""
        ids = np.asarray(ids, np.int64)
        present = np.zeros(self.state.size, bool)
        present[ids] = True
        gone = self.ids[~present[self.ids]]
        if gone.size:
            self.state[gone] = IDLE
            self.target[gone] = -1
            self.conn[gone] = -1
            self.map.remove_owners(gone)
        order = np.argsort(ids)
        self.ids = np.asarray(ids, np.int64)[order]
        self.xy = np.column_stack([x, y])[order]
        self.edge = np.asarray(edge, np.int64)[order]
        self.speed = (np.full(order.size, np.nan) if speed is None else np.asarray(speed, float))[order]

    def _row(self, trip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, index into ``self.ids``) of trip rows."""
        k = np.searchsorted(self.ids, trip)
        k = np.minimum(k, max(self.ids.size - 1, 0))
        ok = (self.ids[k] == trip) if self.ids.size else np.zeros(np.size(trip), bool)
        return ok, k

    def receive(self, msgs: np.ndarray, events: np.ndarray, comm, t: float) -> None:
        """Handle what arrived for vehicles: beacons, "elected" messages, connection events."""
        if msgs.size == 0 and events.size == 0:
            return
        # Select on field views and take only the needed columns: a broadcast
        # gives one row per receiver, and copying whole rows is the cost.
        dst, kind = msgs["dst"], msgs["kind"]
        to_vehicle = dst >= VEHICLE_BASE
        sel = np.flatnonzero(to_vehicle & (kind == _BEACON))
        if sel.size:
            trip = dst[sel] - VEHICLE_BASE
            ok, k = self._row(trip)
            sel, k, trip = sel[ok], k[ok], trip[ok]
            self.map.upsert(
                trip,
                msgs["src"][sel],
                msgs["recv"][sel],
                msgs["x"][sel] - self.xy[k, 0],
                msgs["y"][sel] - self.xy[k, 1],
            )
        sel = np.flatnonzero(to_vehicle & (kind == _ELECTED))
        if sel.size:
            trip = dst[sel] - VEHICLE_BASE
            conn = msgs["conn"][sel]
            ok, k = self._row(trip)
            ok &= (self.state[trip] == OPEN) & (self.conn[trip] == conn)
            if ok.any():
                k, trip, conn = k[ok], trip[ok], conn[ok]
                comm.send(
                    messages(
                        trip.size,
                        kind=_REQUEST,
                        src=trip + VEHICLE_BASE,
                        conn=conn,
                        size=self.p.payload_bytes,
                        sent=t,
                        x=self.xy[k, 0],
                        y=self.xy[k, 1],
                        stamp=t,
                        value=self.edge[k],
                    ),
                    t,
                )
        # Connections of this run's vehicles only (an attacker's invented identities have theirs; v2i.security).
        ev = events[(events["src"] >= VEHICLE_BASE) & (events["src"] < VEHICLE_BASE + self.state.size)]
        if ev.size:
            trip = ev["src"] - VEHICLE_BASE
            cur = self.conn[trip] == ev["conn"]
            est = cur & (ev["event"] == _ESTABLISHED)
            self.state[trip[est]] = OPEN
            if self.p.report_phase == "random":
                # The clock starts at a phase of its own: connections open at application ticks, so
                # starting it at once would put every vehicle's reports in the same millisecond.
                n = int(est.sum())
                self.next_report[trip[est]] = t + self.rng.uniform(0.0, self.p.position_send_interval, n)
            else:
                self.next_report[trip[est]] = ev["t"][est]
            down = cur & (ev["event"] != _ESTABLISHED)
            self.state[trip[down]] = IDLE
            self.conn[trip[down]] = -1
            self.target[trip[down]] = -1

    # -- periodic work ---------------------------------------------------------
    def tick(self, comm, t: float) -> None:
        """Expire the maps, disconnect after passing, connect, and send reports."""
        p = self.p
        self.map.expire(t, p.map_length)
        ids = self.ids
        if ids.size == 0:
            return
        # 9. Leave: the target is behind (leaving) and far enough, or no longer heard.
        busy = ids[self.state[ids] != IDLE]
        if busy.size:
            rows = self.map.find(busy, self.target[busy])
            known = rows >= 0
            passed = np.zeros(busy.size, bool)
            if known.any():  # the map may be empty: every beacon lost or expired
                r = rows[known]
                passed[known] = (self.map.state[r] == LEAVING) & (self.map.r[r] >= p.disconnect_distance)
            drop = busy[passed | ~known]
            if drop.size:
                comm.close(self.conn[drop], t)
                self.state[drop] = IDLE
                self.conn[drop] = -1
                self.target[drop] = -1
        # 2-3. Elect the closest approached RSU and connect to it.
        idle = self.state[ids] == IDLE
        m = self.map
        idle_now = np.zeros(self.state.size, bool)
        idle_now[ids[idle]] = True
        cand = (m.state != LEAVING) & (m.r <= p.connect_distance) & idle_now[m.owner]
        if cand.any():
            o, k, r = m.owner[cand], m.key[cand], m.r[cand]
            order = np.lexsort((k, r, o))
            o, k = o[order], k[order]
            first = np.r_[True, o[1:] != o[:-1]]
            veh, rsu = o[first], k[first]
            conns = comm.connect(veh + VEHICLE_BASE, rsu, t)
            self.connections_opened += conns.size
            self.state[veh] = OPENING
            self.target[veh] = rsu
            self.conn[veh] = conns
        # 4. Reports from open connections that are due.
        # Each vehicle reports on its own clock, every position_send_interval
        # from the moment its connection was established (independent timers,
        # not one synchronised burst per tick).
        due = ids[(self.state[ids] == OPEN) & (self.next_report[ids] < t + self.tick_length - 1e-9)]
        if due.size and p.report_phase == "random":
            # A clock that fell behind (its start was learnt after this tick's reports went out)
            # skips whole intervals and keeps its phase; one not due within this tick waits.
            nr = self.next_report[due]
            on_time = (
                nr + np.maximum(0.0, np.ceil((t - nr) / p.position_send_interval - 1e-9)) * p.position_send_interval
            )
            self.next_report[due] = on_time
            due = due[on_time < t + self.tick_length - 1e-9]
        if due.size:
            _, k = self._row(due)
            sent = np.maximum(self.next_report[due], t)
            comm.send(
                messages(
                    due.size,
                    kind=_REPORT,
                    src=due + VEHICLE_BASE,
                    conn=self.conn[due],
                    size=p.payload_bytes,
                    sent=sent,
                    x=self.xy[k, 0],
                    y=self.xy[k, 1],
                    stamp=sent,
                    value=self.edge[k],
                    speed=self.speed[k],
                ),
                t,
            )
            # A vehicle behind its schedule (a tick longer than the interval) skips, never bursts.
            self.next_report[due] = np.maximum(
                self.next_report[due] + p.position_send_interval, sent + p.position_send_interval - 1e-9
            )
