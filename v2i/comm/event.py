"""An event-level IEEE 802.11p model: frame by frame, with UDP and TCP on top.

Discrete events (a heap of tuples ordered by time): channel access, start
and end of each frame on the air, MAC ACKs, ACK timeouts (scheduled only
when no ACK came) and TCP timers.

PHY
    At the start of a frame, the received power in the sender's near set
    (where it can be sensed or received, from a spatial index per position
    update) is the mean power of :mod:`~v2i.comm.propagation` times a
    Nakagami gain drawn for this frame and receiver (one numpy row over the
    set); beyond it, down to a cutoff, the frame only interferes, at its mean
    power, which is summed at the end of each reception it overlapped (from a
    log of the senders on the air), and only where it can change the
    decision. A node that is idle (not transmitting: half duplex; not
    already locked on a frame: no message-in-message) and hears the frame
    at or above the sensitivity locks on it. At the end, it decodes the frame if its SINR reached the
    rate's minimum (:data:`~v2i.comm.phy.MIN_SINR_DB`), the interference
    being the summed power of every frame that overlapped it in time (a
    conservative bound of the instantaneous sum); a frame that keeps
    enough SINR over a weaker overlapping one is captured. The noise floor
    is :func:`~v2i.comm.phy.noise_floor_dbm` unless given.
MAC (EDCA)
    One queue per access category per node. A frame at the head of a queue
    gets a backoff drawn in ``[0, CW]`` slots; the counter runs once the
    medium has been idle for AIFS and freezes while the node senses the
    medium busy (summed power of ongoing frames at or above the
    carrier-sense threshold, or its own transmission). A counter reaching 0
    sends the frame; stations whose counters reach 0 in the same slot collide.
    Unicast frames are answered by a MAC ACK at the basic rate after SIFS;
    without it, the frame is retried with the window doubled (up to CWmax)
    until ``retry_limit`` attempts. Broadcasts are sent once. Every new head
    frame draws a fresh backoff (no immediate access), which matters when
    several applications hand over frames at the same instant.
Application rows
    A row given at ``t`` with a later ``sent`` waits in the event heap until
    ``sent`` (its hand-over time, :mod:`~v2i.comm.base`), so on-board units
    with their own clocks reach the MAC at their own instants.
IP, UDP, TCP
    IPv4 + UDP datagrams; a TCP per connection with a three-way handshake
    (SYN retransmitted after 1, 2, 4 ... s), one segment per application
    message, a cumulative ACK per segment, in-order delivery (out-of-order
    segments are held), the RFC 6298 RTO with Karn's rule and exponential
    backoff (retransmitting the oldest unacknowledged segment) and a FIN on
    close.
"""

from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np

from . import phy
from . import tcp as tcpm
from .base import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommStats, Delivered, Event
from .connections import CLOSED, OPEN, OPENING, ConnectionTable
from .pending import copy_rows, join, split
from .radio import RadioModel, check_time, connect_args, position_args

# Event kinds.
_ACCESS, _TX_END, _ACK_TX, _ACK_TIMEOUT, _TCP_TIMER, _APP = range(6)
# Frame kinds.
_BCAST, _DATA, _ACK = range(3)
# TCP segment kinds.
_SYN, _SYNACK, _PACK, _SEG, _FIN = range(5)
_EPS = 1e-9  # s, tolerance when comparing event times on the slot grid


class _Frame:
    __slots__ = (
        "fid",
        "kind",
        "src",
        "dst_slot",
        "dst",
        "air",
        "sinr",
        "pkt",
        "nb",
        "rx",
        "edcaf",
        "seq",
        "over",
        "t_end",
        "token",
    )

    def __init__(self, kind, src, dst_slot, dst, air, sinr, pkt, edcaf=None, seq=0):
        self.kind, self.src, self.dst_slot, self.dst, self.air, self.sinr = kind, src, dst_slot, dst, air, sinr
        self.pkt, self.edcaf, self.seq = pkt, edcaf, seq
        self.fid = -1
        self.nb = self.rx = None
        self.over = None  # slots of the senders of the frames on the air when this one started
        self.t_end = math.inf  # s, end of this frame on the air
        self.token = 0  # exchange token of a data frame at its end (its ACK timeout carries it)


class _Edcaf:
    """One access category of one node: queue, contention window, backoff counter."""

    __slots__ = (
        "slot",
        "aifs",
        "cwmin",
        "cwmax",
        "queue",
        "cw",
        "counter",
        "count_start",
        "token",
        "retries",
        "in_exchange",
        "scheduled",
    )

    def __init__(self, slot, ac):
        aifsn, self.cwmin, self.cwmax = phy.EDCA[ac]
        self.slot = slot
        self.aifs = phy.SIFS_S + aifsn * phy.SLOT_S
        self.queue: deque = deque()
        self.cw = self.cwmin
        self.counter = -1  # -1: no backoff drawn for the head frame yet
        self.count_start = math.inf
        self.token = 0
        self.retries = 0
        self.in_exchange = False
        self.scheduled = math.inf


class _Tcp:
    __slots__ = (
        "cid",
        "ends",
        "state",
        "snd_next",
        "unacked",
        "rcv_next",
        "ooo",
        "srtt",
        "rttvar",
        "backoff",
        "timer",
        "syn_tries",
        "closing",
    )

    def __init__(self, cid, a, b):
        self.cid = cid
        self.ends = (a, b)
        self.state = OPENING
        self.snd_next = [0, 0]
        self.unacked: list[dict] = [{}, {}]  # seq -> [row, first_sent, retransmitted]
        self.rcv_next = [0, 0]
        self.ooo: list[dict] = [{}, {}]
        self.srtt = [math.nan, math.nan]
        self.rttvar = [0.0, 0.0]
        self.backoff = [0, 0]
        self.timer = [0, 0]  # tokens of the retransmission timers per direction
        self.syn_tries = 0
        self.closing = False


class EventLevel80211p(RadioModel):
    """Discrete-event IEEE 802.11p (EDCA) with IPv4, UDP and TCP.

    Takes the parameters of :class:`~v2i.comm.radio.RadioModel` (propagation, MAC, TCP).
    """

    name = "event"
    capabilities = frozenset({"range", "loss", "delay", "contention", "interference"})

    # -- set-up ----------------------------------------------------------------
    def attach(self, rsu_ids, rsu_xy, params=None, rng=None) -> None:
        """Start fresh with fixed RSU nodes: ids and (n, 2) positions (m), the radio parameters and the comm stream."""
        self._attach_radio(params, rng)
        from . import medium  # numba: imported where first needed, so `import v2i` stays light

        self._k = medium
        p, m = self.params, self.mac_params
        self.basic = m.basic_rate_bps
        self.sens_mw = 10.0 ** (p.sensitivity_dbm / 10.0)
        cs = m.cs_threshold_dbm if m.cs_threshold_dbm is not None else p.sensitivity_dbm
        self.cs_mw = 10.0 ** (cs / 10.0)
        nf = m.noise_floor_dbm if m.noise_floor_dbm is not None else phy.noise_floor_dbm(p.sensitivity_dbm, self.rate)
        self.noise_mw = 10.0 ** (nf / 10.0)
        # Near set: where a frame can be received or sensed (with its fading drawn); beyond it,
        # down to the interference cutoff, it only interferes, at its mean power.
        self.near_dbm = min(p.sensitivity_dbm, cs) - m.fade_margin_db
        self.cut_dbm = min(nf - m.interference_margin_db, self.near_dbm)
        self.near_m = max(
            self.prop.range_m(p.tx_power_dbm, self.near_dbm, tx_is_rsu=a, rx_is_rsu=b)
            for a in (False, True)
            for b in (False, True)
        )
        self._far_table()
        self.sinr_data = 10.0 ** (phy.MIN_SINR_DB[self.rate] / 10.0)
        self.sinr_ack = 10.0 ** (phy.MIN_SINR_DB[self.basic] / 10.0)
        self.t_ack = phy.ack_airtime_s(self.basic)
        self.ack_timeout = phy.SIFS_S + phy.SLOT_S + phy.PREAMBLE_S + phy.SIGNAL_S + self.t_ack
        self.ac = m.access_category
        self._const_m = self.prop_params.fading == "none" or self.prop_params.nakagami_m_far in (
            None,
            self.prop_params.nakagami_m,
        )
        self._fade = self.prop_params.fading != "none"
        self._gbuf = np.zeros(0)
        self._gpos = 0
        # Node slots: stable indices into the per-node arrays while a node exists.
        self.cap = 0
        self.slot_of: dict[int, int] = {}
        self._free: list[int] = []
        self._freeing: list[int] = []
        self._grow(max(64, 2 * len(rsu_ids)))
        self.now = 0.0
        self.heap: list = []
        self._seq = 0
        self._fid = 0
        self.active: dict[int, _Frame] = {}
        self._on_air: dict[int, int] = {}  # frame id -> sender slot, for the frames in `active`, in order
        self._log: list[int] = []  # senders of the frames started since the medium was last empty
        self._log_base = 0
        self.edcafs: dict[int, _Edcaf] = {}
        self._rows_ok = False
        self._mac_seq: dict[tuple[int, int], int] = {}
        self._seq_mac = 0  # sequence number of the last data frame (the MAC duplicate filter's)
        self._out: list[np.ndarray] = []
        self._events: list[tuple] = []
        self.conns = ConnectionTable()
        self.tcps: list[_Tcp] = []
        self._stats = CommStats()
        self._stats.extra.update(
            frames=0,
            collisions=0,
            mac_retries=0,
            mac_failures=0,
            queue_drops=0,
            events=0,
            tcp_retransmissions=0,
            oversize=0,
            acks=0,
        )
        self._airtimes: dict[tuple[int, str], float] = {}
        self.rsu_ids = np.asarray(rsu_ids, np.int64)
        self._place(self.rsu_ids, np.asarray(rsu_xy, float).reshape(-1, 2))

    def _grow(self, cap: int) -> None:
        old = self.cap

        def g(name, dtype, fill):
            new = np.full(cap, fill, dtype)
            if old:
                new[:old] = getattr(self, name)
            setattr(self, name, new)

        g("ids", np.int64, -1)
        g("present", bool, False)
        g("is_rsu", bool, False)
        g("rx_lock", np.int64, -1)
        # The state the medium's kernels update (v2i.comm.medium), as rows of two tables, with one
        # view per row: sensed, intf, rxpow (mW, power of the frame a node is locked on), idle_since (s);
        # txing, busy, has_cont.
        from . import medium  # numba: imported where first needed, so `import v2i` stays light

        real = np.zeros((4, cap))
        flag = np.zeros((3, cap), bool)
        if old:
            real[:, :old] = self._real
            flag[:, :old] = self._flag
        self._real, self._flag = real, flag
        self.sensed, self.intf, self.rxpow, self.idle_since = (
            real[medium.SENSED],
            real[medium.INTF],
            real[medium.RXPOW],
            real[medium.IDLE_SINCE],
        )
        self.txing, self.busy, self.has_cont = flag[medium.TXING], flag[medium.BUSY], flag[medium.HAS_CONT]
        # Output buffers of the kernels (receivers and nodes whose backoff changes; decisions; mW).
        self._ibuf = np.zeros((2, cap + 1), np.int64)
        self._bbuf = np.zeros((2, cap + 1), bool)
        self._fbuf = np.zeros(cap + 1)
        xy = np.zeros((cap, 2))
        if old:
            xy[:old] = self.xy
        self.xy = xy
        self._free.extend(range(cap - 1, old - 1, -1))
        self.cap = cap
        self._rows_ok = False

    def _place(self, ids: np.ndarray, xy: np.ndarray) -> None:
        for node, pos in zip(ids.tolist(), xy):
            s = self.slot_of.get(node)
            if s is None:
                if not self._free:
                    self._grow(2 * self.cap)
                s = self._free.pop()
                self.slot_of[node] = s
                self.ids[s] = node
                self.present[s] = True
                self.is_rsu[s] = node < VEHICLE_BASE
                self.sensed[s] = 0.0
                self.busy[s] = False
                self.idle_since[s] = self.now
                self.rx_lock[s] = -1
                self.intf[s] = 0.0
            self.xy[s] = pos

    # -- positions -----------------------------------------------------------------
    def update_positions(self, ids, xy, t) -> None:
        """Set the vehicle nodes present at ``t`` (s) and their (n, 2) positions (m); nodes absent now are gone."""
        t, ids, xy = position_args(ids, xy, t)
        self._run(t)
        # Slots of nodes gone at the previous update are free now (their frames have ended).
        self._free.extend(self._freeing)
        self._freeing = []
        new = set(ids.tolist())
        gone = [n for n in self.slot_of if n >= VEHICLE_BASE and n not in new]
        for n in gone:
            s = self.slot_of.pop(n)
            self.present[s] = False
            self.ids[s] = -1
            e = self.edcafs.pop(s, None)
            if e is not None:
                e.token += 1
                self._stats.dropped += sum(1 for f in e.queue if f.pkt is not None and f.pkt[0] in ("udp", "bcast"))
                self.has_cont[s] = False
            self._freeing.append(s)
        if gone:
            gset = set(gone)
            for c in self.tcps:
                if c.state != CLOSED and (c.ends[0] in gset or c.ends[1] in gset):
                    self._tcp_break(c, t)
        self._rows_ok = False
        self._place(ids, xy)

    def _slot(self, node: int) -> int:
        return self.slot_of.get(int(node), -1)

    # -- event loop ------------------------------------------------------------------
    def _push(self, t, kind, a, b=0) -> None:
        self._seq += 1
        heapq.heappush(self.heap, (t, self._seq, kind, a, b))

    def _run(self, until: float) -> None:
        heap = self.heap
        pop = heapq.heappop
        edcafs = self.edcafs
        limit = until + _EPS
        n = 0
        while heap and heap[0][0] <= limit:
            t, _, kind, a, b = pop(heap)
            if t > self.now:
                self.now = t
            n += 1
            if kind == _ACCESS:
                # A backoff reaching 0, unless frozen (token moved on) or its node gone since.
                if a.token == b and edcafs.get(a.slot) is a:
                    self._access(a, t)
            elif kind == _TX_END:
                self._tx_end(a, t)
            elif kind == _ACK_TX:
                self._ack_tx(a, t)
            elif kind == _ACK_TIMEOUT:
                if a.token == b and a.in_exchange:
                    self._exchange_failed(a, t)
            elif kind == _APP:
                a(b, t)  # an application row reaching its hand-over time
            else:
                self._tcp_timer(a, b, t)
        self._stats.extra["events"] += n
        self.now = max(self.now, until)

    def advance(self, until) -> Delivered:
        """Run the model up to ``until`` (s); return the messages and connection events delivered meanwhile."""
        until = check_time(until)
        self._run(until)
        msgs = join(self._out, MESSAGE_DTYPE)
        self._out = []
        ev = np.zeros(len(self._events), EVENT_DTYPE)
        for i, (cid, kind, t) in enumerate(self._events):
            ev[i] = (cid, kind, t, self.conns.src[cid], self.conns.dst[cid])
        self._events = []
        return Delivered(msgs[np.argsort(msgs["recv"], kind="stable")], ev[np.argsort(ev["t"], kind="stable")])

    def stats(self) -> CommStats:
        """Counters of the run so far (messages, bytes, delays in s, connections, model-specific extras)."""
        return self._stats

    # -- MAC: queues and contention -------------------------------------------------
    def _enqueue(self, node: int, frame: _Frame, t: float) -> bool:
        s = self._slot(node)
        if s < 0:
            return False
        e = self.edcafs.get(s)
        if e is None:
            e = self.edcafs[s] = _Edcaf(s, self.ac)
        if len(e.queue) >= self.mac_params.queue_limit:
            self._stats.extra["queue_drops"] += 1
            return False
        frame.src = s
        frame.edcaf = e
        e.queue.append(frame)
        self.has_cont[s] = True
        if len(e.queue) == 1 and not e.in_exchange:
            e.counter = int(self.rng.integers(0, e.cw + 1))
            self._resume(e, t)
        return True

    def _resume(self, e: _Edcaf, t: float) -> None:
        """Schedule the end of the backoff of ``e`` if its medium is idle."""
        s = e.slot
        if self.busy[s] or not e.queue or e.in_exchange:
            e.count_start = math.inf
            return
        start = float(self.idle_since[s]) + e.aifs
        if t > start + _EPS:
            # Join the slot grid that started AIFS after the medium went idle.
            start += math.ceil((t - start) / phy.SLOT_S - _EPS) * phy.SLOT_S
        e.count_start = start
        e.token += 1
        e.scheduled = start + e.counter * phy.SLOT_S
        self._seq += 1
        heapq.heappush(self.heap, (e.scheduled, self._seq, _ACCESS, e, e.token))

    def _freeze(self, e: _Edcaf, t: float) -> None:
        if e.count_start == math.inf or e.scheduled <= t + _EPS:
            return  # not counting, or its counter reaches 0 in this very slot: it transmits (collision)
        if t > e.count_start - _EPS:
            # Slots that ended idle before the medium turned busy; one ending exactly
            # at that instant counts (the decrement of Bianchi's busy slot).
            done = int(math.floor((t - e.count_start) / phy.SLOT_S + 1e-6))
            e.counter -= min(done, e.counter)
        e.count_start = math.inf
        e.token += 1

    def _access(self, e: _Edcaf, t: float) -> None:
        if self.txing[e.slot]:
            # Its node is sending an ACK: a busy medium, counted as a collision.
            self._retry(e, t)
            return
        e.count_start = math.inf
        e.in_exchange = True
        f = e.queue[0]
        self._tx_start(f, t)

    def _done(self, e: _Edcaf, t: float) -> None:
        """Head frame finished (sent, or dropped after the retry limit): next frame's backoff."""
        e.queue.popleft()
        e.in_exchange = False
        e.retries = 0
        e.cw = e.cwmin
        if e.queue:
            e.counter = int(self.rng.integers(0, e.cw + 1))
            self._resume(e, t)
        else:
            e.counter = -1
            self.has_cont[e.slot] = False

    def _retry(self, e: _Edcaf, t: float) -> None:
        e.retries += 1
        e.in_exchange = False
        f = e.queue[0]
        if f.kind == _BCAST or e.retries >= self.mac_params.retry_limit:
            if f.kind != _BCAST:
                self._stats.extra["mac_failures"] += 1
            self._done(e, t)
            return
        self._stats.extra["mac_retries"] += 1
        e.cw = min(2 * e.cw + 1, e.cwmax)
        e.counter = int(self.rng.integers(0, e.cw + 1))
        self._resume(e, t)

    def _exchange_failed(self, e: _Edcaf, t: float) -> None:
        self._retry(e, t)

    # -- PHY: frames on the air -------------------------------------------------------
    def _build_rows(self) -> None:
        """Near sets of every node, from a spatial index over the positions of this update.

        For each present node (the sender) the present nodes whose mean power
        from it reaches :attr:`near_dbm`, as one CSR table: ``_nb_ptr[s]`` ..
        ``_nb_ptr[s + 1]`` index ``_nb_idx`` (receiver slots, sorted),
        ``_nb_mw`` (mW, mean received power) and ``_nb_d`` (m).
        """
        from scipy.spatial import cKDTree  # imported here: `import v2i` stays light

        slots = np.flatnonzero(self.present)
        if slots.size > 1:
            pairs = cKDTree(self.xy[slots]).query_pairs(self.near_m, output_type="ndarray")
        else:
            pairs = np.zeros((0, 2), np.int64)
        i = slots[np.concatenate([pairs[:, 0], pairs[:, 1]])]
        j = slots[np.concatenate([pairs[:, 1], pairs[:, 0]])]
        d = np.hypot(self.xy[i, 0] - self.xy[j, 0], self.xy[i, 1] - self.xy[j, 1])
        dbm = self.prop.mean_rx_dbm(self.params.tx_power_dbm, d, tx_is_rsu=self.is_rsu[i], rx_is_rsu=self.is_rsu[j])
        keep = dbm >= self.near_dbm  # the radius is the largest over antenna pairs; the budget decides
        i, j, d, dbm = i[keep], j[keep], d[keep], dbm[keep]
        order = np.lexsort((j, i))
        self._nb_idx = j[order]
        self._nb_mw = 10.0 ** (dbm[order] / 10.0)
        self._nb_d = d[order]
        self._nb_ptr = np.concatenate([[0], np.cumsum(np.bincount(i, minlength=self.cap))]).tolist()
        self._rows_ok = True

    def _row(self, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(receiver slots, mean mW, distances m) of the near set of sender ``s``."""
        if not self._rows_ok:
            self._build_rows()
        a, b = self._nb_ptr[s], self._nb_ptr[s + 1]
        return self._nb_idx[a:b], self._nb_mw[a:b], self._nb_d[a:b]

    def _far_table(self) -> None:
        """Far interference (mW) on a 0.5 m distance grid per (tx RSU?, rx RSU?) pair.

        The mean power where a pair is beyond the near set and above the
        interference cutoff, 0 elsewhere; far interference is interpolated
        here (relative error below 1e-4 beyond 100 m) rather than running the
        path-loss model per pair. One table when RSU and vehicle antennas
        are alike (the default).
        """
        p = self.params
        cut = self.cut_dbm if math.isfinite(self.cut_dbm) else None
        reach = max(
            self.prop.range_m(p.tx_power_dbm, cut, tx_is_rsu=a, rx_is_rsu=b) if cut is not None else 20_000.0
            for a in (False, True)
            for b in (False, True)
        )
        step = 0.5
        d = np.arange(0.0, reach + 2 * step, step)
        tables = []
        for a, b in ((False, False), (False, True), (True, False), (True, True)):
            dbm = self.prop.mean_rx_dbm(p.tx_power_dbm, d, tx_is_rsu=a, rx_is_rsu=b)
            tables.append(np.where((dbm < self.near_dbm) & (dbm >= self.cut_dbm), 10.0 ** (dbm / 10.0), 0.0))
        tables[0][-1] = 0.0  # beyond the table: neglected (np.interp holds the last value)
        self._far_one = all(np.array_equal(tables[0], x) for x in tables[1:])
        self._far_span = d[-1] + 1.0  # m, offset between the four tables in one lookup
        if self._far_one:
            self._far_grid, self._far_tab = d, tables[0]
        else:
            for x in tables:
                x[-1] = 0.0
            self._far_grid = np.concatenate([d + k * self._far_span for k in range(4)])
            self._far_tab = np.concatenate(tables)
        self._far_reach = float(d[-1])
        self._far_max = float(self._far_tab.max())  # mW, the most a far sender adds at one receiver

    def _far_mw(self, src, dst) -> np.ndarray:
        """mW, mean power of senders ``src`` at receivers ``dst`` (slots, broadcast together).

        Non-zero where the pair is beyond the near set and above the interference cutoff; 0 elsewhere.
        """
        xy = self.xy
        d = np.hypot(xy[src, 0] - xy[dst, 0], xy[src, 1] - xy[dst, 1])
        if self._far_one:
            return np.interp(d, self._far_grid, self._far_tab, right=0.0)
        k = 2 * self.is_rsu[src] + self.is_rsu[dst].astype(np.int64)
        return np.interp(np.minimum(d, self._far_reach) + k * self._far_span, self._far_grid, self._far_tab)

    def _gains(self, d: np.ndarray) -> np.ndarray:
        if self.prop_params.fading == "none":
            return 1.0
        if not self._const_m:
            return self.prop.fading_gain(d, self.rng)
        n = d.size
        if self._gpos + n > self._gbuf.size:
            m = self.prop_params.nakagami_m
            self._gbuf = self.rng.gamma(m, 1.0 / m, size=max(1 << 16, 4 * n))
            self._gpos = 0
        g = self._gbuf[self._gpos : self._gpos + n]
        self._gpos += n
        return g

    def _tx_start(self, f: _Frame, t: float) -> None:
        """Put ``f`` on the air at ``t`` (s): carrier sense, locks and interference in its near set.

        The frame adds its faded power (mW) to the sensed power of its near
        set and to the interference of the receptions under way there; the
        idle receivers that hear it at or above the sensitivity lock on it.
        Its mean power at receivers beyond the near set is accounted for at
        the end of each reception it overlapped (:meth:`_tx_end`), not here:
        only the receivers still locked then need it.
        """
        s = f.src
        if not self._rows_ok:
            self._build_rows()
        a, b = self._nb_ptr[s], self._nb_ptr[s + 1]
        nb = self._nb_idx[a:b]
        rx = self._nb_mw[a:b]
        if self._fade:
            g0 = self._gpos
            if self._const_m and g0 + b - a <= self._gbuf.size:
                # Inline the common case of _gains: the next draws of the buffered Nakagami gains.
                self._gpos = g0 + b - a
                rx = rx * self._gbuf[g0 : g0 + b - a]
            else:
                rx = rx * self._gains(self._nb_d[a:b])
        self._fid += 1
        fid = f.fid = self._fid
        f.nb = nb
        f.rx = rx
        f.t_end = t + f.air
        active = self.active
        # Overlap bookkeeping: the senders on the air now; those that start before f ends are logged.
        f.over = list(self._on_air.values()) if active else None
        # The log holds the sender of frame k at index k - 1 - _log_base: frames started after f are
        # the entries from index fid - _log_base on.
        self._log.append(s)
        # Half duplex: a transmitting node loses what it was receiving, and locks on nothing; the
        # frame adds power to its near set (new locks, nodes turning busy), in one compiled loop.
        nch = self._k.frame_start(
            nb, rx, self._real, self._flag, self.rx_lock, s, fid, self.sens_mw, self.cs_mw, self._ibuf
        )
        active[fid] = f
        self._on_air[fid] = s
        self._stats.extra["frames"] += 1
        self._seq += 1
        heapq.heappush(self.heap, (f.t_end, self._seq, _TX_END, f, 0))
        if nch:
            edcafs = self.edcafs
            for k in self._ibuf[1, :nch].tolist():
                e = edcafs.get(k)
                if e is not None:
                    self._freeze(e, t)

    def _overlapping(self, f: _Frame) -> list[int]:
        """Slots of the senders of every frame that overlapped ``f`` in time, once per frame.

        A frame overlaps ``f`` if it was on the air at its start or started before its end.
        """
        later = self._log[f.fid - self._log_base :]
        return f.over + later if f.over is not None else later

    def _tx_end(self, f: _Frame, t: float) -> None:
        """A frame leaves the air: who decoded it, the medium it frees, then what its sender's MAC does next.

        The SINR counts the noise, the near interference cumulated in
        :attr:`intf` and the mean power of the far senders of the frames that
        overlapped it in time (a conservative bound of the instantaneous
        sum). Each far sender adds at most :attr:`_far_max` (mW), so the far
        sum is looked up only for the receivers whose decision that bound
        leaves open: the decisions are those of the full sum.
        """
        kind = f.kind
        fid = f.fid
        active = self.active
        # How many frames overlapped f (the list of their senders is built only if the far sum is needed).
        n_over = len(self._log) - (fid - self._log_base) + (len(f.over) if f.over is not None else 0)
        bound = f.sinr * self._far_max * n_over if n_over else 0.0
        # Unlock the receivers (a broadcast's decide, a unicast's addressee only), release the medium.
        n_rcv, n_ok, n_open, nch = self._k.frame_end(
            f.nb,
            f.rx,
            self._real,
            self._flag,
            self.rx_lock,
            f.src,
            fid,
            -2 if kind == _BCAST else f.dst_slot,
            t,
            self.cs_mw,
            len(active) == 1,
            f.sinr,
            self.noise_mw,
            bound,
            self._ibuf,
            self._bbuf,
            self._fbuf,
        )
        # The kernel's outputs, read before anything else uses its buffers.
        changed = self._ibuf[1, :nch].tolist() if nch else None
        got = None
        decoded = n_ok > 0
        if n_open and n_over:
            srcs = np.array(self._overlapping(f), np.int64)
            if kind == _BCAST:
                rcv = self._ibuf[0, :n_rcv].copy()
                ok = self._bbuf[0, :n_rcv].copy()
                open_ = self._bbuf[1, :n_rcv]
                r = rcv[open_]
                far = self._far_mw(srcs[:, None], r[None, :]).sum(axis=0)
                ok[open_] = self.rxpow[r] >= self._fbuf[:n_rcv][open_] + f.sinr * far
                got = rcv[ok]
            else:
                d = f.dst_slot
                decoded = float(self.rxpow[d]) >= float(self._fbuf[0]) + f.sinr * self._far_mw(srcs, d).sum()
        elif kind == _BCAST:
            got = self._ibuf[0, :n_rcv][self._bbuf[0, :n_rcv]]
        del active[fid]
        del self._on_air[fid]
        if active and len(self._log) > 4096:
            self._trim_log()
        elif not active:
            # No frame on the air: the overlap log has no reader left.
            self._log.clear()
            self._log_base = self._fid
        if changed is not None:
            edcafs = self.edcafs
            for k in changed:
                e = edcafs.get(k)
                if e is not None:
                    self._resume(e, t)
        if kind == _BCAST:
            self._stats.extra["collisions"] += n_rcv - got.size
            self._deliver_bcast(f, got, t)
            self._done(f.edcaf, t)
            return
        # Unicast (data or MAC ACK): only the addressee's reception matters.
        if n_rcv and not decoded:
            self._stats.extra["collisions"] += 1  # the addressee heard it but lost it to interference
        if kind == _DATA:
            e = f.edcaf
            e.token += 1
            f.token = e.token
            d = f.dst_slot
            if decoded and self.ids[d] == f.dst:
                # The ACK's end decides the exchange; the ACK timeout is scheduled only when no ACK
                # comes (one event less per acknowledged frame).
                self._seq += 1
                heapq.heappush(self.heap, (t + phy.SIFS_S, self._seq, _ACK_TX, f, 0))
                self._receive(f, t)
            else:
                self._ack_timeout_at(f)
        else:  # MAC ACK
            data = f.pkt
            e = data.edcaf
            if decoded and e.in_exchange and self.edcafs.get(e.slot) is e and e.queue and e.queue[0] is data:
                e.token += 1
                self._stats.extra["acks"] += 1
                self._done(e, t)
            else:
                self._ack_timeout_at(data)

    def _ack_timeout_at(self, data: _Frame) -> None:
        """Schedule the ACK timeout of a data frame (ACK timeout after its end)."""
        self._seq += 1
        heapq.heappush(self.heap, (data.t_end + self.ack_timeout, self._seq, _ACK_TIMEOUT, data.edcaf, data.token))

    def _trim_log(self) -> None:
        """Drop the head of the overlap log that no frame on the air reads any more."""
        keep = min(self.active) - 1
        del self._log[: keep - self._log_base]
        self._log_base = keep

    def _ack_tx(self, data: _Frame, t: float) -> None:
        r = data.dst_slot
        if self.ids[r] != data.dst or self.txing[r]:
            self._ack_timeout_at(data)
            return
        ack = _Frame(_ACK, r, data.src, int(self.ids[data.src]), self.t_ack, self.sinr_ack, data)
        self._tx_start(ack, t)

    # -- delivery to the stack --------------------------------------------------------
    def _deliver_bcast(self, f: _Frame, got: np.ndarray, t: float) -> None:
        row = f.pkt[1]
        if got.size == 0:
            self._stats.dropped += 1
            return
        out = np.repeat(row, got.size)
        out["dst"] = self.ids[got]
        out["recv"] = t
        self._stats.udp_received += got.size
        self._out.append(out)

    def _receive(self, f: _Frame, t: float) -> None:
        """A unicast data frame decoded by its destination: hand it up once (MAC duplicate filter)."""
        key = (f.src, f.dst_slot)
        if self._mac_seq.get(key) == f.seq:
            return
        self._mac_seq[key] = f.seq
        pkt = f.pkt
        if pkt[0] == "udp":
            out = copy_rows(pkt[1])
            out["recv"] = t
            self._stats.udp_received += 1
            self._out.append(out)
        else:
            self._tcp_in(pkt, t)

    def _air(self, size: int, transport: str) -> float:
        key = (size, transport)
        air = self._airtimes.get(key)
        if air is None:
            air = self._airtimes[key] = float(phy.data_airtime_s(size, transport, self.rate))
        return air

    def _frame(self, kind_udp_or_tcp: str, src: int, dst: int, size: int, pkt) -> _Frame:
        self._seq_mac += 1
        air = self._air(size, kind_udp_or_tcp)
        return _Frame(_DATA, -1, self._slot(dst), dst, air, self.sinr_data, pkt, seq=self._seq_mac)

    # -- UDP ------------------------------------------------------------------------------
    def _size_ok(self, row: np.ndarray, transport: str) -> bool:
        size = int(row["size"][0])
        if 0 <= size <= phy.MAX_PAYLOAD_B[transport]:
            return True
        self._stats.extra["oversize"] += 1
        self._stats.dropped += 1
        return False

    def _hand_over(self, msgs: np.ndarray, t: float, row_fn) -> None:
        """Give each row to ``row_fn`` at its hand-over time ``max(t, sent)``: now, or from the heap."""
        now, later, tau, invalid = split(msgs, t)
        self._stats.dropped += invalid
        # One copy per batch (the stack writes into its rows), each row a view of it.
        if now.size:
            now = copy_rows(now)
            for i in range(now.size):
                row_fn(now[i : i + 1], t)
        if later.size:
            later = copy_rows(later)
            for i, when in enumerate(tau.tolist()):
                self._push(when, _APP, row_fn, later[i : i + 1])

    def broadcast(self, msgs, t) -> None:
        """UDP broadcast of each row of ``msgs`` from ``msgs['src']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        self._run(t)
        self._hand_over(msgs, t, self._broadcast_row)

    def _broadcast_row(self, row: np.ndarray, t: float) -> None:
        self._stats.udp_sent += 1
        if not self._size_ok(row, "udp"):
            return
        air = self._air(int(row["size"][0]), "udp")
        f = _Frame(_BCAST, -1, -1, -1, air, self.sinr_data, ("bcast", row))
        if not self._enqueue(int(row["src"][0]), f, t):
            self._stats.dropped += 1

    def unicast(self, msgs, t) -> None:
        """UDP unicast of each row of ``msgs`` to ``msgs['dst']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        self._run(t)
        self._hand_over(msgs, t, self._unicast_row)

    def _unicast_row(self, row: np.ndarray, t: float) -> None:
        self._stats.udp_sent += 1
        if not self._size_ok(row, "udp"):
            return
        dst, src = int(row["dst"][0]), int(row["src"][0])
        if self._slot(dst) < 0 or dst == src:
            self._stats.dropped += 1
            return
        f = self._frame("udp", src, dst, int(row["size"][0]), ("udp", row))
        if not self._enqueue(src, f, t):
            self._stats.dropped += 1

    # -- TCP ------------------------------------------------------------------------------
    def connect(self, src, dst, t) -> np.ndarray:
        """Open TCP connections ``src[i] -> dst[i]`` at ``t`` (s); return their ids (int64)."""
        t, src, dst = connect_args(src, dst, t)
        self._run(t)
        ids = self.conns.add(src, dst, t)
        self._stats.connections_opened += ids.size
        for cid, a, b in zip(ids.tolist(), src.tolist(), dst.tolist()):
            c = _Tcp(cid, a, b)
            self.tcps.append(c)
            if self._slot(a) < 0 or self._slot(b) < 0 or a == b:
                self._tcp_fail(c, t)
                continue
            self._syn(c, t)
        return ids

    def _syn(self, c: _Tcp, t: float) -> None:
        self._tcp_out(c, 0, _SYN, 0, None, t)
        c.timer[0] += 1
        wait = min(self.tcp_params.initial_rto_s * 2.0**c.syn_tries, self.tcp_params.max_rto_s)
        self._push(t + wait, _TCP_TIMER, c, (0, c.timer[0]))

    def _tcp_out(self, c: _Tcp, d: int, kind: int, seq: int, row, t: float) -> None:
        """Hand a segment from end ``d`` of ``c`` to IP/MAC."""
        src, dst = c.ends[d], c.ends[1 - d]
        size = int(row["size"][0]) if row is not None else 0
        f = self._frame("tcp", src, dst, size, ("tcp", c, d, kind, seq, row))
        if f.dst_slot < 0 or not self._enqueue(src, f, t):
            if kind == _SEG:
                pass  # counted when the connection breaks or the segment is retransmitted

    def send(self, msgs, t) -> None:
        """Send each row of ``msgs`` over its TCP connection ``msgs['conn']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        self._run(t)
        self._hand_over(msgs, t, self._send_row)

    def _send_row(self, row: np.ndarray, t: float) -> None:
        st = self._stats
        st.tcp_sent += 1
        src = int(row["src"][0])
        if src >= VEHICLE_BASE:
            st.tcp_bytes_sent_by_vehicles += int(row["size"][0])
        if not self._size_ok(row, "tcp"):
            return
        cid = int(row["conn"][0])
        if not (0 <= cid < len(self.tcps)):
            st.dropped += 1
            return
        c = self.tcps[cid]
        if c.state != OPEN or c.closing or src not in c.ends:
            st.dropped += 1
            return
        d = 0 if src == c.ends[0] else 1
        row["dst"] = c.ends[1 - d]
        seq = c.snd_next[d]
        c.snd_next[d] += 1
        c.unacked[d][seq] = [row, t, False]
        self._tcp_out(c, d, _SEG, seq, row, t)
        if len(c.unacked[d]) == 1:
            self._arm(c, d, t)

    def _rto(self, c: _Tcp, d: int) -> float:
        # The scalar form of tcpm.rto (RFC 6298 (2.2)-(2.5)): numpy on 0-d arrays costs more than the
        # arithmetic, once per segment and ACK.
        p = self.tcp_params
        srtt = c.srtt[d]
        raw = p.initial_rto_s if math.isnan(srtt) else srtt + max(1e-3, tcpm.K * c.rttvar[d])
        r = min(max(raw, p.min_rto_s), p.max_rto_s)
        return min(r * 2.0 ** c.backoff[d], p.max_rto_s)

    def _arm(self, c: _Tcp, d: int, t: float) -> None:
        c.timer[d] += 1
        self._push(t + self._rto(c, d), _TCP_TIMER, c, (d, c.timer[d]))

    def _tcp_timer(self, c: _Tcp, key, t: float) -> None:
        d, token = key
        if c.timer[d] != token or c.state == CLOSED:
            return
        if c.state == OPENING:
            c.syn_tries += 1
            if c.syn_tries > self.tcp_params.syn_retries:
                self._tcp_fail(c, t)
            else:
                self._syn(c, t)
            return
        if not c.unacked[d]:
            return
        c.backoff[d] += 1
        if c.backoff[d] > self.tcp_params.max_retransmissions:
            self._tcp_break(c, t)
            return
        seq = min(c.unacked[d])
        entry = c.unacked[d][seq]
        entry[2] = True
        self._stats.extra["tcp_retransmissions"] += 1
        self._tcp_out(c, d, _SEG, seq, entry[0], t)
        self._arm(c, d, t)

    def _tcp_in(self, pkt, t: float) -> None:
        _, c, d, kind, seq, row = pkt
        r = 1 - d  # the receiving end
        if c.state == CLOSED:
            return
        if kind == _SYN:
            self._tcp_out(c, 1, _SYNACK, 0, None, t)
        elif kind == _SYNACK:
            if c.state == OPENING:
                c.state = OPEN
                self.conns.state[c.cid] = OPEN
                c.timer[0] += 1
                self._stats.connections_established += 1
                self._events.append((c.cid, Event.ESTABLISHED, t))
            self._tcp_out(c, 0, _PACK, c.rcv_next[0], None, t)
        elif kind == _SEG:
            if seq == c.rcv_next[r]:
                self._app(row, t)
                c.rcv_next[r] += 1
                held = c.ooo[r]
                while c.rcv_next[r] in held:
                    self._app(held.pop(c.rcv_next[r]), t)
                    c.rcv_next[r] += 1
            elif seq > c.rcv_next[r]:
                c.ooo[r][seq] = row
            self._tcp_out(c, r, _PACK, c.rcv_next[r], None, t)
        elif kind == _PACK:
            # Cumulative ACK from end d for the data end r sent.
            una = c.unacked[r]
            if not una:
                return
            acked = [s for s in una if s < seq]
            if not acked:
                return
            newest = max(acked)
            row0, sent, retx = una[newest]
            for s in acked:
                del una[s]
            if not retx:  # Karn's rule
                # The scalar form of tcpm.rtt_update (RFC 6298 (2.2)/(2.3)).
                sample, srtt = t - sent, c.srtt[r]
                if math.isnan(srtt):
                    c.srtt[r], c.rttvar[r] = sample, sample / 2.0
                else:
                    c.rttvar[r] = (1 - tcpm.BETA) * c.rttvar[r] + tcpm.BETA * abs(srtt - sample)
                    c.srtt[r] = (1 - tcpm.ALPHA) * srtt + tcpm.ALPHA * sample
            c.backoff[r] = 0
            if una:
                self._arm(c, r, t)
            else:
                c.timer[r] += 1

    def _app(self, row, t: float) -> None:
        dst = int(row["dst"][0])
        if self._slot(dst) < 0:
            self._stats.dropped += 1
            return
        out = copy_rows(row)
        out["recv"] = t
        st = self._stats
        st.tcp_delivered += 1
        st.tcp_delay_sum += float(t - row["sent"][0])
        if dst < VEHICLE_BASE:
            st.tcp_bytes_received_by_rsus += int(row["size"][0])
        self._out.append(out)

    def close(self, conns, t) -> None:
        """Close connections ``conns`` at ``t`` (s) (FIN); each peer gets an ``Event.CLOSED``."""
        t = check_time(t)
        self._run(t)
        for cid in np.atleast_1d(np.asarray(conns, np.int64)).tolist():
            if not (0 <= cid < len(self.tcps)):
                continue
            c = self.tcps[cid]
            if c.state == CLOSED or c.closing:
                continue
            was_open = c.state == OPEN
            c.closing = True
            if was_open:
                self._tcp_out(c, 0, _FIN, 0, None, t)
                self._tcp_out(c, 1, _FIN, 0, None, t)
            else:
                c.timer[0] += 1
            c.state = CLOSED if not any(c.unacked) else OPEN
            self.conns.state[cid] = CLOSED
            self._events.append((cid, Event.CLOSED, t))

    def _tcp_fail(self, c: _Tcp, t: float) -> None:
        c.state = CLOSED
        c.timer = [c.timer[0] + 1, c.timer[1] + 1]
        self.conns.state[c.cid] = CLOSED
        self._stats.connections_failed += 1
        self._events.append((c.cid, Event.FAILED, t))

    def _tcp_break(self, c: _Tcp, t: float) -> None:
        if c.state == OPENING:
            self._tcp_fail(c, t)
            return
        lost = len(c.unacked[0]) + len(c.unacked[1])
        self._stats.dropped += lost
        c.unacked = [{}, {}]
        c.state = CLOSED
        c.timer = [c.timer[0] + 1, c.timer[1] + 1]
        if not c.closing:
            self._events.append((c.cid, Event.CLOSED, t))
        self.conns.state[c.cid] = CLOSED
