"""The automaton's compiled update rule against the numpy formulation it replaces."""

from __future__ import annotations

import attrs
import numpy as np
import pytest

from v2i.rng import Streams
from v2i.scenario import Network, Scenario
from v2i.scenarios import manhattan_grid, single_junction
from v2i.traffic import ca as ca_mod
from v2i.traffic.ca import CellularAutomaton


pytest.importorskip("numba")


def multi_lane_scenario(lanes=2):
    """The single junction with every edge ``lanes`` wide (no lane connections: the built-in rules)."""
    base = single_junction(demand=2400.0)
    net = base.network
    edges = [attrs.evolve(e, lanes=lanes) for e in net.edges]
    net = Network(nodes=net.nodes, edges=edges, junctions=net.junctions, connections=net.connections)
    return Scenario(name="multi", network=net, demand=base.demand, duration=300)


STATE = ("_vid", "_lane", "_key", "_v", "_rp", "_prev", "_prot")


def pair(scenario, seed, **kw):
    """Two automata on the same trips and seed, numpy and compiled."""
    out = []
    for compiled in (False, True):
        streams = Streams.from_seed(seed)
        trips = scenario.realise(streams.demand).trips
        ca = CellularAutomaton(compiled=compiled, **kw)
        ca.load(scenario, trips, streams.traffic)
        out.append(ca)
    assert out[0]._kernel is None and out[1]._kernel is not None
    return out


def random_lights(cas, rng):
    """The same random colours (green, yellow, red) on every junction of both automata."""
    net = cas[0]._net
    for j in net.junctions:
        state = {e: "Gyr"[int(rng.integers(3))] for e in j.incoming}
        for ca in cas:
            ca.set_signal(j.id, state)


def assert_same(a, b, tick):
    for k in STATE:
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype, (tick, k)
        np.testing.assert_array_equal(x, y, err_msg=f"tick {tick}: {k}")
    np.testing.assert_array_equal(a._pool[: a._pool_n], b._pool[: b._pool_n])
    np.testing.assert_array_equal(a.trip_log().arrived, b.trip_log().arrived)
    np.testing.assert_array_equal(a.trip_log().inserted, b.trip_log().inserted)


@pytest.mark.parametrize(
    ("scenario", "kw"),
    [
        (manhattan_grid(duration=300.0), {}),
        (manhattan_grid(duration=300.0), {"dawdle_prob": 0.0}),
        (single_junction(demand=1800.0), {"decel": 2.0}),
        (multi_lane_scenario(), {}),
        (multi_lane_scenario(lanes=3), {"lane_change_prob": 0.0}),
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_and_numpy_automata_step_alike(scenario, kw, seed):
    """Tick by tick, under lights changing at random (yellow and red included,
    so the yellow rule and Gipps' approach run), both automata hold the same
    state, routes and trip log, and draw the same numbers."""
    a, b = pair(scenario, seed, **kw)
    lights = np.random.default_rng(seed)
    for tick in range(240):
        if tick % 7 == 0:
            random_lights((a, b), lights)
        a.step(1.0)
        b.step(1.0)
        assert_same(a, b, tick)
    assert a._rng.random() == b._rng.random()
    assert a.counts() == b.counts()


def numpy_rule(ca):
    """The numpy formulation of one tick's rule and edge crossings (the methods ``rule`` replaces)."""
    gap, leads = ca._gaps_and_leads()
    look = ca._look_past_edge_end(leads)
    gap[leads.row] = look.gap
    speed = ca._nagel_schreckenberg(gap)
    arriving, entering, entry_lane = ca._edge_crossings(leads, look, speed)
    return speed, leads, arriving, entering, entry_lane


@pytest.mark.parametrize("seed", range(3))
def test_rule_kernel_matches_the_numpy_methods(seed):
    """On grid states with random lights and protected cells: the kernel's
    speeds, lead vehicles, arrivals and entrants are the numpy methods', a
    merge left to the caller drawing as ``_edge_crossings`` does."""
    from v2i.traffic import ca_kernel

    sc = manhattan_grid(duration=300.0)
    streams = Streams.from_seed(seed)
    a = CellularAutomaton(compiled=False)
    a.load(sc, sc.realise(streams.demand).trips, streams.traffic)
    rng = np.random.default_rng(seed + 100)
    merges = 0
    for _ in range(200):
        random_lights((a,), rng)
        a.step(1.0)
        if a._vid.size == 0:
            continue
        saved = a._prot
        prot = (rng.integers(0, 3, a._n_lanes) * (rng.random(a._n_lanes) < 0.1)).astype(np.int32)
        a._prot = prot
        state = a._rng.bit_generator.state
        speed, leads, arriving, entering, entry_lane = numpy_rule(a)
        r2 = np.random.default_rng()
        r2.bit_generator.state = state
        dawdle = r2.random(a._vid.size, dtype=np.float32) < a.dawdle_prob
        sp, row, last, lane, to_end, arr, goes, target, merge = ca_kernel.rule(
            a._key, a._lane, a._v, a._rp, a._pool, a._sig, prot, a._Lc, a._lane_off, a._lane_first,
            a._nlanes, a._lane_edge, a._vmax, a._cell_l, dawdle, True, a._a, a._veh, a._dt, a.decel,
            int(ca_mod._BIG),
        )  # fmt: skip
        np.testing.assert_array_equal(row, leads.row)
        np.testing.assert_array_equal(last, leads.last)
        np.testing.assert_array_equal(lane, leads.lane)
        np.testing.assert_array_equal(arr, arriving)
        if merge:
            merges += 1
            pri = r2.random(goes.size)
            o = np.lexsort((pri, target))
            keep = np.ones(goes.size, dtype=bool)
            keep[o[1:]] = target[o[1:]] != target[o[:-1]]
            lose = goes[~keep]
            sp[row[lose]] = to_end[lose]
            goes, target = goes[keep], target[keep]
        np.testing.assert_array_equal(goes, entering)
        np.testing.assert_array_equal(target, entry_lane)
        np.testing.assert_array_equal(sp, speed)
        assert sp.dtype == speed.dtype
        assert a._rng.random() == r2.random()  # both drew the same numbers
        a._prot = saved
    assert merges > 0


def test_auto_picks_the_kernel_once_numba_is_loaded(monkeypatch):
    """``compiled=None``: numpy while numba is not loaded, compiled once it
    is; a network with lane connections: numpy."""
    import sys

    sc = manhattan_grid(duration=10.0)
    trips = sc.realise(Streams.from_seed(0).demand).trips
    ca = CellularAutomaton()
    ca.load(sc, trips, Streams.from_seed(0).traffic)
    assert ca._kernel is not None  # numba is loaded in this process
    monkeypatch.delitem(sys.modules, "numba")
    ca = CellularAutomaton()
    ca.load(sc, trips, Streams.from_seed(0).traffic)
    assert ca._kernel is None
    ca = CellularAutomaton(compiled=True)
    ca.load(sc, trips, Streams.from_seed(0).traffic)
    assert ca._kernel is not None
    ca._lane_choice = True  # as on a SUMO net with lane connections
    assert ca._pick_kernel() is None


def test_auto_switches_to_the_kernel_when_numba_loads_mid_run(monkeypatch):
    """A run that starts on numpy and meets numba later (the radio loads it)
    goes on compiled from that tick, with the numpy run's results."""
    import sys

    sc = manhattan_grid(duration=200.0)
    numba = sys.modules["numba"]
    ref, _ = pair(sc, 3)
    streams = Streams.from_seed(3)
    ca = CellularAutomaton()
    monkeypatch.delitem(sys.modules, "numba")
    ca.load(sc, sc.realise(streams.demand).trips, streams.traffic)
    ca.step(60.0)
    ref.step(60.0)
    assert ca._kernel is None
    monkeypatch.setitem(sys.modules, "numba", numba)
    for tick in range(120):
        ca.step(1.0)
        ref.step(1.0)
        assert_same(ref, ca, tick)
    assert ca._kernel is not None


def test_tick_end_kernel_matches_numpy_with_waiting_heads_and_a_growing_pool(monkeypatch):
    """The compiled end of a tick (``ca_kernel.finish``: move, arrivals, insertion, order) against the
    numpy code, tick by tick: the same vehicles enter (heads wait while their origin's first cells are
    taken), on the same routes, in the same row order, the pool grown from a few entries in both."""
    a, b = pair(manhattan_grid(duration=300.0), 4)
    calls = []
    real = b._finish_compiled
    monkeypatch.setattr(b, "_finish_compiled", lambda *args: calls.append(1) or real(*args))
    size0 = a._pool_n + 3
    for ca in (a, b):
        ca._pool = ca._pool[:size0].copy()  # full after the next route, so the pools must grow
    waited = 0
    lights = np.random.default_rng(4)
    for tick in range(200):
        if tick % 11 == 0:
            random_lights((a, b), lights)
        a.step(1.0)
        b.step(1.0)
        assert_same(a, b, tick)
        np.testing.assert_array_equal(a._q_ptr, b._q_ptr)
        np.testing.assert_array_equal(a._q_head, b._q_head)
        waited += a.counts().waiting > 0
    assert len(calls) > 150 and waited > 0  # every tick with vehicles in the network
    assert b._pool.size > 4 * size0 and b._pool.size == a._pool.size


@pytest.mark.parametrize("ticks", [0, 40, 150])
def test_insert_kernel_matches_the_numpy_insertion(ticks):
    """``ca_kernel.insert`` (``_insert_compiled``) against ``_insert``'s numpy code on the same state:
    some origin lanes without room, travel times of a subset of the rows."""
    a, b = pair(manhattan_grid(duration=300.0), 2)
    for _ in range(ticks):
        a.step(1.0)
        b.step(1.0)
    rng = np.random.default_rng(ticks)
    first_new = np.full(a._n_lanes, -1, np.int32)
    busy = rng.random(a._n_lanes) < 0.3
    first_new[busy] = rng.integers(0, 3 * a._veh, int(busy.sum()))
    keep = np.flatnonzero(rng.random(a._vid.size) < 0.7) if a._vid.size else None
    t = a.time + 400.0  # every queue's head due
    got_a = a._insert(t, first_new.copy(), keep)
    got_b = b._insert(t, first_new.copy(), keep)
    assert got_a is not None and got_b is not None
    for k in got_a:
        assert got_a[k].dtype == got_b[k].dtype, k
        np.testing.assert_array_equal(got_a[k], got_b[k], err_msg=k)
    for k in ("_q_ptr", "_q_head", "_log_in"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a._pool_n == b._pool_n and a._inserted == b._inserted
    np.testing.assert_array_equal(a._pool[: a._pool_n], b._pool[: b._pool_n])
