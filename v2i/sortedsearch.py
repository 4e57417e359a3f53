"""The binary search the compiled kernels share (numba): the first position of a sorted array not below a value."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def lower_bound(a, v):  # pragma: no cover - compiled
    """First index ``i`` with ``a[i] >= v`` in the sorted 1-D array ``a`` (``a.size`` if none): ``np.searchsorted(a, v)``."""
    lo, hi = 0, a.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo
