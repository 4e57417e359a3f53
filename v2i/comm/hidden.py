"""Hidden-terminal frame rates of the links to and from the RSUs, looked up per link.

:meth:`~v2i.comm.statistical.Statistical80211p._hidden_tables` defines, per
position update, the rates ``lambda(s -> j)`` and ``lambda(j -> r)`` for an
RSU ``j`` through two sparse products (``C A`` and ``Q A_c``). Written out as
dense ``nodes x RSUs`` tables they cost ``O(pairs x RSUs)`` time and
``O(nodes x RSUs)`` memory per update (300 MB on a 50 x 50 grid), while a
run reads only the entries of the links it draws. :class:`HiddenTables`
keeps the symmetric neighbour lists (CSR, columns ascending) and computes an
entry when it is asked for: the product's sum over the common neighbours of
the two ends, in ascending neighbour order, which is the order (and so the
floating-point result) of scipy's CSR product, since the missing terms are
exact zeros.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _csr(n, i, j, q, c, same):  # pragma: no cover - compiled
    """Symmetric CSR (diagonal 1, columns ascending) of the pair values ``q`` and ``c`` (``same``: ``c`` is ``q``).

    Without a sort: the entries are first grouped by column (in any order
    within a column), then handed to their rows column by column, so each
    row receives its columns in ascending order.
    """
    cnt = np.ones(n + 1, np.int64)
    cnt[n] = 0
    for p in range(i.size):
        cnt[i[p]] += 1
        cnt[j[p]] += 1
    ptr = np.zeros(n + 1, np.int64)
    for r in range(n):
        ptr[r + 1] = ptr[r] + cnt[r]
    # The off-diagonal entries grouped by column (the matrix is symmetric: the same counts as the rows),
    # as pair numbers: + p + 1 for the entry (i, j) in column j, - p - 1 for (j, i) in column i.
    fill = ptr[:n].copy()
    by_col = np.empty(ptr[n], np.int64)
    for p in range(i.size):
        by_col[fill[j[p]]] = p + 1
        fill[j[p]] += 1
        by_col[fill[i[p]]] = -p - 1
        fill[i[p]] += 1
    col = np.empty(ptr[n], np.int64)
    qv = np.empty(ptr[n])
    cv = qv if same else np.empty(ptr[n])
    out = ptr[:n].copy()
    for b in range(n):
        # Column b: the diagonal of row b, then the rows that hold b.
        x = out[b]
        col[x] = b
        qv[x] = 1.0
        cv[x] = 1.0
        out[b] = x + 1
        for y in range(ptr[b], fill[b]):
            e = by_col[y]
            p = e - 1 if e > 0 else -e - 1
            a = i[p] if e > 0 else j[p]
            x = out[a]
            col[x] = b
            qv[x] = q[p]
            if not same:
                cv[x] = c[p]
            out[a] = x + 1
    return ptr, col, qv, cv


@njit(cache=True)
def _row_sums(n_rsu, ptr, col, qv, rate):  # pragma: no cover - compiled
    """``sum_k A[k, j]`` per RSU ``j`` and ``(Q rate)[r]`` per node, in ascending ``k``."""
    n = ptr.size - 1
    a_sum = np.zeros(n_rsu)
    for jj in range(n_rsu):
        acc = 0.0
        for x in range(ptr[jj], ptr[jj + 1]):
            k = col[x]
            acc += rate[k] if k == jj else rate[k] * qv[x]
        a_sum[jj] = acc
    q_rate = np.zeros(n)
    for r in range(n):
        acc = 0.0
        for x in range(ptr[r], ptr[r + 1]):
            acc += qv[x] * rate[col[x]]
        q_rate[r] = acc
    return a_sum, q_rate


@njit(cache=True)
def _entry(ptr, col, left, right, base, a, jj, rate):  # pragma: no cover - compiled
    """``max(base - sum_k left[a, k] A[k, jj], 0)`` with ``A[k, jj] = rate_k right(k, jj)``, in ascending ``k``."""
    x, xe = ptr[a], ptr[a + 1]
    y, ye = ptr[jj], ptr[jj + 1]
    acc = 0.0
    while x < xe and y < ye:
        ka, kb = col[x], col[y]
        if ka < kb:
            x += 1
        elif kb < ka:
            y += 1
        else:
            av = rate[ka] if ka == jj else rate[ka] * right[y]
            acc += left[x] * av
            x += 1
            y += 1
    v = base - acc
    return v if v > 0.0 else 0.0


@njit(cache=True)
def _lookup(ptr, col, left, right, base, s, jr, rate, outgoing):  # pragma: no cover - compiled
    """``max(base[.] - sum_k left[s, k] A[k, j], 0)`` for each link, ``A[k, j] = rate_k right(k, j)``.

    ``outgoing`` False: ``lambda(s -> j)``, ``base`` indexed by the RSU; True:
    ``lambda(j -> r)`` with ``s`` the receiver row, ``base`` indexed by it.
    """
    out = np.empty(s.size)
    for p in range(s.size):
        a, jj = s[p], jr[p]
        out[p] = _entry(ptr, col, left, right, base[a] if outgoing else base[jj], a, jj, rate)
    return out


@njit(cache=True)
def _rsu_end(s, r, n_rsu):  # pragma: no cover - compiled
    """The RSU end of link ``s -> r`` whose table :func:`_link_rates` reads (-1 between vehicles)."""
    if r < n_rsu:
        return r
    if s < n_rsu:
        return s
    return -1


@njit(cache=True)
def _link_rates(ptr, col, q, c, a_sum, q_rate, rate, n_rsu, s_idx, r_idx, load, own, mark):  # pragma: no cover
    """Hidden-terminal rate of each link: :func:`_entry` where an RSU is at one end, else the load difference.

    Between vehicles: ``max(load[r] - load[s] - own[s], 0)``; to an RSU
    ``r``: ``lambda(s -> r)``; from an RSU ``s`` to a vehicle: ``lambda(s -> r)``
    of the outgoing table. ``mark`` (one entry per node, -1) holds the
    position in its row of each neighbour of the RSU at hand, so the common
    neighbours are found by one pass over the other end's row instead of a
    merge of the two rows: the same terms, added in the same (ascending)
    order. It is left as it came (-1 everywhere).
    """
    out = np.empty(s_idx.size)
    cur = -1  # the RSU whose row is in mark
    for p in range(s_idx.size):
        s, r = s_idx[p], r_idx[p]
        if r < n_rsu:
            jj, a, left, right, base = r, s, c, q, a_sum[r]
        elif s < n_rsu:
            jj, a, left, right, base = s, r, q, c, q_rate[r]
        else:
            v = load[r] - load[s] - own[s]
            out[p] = v if v > 0.0 else 0.0
            continue
        if jj != cur:
            # Marking the RSU's row pays only for a run of links at the same RSU (the beacons' candidates):
            # a lone link is a merge of the two rows (_entry: the same terms in the same order).
            run = 1
            while run < 4 and p + run < s_idx.size and _rsu_end(s_idx[p + run], r_idx[p + run], n_rsu) == jj:
                run += 1
            if run < 4:
                out[p] = _entry(ptr, col, left, right, base, a, jj, rate)
                continue
            if cur >= 0:
                for y in range(ptr[cur], ptr[cur + 1]):
                    mark[col[y]] = -1
            for y in range(ptr[jj], ptr[jj + 1]):
                mark[col[y]] = y
            cur = jj
        acc = 0.0
        for x in range(ptr[a], ptr[a + 1]):
            ka = col[x]
            y = mark[ka]
            if y >= 0:
                av = rate[ka] if ka == jj else rate[ka] * right[y]
                acc += left[x] * av
        v = base - acc
        out[p] = v if v > 0.0 else 0.0
    if cur >= 0:
        for y in range(ptr[cur], ptr[cur + 1]):
            mark[col[y]] = -1
    return out


class HiddenTables:
    """The hidden-terminal rates of one position update, for links with an RSU at one end.

    Parameters
    ----------
    n, n_rsu : int
        Nodes in the table, and RSUs (the first ``n_rsu`` rows).
    i, j : int arrays
        Node rows of the pairs within the hidden-terminal range, each pair once.
    q, c : float arrays
        Per pair, the probability that a frame of one reaches (``q``) or is
        sensed by (``c``) the other.
    rate : float array
        frames/s offered by each node.
    """

    def __init__(self, n: int, n_rsu: int, i, j, q, c, rate) -> None:
        i = np.ascontiguousarray(i, np.int64)
        j = np.ascontiguousarray(j, np.int64)
        q = np.ascontiguousarray(q, float)
        c = q if c is q else np.ascontiguousarray(c, float)
        self.rate = np.ascontiguousarray(rate, float)
        self.ptr, self.col, self.q, self.c = _csr(n, i, j, q, c, c is q)
        self.a_sum, self.q_rate = _row_sums(n_rsu, self.ptr, self.col, self.q, self.rate)
        self._mark = np.full(n, -1, np.int64)  # scratch of _link_rates

    def to_rsu(self, s_idx: np.ndarray, rsu_idx: np.ndarray) -> np.ndarray:
        """frames/s hidden from sender ``s`` at RSU ``j``: ``sum_k A[k, j] - (C A)[s, j]``, at least 0."""
        s = np.ascontiguousarray(s_idx, np.int64)
        jr = np.ascontiguousarray(rsu_idx, np.int64)
        return _lookup(self.ptr, self.col, self.c, self.q, self.a_sum, s, jr, self.rate, False)

    def from_rsu(self, rsu_idx: np.ndarray, r_idx: np.ndarray) -> np.ndarray:
        """frames/s hidden from RSU ``j`` at receiver ``r``: ``(Q rate)[r] - (Q A_c)[r, j]``, at least 0."""
        r = np.ascontiguousarray(r_idx, np.int64)
        jr = np.ascontiguousarray(rsu_idx, np.int64)
        return _lookup(self.ptr, self.col, self.q, self.c, self.q_rate, r, jr, self.rate, True)

    def link_rates(self, n_rsu: int, s_idx, r_idx, load, own) -> np.ndarray:
        """frames/s hidden at ``r`` from ``s`` for each link, in one compiled loop.

        :meth:`to_rsu` for a link to an RSU, :meth:`from_rsu` for one from
        an RSU to a vehicle, and ``max(load[r] - load[s] - own[s], 0)``
        between vehicles (``load``: frames/s heard around each node,
        ``own``: its own rate).
        """
        return _link_rates(
            self.ptr,
            self.col,
            self.q,
            self.c,
            self.a_sum,
            self.q_rate,
            self.rate,
            n_rsu,
            np.ascontiguousarray(s_idx, np.int64),
            np.ascontiguousarray(r_idx, np.int64),
            load,
            own,
            self._mark,
        )
