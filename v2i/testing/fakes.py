"""In-memory fakes for unit tests of the apps, controllers and the loop.

:class:`FreeFlowTraffic` is a deliberately simple traffic model: vehicles
drive at their edge's speed limit along the shortest route (by hops), stop at
the stop line of a red or yellow light, and never interact with each other
(queues overlap). It implements the TrafficBackend contract, so apps and
controllers can be tested quickly and exactly; it is not a traffic model to
draw conclusions from (use the automaton or SUMO).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..scenario import Scenario, Trips
from ..traffic.base import GREEN, TrafficCounts, TripLog, VehicleStates


class FreeFlowTraffic:
    """A pure-Python traffic backend for unit tests: vehicles drive their routes at the speed limit.

    No car following; a vehicle stops at the end of an edge whose light is not
    green. It records every ``set_signal`` call in ``signal_calls`` as
    ``(t s, junction, state)``.
    """

    name = "free-flow-fake"
    capabilities = frozenset()

    def load(self, scenario: Scenario, trips: Trips, rng) -> None:
        """Start fresh with ``scenario``'s network and the run's ``trips`` (routes by breadth-first search)."""
        net = scenario.network
        self.net = net
        self.trips = trips
        self.t = 0.0
        n = len(trips)
        succ: dict[int, list[int]] = {}
        for a, b in net.movements:
            succ.setdefault(a, []).append(b)
        self.routes = [self._route(succ, int(o), int(d)) for o, d in zip(trips.origin, trips.destination)]
        self.leg = np.zeros(n, int)
        self.pos = np.zeros(n)
        self.state = np.zeros(n, np.int8)  # 0 waiting, 1 running, 2 ended
        self.inserted = np.full(n, np.nan)
        self.arrived = np.full(n, np.nan)
        self.length = np.array([e.length for e in net.edges])
        self.speed_limit = np.array([e.speed_limit for e in net.edges])
        self.open = np.ones(len(net.edges), bool)
        self.signal_calls: list[tuple[float, str, dict]] = []

    @staticmethod
    def _route(succ, o: int, d: int) -> list[int]:
        prev = {o: -1}
        q = deque([o])
        while q:
            e = q.popleft()
            if e == d:
                break
            for f in succ.get(e, []):
                if f not in prev:
                    prev[f] = e
                    q.append(f)
        path = [d]
        while path[-1] != o:
            path.append(prev[path[-1]])
        return path[::-1]

    @property
    def time(self) -> float:
        """s, current simulated time."""
        return self.t

    def set_signal(self, junction: str, state, links=None) -> None:
        """Show ``state`` (incoming edge id -> colour) at ``junction``; the call is recorded."""
        self.signal_calls.append((self.t, junction, dict(state)))
        for e, c in state.items():
            self.open[self.net.edge_index[e]] = c == GREEN

    def step(self, dt: float) -> None:
        """Advance by ``dt`` s: insert due vehicles, move each at its edge's speed limit (m/s)."""
        due = (self.state == 0) & (self.trips.depart <= self.t + 1e-9)
        self.state[due] = 1
        self.inserted[due] = self.t
        for i in np.flatnonzero(self.state == 1):  # a fake: per-vehicle loop is fine here
            budget = self.speed_limit[self.routes[i][self.leg[i]]] * dt
            while budget > 0:
                e = self.routes[i][self.leg[i]]
                room = self.length[e] - self.pos[i]
                if budget < room:
                    self.pos[i] += budget
                    break
                last = self.leg[i] == len(self.routes[i]) - 1
                if last:
                    self.state[i] = 2
                    self.arrived[i] = self.t + dt
                    break
                if not self.open[e] and e in self.net.signal_of_edge:
                    self.pos[i] = self.length[e]
                    break
                budget -= room
                self.leg[i] += 1
                self.pos[i] = 0.0
        self.t += dt

    def vehicles(self) -> VehicleStates:
        """Vehicles in the network now (positions in m, speeds in m/s)."""
        idx = np.flatnonzero(self.state == 1)
        edge = np.array([self.routes[i][self.leg[i]] for i in idx], dtype=np.int32)
        x = np.zeros(idx.size)
        y = np.zeros(idx.size)
        for k, (i, e) in enumerate(zip(idx, edge)):
            px, py = self.net.edges[e].point_at(self.pos[i])
            x[k], y[k] = float(px), float(py)
        return VehicleStates(
            id=idx.astype(np.int64),
            x=x,
            y=y,
            speed=self.speed_limit[edge] if idx.size else np.zeros(0),
            edge=edge,
            pos=self.pos[idx],
            equipped=self.trips.equipped[idx],
            depart_time=self.inserted[idx],
        )

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far."""
        ins = int(np.sum(self.state > 0))
        ended = int(np.sum(self.state == 2))
        waiting = int(np.sum((self.state == 0) & (self.trips.depart <= self.t)))
        return TrafficCounts(inserted=ins, ended=ended, running=ins - ended, waiting=waiting)

    def trip_log(self) -> TripLog:
        """Insertion and arrival times (s) of every trip so far (nan where not yet)."""
        return TripLog(inserted=self.inserted.copy(), arrived=self.arrived.copy())

    def close(self) -> None:
        """Nothing to release."""
        pass
