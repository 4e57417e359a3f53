"""TCP connection table shared by the comm models (struct of arrays).

A connection id is its row. ``state`` is one of :data:`OPENING`,
:data:`OPEN`, :data:`CLOSED`.
"""

from __future__ import annotations

import numpy as np

OPENING, OPEN, CLOSED = 0, 1, 2


class ConnectionTable:
    """Growable arrays of (src, dst, state, opened_at) per connection."""

    def __init__(self, capacity: int = 1024) -> None:
        self.n = 0
        self.src = np.zeros(capacity, np.int64)
        self.dst = np.zeros(capacity, np.int64)
        self.state = np.zeros(capacity, np.int8)
        self.opened_at = np.zeros(capacity)

    def add(self, src: np.ndarray, dst: np.ndarray, t: float) -> np.ndarray:
        """Append connections ``src[i] -> dst[i]`` opened at ``t`` (s); return their ids (int64).

        The arrays grow (doubling) when full; a new connection is :data:`OPENING`.
        """
        k = int(np.size(src))
        if self.n + k > self.src.size:
            cap = max(2 * self.src.size, self.n + k)
            for name in ("src", "dst", "state", "opened_at"):
                old = getattr(self, name)
                new = np.zeros(cap, old.dtype)
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        a, b = self.n, self.n + k
        self.src[a:b] = src
        self.dst[a:b] = dst
        self.state[a:b] = OPENING
        self.opened_at[a:b] = t
        self.n = b
        return np.arange(a, b, dtype=np.int64)

    def valid(self, conn: np.ndarray) -> np.ndarray:
        """Mask of ids that name a connection at all."""
        conn = np.asarray(conn, np.int64)
        return (conn >= 0) & (conn < self.n)

    def peer(self, conn: np.ndarray, src: np.ndarray) -> np.ndarray:
        """The other end of each connection as seen from ``src``."""
        return np.where(self.src[conn] == src, self.dst[conn], self.src[conn])
