"""SUMO's depart attributes on the cellular automaton: parsing, placement on a lane, and a run."""

from __future__ import annotations

import numpy as np
import pytest

from v2i.errors import ConfigError
from v2i.rng import Streams
from v2i.scenarios.from_sumo import from_sumo
from v2i.scenarios.sumo_demand import VehicleSpec
from v2i.scenarios.test_set import shipped_scenarios
from v2i.traffic import ca_depart as d
from v2i.traffic.ca import CellularAutomaton


def _spec(name="v", **attrs):
    return VehicleSpec(
        name=name, vtype="DEFAULT_VEHTYPE", edges=(), origin="a", destination="b", attrs=tuple(attrs.items())
    )


def test_rules_of_sumo_defaults_are_none():
    assert d.depart_rules(None) is None
    assert d.depart_rules([_spec(), _spec(departSpeed="0", departPos="base", departLane="first")]) is None


def test_rules_parse_every_sumo_value():
    specs = [
        _spec(departSpeed="max", departPos="last", departLane="free"),
        _spec(departSpeed="13.89", departPos="-20", departLane="1"),
        _spec(departSpeed="random", departPos="random_free", departLane="random"),
        _spec(departSpeed="avg"),
        _spec(departSpeed="desired", departPos="free", departLane="allowed"),
    ]
    r = d.depart_rules(specs)
    assert r.special.all() and r.needs_draws
    assert r.speed_kind.tolist() == [d.SPEED_MAX, d.SPEED_GIVEN, d.SPEED_RANDOM, d.SPEED_AVG, d.SPEED_DESIRED]
    assert r.speed_value[1] == pytest.approx(13.89)
    assert r.pos_kind.tolist() == [d.POS_LAST, d.POS_GIVEN, d.POS_RANDOM_FREE, d.POS_BASE, d.POS_FREE]
    assert r.pos_value[1] == -20.0
    assert r.lane_kind.tolist() == [d.LANE_FREE, d.LANE_GIVEN, d.LANE_RANDOM, d.LANE_BEST, d.LANE_FREE]
    assert r.lane_value[1] == 1
    # a configuration's --default.departspeed applies where a vehicle gives none
    r = d.depart_rules([_spec(), _spec(departSpeed="0")], d.config_defaults(("--default.departspeed", "max")))
    assert r.speed_kind.tolist() == [d.SPEED_MAX, d.SPEED_ZERO] and not r.needs_draws


def test_sumo_defaults_follow_its_version():
    assert d.sumo_defaults("1.28.0") == {"departSpeed": "avg", "departLane": "best_prob"}
    assert d.sumo_defaults("1.20.0") == {"departSpeed": "0", "departLane": "first"}
    # the configuration's own defaults win over SUMO's
    assert d.config_defaults(("--default.departlane", "free"), "1.28.0") == {"departSpeed": "avg", "departLane": "free"}
    assert d.depart_rules([_spec()], d.sumo_defaults("1.20.0")) is None


@pytest.mark.parametrize(
    ("attr", "value", "rule"),
    [("departSpeed", "fast", "not a number"), ("departSpeed", "-1", ">= 0"), ("departLane", "1.5", "lane index")],
)
def test_bad_values_name_the_vehicle(attr, value, rule):
    with pytest.raises(ConfigError, match=rf"vehicle 'car7': {attr}='{value}'.*{rule}"):
        d.depart_rules([_spec("car7", **{attr: value})])


def _lane(fronts=(), speeds=None, length=100, prot=0):
    speeds = [0] * len(fronts) if speeds is None else speeds
    return d.LaneOccupancy(np.array(fronts, np.int64), np.array(speeds, np.int64), [0], [length], [prot], 15)


def test_place_on_an_empty_lane():
    occ = _lane()
    assert occ.place(0, d.POS_BASE, 0.0, 0.5, 27, False, 0.0) == (14, 27)
    assert occ.place(0, d.POS_LAST, 0.0, 0.5, 27, False, 0.0) == (99, 27)  # SUMO: at the lane's end
    assert occ.place(0, d.POS_GIVEN, 20.0, 0.5, 5, False, 0.0) == (39, 5)  # front at 20 m
    assert occ.place(0, d.POS_GIVEN, -10.0, 0.5, 5, False, 0.0) == (79, 5)  # 10 m before the end
    assert occ.place(0, d.POS_RANDOM, 0.0, 0.5, 0, False, 0.999) == (99, 0)
    assert (
        d.LaneOccupancy(np.zeros(0), np.zeros(0), [0], [10], [0], 15).place(0, d.POS_BASE, 0, 0.5, 0, False, 0) is None
    )


def test_place_behind_traffic():
    occ = _lane([40], [3])  # one vehicle, front at cell 40: it takes cells 26..40
    # base: 11 free cells ahead of the front at 14; a fixed speed above that waits, "max" is lowered
    assert occ.place(0, d.POS_BASE, 0.0, 0.5, 27, False, 0.0) is None
    assert occ.place(0, d.POS_BASE, 0.0, 0.5, 27, True, 0.0) == (14, 11)
    # last: as close behind as the speed is safe; no room at that speed: wait
    assert occ.place(0, d.POS_LAST, 0.0, 0.5, 5, False, 0.0) == (20, 5)
    assert occ.place(0, d.POS_LAST, 0.0, 0.5, 27, True, 0.0) is None
    # free: the lane's start is taken (vehicle 2 at 20), so the stretch after the most downstream one
    occ.add(20, 0)
    assert occ.place(0, d.POS_FREE, 0.0, 0.5, 27, True, 0.0) == (99, 27)
    assert occ.count(0) == 2
    # a given position on another vehicle waits
    assert occ.place(0, d.POS_GIVEN, 15.0, 0.5, 0, False, 0.0) is None


def test_departures_on_the_automaton():
    """The files' departSpeed is honoured at insertion; without attributes nothing changes."""
    scenario = from_sumo(shipped_scenarios()["cross"], duration=60.0)  # its flows: departSpeed="13.89"
    streams = Streams.from_seed(0)
    trips = scenario.realise(streams.demand).trips
    ca = CellularAutomaton()
    ca.load(scenario, trips, streams.traffic)
    assert ca._rules is not None and not ca._rules.needs_draws
    vs = ca.vehicles()
    assert vs.id.size > 0 and (vs.speed > 13.0).all()  # in at (about) 13.89 m/s, not from rest
    ca.close()


def test_entries_follow_the_lane_connections():
    """A vehicle entering the next edge takes a lane its own lane connects to, where one serves its next turn."""
    scenario = from_sumo(shipped_scenarios()["ramp"], duration=120.0)
    net = scenario.network
    idx = net.edge_index
    first = np.concatenate([[0], np.cumsum([e.lanes for e in net.edges])[:-1]])
    reach: dict[int, set[int]] = {}
    for a, la, b, lb, _d, _s in net.lane_connections:
        reach.setdefault(int(first[idx[a]] + la), set()).add(int(first[idx[b]] + lb))
    streams = Streams.from_seed(0)
    ca = CellularAutomaton(lane_change_prob=0.0)  # a lane change before the move would hide the lane it left from
    ca.load(scenario, scenario.realise(streams.demand).trips, streams.traffic)
    followed = fallback = 0
    for _ in range(120):
        before = dict(zip(ca._vid.tolist(), ca._lane.tolist()))
        ca.step(1.0)
        for row, (vid, lane) in enumerate(zip(ca._vid.tolist(), ca._lane.tolist())):
            old = before.get(vid)
            if old is None or ca._lane_edge[old] == ca._lane_edge[lane]:
                continue
            if lane in reach.get(old, ()):
                followed += 1
                continue
            # otherwise none of the lanes its lane reaches serves its next turn
            serves = ca._g_allowed[ca._gpool[ca._rp[row]]]
            reached = [
                x - ca._lane_first[ca._lane_edge[lane]]
                for x in reach.get(old, ())
                if ca._lane_edge[x] == ca._lane_edge[lane]
            ]
            assert not any(serves[w] for w in reached)
            fallback += 1
    ca.close()
    assert followed > 50 and followed > 5 * fallback
