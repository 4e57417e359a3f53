"""The highway-env backend: contract, highway-env's parameters, agreement with the automaton and SUMO.

Cross-backend figures use the tolerances of ``test_cross_backend.py``:
free-flow travel time within 5 %. Saturation flow: highway-env's IDM
parameters cap a 13.89 m/s lane at about 1,250 veh/h in equilibrium
(``IDMParameters.capacity``), well below the automaton's and SUMO's queue
discharge (about 1,980 veh/h); the test checks the discharge against that
bound rather than against the other backends (docs/backends.md).
"""

from __future__ import annotations

import io
import json
import subprocess
import sys

import attrs
import numpy as np
import pytest

from v2i.cli import main
from v2i.errors import BackendUnavailable, ConfigError
from v2i.rng import Streams
from v2i.scenario import Edge, Network, Scenario, TripList
from v2i.scenarios import manhattan_grid, single_junction
from v2i.scenarios.from_sumo import from_sumo
from v2i.simulation import Simulation
from v2i.testing import check_traffic_backend
from v2i.traffic import TrafficBackend, backend_class, make_backend
from v2i.traffic.highway import HighwayEnvBackend, IDMParameters
from v2i.traffic.sumo_build import binary


@pytest.fixture(autouse=True, scope="module")
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("V2I_CACHE_DIR", str(tmp_path_factory.mktemp("sumo-cache")))
        yield


def _load(scenario, seed=0, **kw):
    s = Streams.from_seed(seed)
    trips = scenario.realise(s.demand).trips
    b = HighwayEnvBackend(**kw)
    b.load(scenario, trips, s.traffic)
    return b, trips


def multi_lane_scenario(lanes=2, demand=1800.0) -> Scenario:
    base = single_junction(demand=demand)
    edges = [
        Edge(
            id=e.id,
            from_node=e.from_node,
            to_node=e.to_node,
            length=e.length,
            speed_limit=e.speed_limit,
            lanes=lanes,
            shape=e.shape,
        )
        for e in base.network.edges
    ]
    net = Network(
        nodes=base.network.nodes, edges=edges, junctions=base.network.junctions, connections=base.network.connections
    )
    return Scenario(name="multi", network=net, demand=base.demand, duration=300)


@pytest.fixture(scope="module")
def tls_grid(tmp_path_factory):
    path = tmp_path_factory.mktemp("nets") / "g3.net.xml"
    subprocess.run(
        [
            str(binary("netgenerate")),
            "--grid",
            "--grid.number",
            "3",
            "--grid.length",
            "200",
            "--grid.attach-length",
            "200",
            "--no-turnarounds",
            "true",
            "--default-junction-type",
            "traffic_light",
            "-o",
            str(path),
        ],
        check=True,
        capture_output=True,
    )
    return path


# -- registry, protocol, parameters --------------------------------------------------
def test_registered_and_protocol():
    assert backend_class("highway") is HighwayEnvBackend
    b = make_backend("highway")
    assert isinstance(b, TrafficBackend) and b.name == "highway"
    assert {"routing", "multi_lane", "lane_change"} <= b.capabilities
    from v2i import traffic

    assert traffic.HighwayEnvBackend is HighwayEnvBackend


def test_parameters_are_highway_envs():
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.kinematics import Vehicle

    p = IDMParameters()
    assert p == IDMParameters.from_highway_env()
    assert (p.comfort_acc_max, p.comfort_acc_min, p.time_wanted, p.delta) == (
        IDMVehicle.COMFORT_ACC_MAX,
        IDMVehicle.COMFORT_ACC_MIN,
        IDMVehicle.TIME_WANTED,
        IDMVehicle.DELTA,
    )
    assert p.length == Vehicle.LENGTH and p.distance_wanted == 5.0 + Vehicle.LENGTH


def test_import_v2i_does_not_import_highway_env():
    code = "import sys, v2i, v2i.traffic; print('highway_env' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_extra_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "highway_env", None)
    monkeypatch.setitem(sys.modules, "highway_env.road.lane", None)
    with pytest.raises(BackendUnavailable, match=r"v2i\[highway\]"):
        HighwayEnvBackend()


def test_bad_parameters_are_config_errors():
    with pytest.raises(ConfigError, match="frequency"):
        HighwayEnvBackend(frequency=0)
    with pytest.raises(ConfigError, match="comfort_acc_min"):
        IDMParameters(comfort_acc_min=1.0)
    with pytest.raises(ConfigError, match="distance_wanted"):
        IDMParameters(distance_wanted=2.0)
    b, _ = _load(single_junction(demand=100))
    with pytest.raises(ConfigError, match="dt"):
        b.step(-1.0)


def test_lanes_are_a_highway_env_road_network():
    sc = multi_lane_scenario()
    b, _ = _load(sc)
    g = b.road.network.graph
    for e in sc.network.edges:
        lanes = g[e.from_node][e.to_node]
        assert len(lanes) == e.lanes
        for lane in lanes:
            assert lane.length == pytest.approx(e.length)
            assert lane.speed_limit == e.speed_limit
    b.close()
    b.close()


# -- the contract -------------------------------------------------------------------
def test_contract_single_junction():
    out = check_traffic_backend(HighwayEnvBackend, single_junction(demand=900))
    assert out["ended"] > 100


def test_contract_multi_lane_with_lane_changes():
    check_traffic_backend(HighwayEnvBackend, multi_lane_scenario(), duration=200)


def test_contract_grid():
    out = check_traffic_backend(HighwayEnvBackend, manhattan_grid(penetration=0.5), duration=300, determinism_steps=60)
    assert out["inserted"] > 300 and out["ended"] > 5


def test_contract_imported_net(tls_grid):
    out = check_traffic_backend(HighwayEnvBackend, from_sumo(net=tls_grid, duration=300), duration=300)
    assert out["ended"] > 10


def test_mobil_overtakes_a_slow_leader():
    """A fast vehicle closing on a slow one moves to the free lane (MOBIL), and not into an occupied gap."""
    sc = attrs.evolve(multi_lane_scenario(), demand=TripList([(0.0, "W2C", "C2E"), (0.0, "W2C", "C2E")]))
    b, _ = _load(sc)
    # two vehicles on lane 0 of the approach: 13 m/s, 30 m behind one at 2 m/s
    b._vid, b._lane = np.array([0, 1]), np.array([0, 0], np.int32)
    b._pos, b._v = np.array([120.0, 150.0]), np.array([13.0, 2.0])
    b._rp, b._timer = np.repeat(b._rp[:1], 2), np.ones(2)
    b._lane_changes(None)
    assert b._lane.tolist() == [1, 0]
    # the same with lane 1 taken right beside it: no change
    b._vid, b._lane = np.array([0, 1, 2]), np.array([0, 0, 1], np.int32)
    b._pos, b._v = np.array([120.0, 150.0, 121.0]), np.array([13.0, 2.0, 13.0])
    b._rp, b._timer = np.repeat(b._rp[:1], 3), np.ones(3)
    b._lane_changes(None)
    assert b._lane.tolist() == [0, 0, 1]
    b.close()


def test_red_holds_and_yellow_stops_who_can():
    sc = single_junction(demand=900)
    b, _ = _load(sc)
    w = sc.network.edge_index["W2C"]
    for _ in range(120):
        b.set_signal("C", {"W2C": "r", "S2C": "r"})
        b.step(1.0)
    vs = b.vehicles()
    on = vs.edge == w
    assert on.sum() > 20
    # the queue's first vehicle stands about d0 - LENGTH = 5 m before the line, at rest
    assert vs.pos[on].max() == pytest.approx(sc.network.edges[w].length - 5.0, abs=1.5)
    assert np.all(vs.speed[on & (vs.pos > 250)] < 0.5)
    # a yellow now: everybody at rest can stop, nobody crosses
    before = set(vs.id[on].tolist())
    for _ in range(3):
        b.set_signal("C", {"W2C": "y", "S2C": "r"})
        b.step(1.0)
    vs = b.vehicles()
    assert before <= set(vs.id[vs.edge == w].tolist()) | set(np.flatnonzero(~np.isnan(b.trip_log().arrived)))
    assert not (set(vs.id[vs.edge != w].tolist()) & before)
    b.close()


def test_same_seed_same_run_different_seed_different_run():
    def run(seed):
        sim = Simulation(
            single_junction(demand=700, duration=300, penetration=0.5),
            traffic="highway",
            controller="election",
            seed=seed,
            comm="ideal",
        )
        r = sim.run().to_dict()
        return r, sim.trip_log

    (a, la), (b, lb), (c, _) = run(3), run(3), run(4)
    for k in ("inserted", "ended", "mean_travel_time", "mean_action_interval", "messages_sent"):
        assert a[k] == b[k], k
    assert np.array_equal(la.arrived, lb.arrived, equal_nan=True)
    assert a["mean_travel_time"] != c["mean_travel_time"]


# -- agreement with the other backends ------------------------------------------------
def _free_flow_times(name, scenario, rows):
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
            assert len(b.vehicles()) <= 1
        log = b.trip_log()
    finally:
        b.close()
    assert not np.isnan(log.arrived).any()
    return log.arrived - log.inserted


@pytest.mark.parametrize(
    "scenario, origin, destination, spacing",
    [(single_junction(demand=0), "W2C", "C2E", 100.0), (manhattan_grid(), "W1_J01", "J31_E1", 300.0)],
    ids=["junction", "grid-row"],
)
def test_free_flow_travel_time_within_5_percent(scenario, origin, destination, spacing):
    rows = [(spacing * k, origin, destination) for k in range(6)]
    tt = {name: _free_flow_times(name, scenario, rows).mean() for name in ("highway", "ca", "sumo")}
    length = sum(scenario.network.edge(e).length for e in (origin, destination))
    assert tt["highway"] > length / 13.89
    for other in ("ca", "sumo"):
        assert abs(tt["highway"] - tt[other]) / tt[other] <= 0.05, tt


def _saturation_flow(name, red=120.0, window=(10.0, 50.0)):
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
    assert np.all(t > red)
    n = np.sum((t > red + window[0]) & (t <= red + window[1]))
    return n / (window[1] - window[0]) * 3600.0


def test_saturation_flow_is_the_idm_capacity():
    q = _saturation_flow("highway")
    cap = IDMParameters().capacity(13.89)
    assert 0.85 * cap <= q <= 1.05 * cap, (q, cap)
    # below the automaton's: highway-env's drivers keep a 1.5 s time gap (docs/backends.md)
    assert q < _saturation_flow("ca")


def test_grid_p1_and_conservation():
    sc = manhattan_grid(penetration=0.5, duration=600.0)
    trace = io.StringIO()
    sim = Simulation(sc, traffic="highway", controller="election", seed=1, trace=trace, comm="ideal")
    b = sim.traffic
    rows = []
    try:
        while sim.time < sc.duration - 1e-9:
            sim.step()
            c = b.counts()
            rows.append((c.inserted, c.ended, c.running, len(b.vehicles())))
        result = sim.result()
    finally:
        sim.close()
    ins, end, run, present = np.array(rows).T
    assert np.array_equal(ins, end + run) and np.array_equal(run, present)
    assert result.ended > 200
    phase_of = {(j.id, e): k for j in sc.network.junctions for k, p in enumerate(j.phases) for e in p.green}
    shown: dict[str, dict[str, str]] = {}
    for line in trace.getvalue().splitlines():
        rec = json.loads(line)
        if rec["kind"] == "signal":
            shown[rec["junction"]] = rec["state"]
            on = {phase_of[(rec["junction"], e)] for e, c in rec["state"].items() if c != "r"}
            assert len(on) <= 1, rec


# -- the CLI ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "args", [["--scenario", "single-junction"], ["--scenario", "grid", "--duration", "120"]], ids=["junction", "grid"]
)
def test_cli_run(args, capsys):
    assert main(["run", "--traffic", "highway", "--duration", "120", *args, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["traffic"] == "highway" and d["inserted"] > 0


def test_cli_run_imported_net(tls_grid, capsys):
    assert main(["run", "--traffic", "highway", "--net", str(tls_grid), "--duration", "120", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["inserted"] > 0


def test_cli_backend_option_is_checked(capsys):
    assert main(["run", "--traffic", "highway", "--param", "traffic.frequency=-2", "--duration", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "frequency" in err and len(err.strip().splitlines()) == 1
