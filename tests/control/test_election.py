import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.control.base import JunctionView, KnownVehicles
from v2i.control.election import Election, elect, leads
from v2i.params import V2IParams, reading_defaults
from v2i.scenarios import single_junction
from v2i.types import KnownTable
from v2i.simulation import Simulation

D, A = 100.0, 2.0


@pytest.mark.parametrize(
    "p, v, d_p, d_v, expected, branch",
    [
        ("p", "v", 250.0, 50.0, "v", "priority lead far (> alpha*d_min) and challenger near (< d_min)"),
        ("p", "v", 250.0, 150.0, "p", "priority lead far but challenger not near"),
        ("p", "v", 150.0, 50.0, "p", "priority lead not far enough"),
        ("p", "v", 200.0, 50.0, "p", "d_p == alpha*d_min is not beyond it"),
        ("p", "v", 250.0, 100.0, "p", "d_v == d_min is not under it"),
        (None, "v", 0.0, 50.0, "v", "no priority lead, challenger near"),
        (None, "v", 0.0, 150.0, None, "no priority lead, challenger far: election fails"),
        (None, None, 0.0, 0.0, None, "nobody: election fails"),
        ("p", None, 10.0, 0.0, "p", "no challenger"),
        ("p", None, 500.0, 0.0, "p", "no challenger, priority far"),
    ],
)
def test_algorithm_1_every_branch(p, v, d_p, d_v, expected, branch):
    assert elect(p, v, d_p, d_v, D, A) == expected, branch


def _view(ids, approach, dist, approaching, t=0.0, sync=True):
    j = single_junction().network.junctions[0]
    n = len(ids)
    kv = KnownVehicles(
        id=np.array(ids, np.int64),
        approach=np.array(approach),
        distance=np.array(dist, float),
        approaching=np.array(approaching, bool),
        speed=np.full(n, np.nan),
        age=np.zeros(n),
    )
    return JunctionView(
        junction=j, t=t, phase=0, phase_age=10.0, in_clearance=False, next_phase=None, vehicles=kv, synchronised=sync
    )


def test_leads_are_closest_approaching_per_approach():
    v = _view([1, 2, 3, 4], [0, 0, 1, 1], [50, 20, 80, 5], [True, True, True, False])
    ids, dist = leads(v)
    assert ids.tolist() == [2, 3] and dist.tolist() == [20, 80]


def test_election_priority_alternates_every_half_cycle():
    ctl = Election(single_junction().network.junctions[0], V2IParams())
    assert [ctl.priority_phase(t) for t in (0, 44.5, 45, 89.5, 90)] == [0, 0, 1, 1, 0]


def test_election_decision_and_unsynchronised_map():
    ctl = Election(single_junction().network.junctions[0], V2IParams())
    # priority approach 0 lead far (250 m), challenger on approach 1 near (40 m) -> challenger
    v = _view([7, 8], [0, 1], [250, 40], [True, True], t=10.0)
    d = ctl.decide(v, 10.0)
    assert d.elect == 8 and d.phase == 1
    # at t = 50 s approach 1 has priority: its lead wins
    d = ctl.decide(_view([7, 8], [0, 1], [250, 40], [True, True], t=50.0), 50.0)
    assert d.elect == 8
    d = ctl.decide(_view([7, 8], [0, 1], [50, 40], [True, True], t=10.0), 10.0)
    assert d.elect == 7 and d.phase == 0
    assert ctl.decide(_view([7, 8], [0, 1], [250, 40], [True, True], t=10.0, sync=False), 10.0) is None
    assert ctl.decide(_view([], [], [], [], t=10.0), 10.0) is None


def test_election_timing_follows_params():
    ctl = Election(single_junction().network.junctions[0], V2IParams(min_state_duration=10, max_state_duration=30))
    assert ctl.timing.min_state == 10 and ctl.timing.max_state == (30, 30) and ctl.interval == 0.5


# -- the readings of the algorithm (docs/model.md, "Readings of the algorithm") ------------------


def _junction():
    return single_junction().network.junctions[0]


def test_today_s_readings_are_the_defaults():
    p = V2IParams()
    assert (p.priority_clock, p.lead, p.map_sync, p.on_failure) == ("program", "approaching", "all", "keep")
    assert reading_defaults() == {
        "priority_clock": "program",
        "lead": "approaching",
        "map_sync": "all",
        "on_failure": "keep",
    }
    assert Election(_junction(), p).decide_batch is not None
    assert Election(_junction(), V2IParams(lead="closest")).decide_batch is None  # decided from the view


def test_a_reading_outside_its_values_is_refused():
    with pytest.raises(ValueError, match="priority_clock must be one of 'program', 'offset', 'restart', got 'red'"):
        V2IParams(priority_clock="red")


def test_restarted_priority_clock_gives_priority_to_the_red_approach():
    ctl = Election(_junction(), V2IParams(priority_clock="restart"))

    def at(phase, age):
        return JunctionView(
            junction=_junction(),
            t=0.0,
            phase=phase,
            phase_age=age,
            in_clearance=False,
            next_phase=None,
            vehicles=KnownVehicles.empty(),
        )

    # priority passes to the other phase at the green onset, back after half a cycle of the same state
    assert [ctl.priority_phase(100.0, at(0, a)) for a in (0.0, 20.0, 44.9, 45.0)] == [1, 1, 1, 0]
    assert ctl.priority_phase(100.0, at(1, 3.0)) == 0
    # the program's clock would say phase 0 at t = 10 whatever the light shows
    assert Election(_junction(), V2IParams()).priority_phase(10.0, at(0, 3.0)) == 0


def test_offset_priority_clock_shifts_the_program_s_clock():
    ctl = Election(_junction(), V2IParams(priority_clock="offset"))
    ctl.clock_offset = 30.0
    assert [ctl.priority_phase(t) for t in (0.0, 14.5, 15.0, 59.5, 60.0)] == [0, 0, 1, 1, 0]


def test_lead_readings():
    # approach 0: a leaving vehicle at 3 m and approaching ones at 20 and 150 m
    v = _view([1, 2, 3, 4], [0, 0, 0, 1], [3, 20, 150, 120], [False, True, True, True])
    assert leads(v)[0].tolist() == [2, 4]
    assert leads(v, "closest")[0].tolist() == [1, 4]
    ids, dist = leads(v, "within_d_min", 100.0)
    assert ids.tolist() == [2, -1] and dist[1] == np.inf


def test_within_d_min_lead_lets_a_near_challenger_beat_a_priority_lead_beyond_d_min():
    # priority approach 0 lead at 150 m (beyond d_min, not beyond alpha * d_min), challenger at 40 m
    v = _view([1, 2], [0, 1], [150, 40], [True, True], t=10.0)
    assert Election(_junction(), V2IParams()).decide(v, 10.0).elect == 1
    assert Election(_junction(), V2IParams(lead="within_d_min")).decide(v, 10.0).elect == 2


def test_map_sync_readings():
    j = _junction()
    kv = KnownVehicles(
        id=np.array([1, 2], np.int64),
        approach=np.array([0, 1]),
        distance=np.array([250.0, 40.0]),
        approaching=np.array([True, True]),
        speed=np.full(2, np.nan),
        age=np.array([0.0, 3.0]),  # the challenger was last heard 3 s ago (map_timeout 2 s)
    )
    view = JunctionView(
        junction=j,
        t=10.0,
        phase=0,
        phase_age=10.0,
        in_clearance=False,
        next_phase=None,
        vehicles=kv,
        synchronised=False,
    )
    assert Election(j, V2IParams()).decide(view, 10.0) is None  # the whole map waits
    # per approach: the stale challenger's approach has no lead, the priority lead is elected
    assert Election(j, V2IParams(map_sync="approach")).decide(view, 10.0).elect == 1
    # never wait: the challenger near, the priority lead far
    assert Election(j, V2IParams(map_sync="none")).decide(view, 10.0).elect == 2


def test_a_failed_election_falls_back_to_the_program():
    empty = _view([], [], [], [], t=50.0)
    assert Election(_junction(), V2IParams()).decide(empty, 50.0) is None
    d = Election(_junction(), V2IParams(on_failure="program")).decide(empty, 50.0)
    assert d.elect is None and d.phase == 1  # 45 s <= t < 90 s: the program shows phase 1
    unsync = _view([1], [0], [30], [True], t=100.0, sync=False)
    assert Election(_junction(), V2IParams(on_failure="program")).decide(unsync, 100.0).phase == 0


@functools.cache
def _cached_run(items):
    sc = single_junction(400, 1.0, duration=240)
    return Simulation(sc, comm="statistical", seed=2, params=V2IParams(**dict(items))).run()


def _run(**params):
    return _cached_run(tuple(sorted(params.items())))


def test_default_readings_given_explicitly_are_today_s_run():
    today = _run()
    given = _run(priority_clock="program", lead="approaching", map_sync="all", on_failure="keep")
    a, b = today.to_dict(), given.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    assert a["readings"] == reading_defaults()


@pytest.mark.parametrize("reading", ["priority_clock=offset", "priority_clock=restart", "on_failure=program"])
def test_every_reading_is_deterministic_and_keeps_the_traffic(reading):
    name, value = reading.split("=")
    r1, today = _run(**{name: value}), _run()
    r2 = _cached_run.__wrapped__(((name, value),))  # a second, uncached run
    assert r1.readings[name] == value
    assert (r1.ended, r1.mean_travel_time, r1.mean_action_interval) == (
        r2.ended,
        r2.mean_travel_time,
        r2.mean_action_interval,
    )
    assert r1.inserted == today.inserted  # same vehicles: the reading draws from its own stream


def test_restart_reading_changes_the_light_more_often():
    # at 400 veh/h with everyone heard, today's reading mostly elects the priority lead
    assert _run(priority_clock="restart").mean_action_interval < _run().mean_action_interval


# -- the batch decision --------------------------------------------------------------------------

_row = st.tuples(
    st.integers(0, 2),  # junction
    st.integers(-1, 1),  # approach (the single junction has two)
    st.sampled_from([5.0, 40.0, 99.0, 100.0, 150.0, 200.0, 201.0, 400.0]),  # m
    st.booleans(),  # approaching
)


@given(st.lists(_row, max_size=25), st.sampled_from([10.0, 50.0]), st.lists(st.booleans(), min_size=3, max_size=3))
def test_batch_decision_is_each_junction_s_decision(rows, t, sync):
    # Three junctions of the same layout decide at once as each would from its own view.
    junction = _junction()
    ctls = [Election(junction, V2IParams()) for _ in range(3)]
    rows = sorted(rows, key=lambda r: r[0])
    n = len(rows)
    owner = np.array([r[0] for r in rows], np.int64)
    approach = np.array([r[1] for r in rows], np.int64)
    distance = np.array([r[2] for r in rows])
    approaching = np.array([r[3] for r in rows], bool)
    vehicle = np.arange(n, dtype=np.int64)[::-1].copy()  # ids not in row order, so ties by id matter
    table = KnownTable(
        owner=owner,
        approach=approach,
        distance=distance,
        approaching=approaching,
        vehicle=vehicle,
        synchronised=np.array(sync),
    )
    elect_, phase = Election.decide_batch(ctls, np.arange(3), table, t)
    for j, ctl in enumerate(ctls):
        mine = owner == j
        view = _view(vehicle[mine], approach[mine], distance[mine], approaching[mine], t=t, sync=sync[j])
        d = ctl.decide(view, t)
        assert (elect_[j], phase[j]) == ((-1, -1) if d is None else (d.elect, d.phase))


@settings(deadline=None)  # the first example compiles the kernel (or loads it from numba's cache)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 3),  # junction
            st.integers(-1, 2),  # approach
            st.sampled_from([-0.0, 0.0, 40.0, 100.0, 150.0, 200.0, 250.0, np.inf, np.nan]),
            st.booleans(),
            st.integers(0, 5),  # vehicle
        ),
        max_size=30,
    ),
    st.lists(st.integers(-1, 2), min_size=12, max_size=12),  # phase of each (junction, approach)
    st.sets(st.integers(0, 3), min_size=1),
    st.integers(0, 2),
)
def test_compiled_batch_election_gives_the_numpy_answers(rows, phases, deciding, prio):
    import numba  # noqa: F401  (the compiled loop is used where numba is loaded)

    from v2i.control import election

    rows = sorted(rows, key=lambda r: r[0])
    cols = [np.array([r[k] for r in rows]) for k in range(5)]
    owner, approach, vehicle = (c.astype(np.int64) for c in (cols[0], cols[1], cols[4]))
    junctions = np.array(sorted(deciding), np.int64)
    args = (
        owner,
        approach,
        cols[2].astype(float),
        cols[3].astype(bool),
        vehicle,
        junctions,
        np.array(phases, np.int64).reshape(4, 3),
        np.full(junctions.size, prio, np.int64),
        junctions % 2 == 0,
        100.0,
        2.0,
    )
    answers = []
    for use in (True, False):
        election.USE_COMPILED = use
        try:
            answers.append(election.elect_batch(*args))
        finally:
            election.USE_COMPILED = True
    assert all(np.array_equal(a, b) for a, b in zip(*answers))


@settings(deadline=None)  # the first example compiles the kernel (or loads it from numba's cache)
@given(
    st.floats(0.0, 1e5, allow_nan=False),
    st.lists(st.tuples(st.sampled_from([22.5, 30.0, 45.0, 0.1, 1 / 3]), st.integers(1, 4)), min_size=4, max_size=4),
    st.lists(st.booleans(), min_size=4, max_size=4),
)
def test_the_compiled_program_clock_is_numpys(t, clocks, sync):
    """The priority phases and synchronisation the compiled batch computes are decide_batch's numpy ones."""
    import numba  # noqa: F401

    from v2i.control import compiled, election

    period = np.array([c[0] for c in clocks])
    n_phases = np.array([c[1] for c in clocks], np.int64)
    junctions = np.arange(4, dtype=np.int64)
    owner = np.array([0, 1, 2, 3], np.int64)
    approach = np.zeros(4, np.int64)
    rows = (owner, approach, np.full(4, 150.0), np.ones(4, bool), np.arange(4, dtype=np.int64))
    # Approach 0's phase is each junction's priority phase in numpy, and its vehicle is beyond d_min:
    # elected where it leads the priority phase, never as a challenger.
    prio = np.floor(t / period + 1e-9).astype(np.int64) % n_phases
    phase_of = np.full((4, 2), 1, np.int64)
    phase_of[:, 0] = prio
    want = election.elect_batch(*rows, junctions, phase_of, prio, np.array(sync), 100.0, 2.0)
    got = compiled.elect_on_program(*rows, junctions, phase_of, period, n_phases, t, np.array(sync), 100.0, 2.0)
    assert all(np.array_equal(a, b) for a, b in zip(want, got))
