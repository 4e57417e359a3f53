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
import sys

import numpy as np

from ..errors import ConfigError
from ..params import V2IParams
from .base import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommStats, Delivered, Event
from .connections import CLOSED, OPEN, OPENING, ConnectionTable
from .nodes import DENSE_CELLS, NodePositions
from .pending import BROADCAST, SEND, UNICAST, PendingRows, copy_rows, join, split, time_order
from .propagation import Propagation, PropagationParams

#: Run the compiled loops (:mod:`v2i.comm.idealkernels`) once numba is loaded in the process. The numpy
#: code gives the same rows, events and counters; False keeps to it (the tests compare the two).
USE_COMPILED = True

#: ``range_m`` default: the link-budget range of the run's radio parameters.
LINK_BUDGET = "link_budget"

_EMPTY = Delivered.empty()
_NO_EVENTS = np.zeros(0, EVENT_DTYPE)


def _member(sorted_ids: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mask of the values of ``x`` found in the sorted, non-empty ``sorted_ids``."""
    k = np.minimum(np.searchsorted(sorted_ids, x), sorted_ids.size - 1)
    return sorted_ids[k] == x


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
        self._pending = PendingRows(self._time_order)
        # The latest delivery time queued in _out: each part is in time order (see _queue), so the
        # whole is in order unless a part starts before the end of the one before it.
        self._out_last = -math.inf
        self._out_sorted = True
        # Per connection: both ends present and within range at the positions in force (kept for the
        # connections not closed; positions change only in update_positions).
        self._reach = np.zeros(self.conns.src.size, bool)
        self._kernels = None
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
        if self._kernels is not None:  # pending.split in one compiled call
            now, later, tau, invalid = self._kernels.split_rows(msgs, float(t))
            if later.size:
                self._pending.add(op, later, tau)
            self._stats.dropped += invalid
            return now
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
        if self._kernels is None and USE_COMPILED and "numba" in sys.modules:
            # Compiled from now on, once another layer has loaded numba (importing it here would cost a
            # small run more than the loops save; docs/performance.md): the same rows either way.
            from . import idealkernels

            self._kernels = idealkernels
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
            k, j, _ = self.nodes.within(todo, self.range_m, compiled=self._kernels is not None)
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
        kernels = self._kernels
        if kernels is not None and math.isfinite(self.range_m):  # the same rows, in one or two compiled calls
            rows, todo = kernels.sender_rows(ids, msgs["src"], self._nb_count)
            if todo:
                todo = kernels.receivers_todo(rows, self._nb_count, self._rsu_rows())
                if todo.size * ids.size <= DENSE_CELLS:
                    rw = self.range_m * (1 + 1e-9) + 1e-9  # neighbours.near_within's candidates, then its test
                    k, j, dx, dy = kernels.near_dxy(np.ascontiguousarray(self.nodes.xy), todo, rw * rw)
                    d = np.hypot(dx, dy)
                else:  # a scan of every node per sender is quadratic: the k-d tree's pairs, order and distances
                    k, j, d = self.nodes.within(todo, self.range_m)
                self._nb_rows = kernels.keep_receivers(
                    k, j, d, self.range_m, todo, self._nb_count, self._nb_start, self._nb_rows
                )
            out, heard = kernels.broadcast_rows(msgs, rows, tau, ids, self._nb_count, self._nb_start, self._nb_rows)
            self._stats.udp_received += out.size
            self._stats.dropped += msgs.size - heard
            self._queue(out)
            return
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
        if self._kernels is not None:  # the same rows, fates and counters in one compiled call
            out, fate, n_broken, by_vehicles, to_rsus = self._kernels.send_rows(
                msgs, tau, conns.src, conns.dst, conns.state, conns.n, self._reach, OPEN, VEHICLE_BASE
            )
            self._stats.tcp_sent += msgs.size
            self._stats.tcp_bytes_sent_by_vehicles += by_vehicles
            if n_broken:
                broken = fate == 2
                self._break_first(msgs["conn"][broken], tau[broken])
            self._delivered_tcp(msgs.size, out, to_rsus)
            return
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
            self._break_first(c[broken], tau[broken])
        if n_out == msgs.size:
            out = copy_rows(msgs)
            out["dst"] = dst
            out["recv"] = tau
        else:
            out = msgs.compress(reach)
            out["dst"] = dst[reach]
            out["recv"] = tau[reach]
        self._delivered_tcp(msgs.size, out, int(out["size"][out["dst"] < VEHICLE_BASE].sum()))

    def _break_first(self, conn: np.ndarray, tau: np.ndarray) -> None:
        """Close connections ``conn`` that found their peer out of range, each at the first of its rows' times ``tau`` (s)."""
        n = self.conns.n
        first = np.full(n, np.inf)
        np.minimum.at(first, conn, tau)
        ids = np.flatnonzero(np.isfinite(first) & (self.conns.state[:n] != CLOSED))
        self._close_ids(ids, first[ids])

    def _delivered_tcp(self, sent: int, out: np.ndarray, to_rsus: int) -> None:
        """Count and queue the ``out`` rows of ``sent`` that reached their peer (``to_rsus`` B of them to RSUs)."""
        n_out = out.size
        self._stats.extra["frames"] += 2 * n_out  # segment + its ACK
        self._stats.tcp_delivered += n_out
        self._stats.tcp_bytes_received_by_rsus += to_rsus
        self._stats.dropped += sent - n_out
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
        msgs = join(self._out, MESSAGE_DTYPE)
        events = join(self._events) if self._events else _NO_EVENTS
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
    def _time_order(self, t: np.ndarray) -> np.ndarray | None:
        """The stable order of hand-over times ``t`` (s) of the rows due (None or empty: in order already)."""
        return self._kernels.time_order(t) if self._kernels is not None else time_order(t)

    def _reachable(self, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        if self._kernels is not None:
            ok, dx, dy = self._kernels.link_terms(self.nodes.ids, self.nodes.xy, src, dst)
            return ok & (np.hypot(dx, dy) <= self.range_m)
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
