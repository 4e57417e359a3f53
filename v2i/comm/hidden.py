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

from v2i.sortedsearch import lower_bound


@njit(cache=True)
def _csr(n, n_rsu, i, j, q, c, same, rate, scale):  # pragma: no cover - compiled
    """CSR (diagonal 1, columns ascending) of the pair values ``q`` and ``c`` (``same``: ``c`` is ``q``).

    ``scale`` (empty, or one factor per pair): the values are ``q * scale``
    (and ``c * scale``), the product taken here.

    An RSU's row holds every column, another row only the columns of the
    nodes that offer frames (``rate > 0``): every sum is of terms ``x(., k)
    rate_k`` over the columns ``k``, where a node offering no frames adds
    an exact zero (the terms are products of non-negative numbers), so
    leaving it out changes no sum, and the RSUs' rows keep the places of
    the entries kept for the later lookups (``memo``). Without a sort: the entries are first grouped
    by column (in any order within a column), then handed to their rows
    column by column, so each row receives its columns in ascending order.
    The row sums are added as the entries arrive, so in ascending column
    order: ``sum_k A[k, j]`` per RSU ``j`` (``A[k, j] = rate_k q(k, j)``,
    ``rate_j`` on the diagonal) and ``(Q rate)[r]`` per node.
    """
    # 1 where a node's column is kept in every row (it offers frames), and where its row keeps every
    # column (an RSU); the entries are counted and placed by these, without a branch (half the nodes
    # offer frames: a branch on it is mispredicted half the time).
    act = np.empty(n, np.int64)
    full = np.empty(n, np.int64)
    for b in range(n):
        act[b] = 1 if rate[b] > 0.0 else 0
        full[b] = 1 if b < n_rsu else 0
    cnt = np.zeros(n + 1, np.int64)  # entries per row
    ccnt = np.zeros(n + 1, np.int64)  # off-diagonal entries per column
    for b in range(n):
        cnt[b] += act[b] | full[b]
    for p in range(i.size):
        a, b = i[p], j[p]
        ab = full[a] | act[b]  # row a, column b
        ba = full[b] | act[a]  # row b, column a
        cnt[a] += ab
        ccnt[b] += ab
        cnt[b] += ba
        ccnt[a] += ba
    ptr = np.zeros(n + 1, np.int64)
    cptr = np.zeros(n + 1, np.int64)
    for r in range(n):
        ptr[r + 1] = ptr[r] + cnt[r]
        cptr[r + 1] = cptr[r] + ccnt[r]
    # The off-diagonal entries grouped by column, each as the row that holds it and its values: (i, j)
    # in column j, (j, i) in column i; an entry left out is written to a spare last place.
    fill = cptr[:n].copy()
    m = cptr[n]
    g_row = np.empty(m + 1, np.int64)
    g_q = np.empty(m + 1)
    g_c = g_q if same else np.empty(m + 1)
    scaled = scale.size > 0
    for p in range(i.size):
        qp = q[p] * scale[p] if scaled else q[p]
        cp = c[p] * scale[p] if scaled else c[p]
        for end in range(2):  # (i, j) in column j, then (j, i) in column i
            a, b = (i[p], j[p]) if end == 0 else (j[p], i[p])
            keep = full[a] | act[b]
            f = fill[b]
            y = f * keep + m * (1 - keep)
            g_row[y] = a
            g_q[y] = qp
            if not same:
                g_c[y] = cp
            fill[b] = f + keep
    m = ptr[n]
    col = np.empty(m, np.int64)
    qv = np.empty(m)
    cv = qv if same else np.empty(m)
    a_sum = np.zeros(n_rsu)
    q_rate = np.zeros(n)
    out = ptr[:n].copy()
    for b in range(n):
        # Column b: the diagonal of row b, then the rows that hold b.
        rb = rate[b]
        if act[b] | full[b]:
            x = out[b]
            col[x] = b
            qv[x] = 1.0
            cv[x] = 1.0
            out[b] = x + 1
            q_rate[b] += 1.0 * rb
            if b < n_rsu:
                a_sum[b] += rb
        for y in range(cptr[b], fill[b]):
            a = g_row[y]
            x = out[a]
            col[x] = b
            qp = g_q[y]
            qv[x] = qp
            if not same:
                cv[x] = g_c[y]
            out[a] = x + 1
            q_rate[a] += qp * rb
            if a < n_rsu:
                a_sum[a] += rb * qp
    return ptr, col, qv, cv, a_sum, q_rate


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
def _slot(ptr, col, jj, a):  # pragma: no cover - compiled
    """The position of column ``a`` in row ``jj`` (columns ascending), -1 if the row does not hold it."""
    lo, hi = ptr[jj], ptr[jj + 1]
    x = lo + lower_bound(col[lo:hi], a)
    return x if x < hi and col[x] == a else -1


@njit(cache=True)
def _link_rates(
    ptr, col, q, c, a_sum, q_rate, rate, n_rsu, s_idx, r_idx, load, own, mark, head, memo
):  # pragma: no cover
    """Hidden-terminal rate of each link: :func:`_entry` where an RSU is at one end, else the load difference.

    Between vehicles: ``max(load[r] - load[s] - own[s], 0)``; to an RSU
    ``r``: ``lambda(s -> r)``; from an RSU ``s`` to a vehicle: ``lambda(s -> r)``
    of the outgoing table. The links are taken RSU by RSU (each entry is a
    sum of its own, so the order in which the links are computed changes
    nothing): for an RSU with two links or more, ``mark`` (one entry per
    node, -1) holds the position in its row of each neighbour of the RSU, so
    the common neighbours of each link are found by one pass over the other
    end's row instead of a merge of the two rows, the same terms added in the
    same (ascending) order; a lone link is a merge (:func:`_entry`). ``head``
    (one entry per RSU, -1) chains each RSU's links. Both scratch arrays are
    left as they came (-1 everywhere).

    ``memo`` (2, entries of the RSU rows; nan: not computed yet) keeps each
    entry once computed, at the position of the other end in the RSU's row
    (row 0: links to the RSU, row 1: from it), for the later calls of the
    same position update: the candidates of the beacons and the frames of
    each instant ask for many of the same entries.
    """
    n = s_idx.size
    out = np.empty(n)
    nxt = np.empty(n, np.int64)  # the next link at the same RSU (-1: the last)
    rsus = np.empty(n, np.int64)  # the RSUs with links
    n_rsus = 0
    for p in range(n - 1, -1, -1):  # backwards, so that each RSU's chain runs forwards
        s, r = s_idx[p], r_idx[p]
        if r < n_rsu:
            jj = r
        elif s < n_rsu:
            jj = s
        else:
            v = load[r] - load[s] - own[s]
            out[p] = v if v > 0.0 else 0.0
            continue
        if head[jj] < 0:
            rsus[n_rsus] = jj
            n_rsus += 1
        nxt[p] = head[jj]
        head[jj] = p
    for g in range(n_rsus):
        jj = rsus[g]
        first = head[jj]
        head[jj] = -1
        if nxt[first] < 0:  # a lone link: its memo, or a merge of the two rows
            s, r = s_idx[first], r_idx[first]
            to = r < n_rsu
            a = s if to else r
            y = _slot(ptr, col, jj, a)
            k = 0 if to else 1
            if y >= 0 and memo[k, y] == memo[k, y]:
                out[first] = memo[k, y]
                continue
            if to:
                v = _entry(ptr, col, c, q, a_sum[r], s, jj, rate)
            else:
                v = _entry(ptr, col, q, c, q_rate[r], r, jj, rate)
            out[first] = v
            if y >= 0:
                memo[k, y] = v
            continue
        for y in range(ptr[jj], ptr[jj + 1]):
            mark[col[y]] = y
        p = first
        while p >= 0:
            s, r = s_idx[p], r_idx[p]
            if r < n_rsu:
                a, left, right, base, k = s, c, q, a_sum[r], 0
            else:
                a, left, right, base, k = r, q, c, q_rate[r], 1
            ya = mark[a]
            if ya >= 0 and memo[k, ya] == memo[k, ya]:
                out[p] = memo[k, ya]
                p = nxt[p]
                continue
            acc = 0.0
            for x in range(ptr[a], ptr[a + 1]):
                ka = col[x]
                y = mark[ka]
                if y >= 0:
                    av = rate[ka] if ka == jj else rate[ka] * right[y]
                    acc += left[x] * av
            v = base - acc
            v = v if v > 0.0 else 0.0
            out[p] = v
            if ya >= 0:
                memo[k, ya] = v
            p = nxt[p]
        for y in range(ptr[jj], ptr[jj + 1]):
            mark[col[y]] = -1
    return out


@njit(cache=True)
def _link_terms(
    xy, s_idx, r_idx, airtime, window, ptr, col, q, c, a_sum, q_rate, rate, n_rsu, load, own, mark, head, memo, work
):  # noqa: PLR0913  # pragma: no cover
    """Per link, into the rows of ``work`` (4, n): ``xy[s] - xy[r]`` (m) in 0 and 1, ``-lambda window airtime`` in 3.

    ``lambda`` is the hidden-terminal rate of :func:`_link_rates`, the
    exponent that of the overlap ``1 - exp(-lambda window airtime)``, in
    that order of operations.
    """
    n = s_idx.size
    for x in range(n):
        s, r = s_idx[x], r_idx[x]
        work[0, x] = xy[s, 0] - xy[r, 0]
        work[1, x] = xy[s, 1] - xy[r, 1]
    lam = _link_rates(ptr, col, q, c, a_sum, q_rate, rate, n_rsu, s_idx, r_idx, load, own, mark, head, memo)
    for x in range(n):
        work[3, x] = -lam[x] * window * airtime[x]


def link_terms(tables, xy, n_rsu, s_idx, r_idx, airtime, window, load, own, work=None):
    """What a batch of unicast links needs from the positions and the MAC state, in one compiled call.

    Parameters
    ----------
    tables : HiddenTables or None
        This position update's tables; None: every link takes the load
        difference (:meth:`HiddenTables.link_rates`).
    xy : (n, 2) float array
        m, node positions.
    n_rsu : int
        RSUs (the first rows).
    s_idx, r_idx : int64 arrays
        Sender and receiver rows.
    airtime : float array
        s, each frame's airtime.
    window : float
        The vulnerable window, in airtimes.
    load, own : float arrays
        frames/s heard around each node, and its own.
    work : (4, links) float array, optional
        Where to write them (rows 0, 1 and 3; row 2 is left as it is).

    Returns
    -------
    dx, dy, exponent : float arrays
        ``xy[s] - xy[r]`` (m) per coordinate, and ``-lambda window airtime``
        with ``lambda`` (frames/s) of :meth:`HiddenTables.link_rates`
        (rows 0, 1 and 3 of ``work``).
    """
    h = tables if tables is not None else _no_tables()
    if work is None:
        work = np.empty((4, s_idx.size))
    _link_terms(
        xy, s_idx, r_idx, airtime, float(window), h.ptr, h.col, h.q, h.c, h.a_sum, h.q_rate, h.rate,
        n_rsu if tables is not None else 0, load, own, h._mark, h._head, h._memo, work,
    )  # fmt: skip
    return work[0], work[1], work[3]


_NO_TABLES = []
_NO_SCALE = np.zeros(0)


def _no_tables() -> HiddenTables:
    """Tables of no node, for links that all take the load difference (built once, on first use)."""
    if not _NO_TABLES:
        none = np.zeros(0, np.int64)
        _NO_TABLES.append(HiddenTables(0, 0, none, none, np.zeros(0), np.zeros(0), np.zeros(0)))
    return _NO_TABLES[0]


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
    scale : float array, optional
        A factor per pair: the values are ``q * scale`` and ``c * scale``
        (the product of the reception probability's two factors, taken
        while the table fills).
    """

    def __init__(self, n: int, n_rsu: int, i, j, q, c, rate, scale=None) -> None:
        i = np.ascontiguousarray(i, np.int64)
        j = np.ascontiguousarray(j, np.int64)
        q = np.ascontiguousarray(q, float)
        c = q if c is q else np.ascontiguousarray(c, float)
        scale = _NO_SCALE if scale is None else np.ascontiguousarray(scale, float)
        self.rate = np.ascontiguousarray(rate, float)
        self.ptr, self.col, self.q, self.c, self.a_sum, self.q_rate = _csr(
            n, n_rsu, i, j, q, c, c is q, self.rate, scale
        )
        self._mark = np.full(n, -1, np.int64)  # scratch of _link_rates
        self._head = np.full(n_rsu, -1, np.int64)  # scratch of _link_rates
        self._memo = np.full((2, self.ptr[n_rsu]), np.nan)  # the entries computed so far (_link_rates)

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
            self._head,
            self._memo,
        )
