"""The RSU's defences: authentication, plausibility checks and a rate limit (docs/security.md).

Each defence judges the messages delivered to the RSUs, as a batch, and
returns the reason it rejects each one for ("" where it accepts), so the
Result counts rejections by reason. A message the RSU rejects never reaches
the protocol's RSU application (its map, its requests).

Authentication is simulated: a signature is a keyed token (a 64-bit mix of
the signer's secret key and the signed fields), not ECDSA. What it models is
what 1609.2 gives a receiver: a message carries its signer, its generation
time and a per-signer counter under a signature only the signer's key can
make; the bytes a real signature costs are added to every frame
(:data:`~v2i.security.params.AUTH_DIGEST_BYTES`).
"""

from __future__ import annotations

import numpy as np

from ..registry import Registry
from ..errors import ConfigError
from ..scenario import Network
from ..types import VEHICLE_BASE, Kind
from .params import DefenceParams

_REPORT, _REQUEST, _BSM, _ELECTED = int(Kind.REPORT), int(Kind.REQUEST), int(Kind.BSM), int(Kind.ELECTED)
_POSITIONS = (_REPORT, _BSM)
_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)

#: Reasons a defence rejects a message for, in the order of the checks.
REASONS = {
    "auth": ("unsigned", "unknown_signer", "bad_signature", "stale", "replayed", "signer_mismatch"),
    "plausibility": ("off_lane", "heading", "appeared", "too_fast", "speed_mismatch", "unsolicited"),
    "ratelimit": ("rate",),
}


def _mix(h: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser: a good 64-bit mix of a uint64 array."""
    with np.errstate(over="ignore"):
        h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return h ^ (h >> np.uint64(31))


def token(keys: np.ndarray, msgs: np.ndarray) -> np.ndarray:
    """The simulated signature of each message under ``keys`` (one uint64 per row; never 0).

    Covers what 1609.2 signs: the payload (kind, position, speed, value), the
    signer, the generation time and the counter.
    """
    h = np.asarray(keys, np.uint64).copy()
    with np.errstate(over="ignore"):
        for col in ("kind", "signer", "nonce", "value"):
            h = _mix(h ^ msgs[col].astype(np.int64).view(np.uint64))
        for col in ("stamp", "x", "y", "speed"):
            h = _mix(h ^ np.ascontiguousarray(msgs[col], np.float64).view(np.uint64))
    return (h | np.uint64(1)).view(np.int64)


class Credentials:
    """The keys of every node that holds a certificate (the run's certificate authority).

    Parameters
    ----------
    n_trips : int
        Vehicles of the run (node ``VEHICLE_BASE + i``); each gets a key.
    n_junctions : int
        RSU nodes ``0 .. n_junctions - 1``; each gets a key.
    rng : numpy.random.Generator
        Draws the keys.
    """

    def __init__(self, n_trips: int, n_junctions: int, rng: np.random.Generator) -> None:
        self.n_trips, self.n_junctions = int(n_trips), int(n_junctions)
        self.vehicle_keys = rng.integers(1, 2**63 - 1, self.n_trips, dtype=np.int64)
        self.rsu_keys = rng.integers(1, 2**63 - 1, self.n_junctions, dtype=np.int64)

    def lookup(self, signer: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(known mask, key) of each signer node id (key 0 where unknown)."""
        signer = np.asarray(signer, np.int64)
        trip = signer - VEHICLE_BASE
        veh = (trip >= 0) & (trip < self.n_trips)
        rsu = (signer >= 0) & (signer < self.n_junctions)
        key = np.zeros(signer.size, np.int64)
        key[veh] = self.vehicle_keys[trip[veh]]
        key[rsu] = self.rsu_keys[signer[rsu]]
        return veh | rsu, key


class Signer:
    """Signs what an honest node sends: its own id as signer, a counter, the token, the extra bytes."""

    def __init__(self, credentials: Credentials, extra_bytes: int) -> None:
        self.credentials = credentials
        self.extra_bytes = int(extra_bytes)
        self.serial = 0  # one counter for every node: increasing per signer too

    def sign(self, msgs: np.ndarray, signer: np.ndarray | None = None) -> np.ndarray:
        """A signed copy of ``msgs`` (by each row's ``src``, or by ``signer``; unknown signers sign with key 0)."""
        out = msgs.copy()
        out["signer"] = out["src"] if signer is None else signer
        out["nonce"] = self.serial + 1 + np.arange(out.size)
        self.serial += out.size
        _, key = self.credentials.lookup(out["signer"])
        out["token"] = token(key, out)
        out["size"] += self.extra_bytes
        return out


class _Table:
    """Per (RSU, sender) state, grown as sender ids appear (personas have ids past the trips)."""

    def __init__(self, n_junctions: int, fill: dict[str, float]) -> None:
        self.n_junctions = n_junctions
        self.fill = fill
        self.width = 0
        self.cols: dict[str, np.ndarray] = {k: np.zeros((n_junctions, 0)) for k in fill}

    def index(self, rsu: np.ndarray, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        slot = np.asarray(src, np.int64) - VEHICLE_BASE
        need = int(slot.max()) + 1 if slot.size else 0
        if need > self.width:
            w = max(need, 2 * self.width, 64)
            for k, a in self.cols.items():
                b = np.full((self.n_junctions, w), self.fill[k])
                b[:, : self.width] = a
                self.cols[k] = b
            self.width = w
        return np.asarray(rsu, np.int64), slot


class Auth:
    """Authentication in the manner of IEEE 1609.2: signature, generation time and replay checks.

    Rejects, in this order: ``unsigned`` (no signature), ``unknown_signer``
    (the signer holds no certificate), ``bad_signature`` (the token is not the
    signer's over these fields), ``stale`` (generated more than ``max_age``
    before its reception), ``replayed`` (this RSU accepted the same
    message, by its counter, within the freshness window), ``signer_mismatch`` (signed by
    another node than the one that claims to send it).
    """

    name = "auth"

    def __init__(self, params: DefenceParams, credentials: Credentials, n_junctions: int) -> None:
        self.p = params
        self.credentials = credentials
        self.seen_key = np.zeros(0, np.int64)
        self.seen_t = np.zeros(0)

    def judge(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """The reason each message is rejected for ("" where accepted)."""
        why = np.full(msgs.size, "", object)
        unsigned = msgs["token"] == 0
        known, key = self.credentials.lookup(msgs["signer"])
        unknown = ~unsigned & ~known
        bad = ~unsigned & known & (token(key, msgs) != msgs["token"])
        stale = ~(unsigned | unknown | bad) & (msgs["recv"] - msgs["stamp"] > self.p.max_age)
        why[unsigned] = "unsigned"
        why[unknown] = "unknown_signer"
        why[bad] = "bad_signature"
        why[stale] = "stale"
        # Replay detection as 1609.2 suggests: a cache of what was accepted within the freshness window
        # (anything older is stale anyway). Counters are unique per message, so (RSU, counter) is the key.
        self.seen_key = self.seen_key[self.seen_t >= t - 2 * self.p.max_age]
        self.seen_t = self.seen_t[self.seen_t >= t - 2 * self.p.max_age]
        sel = np.flatnonzero(why == "")
        if sel.size:
            key = msgs["nonce"][sel] * np.int64(4096) + msgs["dst"][sel]
            _, first = np.unique(key, return_index=True)
            dup = np.ones(sel.size, bool)
            dup[first] = False
            dup |= np.isin(key, self.seen_key)
            why[sel[dup]] = "replayed"
            self.seen_key = np.concatenate([self.seen_key, key[~dup]])
            self.seen_t = np.concatenate([self.seen_t, np.full(int((~dup).sum()), float(t))])
        mismatch = (why == "") & (msgs["signer"] != msgs["src"])
        why[mismatch] = "signer_mismatch"
        return why


class Plausibility:
    """Plausibility of what vehicles claim: where they are, how they move, what they ask.

    Rejects, in this order: ``off_lane`` (farther than ``lane_tolerance`` from
    every edge of the junction and outside its ``box``), ``heading`` (a
    BSM's heading more than ``heading_tolerance`` off its lane's direction),
    ``appeared`` (first heard closer than ``entry_distance`` to the light),
    ``too_fast`` (a reported speed, or a displacement since the last accepted
    position, above ``max_speed``), ``speed_mismatch`` (over at least
    ``window`` seconds of trajectory, the mean reported speed and the speed
    the positions show differ by more than ``speed_tolerance``), and
    ``unsolicited`` (a request for green from a vehicle the RSU has not
    elected within ``max_age``).
    """

    name = "plausibility"

    def __init__(self, params: DefenceParams, network: Network) -> None:
        self.p = params
        n_j = len(network.junctions)
        segs = []
        for j in network.junctions:
            s = []
            for eid in (*j.incoming, *j.outgoing):
                pts = np.asarray(network.edge(eid).shape, float)
                s.extend(np.column_stack([pts[:-1], pts[1:]]).tolist())
            segs.append(np.asarray(s, float).reshape(-1, 4))
        width = max((s.shape[0] for s in segs), default=1)
        self.seg = np.full((n_j, max(width, 1), 4), np.nan)
        for k, s in enumerate(segs):
            self.seg[k, : s.shape[0]] = s
        self.jxy = np.array([[j.x, j.y] for j in network.junctions]).reshape(-1, 2)
        # Accepted history per (RSU, sender): the reference point of the speed check and the last fix.
        self.hist = _Table(
            n_j,
            {
                "seen": 0.0,
                "t_ref": np.nan,
                "x_ref": np.nan,
                "y_ref": np.nan,
                "v_sum": 0.0,
                "v_n": 0.0,
                "t_last": np.nan,
                "x_last": np.nan,
                "y_last": np.nan,
            },
        )
        self._elected_tbl = _Table(n_j, {"t": -np.inf})

    def saw_elected(self, rsu: np.ndarray, vehicle_node: np.ndarray, t: np.ndarray) -> None:
        """Remember that ``rsu`` elected ``vehicle_node`` at ``t`` (its answer is then solicited)."""
        r, s = self._elected_tbl.index(rsu, vehicle_node)
        self._elected_tbl.cols["t"][r, s] = t

    def _lane(self, j: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m to the nearest edge segment of junction ``j``, that segment's direction in degrees from north)."""
        seg = self.seg[j]  # (n, S, 4)
        ax, ay, bx, by = seg[..., 0], seg[..., 1], seg[..., 2], seg[..., 3]
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.clip(((x[:, None] - ax) * dx + (y[:, None] - ay) * dy) / L2, 0.0, 1.0)
        d = np.hypot(ax + u * dx - x[:, None], ay + u * dy - y[:, None])
        d = np.where(np.isnan(d), np.inf, d)
        k = np.argmin(d, axis=1)
        rows = np.arange(j.size)
        heading = np.degrees(np.arctan2(dx[rows, k], dy[rows, k])) % 360.0
        return d[rows, k], heading

    def judge(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """The reason each message is rejected for ("" where accepted)."""
        p = self.p
        why = np.full(msgs.size, "", object)
        kind = msgs["kind"]
        req = np.flatnonzero(kind == _REQUEST)
        if req.size:
            r, s = self._elected_tbl.index(msgs["dst"][req], msgs["src"][req])
            when = self._elected_tbl.cols["t"][r, s]
            why[req[~(msgs["recv"][req] - when <= p.max_age)]] = "unsolicited"
        pos = np.flatnonzero(np.isin(kind, _POSITIONS))
        if pos.size == 0:
            return why
        m = msgs[pos]
        j = m["dst"].astype(np.int64)
        x, y = m["x"], m["y"]
        r_light = np.hypot(x - self.jxy[j, 0], y - self.jxy[j, 1])
        dist, lane_dir = self._lane(j, x, y)
        off = ~np.isfinite(x) | ~np.isfinite(y) | ((dist > p.lane_tolerance) & (r_light > p.box))
        w = np.full(pos.size, "", object)
        w[off] = "off_lane"
        is_bsm = (m["kind"] == _BSM) & (m["value"] >= 0) & (m["value"] < 28800)
        head = m["value"] * 0.0125
        diff = np.abs((head - lane_dir + 180.0) % 360.0 - 180.0)
        # Either direction of travel along the segment: the edges of a junction run both ways.
        bad_head = is_bsm & (np.minimum(diff, 180.0 - diff) > p.heading_tolerance) & (r_light > p.box)
        w[(w == "") & bad_head] = "heading"
        H = self.hist.cols
        hr, hs = self.hist.index(j, m["src"])
        seen = H["seen"][hr, hs] > 0
        w[(w == "") & ~seen & (r_light < p.entry_distance)] = "appeared"
        speed = np.nan_to_num(m["speed"], nan=0.0)
        dt = m["stamp"] - H["t_last"][hr, hs]
        jump = np.hypot(x - H["x_last"][hr, hs], y - H["y_last"][hr, hs])
        with np.errstate(invalid="ignore", divide="ignore"):
            fast = (speed > p.max_speed) | (seen & (dt > 0) & (jump > p.max_speed * dt + p.lane_tolerance))
        w[(w == "") & fast] = "too_fast"
        span = m["stamp"] - H["t_ref"][hr, hs]
        with np.errstate(invalid="ignore", divide="ignore"):
            shown = np.hypot(x - H["x_ref"][hr, hs], y - H["y_ref"][hr, hs]) / span
            told = (H["v_sum"][hr, hs] + speed) / (H["v_n"][hr, hs] + 1)
        mismatch = seen & (span >= p.window) & (np.abs(shown - told) > p.speed_tolerance)
        w[(w == "") & mismatch] = "speed_mismatch"
        why[pos] = w
        ok = w == ""
        if ok.any():
            # In arrival order, later rows of a sender win (fancy assignment keeps the last).
            a, b = hr[ok], hs[ok]
            H["seen"][a, b] = 1.0
            H["t_last"][a, b], H["x_last"][a, b], H["y_last"][a, b] = m["stamp"][ok], x[ok], y[ok]
            reset = ~seen[ok] | (span[ok] >= p.window) | np.isnan(span[ok])
            ra, rb = a[reset], b[reset]
            H["t_ref"][ra, rb], H["x_ref"][ra, rb], H["y_ref"][ra, rb] = (
                m["stamp"][ok][reset],
                x[ok][reset],
                y[ok][reset],
            )
            H["v_sum"][ra, rb], H["v_n"][ra, rb] = 0.0, 0.0
            ka, kb = a[~reset], b[~reset]
            np.add.at(H["v_sum"], (ka, kb), speed[ok][~reset])
            np.add.at(H["v_n"], (ka, kb), 1.0)
        return why


class RateLimit:
    """A token bucket per (RSU, sender): ``rate`` messages/s on average, ``burst`` at once.

    A sender over its rate is ignored for ``ban`` seconds (reason ``rate``),
    and its connection to the RSU is closed (:meth:`to_close`), so a flood
    over TCP stops costing airtime until the sender connects again.
    """

    name = "ratelimit"

    def __init__(self, params: DefenceParams, n_junctions: int) -> None:
        self.p = params
        self.tbl = _Table(n_junctions, {"tokens": float(params.burst), "t": np.nan, "banned": -np.inf})
        self.close: list[np.ndarray] = []

    def judge(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """The reason each message is rejected for ("" where accepted)."""
        p = self.p
        why = np.full(msgs.size, "", object)
        if msgs.size == 0:
            return why
        T = self.tbl.cols
        r, s = self.tbl.index(msgs["dst"], msgs["src"])
        recv = msgs["recv"]
        order = np.lexsort((recv, s, r))
        pair = r[order] * self.tbl.width + s[order]
        first = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
        count = np.diff(np.r_[first, pair.size])
        # Most senders have one message in a batch: their buckets in one go; the others in order.
        one = order[first[count == 1]]
        if one.size:
            a, b, now = r[one], s[one], recv[one]
            last = T["t"][a, b]
            tok = np.where(
                np.isnan(last), T["tokens"][a, b], np.minimum(p.burst, T["tokens"][a, b] + (now - last) * p.rate)
            )
            banned = now < T["banned"][a, b]
            take = ~banned & (tok >= 1.0)
            over = ~banned & ~take
            T["t"][a[~banned], b[~banned]] = now[~banned]
            T["tokens"][a[~banned], b[~banned]] = np.where(take, tok - 1.0, tok)[~banned]
            T["banned"][a[over], b[over]] = now[over] + p.ban
            why[one[banned | over]] = "rate"
            self._close(msgs["conn"][one[over]])
        for g in np.flatnonzero(count > 1).tolist():
            for k in order[first[g] : first[g] + count[g]].tolist():  # a bucket is sequential
                a, b, now = r[k], s[k], float(recv[k])
                if now < T["banned"][a, b]:
                    why[k] = "rate"
                    continue
                last = T["t"][a, b]
                tok = T["tokens"][a, b] if np.isnan(last) else min(p.burst, T["tokens"][a, b] + (now - last) * p.rate)
                T["t"][a, b] = now
                if tok >= 1.0:
                    T["tokens"][a, b] = tok - 1.0
                else:
                    T["tokens"][a, b] = tok
                    T["banned"][a, b] = now + p.ban
                    why[k] = "rate"
                    self._close(msgs["conn"][[k]])
        return why

    def _close(self, conn: np.ndarray) -> None:
        conn = conn[conn >= 0]
        if conn.size:
            self.close.append(conn.astype(np.int64))

    def to_close(self) -> np.ndarray:
        """Connections of senders banned since the last call (the RSU closes them)."""
        out = np.concatenate(self.close) if self.close else np.zeros(0, np.int64)
        self.close = []
        return np.unique(out)


#: The defences by name (``--defence auth,plausibility,ratelimit``).
DEFENCES: Registry = Registry("defence", error=ConfigError, plugins=False)
DEFENCES.register("auth", Auth, help="IEEE 1609.2-style signatures, generation time and replay checks")
DEFENCES.register(
    "plausibility", Plausibility, help="position on a lane, heading, entry, speed and trajectory, requests"
)
DEFENCES.register("ratelimit", RateLimit, help="a token bucket per sender at each RSU")
