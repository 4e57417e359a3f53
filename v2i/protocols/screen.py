"""The RSU's check of what it receives: malformed messages are rejected before they reach its map.

A message addressed to an RSU (``0 <= dst < VEHICLE_BASE``) is rejected, and
counted by reason, when

``wrong_type``
    its ``kind`` is none of :class:`v2i.types.Kind`;
``non_finite``
    it carries a position or a time (a report, a request, a BSM) that is NaN
    or infinite;
``oversize``
    its payload is negative or larger than :data:`MAX_PAYLOAD_BYTES` (or
    than the run's own message size, if that is larger);
``unknown_conn``
    it is a TCP message (a report or a request) whose connection id is not a
    connection established from its sender to this RSU.

Broadcasts of other RSUs heard by an RSU (beacons) are not the RSU's to
read and pass untouched. The check runs on every message, injected
(:mod:`v2i.faults`) or not; a run whose messages are all well formed
rejects nothing, so its results are unchanged (docs/faults.md).
"""

from __future__ import annotations

import numpy as np

from ..types import VEHICLE_BASE, Event, Kind

#: Reasons of rejection, in the order they are tested.
REASONS = ("wrong_type", "non_finite", "oversize", "unknown_conn")
#: B, largest payload an RSU accepts: the largest MSDU of an 802.11 frame (IEEE 802.11-2016, 9.2.4.7).
MAX_PAYLOAD_BYTES = 2304


def _table(kinds) -> np.ndarray:
    """Membership of every int8 ``kind`` in ``kinds``, indexed by ``kind + 128``.

    A lookup per message, where ``np.isin`` sorts its inputs at each call (tens of us for the
    few rows of one delivery).
    """
    t = np.zeros(256, bool)
    t[np.asarray(kinds, np.int64) + 128] = True
    return t


_KINDS = _table(sorted(int(k) for k in Kind))
_POSITIONED = _table([int(Kind.REPORT), int(Kind.REQUEST), int(Kind.BSM)])
_TCP = _table([int(Kind.REPORT), int(Kind.REQUEST)])
_ESTABLISHED = int(Event.ESTABLISHED)


def to_rsus(msgs: np.ndarray) -> np.ndarray:
    """Indices of the rows of ``msgs`` addressed to RSUs."""
    dst = msgs["dst"]
    return ((dst >= 0) & (dst < VEHICLE_BASE)).nonzero()[0]


class Screen:
    """The check of the messages reaching the RSUs of one run, with its counts.

    Parameters
    ----------
    limit : int
        B, largest payload accepted (default :data:`MAX_PAYLOAD_BYTES`).

    Attributes
    ----------
    rejected : dict
        Reason (:data:`REASONS`) -> messages rejected for it.
    """

    def __init__(self, limit: int = MAX_PAYLOAD_BYTES) -> None:
        self.limit = int(limit)
        self.rejected: dict[str, int] = dict.fromkeys(REASONS, 0)
        # Connection id -> (vehicle node, RSU node) once established (-1: unknown).
        self._peer = np.full((0, 2), -1, np.int64)
        self._counts = np.zeros(len(REASONS), np.int64)  # rejections by reason, for the compiled check

    def learn(self, events: np.ndarray) -> None:
        """Remember the connections established to RSUs (``events``: :data:`v2i.types.EVENT_DTYPE` rows)."""
        if events.size == 0:
            return
        dst = events["dst"]
        est = (events["event"] == _ESTABLISHED) & (dst >= 0) & (dst < VEHICLE_BASE)
        if not est.any():
            return
        est = events[est]
        top = int(est["conn"].max()) + 1
        if top > self._peer.shape[0]:
            grown = np.full((max(top, 2 * self._peer.shape[0]), 2), -1, np.int64)
            grown[: self._peer.shape[0]] = self._peer
            self._peer = grown
        self._peer[est["conn"], 0] = est["src"]
        self._peer[est["conn"], 1] = est["dst"]

    def keep(self, msgs: np.ndarray) -> np.ndarray:
        """Boolean mask of the rows of ``msgs`` to read (False: a malformed message to an RSU, counted)."""
        ok = np.ones(msgs.size, bool)
        if msgs.size:
            rows = to_rsus(msgs)
            good = self.accepted(msgs, rows)
            if good.size < rows.size:
                ok[rows] = False
                ok[good] = True
        return ok

    def accepted(self, msgs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Of the rows ``rows`` (indices into ``msgs``, increasing) of messages to RSUs, those to read.

        The others are malformed, and counted (:attr:`rejected`).
        """
        if rows.size == 0:
            return rows
        # Only the rows to RSUs are looked at, one field at a time (a copy of whole rows costs more).
        kind = msgs["kind"][rows].astype(np.intp) + 128  # int8 kinds, as indices of the membership tables
        size = msgs["size"][rows]
        src, dst, conn = msgs["src"][rows], msgs["dst"][rows], msgs["conn"][rows]
        finite = np.isfinite(msgs["x"][rows]) & np.isfinite(msgs["y"][rows]) & np.isfinite(msgs["stamp"][rows])
        known = (conn >= 0) & (conn < self._peer.shape[0])
        if self._peer.shape[0]:
            c = np.where(known, conn, 0)
            known &= (self._peer[c, 0] == src) & (self._peer[c, 1] == dst)
        bad = {
            "wrong_type": ~_KINDS[kind],
            "non_finite": _POSITIONED[kind] & ~finite,
            "oversize": (size < 0) | (size > self.limit),
            "unknown_conn": _TCP[kind] & ~known,
        }
        good = ~(bad["wrong_type"] | bad["non_finite"] | bad["oversize"] | bad["unknown_conn"])
        if good.all():
            return rows
        good = np.ones(rows.size, bool)
        for reason in REASONS:  # each message counted once, under the first reason it breaks
            hit = bad[reason] & good
            n = int(hit.sum())
            if n:
                self.rejected[reason] += n
                good &= ~hit
        return rows[good]

    def count_rejected(self) -> None:
        """Add what the compiled check counted (its ``_counts``, by reason) to :attr:`rejected`, and reset it."""
        counts = self._counts
        if counts.any():
            for reason, n in zip(REASONS, counts.tolist()):
                self.rejected[reason] += n
            counts[:] = 0

    def screened(self, kernel, msgs: np.ndarray) -> np.ndarray:
        """``accepted(msgs, to_rsus(msgs))`` in one compiled loop (``kernel``: :func:`v2i.protocols.paper.compiled.screened`)."""
        rows = kernel(msgs, self._peer, self.limit, _KINDS, _POSITIONED, _TCP, VEHICLE_BASE, self._counts)
        self.count_rejected()
        return rows

    def counts(self) -> dict[str, int]:
        """``malformed_rejected.REASON`` -> count, for the reasons that occurred."""
        return {f"malformed_rejected.{r}": n for r, n in self.rejected.items() if n}


def screen_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The check's membership tables by ``kind + 128`` (kinds an RSU reads, positioned kinds, TCP kinds), for compiled loops."""
    return _KINDS, _POSITIONED, _TCP


__all__ = ["MAX_PAYLOAD_BYTES", "REASONS", "Screen", "screen_tables", "to_rsus"]
