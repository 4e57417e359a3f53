"""The unicast link draws' compiled passes give the numpy formulation's results, bit for bit."""

import numpy as np
import pytest

from v2i.comm import hidden, phy
from v2i.comm import linkkernels as lk
from v2i.comm.statistical import pairs_within


def links_numpy(u1, draw2, q, pc, cw1, stage, a):
    """The MAC attempts of ``Statistical80211p._links`` as numpy did them; ``draw2(m)`` gives the retries' uniforms."""
    n = q.size
    clash = u1[:, 1] < pc
    hit = (u1[:, 0] < q) & ~clash
    delivered = hit & (u1[:, 3] < q)
    reach = hit.astype(np.int64)
    tries = np.ones(n, np.int64)
    slots = np.floor(u1[:, 2] * cw1[0])
    reach_slots = np.where(hit, slots, 0.0)
    clashes = clash.astype(np.int64)
    rest = np.flatnonzero(~delivered)
    if rest.size and a > 1:
        b, m = a - 1, rest.size
        u = draw2(m)
        clash = u[1] < pc[rest, None]
        hit = (u[0] < q[rest, None]) & ~clash
        ok = hit & (u[3] < q[rest, None])
        got = ok.any(axis=1)
        more = np.where(got, ok.argmax(axis=1) + 1, b)
        cum = np.cumsum(np.floor(u[2] * cw1[1:]), axis=1)
        made = stage[None, :b] < more[:, None]
        hit &= made
        late = hit.any(axis=1) & (reach[rest] == 0)
        k = hit.argmax(axis=1)[late]
        reach[rest[late]] = 2 + k
        reach_slots[rest[late]] = slots[rest[late]] + cum[np.flatnonzero(late), k]
        delivered[rest] = got
        tries[rest] += more
        slots[rest] += cum[np.arange(m), more - 1]
        clashes[rest] += np.sum(clash & made, axis=1)
    return delivered, reach, tries, slots, reach_slots, clashes


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("a", [1, 2, 7])
def test_mac_attempts_are_the_numpy_draws(seed, a):
    rng = np.random.default_rng(seed)
    n = 200
    q = rng.choice([0.0, 0.3, 0.9, 1.0], n) * rng.uniform(0.5, 1.0, n)
    pc = rng.choice([0.0, 0.05, 0.6], n)
    cw1 = np.minimum(16 * 2.0 ** np.arange(a) - 1, 1023) + 1.0
    u1 = rng.random((n, 4))
    u2 = {}

    def draw2(m):
        return u2.setdefault(m, rng.random((4, m, a - 1)))

    want = links_numpy(u1, draw2, q, pc, cw1, np.arange(a), a)
    got = [np.empty(n, bool), np.empty(n, np.int64), np.full(n, -1), np.empty(n), np.empty(n), np.empty(n, np.int64)]
    lk.first_attempts(u1, q, pc, float(cw1[0]), *got)
    rest = np.flatnonzero(~got[0])
    if rest.size and a > 1:
        lk.retries(u2[rest.size], rest, q, pc, cw1, *got)
    for w, g in zip(want, got):
        assert w.dtype == g.dtype and np.array_equal(w, g)
    # The delays and arrivals, against the numpy arithmetic.
    delivered, reach, tries, slots, reach_slots, _ = got
    air, load, stretch = rng.uniform(1e-4, 1e-3, n), rng.uniform(0, 800, n), rng.uniform(1, 20, n)
    t_busy, aifs, gap = 4e-4, 1.1e-4, 1.5e-4
    busy = np.minimum(1.0, load * (0.5 * t_busy))
    wait = busy * aifs + (1.0 - busy) * (0.5 * phy.SLOT_S)
    st = phy.SLOT_S * stretch
    delay = wait + tries * air + (tries - 1) * gap + slots * st
    arrival = wait + reach * air + np.maximum(reach - 1, 0) * gap + reach_slots * st
    d, r = np.empty(n), np.empty(n)
    lk.timings(
        tries, reach, slots, reach_slots, air, load, stretch, np.arange(n), 0.5 * t_busy, aifs, 0.5 * phy.SLOT_S,
        phy.SLOT_S, gap, d, r,
    )  # fmt: skip
    assert np.array_equal(d, delay) and np.array_equal(r, arrival)


def scene(seed, nakagami_m=3.0, model="free_space"):
    """A statistical model after two position updates with frames counted: MAC state and hidden tables set."""
    from v2i.comm import VEHICLE_BASE, Statistical80211p
    from v2i.comm.propagation import PropagationParams

    rng = np.random.default_rng(seed)
    m = Statistical80211p(propagation=PropagationParams(model=model, nakagami_m=nakagami_m))
    n_rsu = 4
    m.attach(np.arange(n_rsu), rng.uniform(0, 600, (n_rsu, 2)), rng=np.random.default_rng(seed + 100))
    ids = VEHICLE_BASE + np.arange(120)
    m.update_positions(ids, rng.uniform(0, 600, (ids.size, 2)), 0.0)
    m._frames_now[:] = rng.integers(0, 40, m._frames_now.size)
    m.update_positions(ids, rng.uniform(0, 600, (ids.size, 2)), 0.5)
    return m, rng


def links_reference(m, s_idx, r_idx, airtime):
    """``Statistical80211p._links`` in its numpy formulation (before the compiled passes), on a copy of the stream."""
    n, a = s_idx.size, m.mac_params.retry_limit
    xy = m.nodes.xy
    d = np.hypot(xy[s_idx, 0] - xy[r_idx, 0], xy[s_idx, 1] - xy[r_idx, 1])
    q = np.where(s_idx != r_idx, m._reception(s_idx, r_idx, d), 0.0)
    hid = 1.0 - np.exp(-m._hidden_rate(s_idx, r_idx) * m.hidden_window * airtime)
    pc = 1.0 - (1.0 - m._fp_p[s_idx]) * (1.0 - hid)
    rng = m.rng
    u1 = rng.random((n, 4))
    delivered, reach, tries, slots, reach_slots, clashes = links_numpy(
        u1, lambda k: rng.random((4, k, a - 1)), q, pc, m._cw1, m._stage, a
    )
    busy = np.minimum(1.0, m._fp_load[s_idx] * (0.5 * m.t_busy))
    wait = busy * m.aifs + (1.0 - busy) * (0.5 * phy.SLOT_S)
    st = phy.SLOT_S * m._fp_stretch[s_idx]
    delay = wait + tries * airtime + (tries - 1) * m.retry_gap + slots * st
    arrival = wait + reach * airtime + np.maximum(reach - 1, 0) * m.retry_gap + reach_slots * st
    return delivered, delay, tries, clashes, reach > 0, arrival


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("prop", [dict(), dict(nakagami_m=1.5), dict(model="two_ray_ground")])
def test_links_are_the_numpy_formulation(seed, prop):
    import copy

    m, rng = scene(seed, **prop)
    assert m._hid is not None
    n_nodes, n_rsu = m.nodes.ids.size, m.nodes.rsu_ids.size
    k = 300
    # Links of every kind: to and from RSUs, between vehicles, a frame to its own sender.
    s_idx = rng.integers(0, n_nodes, k)
    r_idx = np.where(rng.uniform(size=k) < 0.6, rng.integers(0, n_rsu, k), rng.integers(0, n_nodes, k))
    r_idx[:5] = s_idx[:5]
    airtime = rng.uniform(1e-4, 1e-3, k)
    ref = copy.deepcopy(m)
    want = links_reference(ref, s_idx, r_idx, airtime)
    got = m._links(s_idx, r_idx, airtime)
    for w, g in zip(want, got):
        assert w.dtype == g.dtype and np.array_equal(w, g)
    assert m.rng.random() == ref.rng.random()  # the same draws from the stream
    # Without hidden tables every link takes the load difference.
    m._hid = ref._hid = None
    want = links_reference(ref, s_idx, r_idx, airtime)
    got = m._links(s_idx, r_idx, airtime)
    for w, g in zip(want, got):
        assert np.array_equal(w, g)


@pytest.mark.parametrize("same", [True, False])
def test_link_terms_are_the_rates_and_differences(same):
    rng = np.random.default_rng(5)
    n_rsu, n = 5, 200
    xy = rng.uniform(0, 600, (n, 2))
    pairs = pairs_within(xy, 150.0)
    i, j = pairs[:, 0], pairs[:, 1]
    q = rng.uniform(0, 1, i.size)
    c = q if same else rng.uniform(0, 1, i.size)
    h = hidden.HiddenTables(n, n_rsu, i, j, q, c, rng.exponential(20.0, n))
    load, own = rng.uniform(0, 50, n), rng.uniform(0, 5, n)
    s_idx, r_idx = rng.integers(0, n, 400), rng.integers(0, n, 400)
    r_idx[::3] = rng.integers(0, n_rsu, r_idx[::3].size)
    air = rng.uniform(1e-4, 1e-3, 400)
    for tables, lam in (
        (h, h.link_rates(n_rsu, s_idx, r_idx, load, own)),
        (None, np.maximum(load[r_idx] - load[s_idx] - own[s_idx], 0.0)),
    ):
        dx, dy, expo = hidden.link_terms(tables, xy, n_rsu, s_idx, r_idx, air, 2.0, load, own)
        assert np.array_equal(dx, xy[s_idx, 0] - xy[r_idx, 0]) and np.array_equal(dy, xy[s_idx, 1] - xy[r_idx, 1])
        assert np.array_equal(expo, -lam * 2.0 * air)
    assert np.all(h._mark == -1) and np.all(h._head == -1)


def test_exp_of_a_concatenation_is_elementwise():
    """``_links`` takes one ``np.exp`` of two exponents' rows: each element's value does not depend on its place."""
    rng = np.random.default_rng(7)
    for n in (1, 3, 7, 8, 9, 31, 300, 1001):
        a = -rng.exponential(3.0, n) * rng.choice([1e-6, 1e-2, 1.0, 30.0], n)
        b = -rng.exponential(0.1, n)
        both = np.exp(np.stack([a, b]))
        assert np.array_equal(both[0], np.exp(a)) and np.array_equal(both[1], np.exp(b))
        assert np.array_equal(np.exp(np.concatenate([b[1:], a]))[n - 1 :], np.exp(a))
