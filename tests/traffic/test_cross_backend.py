"""SUMO and the automaton answer the same questions alike (SUMO runs for real).

* free-flow travel time over an empty route: within 5 %;
* saturation flow through a green approach (veh/h of green): within 15 %;
* the Manhattan grid with the fixed cycle: ended vehicles within 20 %;
* on that grid run, for both backends: P1 (conflicting approaches never show
  green or yellow together) and conservation (inserted = ended + running);
* P4 on SUMO: at penetration 0 the election controller gives the fixed
  cycle's results exactly;
* on the paper's grid (1800 s, 5 seeds), max-pressure and Webster's plan
  change the ended vehicles against the fixed cycle with the same sign on
  both backends (docs/conclusions.md, "Conclusions that flip between
  traffic backends": max-pressure's did not while its queues counted only
  halting vehicles).
"""

from __future__ import annotations

import io
import json

import attrs
import numpy as np
import pytest

from v2i.scenario import TripList
from v2i.scenarios import manhattan_grid, single_junction
from v2i.simulation import Simulation
from v2i.traffic import make_backend

BACKENDS = ("sumo", "ca")


@pytest.fixture(autouse=True, scope="module")
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("V2I_CACHE_DIR", str(tmp_path_factory.mktemp("sumo-cache")))
        yield


def _free_flow_times(name, scenario, rows):
    """Travel times (s) of trips far enough apart to drive alone, all lights green."""
    sc = attrs.evolve(scenario, demand=TripList(rows))
    trips = sc.realise(np.random.default_rng(0)).trips
    b = make_backend(name)
    b.load(sc, trips, np.random.default_rng(1))
    try:
        for j in sc.network.junctions:
            b.set_signal(j.id, {e: "G" for e in j.incoming})
        end = max(r[0] for r in rows) + 400.0
        while b.time < end and b.counts().ended < len(trips):
            b.step(sc.step_length)
            vs = b.vehicles()
            assert len(vs) <= 1  # the route is empty but for the vehicle itself
        log = b.trip_log()
    finally:
        b.close()
    assert not np.isnan(log.arrived).any()
    return log.arrived - log.inserted


@pytest.mark.parametrize(
    "scenario, origin, destination, spacing",
    [
        (single_junction(demand=0), "W2C", "C2E", 100.0),  # 600 m through one junction
        (manhattan_grid(), "W1_J01", "J31_E1", 300.0),  # 2500 m along row 1, four junctions
    ],
    ids=["junction", "grid-row"],
)
def test_free_flow_travel_time_within_5_percent(scenario, origin, destination, spacing):
    rows = [(spacing * k, origin, destination) for k in range(6)]
    tt = {name: _free_flow_times(name, scenario, rows).mean() for name in BACKENDS}
    length = sum(scenario.network.edge(e).length for e in (origin, destination))
    assert tt["sumo"] > length / 13.89  # no one beats the speed limit
    assert abs(tt["sumo"] - tt["ca"]) / tt["sumo"] <= 0.05, tt


def _saturation_flow(name, red=120.0, window=(10.0, 50.0)):
    """veh/h of green leaving a standing queue on W2C (counted entering C2E)."""
    sc = single_junction(demand=1800, duration=400)
    trips = sc.realise(np.random.default_rng(0)).trips
    b = make_backend(name)
    b.load(sc, trips, np.random.default_rng(1))
    out = sc.network.edge_index["C2E"]
    entered: dict[int, float] = {}
    try:
        while b.time < red + window[1]:
            b.set_signal("C", {"W2C": "G" if b.time >= red else "r", "S2C": "r"})
            b.step(1.0)
            vs = b.vehicles()
            for i in vs.id[vs.edge == out].tolist():
                entered.setdefault(i, b.time)
    finally:
        b.close()
    t = np.array(list(entered.values()))
    assert np.all(t > red)  # nobody crossed on red
    n = np.sum((t > red + window[0]) & (t <= red + window[1]))
    return n / (window[1] - window[0]) * 3600.0


def test_saturation_flow_within_15_percent():
    q = {name: _saturation_flow(name) for name in BACKENDS}
    assert 1000 < q["sumo"] < 3000, q  # a plausible single-lane discharge rate
    assert abs(q["sumo"] - q["ca"]) / q["sumo"] <= 0.15, q


def _phase_of_approach(network):
    return {(j.id, e): k for j in network.junctions for k, p in enumerate(j.phases) for e in p.green}


def _run_grid(name, duration=1800.0, seed=0):
    """The grid on the fixed cycle, checking conservation and P1 at every step."""
    sc = manhattan_grid(penetration=0.0, duration=duration)
    trace = io.StringIO()
    sim = Simulation(sc, traffic=name, controller="fixed", seed=seed, trace=trace, comm="ideal")
    b = sim.traffic
    net = sc.network
    phase_of = _phase_of_approach(net)
    link_phase = {}
    if name == "sumo":
        for j in net.junctions:
            link_phase[j.id] = np.array([phase_of[(j.id, e)] for e, _ in b.built.meta["links"][j.id]])
    sumo_conflicts = 0
    conservation = []
    try:
        while sim.time < duration - 1e-9:
            sim.step()
            c = b.counts()
            conservation.append((c.inserted, c.ended, c.running, len(b.vehicles()), c.waiting))
            if name == "sumo":
                # P1 at link level, on the state SUMO actually shows
                for jid, lp in link_phase.items():
                    state = np.array(list(b.signal_state(jid)))
                    on = np.unique(lp[state != "r"])
                    sumo_conflicts += on.size > 1
        result = sim.result()
        log = b.trip_log()
    finally:
        sim.close()
    return sc, result, np.array(conservation), trace.getvalue(), sumo_conflicts, log


@pytest.fixture(scope="module")
def grid_runs():
    return {name: _run_grid(name) for name in BACKENDS}


def test_grid_ended_within_20_percent(grid_runs):
    ended = {name: run[1].ended for name, run in grid_runs.items()}
    assert min(ended.values()) > 1000, ended
    assert abs(ended["sumo"] - ended["ca"]) / ended["sumo"] <= 0.20, ended


@pytest.mark.parametrize("name", BACKENDS)
def test_grid_conservation(grid_runs, name):
    sc, result, cons, *_ = grid_runs[name]
    inserted, ended, running, present, waiting = cons.T
    assert np.array_equal(inserted, ended + running)
    assert np.array_equal(running, present)
    assert np.all(np.diff(inserted) >= 0) and np.all(np.diff(ended) >= 0)
    assert inserted[-1] + waiting[-1] <= 2400
    assert result.inserted == inserted[-1] and result.ended == ended[-1]


@pytest.mark.parametrize("name", BACKENDS)
def test_grid_p1_never_conflicting_greens(grid_runs, name):
    sc, _, _, trace, sumo_conflicts, _ = grid_runs[name]
    phase_of = _phase_of_approach(sc.network)
    shown: dict[str, dict[str, str]] = {}
    records = 0
    for line in trace.splitlines():
        rec = json.loads(line)
        if rec["kind"] != "signal":
            continue
        records += 1
        shown[rec["junction"]] = rec["state"]
        st = shown[rec["junction"]]
        on = {phase_of[(rec["junction"], e)] for e, c in st.items() if c != "r"}
        assert len(on) <= 1, rec
    assert records >= 16 * 2 * 1800 / 90  # every light changed through its cycle
    assert sumo_conflicts == 0


def test_p4_election_at_penetration_zero_is_the_fixed_cycle():
    def run(controller):
        sc = manhattan_grid(penetration=0.0, duration=400.0)
        sim = Simulation(sc, traffic="sumo", comm="ideal", controller=controller, seed=5)
        r = sim.run().to_dict()
        return r, sim.traffic.trip_log()

    fixed, log_f = run("fixed")
    elect, log_e = run("election")
    for k in ("inserted", "ended", "running", "waiting", "mean_travel_time", "mean_action_interval"):
        assert fixed[k] == elect[k], k
    assert np.array_equal(log_f.inserted, log_e.inserted, equal_nan=True)
    assert np.array_equal(log_f.arrived, log_e.arrived, equal_nan=True)
    assert fixed["ended"] > 0


#: Seeds of the sign test, and its duration: the grid's whole 1800 s, because
#: max-pressure's flip came from the heavier second demand window (at 900 s
#: every controller wins on both backends, whatever the queue reading).
SIGN_SEEDS = (1, 2, 3, 4, 5)
SIGN_DURATION = 1800.0


def _ended(name, controller, seed, **options):
    sim = Simulation(
        "grid", traffic=name, controller=controller, seed=seed, duration=SIGN_DURATION, controller_options=options
    )
    return sim.run().ended


@pytest.fixture(scope="module")
def fixed_ended():
    return {(name, s): _ended(name, "fixed", s) for name in BACKENDS for s in SIGN_SEEDS}


# sotl, gapout and the election are left to the table of docs/conclusions.md
# (benchmarks/backend_signs.py): an 1800 s SUMO run of the election costs
# 40-60 s, five of them more than this file's budget.
@pytest.mark.parametrize("controller", ["maxpressure", "webster"])
def test_grid_gain_has_the_same_sign_on_both_backends(fixed_ended, controller):
    gain = {
        name: np.mean([_ended(name, controller, s) - fixed_ended[(name, s)] for s in SIGN_SEEDS]) for name in BACKENDS
    }
    assert all(g != 0 for g in gain.values()), gain
    # (max-pressure with queue="halting", the reading before, fails here: -126 ended
    # on SUMO against +31 on the automaton)
    assert np.sign(gain["sumo"]) == np.sign(gain["ca"]), gain
