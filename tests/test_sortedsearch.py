"""The kernels' shared binary search is numpy's searchsorted (left)."""

from __future__ import annotations

import numpy as np

from v2i.sortedsearch import lower_bound


def test_lower_bound_is_searchsorted():
    rng = np.random.default_rng(0)
    a = np.sort(rng.integers(0, 50, 40))
    for v in range(-2, 53):
        assert lower_bound(a, v) == np.searchsorted(a, v)
    assert lower_bound(np.zeros(0, np.int64), 3) == 0
    ints = np.stack([a, -a], axis=1)  # a strided column, as the kernels pass it
    assert lower_bound(ints[:, 0], 25) == np.searchsorted(a, 25)
