"""A fast statistical 802.11p model: link budget, Bianchi-type MAC, modelled TCP.

Everything is columnar: a batch of messages is one set of numpy draws, with
no Python object per message.

Channel
    A frame from ``s`` reaches ``r`` when the faded power (mean from
    :mod:`~v2i.comm.propagation`, Nakagami gain drawn per frame and receiver)
    reaches the sensitivity and no collision hits it.
MAC
    At each position update the stations within carrier-sense range of each
    other form a graph; their offered frame rates (counted over the last
    update interval) feed the finite-load Bianchi fixed point of
    :func:`~v2i.comm.mac.finite_load_fixed_point`, which gives per station
    the probability ``p`` that an attempt collides with a neighbour's and the
    mean slot length (backoff stretched by the time the medium is busy). A
    hidden-terminal term adds, at the receiver, the frames of stations in its
    carrier-sense range that the sender cannot hear (rate difference, clipped
    at 0) over a vulnerable window of two frame airtimes:
    ``h = 1 - exp(-lambda_hidden 2 T)``. An attempt's delay is AIFS plus a
    backoff drawn uniformly in ``[0, CW_k]`` slots times the mean slot, plus
    the airtime (and SIFS + ACK for unicast). Unicast frames are retried with
    the contention window doubled, up to ``retry_limit`` attempts; the ACK
    fades independently. Broadcasts get one attempt at ``CWmin``.
TCP
    Handshake (SYN, SYN-ACK) with SYN retransmissions after 1, 2, 4 ... s;
    one segment per message with a TCP ACK back; a segment or ACK lost
    after all MAC retries is retransmitted after the connection's RFC 6298
    RTO, doubled per retransmission; segments are handed to the application
    in order (a lost one holds the later ones: head-of-line blocking); too
    many retransmissions break the connection (:attr:`Event.CLOSED`).
    Retransmissions are drawn when they are due, with the positions then.
Cumulated interference from beyond carrier-sense range and capture are what
the event-level model adds; ``validate-comm compare`` shows the difference.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError
from . import mac, phy
from . import tcp as tcpm
from .base import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommStats, Delivered, Event
from .connections import CLOSED, OPEN, OPENING, ConnectionTable
from .nodes import NodePositions
from .pending import BROADCAST, SEND, UNICAST, PendingRows, split
from .propagation import Propagation, PropagationParams

#: dB below the sensitivity beyond which the mean power is ignored as a candidate:
#: P(Gamma(m, 1/m) > 10) < 5e-5 for every m >= 1.
FADE_MARGIN_DB = 10.0


def _check_t(t) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ConfigError(f"time t must be finite (s), got {t!r}")
    return t


class _Pool:
    """Column store of pending rows (a dict of arrays), appended in batches."""

    def __init__(self, key: str, **dtypes) -> None:
        self._dtypes = dtypes
        self._parts: dict[str, list[np.ndarray]] = {k: [] for k in dtypes}
        self._cache: dict[str, np.ndarray] | None = None
        self._key = key
        #: Smallest value of the key column (a time) among the pending rows: lets callers skip the pool.
        self.min_key = math.inf

    def _key_of(self, cols) -> np.ndarray:
        k = self._key.split(".")
        a = cols[k[0]]
        return a[k[1]] if len(k) > 1 else a

    def add(self, **cols) -> None:
        n = None
        for k, val in cols.items():
            a = np.asarray(val)
            n = a.size if a.ndim else n
        if not n:
            return
        for k, dt in self._dtypes.items():
            a = cols[k]
            if isinstance(dt, np.dtype) and dt.names:
                self._parts[k].append(np.asarray(a))
            else:
                self._parts[k].append(np.broadcast_to(np.asarray(a, dt), (n,)).copy())
        self._cache = None
        key = self._key_of({k: p[-1] for k, p in self._parts.items()})
        if key.size:
            self.min_key = min(self.min_key, float(key.min()))

    def take(self) -> dict[str, np.ndarray]:
        out = {k: (np.concatenate(p) if p else np.zeros(0, self._dtypes[k])) for k, p in self._parts.items()}
        for k in self._parts:
            self._parts[k] = []
        self.min_key = math.inf
        return out

    def put_back(self, cols: dict[str, np.ndarray], mask: np.ndarray) -> None:
        if mask.any():
            for k in self._dtypes:
                self._parts[k].append(cols[k][mask])
            key = self._key_of(cols)[mask]
            self.min_key = min(self.min_key, float(key.min()))

    def size(self) -> int:
        first = next(iter(self._parts.values()))
        return sum(p.size for p in first)


class Statistical80211p:
    """Statistical IEEE 802.11p channel with UDP and a modelled TCP.

    Parameters
    ----------
    propagation : PropagationParams
        Path loss and fading (default: free space with Nakagami m = 3).
    mac : MacParams
        Access category, basic rate, retry limit, carrier-sense threshold.
    tcp : TcpParams
        RTO bounds and retransmission limits.
    """

    name = "statistical"
    capabilities = frozenset({"range", "loss", "delay", "contention"})

    def __init__(self, propagation: PropagationParams | None = None, mac: phy.MacParams | None = None,
                 tcp: tcpm.TcpParams | None = None) -> None:
        self.prop_params = propagation if propagation is not None else PropagationParams()
        self.mac_params = mac if mac is not None else phy.MacParams()
        self.tcp_params = tcp if tcp is not None else tcpm.TcpParams()
        for name, val, cls in (("propagation", self.prop_params, PropagationParams),
                               ("mac", self.mac_params, phy.MacParams), ("tcp", self.tcp_params, tcpm.TcpParams)):
            if not isinstance(val, cls):
                raise ConfigError(f"{name} must be a {cls.__name__}, got {val!r}")
        self._stats = CommStats()

    # -- set-up ----------------------------------------------------------------
    def attach(self, rsu_ids, rsu_xy, params=None, rng=None) -> None:
        from ..params import V2IParams

        self.params = params if params is not None else V2IParams()
        phy.check_radio(self.params)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        p, m = self.params, self.mac_params
        self.prop = Propagation(self.prop_params, p.frequency_hz)
        self.rate = phy.check_rate(p.data_rate_bps)
        self.tx_dbm = p.tx_power_dbm
        self.sens_dbm = p.sensitivity_dbm
        self.cs_dbm = m.cs_threshold_dbm if m.cs_threshold_dbm is not None else p.sensitivity_dbm
        rsu_flags = dict(tx_is_rsu=True, rx_is_rsu=False)
        self.cs_range = max(self.prop.range_m(self.tx_dbm, self.cs_dbm), self.prop.range_m(self.tx_dbm, self.cs_dbm, **rsu_flags))
        self.cand_range = max(self.prop.range_m(self.tx_dbm, self.sens_dbm - FADE_MARGIN_DB),
                              self.prop.range_m(self.tx_dbm, self.sens_dbm - FADE_MARGIN_DB, **rsu_flags))
        self.aifsn, self.cwmin, self.cwmax = phy.EDCA[m.access_category]
        self.aifs = phy.aifs_s(m.access_category)
        self.w, self.m_stages = mac.backoff_stages(m.access_category)
        self.t_ack = phy.ack_airtime_s(m.basic_rate_bps)
        self.t_tcp_ack = float(phy.data_airtime_s(0, "tcp", self.rate))
        # An unanswered unicast waits SIFS + slot + the ACK's PLCP header before it is retried.
        self.ack_timeout = phy.SIFS_S + phy.SLOT_S + phy.PREAMBLE_S + phy.SIGNAL_S
        self.t_busy = float(phy.data_airtime_s(p.payload_bytes, "tcp", self.rate)) + phy.SIFS_S + self.t_ack + self.aifs
        rsu_ids = np.asarray(rsu_ids, np.int64)
        self.nodes = NodePositions(rsu_ids, np.asarray(rsu_xy, float))
        self.conns = ConnectionTable()
        self._cap = 0
        self._grow(1024)
        self._stats = CommStats()
        self._stats.extra.update(frames=0, mac_attempts=0, mac_retries=0, mac_failures=0, collisions=0,
                                 tcp_retransmissions=0, oversize=0, mean_collision_probability=0.0)
        self._frames_now = np.zeros(self.nodes.ids.size)
        self._fp_p = np.zeros(self.nodes.ids.size)
        self._fp_stretch = np.ones(self.nodes.ids.size)
        self._fp_load = np.zeros(self.nodes.ids.size)
        self._fp_rate = np.zeros(self.nodes.ids.size)
        self._last_update = None
        self._p_samples = 0.0
        self._p_sum = 0.0
        # Pending work: deliveries, in-order pool, retransmissions, handshakes, events.
        self._udp = _Pool("msg.recv", msg=MESSAGE_DTYPE)
        self._pool = _Pool("arr", msg=MESSAGE_DTYPE, cd=np.int64, seq=np.int64, arr=float)
        self._retx = _Pool("due", msg=MESSAGE_DTYPE, cd=np.int64, seq=np.int64, due=float, tries=np.int64, arrived=bool)
        self._hs = _Pool("due", conn=np.int64, due=float, tries=np.int64)
        self._ev = _Pool("t", conn=np.int64, event=np.int8, t=float)
        self._app = PendingRows()  # application rows waiting for their hand-over time

    def _grow(self, cap: int) -> None:
        """Per-connection arrays (both directions where it matters), grown with the table."""
        old = self._cap
        if cap <= old:
            return
        def g(name, fill, shape2=False):
            new = np.full((cap, 2) if shape2 else cap, fill, dtype=float if not isinstance(fill, bool) else bool)
            if old:
                new[:old] = getattr(self, name)
            setattr(self, name, new)
        g("_srtt", np.nan, True)
        g("_rttvar", 0.0, True)
        g("_next_seq", 0.0, True)
        g("_next_exp", 0.0, True)
        g("_last_rel", -np.inf, True)
        g("_broken", False)
        self._cap = cap

    # -- positions and MAC load ------------------------------------------------
    def update_positions(self, ids, xy, t) -> None:
        t = _check_t(t)
        ids = np.asarray(ids, np.int64)
        xy = np.asarray(xy, float).reshape(-1, 2)
        if xy.size and not np.all(np.isfinite(xy)):
            raise ConfigError("vehicle positions must be finite (m)")
        self._due(t)
        old_ids, old_frames = self.nodes.ids, self._frames_now
        gone = self.nodes.update(ids, xy)
        if gone.size:
            n = self.conns.n
            hit = np.isin(self.conns.src[:n], gone) | np.isin(self.conns.dst[:n], gone)
            self._break(hit, t)
        # Offered frame rate per station over the last interval.
        dt = (t - self._last_update) if self._last_update is not None else 0.0
        k = np.searchsorted(old_ids, self.nodes.ids)
        k = np.minimum(k, max(old_ids.size - 1, 0))
        keep = (old_ids.size > 0) & (old_ids[k] == self.nodes.ids) if old_ids.size else np.zeros(self.nodes.ids.size, bool)
        frames = np.where(keep, old_frames[k] if old_ids.size else 0.0, 0.0)
        rate = frames / dt if dt > 0 else np.zeros(self.nodes.ids.size)
        self._frames_now = np.zeros(self.nodes.ids.size)
        self._last_update = t
        self._fixed_point(rate)

    def _fixed_point(self, rate: np.ndarray) -> None:
        n = self.nodes.ids.size
        self._fp_rate = rate
        if n < 2 or not rate.any():
            self._fp_p = np.zeros(n)
            self._fp_stretch = np.ones(n)
            self._fp_load = np.zeros(n)
            return
        active = np.flatnonzero(rate > 0)
        from scipy.spatial import cKDTree  # imported here: `import v2i` stays light

        tree = cKDTree(self.nodes.xy)
        pairs = tree.query_pairs(self.cs_range, output_type="ndarray")
        if pairs.size == 0:
            self._fp_p = np.zeros(n)
            self._fp_stretch = np.ones(n)
            self._fp_load = rate.copy() * 0.0
            return
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
        fp = mac.finite_load_fixed_point(rate, i, j, w=self.w, m=self.m_stages, t_busy_s=self.t_busy,
                                         attempts=self.mac_params.retry_limit)
        self._fp_p = fp["collision_probability"]
        self._fp_stretch = fp["mean_slot_s"] / phy.SLOT_S
        self._fp_load = np.bincount(i, weights=rate[j], minlength=n)  # frames/s heard around each station
        self._p_sum += float(fp["collision_probability"][active].sum())
        self._p_samples += active.size

    def _index(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.searchsorted(self.nodes.ids, ids)
        k = np.minimum(k, max(self.nodes.ids.size - 1, 0))
        ok = (self.nodes.ids[k] == ids) if self.nodes.ids.size else np.zeros(ids.size, bool)
        return ok, k

    def _count_frames(self, idx: np.ndarray, n: np.ndarray | int = 1) -> None:
        np.add.at(self._frames_now, idx, n)

    # -- link draws --------------------------------------------------------------
    def _mean_dbm(self, s_idx, r_idx) -> np.ndarray:
        xy = self.nodes.xy
        d = np.hypot(xy[s_idx, 0] - xy[r_idx, 0], xy[s_idx, 1] - xy[r_idx, 1])
        ids = self.nodes.ids
        return self.prop.mean_rx_dbm(self.tx_dbm, d, tx_is_rsu=ids[s_idx] < VEHICLE_BASE,
                                     rx_is_rsu=ids[r_idx] < VEHICLE_BASE), d

    def _faded_ok(self, mean_dbm: np.ndarray, d: np.ndarray) -> np.ndarray:
        g = self.prop.fading_gain(d, self.rng)
        return mean_dbm + 10.0 * np.log10(np.maximum(g, 1e-300)) >= self.sens_dbm

    def _hidden(self, s_idx, r_idx, airtime) -> np.ndarray:
        # r's neighbours' frames minus those s hears too (and s's own): a crude set difference.
        lam = np.maximum(self._fp_load[r_idx] - self._fp_load[s_idx] - self._fp_rate[s_idx], 0.0)
        return 1.0 - np.exp(-lam * 2.0 * airtime)

    def _unicast_link(self, s_idx, r_idx, airtime, defer_count=False) -> tuple[np.ndarray, np.ndarray]:
        """(delivered mask, delay s) of unicast frames with MAC ACKs and retries (vectorised).

        With ``defer_count`` the attempts do not enter the counters now; the
        caller counts those it knows were sent with
        :meth:`_count_link` once it knows they were sent.
        """
        n = s_idx.size
        a = self.mac_params.retry_limit
        if n == 0:
            return np.zeros(0, bool), np.zeros(0)
        airtime = np.broadcast_to(np.asarray(airtime, float), (n,))
        mean_f, d = self._mean_dbm(s_idx, r_idx)
        mean_b, _ = self._mean_dbm(r_idx, s_idx)
        dd = np.repeat(d[:, None], a, axis=1)
        data_ok = self._faded_ok(np.repeat(mean_f[:, None], a, axis=1), dd)
        ack_ok = self._faded_ok(np.repeat(mean_b[:, None], a, axis=1), dd)
        p = self._fp_p[s_idx][:, None]
        h = self._hidden(s_idx, r_idx, airtime)[:, None]
        clash = self.rng.random((n, a)) < 1.0 - (1.0 - p) * (1.0 - h)
        ok = data_ok & ack_ok & ~clash & (s_idx != r_idx)[:, None]
        first = np.where(ok.any(axis=1), ok.argmax(axis=1), a)
        delivered = first < a
        k = np.arange(a)
        cw = np.minimum((self.cwmin + 1) * 2.0**k - 1, self.cwmax)
        backoff = np.floor(self.rng.random((n, a)) * (cw + 1)) * phy.SLOT_S * self._fp_stretch[s_idx][:, None]
        per_try = self.aifs + backoff + airtime[:, None] + phy.SIFS_S + self.t_ack
        failed_try = self.aifs + backoff + airtime[:, None] + self.ack_timeout
        used = k[None, :] <= np.minimum(first, a - 1)[:, None]
        cost = np.where(k[None, :] < first[:, None], failed_try, per_try)
        delay = np.sum(np.where(used, cost, 0.0), axis=1)
        tries = np.minimum(first + 1, a)
        clashes = np.sum(clash & used, axis=1)
        if not defer_count:
            self._count_link(s_idx, r_idx, tries, delivered, clashes)
        else:
            self._last_tries, self._last_clash = tries, clashes
        return delivered, delay

    def _count_link(self, s_idx, r_idx, tries, delivered, clashes) -> None:
        ex = self._stats.extra
        ex["mac_attempts"] += int(tries.sum())
        ex["mac_retries"] += int((tries - 1).sum())
        ex["mac_failures"] += int((~delivered).sum())
        ex["collisions"] += int(clashes.sum())
        ex["frames"] += int(tries.sum() + delivered.sum())
        self._count_frames(s_idx, tries)
        self._count_frames(r_idx[delivered])

    # -- UDP ---------------------------------------------------------------------
    def _valid_sizes(self, msgs: np.ndarray, transport: str) -> np.ndarray:
        ok = (msgs["size"] >= 0) & (msgs["size"] <= phy.MAX_PAYLOAD_B[transport])
        bad = int((~ok).sum())
        if bad:
            self._stats.extra["oversize"] += bad
            self._stats.dropped += bad
        return ok

    def broadcast(self, msgs, t) -> None:
        t = _check_t(t)
        if msgs.size == 0:
            return
        now = self._defer(BROADCAST, msgs, t)
        self._broadcast(now, np.full(now.size, t))

    def _broadcast(self, msgs, at) -> None:
        """Broadcasts handed to the stack at ``at`` (s, one time per row)."""
        if msgs.size == 0:
            return
        self._stats.udp_sent += msgs.size
        ok_size = self._valid_sizes(msgs, "udp")
        msgs, at = msgs[ok_size], at[ok_size]
        s_ok, s_idx = self._index(msgs["src"])
        lost = int((~s_ok).sum())
        msgs, s_idx, at = msgs[s_ok], s_idx[s_ok], at[s_ok]
        if msgs.size == 0:
            self._stats.dropped += lost
            return
        xy = self.nodes.xy
        d = np.hypot(xy[s_idx, None, 0] - xy[None, :, 0], xy[s_idx, None, 1] - xy[None, :, 1])
        near = d <= self.cand_range
        near[np.arange(s_idx.size), s_idx] = False
        mi, ri = np.nonzero(near)
        air = phy.data_airtime_s(msgs["size"], "udp", self.rate)
        mean, dist = self._mean_dbm(s_idx[mi], ri)
        ok = self._faded_ok(mean, dist)
        clash_tx = self.rng.random(msgs.size) < self._fp_p[s_idx]
        hidden = self.rng.random(mi.size) < self._hidden(s_idx[mi], ri, air[mi])
        ok &= ~clash_tx[mi] & ~hidden
        self._stats.extra["frames"] += msgs.size
        self._stats.extra["mac_attempts"] += msgs.size
        self._stats.extra["collisions"] += int(clash_tx.sum())
        self._count_frames(s_idx)
        backoff = np.floor(self.rng.random(msgs.size) * (self.cwmin + 1)) * phy.SLOT_S * self._fp_stretch[s_idx]
        delay = self.aifs + backoff + air
        out = msgs[mi[ok]].copy()
        out["dst"] = self.nodes.ids[ri[ok]]
        out["recv"] = at[mi[ok]] + delay[mi[ok]]
        heard = np.zeros(msgs.size, bool)
        heard[mi[ok]] = True
        self._stats.dropped += lost + int((~heard).sum())
        self._udp.add(msg=out)

    def unicast(self, msgs, t) -> None:
        t = _check_t(t)
        if msgs.size == 0:
            return
        now = self._defer(UNICAST, msgs, t)
        self._unicast(now, np.full(now.size, t))

    def _unicast(self, msgs, at) -> None:
        """Unicast datagrams handed to the stack at ``at`` (s, one time per row)."""
        if msgs.size == 0:
            return
        self._stats.udp_sent += msgs.size
        ok_size = self._valid_sizes(msgs, "udp")
        msgs, at = msgs[ok_size], at[ok_size]
        s_ok, s_idx = self._index(msgs["src"])
        d_ok, d_idx = self._index(msgs["dst"])
        ok = s_ok & d_ok
        self._stats.dropped += int((~ok).sum())
        msgs, s_idx, d_idx, at = msgs[ok], s_idx[ok], d_idx[ok], at[ok]
        delivered, delay = self._unicast_link(s_idx, d_idx, phy.data_airtime_s(msgs["size"], "udp", self.rate))
        self._stats.dropped += int((~delivered).sum())
        out = msgs[delivered].copy()
        out["recv"] = at[delivered] + delay[delivered]
        self._udp.add(msg=out)

    # -- TCP ---------------------------------------------------------------------
    def connect(self, src, dst, t) -> np.ndarray:
        t = _check_t(t)
        src = np.atleast_1d(np.asarray(src, np.int64))
        dst = np.atleast_1d(np.asarray(dst, np.int64))
        if src.shape != dst.shape:
            raise ConfigError(f"connect: src and dst must have the same length, got {src.size} and {dst.size}")
        self._due(t)
        ids = self.conns.add(src, dst, t)
        if self.conns.n > self._cap:
            self._grow(max(2 * self._cap, self.conns.n))
        self._stats.connections_opened += ids.size
        self._handshake(ids, np.full(ids.size, t), np.zeros(ids.size, np.int64))
        return ids

    def _handshake(self, conns: np.ndarray, at: np.ndarray, tries: np.ndarray) -> None:
        if conns.size == 0:
            return
        s_ok, s_idx = self._index(self.conns.src[conns])
        d_ok, d_idx = self._index(self.conns.dst[conns])
        ok = s_ok & d_ok
        syn_air = self.t_tcp_ack
        good = np.zeros(conns.size, bool)
        delay = np.zeros(conns.size)
        if ok.any():
            f_ok, f_d = self._unicast_link(s_idx[ok], d_idx[ok], syn_air)
            b_ok, b_d = self._unicast_link(d_idx[ok], s_idx[ok], syn_air)
            good[ok] = f_ok & b_ok
            delay[ok] = f_d + b_d
        self._stats.extra["frames"] += int((~ok).sum())
        done = good
        self._ev.add(conn=conns[done], event=np.full(int(done.sum()), Event.ESTABLISHED, np.int8), t=at[done] + delay[done])
        again = ~good
        if again.any():
            # SYN retransmitted after 1, 2, 4, ... s (RFC 6298 (2.1) initial RTO, doubled).
            nxt = tries[again] + 1
            wait = tcpm.backed_off(np.full(nxt.size, self.tcp_params.initial_rto_s), tries[again], self.tcp_params)
            give_up = nxt > self.tcp_params.syn_retries
            self._ev.add(conn=conns[again][give_up], event=np.full(int(give_up.sum()), Event.FAILED, np.int8),
                         t=at[again][give_up] + wait[give_up])
            self._hs.add(conn=conns[again][~give_up], due=at[again][~give_up] + wait[~give_up], tries=nxt[~give_up])

    def send(self, msgs, t) -> None:
        t = _check_t(t)
        if msgs.size == 0:
            return
        now = self._defer(SEND, msgs, t)
        self._send(now, np.full(now.size, t))

    def _send(self, msgs, at) -> None:
        """TCP messages handed to the stack at ``at`` (s, one time per row, non-decreasing)."""
        if msgs.size == 0:
            return
        self._stats.tcp_sent += msgs.size
        self._stats.tcp_bytes_sent_by_vehicles += int(msgs["size"][msgs["src"] >= VEHICLE_BASE].sum())
        ok_size = self._valid_sizes(msgs, "tcp")
        msgs, at = msgs[ok_size], at[ok_size]
        conn = msgs["conn"]
        valid = self.conns.valid(conn)
        c = np.where(valid, conn, 0)
        src = msgs["src"]
        usable = valid & (self.conns.state[c] == OPEN) & ((self.conns.src[c] == src) | (self.conns.dst[c] == src))
        self._stats.dropped += int((~usable).sum())
        msgs, c, at = msgs[usable].copy(), c[usable], at[usable]
        if msgs.size == 0:
            return
        direction = (msgs["src"] == self.conns.dst[c]).astype(np.int64)
        msgs["dst"] = self.conns.peer(c, msgs["src"])
        cd = 2 * c + direction
        # Sequence numbers: per (connection, direction), in batch order (the rows come sorted by
        # hand-over time, so that is the order the application handed them to TCP).
        order = np.argsort(cd, kind="stable")
        scd = cd[order]
        start = np.concatenate([[0], np.flatnonzero(np.diff(scd)) + 1])
        rank = np.arange(scd.size) - np.repeat(start, np.diff(np.append(start, scd.size)))
        seq = np.empty(cd.size, np.int64)
        seq[order] = self._next_seq.ravel()[scd].astype(np.int64) + rank
        np.add.at(self._next_seq.ravel(), cd, 1)
        self._transmit(msgs, cd, seq, at, np.zeros(msgs.size, np.int64), np.zeros(msgs.size, bool))

    def _transmit(self, msgs, cd, seq, at, tries, arrived) -> None:
        """One TCP transmission of each segment at time ``at``: data, then its TCP ACK back."""
        c = cd // 2
        s_ok, s_idx = self._index(msgs["src"])
        d_ok, d_idx = self._index(msgs["dst"])
        ok = s_ok & d_ok & ~self._broken[c]
        n = msgs.size
        data = np.zeros(n, bool)
        acked = np.zeros(n, bool)
        d_data = np.zeros(n)
        d_ack = np.zeros(n)
        if ok.any():
            # Segment and TCP ACK drawn in one batch; the ACK exists only where the segment arrived.
            k = int(ok.sum())
            air = np.concatenate([phy.data_airtime_s(msgs["size"][ok], "tcp", self.rate), np.full(k, self.t_tcp_ack)])
            so, do = s_idx[ok], d_idx[ok]
            cat = np.concatenate
            both, dly = self._unicast_link(cat([so, do]), cat([do, so]), air, defer_count=True)
            data[ok], d_data[ok] = both[:k], dly[:k]
            back = np.flatnonzero(ok)[data[ok]]
            acked[back], d_ack[back] = both[k:][data[ok]], dly[k:][data[ok]]
            sent = cat([np.arange(k), k + np.flatnonzero(data[ok])])
            self._count_link(cat([so, d_idx[back]]), cat([do, s_idx[back]]), self._last_tries[sent],
                             both[sent], self._last_clash[sent])
        first = data & ~arrived
        self._pool.add(msg=msgs[first], cd=cd[first], seq=seq[first], arr=at[first] + d_data[first])
        arrived = arrived | data
        # RTT sample only from segments sent once (Karn's rule).
        sample = acked & (tries == 0)
        if sample.any():
            cs = cd[sample]
            s_new, v_new = tcpm.rtt_update(self._srtt.ravel()[cs], self._rttvar.ravel()[cs], d_data[sample] + d_ack[sample])
            self._srtt.ravel()[cs] = s_new
            self._rttvar.ravel()[cs] = v_new
        lost = ok & ~acked
        if lost.any():
            cs = cd[lost]
            base = tcpm.rto(self._srtt.ravel()[cs], self._rttvar.ravel()[cs], self.tcp_params)
            wait = tcpm.backed_off(base, tries[lost], self.tcp_params)
            nxt = tries[lost] + 1
            give_up = nxt > self.tcp_params.max_retransmissions
            if give_up.any():
                broken = np.zeros(self.conns.n, bool)
                broken[(cd[lost][give_up] // 2)] = True
                self._break_at(np.flatnonzero(broken), float(np.min(at[lost][give_up] + wait[give_up])))
            keep = ~give_up
            self._retx.add(msg=msgs[lost][keep], cd=cs[keep], seq=seq[lost][keep], due=at[lost][keep] + wait[keep],
                           tries=nxt[keep], arrived=arrived[lost][keep])
        self._stats.dropped += int((~ok).sum())

    def close(self, conns, t) -> None:
        t = _check_t(t)
        self._due(t)
        conns = np.atleast_1d(np.asarray(conns, np.int64))
        conns = conns[self.conns.valid(conns)]
        conns = conns[self.conns.state[conns] != CLOSED]
        self.conns.state[conns] = CLOSED
        self._stats.extra["frames"] += 4 * conns.size  # FIN/ACK each way
        self._ev.add(conn=conns, event=np.full(conns.size, Event.CLOSED, np.int8), t=np.full(conns.size, t))

    def _break(self, mask: np.ndarray, t: float) -> None:
        n = self.conns.n
        ids = np.flatnonzero(mask[:n] & (self.conns.state[:n] != CLOSED) & ~self._broken[:n])
        self._break_at(ids, t)

    def _break_at(self, ids: np.ndarray, t: float) -> None:
        ids = ids[~self._broken[ids]]
        if ids.size == 0:
            return
        was_opening = self.conns.state[ids] == OPENING
        was_open = self.conns.state[ids] == OPEN
        self._broken[ids] = True
        self.conns.state[ids] = CLOSED
        live = was_opening | was_open
        self._ev.add(conn=ids[live], event=np.where(was_opening[live], Event.FAILED, Event.CLOSED).astype(np.int8),
                     t=np.full(int(live.sum()), t))

    # -- time ----------------------------------------------------------------------
    def _defer(self, op: int, msgs: np.ndarray, t: float) -> np.ndarray:
        """Queue the rows of ``msgs`` handed over after ``t``; return those handed over now."""
        self._due(t)
        now, later, tau, invalid = split(msgs, t)
        self._stats.dropped += invalid
        self._app.add(op, later, tau)
        return now

    def _due(self, until: float) -> None:
        """Hand over the application rows due by ``until``, then draw the retransmissions due."""
        if self._app.min_tau <= until:
            for op, m, tau in self._app.take(until):
                (self._broadcast, self._unicast, self._send)[op](m, tau)
        self._retransmit(until)

    def _retransmit(self, until: float) -> None:
        """Draw the handshake and segment retransmissions that are due by ``until``."""
        if min(self._hs.min_key, self._retx.min_key) > until:
            return
        for _ in range(64):
            busy = False
            if self._hs.min_key <= until:
                h = self._hs.take()
                now = h["due"] <= until
                self._hs.put_back(h, ~now)
                alive = now & (self.conns.state[h["conn"]] == OPENING) & ~self._broken[h["conn"]]
                if alive.any():
                    busy = True
                    self._handshake(h["conn"][alive], h["due"][alive], h["tries"][alive])
            if self._retx.min_key <= until:
                r = self._retx.take()
                now = r["due"] <= until
                self._retx.put_back(r, ~now)
                alive = now & ~self._broken[r["cd"] // 2]
                if alive.any():
                    busy = True
                    self._stats.extra["tcp_retransmissions"] += int(alive.sum())
                    self._transmit(r["msg"][alive], r["cd"][alive], r["seq"][alive], r["due"][alive],
                                   r["tries"][alive], r["arrived"][alive])
            if not busy:
                return

    def advance(self, until) -> Delivered:
        until = _check_t(until)
        self._due(until)
        if min(self._ev.min_key, self._udp.min_key, self._pool.min_key) > until:
            return Delivered(np.zeros(0, MESSAGE_DTYPE), np.zeros(0, EVENT_DTYPE))
        # Connection events whose time has come.
        ev = self._ev.take()
        now = ev["t"] <= until
        self._ev.put_back(ev, ~now)
        conn, kind, et = ev["conn"][now], ev["event"][now], ev["t"][now]
        est = kind == Event.ESTABLISHED
        est_live = est & (self.conns.state[conn] == OPENING)
        self.conns.state[conn[est_live]] = OPEN
        self._stats.connections_established += int(est_live.sum())
        failed = kind == Event.FAILED
        self.conns.state[conn[failed]] = CLOSED
        self._stats.connections_failed += int(failed.sum())
        keep = ~est | est_live
        events = np.zeros(int(keep.sum()), EVENT_DTYPE)
        events["conn"] = conn[keep]
        events["event"] = kind[keep]
        events["t"] = et[keep]
        events["src"] = self.conns.src[conn[keep]]
        events["dst"] = self.conns.dst[conn[keep]]
        # UDP deliveries.
        u = self._udp.take()["msg"]
        ready = u["recv"] <= until
        self._udp.put_back({"msg": u}, ~ready)
        u = u[ready]
        present, _ = self._index(u["dst"])
        self._stats.dropped += int((~present).sum())
        u = u[present]
        self._stats.udp_received += u.size
        # TCP: in-order release (head-of-line blocking).
        tcp_out = self._release(until)
        msgs = np.concatenate([u, tcp_out]) if tcp_out.size else u
        return Delivered(msgs[np.argsort(msgs["recv"], kind="stable")], events[np.argsort(events["t"], kind="stable")])

    def _release(self, until: float) -> np.ndarray:
        if self._pool.min_key > until:
            return np.zeros(0, MESSAGE_DTYPE)
        pool = self._pool.take()
        cd, seq, arr = pool["cd"], pool["seq"], pool["arr"]
        dead = self._broken[cd // 2]
        if dead.any():
            self._stats.dropped += int(dead.sum())
            pool = {k: a[~dead] for k, a in pool.items()}
            cd, seq, arr = pool["cd"], pool["seq"], pool["arr"]
        order = np.lexsort((seq, cd))
        cd, seq, arr = cd[order], seq[order], arr[order]
        msg = pool["msg"][order]
        start = np.concatenate([[0], np.flatnonzero(np.diff(cd)) + 1]) if cd.size else np.zeros(0, np.int64)
        counts = np.diff(np.append(start, cd.size))
        rank = np.arange(cd.size) - np.repeat(start, counts)
        nexp = self._next_exp.ravel()[cd].astype(np.int64)
        contiguous = seq - nexp == rank
        # Release time: the latest arrival among the segment and all before it.
        grp = np.repeat(np.arange(start.size), counts)
        base = np.maximum(self._last_rel.ravel()[cd], 0.0)
        rel = np.maximum(arr, base)
        span = 1e7  # s, larger than any simulated time: keeps groups apart in one accumulate
        rel = np.maximum.accumulate(rel + grp * span) - grp * span
        # A gap ends the contiguous prefix for good within a group.
        broken_prefix = np.maximum.accumulate(np.where(contiguous, 0, 1) + grp * 2) - grp * 2
        go = (broken_prefix == 0) & (rel <= until)
        # 'go' must also be a prefix in time: rel is non-decreasing within a group, so it is.
        out = msg[go].copy()
        out["recv"] = rel[go]
        if go.any():
            gcd = cd[go]
            np.add.at(self._next_exp.ravel(), gcd, 1)
            np.maximum.at(self._last_rel.ravel(), gcd, rel[go])
        self._pool.put_back({"msg": msg, "cd": cd, "seq": seq, "arr": arr}, ~go)
        present, _ = self._index(out["dst"])
        self._stats.dropped += int((~present).sum())
        out = out[present]
        st = self._stats
        st.tcp_delivered += out.size
        st.tcp_delay_sum += float(np.sum(out["recv"] - out["sent"]))
        st.tcp_bytes_received_by_rsus += int(out["size"][out["dst"] < VEHICLE_BASE].sum())
        return out

    def stats(self) -> CommStats:
        if self._p_samples:
            self._stats.extra["mean_collision_probability"] = self._p_sum / self._p_samples
        return self._stats
