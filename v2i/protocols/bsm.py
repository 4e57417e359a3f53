"""The ``bsm`` protocol: vehicles broadcast Basic Safety Messages, the RSU listens and actuates.

The standard alternative to the paper's protocol. Every equipped vehicle
broadcasts an SAE J2735-style Basic Safety Message over UDP every
``interval`` seconds (10 Hz by default), on its own clock (a phase drawn once
per vehicle); nobody connects, nothing goes over TCP. A BSM carries what
J2735's Part I ("BSMcoreData") carries that matters here: a temporary id,
the time of the position (``secMark``), the position, the speed and the
heading (from the OBU's last two distinct fixes, in J2735 units of 0.0125
degrees clockwise from north; acceleration, brakes and size are counted in
the message size, not used).

The RSU of each equipped junction builds its map from the BSMs it hears
(the paper's dynamic map: approach from the direction seen from the light,
records dropped after ``map_length`` without a message, synchronised while
every record was heard within ``map_timeout``); a vehicle is approaching
while its heading points towards the light (the distance trend where no
heading is known yet). A vehicle that has passed the junction and is
``disconnect_distance`` away leaves the map for good, as the paper's
vehicle closes its connection there. The controller decides on that map as
on the paper's; an election is carried out by the RSU itself: it requests
green for the elected vehicle's approach at once, without an "elected"
message and an answer, unless by its last BSM (position, speed, age) the
vehicle has reached the light since, where the paper's vehicle would have
asked for nothing.

Message size: J2735's Part I is 38 B (1 B message id and 37 packed bytes:
msgCnt 1, id 4, secMark 2, lat 4, long 4, elev 2, accuracy 4, speed 2,
heading 2, accelSet 7, brakes 2, size 3; SAE J2735 draft rev. 28, 2008,
section 5.3). Signed messages (IEEE 1609.2) are larger; ``size_bytes``
models them (docs/protocols.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import validate as v
from ..errors import ConfigError
from ..params import V2IParams
from ..scenario import Network
from ..types import UNSET, VEHICLE_BASE, Delivered, Kind, VehicleStates, messages
from .base import RsuMapViews
from .paper.dynamic_map import APPROACHING, LEAVING, DynamicMap, CompileBudget, check_compiled, compiled
from .paper.intersection import IntersectionApp
from .screen import to_rsus

#: B, J2735 BSM Part I: 1 B message id + 37 B of core data.
PART_I_BYTES = 38
#: Degrees per unit of J2735's Heading (clockwise from north), and its "unavailable" value.
HEADING_UNIT_DEG = 0.0125
HEADING_UNAVAILABLE = 28800

_BSM = int(Kind.BSM)
_NO_INTS = np.zeros(0, np.int64)
#: m, displacement between two fixes below which the heading is kept (a stopped vehicle).
_MOVED_M = 0.5


class _BsmRsus(IntersectionApp):
    """The RSUs' maps, fed by the BSMs they hear (no beacons, no connections).

    A vehicle that has passed the junction and is ``disconnect_distance`` away
    leaves the map for good: the RSU keeps it in a second table (``passed``),
    refreshed by its BSMs and dropped after ``map_length`` without one, and
    ignores its BSMs meanwhile. Without it, the next BSM of a leaving vehicle
    would open a fresh record, which counts as approaching (no trend yet), on
    the approach parallel to its exit.
    """

    def __init__(self, network, equipped, params, rng=None, tick=None) -> None:
        super().__init__(network, equipped, params, rng=rng, tick=tick)
        self.passed = DynamicMap(depth=2)
        self.map_distance = math.inf  # m

    def tick(self, comm, t: float) -> None:
        m = self.map
        m.expire(t, self.p.map_length)
        self.passed.expire(t, self.p.map_length)
        if len(m):
            gone = (m.state == LEAVING) & (m.r >= self.p.disconnect_distance)
            if gone.any():
                self.passed.upsert(m.owner[gone], m.key[gone], m.lst[gone], m.x[gone], m.y[gone])
                m.remove_rows(gone)

    def hear(self, msgs: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Put the BSMs heard by RSUs into their maps; return the rows heard.

        ``rows`` (indices into ``msgs``, increasing) are the rows to read; by
        default every row addressed to an RSU.
        """
        if rows is None:
            rows = to_rsus(msgs)
        kernels = compiled()
        if kernels is not None and not np.isfinite(self.map_distance):
            return self._hear_compiled(kernels, msgs, rows)
        heard = sel = rows[msgs["kind"][rows] == _BSM]
        if sel.size:
            j, src = msgs["dst"][sel], msgs["src"][sel]
            x, y = msgs["x"][sel] - self._jx[j], msgs["y"][sel] - self._jy[j]
            if np.isfinite(self.map_distance):
                near = np.hypot(x, y) <= self.map_distance
                sel, j, src, x, y = sel[near], j[near], src[near], x[near], y[near]
            # A vehicle's BSMs of one tick carry the same fix: the map takes the
            # last one heard by each RSU (one pass, not one per repeat).
            order = np.lexsort((msgs["recv"][sel], src, j))
            last = np.ones(order.size, bool)
            last[:-1] = (j[order][1:] != j[order][:-1]) | (src[order][1:] != src[order][:-1])
            keep = order[last]
            sel, j, src, x, y = sel[keep], j[keep], src[keep], x[keep], y[keep]
            done = self.passed.find(j, src) >= 0 if len(self.passed) else np.zeros(sel.size, bool)
            if done.any():
                self.passed.upsert(j[done], src[done], msgs["recv"][sel][done], x[done], y[done])
            new = ~done
            j, src, x, y = j[new], src[new], x[new], y[new]
            self.map.upsert(
                j, src, msgs["stamp"][sel][new], x, y, heard=msgs["recv"][sel][new], speed=msgs["speed"][sel][new]
            )
            # The heading says at once whether the vehicle moves towards the light
            # (the distance trend needs two fixes, and is fooled by a vehicle
            # that has just crossed: its distance still shrinks on the exit).
            self._mark_direction(j, src, x, y, msgs["value"][sel][new])
        return heard

    def _hear_compiled(self, kernels, msgs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """:meth:`hear` with the selection and the maps' upserts compiled (the same maps)."""
        heard, j, src, x, y, stamp, recv, speed, heading = kernels.bsm_inbox(msgs, rows, self._jx, self._jy, _BSM)
        if j.size == 0:
            return heard
        done = self.passed.find(j, src) >= 0 if len(self.passed) else None
        if done is not None and done.any():
            self.passed.upsert(j[done], src[done], recv[done], x[done], y[done])
            new = ~done
            j, src, x, y, stamp, recv, speed, heading = (a[new] for a in (j, src, x, y, stamp, recv, speed, heading))
        self.map.upsert_columns(kernels, j, src, stamp, x, y, recv, _NO_INTS, speed)
        self._mark_direction(j, src, x, y, heading)
        return heard

    def _mark_direction(self, j, src, x, y, heading) -> None:
        """Mark the map rows of ``(j, src)`` approaching or leaving from their heading (BSM units), where known.

        ``x``, ``y`` (m) are the positions relative to junction ``j``; the
        vehicle moves towards the light when its heading points at it.
        """
        ok = (heading >= 0) & (heading < HEADING_UNAVAILABLE)
        if ok.any():
            h = np.radians(heading[ok] * HEADING_UNIT_DEG)
            towards = np.sin(h) * -x[ok] + np.cos(h) * -y[ok] > 0
            rows = self.map.find(j[ok], src[ok])
            self.map.state[rows] = np.where(towards, APPROACHING, LEAVING)
            self.map.version += 1

    def approach_of(self, rows: np.ndarray, t: float) -> np.ndarray:
        """Approach index (into the junction's ``incoming``) of map rows at ``t``."""
        return self._approaches()[rows]


class BsmProtocol(RsuMapViews):
    """Vehicles broadcast BSMs; each RSU maps what it hears and actuates its light itself.

    Parameters
    ----------
    interval : float
        s, period of a vehicle's BSMs (0.1 s: 10 Hz, the J2735 / SAE J2945/1 rate).
    size_bytes : int
        B, application payload of a BSM (38: Part I alone, unsigned).
    map_distance : float
        m, the RSU maps only the BSMs sent within this distance of its light
        (inf: every BSM it hears, the default).
    """

    name = "bsm"
    _rsu_side = "rsus"
    #: The vehicle columns :meth:`observe` reads (the traffic backend reads no other for it):
    #: the BSM's position, speed and the heading derived from positions; no edge (the RSU maps
    #: a vehicle's approach from its position).
    reads = frozenset({"x", "y", "speed"})

    def __init__(
        self,
        interval: float = 0.1,
        size_bytes: int = PART_I_BYTES,
        map_distance: float = math.inf,
        compiled: bool | None = None,
    ) -> None:
        v.check("interval", interval, v.positive)
        #: Whether the run loads numba for the compiled kernels (as PaperProtocol's).
        self.compiled = check_compiled(compiled)
        self._budget = CompileBudget(False)  # when the run loads numba (set at attach)
        v.check("map_distance", map_distance, v.positive_or_inf)
        self.map_distance = float(map_distance)
        if isinstance(size_bytes, bool) or not isinstance(size_bytes, (int, np.integer)) or size_bytes < 1:
            raise ConfigError(f"size_bytes must be an integer >= 1 (B), got {size_bytes!r}")
        self.interval = float(interval)
        self.size_bytes = int(size_bytes)

    def __repr__(self) -> str:
        more = "" if self.compiled is None else f", compiled={self.compiled}"
        return (
            f"BsmProtocol(interval={self.interval:g}, size_bytes={self.size_bytes}, "
            f"map_distance={self.map_distance:g}{more})"
        )

    # -- set-up ----------------------------------------------------------------------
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
        # BSM phases keep the control stream they have always used; app_rng is the paper's report clocks'.
        self.network = network
        self.p = params
        self.tick_length = float(tick)
        self.rsus = _BsmRsus(network, equipped, params, rng=rng, tick=tick)
        self.rsus.map_distance = self.map_distance
        self.rsus.screen.limit = max(self.rsus.screen.limit, self.size_bytes)
        self._budget = CompileBudget(self.compiled)  # as PaperProtocol's
        # Each OBU broadcasts on its own clock: a phase in [0, interval) drawn once per vehicle.
        self.phase = rng.uniform(0.0, self.interval, n_trips)
        self.next_bsm = np.full(n_trips, np.nan)
        self.ids = np.zeros(0, np.int64)
        self.xy = np.zeros((0, 2))
        self.speed = np.zeros(0)
        self.fix_time = 0.0
        # Heading of each OBU from its last two distinct fixes (J2735 units).
        self.last_xy = np.full((n_trips, 2), np.nan)
        self.heading = np.full(n_trips, HEADING_UNAVAILABLE, np.int64)
        self.requests: list[tuple[int, int, float]] = []
        self._edge_of = [np.array([network.edge_index[e] for e in j.incoming], np.int64) for j in network.junctions]
        self._sent = self._heard = 0
        self._delay_sum = 0.0

    # -- vehicles ----------------------------------------------------------------------
    def expect_duration(self, duration_s: float) -> None:
        """The run lasts ``duration_s`` (s): the compiled kernels may start early (CompileBudget.expect)."""
        self._budget.expect(int(duration_s / self.tick_length))

    def observe(self, vehicles: VehicleStates, t: float) -> None:
        """Take the GPS fixes at ``t`` (s) of the vehicles now in the network (positions in m, speeds in m/s)."""
        eq = vehicles.equipped
        ids = vehicles.id[eq].astype(np.int64)
        order = np.argsort(ids)
        self.ids = ids[order]
        self.xy = np.column_stack([vehicles.x[eq], vehicles.y[eq]])[order]
        self.speed = np.asarray(vehicles.speed[eq], float)[order]
        self.fix_time = float(t)
        d = self.xy - self.last_xy[self.ids]
        moved = np.hypot(d[:, 0], d[:, 1]) > _MOVED_M  # nan (first fix) compares False
        deg = np.degrees(np.arctan2(d[moved, 0], d[moved, 1])) % 360.0  # clockwise from north (+y)
        self.heading[self.ids[moved]] = np.round(deg / HEADING_UNIT_DEG).astype(np.int64) % HEADING_UNAVAILABLE
        self.last_xy[self.ids[moved | np.isnan(d[:, 0])]] = self.xy[moved | np.isnan(d[:, 0])]
        new = np.isnan(self.next_bsm[self.ids])
        self.next_bsm[self.ids[new]] = t + self.phase[self.ids[new]]

    def tick(self, comm: Any, t: float) -> None:
        """Do the periodic work at ``t`` (s): RSU advertisements, the OBUs' messages due within the tick."""
        self._budget.tick()
        self.rsus.tick(comm, t)
        if self.ids.size == 0:
            return
        kernels = compiled()
        if kernels is not None:  # the same BSMs and clocks, built in one compiled loop
            out = kernels.bsm_broadcasts(
                self.ids,
                self.next_bsm,
                self.xy,
                self.speed,
                self.heading,
                t,
                t + self.tick_length - 1e-9,
                self.interval,
                self.fix_time,
                self.size_bytes,
                VEHICLE_BASE,
                _BSM,
                UNSET,
            )
            if out.size:
                comm.broadcast(out, t)
                self._sent += int(out.size)
            return
        # Every BSM due within this tick, each at its own time; a vehicle behind
        # its schedule (a tick longer than the interval) skips, never bursts.
        end = t + self.tick_length - 1e-9
        start = np.maximum(self.next_bsm[self.ids], t)
        count = np.maximum(np.ceil((end - start) / self.interval), 0).astype(np.int64)
        if not count.any():
            return
        k = np.repeat(np.arange(self.ids.size), count)
        nth = np.arange(k.size) - np.repeat(np.cumsum(count) - count, count)
        sent = start[k] + nth * self.interval
        self.next_bsm[self.ids] = start + count * self.interval
        comm.broadcast(
            messages(
                k.size,
                kind=_BSM,
                src=self.ids[k] + VEHICLE_BASE,
                size=self.size_bytes,
                sent=sent,
                x=self.xy[k, 0],
                y=self.xy[k, 1],
                stamp=self.fix_time,
                speed=self.speed[k],
                value=self.heading[self.ids[k]],
            ),
            t,
        )
        self._sent += int(k.size)

    def receive(self, delivered: Delivered, comm: Any, t: float) -> None:
        """Handle what the comm backend delivered by ``t`` (s)."""
        msgs = delivered.messages
        if msgs.size == 0:
            return
        self._budget.handed(msgs.size)
        # Malformed messages never reach the maps (docs/faults.md).
        kernels = compiled()
        screen = self.rsus.screen
        rows = screen.screened(kernels.screened, msgs) if kernels is not None else screen.accepted(msgs, to_rsus(msgs))
        sel = self.rsus.hear(msgs, rows)
        if sel.size:
            self._heard += int(sel.size)
            self._delay_sum += float(np.sum(msgs["recv"][sel] - msgs["sent"][sel]))

    # -- RSUs --------------------------------------------------------------------------
    def elected(self, comm: Any, junctions: np.ndarray, vehicles: np.ndarray, t: float) -> None:
        """The RSU requests green for the elected vehicle's approach itself (no message)."""
        junctions = np.asarray(junctions, np.int64)
        m = self.rsus.map
        rows = m.find(junctions, np.asarray(vehicles, np.int64) + VEHICLE_BASE)
        known = rows >= 0
        # The paper's vehicle answers with its edge of now, and a vehicle that
        # has crossed asks for nothing; the RSU knows only the last BSM (up to a
        # traffic step old), so it dead-reckons: no request for a vehicle that,
        # at its last speed, has reached the light since.
        r = rows[known]
        fix = m.traj_t[r, (m.traj_n[r] - 1) % m.depth]
        speed = np.nan_to_num(m.speed[r])
        known[known] = m.r[r] - speed * np.maximum(t - fix, 0.0) > 0.0
        approach = self.rsus.approach_of(rows[known], t)
        for j, a in zip(junctions[known].tolist(), approach.tolist()):
            self.requests.append((j, int(self._edge_of[j][a]), float(t)))

    def take_requests(self) -> list[tuple[int, int, float]]:
        """Green requests since the last call: (junction index, incoming edge index, time in s)."""
        out, self.requests = self.requests, []
        return out

    def stats(self) -> dict[str, Any]:
        """The BSM counters: sent, bytes sent, receptions at RSUs and their mean delay (s, None if none)."""
        return {
            "bsm_sent": self._sent,
            "bsm_bytes_sent": self._sent * self.size_bytes,
            "bsm_heard_by_rsus": self._heard,
            "bsm_delay_mean": (self._delay_sum / self._heard) if self._heard else None,
        }


__all__ = ["BsmProtocol", "PART_I_BYTES"]
