"""SumoBackend: SUMO runs for real (libsumo from the PyPI wheels), small scenarios."""

from __future__ import annotations

import attrs
import numpy as np
import pytest

from v2i.errors import BackendUnavailable, ConfigError, SimulationError
from v2i.scenario import TripList
from v2i.scenarios import manhattan_grid, single_junction
from v2i.traffic import BACKENDS, make_backend
from v2i.traffic.base import VEHICLE_COLUMNS, TrafficBackend
from v2i.traffic.sumo import EQUIPPED_TYPE, UNEQUIPPED_TYPE, SumoBackend, SumoVehicleType, _vehicle_getters
from v2i.traffic.sumo_build import build, cache_root, network_hash


@pytest.fixture(autouse=True, scope="module")
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("V2I_CACHE_DIR", str(tmp_path_factory.mktemp("sumo-cache")))
        yield


def _load(scenario, seed=0, **kw):
    trips = scenario.realise(np.random.default_rng(seed)).trips
    b = SumoBackend(**kw)
    b.load(scenario, trips, np.random.default_rng(seed + 1))
    return b, trips


def _all(b, junction, color):
    j = b.scenario.network.junction(junction)
    b.set_signal(junction, {e: color for e in j.incoming})


def test_registered_and_protocol():
    assert "sumo" in BACKENDS
    b = make_backend("sumo")
    assert isinstance(b, TrafficBackend)
    assert b.name == "sumo"


def test_cache_is_content_addressed(tmp_path, monkeypatch):
    monkeypatch.setenv("V2I_CACHE_DIR", str(tmp_path))
    assert cache_root() == tmp_path
    net = single_junction().network
    a = build(net)
    mtime = a.net_file.stat().st_mtime_ns
    b = build(single_junction(demand=100).network)  # demand is not part of the network
    assert b.directory == a.directory and b.net_file.stat().st_mtime_ns == mtime
    c = build(single_junction(speed_limit=10.0).network)
    assert c.directory != a.directory
    assert a.directory.name == network_hash(net)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({a.directory.name, c.directory.name})


def test_built_program_is_the_open_loop_cycle():
    import sumolib

    sc = manhattan_grid()
    built = build(sc.network)
    net = sumolib.net.readNet(str(built.net_file), withPrograms=True)
    for j in sc.network.junctions:
        prog = net.getTLS(j.id).getPrograms()["0"]
        phases = prog.getPhases()
        assert [p.duration for p in phases] == [42, 3, 42, 3]
        links = built.meta["links"][j.id]
        for k, e in enumerate(j.incoming):
            mine = [i for i, (le, _) in enumerate(links) if le == e]
            assert mine
            g, y = phases[2 * k].state, phases[2 * k + 1].state
            assert all(g[i] == "G" and y[i] == "y" for i in mine)
            assert all(g[i] == "r" for i in range(len(g)) if i not in mine)


def test_edge_level_connections_match_the_network():
    import sumolib

    sc = manhattan_grid()
    net = sumolib.net.readNet(str(build(sc.network).net_file))
    got = {
        (c.getFrom().getID(), c.getTo().getID()) for e in net.getEdges() for c in e.getOutgoing().values() for c in c
    }
    want = {(sc.network.edges[a].id, sc.network.edges[b].id) for a, b in sc.network.movements}
    assert got == want


def test_picture_of_the_built_grid_is_the_grid():
    """Read back as a user's net, the built grid has the grid's edges, movements and phases."""
    from v2i.scenarios.sumo_picture import sumo_picture

    grid = manhattan_grid()
    a, b = grid.network, sumo_picture(build(grid.network).net_file)
    assert {e.id for e in a.edges} == {e.id for e in b.edges}
    for e in a.edges:
        f = b.edge(e.id)
        assert (f.from_node, f.to_node, f.lanes) == (e.from_node, e.to_node, e.lanes)
        assert f.length == pytest.approx(e.length, abs=0.01)
    assert {(a.edges[i].id, a.edges[k].id) for i, k in a.movements} == {
        (b.edges[i].id, b.edges[k].id) for i, k in b.movements
    }
    for j in a.junctions:
        k = b.junction(j.id)
        assert [set(p.green) for p in k.phases] == [set(p.green) for p in j.phases]
        assert [(p.duration, p.yellow) for p in k.phases] == [(42.0, 3.0), (42.0, 3.0)]


def test_netconvert_failure_is_a_config_error():
    from v2i.scenario import Network, Node, edges_between

    nodes = {"A": Node("A", 0.0, 0.0), "B B": Node("B B", 100.0, 0.0)}
    net = Network(
        nodes=tuple(nodes.values()), edges=tuple(edges_between(nodes, [("e", "A", "B B")], 10.0)), junctions=()
    )
    with pytest.raises(ConfigError, match=r"netconvert failed on the scenario network: .*'B B'"):
        build(net)


def test_states_follow_the_trips_and_the_geometry():
    sc = single_junction(demand=900, penetration=0.5, duration=120)
    b, trips = _load(sc)
    try:
        net = sc.network
        seen = set()
        for _ in range(60):
            b.step(1.0)
            vs = b.vehicles()
            c = b.counts()
            assert c.inserted == c.ended + c.running == int(np.sum(~np.isnan(b.trip_log().inserted)))
            assert len(vs) == c.running
            if not len(vs):
                continue
            assert np.all(np.diff(vs.id) > 0)
            assert np.array_equal(vs.equipped, trips.equipped[vs.id])
            assert np.all(vs.depart_time >= trips.depart[vs.id] - 1e-9)
            assert np.all((vs.speed >= 0) & (vs.speed <= 13.89 + 1e-6))
            assert np.all(vs.edge >= 0)
            for k in range(len(vs)):
                e = net.edges[vs.edge[k]]
                assert -1e-6 <= vs.pos[k] <= e.length + 1e-6
                x, y = e.point_at(vs.pos[k])
                err = np.hypot(x - vs.x[k], y - vs.y[k])
                # on the open road SUMO's lane lies on the edge's line; inside a
                # junction's area (a few metres around the node) it may curve
                inside = vs.pos[k] < 8.0 or vs.pos[k] > e.length - 8.0
                assert err < (6.0 if inside else 0.05)
            seen.update(vs.id.tolist())
        assert b.time == 60.0
        assert len(seen) > 10
    finally:
        b.close()


def test_states_are_what_the_public_getters_read():
    import libsumo

    b, trips = _load(manhattan_grid(duration=60))
    try:
        b.step(40.0)
        vs = b.vehicles()
        assert len(vs) > 20
        veh = libsumo.vehicle
        names = [str(i) for i in vs.id]
        xy = np.array([veh.getPosition(v) for v in names])
        assert np.array_equal(vs.x, xy[:, 0]) and np.array_equal(vs.y, xy[:, 1])
        assert np.array_equal(vs.speed, [veh.getSpeed(v) for v in names])
        idx = b.scenario.network.edge_index
        on_edge = np.array([veh.getLaneID(v).rsplit("_", 1)[0] in idx for v in names])
        assert on_edge.any()
        assert np.array_equal(vs.edge[on_edge], [idx[veh.getRoadID(v)] for v in np.array(names)[on_edge]])
    finally:
        b.close()


def test_getters_without_libsumo_are_the_domain_methods():
    class Vehicle:
        getIDList = getPosition = getSpeed = getLaneID = getLanePosition = staticmethod(lambda *a: None)

    class Traci:  # TraCI's module has the domains only
        vehicle = Vehicle

    assert _vehicle_getters(Traci) == (
        Vehicle.getIDList,
        Vehicle.getPosition,
        Vehicle.getSpeed,
        Vehicle.getLaneID,
        Vehicle.getLanePosition,
        None,  # no lanes' lists: every vehicle's lane is read
    )
    import libsumo

    assert _vehicle_getters(libsumo)[1] is libsumo._libsumo.vehicle_getPosition
    assert _vehicle_getters(libsumo)[5] is libsumo._libsumo.lane_getLastStepVehicleIDs


REQUESTS = [
    frozenset({"edge"}),
    frozenset({"edge", "pos"}),
    frozenset({"speed"}),
    frozenset({"x", "y", "edge", "speed"}),
    VEHICLE_COLUMNS,
]


def _same_rows(vs, full, cols, equipped_only):
    rows = full.equipped if equipped_only else np.ones(len(full), bool)
    assert np.array_equal(vs.id, full.id[rows])
    for name in ("equipped", "depart_time", *cols):
        assert np.array_equal(getattr(vs, name), getattr(full, name)[rows]), name


def test_partial_reads_are_the_full_reads_columns():
    """Every request gives the full read's values, by the lanes' lists or by every vehicle's lane."""
    b, _ = _load(manhattan_grid(penetration=0.5, duration=150))
    try:
        b.step(90.0)
        by_lists = 0
        for _ in range(15):
            b.step(2.0)
            full = b._read(VEHICLE_COLUMNS, False, by_lanes=False)
            running = b.counts().running
            assert len(full) == running and (full.edge >= 0).all()
            by_lists += len(b._lane_ids) <= running
            for cols in REQUESTS:
                for eq in (False, True):
                    for by_lanes in (True, False):
                        _same_rows(b._read(cols, eq, by_lanes=by_lanes), full, cols, eq)
        assert by_lists > 0  # the lanes' lists were used
        # A lane the lists miss (a lane outside the map): every vehicle's lane is read instead.
        b._lane_ids = b._lane_ids[1:]
        b._lane_index = b._lane_index[1:]
        for _ in range(5):
            b.step(2.0)
            full = b._read(VEHICLE_COLUMNS, False, by_lanes=False)
            _same_rows(b._read(frozenset({"edge"}), False), full, {"edge"}, False)
    finally:
        b.close()


def test_reads_are_kept_for_the_step():
    b, _ = _load(manhattan_grid(penetration=0.5, duration=60))
    try:
        b.step(30.0)
        edge = b.vehicles(frozenset({"edge"}))
        assert b.vehicles(frozenset({"edge"})) is edge
        assert np.isnan(edge.speed).all() and np.isnan(edge.x).all()  # not read
        eq = b.vehicles(frozenset({"edge"}), equipped_only=True)
        assert eq is edge  # all rows answer a request for the equipped ones
        full = b.vehicles()
        assert full is not edge and not np.isnan(full.speed).any()
        assert b.vehicles(frozenset({"speed"}), equipped_only=True) is full
        b.step(1.0)
        assert b.vehicles(frozenset({"edge"})) is not edge
    finally:
        b.close()


def test_equipped_vehicles_have_the_equipped_type():
    import libsumo

    sc = single_junction(demand=1200, penetration=0.5, duration=60)
    b, trips = _load(sc, seed=3)
    try:
        b.step(20.0)
        vs = b.vehicles()
        types = [libsumo.vehicle.getTypeID(str(i)) for i in vs.id]
        assert types == [EQUIPPED_TYPE if e else UNEQUIPPED_TYPE for e in trips.equipped[vs.id]]
        assert set(types) == {EQUIPPED_TYPE, UNEQUIPPED_TYPE}
        assert libsumo.vehicletype.getParameter(EQUIPPED_TYPE, "v2i.equipped") == "1"
    finally:
        b.close()


def test_red_holds_vehicles_and_green_releases_them():
    sc = single_junction(demand=600, duration=200)
    b, _ = _load(sc)
    try:
        _all(b, "C", "r")
        assert set(b.signal_state("C")) == {"r"}
        b.step(120.0)
        vs = b.vehicles()
        out = {sc.network.edge_index["C2E"], sc.network.edge_index["C2N"]}
        assert not np.isin(vs.edge, list(out)).any()
        assert b.counts().ended == 0
        # queue standing at the stop line
        assert np.sum(vs.speed < 0.1) >= 10
        b.set_signal("C", {"W2C": "G"})
        assert "G" in b.signal_state("C")
        b.step(60.0)
        vs = b.vehicles()
        assert b.counts().ended > 0 or np.isin(vs.edge, [sc.network.edge_index["C2E"]]).any()
        # the red approach stays held
        assert not np.isin(vs.edge, [sc.network.edge_index["C2N"]]).any()
    finally:
        b.close()


def test_step_is_whole_sumo_steps():
    b, _ = _load(single_junction(demand=100, duration=60))
    try:
        b.step(3.0)
        assert b.time == 3.0
        for bad in (0.5, 0.0, -1.0):
            with pytest.raises(ConfigError, match="multiple of the SUMO step length"):
                b.step(bad)
    finally:
        b.close()


def test_sub_second_step_length():
    sc = single_junction(demand=600, duration=30, step_length=0.5)
    b, _ = _load(sc)
    try:
        b.step(0.5)
        assert b.time == 0.5
        b.step(10.0)
        assert b.time == pytest.approx(10.5)
        assert b.counts().inserted > 0
    finally:
        b.close()


def test_bad_signal_requests():
    b, _ = _load(single_junction(demand=100, duration=60))
    try:
        with pytest.raises(ConfigError, match="unknown junction 'X'.*C"):
            b.set_signal("X", {})
        with pytest.raises(ConfigError, match="'C2E' is not one of its approaches"):
            b.set_signal("C", {"C2E": "G"})
        with pytest.raises(ConfigError, match="colour"):
            b.set_signal("C", {"W2C": "x"})
    finally:
        b.close()


def test_one_libsumo_simulation_per_process():
    a, _ = _load(single_junction(demand=100, duration=60))
    try:
        with pytest.raises(SimulationError, match="one simulation per process"):
            _load(single_junction(demand=100, duration=60))
    finally:
        a.close()
    b, _ = _load(single_junction(demand=100, duration=60))  # free again after close
    b.close()
    b.close()  # twice is fine


def test_sumo_error_mid_run_names_time_and_closes():
    sc = single_junction(demand=0, duration=60)
    # C2N cannot be reached from W2C (the scenario's connections go straight on).
    sc = attrs.evolve(sc, demand=TripList([(0.0, "W2C", "C2E"), (10.0, "W2C", "C2N")]))
    b, _ = _load(sc)
    with pytest.raises(SimulationError, match=r"t=10 s.*no valid route") as err:
        b.step(30.0)
    assert "Vehicle '1'" in str(err.value)
    with pytest.raises(SimulationError, match="not running"):
        b.vehicles()
    c, _ = _load(single_junction(demand=100, duration=60))  # SUMO was closed, a new run may start
    c.close()


def test_gui_needs_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    b = SumoBackend(gui=True)
    sc = single_junction(demand=100, duration=60)
    with pytest.raises(BackendUnavailable, match="display"):
        b.load(sc, sc.realise(np.random.default_rng(0)).trips, np.random.default_rng(0))


def test_same_seed_same_run():
    def run(seed):
        b, _ = _load(single_junction(demand=900, duration=100), seed=seed)
        try:
            _all(b, "C", "G")
            b.step(80.0)
            vs = b.vehicles()
            return vs.id.copy(), vs.pos.copy(), b.trip_log().arrived.copy()
        finally:
            b.close()

    a, c = run(4), run(4)
    for u, w in zip(a, c):
        assert np.array_equal(u, w, equal_nan=True)


def test_vehicle_type_is_validated():
    with pytest.raises(ConfigError, match="sigma"):
        SumoVehicleType(sigma=1.5)
    with pytest.raises(ConfigError, match="accel"):
        SumoVehicleType(accel=0)


def test_net_and_routing_options():
    from v2i.traffic.sumo import SumoNetOptions, SumoRouting

    assert SumoNetOptions().args() == () and SumoRouting().args() == ()
    assert SumoNetOptions(limit_turn_speed=-1, junction_radius=1.5, corner_detail=0).args() == (
        "--junctions.limit-turn-speed",
        "-1",
        "--default.junctions.radius",
        "1.5",
        "--junctions.corner-detail",
        "0",
    )
    assert SumoRouting(adaptation_weight=0.5, pre_period=1.0).args() == (
        "--device.rerouting.adaptation-weight",
        "0.5",
        "--device.rerouting.pre-period",
        "1.0",
    )
    with pytest.raises(ConfigError, match="exclude each other"):
        SumoRouting(adaptation_weight=0.5, adaptation_steps=10)
    with pytest.raises(ConfigError, match="time_to_impatience"):
        SumoBackend(time_to_impatience=-1)
    net = manhattan_grid().network
    assert network_hash(net) == network_hash(net, ())  # no option: the build of every earlier run
    assert network_hash(net, SumoNetOptions(junction_radius=1.5).args()) != network_hash(net)


def test_user_net_refuses_net_options(tmp_path):
    from v2i.resolve import resolve

    built = build(single_junction().network)
    routes = tmp_path / "r.rou.xml"
    routes.write_text('<routes><trip id="a" depart="0" from="W2C" to="C2E"/></routes>\n')
    parts = resolve(
        scenario="sumo",
        traffic="sumo",
        controller="fixed",
        net_file=str(built.net_file),
        routes=str(routes),
        duration=10,
        params={"traffic.net.junction_radius": "1.5"},
    )
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="traffic.net options .junction_radius. apply to the networks v2i builds"):
        parts.traffic.load(parts.scenario, parts.scenario.realise(rng).trips, rng)


def test_adaptation_weight_is_the_same_in_any_process():
    """SUMO keeps its routing average in a static; a weight run after a default run must not inherit it."""
    import subprocess
    import sys

    code = (
        "from v2i import Simulation\n"
        "import sys\n"
        "def run(p):\n"
        "    r = Simulation('grid', traffic='sumo', comm='ideal', controller='fixed', penetration=0.0, seed=1,\n"
        "                   duration=600, params=p).run()\n"
        "    return (r.ended, round(r.mean_travel_time, 6))\n"
        "w = {'traffic.routing.adaptation_weight': 0.5}\n"
        "print(run(w) if sys.argv[1] == 'fresh' else [run({}), run(w)])\n"
    )
    fresh = subprocess.run([sys.executable, "-c", code, "fresh"], capture_output=True, text=True, check=True)
    after = subprocess.run([sys.executable, "-c", code, "after"], capture_output=True, text=True, check=True)
    default, weighted = eval(after.stdout)
    assert weighted == eval(fresh.stdout)
    assert weighted != default  # the setting is honoured: the exponential average routes differently
