"""Attacks on the election: what attackers send, on either application protocol (docs/security.md).

Every attack is an object the security layer (:mod:`v2i.security.layer`)
calls at fixed points of a run:

* :meth:`Attack.observe` with the true states of the vehicles (an attacking
  vehicle knows its own position, edge and speed);
* :meth:`Attack.tamper` with every message an honest application hands to
  the radio (an attacking vehicle's own messages can be changed; others'
  can be recorded, as anyone within radio range hears them);
* :meth:`Attack.tick` once per application tick, to send its own frames;
* :meth:`Attack.take` with what was delivered to its invented identities
  (connection events, "elected" messages).

An attacker's invented identities ("personas") are radio nodes of their own
at the attacker's position, so every frame they send goes through the comm
backend and costs airtime. Persona node ids follow the vehicles'
(``VEHICLE_BASE + n_trips + k``).
"""

from __future__ import annotations

from typing import Any

import attrs
import numpy as np

from ..errors import ConfigError
from ..registry import Registry
from ..scenario import Network
from ..types import VEHICLE_BASE, Event, Kind, messages
from .params import AttackParams

_BEACON, _REPORT, _ELECTED, _REQUEST, _BSM = (
    int(k) for k in (Kind.BEACON, Kind.REPORT, Kind.ELECTED, Kind.REQUEST, Kind.BSM)
)
_ESTABLISHED = int(Event.ESTABLISHED)
#: J2735 heading unit, degrees.
_HEADING_UNIT = 0.0125


@attrs.define
class Context:
    """What an attack is told of the run when it starts.

    Attributes
    ----------
    network : Network
    rsus : ndarray of int
        Junction indices with an RSU.
    n_trips : int
    equipped : ndarray of bool
        Per trip row.
    protocol : str
        ``"paper"`` (TCP reports) or ``"bsm"`` (broadcasts).
    tick : float
        s, application tick.
    report_interval : float
        s, how often an honest vehicle of this protocol sends its position.
    rng : numpy.random.Generator
        The run's security stream (who attacks, which approach).
    persona_base : int
        First node id of invented identities.
    """

    network: Network
    rsus: np.ndarray
    n_trips: int
    equipped: np.ndarray
    protocol: str
    tick: float
    report_interval: float
    rng: np.random.Generator
    persona_base: int


def _heading(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """J2735 heading units (0.0125 deg, clockwise from north) of direction (dx, dy)."""
    deg = np.degrees(np.arctan2(dx, dy)) % 360.0
    return np.round(deg / _HEADING_UNIT).astype(np.int64) % 28800


class Attack:
    """Base class: the attackers of a run, and the identities they invent.

    Parameters
    ----------
    params : AttackParams
    """

    name = "none"
    #: Attackers are vehicles (True) or roadside units (False).
    vehicles = True

    def __init__(self, params: AttackParams | None = None) -> None:
        self.p = params if params is not None else AttackParams()

    # -- set-up ------------------------------------------------------------------------
    def attach(self, ctx: Context) -> None:
        """Choose the attackers from the seed and prepare the identities."""
        self.ctx = ctx
        net = ctx.network
        if ctx.protocol not in ("paper", "bsm"):
            raise ConfigError(f"attack {self.name!r} supports the protocols paper and bsm, not {ctx.protocol!r}")
        # Who attacks: a draw per trip from the security stream, whatever the attack.
        u = ctx.rng.random(ctx.n_trips)
        eq = np.flatnonzero(ctx.equipped)
        chosen = eq[u[eq] < self.p.share]
        if chosen.size == 0 and eq.size:
            chosen = eq[[int(np.argmin(u[eq]))]]
        self.attacker = np.zeros(ctx.n_trips, bool)
        self.attacker[chosen] = True
        self.attackers = chosen
        self.rsu_of_edge = np.full(len(net.edges), -1, np.int64)
        equipped = set(ctx.rsus.tolist())
        for k, j in enumerate(net.junctions):
            if k in equipped:
                for e in j.incoming:
                    self.rsu_of_edge[net.edge_index[e]] = k
        self.edge_len = np.array([e.length for e in net.edges])
        self.jxy = np.array([[j.x, j.y] for j in net.junctions]).reshape(-1, 2)
        # Latest true state of every vehicle present (trip row -> values).
        self.present = np.zeros(ctx.n_trips, bool)
        self.x = np.zeros(ctx.n_trips)
        self.y = np.zeros(ctx.n_trips)
        self.edge = np.full(ctx.n_trips, -1, np.int64)
        self.pos = np.zeros(ctx.n_trips)
        self.sent = 0

    def point(self, edge: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, J2735 heading) of the points ``dist`` m before the end of each ``edge``."""
        net = self.ctx.network
        x, y, h = np.zeros(edge.size), np.zeros(edge.size), np.zeros(edge.size, np.int64)
        for k, (e, d) in enumerate(zip(edge.tolist(), dist.tolist())):
            ed = net.edges[e]
            at = max(ed.length - d, 0.0)
            px, py = ed.point_at(np.array([max(at - 1.0, 0.0), at]))
            x[k], y[k] = px[1], py[1]
            h[k] = _heading(np.array(px[1] - px[0]), np.array(py[1] - py[0]))
        return x, y, h

    def observe(self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, edge: np.ndarray, pos: np.ndarray) -> None:
        """True states of the vehicles present now (trip rows ``ids``)."""
        self.present[:] = False
        self.present[ids] = True
        self.x[ids], self.y[ids], self.edge[ids], self.pos[ids] = x, y, edge, pos

    def target(self, trips: np.ndarray, reach: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per attacking vehicle: (RSU it approaches within ``reach`` m or -1, its edge, m to the stop line).

        ``reach`` defaults to ``range``.
        """
        e = self.edge[trips]
        ok = self.present[trips] & (e >= 0)
        rsu = np.where(ok, self.rsu_of_edge[np.maximum(e, 0)], -1)
        left = self.edge_len[np.maximum(e, 0)] - self.pos[trips]
        reach = self.p.range if reach is None else reach
        rsu = np.where((rsu >= 0) & (left <= reach), rsu, -1)
        return rsu, e, left

    # -- hooks (no-ops by default) -----------------------------------------------------
    def tamper(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """What the radio gets of what the applications send (an attacker may change its own)."""
        return msgs

    def overhear(self, msgs: np.ndarray, t: float) -> None:
        """Every frame the applications put on the air, as sent (signed where auth is on)."""

    def tick(self, layer: Any, comm: Any, t: float) -> None:
        """Send the attack's own frames (through ``layer``, which signs them where auth is on)."""

    def take(self, msgs: np.ndarray, events: np.ndarray, layer: Any, comm: Any, t: float) -> None:
        """What was delivered to the invented identities."""

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(node ids, positions) of the invented identities on the air now."""
        return np.zeros(0, np.int64), np.zeros((0, 2))

    def stats(self) -> dict[str, Any]:
        """Counters of the attack (JSON-able)."""
        return {"attackers": int(self.attackers.size), "attack_messages": int(self.sent)}


class Falsify(Attack):
    """An attacking vehicle reports a position within ``claim`` m of the light, on its own approach.

    Knows: its own position and the junction's geometry. Sends, on every
    approach of an equipped junction, however far (the radio decides
    whether the RSU hears it): its own,
    properly signed reports (or BSMs) with a false position on its lane,
    closer as it gets closer (``claim * r / (r + claim)`` for a true distance
    ``r``), and its true speed. Wants: to be the closest vehicle of its
    approach within ``d_min``, so that it is elected and gets green for itself.
    """

    name = "falsify"

    def tamper(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """Change the attackers' own messages before they go on the air."""
        kind, src = msgs["kind"], msgs["src"]
        trip = src - VEHICLE_BASE
        mine = np.isin(kind, (_REPORT, _BSM)) & (trip >= 0) & (trip < self.ctx.n_trips)
        mine[mine] = self.attacker[trip[mine]]
        if not mine.any():
            return msgs
        sel = np.flatnonzero(mine)
        rsu, edge, left = self.target(trip[sel], reach=np.inf)  # it lies whenever an RSU may hear it
        on = rsu >= 0
        if not on.any():
            return msgs
        sel, edge, left = sel[on], edge[on], left[on]
        claim = self.p.claim * left / (left + self.p.claim)
        x, y, _ = self.point(edge, claim)
        msgs = msgs.copy()
        msgs["x"][sel], msgs["y"][sel] = x, y
        self.sent += sel.size
        return msgs


class _Personas:
    """Invented identities: radio nodes at a host's position, with their TCP connections (``paper``)."""

    def __init__(self, ids: np.ndarray) -> None:
        self.ids = np.asarray(ids, np.int64)
        n = self.ids.size
        self.xy = np.zeros((n, 2))
        self.on = np.zeros(n, bool)  # on the air now
        self.rsu = np.full(n, -1, np.int64)
        self.conn = np.full(n, -1, np.int64)
        self.state = np.zeros(n, np.int8)  # 0 idle, 1 opening, 2 open
        self.next = np.zeros(n)

    def index(self, node: np.ndarray) -> np.ndarray:
        return np.asarray(node, np.int64) - self.ids[0] if self.ids.size else np.zeros(0, np.int64)

    def retarget(self, k: np.ndarray, rsu: np.ndarray, comm: Any, t: float) -> None:
        """Point personas ``k`` at ``rsu`` (-1: off the air); a connection to another RSU is closed."""
        change = self.rsu[k] != rsu
        drop = k[change & (self.state[k] != 0)]
        if drop.size:
            comm.close(self.conn[drop], t)
            self.state[drop], self.conn[drop] = 0, -1
        self.rsu[k] = rsu
        self.on[k] = rsu >= 0

    def connect(self, comm: Any, t: float) -> None:
        """Open a connection for every persona on the air without one."""
        k = np.flatnonzero(self.on & (self.state == 0))
        if k.size:
            self.conn[k] = comm.connect(self.ids[k], self.rsu[k], t)
            self.state[k] = 1

    def events(self, ev: np.ndarray) -> None:
        k = self.index(ev["src"])
        cur = self.conn[k] == ev["conn"]
        est = cur & (ev["event"] == _ESTABLISHED)
        self.state[k[est]] = 2
        down = cur & ~est
        self.state[k[down]], self.conn[k[down]] = 0, -1

    def on_air(self) -> tuple[np.ndarray, np.ndarray]:
        """(node ids, positions) of the personas on the air now."""
        return self.ids[self.on], self.xy[self.on]

    def request_green(
        self, msgs: np.ndarray, events: np.ndarray, layer: Any, comm: Any, t: float, value: np.ndarray, signs: bool
    ) -> int:
        """Take the connection events and answer every election of a persona with a request for green.

        Parameters
        ----------
        msgs, events : numpy.ndarray
            What was delivered to the personas this instant (messages, connection events).
        layer, comm
            The application protocol emitting the requests and the radio carrying them.
        t : float
            Now (s).
        value : numpy.ndarray
            Per persona, the edge it asks green for (-1: asks nothing).
        signs : bool
            Whether the requests are signed with the personas' credentials.

        Returns
        -------
        int
            The number of requests sent.
        """
        if events.size and self.ids.size:
            self.events(events[events["src"] >= self.ids[0]])
        el = msgs[msgs["kind"] == _ELECTED]
        if el.size == 0:
            return 0
        k = self.index(el["dst"])
        k = k[(self.state[k] == 2) & (self.conn[k] == el["conn"]) & (value[k] >= 0)]
        if k.size:
            m = messages(
                k.size,
                kind=_REQUEST,
                src=self.ids[k],
                conn=self.conn[k],
                size=layer.payload_size(),
                sent=t,
                x=self.xy[k, 0],
                y=self.xy[k, 1],
                stamp=t,
                value=value[k],
            )
            layer.emit(m, comm, t, broadcast=False, sign=self.ids[k] if signs else None)
        return int(k.size)


class Ghost(Attack):
    """An attacking vehicle invents ``ghosts`` vehicles queued on its approach, one identity each.

    Knows: its position and the junction's geometry. Sends: from its own
    radio, reports (or BSMs) of stopped vehicles ``claim``, ``2 claim``, ...
    m before the stop line of its lane, one identity each, every
    ``interval``; an elected ghost asks for green for that lane. Holds no
    certificate for the ghosts (it signs them as themselves). Wants: green
    for its approach, by weight of numbers and by winning the election.
    """

    name = "ghost"
    #: Signs its frames (as the invented identities, which hold no certificate).
    signs = True

    def attach(self, ctx: Context) -> None:
        """Choose the attackers and prepare their identities."""
        super().attach(ctx)
        g = self.p.ghosts
        self.personas = _Personas(ctx.persona_base + np.arange(self.attackers.size * g))
        self.host = np.repeat(self.attackers, g)
        self.rank = np.tile(np.arange(g), self.attackers.size)
        self.edge_of = np.full(self.personas.ids.size, -1, np.int64)

    def _place(self, comm: Any, t: float) -> None:
        P = self.personas
        k = np.arange(P.ids.size)
        rsu, edge, _ = self.target(self.host)
        P.retarget(k, rsu, comm, t)
        self.edge_of = np.where(rsu >= 0, edge, -1)
        P.xy[:, 0], P.xy[:, 1] = self.x[self.host], self.y[self.host]

    def claims(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) the personas ``k`` claim."""
        return self.point(self.edge_of[k], self.p.claim * (self.rank[k] + 1))

    def tick(self, layer: Any, comm: Any, t: float) -> None:
        """Send this tick's frames of the attack."""
        self._place(comm, t)
        P = self.personas
        if self.ctx.protocol == "paper":
            P.connect(comm, t)
            due = np.flatnonzero((P.state == 2) & (P.next <= t + 1e-9))
        else:
            due = np.flatnonzero(P.on & (P.next <= t + 1e-9))
        if due.size == 0:
            return
        P.next[due] = t + self.p.interval
        x, y, h = self.claims(due)
        kind = _REPORT if self.ctx.protocol == "paper" else _BSM
        m = messages(
            due.size,
            kind=kind,
            src=P.ids[due],
            conn=P.conn[due],
            size=layer.payload_size(),
            sent=t,
            x=x,
            y=y,
            stamp=t,
            speed=0.0,
            value=self.edge_of[due] if kind == _REPORT else h,
        )
        self.sent += due.size
        layer.emit(m, comm, t, broadcast=kind == _BSM, sign=P.ids[due] if self.signs else None)

    def take(self, msgs: np.ndarray, events: np.ndarray, layer: Any, comm: Any, t: float) -> None:
        """Handle what was delivered to the invented identities."""
        self.sent += self.personas.request_green(msgs, events, layer, comm, t, self.edge_of, self.signs)

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(node ids, positions) of the invented identities on the air now."""
        return self.personas.on_air()


class Roadside(Ghost):
    """A unit by the road (not a vehicle) within radio range of an RSU, with no certificate at all.

    Knows: the junction's geometry and its RSU's messages. Sends: unsigned
    reports (or BSMs) of ``ghosts`` stopped vehicles on one approach (drawn
    from the seed), every ``interval``; with ``paper``, also a request for
    green for that approach every ``interval``, elected or not. Wants: to
    hold green on that approach.
    """

    name = "roadside"
    vehicles = False
    signs = False

    def attach(self, ctx: Context) -> None:
        """Choose the attackers and prepare their identities."""
        Attack.attach(self, ctx)
        net = ctx.network
        rsus = ctx.rsus
        u = ctx.rng.random(max(rsus.size, 1))
        pick = rsus[u[: rsus.size] < self.p.share] if rsus.size else rsus
        if pick.size == 0 and rsus.size:
            pick = rsus[[int(np.argmin(u[: rsus.size]))]]
        self.sites = pick
        self.attackers = np.zeros(0, np.int64)
        g = self.p.ghosts
        self.personas = _Personas(ctx.persona_base + np.arange(pick.size * g))
        self.site_of = np.repeat(pick, g)
        self.rank = np.tile(np.arange(g), pick.size)
        edges = []
        xy = []
        for j in pick.tolist():
            jn = net.junctions[j]
            e = net.edge_index[jn.incoming[int(ctx.rng.integers(len(jn.incoming)))]]
            edges.append(e)
            # Off the road, diagonally from the light: between no two lanes.
            xy.append([jn.x + self.p.offset / np.sqrt(2), jn.y + self.p.offset / np.sqrt(2)])
        self.site_edge = np.repeat(np.array(edges, np.int64), g)
        self.personas.xy[:] = np.repeat(np.array(xy).reshape(-1, 2), g, axis=0)
        self.edge_of = self.site_edge.copy()
        self.next_request = np.zeros(pick.size)

    def _place(self, comm: Any, t: float) -> None:
        P = self.personas
        P.retarget(np.arange(P.ids.size), self.site_of, comm, t)

    def tick(self, layer: Any, comm: Any, t: float) -> None:
        """Send this tick's frames of the attack."""
        super().tick(layer, comm, t)
        if self.ctx.protocol != "paper":
            return
        P = self.personas
        first = self.rank == 0
        k = np.flatnonzero(first & (P.state == 2))
        site = np.searchsorted(self.sites, self.site_of[k]) if k.size else k
        due = self.next_request[site] <= t + 1e-9
        k, site = k[due], site[due]
        if k.size:
            self.next_request[site] = t + self.p.interval
            m = messages(
                k.size,
                kind=_REQUEST,
                src=P.ids[k],
                conn=P.conn[k],
                size=layer.payload_size(),
                sent=t,
                x=P.xy[k, 0],
                y=P.xy[k, 1],
                stamp=t,
                value=self.edge_of[k],
            )
            self.sent += k.size
            layer.emit(m, comm, t, broadcast=False, sign=None)

    def stats(self) -> dict[str, Any]:
        """Counters of the attack (JSON-able)."""
        return {"attackers": int(self.sites.size), "attack_messages": int(self.sent)}


class Replay(Attack):
    """An attacking vehicle records the position messages it hears and sends them again ``delay`` s later.

    Knows: every report or BSM sent within ``range`` m of it (the medium is
    open), with its signature. Sends: each recorded message unchanged
    (signer, generation time, counter, signature), from an identity of its
    own per recorded vehicle; an elected replayed vehicle asks for green for
    the lane it was on. Wants: the RSU to see vehicles where they were, not
    where they are (a phantom queue), and green for it.
    """

    name = "replay"

    def attach(self, ctx: Context) -> None:
        """Choose the attackers and prepare their identities."""
        super().attach(ctx)
        self.personas = _Personas(ctx.persona_base + np.arange(ctx.n_trips))
        self.host = np.full(ctx.n_trips, -1, np.int64)
        self.value = np.full(ctx.n_trips, -1, np.int64)
        self.tape: list[np.ndarray] = []
        self.tape_host: list[np.ndarray] = []

    def overhear(self, msgs: np.ndarray, t: float) -> None:
        """Record what is heard on the air."""
        trip = msgs["src"] - VEHICLE_BASE
        sel = np.isin(msgs["kind"], (_REPORT, _BSM)) & (trip >= 0) & (trip < self.ctx.n_trips)
        sel[sel] = ~self.attacker[trip[sel]]
        live = self.attackers[self.present[self.attackers]]
        if not sel.any() or live.size == 0:
            return
        rows = np.flatnonzero(sel)
        d = np.hypot(msgs["x"][rows, None] - self.x[live][None, :], msgs["y"][rows, None] - self.y[live][None, :])
        near = d.min(axis=1) <= self.p.range
        if near.any():
            self.tape.append(msgs[rows[near]].copy())
            self.tape_host.append(live[np.argmin(d[near], axis=1)])

    def tick(self, layer: Any, comm: Any, t: float) -> None:
        """Send this tick's frames of the attack."""
        P = self.personas
        if self.tape:
            tape, host = np.concatenate(self.tape), np.concatenate(self.tape_host)
            age = t - tape["sent"]
            due = age >= self.p.delay - 1e-9
            # A recording waits at most 2 s past its time for a connection, and only while its recorder is on the road.
            expired = age > self.p.delay + 2.0
            alive = self.present[host]
            done = expired | (due & ~alive)
            idx = np.flatnonzero(due & ~done)
            if idx.size:
                m, h = tape[idx], host[idx]
                k = m["src"] - VEHICLE_BASE
                P.xy[k, 0], P.xy[k, 1] = self.x[h], self.y[h]
                self.host[k] = h
                P.retarget(k, self._rsu_near(m["x"], m["y"]), comm, t)
                paper = self.ctx.protocol == "paper"
                if paper:
                    P.connect(comm, t)
                    ready = P.state[k] == 2
                else:
                    ready = np.ones(k.size, bool)
                out = m[ready].copy()
                kr = k[ready]
                out["conn"] = P.conn[kr] if paper else -1
                out["src"] = P.ids[kr]
                out["sent"] = t
                self.value[kr] = out["value"]
                if out.size:
                    self.sent += out.size
                    layer.emit(out, comm, t, broadcast=not paper, sign=None)
                done[idx[ready]] = True
            self.tape, self.tape_host = [tape[~done]], [host[~done]]
        # A persona whose recorder has left goes off the air.
        gone = np.flatnonzero(P.on & ~self.present[np.maximum(self.host, 0)])
        if gone.size:
            P.retarget(gone, np.full(gone.size, -1, np.int64), comm, t)

    def _rsu_near(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        rsus = self.ctx.rsus
        if rsus.size == 0:
            return np.full(x.size, -1, np.int64)
        d = np.hypot(x[:, None] - self.jxy[rsus, 0][None, :], y[:, None] - self.jxy[rsus, 1][None, :])
        return rsus[np.argmin(d, axis=1)]

    def take(self, msgs: np.ndarray, events: np.ndarray, layer: Any, comm: Any, t: float) -> None:
        """Handle what was delivered to the invented identities."""
        self.sent += self.personas.request_green(msgs, events, layer, comm, t, self.value, True)

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(node ids, positions) of the invented identities on the air now."""
        return self.personas.on_air()


class Flood(Attack):
    """An attacking vehicle floods the RSU with ``rate`` reports (or BSMs) per second.

    Knows: its own position and connection. Sends: copies of its own latest
    report (or BSM), freshly stamped and properly signed, ``rate`` per
    second on top of its own. Wants: the channel and the RSU busy, so that
    the other vehicles' reports are lost or late and the map never
    synchronised.
    """

    name = "flood"

    def attach(self, ctx: Context) -> None:
        """Choose the attackers and prepare their identities."""
        super().attach(ctx)
        self.last: np.ndarray | None = None

    def tamper(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """Change the attackers' own messages before they go on the air."""
        trip = msgs["src"] - VEHICLE_BASE
        mine = np.isin(msgs["kind"], (_REPORT, _BSM)) & (trip >= 0) & (trip < self.ctx.n_trips)
        mine[mine] = self.attacker[trip[mine]]
        if mine.any():
            new = msgs[mine].copy()
            if self.last is not None:
                old = self.last[~np.isin(self.last["src"], new["src"])]
                new = np.concatenate([old, new])
            self.last = new
        return msgs

    def tick(self, layer: Any, comm: Any, t: float) -> None:
        """Send this tick's frames of the attack."""
        if self.last is None or self.last.size == 0:
            return
        trip = self.last["src"] - VEHICLE_BASE
        fresh = self.present[trip] & (self.last["sent"] > t - 2 * self.ctx.report_interval)
        self.last = self.last[fresh]
        n = int(round(self.p.rate * self.ctx.tick))
        if self.last.size == 0 or n == 0:
            return
        out = np.repeat(self.last, n)
        out["sent"] = t + np.tile(np.arange(n) * (self.ctx.tick / n), self.last.size)
        out["stamp"] = out["sent"]
        self.sent += out.size
        layer.emit(out, comm, t, broadcast=self.ctx.protocol == "bsm", sign="self")


#: The attacks by name (``--attack NAME``).
ATTACKS: Registry = Registry("attack", error=ConfigError, plugins=False)
ATTACKS.register("falsify", Falsify, help="a vehicle claims to be within d_min of the light on its approach")
ATTACKS.register("ghost", Ghost, help="one vehicle, several invented identities queued on its approach")
ATTACKS.register("replay", Replay, help="recorded reports or BSMs sent again later")
ATTACKS.register("flood", Flood, help="a vehicle floods the RSU with reports")
ATTACKS.register("roadside", Roadside, help="a unit by the road invents vehicles and asks for green")
