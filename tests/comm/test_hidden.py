"""The per-link hidden-terminal rates equal the dense sparse-product tables, bit for bit."""

import numpy as np
import pytest
from scipy import sparse

from v2i.comm.hidden import HiddenTables, _csr
from v2i.comm.statistical import pairs_within


def dense_tables(n, n_rsu, i, j, q, c, rate):
    """The products of the statistical model's docstring, with scipy's CSR product."""
    diag = np.arange(n)

    def sym(v):
        return sparse.csr_matrix(
            (np.concatenate([v, v, np.ones(n)]), (np.concatenate([i, j, diag]), np.concatenate([j, i, diag]))),
            shape=(n, n),
        )

    def to_rsu(v):
        a = np.zeros((n, n_rsu))
        for lo, hi in ((i, j), (j, i)):
            near = hi < n_rsu
            a[lo[near], hi[near]] = rate[lo[near]] * v[near]
        a[np.arange(n_rsu), np.arange(n_rsu)] = rate[:n_rsu]
        return a

    Q, A = sym(q), to_rsu(q)
    C = Q if c is q else sym(c)
    A_c = A if c is q else to_rsu(c)
    hid_in = np.maximum(A.sum(axis=0)[None, :] - C @ A, 0.0)
    hid_out = np.maximum((Q @ rate)[:, None] - Q @ A_c, 0.0)
    return hid_in, hid_out


def dense_link_rates(hid_in, hid_out, n_rsu, s_idx, r_idx, load, own):
    """What ``HiddenTables.link_rates`` gives, read from the dense tables (the load difference between vehicles)."""
    want = np.maximum(load[r_idx] - load[s_idx] - own[s_idx], 0.0)
    to, fr = r_idx < n_rsu, (s_idx < n_rsu) & (r_idx >= n_rsu)
    want[to] = hid_in[s_idx[to], r_idx[to]]
    want[fr] = hid_out[r_idx[fr], s_idx[fr]]
    return want


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("same", [True, False])
def test_lookups_equal_the_dense_products(seed, same):
    rng = np.random.default_rng(seed)
    n_rsu = int(rng.integers(1, 12))
    n = n_rsu + int(rng.integers(1, 300))
    xy = rng.uniform(0, 800, (n, 2))
    pairs = pairs_within(xy, 150.0)
    i, j = pairs[:, 0], pairs[:, 1]
    q = rng.uniform(0, 1, i.size)
    c = q if same else rng.uniform(0, 1, i.size)
    rate = rng.exponential(20.0, n) * (rng.uniform(size=n) < 0.8)
    hid_in, hid_out = dense_tables(n, n_rsu, i, j, q, c, rate)
    h = HiddenTables(n, n_rsu, i, j, q, c, rate)
    s = np.repeat(np.arange(n), n_rsu)
    r = np.tile(np.arange(n_rsu), n)
    assert np.array_equal(h.to_rsu(s, r), hid_in[s, r])
    assert np.array_equal(h.from_rsu(r, s), hid_out[s, r])
    # A batch of links of every kind in one call: the tables, or the load difference between vehicles.
    ls, lr = rng.integers(0, n, 500), rng.integers(0, n, 500)
    load, own = rng.uniform(0, 50, n), rng.uniform(0, 5, n)
    assert np.array_equal(
        h.link_rates(n_rsu, ls, lr, load, own), dense_link_rates(hid_in, hid_out, n_rsu, ls, lr, load, own)
    )


def test_no_pairs():
    h = HiddenTables(3, 1, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.ones(3))
    assert np.array_equal(h.to_rsu(np.array([1, 2]), np.array([0, 0])), [1.0, 1.0])
    assert np.array_equal(h.from_rsu(np.array([0, 0]), np.array([1, 2])), [1.0, 1.0])


@pytest.mark.parametrize("same", [True, False])
def test_csr_rows_ascending(same):
    rng = np.random.default_rng(11)
    n = 90
    pairs = pairs_within(rng.uniform(0, 400, (n, 2)), 120.0)
    i, j = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    q = rng.uniform(0, 1, i.size)
    c = q if same else rng.uniform(0, 1, i.size)
    rate = rng.exponential(20.0, n)
    n_rsu = 7
    ptr, col, qv, cv, a_sum, q_rate = _csr(n, n_rsu, i, j, q, c, same, rate, np.zeros(0))
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    order = np.lexsort((cols, rows))
    assert np.array_equal(ptr, np.searchsorted(rows[order], np.arange(n + 1)))
    assert np.array_equal(col, cols[order])
    assert np.array_equal(qv, np.concatenate([q, q, np.ones(n)])[order])
    assert np.array_equal(cv, np.concatenate([c, c, np.ones(n)])[order])
    # The row sums, added in ascending column order as the rows of the finished table give them.
    want_a = np.zeros(n_rsu)
    want_q = np.zeros(n)
    for r in range(n):
        for x in range(ptr[r], ptr[r + 1]):
            k = col[x]
            want_q[r] += qv[x] * rate[k]
            if r < n_rsu:
                want_a[r] += rate[k] if k == r else rate[k] * qv[x]
    assert np.array_equal(a_sum, want_a) and np.array_equal(q_rate, want_q)


def test_link_rates_in_runs_of_one_rsu():
    """The beacons' candidates come RSU by RSU (its row marked once), the unicast frames mixed (merged rows)."""
    rng = np.random.default_rng(12)
    n_rsu, n = 6, 250
    pairs = pairs_within(rng.uniform(0, 600, (n, 2)), 150.0)
    i, j = pairs[:, 0], pairs[:, 1]
    q = rng.uniform(0, 1, i.size)
    c = rng.uniform(0, 1, i.size)
    rate = rng.exponential(20.0, n)
    hid_in, hid_out = dense_tables(n, n_rsu, i, j, q, c, rate)
    h = HiddenTables(n, n_rsu, i, j, q, c, rate)
    load, own = rng.uniform(0, 50, n), rng.uniform(0, 5, n)
    for _ in range(3):
        rsu = np.repeat(rng.integers(0, n_rsu, 8), rng.integers(1, 9, 8))  # runs of 1 to 8 links per RSU
        other = rng.integers(0, n, rsu.size)
        out = rng.uniform(size=rsu.size) < 0.5
        s_idx, r_idx = np.where(out, rsu, other), np.where(out, other, rsu)
        want = dense_link_rates(hid_in, hid_out, n_rsu, s_idx, r_idx, load, own)
        assert np.array_equal(h.link_rates(n_rsu, s_idx, r_idx, load, own), want)
        assert np.all(h._mark == -1) and np.all(h._head == -1)  # the scratch is left clean for the next call


def test_link_rates_remembered_within_the_update():
    """A second call asking for entries computed by the first reads them back: the same values."""
    rng = np.random.default_rng(13)
    n_rsu, n = 5, 220
    pairs = pairs_within(rng.uniform(0, 500, (n, 2)), 150.0)
    i, j = pairs[:, 0], pairs[:, 1]
    q, c = rng.uniform(0, 1, i.size), rng.uniform(0, 1, i.size)
    rate = rng.exponential(20.0, n)
    hid_in, hid_out = dense_tables(n, n_rsu, i, j, q, c, rate)
    h = HiddenTables(n, n_rsu, i, j, q, c, rate)
    load, own = rng.uniform(0, 50, n), rng.uniform(0, 5, n)
    assert np.all(np.isnan(h._memo))
    for k in range(4):
        size = (1, 3, 200, 200)[k]  # lone links (merged rows) and runs (a marked row)
        rsu = rng.integers(0, n_rsu, size)
        other = rng.integers(0, 40, size)  # few distinct ends: many entries asked for again
        out = rng.uniform(size=size) < 0.5
        s_idx, r_idx = np.where(out, rsu, other), np.where(out, other, rsu)
        want = dense_link_rates(hid_in, hid_out, n_rsu, s_idx, r_idx, load, own)
        assert np.array_equal(h.link_rates(n_rsu, s_idx, r_idx, load, own), want)
    assert np.any(~np.isnan(h._memo))


@pytest.mark.parametrize("same", [True, False])
def test_rows_keep_the_columns_that_offer_frames(same):
    """A row other than an RSU's holds only the columns of nodes offering frames; the sums are those of all."""
    rng = np.random.default_rng(13)
    n, n_rsu = 120, 6
    pairs = pairs_within(rng.uniform(0, 500, (n, 2)), 130.0)
    i, j = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    q = rng.uniform(0, 1, i.size)
    c = q if same else rng.uniform(0, 1, i.size)
    rate = rng.exponential(20.0, n) * (rng.uniform(size=n) < 0.5)
    rate[1] = 0.0  # an RSU offering no frames keeps its row
    ptr, col, qv, cv, a_sum, q_rate = _csr(n, n_rsu, i, j, q, c, same, rate, np.zeros(0))
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    kept = (rows < n_rsu) | (rate[cols] > 0)
    order = np.lexsort((cols[kept], rows[kept]))
    assert np.array_equal(ptr, np.searchsorted(rows[kept][order], np.arange(n + 1)))
    assert np.array_equal(col, cols[kept][order])
    assert np.array_equal(qv, np.concatenate([q, q, np.ones(n)])[kept][order])
    assert np.array_equal(cv, np.concatenate([c, c, np.ones(n)])[kept][order])
    full = _csr(n, n_rsu, i, j, q, c, same, np.where(rate > 0, rate, 1.0), np.zeros(0))  # every column kept
    assert full[1].size == 2 * i.size + n
    # Leaving out the pairs of two vehicles that offer no frames (the search's keep) changes no rate.
    hid_in, hid_out = dense_tables(n, n_rsu, i, j, q, c, rate)
    act = (rate > 0) | (np.arange(n) < n_rsu)
    some = act[i] | act[j]
    cs = c[some] if not same else None
    h = HiddenTables(n, n_rsu, i[some], j[some], q[some], cs if cs is not None else q[some], rate)
    s = np.repeat(np.arange(n), n_rsu)
    r = np.tile(np.arange(n_rsu), n)
    assert np.array_equal(h.to_rsu(s, r), hid_in[s, r])
    assert np.array_equal(h.from_rsu(r, s), hid_out[s, r])
    ls, lr = rng.integers(0, n, 400), rng.integers(0, n, 400)
    load, own = rng.uniform(0, 50, n), rng.uniform(0, 5, n)
    want = dense_link_rates(hid_in, hid_out, n_rsu, ls, lr, load, own)
    assert np.array_equal(h.link_rates(n_rsu, ls, lr, load, own), want)
    assert np.array_equal(h.link_rates(n_rsu, ls, lr, load, own), want)  # the remembered entries


def test_scaled_values_are_the_products():
    """``scale``: the table of ``q * scale``, the product taken as the table fills (the model's exp times series)."""
    rng = np.random.default_rng(14)
    n, n_rsu = 100, 5
    pairs = pairs_within(rng.uniform(0, 500, (n, 2)), 140.0)
    i, j = pairs[:, 0], pairs[:, 1]
    e, acc = rng.uniform(0, 1, i.size), rng.uniform(1, 3, i.size)
    rate = rng.exponential(20.0, n) * (rng.uniform(size=n) < 0.6)
    a = HiddenTables(n, n_rsu, i, j, e, e, rate, scale=acc)
    q = e * acc
    b = HiddenTables(n, n_rsu, i, j, q, q, rate)
    for name in ("ptr", "col", "q", "c", "a_sum", "q_rate"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
