"""from_sumo: a SUMO user's own files run as they are, on scenarios nobody here wrote."""

from __future__ import annotations

import numpy as np
import pytest

from v2i.errors import ConfigError
from v2i.scenarios.from_sumo import from_sumo
from v2i.scenarios.sumo_picture import program_phases
from v2i.scenarios.test_set import generated_networks, shipped_scenarios
from v2i.simulation import Simulation

SHIPPED = shipped_scenarios()


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    return generated_networks(tmp_path_factory.mktemp("nets"))


def _scenario(kind, name, generated, duration=60.0):
    if kind == "shipped":
        return from_sumo(SHIPPED[name], duration=duration, penetration=0.5)
    return from_sumo(net=generated[name], duration=duration, penetration=0.5)


def _allowed_greens(sumo, junction):
    """Per state of the light's programs as SUMO loaded them, the set of links green together."""
    out = [frozenset(i for i, c in enumerate(p.state) if c in "GgO") for p in junction.phases]
    if sumo is not None:
        for logic in sumo.trafficlight.getAllProgramLogics(junction.id):
            out += [frozenset(i for i, c in enumerate(p.state) if c in "GgO") for p in logic.phases]
    return out


def _run_checked(sim):
    """Run to the end checking conservation and P1 (SUMO's shown greens are those of one phase) every step."""
    net = sim.scenario.network
    sumo = sim.traffic._sumo if sim.traffic.name == "sumo" else None
    allowed = {j.id: _allowed_greens(sumo, j) for j in net.junctions}
    while sim.time < sim.scenario.duration - 1e-9:
        sim.step()
        c = sim.traffic.counts()
        assert c.inserted == c.ended + c.running
        if sim.traffic.name == "sumo":
            for j in net.junctions:
                state = sim.traffic.signal_state(j.id)
                green = frozenset(i for i, ch in enumerate(state) if ch in "Gg")
                assert any(green <= a for a in allowed[j.id]), (j.id, state)
    return sim.result()


CASES = [("shipped", n) for n in SHIPPED] + [("generated", n) for n in ("grid", "spider", "random")]
RUNS = [("program", "ideal"), ("election", "ideal"), ("election", "statistical"), ("maxpressure", "ideal")]


@pytest.mark.parametrize("kind,name", CASES, ids=[n for _, n in CASES])
@pytest.mark.parametrize("controller,comm", RUNS, ids=[f"{c}-{m}" for c, m in RUNS])
def test_runs_on_sumo(kind, name, controller, comm, generated):
    sc = _scenario(kind, name, generated)
    sim = Simulation(sc, traffic="sumo", comm=comm, controller=controller, seed=3)
    r = _run_checked(sim)
    sim.close()
    assert r.inserted > 0
    assert r.inserted == r.ended + r.running


def test_program_is_what_bare_sumo_runs():
    """With `program` the lights are SUMO's own: the same arrivals as SUMO on the files, with no election."""
    sc = from_sumo(SHIPPED["cross_demo"], duration=200.0, penetration=0.0)
    sim = Simulation(sc, traffic="sumo", comm="ideal", controller="program", seed=0)
    states = []
    while sim.time < 150:
        sim.step()
        states.append(sim.traffic.signal_state("0"))
    sim.close()
    # the light cycles through its program by itself (v2i never set it)
    assert len(set(states)) >= 4


def test_trace_of_program_is_what_sumo_showed():
    """An actuated program's trace is SUMO's state read back each step, not the static phases of the files."""
    import io
    import json

    from v2i.control.signal import approach_colors

    d = SHIPPED["cross"].parent / "cross"
    sc = from_sumo(
        net=d / "cross.net.xml", routes=d / "cross.rou.xml", additional=d / "cross.tls_opt.add.xml", duration=200.0
    )
    buf = io.StringIO()
    sim = Simulation(sc, traffic="sumo", comm="ideal", controller="program", seed=0, trace=buf)
    (junction,) = sc.network.junctions
    shown, static = [], []
    while sim.time < sc.duration - 1e-9:
        t = sim.time
        for seen, state in (
            (shown, approach_colors(junction, sim.traffic.signal_state(junction.id))),
            (static, sim.heads[0].colors(t)),  # the program as its files give it, which the trace showed before
        ):
            if not seen or seen[-1][1] != state:
                seen.append((t, state))
        sim.step()
    sim.close()
    recs = [json.loads(line) for line in buf.getvalue().splitlines()]
    traced = [(r["t"], r["state"]) for r in recs if r["kind"] == "signal"]
    assert traced == shown and len(traced) > 4
    assert traced != static  # the actuated program stretched or cut its phases


def test_action_interval_of_program_counts_what_sumo_switched():
    """The mean action interval of a light SUMO runs is the gap between the green onsets SUMO made."""
    from v2i.result import action_interval
    from v2i.scenarios.sumo_picture import state_kind

    d = SHIPPED["cross"].parent / "cross"
    sc = from_sumo(
        net=d / "cross.net.xml", routes=d / "cross.rou.xml", additional=d / "cross.tls_opt.add.xml", duration=300.0
    )
    sim = Simulation(sc, traffic="sumo", comm="ideal", controller="program", seed=0)
    (junction,) = sc.network.junctions
    onsets, prev = [], None
    while sim.time < sc.duration - 1e-9:
        state = sim.traffic.signal_state(junction.id)
        if state != prev and state_kind(state) == "g":
            onsets.append(sim.time)
        prev = state
        sim.step()
    static = list(sim.heads[0].onsets)  # the program's own phase starts, as its files give them
    r = sim.result()
    sim.close()
    assert len(onsets) > 4
    assert r.mean_action_interval == pytest.approx(action_interval([onsets]))
    assert r.mean_action_interval != pytest.approx(action_interval([static]))  # the actuated program moved them


def test_picture_of_a_shipped_net():
    sc = from_sumo(SHIPPED["cross_demo"], duration=100.0)
    (j,) = sc.network.junctions
    assert j.id == "0" and len(j.links) == len(j.phases[0].state)
    assert set(j.incoming) == {lk.from_edge for lk in j.links if lk.from_edge}
    assert all(p.yellow == 3.0 and p.all_red == 3.0 for p in j.phases)
    # lane-level connections, turn lanes included
    assert {d for *_, d, _ in sc.network.lane_connections} >= {"s", "l", "r"}


def test_program_starting_with_yellow_gets_its_yellow():
    sc = from_sumo(SHIPPED["fkk_in"], duration=100.0)
    j = sc.network.junction("gneJ21")  # its program starts with yellow, then all-red
    assert all(p.yellow > 0 for p in j.phases)
    assert sum(p.state_duration for p in j.phases) == pytest.approx(3 * (10000 + 6))


def test_yellow_while_another_link_stays_green():
    states = [
        ("yyrr", 3, None, None),
        ("GGrr", 30, None, None),
        ("Gyrr", 3, None, None),
        ("Grrr", 10, None, None),
        ("yrrr", 4, None, None),
        ("rrrr", 1, None, None),
        ("rrGG", 30, None, None),
        ("rryy", 3, None, None),
    ]
    ph = program_phases("x", states)
    assert [(p.state, p.duration, p.yellow, p.all_red) for p in ph] == [
        ("GGrr", 30, 3, 0),
        ("Grrr", 10, 4, 1),
        ("rrGG", 30, 6, 0),
    ]  # the leading yellow wraps to the last


def test_single_phase_light_is_left_alone():
    sc = from_sumo(SHIPPED["bs3d"], duration=120.0, penetration=1.0)
    (j,) = sc.network.junctions
    assert len(j.phases) == 1
    sim = Simulation(sc, traffic="sumo", comm="ideal", controller="election", seed=0)
    seen = set()
    while sim.time < 120:
        sim.step()
        seen.add(sim.traffic.signal_state(j.id))
    sim.close()
    assert len(seen) == 1 and sim.elections == 0


def test_flows_are_expanded_with_the_seed():
    sc = from_sumo(SHIPPED["grid6"], duration=300.0)  # probability flows
    a = sc.realise(np.random.default_rng(1)).trips
    b = sc.realise(np.random.default_rng(1)).trips
    c = sc.realise(np.random.default_rng(2)).trips
    assert np.array_equal(a.depart, b.depart) and [s.name for s in a.specs] == [s.name for s in b.specs]
    assert not np.array_equal(a.depart, c.depart)
    det = from_sumo(SHIPPED["cross"], duration=300.0).realise(np.random.default_rng(0)).trips
    first = [s for s in det.specs if s.name.startswith("1_left.")]  # period 45 from 0, as SUMO expands it
    assert [float(det.depart[k]) for k, s in enumerate(det.specs) if s in first] == [0, 45, 90, 135, 180, 225, 270]


def test_random_trips_where_the_files_have_none(generated):
    sc = from_sumo(net=generated["grid"], duration=300.0)
    a = sc.realise(np.random.default_rng(5)).trips
    b = sc.realise(np.random.default_rng(5)).trips
    assert len(a) > 10 and np.array_equal(a.depart, b.depart)
    assert all(s.edges for s in a.specs)  # validated: every trip has a route


# -- bad input: named file and element, before any run ------------------------------------------


def _cfg(tmp_path, net, routes="", additional=""):
    p = tmp_path / "x.sumocfg"
    p.write_text(
        f'<configuration><input><net-file value="{net}"/>'
        + (f'<route-files value="{routes}"/>' if routes else "")
        + (f'<additional-files value="{additional}"/>' if additional else "")
        + "</input></configuration>"
    )
    return p


def test_missing_file_in_config(tmp_path):
    net = SHIPPED["cross"].parent / "cross" / "cross.net.xml"
    with pytest.raises(ConfigError, match=r"x\.sumocfg: <route-files>: no such file .*nope\.rou\.xml"):
        from_sumo(_cfg(tmp_path, net, routes="nope.rou.xml"))


def test_route_on_unknown_edge(tmp_path):
    net = SHIPPED["cross"].parent / "cross" / "cross.net.xml"
    (tmp_path / "r.rou.xml").write_text(
        '<routes><vehicle id="v0" depart="0"><route edges="1fi nowhere"/></vehicle></routes>'
    )
    with pytest.raises(ConfigError, match=r"r\.rou\.xml: vehicle 'v0' uses edge 'nowhere'"):
        from_sumo(_cfg(tmp_path, net, routes="r.rou.xml"))


def test_unknown_vehicle_type(tmp_path):
    net = SHIPPED["cross"].parent / "cross" / "cross.net.xml"
    (tmp_path / "r.rou.xml").write_text('<routes><trip id="t" type="lorry" depart="0" from="1fi" to="3fo"/></routes>')
    with pytest.raises(ConfigError, match=r"r\.rou\.xml: <trip id='t'>: unknown vehicle type 'lorry'"):
        from_sumo(_cfg(tmp_path, net, routes="r.rou.xml"))


def test_empty_route_file(tmp_path):
    net = SHIPPED["cross"].parent / "cross" / "cross.net.xml"
    (tmp_path / "r.rou.xml").write_text("<routes/>")
    with pytest.raises(ConfigError, match=r"r\.rou\.xml: the route file holds no vehicle"):
        from_sumo(_cfg(tmp_path, net, routes="r.rou.xml"))


def test_program_with_conflicting_greens(tmp_path):
    d = SHIPPED["cross"].parent / "cross"
    n = len(from_sumo(SHIPPED["cross"], duration=10).network.junctions[0].links)
    (tmp_path / "bad.add.xml").write_text(
        f'<additional><tlLogic id="0" type="static" programID="bad" offset="0">'
        f'<phase duration="30" state="{"G" * n}"/></tlLogic></additional>'
    )
    with pytest.raises(ConfigError, match=r"bad\.add\.xml: traffic light '0', phase 0 .* conflict"):
        from_sumo(net=d / "cross.net.xml", routes=d / "cross.rou.xml", additional=tmp_path / "bad.add.xml")


def test_cli_runs_a_sumocfg_and_refuses_bad_files(tmp_path, capsys):
    import json

    from v2i.cli import main

    assert (
        main(
            [
                "run",
                "--sumocfg",
                str(SHIPPED["cross_demo"]),
                "--traffic",
                "sumo",
                "--controller",
                "program",
                "--duration",
                "60",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "cross_demo" and out["controller"] == "program" and out["inserted"] > 0
    net = SHIPPED["cross"].parent / "cross" / "cross.net.xml"
    (tmp_path / "r.rou.xml").write_text('<routes><trip id="t" type="lorry" depart="0" from="1fi" to="3fo"/></routes>')
    assert main(["run", "--net", str(net), "--routes", str(tmp_path / "r.rou.xml"), "--traffic", "sumo"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "r.rou.xml" in err[0] and "'lorry'" in err[0]


# -- a net alone (scenario `net`, `--net FILE`): the file as it is, randomTrips.py's demand ----------------


def test_net_alone_runs_the_file_as_it_is(generated):
    from v2i.scenarios import build
    from v2i.scenarios.from_sumo import RandomTripsTool

    sc = build("net", net_file=str(generated["grid"]), duration=120.0, equipped_junctions=["A0", "B1"])
    assert sc.sumo is not None and sc.sumo.net == generated["grid"] and not sc.sumo.routes
    assert isinstance(sc.demand, RandomTripsTool) and sc.demand.rate is None
    assert sc.realise(np.random.default_rng(0)).equipped_junctions == {"A0", "B1"}
    rated = build("net", net_file=str(generated["grid"]), duration=3600.0, demand=200.0)
    assert rated.demand.rate == 200.0
    assert len(rated.realise(np.random.default_rng(0)).trips) == pytest.approx(200, abs=2)


def test_net_alone_refuses_bad_input(generated, tmp_path):
    from v2i.scenarios import build

    with pytest.raises(ConfigError, match=r"equipped_junctions: unknown traffic light id\(s\) \['Z9'\].*A0"):
        build("net", net_file=str(generated["grid"]), equipped_junctions=["A0", "Z9"])
    with pytest.raises(ConfigError, match=r"nope\.net\.xml"):
        build("net", net_file=str(tmp_path / "nope.net.xml"))
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id='a' from=")
    with pytest.raises(ConfigError, match=r"bad\.net\.xml: not a"):
        build("net", net_file=str(bad))


def test_cli_net_alone(generated, capsys):
    import json

    from v2i.cli import main

    args = ["run", "--net", str(generated["grid"]), "--traffic", "sumo", "--controller", "program"]
    assert main([*args, "--duration", "60", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "program" and out["inserted"] > 0
    assert out["inserted"] == out["ended"] + out["running"]
