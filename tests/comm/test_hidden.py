"""The per-link hidden-terminal rates equal the dense sparse-product tables, bit for bit."""

import numpy as np
import pytest
from scipy import sparse

from v2i.comm.hidden import HiddenTables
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
    want = np.maximum(load[lr] - load[ls] - own[ls], 0.0)
    to, fr = lr < n_rsu, (ls < n_rsu) & (lr >= n_rsu)
    want[to] = hid_in[ls[to], lr[to]]
    want[fr] = hid_out[lr[fr], ls[fr]]
    assert np.array_equal(h.link_rates(n_rsu, ls, lr, load, own), want)


def test_no_pairs():
    h = HiddenTables(3, 1, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.ones(3))
    assert np.array_equal(h.to_rsu(np.array([1, 2]), np.array([0, 0])), [1.0, 1.0])
    assert np.array_equal(h.from_rsu(np.array([0, 0]), np.array([1, 2])), [1.0, 1.0])
