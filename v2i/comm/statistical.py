"""A fast statistical 802.11p model: link budget, Bianchi-type MAC, modelled TCP.

Everything is columnar: a batch of messages is one set of numpy draws, with
no Python object per message. The frame exchanges handed over at one instant
(by any number of calls) are queued and drawn together when the clock moves
on or the positions change; what depends only on the positions (the
carrier-sense graph, the MAC fixed point, the RSUs' broadcast candidates) is
computed once per position update.

Channel
    A frame from ``s`` reaches ``r`` when the faded power (mean from
    :mod:`~v2i.comm.propagation`, Nakagami gain independent per frame and
    receiver) reaches the sensitivity and no collision hits it. Only that
    event matters, so it is drawn as a Bernoulli trial against its
    probability ``Q(m, m x)`` (closed form for an integer shape).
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

import numpy as np

from ..errors import ConfigError
from . import mac, phy
from . import tcp as tcpm
from .base import EVENT_DTYPE, MESSAGE_DTYPE, VEHICLE_BASE, CommStats, Delivered, Event
from .connections import CLOSED, OPEN, OPENING, ConnectionTable
from .nodes import NodePositions
from .propagation import PropagationParams
from .pending import BROADCAST, HANDSHAKE_DTYPE, SEGMENT_DTYPE, SEND, UNICAST, PendingRows, RowPool, join, take_rows
from .radio import RadioModel, check_time, connect_args, position_args

#: dB below the sensitivity beyond which the mean power is ignored as a candidate:
#: P(Gamma(m, 1/m) > 10) < 5e-5 for every m >= 1.
FADE_MARGIN_DB = 10.0

#: Reception probability below which a broadcast candidate is dropped (the margin above already cuts at 5e-5).
MIN_RECEPTION = 1e-9

#: dB below the sensitivity (or carrier-sense threshold) beyond which a frame neither reaches nor is sensed
#: by a node, for the hidden-terminal rates: P(Gamma(3, 1/3) > 10**0.6) < 6e-4.
HIDDEN_MARGIN_DB = 6.0

_EMPTY = Delivered.empty()
_NO_MSG = np.zeros(0, MESSAGE_DTYPE)
_NO_FLOAT = np.zeros(0)
_NO_SEG = np.zeros(0, SEGMENT_DTYPE)
_NO_HS = np.zeros(0, HANDSHAKE_DTYPE)
_NO_EV = np.zeros(0, EVENT_DTYPE)
_NO_RETRIES = np.zeros((4, 0, 0))  # the retries' uniforms when no frame is retried
#: np.sum of a 1-D array without its Python wrapper (the same pairwise sum).
_SUM = np.add.reduce


class _Kernels:
    """The compiled kernels (:mod:`~v2i.comm.statkernels`), imported on first use.

    numba is loaded only when the model first draws something, so ``import
    v2i`` stays light; the first attribute read replaces this stand-in by the
    module, so later calls pay no import.
    """

    def __getattr__(self, name):
        global sk
        from . import statkernels

        sk = statkernels
        return getattr(statkernels, name)


sk = _Kernels()


_POSITION_KERNELS = []


def _position_kernels():
    """The compiled modules of the position update and the link draws (numba), imported on first use.

    Returned as ``(hidden, linkkernels, mackernels, neighbours, poskernels)``;
    held here after the first call, so the calls at each update and link
    draw pay no import statement.
    """
    if not _POSITION_KERNELS:
        from . import hidden, linkkernels, mackernels, neighbours, poskernels

        _POSITION_KERNELS.append((hidden, linkkernels, mackernels, neighbours, poskernels))
    return _POSITION_KERNELS[0]


def _split_part(cols: tuple, key: np.ndarray, until: float) -> tuple:
    """A pool part's rows due by ``until`` (s) and the rest, with the rest's key bounds, in one compiled call."""
    if len(cols) == 1:
        due, rest, lo, hi = sk.split_rows(cols[0], key, until)
        return (due,), (rest,), lo, hi
    a_due, b_due, a_rest, b_rest, lo, hi = sk.split_rows2(cols[0], cols[1], key, until)
    return (a_due, b_due), (a_rest, b_rest), lo, hi


def _time_order(t: np.ndarray) -> np.ndarray:
    """:func:`~v2i.comm.statkernels.time_order` (the stable order of ``t``; empty when in order)."""
    return sk.time_order(t)


def _time_sorted(msgs: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~v2i.comm.statkernels.time_sorted` (rows and times in the stable order of ``t``)."""
    return sk.time_sorted(msgs, t)


def pairs_within(xy: np.ndarray, r: float, compiled: bool = True) -> np.ndarray:
    """Pairs of points at most ``r`` (m) apart, each once as ``(i, j)`` with ``i != j``; shape (k, 2).

    A grid of ``r``-wide cells: a pair can only join a cell to itself or to
    one of its eight neighbours, of which four (a half plane) are searched,
    so each pair is found once. O(n) per cell neighbourhood: cheaper than
    building a k-d tree at every position update. ``compiled`` (default)
    runs the search as one compiled loop
    (:func:`~v2i.comm.neighbours.pairs_within_compiled`: the same pairs in
    the same order); False runs the numpy formulation below.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = xy.shape[0]
    if n < 2 or not r > 0:
        return np.zeros((0, 2), np.int64)
    if compiled:
        from .neighbours import pairs_within_compiled  # numba: imported where first needed

        return pairs_within_compiled(xy, r)
    c = np.floor(xy / r).astype(np.int64)
    c -= c.min(axis=0)
    # Row stride with an empty column on each side, so that y - 1 and y + 1 never alias another row.
    w = int(c[:, 1].max()) + 3
    key = c[:, 0] * w + c[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sk = key[order]
    rows = np.arange(n)
    # Row k of the (5, n) ranges: the cell itself (later rows only), then (x+1, y-1), (x+1, y), (x+1, y+1), (x, y+1).
    q = sk[None, :] + np.array([0, w - 1, w, w + 1, 1])[:, None]
    lo = np.searchsorted(sk, q, "left")
    lo[0] = rows + 1
    cnt = np.maximum(np.searchsorted(sk, q, "right") - lo, 0).ravel()
    total = int(cnt.sum())
    if total == 0:
        return np.zeros((0, 2), np.int64)
    i = order[np.repeat(np.tile(rows, 5), cnt)]
    j = order[np.repeat(lo.ravel() - (np.cumsum(cnt) - cnt), cnt) + np.arange(total)]
    d = xy[i] - xy[j]
    near = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= r * r
    return np.column_stack([i[near], j[near]])


class Statistical80211p(RadioModel):
    """Statistical IEEE 802.11p channel with UDP and a modelled TCP.

    Takes the parameters of :class:`~v2i.comm.radio.RadioModel` (propagation, MAC, TCP).
    """

    name = "statistical"
    capabilities = frozenset({"range", "loss", "delay", "contention"})

    def __init__(
        self,
        propagation: PropagationParams | None = None,
        mac: phy.MacParams | None = None,
        tcp: tcpm.TcpParams | None = None,
        *,
        hidden_window: float = 2.0,
    ) -> None:
        """Set up the model; ``hidden_window`` is the vulnerable window of a reception to a hidden sender.

        ``hidden_window`` is in airtimes of the frame received (2: the hidden frame may start from one
        airtime before to the end of it, for frames of equal length).
        """
        super().__init__(propagation, mac, tcp)
        hidden_window = float(hidden_window)
        if not (math.isfinite(hidden_window) and hidden_window >= 0):
            raise ConfigError(f"hidden_window must be >= 0 and finite (airtimes), got {hidden_window!r}")
        self.hidden_window = hidden_window

    # -- set-up ----------------------------------------------------------------
    def attach(self, rsu_ids, rsu_xy, params=None, rng=None) -> None:
        """Start fresh with fixed RSU nodes: ids and (n, 2) positions (m), the radio parameters and the comm stream."""
        self._attach_radio(params, rng)
        p, m = self.params, self.mac_params
        self.tx_dbm = p.tx_power_dbm
        self.sens_dbm = p.sensitivity_dbm
        self.cs_dbm = m.cs_threshold_dbm if m.cs_threshold_dbm is not None else p.sensitivity_dbm
        rsu_flags = dict(tx_is_rsu=True, rx_is_rsu=False)
        self.cs_range = max(
            self.prop.range_m(self.tx_dbm, self.cs_dbm), self.prop.range_m(self.tx_dbm, self.cs_dbm, **rsu_flags)
        )
        self.cand_range = max(
            self.prop.range_m(self.tx_dbm, self.sens_dbm - FADE_MARGIN_DB),
            self.prop.range_m(self.tx_dbm, self.sens_dbm - FADE_MARGIN_DB, **rsu_flags),
        )
        self.hidden_range = max(
            self.prop.range_m(self.tx_dbm, min(self.sens_dbm, self.cs_dbm) - HIDDEN_MARGIN_DB, **f)
            for f in (dict(tx_is_rsu=False, rx_is_rsu=False), rsu_flags)
        )
        self.aifsn, self.cwmin, self.cwmax = phy.EDCA[m.access_category]
        self.aifs = phy.aifs_s(m.access_category)
        self.w, self.m_stages = mac.backoff_stages(m.access_category)
        self.t_ack = phy.ack_airtime_s(m.basic_rate_bps)
        self.t_tcp_ack = float(phy.data_airtime_s(0, "tcp", self.rate))
        # s, airtime per payload size (0 .. the MTU's payload): one lookup per frame instead of the PHY arithmetic.
        self._air = {
            tr: phy.data_airtime_s(np.arange(phy.MAX_PAYLOAD_B[tr] + 1), tr, self.rate) for tr in ("udp", "tcp")
        }
        # Free space with equal antenna gains: the threshold of _threshold in closed form.
        pp = self.prop_params
        self._fs_k = None
        mn = pp.nakagami_m
        same = pp.nakagami_m_far is None or pp.nakagami_m_far == mn
        # Integer Nakagami shape everywhere (the default 3): reception probabilities in closed form.
        self._m_int = int(mn) if same and float(mn).is_integer() and mn <= 16 else None
        if pp.model == "free_space" and pp.vehicle_antenna_gain_dbi == pp.rsu_antenna_gain_dbi:
            self._fs_k = (
                4.0 * math.pi / self.prop.wavelength_m,
                10.0 ** ((self.sens_dbm - self.tx_dbm - 2.0 * pp.vehicle_antenna_gain_dbi) / 10.0),
            )
        # An unanswered unicast waits SIFS + slot + the ACK's PLCP header and the ACK's airtime before it
        # is retried, and its backoff runs only once the medium has been idle for AIFS since the frame
        # (the event-level model's ACK timeout, so that both models space retries alike).
        self.ack_timeout = phy.SIFS_S + phy.SLOT_S + phy.PREAMBLE_S + phy.SIGNAL_S + self.t_ack
        self.retry_gap = max(self.aifs, self.ack_timeout)
        self.t_busy = float(phy.data_airtime_s(p.payload_bytes, "tcp", self.rate)) + phy.SIFS_S + self.t_ack + self.aifs
        rsu_ids = np.asarray(rsu_ids, np.int64)
        self.nodes = NodePositions(rsu_ids, np.asarray(rsu_xy, float))
        self._is_rsu = self.nodes.ids < VEHICLE_BASE
        # Contention window + 1 per attempt (doubled per retry up to CWmax), and the attempt numbers.
        stage = np.arange(m.retry_limit)
        self._stage = stage
        self._cw1 = np.minimum((self.cwmin + 1) * 2.0**stage - 1, self.cwmax) + 1.0
        self.conns = ConnectionTable()
        self._cap = 0
        self._grow(1024)
        self._stats = CommStats()
        self._stats.extra.update(
            frames=0,
            mac_attempts=0,
            mac_retries=0,
            mac_failures=0,
            collisions=0,
            tcp_retransmissions=0,
            oversize=0,
            mean_collision_probability=0.0,
        )
        self._frames_now = np.zeros(self.nodes.ids.size)
        self._fp_p = np.zeros(self.nodes.ids.size)
        self._fp_stretch = np.ones(self.nodes.ids.size)
        self._fp_load = np.zeros(self.nodes.ids.size)
        self._fp_rate = np.zeros(self.nodes.ids.size)
        self._hid = None  # see _hidden_tables
        self._last_update = None
        self._p_samples = 0.0
        self._p_sum = 0.0
        # Pending work: deliveries, in-order pool, retransmissions, handshakes, events.
        self._udp = RowPool("msg.recv", _split_part, msg=MESSAGE_DTYPE)
        # Segments as (message, SEGMENT_DTYPE) rows: "at" is the arrival in the in-order pool, the due
        # time among the retransmissions.
        self._pool = RowPool("seg.at", _split_part, msg=MESSAGE_DTYPE, seg=SEGMENT_DTYPE)
        self._retx = RowPool("seg.at", _split_part, msg=MESSAGE_DTYPE, seg=SEGMENT_DTYPE)
        self._hs = RowPool("hs.due", _split_part, hs=HANDSHAKE_DTYPE)
        # Connection events as EVENT_DTYPE rows whose ends are filled when they are handed over.
        self._ev = RowPool("ev.t", _split_part, ev=EVENT_DTYPE)
        # Application rows waiting for their hand-over time, sorted by it when taken in one compiled call.
        self._app = PendingRows(_time_order, _split_part, _time_sorted)
        # Frame exchanges handed over but not drawn yet (see _flush), by kind, and their earliest time.
        self._q: dict[str, list[tuple]] = {"bc": [], "uc": [], "hs": [], "seg": []}
        self._q_min = math.inf
        self._pool_wake = math.inf  # s, see advance
        self._rsu_heard = None  # see _heard_by
        self._bc_terms = {}  # see _broadcast_terms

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
        """Set the vehicle nodes present at ``t`` (s) and their (n, 2) positions (m); nodes absent now are gone."""
        t, ids, xy = position_args(ids, xy, t)
        # Everything handed over so far is drawn with the positions it was handed over under.
        self._due(t, drain=True)
        old_ids, old_frames, old_p = self.nodes.ids, self._frames_now, self._fp_p
        pk = _position_kernels()[4]

        # The node table (NodePositions.update) and, per node that stays, its frames counted over the
        # last interval and its last solution of the fixed point (the warm start of the next).
        nodes = self.nodes
        new_ids, new_xy, gone, frames, p0 = pk.renumber(
            old_ids, nodes.rsu_ids, nodes.rsu_xy, ids, np.ascontiguousarray(xy), old_frames, old_p
        )
        nodes.set_sorted(new_ids, new_xy)
        if old_ids.size == 0 or old_p.size != old_ids.size:
            p0 = None
        self._is_rsu = self.nodes.ids < VEHICLE_BASE
        if gone.size:
            # The live connections with an end gone break (_break of the ends np.isin finds in gone).
            cn = self.conns
            self._break_at(pk.broken_by(gone, cn.src, cn.dst, cn.state, self._broken, cn.n, CLOSED), t)
        # Offered frame rate per station over the last interval.
        dt = (t - self._last_update) if self._last_update is not None else 0.0
        n = self.nodes.ids.size
        rate = frames / dt if dt > 0 else np.zeros(n)
        self._frames_now = np.zeros(n)
        self._last_update = t
        self._fixed_point(rate, p0)
        self._rsu_heard = None  # see _heard_by
        self._bc_terms = {}  # see _broadcast_terms

    def _fixed_point(self, rate: np.ndarray, p0: np.ndarray | None = None) -> None:
        """Solve the MAC fixed point once for this position update (``p0``: warm start)."""
        n = self.nodes.ids.size
        self._fp_rate = rate
        self._hid = None
        if n < 2 or not rate.any():
            self._fp_p = np.zeros(n)
            self._fp_stretch = np.ones(n)
            self._fp_load = np.zeros(n)
            return
        mk = _position_kernels()[2]
        # The carrier-sense pairs of pairs_within, each both ways, as each station's neighbours that offer
        # frames; frames/s heard around each station (np.bincount's sums, in its order). Backoff slots are
        # stretched by the neighbours' frames that start while a station counts down: x = share of time
        # the medium is busy (half an exchange per frame heard, at most 0.95), and the busy periods per
        # unit of idle time, x / (1 - x), each of one time unit: 1 / (1 - x). Bianchi's mean slot
        # (1 - p) sigma + p T_busy takes p, the collision probability of a saturated chain, as the chance
        # a slot is busy, which at the V2I loads overstates it.
        pairs, act, place, ptr, nbr, load, stretch = mk.cs_graph(
            self.nodes.xy, self.cs_range, rate, 0.5 * self.t_busy, 0.95
        )
        if pairs == 0:
            self._fp_p = np.zeros(n)
            self._fp_stretch = np.ones(n)
            self._fp_load = np.zeros(n)
            return
        _, p = mac.solve_graph(
            rate, act, place, ptr, nbr, self.w, self.m_stages, self.t_busy, self.mac_params.retry_limit, 30, p0
        )
        self._fp_p = p
        self._fp_load, self._fp_stretch = load, stretch
        self._p_sum += float(p[act].sum())
        self._p_samples += act.size
        self._hidden_tables(rate)

    def _hidden_tables(self, rate: np.ndarray) -> None:
        """Hidden-terminal frame rates of every link to and from an RSU, for this position update.

        A reception at ``r`` of a frame from ``s`` is lost when another node
        ``k`` sends a frame that reaches ``r`` (at or above the sensitivity:
        ``r`` locks on it, or its power spoils the SINR) while ``s`` did not
        sense ``k`` (below the carrier-sense threshold, after fading) and so
        did not defer. With fading both are probabilities, ``q(k, r)`` and
        ``c(k, s)``, and the rate of such frames is::

            lambda(s, r) = sum_k rate_k q(k, r) (1 - c(k, s))

        over ``k != s``, ``k = r`` included (a receiver that is sending
        itself misses the frame: half duplex). For the links of the V2I
        application (one end an RSU) that is two sparse products per update:
        with ``A[k, j] = rate_k q(k, j)`` for RSU ``j`` and the symmetric
        matrix ``C`` of ``c`` (``Q`` of ``q``; diagonal 1),
        ``lambda(s -> j) = sum_k A[k, j] - (C A)[s, j]`` and
        ``lambda(j -> r) = (Q rate)[r] - (Q A_c)[r, j]`` with ``A_c[k, j] =
        rate_k c(k, j)``. Links between vehicles keep the neighbour-load
        difference of :meth:`_hidden_rate`.
        """
        n_rsu = self.nodes.rsu_ids.size
        n = self.nodes.ids.size
        if n_rsu == 0 or n < 2:
            return
        hidden, _, _, nb, _ = _position_kernels()
        # The distances from the coordinate differences the search compared (those of the rows). A pair
        # of vehicles that offer no frames adds nothing to any rate (hidden.HiddenTables): left out.
        i, j, dx, dy = nb.pairs_within_dxy(self.nodes.xy, self.hidden_range, (rate > 0) | self._is_rsu)
        d = np.hypot(dx, dy, out=dx)
        # The entries of the links drawn are computed when asked for (docs/performance.md): the
        # dense nodes x RSUs products cost O(pairs x RSUs) per update.
        if self.cs_dbm == self.sens_dbm and self._fs_k is not None and self._m_int is not None:
            if self.prop_params.fading != "none":
                # _reception's free-space series, its exp in numpy, and the product taken by the table.
                k, c = self._fs_k
                neg_y, acc = sk.free_space_series(d, k, c, 1.0, False, self._m_int)
                e = np.exp(neg_y, out=neg_y)
                self._hid = hidden.HiddenTables(n, n_rsu, i, j, e, e, rate, scale=acc)
                return
        q = self._reception(i, j, d)  # reciprocal path loss: one value per pair
        c = q if self.cs_dbm == self.sens_dbm else self._reception(i, j, d, self.cs_dbm - self.sens_dbm)
        self._hid = hidden.HiddenTables(n, n_rsu, i, j, q, c, rate)

    def _index(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(present mask, node row) of each of ``ids``; the row is 0 or the last where absent."""
        return sk.index(self.nodes.ids, ids)

    # -- link draws --------------------------------------------------------------
    def _threshold(self, s_idx, r_idx, d) -> np.ndarray:
        """Linear fading gain a frame from ``s`` to ``r`` at ``d`` (m) needs to reach the sensitivity.

        Comparing the Gamma gain with ``10**((sens - mean) / 10)`` is the
        same test as comparing the faded power in dBm, without a logarithm
        per draw. Every path loss model is reciprocal (heights enter
        symmetrically, gains add), so one threshold serves the frame and
        the MAC ACK that comes back.
        """
        if self._fs_k is not None:
            # Friis: 10**((sens - tx - 2 G + 20 log10(4 pi d / lambda)) / 10), without the logarithm.
            k, c = self._fs_k
            x = k * np.maximum(d, 1e-3)
            return c * x * x
        mean = self.prop.mean_rx_dbm(self.tx_dbm, d, tx_is_rsu=self._is_rsu[s_idx], rx_is_rsu=self._is_rsu[r_idx])
        return 10.0 ** ((self.sens_dbm - mean) / 10.0)

    def _reception(self, s_idx, r_idx, d, shift_db: float = 0.0) -> np.ndarray:
        """Probability that one frame from ``s`` reaches ``r`` at ``d`` (m) through the fading.

        ``P(G >= x) = Q(m, m x)`` for the Gamma(m, 1/m) power gain ``G`` and
        the gain ``x`` the frame needs (:meth:`_threshold`); for an integer
        shape ``Q(m, y) = exp(-y) sum_{k<m} y**k / k!``. Drawing a uniform
        against it is the same Bernoulli trial as drawing the gain, at a
        fraction of the cost (the gain itself is used for nothing else).
        """
        if self._fs_k is not None and self._m_int is not None and self.prop_params.fading != "none":
            # Free space with an integer shape: the arithmetic below in one compiled loop, exp in numpy.
            k, c = self._fs_k
            factor = 10.0 ** (shift_db / 10.0) if shift_db else 1.0
            neg_y, acc = sk.free_space_series(np.ascontiguousarray(d, float), k, c, factor, bool(shift_db), self._m_int)
            return np.exp(neg_y) * acc
        thr = self._threshold(s_idx, r_idx, d)
        if shift_db:  # against a threshold shift_db above the sensitivity (the carrier-sense threshold)
            thr = thr * 10.0 ** (shift_db / 10.0)
        if self.prop_params.fading == "none":
            return (thr <= 1.0).astype(float)
        if self._m_int is not None:
            m = self._m_int
            y = m * thr
            term = np.ones_like(y)
            acc = np.ones_like(y)
            for k in range(1, m):
                term = term * y / k
                acc += term
            return np.exp(-y) * acc
        from scipy import special  # only for a non-integer or distance-dependent shape

        m = self.prop.nakagami_m_at(d)
        return special.gammaincc(m, m * thr)

    def _hidden_rate(self, s_idx, r_idx) -> np.ndarray:
        """frames/s of hidden senders at ``r`` for frames from ``s`` (:meth:`_hidden_tables`)."""
        # Between vehicles: r's neighbours' frames minus those s hears too (and s's own), a crude set difference.
        if self._hid is not None:  # links with an RSU at one end from the tables, the others as below
            return self._hid.link_rates(self.nodes.rsu_ids.size, s_idx, r_idx, self._fp_load, self._fp_rate)
        return np.maximum(self._fp_load[r_idx] - self._fp_load[s_idx] - self._fp_rate[s_idx], 0.0)

    def _links(self, s_idx, r_idx, airtime) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Unicast frames with MAC ACKs and retries, all drawn at once.

        Parameters
        ----------
        s_idx, r_idx : int arrays
            Sender and receiver rows (indices into the node table).
        airtime : array
            s, airtime of each frame.

        Returns
        -------
        delivered : bool array
            The frame and its MAC ACK got through within ``retry_limit`` attempts.
        delay : array
            s, from hand-over to the end of the last data frame sent.
        tries, clashes : int arrays
            Attempts made and how many of them collided.
        reached : bool array
            The frame reached the addressee at some attempt (its ACK may have been lost).
        arrival : array
            s, from hand-over to the end of the first attempt that reached the addressee.
        """
        hidden, lk, _, _, _ = _position_kernels()
        n = s_idx.size
        a = self.mac_params.retry_limit
        s_idx = np.ascontiguousarray(s_idx, np.int64)
        r_idx = np.ascontiguousarray(r_idx, np.int64)
        airtime = np.ascontiguousarray(airtime, float)
        # Per link, in one compiled call, into the rows of work: the coordinate differences (0, 1) and the
        # hidden-terminal overlap's exponent (3; _hidden: rates from the tables where an RSU is at one end,
        # else the load difference).
        work = np.empty((4, n))
        hidden.link_terms(
            self._hid,
            self.nodes.xy,
            self.nodes.rsu_ids.size,
            s_idx,
            r_idx,
            airtime,
            self.hidden_window,
            self._fp_load,
            self._fp_rate,
            work,
        )
        # An attempt is acknowledged when the frame and its MAC ACK both survive the fading
        # (independent draws, reciprocal mean power) and nothing collides; the frame reaches the
        # addressee (which hands it up once) at the first attempt whose frame survives, even
        # when its MAC ACK is then lost and the sender tries again. A frame to its own sender
        # never gets through (q = 0, in first_pass).
        d = np.hypot(work[0], work[1], out=work[0])
        if self._fs_k is not None and self._m_int is not None and self.prop_params.fading != "none":
            # _reception's free-space series into work[2] (its exponent) and work[1] (the sum), then one
            # exp for both exponents: numpy gives an element the same value wherever it sits in an array.
            k, c = self._fs_k
            lk.series_terms(work, k, c, self._m_int)
            np.exp(work[2:], out=work[2:])
            q, acc = work[2], work[1]
        else:
            q, acc = self._reception(s_idx, r_idx, d), _NO_FLOAT
            np.exp(work[3], out=work[3])
        e_hidden = work[3]
        # Most frames get through at the first attempt: draw it for every frame, and the
        # retries only for those that need them (the same trials, far fewer draws).
        # Uniform columns: fading of the frame, collision, backoff, fading of the MAC ACK.
        u = self.rng.random((n, 4))
        # The passes' arrays: slots, slots to the reaching attempt, delay and arrival (s); the attempt
        # that reached, attempts, collisions; acknowledged, reached.
        flt = np.empty((4, n))
        ints = np.empty((3, n), np.int64)
        flags = np.empty((2, n), bool)
        rest = lk.first_pass(u, q, acc, e_hidden, s_idx, r_idx, self._fp_p, float(self._cw1[0]), flt, ints, flags)
        pc = e_hidden  # now each frame's collision probability
        # Attempts 2 .. a of the frames still unacknowledged: one (m, b) block per kind of draw.
        u = self.rng.random((4, rest.size, a - 1)) if rest.size and a > 1 else _NO_RETRIES
        # The frame reaches its addressee at the end of the attempt that got through (its MAC ACK
        # follows, but the data is handed up at the frame's end); each failed attempt adds the ACK
        # timeout.
        lk.last_pass(
            u,
            rest,
            q,
            pc,
            self._cw1,
            flt,
            ints,
            flags,
            airtime,
            self._fp_load,
            self._fp_stretch,
            s_idx,
            0.5 * self.t_busy,
            self.aifs,
            0.5 * phy.SLOT_S,
            phy.SLOT_S,
            self.retry_gap,
        )
        return flags[0], flt[2], ints[1], ints[2], flags[1], flt[3]

    def _first_wait(self, s_idx) -> np.ndarray:
        """s, mean wait before the backoff of a frame's first attempt starts counting.

        A frame handed over while the medium has been idle for AIFS starts
        counting at the next slot boundary (half a slot on average); one
        handed over while the medium is busy, or within AIFS of its end,
        waits for AIFS after it. The share of time in that state is the
        frames heard around the sender times half a busy period (a frame
        exchange is two frames), at most 1.
        """
        busy = np.minimum(1.0, self._fp_load[s_idx] * (0.5 * self.t_busy))
        return busy * self.aifs + (1.0 - busy) * (0.5 * phy.SLOT_S)

    # -- UDP ---------------------------------------------------------------------
    def _valid_sizes(self, msgs: np.ndarray, transport: str) -> np.ndarray | None:
        """The rows of ``msgs`` whose size fits one ``transport`` datagram (None: all); the others are counted."""
        size, hi = msgs["size"], phy.MAX_PAYLOAD_B[transport]
        bad = sk.outside(size, hi)
        if not bad:
            return None
        self._stats.extra["oversize"] += bad
        self._stats.dropped += bad
        return (size >= 0) & (size <= hi)

    def broadcast(self, msgs, t) -> None:
        """UDP broadcast of each row of ``msgs`` from ``msgs['src']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        now = self._defer(BROADCAST, msgs, t)
        if now.size:
            self._broadcast(now, np.full(now.size, t))

    def _broadcast(self, msgs, at) -> None:
        """Broadcasts handed to the stack at ``at`` (s, one time per row): queued for :meth:`_flush`."""
        self._queue_datagrams("bc", msgs, at)

    def _queue_datagrams(self, kind: str, msgs, at) -> None:
        """Count, size-check and queue UDP rows (``kind`` "bc" or "uc"); rows come in hand-over order."""
        if msgs.size == 0:
            return
        self._stats.udp_sent += msgs.size
        ok = self._valid_sizes(msgs, "udp")
        if ok is not None:
            msgs, at = take_rows(msgs, ok), at[ok]
        if msgs.size:
            self._queue(kind, (msgs, at), float(at[0]))

    def _draw_broadcasts(self, msgs, at) -> None:
        """Receptions of broadcasts from the same node table (one attempt at CWmin, no ACK)."""
        s_ok, s_idx, lost = sk.present_rows(self.nodes.ids, msgs["src"])
        if lost:
            msgs, at = msgs.take(s_ok), at.take(s_ok)
        nm = msgs.size
        if nm == 0:
            self._stats.dropped += lost
            return
        air = self._air["udp"][msgs["size"]]
        mi, ri, q, hid, p_tx, wait, stretch = self._broadcast_terms(s_idx, air)
        u = self.rng.random(2 * nm + 2 * mi.size)
        out, lo, hi, nclash, nheard = sk.broadcast_messages(
            msgs,
            u,
            at,
            s_idx,
            mi,
            ri,
            q,
            hid,
            p_tx,
            wait,
            stretch,
            air,
            float(self.cwmin + 1),
            phy.SLOT_S,
            self._frames_now,
            self.nodes.ids,
        )
        ex = self._stats.extra
        ex["frames"] += nm
        ex["mac_attempts"] += nm
        ex["collisions"] += nclash
        self._stats.dropped += lost + nm - nheard
        self._udp.put(out, lo=lo, hi=hi)

    def _broadcast_terms(self, s_idx: np.ndarray, air: np.ndarray) -> tuple[np.ndarray, ...]:
        """What a batch of broadcasts from ``s_idx`` with airtimes ``air`` (s) depends on, but its draws.

        Per candidate pair (:meth:`_heard_by`): message row, receiver row,
        reception probability and the probability that a hidden sender's
        frame overlaps; per message: the sender's collision probability,
        first wait (s) and backoff stretch. They depend only on the
        positions and the MAC state, so the batches of the RSUs' beacons
        (the same senders and sizes at every instant) are computed once per
        position update.
        """
        cache = self._bc_terms
        key = None
        if s_idx.size and int(s_idx.max()) < self.nodes.rsu_ids.size:
            key = (s_idx.tobytes(), air.tobytes())
            hit = cache.get(key)
            if hit is not None:
                return hit
        from . import poskernels as pk  # numba: loaded by the candidate search already

        mi, ri, lam, q = self._heard_by(s_idx)
        hid = 1.0 - np.exp(pk.hidden_exponent(lam, self.hidden_window, np.ascontiguousarray(air, float), mi))
        terms = (mi, ri, q, hid, self._fp_p[s_idx], self._first_wait(s_idx), self._fp_stretch[s_idx])
        if key is not None:
            cache[key] = terms
        return terms

    def _heard_by(self, s_idx: np.ndarray) -> tuple[np.ndarray, ...]:
        """Candidate receptions of one broadcast from each of ``s_idx`` (node rows), from the positions now.

        Returns ``(message row, receiver row, hidden-terminal rate (frames/s),
        reception probability through the fading)`` per candidate pair: every
        node within :data:`FADE_MARGIN_DB` of the sensitivity but the sender
        whose reception probability is at least :data:`MIN_RECEPTION`.
        They depend only on the positions and the MAC state, so those of the
        RSUs (which beacon at every instant) are computed once per position
        update for all RSUs and gathered from there.
        """
        n_rsu = self.nodes.rsu_ids.size
        if s_idx.size and int(s_idx.max()) < n_rsu:  # RSU rows come first: their ids are the smallest
            from . import poskernels as pk  # numba: loaded by the candidate search

            if self._rsu_heard is None:
                rows, ri, lam, q = self._candidates(np.arange(n_rsu))  # rows: sorted RSU row of each candidate
                self._rsu_heard = (pk.row_starts(rows, n_rsu), ri, lam, q)
            ptr, ri, lam, q = self._rsu_heard
            return pk.gather_heard(ptr, np.ascontiguousarray(s_idx, np.int64), ri, lam, q)
        return self._candidates(s_idx)

    def _candidates(self, s_idx: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_heard_by` computed from the positions (message rows in order)."""
        mi, ri, dist = self.nodes.within(s_idx, self.cand_range, compiled=True)
        si = s_idx[mi]
        lam = self._hidden_rate(si, ri)
        q = self._reception(si, ri, dist)
        from .poskernels import keep_heard  # numba: loaded by the candidate search already

        return keep_heard(mi, ri, lam, np.ascontiguousarray(q, float), MIN_RECEPTION)

    def unicast(self, msgs, t) -> None:
        """UDP unicast of each row of ``msgs`` to ``msgs['dst']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        now = self._defer(UNICAST, msgs, t)
        if now.size:
            self._unicast(now, np.full(now.size, t))

    def _unicast(self, msgs, at) -> None:
        """Unicast datagrams handed to the stack at ``at`` (s, one time per row): queued for :meth:`_flush`."""
        self._queue_datagrams("uc", msgs, at)

    # -- TCP ---------------------------------------------------------------------
    def connect(self, src, dst, t) -> np.ndarray:
        """Open TCP connections ``src[i] -> dst[i]`` at ``t`` (s); return their ids (int64)."""
        t, src, dst = connect_args(src, dst, t)
        self._due(t)
        ids = self.conns.add(src, dst, t)
        if self.conns.n > self._cap:
            self._grow(max(2 * self._cap, self.conns.n))
        self._stats.connections_opened += ids.size
        if ids.size:
            hs = np.empty(ids.size, HANDSHAKE_DTYPE)
            hs["conn"], hs["due"], hs["tries"] = ids, t, 0
            self._queue("hs", (hs,), t)
        return ids

    def send(self, msgs, t) -> None:
        """Send each row of ``msgs`` over its TCP connection ``msgs['conn']``, handed over at ``max(t, row['sent'])`` (s)."""
        t = check_time(t)
        if msgs.size == 0:
            return
        self._due(t)
        # _defer and _send in one compiled call.
        out, seg, n_now, later, tau, lo, hi, invalid, vb, oversize, unusable = sk.send_call(msgs, t, *self._tcp_table())
        st = self._stats
        st.dropped += invalid + oversize + unusable
        if later.size:
            self._app.add(SEND, later, tau, lo, hi)
        st.tcp_sent += n_now
        st.tcp_bytes_sent_by_vehicles += vb
        st.extra["oversize"] += oversize
        if out.size:
            self._queue("seg", (out, seg), t)

    def _tcp_table(self) -> tuple:
        """What a send checks and numbers segments against: the payload limit, the connection table, the sequence numbers."""
        cn = self.conns
        return phy.MAX_PAYLOAD_B["tcp"], cn.n, cn.src, cn.dst, cn.state, OPEN, self._next_seq.ravel(), VEHICLE_BASE

    def _send(self, msgs, at, t0: float = math.nan) -> None:
        """TCP messages handed to the stack at ``at`` (s, one time per row, non-decreasing; empty: ``t0`` for all).

        The connection checks and sequence numbers are settled now (the
        state of the call); the segments are queued for :meth:`_flush`.
        """
        if msgs.size == 0:
            return
        st = self._stats
        st.tcp_sent += msgs.size
        out, seg, vb, oversize, unusable = sk.send_batch(msgs, at, t0, *self._tcp_table())
        st.tcp_bytes_sent_by_vehicles += vb
        st.extra["oversize"] += oversize
        st.dropped += oversize + unusable
        if out.size == 0:
            return
        # Sequence numbers per (connection, direction) in row order: the rows come sorted by
        # hand-over time, so that is the order the application handed them to TCP.
        self._queue("seg", (out, seg), float(seg["at"][0]))

    # -- the batch of one instant -------------------------------------------------
    def _queue(self, kind: str, cols: tuple, at_min: float) -> None:
        """Queue rows (columns ``cols``) for :meth:`_flush`; ``at_min`` (s) is their earliest hand-over time."""
        self._q[kind].append(cols)
        self._q_min = min(self._q_min, at_min)

    def _flush(self) -> None:
        """Draw every queued frame exchange in one batch, with the positions and MAC state of now.

        Frames are handed to the stack by several calls at the same instant
        (reports, requests, "elected" messages, handshakes, beacons); nothing
        they cause can arrive before that instant, so they are queued until
        the clock moves on or the positions change and drawn together: one
        set of numpy operations per instant instead of one per call. The
        broadcasts are drawn first, then all unicast frames in one
        :meth:`_links` call (the order of the random draws).
        """
        if self._q_min == math.inf:
            return
        q = self._q
        self._q = {k: [] for k in q}
        self._q_min = math.inf

        def cols(kind, width):
            parts = q[kind]
            if not parts:
                return None
            if len(parts) == 1:
                return parts[0]
            return tuple(join([p[i] for p in parts]) for i in range(width))

        bc = cols("bc", 2)
        if bc is not None:
            self._draw_broadcasts(*bc)
        hs, seg, uc = cols("hs", 1), cols("seg", 2), cols("uc", 2)
        if hs is None and seg is None and uc is None:
            return
        st = self._stats
        cn = self.conns
        # The frames of every unicast exchange, kind by kind (see statkernels.unicast_frames).
        s_idx, r_idx, air, hs_ok, g_ok, u_ok, nh, ng, nu = sk.unicast_frames(
            self.nodes.ids,
            (hs[0] if hs is not None else _NO_HS)["conn"],
            cn.src,
            cn.dst,
            seg[0] if seg is not None else _NO_MSG,
            (seg[1] if seg is not None else _NO_SEG)["cd"],
            self._broken,
            uc[0] if uc is not None else _NO_MSG,
            self._air["tcp"],
            self._air["udp"],
            self.t_tcp_ack,
        )
        if hs is not None:
            st.extra["frames"] += hs[0].size - nh  # a lone SYN to a node that is not there
        if uc is not None:
            st.dropped += uc[0].size - nu
            if not nu:
                uc = None
                if hs is None and seg is None:
                    return
        if s_idx.size:
            delivered, _, tries, clashes, reached, arrival = self._links(s_idx, r_idx, air)
        else:
            delivered = reached = np.zeros(0, bool)
            arrival = np.zeros(0)
            tries = clashes = np.zeros(0, np.int64)
        # Counters, handshakes and segments settled in one compiled call (see statkernels.unicast_settle).
        tp = self.tcp_params
        (n_sent, nt, nd, ncl, ev, ev_lo, ev_hi, re, re_lo, re_hi,
         p_msg, p_seg, a_lo, a_hi, r_msg, r_seg, d_lo, d_hi, broken, t_break, not_ok) = sk.unicast_settle(
            s_idx, r_idx, tries, delivered, clashes, reached, arrival, nh, ng, self._frames_now,
            hs[0] if hs is not None else _NO_HS, hs_ok,
            float(tp.initial_rto_s), float(tp.max_rto_s), int(tp.syn_retries),
            int(Event.ESTABLISHED), int(Event.FAILED),
            seg[0] if seg is not None else _NO_MSG, seg[1] if seg is not None else _NO_SEG, g_ok,
            self._srtt.ravel(), self._rttvar.ravel(), float(tp.min_rto_s), int(tp.max_retransmissions),
            cn.n,
        )  # fmt: skip
        ex = st.extra
        ex["mac_attempts"] += nt
        ex["mac_retries"] += nt - n_sent
        ex["mac_failures"] += n_sent - nd
        ex["collisions"] += ncl
        ex["frames"] += nt + nd
        # The rows queued, in the order of the steps: connection events and SYN retransmissions, then
        # the segments' in-order pool, broken connections and retransmissions.
        self._ev.put(ev, lo=ev_lo, hi=ev_hi)
        self._hs.put(re, lo=re_lo, hi=re_hi)
        if p_msg.size:
            self._pool.put(p_msg, p_seg, lo=a_lo, hi=a_hi)
            self._pool_wake = min(self._pool_wake, a_lo)
        if broken.size:
            self._break_at(broken, t_break)
        if r_msg.size:
            self._retx.put(r_msg, r_seg, lo=d_lo, hi=d_hi)
        st.dropped += not_ok
        a = 2 * nh
        if uc is not None:
            u_msg, u_at = uc
            a += 2 * ng
            got = reached[a : a + nu]
            st.dropped += nu - int(got.sum())
            keep = np.flatnonzero(u_ok)[got]
            out = take_rows(u_msg, keep)
            out["recv"] = u_at[keep] + arrival[a : a + nu][got]
            self._udp.put(out)

    def close(self, conns, t) -> None:
        """Close connections ``conns`` at ``t`` (s) (FIN); each peer gets an ``Event.CLOSED``."""
        t = check_time(t)
        self._due(t)
        conns = np.atleast_1d(np.asarray(conns, np.int64))
        ev = sk.close_rows(conns, self.conns.n, self.conns.state, CLOSED, int(Event.CLOSED), t)
        self._stats.extra["frames"] += 4 * ev.size  # FIN/ACK each way
        self._ev.put(ev, lo=t, hi=t)

    def _break_at(self, ids: np.ndarray, t: float) -> None:
        ids = ids[~self._broken[ids]]
        if ids.size == 0:
            return
        was_opening = self.conns.state[ids] == OPENING
        was_open = self.conns.state[ids] == OPEN
        self._broken[ids] = True
        self.conns.state[ids] = CLOSED
        self._pool_wake = -math.inf  # its held segments are dropped at the next release
        live = was_opening | was_open
        ev = np.zeros(int(live.sum()), EVENT_DTYPE)
        ev["conn"] = ids[live]
        ev["event"] = np.where(was_opening[live], Event.FAILED, Event.CLOSED)
        ev["t"] = t
        self._ev.put(ev, lo=t, hi=t)

    # -- time ----------------------------------------------------------------------
    def _defer(self, op: int, msgs: np.ndarray, t: float) -> np.ndarray:
        """Queue the rows of ``msgs`` handed over after ``t``; return those handed over now."""
        self._due(t)
        sent = msgs["sent"]
        nan, later = sk.handover_split(sent, t)
        if not (nan or later):  # every row handed over now: the usual case
            return msgs
        now, later, tau, lo, hi, invalid = sk.handover_batch(msgs, t)
        self._stats.dropped += invalid
        if later.size:
            self._app.add(op, later, tau, lo, hi)
        return now

    def _due(self, until: float, drain: bool = False) -> None:
        """Hand over the application rows and retransmissions due by ``until``; draw what must be drawn.

        Rows handed over before ``until`` may arrive by then and are drawn
        now; those handed over at ``until`` cannot (every exchange takes
        time) and wait in the queue for the other calls of the same instant,
        unless ``drain`` (the positions are about to change).
        """
        if self._app.min_tau <= until:
            for op, m, tau in self._app.take(until):
                (self._broadcast, self._unicast, self._send)[op](m, tau)
        q = self._q_min
        if self._hs.min_key > until and self._retx.min_key > until and not (q < until or (drain and q <= until)):
            return  # nothing due, nothing to draw: most calls
        for _ in range(64):
            again = self._take_retransmissions(until)
            if again or self._q_min < until or (drain and self._q_min <= until):
                self._flush()
            # A retransmission that failed again may fall due by ``until`` too.
            if not again or min(self._hs.min_key, self._retx.min_key) > until:
                return

    def _take_retransmissions(self, until: float) -> bool:
        """Queue the handshake and segment retransmissions due by ``until``; whether there were any."""
        if min(self._hs.min_key, self._retx.min_key) > until:
            return False
        busy = False
        if self._hs.min_key <= until:
            hs = self._hs.take_due(until)["hs"]
            live, lo = sk.live_handshakes(hs, self._broken, self.conns.state, OPENING)
            if live.size:
                busy = True
                if live.size < hs.size:
                    hs = hs.take(live)
                self._queue("hs", (hs,), lo)
        if self._retx.min_key <= until:
            r = self._retx.take_due(until)
            msg, seg = r["msg"], r["seg"]
            live, lo = sk.live_segments(seg, self._broken)
            if live.size:
                busy = True
                self._stats.extra["tcp_retransmissions"] += live.size
                if live.size < msg.size:
                    msg, seg = msg.take(live), seg.take(live)
                self._queue("seg", (msg, seg), lo)
        return busy

    def advance(self, until) -> Delivered:
        """Run the model up to ``until`` (s); return the messages and connection events delivered meanwhile."""
        until = check_time(until)
        self._due(until)
        if min(self._ev.min_key, self._udp.min_key, self._pool_wake) > until:
            return _EMPTY
        ev = self._ev.take_due(until)["ev"] if self._ev.min_key <= until else _NO_EV
        u = self._udp.take_due(until)["msg"] if self._udp.min_key <= until else _NO_MSG
        # TCP: in-order release (head-of-line blocking). Segments held behind a missing one stay held
        # until a new segment arrives (or a connection breaks): _pool_wake is the earliest time anything
        # in the pool can change.
        cn = self.conns
        st = self._stats
        if self._pool_wake > until:  # no in-order release: the events and datagrams alone (most calls)
            events, n_est, n_failed, msgs, lost = sk.deliver_datagrams(
                ev, u, cn.state, int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED, cn.src, cn.dst,
                self.nodes.ids,
            )  # fmt: skip
            st.connections_established += n_est
            st.connections_failed += n_failed
            st.dropped += lost
            st.udp_received += u.size - lost
            return Delivered(msgs, events)
        pool = self._pool.take()
        # The events applied to the table, the release, and the datagrams to nodes gone meanwhile
        # dropped, the rest by reception time (stable), in one compiled call.
        (events, n_est, n_failed, msgs, lost,
         delay, h_msg, h_seg, h_lo, h_hi, wake, dead, absent, rsu_bytes, n_tcp) = sk.deliver(
            ev, u, pool["msg"], pool["seg"], True,
            cn.state, int(Event.ESTABLISHED), int(Event.FAILED), OPENING, OPEN, CLOSED, cn.src, cn.dst,
            self.nodes.ids, self._broken, self._next_exp.ravel(), self._last_rel.ravel(), until, VEHICLE_BASE,
        )  # fmt: skip
        st.connections_established += n_est
        st.connections_failed += n_failed
        st.dropped += dead + absent
        if h_msg.size:
            self._pool.put(h_msg, h_seg, lo=h_lo, hi=h_hi)
        self._pool_wake = wake
        st.tcp_delivered += n_tcp
        st.tcp_delay_sum += float(_SUM(delay))
        st.tcp_bytes_received_by_rsus += rsu_bytes
        st.dropped += lost
        st.udp_received += u.size - lost
        return Delivered(msgs, events)

    def next_due(self) -> float:
        """s: :meth:`advance` of any ``until`` below this delivers nothing and changes nothing.

        The earliest of what an advance would act on: rows waiting for their
        hand-over time, handshake and segment retransmissions, connection
        events, datagrams and the in-order pool's wake-up. Frame exchanges
        queued for the instant's batch are drawn by an advance past their
        time only (see :meth:`_due`), hence the next float after theirs.
        """
        return min(
            self._app.min_tau,
            self._hs.min_key,
            self._retx.min_key,
            self._ev.min_key,
            self._udp.min_key,
            self._pool_wake,
            math.nextafter(self._q_min, math.inf),
        )

    def stats(self) -> CommStats:
        """Counters of the run so far (messages, bytes, delays in s, connections, model-specific extras)."""
        self._flush()
        if self._p_samples:
            self._stats.extra["mean_collision_probability"] = self._p_sum / self._p_samples
        return self._stats
