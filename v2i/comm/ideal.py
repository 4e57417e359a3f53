"""Ideal channel: lossless, zero delay, within the radio's range.

Every datagram reaches every node within ``range_m`` at the instant it is handed to the stack (``max(t, sent)``, see
:mod:`~v2i.comm.base`); TCP connections open after an instant three-way
handshake (SYN, SYN-ACK, ACK, counted as frames) and deliver every message in
order at once. A row handed over later than the call's ``t`` waits until the
model's clock (the next call, or :meth:`IdealComm.advance`) reaches it, so
``advance(until)`` never returns a row with ``recv > until``. Useful as the
upper bound of what the radio allows, and as the reference the other models
are compared with.

Range
-----
By default the range is the *link-budget* range of the run's radio
parameters: the largest distance at which the mean received power (transmit
power ``V2IParams.tx_power_dbm``, the propagation model's path loss and the
antenna gains) still reaches the receiver sensitivity
``V2IParams.sensitivity_dbm`` (114 m in free space with Table II's 0 dBm and
-89 dBm at 5.890 GHz). It is computed at :meth:`IdealComm.attach`, from the
parameters of the run, so the "ideal" channel hears exactly the vehicles the
lossy models can hear, only without losses and delays; an unlimited channel
would let RSUs map vehicles no real radio reaches (docs/backends.md).
``range_m=None`` (or ``inf``) is unlimited, a number fixes the range.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..params import V2IParams
from .base import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommStats, Delivered, Event
from .connections import CLOSED, OPEN, OPENING, ConnectionTable
from .nodes import NodePositions
from .pending import BROADCAST, SEND, UNICAST, PendingRows, split
from .propagation import Propagation, PropagationParams

#: ``range_m`` default: the link-budget range of the run's radio parameters.
LINK_BUDGET = "link_budget"

_EMPTY = Delivered.empty()


def _member(sorted_ids: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mask of the values of ``x`` found in the sorted, non-empty ``sorted_ids``."""
    k = np.minimum(np.searchsorted(sorted_ids, x), sorted_ids.size - 1)
    return sorted_ids[k] == x


def _cat(parts: list[np.ndarray], dtype) -> np.ndarray:
    if not parts:
        return np.zeros(0, dtype)
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


class IdealComm:
    """Lossless, zero-delay delivery within a range.

    Parameters
    ----------
    range_m : float, None or "link_budget"
        m, nodes farther apart than this do not hear each other. The default,
        ``"link_budget"``, computes it at :meth:`attach` from the run's
        transmit power, sensitivity and frequency with ``propagation``;
        ``None`` (or ``inf``) is unlimited.
    propagation : PropagationParams, optional
        Path-loss model of the link-budget range (default: free space, as the
        other models).
    """

    name = "ideal"
    capabilities = frozenset({"range"})

    def __init__(self, range_m: float | str | None = LINK_BUDGET, propagation: PropagationParams | None = None) -> None:
        if range_m is None:
            range_m = math.inf
        elif isinstance(range_m, str):
            if range_m != LINK_BUDGET:
                raise ConfigError(
                    f"range_m must be a number > 0 (m), None (unlimited) or {LINK_BUDGET!r}, got {range_m!r}"
                )
        elif (
            isinstance(range_m, bool)
            or not isinstance(range_m, (int, float, np.integer, np.floating))
            or not range_m > 0
        ):
            raise ConfigError(f"range_m must be a number > 0 (m), None (unlimited) or {LINK_BUDGET!r}, got {range_m!r}")
        if propagation is not None and not isinstance(propagation, PropagationParams):
            raise ConfigError(f"propagation must be a PropagationParams, got {propagation!r}")
        self._range_arg = range_m if isinstance(range_m, str) else float(range_m)
        self.propagation = propagation if propagation is not None else PropagationParams()
        #: m, the range in force (the link budget's once attached).
        self.range_m = math.nan if isinstance(range_m, str) else float(range_m)
        self._stats = CommStats()

    def __repr__(self) -> str:
        r = self._range_arg if isinstance(self._range_arg, str) else f"{self._range_arg:g}"
        return f"IdealComm(range_m={r!s})"

    def link_budget_range(self, params) -> float:
        """m, largest distance at which the mean RSU-vehicle link reaches the sensitivity with ``params``."""
        prop = Propagation(self.propagation, params.frequency_hz)
        return prop.range_m(params.tx_power_dbm, params.sensitivity_dbm, tx_is_rsu=True)

    # -- set-up and positions -------------------------------------------------
    def attach(self, rsu_ids, rsu_xy, params=None, rng=None) -> None:
        """Start fresh with fixed RSU nodes: ids and (n, 2) positions (m), the radio parameters and the comm stream."""
        if isinstance(self._range_arg, str):
            self.range_m = self.link_budget_range(params if params is not None else V2IParams())
        self.nodes = NodePositions(np.asarray(rsu_ids, np.int64), np.asarray(rsu_xy, float))
        self.conns = ConnectionTable()
        self._stats = CommStats()
        self._stats.extra.update(frames=0)
        self._out: list[np.ndarray] = []
        self._events: list[np.ndarray] = []
        self._pending = PendingRows()
        # The latest delivery time queued in _out: each part is in time order (see _queue), so the
        # whole is in order unless a part starts before the end of the one before it.
        self._out_last = -math.inf
        self._out_sorted = True
        # Per connection: both ends present and within range at the positions in force (kept for the
        # connections not closed; positions change only in update_positions).
        self._reach = np.zeros(self.conns.src.size, bool)
        self._new_positions()

    def _catch_up(self, t: float) -> None:
        """Hand over the rows whose time has come by ``t`` (s), in time order, with the state of now."""
        if self._pending.min_tau > t:
            return
        for op, m, tau in self._pending.take(t):
            (self._broadcast, self._unicast, self._send)[op](m, tau)

    def _defer(self, op: int, msgs: np.ndarray, t: float) -> np.ndarray:
        """Queue the rows of ``msgs`` handed over after ``t``; return those handed over now."""
        self._catch_up(t)
        sent = msgs["sent"]
        # What pending.split does, with the usual batch (nothing later, no nan) in three calls.
        if not (sent > t).any() and not np.isnan(sent).any():
            return msgs
        now, later, tau, invalid = split(msgs, t)
        self._stats.dropped += invalid
        self._pending.add(op, later, tau)
        return now

    def update_positions(self, ids, xy, t) -> None:
        """Set the vehicle nodes present at ``t`` (s) and their (n, 2) positions (m); nodes absent now are gone."""
        self._catch_up(t)
        gone = self.nodes.update(np.asarray(ids, np.int64), np.asarray(xy, float))
        self._new_positions()
        c = self.conns
        live = np.flatnonzero(c.state[: c.n] != CLOSED)
        if not live.size:
            return
        src, dst = c.src[live], c.dst[live]
        if gone.size:
            # The connections with an end gone close, in the order of their ids (gone is sorted).
            hit = _member(gone, src) | _member(gone, dst)
            if hit.any():
                self._close_ids(live[hit], t)
                keep = ~hit
                live, src, dst = live[keep], src[keep], dst[keep]
        self._reach[live] = self._reachable(src, dst)

    def _new_positions(self) -> None:
        """Forget what was derived from the positions before: the broadcast receivers of each node."""
        n = self.nodes.ids.size
        self._nb_count = np.full(n, -1, np.int64)  # receivers of each node row (-1: not searched yet)
        self._nb_start = np.zeros(n, np.int64)  # where they start in _nb_rows
        self._nb_rows = np.zeros(0, np.int64)

    def _receivers(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(count, node rows) of the receivers of senders ``rows`` within range, sender by sender.

        The same pairs and order as :meth:`NodePositions.within` of ``rows``: each
        node's receivers are searched once per position update (the RSUs' all
        together at the first beacon) and gathered from then on.
        """
        count = self._nb_count
        todo = rows[count[rows] < 0]
        if todo.size:
            rsu = self._rsu_rows()
            todo = np.union1d(todo, rsu[count[rsu] < 0]) if rsu.size else np.unique(todo)
            k, j, _ = self.nodes.within(todo, self.range_m)
            found = np.bincount(k, minlength=todo.size)
            count[todo] = found
            self._nb_start[todo] = self._nb_rows.size + np.cumsum(found) - found
            self._nb_rows = np.concatenate([self._nb_rows, j]) if self._nb_rows.size else j
        cnt = count[rows]
        total = int(cnt.sum())
        if total == 0:
            return cnt, np.zeros(0, np.int64)
        # Each sender's run of receivers: its start, then consecutive rows.
        ends = np.cumsum(cnt)
        idx = np.repeat(self._nb_start[rows] - (ends - cnt), cnt) + np.arange(total)
        return cnt, self._nb_rows.take(idx)

    def _rsu_rows(self) -> np.ndarray:
        """Node rows of the RSUs (always present)."""
        ok, rows = self.nodes.index(self.nodes.rsu_ids)
        return rows[ok]

    # -- UDP ------------------------------------------------------------------
    def broadcast(self, msgs, t) -> None:
        """UDP broadcast of each row of ``msgs`` from ``msgs['src']``, handed over at ``max(t, row['sent'])`` (s)."""
        if msgs.size == 0:
            return
        now = self._defer(BROADCAST, msgs, t)
        self._broadcast(now, np.full(now.size, float(t)))

    def _broadcast(self, msgs, tau) -> None:
        if msgs.size == 0:
            return
        self._stats.udp_sent += msgs.size
        self._stats.extra["frames"] += msgs.size
        ids = self.nodes.ids
        if math.isfinite(self.range_m):
            # The receivers within range of each present sender (NodePositions.within's pairs and
            # order: the full matrix's below), found once per position update.
            src_ok, rows = self.nodes.index(msgs["src"])
            if src_ok.all():
                cnt, ni = self._receivers(rows)
                mi = np.repeat(np.arange(msgs.size), cnt)
            else:
                sel = np.flatnonzero(src_ok)
                cnt, ni = self._receivers(rows[sel])
                mi = np.repeat(sel, cnt)
            heard = int(np.count_nonzero(cnt))
        else:
            src_ok, src_xy = self.nodes.lookup(msgs["src"])
            xy = self.nodes.xy
            d = np.hypot(src_xy[:, None, 0] - xy[None, :, 0], src_xy[:, None, 1] - xy[None, :, 1])
            hear = (d <= self.range_m) & (msgs["src"][:, None] != ids[None, :]) & src_ok[:, None]
            mi, ni = np.nonzero(hear)
            heard = int(np.sum(hear.any(axis=1)))
        out = msgs.take(mi)
        out["dst"] = ids.take(ni)
        out["recv"] = tau.take(mi)
        self._stats.udp_received += out.size
        self._stats.dropped += msgs.size - heard
        self._queue(out)

    def unicast(self, msgs, t) -> None:
        """UDP unicast of each row of ``msgs`` to ``msgs['dst']``, handed over at ``max(t, row['sent'])`` (s)."""
        if msgs.size == 0:
            return
        now = self._defer(UNICAST, msgs, t)
        self._unicast(now, np.full(now.size, float(t)))

    def _unicast(self, msgs, tau) -> None:
        if msgs.size == 0:
            return
        self._stats.udp_sent += msgs.size
        self._stats.extra["frames"] += msgs.size
        ok = self._reachable(msgs["src"], msgs["dst"])
        out = msgs.compress(ok)
        out["recv"] = tau[ok]
        self._stats.udp_received += out.size
        self._stats.dropped += msgs.size - out.size
        self._queue(out)

    # -- TCP ------------------------------------------------------------------
    def connect(self, src, dst, t) -> np.ndarray:
        """Open TCP connections ``src[i] -> dst[i]`` at ``t`` (s); return their ids (int64)."""
        self._catch_up(t)
        src = np.asarray(src, np.int64)
        dst = np.asarray(dst, np.int64)
        ids = self.conns.add(src, dst, t)
        self._stats.connections_opened += ids.size
        ok = self._reachable(src, dst)
        self.conns.state[ids] = np.where(ok, OPEN, CLOSED)
        if self._reach.size < self.conns.src.size:
            self._reach = np.concatenate([self._reach, np.zeros(self.conns.src.size - self._reach.size, bool)])
        self._reach[ids] = ok
        # SYN, SYN-ACK, ACK where the peer answers; a lone SYN otherwise.
        self._stats.extra["frames"] += int(3 * ok.sum() + (~ok).sum())
        self._stats.connections_established += int(ok.sum())
        self._stats.connections_failed += int((~ok).sum())
        self._emit(ids, np.where(ok, Event.ESTABLISHED, Event.FAILED), t)
        return ids

    def send(self, msgs, t) -> None:
        """Send each row of ``msgs`` over its TCP connection ``msgs['conn']``, handed over at ``max(t, row['sent'])`` (s)."""
        if msgs.size == 0:
            return
        now = self._defer(SEND, msgs, t)
        self._send(now, np.full(now.size, float(t)))

    def _send(self, msgs, tau) -> None:
        if msgs.size == 0:
            return
        conns = self.conns
        conn, src = msgs["conn"], msgs["src"]
        valid = (conn >= 0) & (conn < conns.n)
        c = np.where(valid, conn, 0)
        c_src, c_dst = conns.src[c], conns.dst[c]
        fwd = c_src == src
        open_ = valid & (conns.state[c] == OPEN) & (fwd | (c_dst == src))
        dst = np.where(fwd, c_dst, c_src)  # the peer (ConnectionTable.peer)
        # An open connection's ends are present and distinct; whether they are within range was
        # found at its opening or at the last position update (the distance is symmetric).
        reach = open_ & self._reach[c]
        self._stats.tcp_sent += msgs.size
        size = msgs["size"]
        self._stats.tcp_bytes_sent_by_vehicles += int(size[src >= VEHICLE_BASE].sum())
        n_out = int(np.count_nonzero(reach))
        if n_out < open_.sum():
            broken = open_ & ~reach
            # A connection breaks at the first row that finds its peer out of range.
            first = np.full(conns.n, np.inf)
            np.minimum.at(first, c[broken], tau[broken])
            ids = np.flatnonzero(np.isfinite(first) & (conns.state[: conns.n] != CLOSED))
            self._close_ids(ids, first[ids])
        if n_out == msgs.size:
            out = msgs.copy()
            out["dst"] = dst
            out["recv"] = tau
        else:
            out = msgs.compress(reach)
            out["dst"] = dst[reach]
            out["recv"] = tau[reach]
        self._stats.extra["frames"] += 2 * n_out  # segment + its ACK
        self._stats.tcp_delivered += n_out
        self._stats.tcp_bytes_received_by_rsus += int(out["size"][out["dst"] < VEHICLE_BASE].sum())
        self._stats.dropped += msgs.size - n_out
        self._queue(out)

    def close(self, conns, t) -> None:
        """Close connections ``conns`` at ``t`` (s) (FIN); each peer gets an ``Event.CLOSED``."""
        self._catch_up(t)
        conns = np.asarray(conns, np.int64)
        conns = conns[self.conns.valid(conns)]
        conns = conns[self.conns.state[conns] != CLOSED]
        self.conns.state[conns] = CLOSED
        self._stats.extra["frames"] += 4 * conns.size  # FIN/ACK each way
        self._emit(conns, np.full(conns.size, Event.CLOSED), t)

    def advance(self, until) -> Delivered:
        """Run the model up to ``until`` (s); return the messages and connection events delivered meanwhile."""
        self._catch_up(until)
        if not self._out and not self._events:
            return _EMPTY
        msgs = _cat(self._out, MESSAGE_DTYPE)
        events = _cat(self._events, EVENT_DTYPE)
        self._out, self._events = [], []
        # Batches are queued in time order mostly (rows handed over late come after earlier
        # calls' rows); the stable sort keeps each connection's order among equal times.
        if not self._out_sorted:
            msgs = msgs.take(np.argsort(msgs["recv"], kind="stable"))
        self._out_last, self._out_sorted = -math.inf, True
        if events.size > 1 and (np.diff(events["t"]) < 0).any():
            events = events[np.argsort(events["t"], kind="stable")]
        return Delivered(msgs, events)

    def stats(self) -> CommStats:
        """Counters of the run so far (messages, bytes, delays in s, connections, model-specific extras)."""
        return self._stats

    # -- helpers --------------------------------------------------------------
    def _reachable(self, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        s_ok, s_xy = self.nodes.lookup(src)
        d_ok, d_xy = self.nodes.lookup(dst)
        dist = np.hypot(*(s_xy - d_xy).T) if len(src) else np.zeros(0)
        return s_ok & d_ok & (dist <= self.range_m) & (src != dst)

    def _queue(self, out: np.ndarray) -> None:
        """Queue delivered rows ``out``, in time order themselves (their hand-over times are)."""
        if out.size:
            recv = out["recv"]
            if recv[0] < self._out_last:
                self._out_sorted = False
            self._out_last = max(self._out_last, recv[-1])
        self._out.append(out)

    def _close_ids(self, ids: np.ndarray, t) -> None:
        """Close connections ``ids`` (not closed yet) at ``t`` (s; scalar or one per id)."""
        if ids.size:
            was_opening = self.conns.state[ids] == OPENING
            self.conns.state[ids] = CLOSED
            self._emit(ids, np.where(was_opening, Event.FAILED, Event.CLOSED), t)

    def _emit(self, ids: np.ndarray, kinds: np.ndarray, t: float) -> None:
        ev = np.zeros(ids.size, EVENT_DTYPE)
        ev["conn"] = ids
        ev["event"] = kinds
        ev["t"] = t
        ev["src"] = self.conns.src[ids]
        ev["dst"] = self.conns.dst[ids]
        self._events.append(ev)
