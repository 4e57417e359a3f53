"""Application rows waiting for their hand-over time (see :mod:`v2i.comm.base`).

A batch given at ``t`` may hold rows whose ``sent`` is later than ``t``; the
columnar models (ideal, statistical) keep those here and take them, as
batches with a hand-over time per row, when the model's clock reaches them.
"""

from __future__ import annotations

import math

import numpy as np

from .base import handover_times

#: Operations a row can wait for.
BROADCAST, UNICAST, SEND = 0, 1, 2


def split(msgs: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Split a batch given at ``t`` (s) by hand-over time.

    Returns
    -------
    now : ndarray
        Rows handed over at ``t`` (``sent <= t`` or nan; a nan ``sent`` is set to ``t``).
    later, later_tau : ndarray
        Rows handed over after ``t`` and their hand-over times (s).
    invalid : int
        Rows with an infinite ``sent`` (dropped by the caller).
    """
    tau = handover_times(msgs, t)
    nan = np.isnan(msgs["sent"])
    if nan.any():
        msgs = msgs.copy()
        msgs["sent"][nan] = t
    later = tau > t
    if not later.any():
        return msgs, msgs[:0], np.zeros(0), 0
    finite = np.isfinite(tau)
    keep = later & finite
    return msgs[~later], msgs[keep], tau[keep], int((~finite).sum())


class PendingRows:
    """Rows queued until their hand-over time, per operation, in arrival order."""

    def __init__(self) -> None:
        self._parts: list[tuple[int, np.ndarray, np.ndarray]] = []
        #: s, earliest hand-over time waiting (inf: none): lets callers skip :meth:`take`.
        self.min_tau = math.inf

    def __len__(self) -> int:
        return sum(p[1].size for p in self._parts)

    def add(self, op: int, msgs: np.ndarray, tau: np.ndarray) -> None:
        if msgs.size:
            self._parts.append((op, msgs, np.asarray(tau, float)))
            self.min_tau = min(self.min_tau, float(tau.min()))

    def take(self, until: float) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The rows due by ``until`` (s) as ``(op, rows, hand-over times)``, each sorted by time.

        The sort is stable, so rows due at the same instant keep their call
        and row order; that is the order TCP numbers them in.
        """
        if self.min_tau > until:
            return []
        due: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        rest = []
        for op, m, tau in self._parts:
            now = tau <= until
            if now.all():
                due.setdefault(op, []).append((m, tau))
            elif now.any():
                due.setdefault(op, []).append((m[now], tau[now]))
                rest.append((op, m[~now], tau[~now]))
            else:
                rest.append((op, m, tau))
        self._parts = rest
        self.min_tau = min((float(p[2].min()) for p in rest), default=math.inf)
        out = []
        for op in sorted(due):
            parts = due[op]
            m = parts[0][0] if len(parts) == 1 else np.concatenate([p[0] for p in parts])
            tau = parts[0][1] if len(parts) == 1 else np.concatenate([p[1] for p in parts])
            if tau.size > 1 and (np.diff(tau) < 0).any():
                order = np.argsort(tau, kind="stable")
                m, tau = m[order], tau[order]
            out.append((op, m, tau))
        return out

