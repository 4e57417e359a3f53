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
from ...types import UNSET, VEHICLE_BASE, Event, Kind, VehicleStates, messages
from .dynamic_map import LEAVING, DynamicMap, compiled

_NO_INTS = np.zeros(0, np.int64)
_NO_FLOATS = np.zeros(0)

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
        # Latest known state of the vehicles present (set by :meth:`observe`), sorted by trip row;
        # _at[trip] is the trip's index in these arrays (-1: not present).
        self.ids = np.zeros(0, np.int64)
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self.edge = np.zeros(0, np.int64)
        self.speed = np.zeros(0)
        self._at = np.full(n_trips, -1, np.int64)
        self.connections_opened = 0
        # What the compiled receive selects of a delivery (trip, RSU, opened; heard, dx, dy), grown as needed.
        self._si = np.zeros((3, 0), np.int64)
        self._sf = np.zeros((3, 0))

    def scratch(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The blocks the compiled receive writes a delivery of up to ``n`` rows into."""
        if self._si.shape[1] < n:
            self._si = np.zeros((3, 2 * n), np.int64)
            self._sf = np.zeros((3, 2 * n))
        return self._si, self._sf

    @property
    def xy(self) -> np.ndarray:
        """m, positions of the vehicles present, one row per entry of ``ids``."""
        return np.column_stack([self.x, self.y])

    # -- inputs ----------------------------------------------------------------
    def observe(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, edge: np.ndarray, speed: np.ndarray | None = None
    ) -> None:
        """Positions and speeds (GPS) of the equipped vehicles present now; forget those gone."""
        ids = np.asarray(ids, np.int64)
        order = ids.argsort()
        at, old = self._at, self.ids
        at[old] = -1
        self.ids = ids[order]
        at[self.ids] = np.arange(order.size)
        gone = old[at[old] < 0]
        if gone.size:
            self.state[gone] = IDLE
            self.target[gone] = -1
            self.conn[gone] = -1
            m = self.map
            if len(m):  # its records are of the vehicles present at the last fix: drop the others'
                m.remove_rows(at[m.owner] < 0)
        self.x = np.asarray(x, float)[order]
        self.y = np.asarray(y, float)[order]
        self.edge = np.asarray(edge, np.int64)[order]
        self.speed = np.full(order.size, np.nan) if speed is None else np.asarray(speed, float)[order]

    def observe_states(self, vehicles: VehicleStates) -> None:
        """:meth:`observe` of the equipped rows of ``vehicles`` (the same state, in one compiled loop where loaded)."""
        kernels = compiled()
        if kernels is None:
            eq = vehicles.equipped
            self.observe(vehicles.id[eq], vehicles.x[eq], vehicles.y[eq], vehicles.edge[eq], vehicles.speed[eq])
            return
        v = vehicles
        self.ids, self.x, self.y, self.edge, self.speed, gone = kernels.vehicle_observe(
            v.id, v.equipped, v.x, v.y, v.edge, v.speed, self._at, self.ids, self.state, self.target, self.conn, IDLE
        )
        m = self.map
        if gone and len(m):  # its records are of the vehicles present at the last fix: drop the others'
            m.remove_rows(self._at[m.owner] < 0)

    def _row(self, trip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, index into ``self.ids``) of trip rows."""
        k = self._at[trip]
        return k >= 0, k

    def receive(self, msgs: np.ndarray, events: np.ndarray, comm, t: float) -> None:
        """Handle what arrived for vehicles: beacons, "elected" messages, connection events."""
        kernels = compiled()
        if kernels is not None:
            # The same selection and events in one compiled loop, then the map update.
            si, sf = self.scratch(max(msgs.size, events.size))
            nb, answers, n_open = kernels.vehicle_receive(
                msgs, events, *self.receive_state(), *self.receive_constants(t), si, sf
            )
            self.received(kernels, nb, answers, n_open, comm, t)
            return
        if msgs.size:
            # Select on field views and take only the needed columns: a broadcast
            # gives one row per receiver, and copying whole rows is the cost.
            dst, kind = msgs["dst"], msgs["kind"]
            to_vehicle = dst >= VEHICLE_BASE
            sel = (to_vehicle & (kind == _BEACON)).nonzero()[0]
            if sel.size:
                trip = dst[sel] - VEHICLE_BASE
                k = self._at[trip]
                ok = k >= 0
                if not ok.all():
                    sel, k, trip = sel[ok], k[ok], trip[ok]
                self.map.upsert(
                    trip,
                    msgs["src"][sel],
                    msgs["recv"][sel],
                    msgs["x"][sel] - self.x[k],
                    msgs["y"][sel] - self.y[k],
                )
            sel = (to_vehicle & (kind == _ELECTED)).nonzero()[0]
            if sel.size:
                self._answer(dst[sel] - VEHICLE_BASE, msgs["conn"][sel], comm, t)
        if events.size:
            self._events(events, t)

    def receive_state(self) -> tuple:
        """The arrays :func:`~v2i.protocols.paper.compiled.vehicle_receive` reads and writes, in its order."""
        return (
            self._at,
            self.x,
            self.y,
            self.edge,
            self.state,
            self.conn,
            self.target,
            self.next_report,
            self.p.report_phase == "random",
        )

    def receive_constants(self, t: float) -> tuple:
        """The constants of :func:`~v2i.protocols.paper.compiled.vehicle_receive` at ``t`` (s), in its order."""
        return (VEHICLE_BASE, _BEACON, _ELECTED, _REQUEST, _ESTABLISHED, OPEN, IDLE, self.p.payload_bytes, t, UNSET)

    def received(
        self, kernels, nb: int, answers: np.ndarray, n_open: int, comm, t: float, mapped: bool = False
    ) -> None:
        """After the compiled receive: the ``nb`` beacons into the map (unless ``mapped``), the answers sent, the report phases drawn."""
        si, sf = self._si, self._sf
        if nb and not mapped:
            heard = sf[0, :nb]
            self.map.upsert_columns(
                kernels, si[0, :nb], si[1, :nb], heard, sf[1, :nb], sf[2, :nb], heard, _NO_INTS, _NO_FLOATS
            )
        if answers.size:  # 8. (as _answer)
            comm.send(answers, t)
        if n_open and self.p.report_phase == "random":
            self.next_report[si[2, :n_open]] = t + self.rng.uniform(0.0, self.p.position_send_interval, n_open)

    def _answer(self, trip: np.ndarray, conn: np.ndarray, comm, t: float) -> None:
        """8. A vehicle elected over its open connection requests green for its current edge."""
        k = self._at[trip]
        ok = (k >= 0) & (self.state[trip] == OPEN) & (self.conn[trip] == conn)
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
                    x=self.x[k],
                    y=self.y[k],
                    stamp=t,
                    value=self.edge[k],
                ),
                t,
            )

    def _events(self, events: np.ndarray, t: float) -> None:
        """Connections established (the report clock starts) or lost."""
        # Connections of this run's vehicles only (an attacker's invented identities have theirs; v2i.security).
        src = events["src"]
        mine = (src >= VEHICLE_BASE) & (src < VEHICLE_BASE + self.state.size)
        if not mine.all():
            events = events[mine]
            if events.size == 0:
                return
            src = events["src"]
        trip = src - VEHICLE_BASE
        cur = self.conn[trip] == events["conn"]
        established = events["event"] == _ESTABLISHED
        est = cur & established
        if est.any():
            self.state[trip[est]] = OPEN
            if self.p.report_phase == "random":
                # The clock starts at a phase of its own: connections open at application ticks, so
                # starting it at once would put every vehicle's reports in the same millisecond.
                n = int(np.count_nonzero(est))
                self.next_report[trip[est]] = t + self.rng.uniform(0.0, self.p.position_send_interval, n)
            else:
                self.next_report[trip[est]] = events["t"][est]
        down = cur & ~established
        if down.any():
            trip = trip[down]
            self.state[trip] = IDLE
            self.conn[trip] = -1
            self.target[trip] = -1

    # -- periodic work ---------------------------------------------------------
    def _leave(self, veh: np.ndarray, comm, t: float) -> None:
        """9. Close the connections of ``veh`` (trip rows): they start again with the next RSU."""
        comm.close(self.conn[veh], t)
        self.state[veh] = IDLE
        self.conn[veh] = -1
        self.target[veh] = -1

    def _connect(self, veh: np.ndarray, rsu: np.ndarray, comm, t: float) -> None:
        """3. Open a connection from each of ``veh`` (trip rows) to its elected RSU."""
        conns = comm.connect(veh + VEHICLE_BASE, rsu, t)
        self.connections_opened += conns.size
        self.state[veh] = OPENING
        self.target[veh] = rsu
        self.conn[veh] = conns

    def tick(self, comm, t: float) -> None:
        """Expire the maps, disconnect after passing, connect, and send reports."""
        p = self.p
        m = self.map
        kernels = compiled()
        if kernels is not None:
            # The expiry, steps 9 and 2-3 and the reports due (4) in one compiled loop, then the radio's
            # calls in the order below (the same vehicles, RSUs, reports and clocks).
            n = len(m)
            left, drop, closed, veh, rsu, reports = kernels.vehicle_tick(
                m._ibuf,
                m._fbuf,
                n,
                t - p.map_length - 1e-9,
                self.ids,
                self.state,
                self.target,
                self.conn,
                self.next_report,
                p.disconnect_distance,
                p.connect_distance,
                IDLE,
                LEAVING,
                t,
                t + self.tick_length - 1e-9,
                p.position_send_interval,
                p.report_phase == "random",
                OPEN,
                self.x,
                self.y,
                self.edge,
                self.speed,
                VEHICLE_BASE,
                p.payload_bytes,
                _REPORT,
                UNSET,
            )
            m.keep_rows(left)
            if drop.size:
                comm.close(closed, t)
            if veh.size:
                self._connect(veh, rsu, comm, t)
            if reports.size:
                comm.send(reports, t)
            return
        m.expire(t, p.map_length)
        ids = self.ids
        if ids.size == 0:
            return
        state = self.state[ids]
        # 9. Leave: the target is behind (leaving) and far enough, or no longer heard.
        busy = state != IDLE
        if busy.any():
            veh = ids[busy]
            rows = m.find(veh, self.target[veh])
            known = rows >= 0
            drop = ~known
            if known.any():  # the map may be empty: every beacon lost or expired
                r = rows[known]
                drop[known] = (m.state[r] == LEAVING) & (m.r[r] >= p.disconnect_distance)
            if drop.any():
                self._leave(veh[drop], comm, t)
                state = self.state[ids]
        # 2-3. Elect the closest approached RSU and connect to it. The map holds records of the
        # vehicles present only (observe), so a record's owner is idle by its state alone.
        if len(m):
            owner = m.owner
            cand = (m.state != LEAVING) & (m.r <= p.connect_distance) & (self.state[owner] == IDLE)
            if cand.any():
                o, k, r = owner[cand], m.key[cand], m.r[cand]
                order = np.lexsort((k, r, o))
                o, k = o[order], k[order]
                first = np.empty(o.size, bool)
                first[0] = True
                np.not_equal(o[1:], o[:-1], out=first[1:])
                self._connect(o[first], k[first], comm, t)
                state = self.state[ids]
        # 4. Reports from open connections that are due.
        # Each vehicle reports on its own clock, every position_send_interval
        # from the moment its connection was established (independent timers,
        # not one synchronised burst per tick).
        end = t + self.tick_length - 1e-9
        k = ((state == OPEN) & (self.next_report[ids] < end)).nonzero()[0]  # indices into ids
        if k.size == 0:
            return
        due = ids[k]
        interval = p.position_send_interval
        nr = self.next_report[due]
        if p.report_phase == "random" and (nr < t).any():  # a clock on time keeps its time
            # A clock that fell behind (its start was learnt after this tick's reports went out)
            # skips whole intervals and keeps its phase; one not due within this tick waits.
            on_time = nr + np.maximum(0.0, np.ceil((t - nr) / interval - 1e-9)) * interval
            self.next_report[due] = on_time
            in_tick = on_time < end
            if not in_tick.all():
                k, due = k[in_tick], due[in_tick]
                if due.size == 0:
                    return
        sent = np.maximum(self.next_report[due], t)
        comm.send(
            messages(
                due.size,
                kind=_REPORT,
                src=due + VEHICLE_BASE,
                conn=self.conn[due],
                size=p.payload_bytes,
                sent=sent,
                x=self.x[k],
                y=self.y[k],
                stamp=sent,
                value=self.edge[k],
                speed=self.speed[k],
            ),
            t,
        )
        # A vehicle behind its schedule (a tick longer than the interval) skips, never bursts.
        self.next_report[due] = np.maximum(self.next_report[due] + interval, sent + interval - 1e-9)
