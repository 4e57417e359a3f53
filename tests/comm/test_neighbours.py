"""The compiled neighbour search returns the numpy search's pairs, in its order."""

import numpy as np
import pytest


@pytest.mark.parametrize("n, half_width", [(2, 10.0), (40, 100.0), (300, 600.0), (2000, 3000.0)])
def test_compiled_is_the_numpy_search(n, half_width):
    from v2i.comm.statistical import pairs_within

    rng = np.random.default_rng(n)
    xy = rng.uniform(-half_width, half_width, (n, 2))
    xy[: n // 3] = np.round(xy[: n // 3] / 57.0) * 57.0  # coincident points, and pairs exactly r apart
    for r in (57.0, 114.0, 333.3):
        assert np.array_equal(pairs_within(xy, r), pairs_within(xy, r, compiled=False))
