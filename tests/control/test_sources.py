import math

import attrs
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.cli import main
from v2i.control.base import Zones
from v2i.control.sources import DetectorSource, Observer, PerfectSource, summarise, turning_fractions, view_reads
from v2i.errors import IncompatibleBackends, UnknownBackend
from v2i.scenarios import manhattan_grid, single_junction
from v2i.simulation import Simulation
from v2i.testing.fakes import FreeFlowTraffic
from v2i.traffic.base import VEHICLE_COLUMNS, VehicleStates
from v2i.types import KnownVehicles

NET = single_junction().network  # edges W2C, S2C (300 m, into C), C2E, C2N (out of C)
E = NET.edge_index
ZONES = Zones(near=40.0, far=100.0)  # loop 40 m before the stop line: at 260 m on a 300 m edge


def states(ids, edges, pos, speed=None):
    n = len(ids)
    return VehicleStates(
        id=np.array(ids, np.int64),
        x=np.zeros(n),
        y=np.zeros(n),
        speed=np.full(n, 10.0) if speed is None else np.array(speed, float),
        edge=np.array([E[e] for e in edges], np.int32),
        pos=np.array(pos, float),
        equipped=np.zeros(n, bool),
        depart_time=np.zeros(n),
    )


def test_loop_passages_gap_and_occupancy():
    d = DetectorSource(NET, ZONES, n_vehicles=4, step_length=1.0, occupancy_window=4.0)
    w = E["W2C"]
    d.update(states([0], ["W2C"], [250.0]), 1.0)
    assert d.passages[w] == 0 and d.readings(np.array([w])).gap[0] == np.inf
    d.update(states([0], ["W2C"], [262.0]), 2.0)  # moved over the loop, still on it
    assert d.passages[w] == 1 and d.readings(np.array([w])).gap[0] == 0.0
    d.update(states([0], ["W2C"], [280.0]), 3.0)  # past it
    r = d.readings(np.array([w]))
    assert d.passages[w] == 1 and r.gap[0] == 1.0 and r.occupancy[0] == pytest.approx(1 / 3)
    # vehicle 1 crosses the loop and the junction within one step: counted on W2C, not on C2E
    d.update(states([0, 1], ["W2C", "W2C"], [295.0, 250.0]), 4.0)
    d.update(states([0, 1], ["C2E", "C2E"], [5.0, 8.0]), 5.0)
    assert d.passages[w] == 2 and d.passages[E["C2E"]] == 0
    # vehicle 0 leaves the network from before the exit edge's loop: it crossed it on its way out
    d.update(states([0, 1], ["C2E", "C2E"], [250.0, 255.0]), 6.0)
    d.update(states([1], ["C2E"], [270.0]), 7.0)
    assert d.passages[E["C2E"]] == 2


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 300.0), st.floats(0.0, 20.0)), min_size=1, max_size=20), st.integers(1, 10))
def test_passages_count_every_crossing(vehicles, steps):
    d = DetectorSource(NET, ZONES, n_vehicles=len(vehicles), step_length=1.0)
    start = np.array([p for p, _ in vehicles])
    speed = np.array([s for _, s in vehicles])
    ids = list(range(len(vehicles)))
    for k in range(steps + 1):
        pos = np.minimum(start + k * speed, 300.0)
        d.update(states(ids, ["W2C"] * len(ids), pos, speed), float(k))
    end = np.minimum(start + steps * speed, 300.0)
    # a vehicle seen first past the loop has "entered past it" (as one just inserted there would)
    expected = int(np.sum(end >= 260.0))
    assert d.passages[E["W2C"]] == expected


def test_view_reads_trusts_only_a_class_s_own_declaration():
    from v2i.control.gapout import GapOut
    from v2i.control.maxpressure import MaxPressure
    from v2i.control.sotl import SOTL

    j = NET.junctions[0]
    assert view_reads([MaxPressure(j), SOTL(j)]) == {"count", "out_count", "near"}
    assert view_reads([MaxPressure(j, queue="halting")]) == {"queue", "out_queue"}
    assert view_reads([GapOut(j)]) == {"count", "detectors"}
    assert view_reads([]) == frozenset()

    class Mine(MaxPressure):  # may read what its parent does not
        pass

    assert view_reads([MaxPressure(j), Mine(j)]) is None


def test_detectors_compute_only_what_is_read():
    vs = states([0, 1, 2], ["W2C", "W2C", "C2E"], [150.0, 280.0, 10.0], speed=[0.0, 5.0, 0.0])
    inf = Zones(near=40.0, far=math.inf)
    full = Observer(NET, "detectors", inf, 3, 1.0)
    counts = Observer(NET, "detectors", inf, 3, 1.0, fields=frozenset({"count", "out_count"}))
    assert full.columns == {"edge", "pos", "speed"} and counts.columns == {"edge"}
    unread = attrs.evolve(vs, pos=np.full(3, np.nan), speed=np.full(3, np.nan))  # what a read of edges gives
    full.update(vs, 1.0)
    counts.update(unread, 1.0)
    a, b = full.fields(0, KnownVehicles.empty()), counts.fields(0, KnownVehicles.empty())
    assert np.array_equal(a["count"], b["count"]) and np.array_equal(a["out_count"], b["out_count"])
    assert a["count"][NET.junctions[0].incoming.index("W2C")] == 2
    assert {"near", "queue", "out_queue", "detectors"} <= a.keys() and not {"near", "queue", "detectors"} & b.keys()
    # a zone ending inside the edge needs the positions; queues need the speeds
    assert Observer(NET, "detectors", ZONES, 3, 1.0, fields=frozenset({"count"})).columns == {"edge", "pos"}
    assert Observer(NET, "detectors", inf, 3, 1.0, fields=frozenset({"queue"})).columns == {"edge", "speed"}
    assert Observer(NET, "perfect", inf, 3, 1.0, fields=frozenset()).columns == VEHICLE_COLUMNS
    assert Observer(NET, "v2i", inf, 3, 1.0).columns == frozenset()


def test_perfect_fields_match_the_vehicles_it_knows():
    rng = np.random.default_rng(3)
    n = 60
    edges = rng.choice(["W2C", "S2C", "C2E", "C2N"], n)
    vs = states(list(range(n)), edges, rng.uniform(0, 300, n), rng.choice([0.0, 5.0, 13.0], n))
    obs = Observer(NET, "perfect", ZONES, n, 1.0)
    obs.update(vs, 0.0)
    kv = PerfectSource(NET).known_vehicles(0, vs)
    f = obs.fields(0, kv)
    ref = summarise(kv, 2, ZONES)
    for k in ("count", "near", "queue"):
        assert f[k].tolist() == ref[k].tolist(), k
    # downstream: halting vehicles in the last 100 m of each exit
    out = [E[e] for e in NET.junctions[0].outgoing]
    exp = [int(np.sum((vs.edge == e) & (vs.pos >= 200.0) & (vs.speed < 0.1))) for e in out]
    assert f["out_queue"].tolist() == exp
    # and every vehicle there, moving or not
    exp = [int(np.sum((vs.edge == e) & (vs.pos >= 200.0))) for e in out]
    assert f["out_count"].tolist() == exp


def test_turning_fractions_are_uniform_over_movements():
    net = manhattan_grid().network
    for j in net.junctions:
        t = turning_fractions(net, j)
        assert np.allclose(t.sum(axis=1), 1.0)


def test_detectors_source_in_a_run_fills_the_view():
    sim = Simulation(
        single_junction(demand=900.0, duration=60.0), traffic=FreeFlowTraffic(), controller="gapout", comm="ideal"
    )
    for _ in range(40):
        sim.step()
    v = sim.view(0)
    assert v.source == "detectors" and len(v.vehicles) == 0  # detectors identify nobody
    assert v.detectors is not None and v.detectors.passages.sum() > 0 and v.count is not None


@pytest.mark.parametrize(
    "controller, source", [("election", "detectors"), ("webster", "perfect"), ("fixed", "v2i"), ("gapout", "none")]
)
def test_incompatible_pairings_are_refused_naming_both(controller, source):
    with pytest.raises(IncompatibleBackends, match=f"{controller}.*{source}"):
        Simulation(
            single_junction(duration=10.0),
            traffic=FreeFlowTraffic(),
            controller=controller,
            source=source,
            comm="ideal",
        )


def test_unknown_source_lists_the_valid_ones():
    with pytest.raises(UnknownBackend, match="detectors"):
        Simulation(
            single_junction(duration=10.0), traffic=FreeFlowTraffic(), controller="gapout", source="radar", comm="ideal"
        )


@pytest.mark.parametrize(
    "args, word",
    [
        (["--controller", "gapout", "--param", "passage_time=-1"], "passage_time"),
        (["--controller", "sotl", "--param", "threshold=-5"], "threshold"),
        (["--controller", "maxpressure", "--param", "min_green=30", "--param", "max_green=10"], "max_green"),
        (["--controller", "election", "--source", "detectors"], "detectors"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(args, word, capsys):
    assert main(["run", "--duration", "10", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and word in err and err.startswith("error:")


@pytest.mark.parametrize("traffic", ["ca", "sumo"])
def test_detector_passages_match_the_vehicles_past_the_loop_on_both_backends(traffic, tmp_path, monkeypatch):
    monkeypatch.setenv("V2I_CACHE_DIR", str(tmp_path))
    sim = Simulation(single_junction(demand=600.0, duration=120.0), traffic=traffic, controller="gapout", comm="ideal")
    for _ in range(120):
        sim.step()
    w = E["W2C"]
    vs = sim.traffic.vehicles()
    trips = sim.trips
    from_w = trips.origin == w
    log = sim.traffic.trip_log()
    inserted = from_w & ~np.isnan(log.inserted)
    upstream = np.zeros(len(trips), bool)
    on_w = vs.edge == w
    upstream[vs.id[on_w & (vs.pos < 260.0)]] = True
    assert sim.observer.detectors.passages[w] == int(np.sum(inserted & ~upstream))
    sim.close()
