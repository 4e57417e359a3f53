"""The compiled steps of the MAC fixed point give the numpy formulation's iterates, bit for bit."""

import numpy as np
import pytest

from v2i.comm import mac
from v2i.comm import mackernels as mk
from v2i.comm.neighbours import pairs_within_directed


def graph(seed, n=150, side=700.0, r=150.0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, side, (n, 2))
    i, j = pairs_within_directed(xy, r)
    return rng, i, j


def test_neighbour_sum_is_bincount():
    rng, i, j = graph(0)
    rate = rng.choice([0.0, 4.0], 150)
    v = np.where(rate > 0, np.log1p(-rng.uniform(0, 0.2, 150)), 0.0)
    none = i[:0]
    act, place, ptr, nbr, _, _ = mk.active_graph(150, i, j, none, none, rate, 0.0, 1.0)
    got = mk.neighbour_sum(ptr, nbr, v[act], np.empty(150))
    assert np.array_equal(got, np.bincount(i, weights=v[j], minlength=150))
    act, place, ptr, nbr, _, _ = mk.active_graph(4, none, none, none, none, rate[:4], 0.0, 1.0)
    assert np.array_equal(mk.neighbour_sum(ptr, nbr, v[act], np.full(4, np.nan)), np.zeros(4))


def test_active_graph_keeps_the_pairs_to_stations_with_frames():
    rng, i, j = graph(3)
    rate = rng.choice([0.0, 4.0, 900.0], 150)
    none = i[:0]
    act, place, ptr, nbr, load, stretch = mk.active_graph(150, i, j, none, none, rate, 2.1e-4, 0.95)
    assert np.array_equal(act, np.flatnonzero(rate > 0)) and np.array_equal(place[act], np.arange(act.size))
    assert np.all(place[rate == 0] == -1)
    keep = rate[j] > 0
    # Row x: the neighbours of x that offer frames, in the order of the pairs.
    order = np.argsort(i[keep], kind="stable")
    assert np.array_equal(ptr, np.concatenate([[0], np.cumsum(np.bincount(i[keep], minlength=150))]))
    assert np.array_equal(act[nbr], j[keep][order])
    want = np.bincount(i, weights=rate[j], minlength=150)
    assert np.array_equal(load, want)
    assert np.array_equal(stretch, 1.0 / (1.0 - np.minimum(want * 2.1e-4, 0.95)))


def test_cs_graph_is_the_graph_of_the_directed_pairs():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 700.0, (150, 2))
    i, j = pairs_within_directed(xy, 150.0)
    rate = rng.choice([0.0, 0.0, 4.0, 900.0], 150)
    none = i[:0]
    want = mk.active_graph(150, i, j, none, none, rate, 2.1e-4, 0.95)
    found, *got = mk.cs_graph(xy, 150.0, rate, 2.1e-4, 0.95)
    assert found == i.size // 2
    for w, g in zip(want, got):
        assert np.array_equal(w, g)
    # No station offers frames: the search still counts its pairs, the graph has none.
    found, act, _, ptr, _, load, _ = mk.cs_graph(xy, 150.0, np.zeros(150), 2.1e-4, 0.95)
    assert found == i.size // 2 and act.size == 0 and ptr[-1] == 0 and not load.any()


def test_start_is_numpy_clip():
    p0 = np.array([-0.0, 0.0, np.nan, -1.0, 2.0, 0.5, 1.0, np.inf, -np.inf, 1e-320, -1e-320, 1 - 1e-10])
    act = np.arange(p0.size)
    p, pm, base = np.empty(p0.size), np.empty(p0.size), np.empty(p0.size)
    mk.start(p0, p, act, pm, base)
    want = np.clip(p0, 0.0, 1.0)
    assert np.array_equal(p, want, equal_nan=True) and np.array_equal(np.signbit(p), np.signbit(want))
    assert np.array_equal(pm, np.minimum(want, 1 - 1e-9), equal_nan=True)


def test_step_and_respond_are_numpy():
    rng = np.random.default_rng(2)
    n, w, m = 64, 16, 6
    p_old = rng.uniform(0, 1, n)
    p_old[:3] = [0.5, 1.0, 0.0]
    e = rng.uniform(0, 1, n)
    e[3] = 1e-12  # p close to 1: clipped
    act = np.arange(0, n, 2)  # the stations whose pm and base are wanted
    for damped in (False, True):
        move, p = np.empty(n), np.empty(n)
        pm, base = np.empty(act.size), np.empty(act.size)
        mk.step(e, p_old, damped, move, p, act, pm, base)
        p_new = 1.0 - e
        want = 0.5 * p_old + 0.5 * p_new if damped else p_new
        assert np.array_equal(move, p_new - p_old) and np.array_equal(p, want)
        assert np.array_equal(pm, np.minimum(want[act], 1 - 1e-9)) and np.array_equal(base, 2.0 * pm)
    half_w = (np.minimum(2.0 ** np.arange(7) * w, 2.0**m * w) - 1.0) / 2.0
    rate = rng.choice([0.0, 3.0, 3000.0], n)
    p[:2] = [0.5, 0.5 + 1e-7]  # the limit of eq. 7 and its neighbourhood
    rate[:2] = 3.0
    none = np.zeros(0, np.int64)
    act, place, _, _, _, _ = mk.active_graph(n, none, none, none, none, rate, 0.0, 1.0)
    pm, base = np.empty(act.size), np.empty(act.size)
    mk.clip_p(p, act, pm, base)
    assert np.array_equal(pm, np.minimum(p[act], 1 - 1e-9)) and np.array_equal(base, 2.0 * pm)
    out, arg = np.empty((5, n)), np.empty(act.size)
    args = (half_w, 1.3e-5, 4.2e-4, w, 2.0 / (w + 1.0 + m * w / 2.0))
    moved = mk.respond(p, pm, base**m, place, rate, *args, p_old, out, arg)
    assert moved == np.max(np.abs(p - p_old))
    backoff, tries = np.full(n, half_w[-1]), np.ones(n)
    for c in half_w[-2::-1]:
        backoff = backoff * p + c
        tries = tries * p + 1.0
    slot = (1.0 - p) * 1.3e-5 + p * 4.2e-4
    service = backoff * slot + tries * 4.2e-4
    rho = np.minimum(1.0, rate * service)
    tau = rho * mac.bianchi_tau(np.minimum(p, 1 - 1e-9), w, m)
    for row, want in enumerate((slot, service, rho, tau, -np.minimum(tau, 1 - 1e-12))):
        assert np.array_equal(out[row], want), row
    assert np.array_equal(arg, out[4, act])
    assert not np.any(np.signbit(out[3][rate == 0]))  # tau 0, not -0, where no frames are offered
    p_nan = p.copy()
    p_nan[5] = np.nan
    assert np.isnan(mk.respond(p_nan, pm, base**m, place, rate, *args, p_old, out, arg))
    # The iterations' response: the argument of the logarithm of the stations that offer frames alone.
    mk.respond(p, pm, base**m, place, rate, *args, p_old, out, arg)
    got = np.full(act.size, np.nan)
    mk.respond_active(p, pm, base**m, act, rate, *args, got)
    assert np.array_equal(got, arg)
    # The step's move of p is respond's.
    e = rng.uniform(0, 1, n)
    for damped in (False, True):
        move, p2 = np.empty(n), np.empty(n)
        moved = mk.step(e, p_old, damped, move, p2, act, pm, base)
        assert moved == np.max(np.abs(p2 - p_old))
    p_old[7] = np.nan
    assert np.isnan(mk.step(e, p_old, False, move, p2, act, pm, base))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_fixed_point_is_numpy(seed):
    rng, i, j = graph(seed, n=200, side=500.0)
    # Light to saturated loads: the plain iteration, and the damped one once it turns back.
    rate = rng.choice([0.0, 2.0, 20.0, 400.0, 4000.0][: 3 + seed % 3], 200)
    p0 = rng.random(200) * 0.5 if seed % 2 else None
    kw = dict(w=16, m=6, t_busy_s=4.3e-4, attempts=7, p0=p0)
    want = mac.finite_load_fixed_point(rate, i, j, **kw)
    got = mac.finite_load_fixed_point(rate, i, j, compiled=True, **kw)
    for key in want:
        assert np.array_equal(want[key], got[key]), key
    few = mac.finite_load_fixed_point(rate, i, j, compiled=True, iterations=2, **kw)
    assert np.array_equal(few["tau"], mac.finite_load_fixed_point(rate, i, j, iterations=2, **kw)["tau"])


def test_compiled_fixed_point_without_pairs():
    rate = np.array([0.0, 5.0, 50.0])
    none = np.zeros(0, np.int64)
    want = mac.finite_load_fixed_point(rate, none, none, w=16, m=6, t_busy_s=4e-4, attempts=7)
    got = mac.finite_load_fixed_point(rate, none, none, w=16, m=6, t_busy_s=4e-4, attempts=7, compiled=True)
    for key in want:
        assert np.array_equal(want[key], got[key]), key
