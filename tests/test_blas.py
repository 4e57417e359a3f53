import contextlib

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from v2i import blas
from v2i.comm import mac


def blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_small_products_need_no_limit():
    assert isinstance(blas.one_thread(blas.SPLIT - 1), contextlib.nullcontext)


def test_one_thread_inside_the_block_and_the_count_restored_after():
    if not blas_threads():
        pytest.skip("numpy has no BLAS threadpoolctl can see")
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        with blas.one_thread(blas.SPLIT):
            assert set(blas_threads()) == {1}
        assert blas_threads() == before


def test_a_long_product_has_the_one_thread_sum_whatever_the_thread_count():
    x = np.random.default_rng(0).random(60_000) - 0.5
    y = x[::-1].copy()
    with threadpool_limits(limits=1, user_api="blas"):
        want = np.dot(x, y)
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api="blas"), blas.one_thread(x.size):
            assert np.dot(x, y) == want


@pytest.mark.parametrize("compiled", [False, True])
def test_the_fixed_point_takes_its_products_on_one_thread(monkeypatch, compiled):
    sizes = []

    def spy(n):
        sizes.append(n)
        return blas.one_thread(n)

    monkeypatch.setattr(mac, "one_thread", spy)
    rng = np.random.default_rng(1)
    n = 300
    i, j = np.nonzero(np.triu(rng.random((n, n)) < 0.02, 1))
    i, j = np.concatenate([i, j]), np.concatenate([j, i])
    rate = rng.choice([0.0, 20.0, 400.0], n)
    out = mac.finite_load_fixed_point(rate, i, j, w=16, m=6, t_busy_s=4.3e-4, attempts=7, compiled=compiled)
    assert sizes == [n]
    assert np.all((out["collision_probability"] >= 0) & (out["collision_probability"] <= 1))
