import numpy as np
import pytest

from v2i.control.base import DetectorReadings, JunctionView, KnownVehicles
from v2i.control.gapout import GapOut
from v2i.errors import ConfigError
from v2i.params import V2IParams
from v2i.scenario import Scenario, TripList
from v2i.scenarios import single_junction
from v2i.simulation import Simulation
from v2i.testing.fakes import FreeFlowTraffic

J = single_junction().network.junctions[0]  # approaches W2C (phase 0), S2C (phase 1)


def view(phase=0, age=20.0, gap=(np.inf, np.inf), count=(0, 0), vehicles=None, clearance=False):
    return JunctionView(
        junction=J,
        t=100.0,
        phase=phase,
        phase_age=age,
        in_clearance=clearance,
        next_phase=None,
        vehicles=vehicles if vehicles is not None else KnownVehicles.empty(),
        source="detectors",
        count=np.array(count, float),
        detectors=DetectorReadings(
            passages=np.zeros(2, np.int64), gap=np.array(gap, float), occupancy=np.zeros(2), window=30.0
        ),
    )


def test_green_held_while_gaps_shorter_than_passage_time_then_gaps_out_to_a_call():
    ctl = GapOut(J, V2IParams(), passage_time=3.0, min_green=10.0)
    assert ctl.decide(view(gap=(1.0, np.inf), count=(2, 1)), 100.0) is None  # vehicles still arriving
    d = ctl.decide(view(gap=(3.0, np.inf), count=(2, 1)), 100.0)  # gap reached: serve the call
    assert d is not None and d.phase == 1


def test_no_switch_before_min_green_nor_without_a_call():
    ctl = GapOut(J, V2IParams(), passage_time=3.0, min_green=10.0)
    assert ctl.decide(view(age=9.0, gap=(9.0, np.inf), count=(0, 3)), 100.0) is None
    assert ctl.decide(view(gap=(9.0, np.inf), count=(0, 0)), 100.0) is None  # rests in green
    assert ctl.decide(view(gap=(9.0, np.inf), count=(0, 3), clearance=True), 100.0) is None


def _kv(approach, distance, speed):
    n = len(approach)
    return KnownVehicles(
        id=np.arange(n, dtype=np.int64),
        approach=np.array(approach),
        distance=np.array(distance, float),
        approaching=np.ones(n, bool),
        speed=np.array(speed, float),
        age=np.zeros(n),
    )


def test_vehicle_sources_extend_on_time_to_stop_line():
    ctl = GapOut(J, V2IParams(), passage_time=3.0)
    # 20 m at 10 m/s: 2 s away on the green approach -> extend
    v = view(count=(1, 1), vehicles=_kv([0, 1], [20.0, 5.0], [10.0, 0.0]))
    assert ctl.decide(attr_no_detectors(v), 100.0) is None
    # 50 m at 10 m/s: 5 s away -> gap out towards the vehicle waiting on approach 1
    v = view(count=(1, 1), vehicles=_kv([0, 1], [50.0, 5.0], [10.0, 0.0]))
    assert ctl.decide(attr_no_detectors(v), 100.0).phase == 1
    # a halting queue on green is being discharged -> extend
    v = view(count=(1, 1), vehicles=_kv([0, 1], [60.0, 5.0], [0.0, 0.0]))
    assert ctl.decide(attr_no_detectors(v), 100.0) is None


def attr_no_detectors(v):
    import attrs

    return attrs.evolve(v, detectors=None, source="perfect")


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"passage_time": -1.0}, "passage_time"),
        ({"min_green": 20.0, "max_green": 10.0}, "max_green"),
        ({"near": 50.0, "far": 20.0}, "far"),
    ],
)
def test_bad_parameters_name_themselves(kw, name):
    with pytest.raises(ConfigError, match=name):
        GapOut(J, V2IParams(), **kw)


def test_timing_is_green_plus_clearance():
    ctl = GapOut(J, V2IParams(), min_green=7.0, max_green=30.0)
    assert ctl.timing.min_state == 10.0 and ctl.timing.max_state == (33.0, 33.0)


def _platoon_scenario():
    """A platoon on W2C (green first) every 5 s for 30 s; one vehicle waits on S2C."""
    net = single_junction().network
    rows = [(float(t), "W2C", "C2E") for t in np.arange(0.0, 30.0, 5.0)] + [(0.0, "S2C", "C2N")]
    return Scenario(name="platoon", network=net, demand=TripList(rows), duration=90.0)


@pytest.mark.parametrize("passage, max_green", [(3.0, 60.0), (6.0, 60.0), (6.0, 30.0)])
def test_gap_out_on_the_loop_in_a_run(passage, max_green):
    sim = Simulation(
        _platoon_scenario(),
        traffic=FreeFlowTraffic(),
        controller="gapout",
        source="detectors",
        controller_options={"passage_time": passage, "min_green": 20.0, "max_green": max_green},
        comm="ideal",
    )
    sim.run()
    head = sim.heads[0]
    end_of_green = head.onsets[1] - head.timing.clearance
    # vehicles cross the loop (40 m before the 300 m stop line, at 13.89 m/s) 5 s apart, the first
    # seen over it at the end of the step t = 19 s, the last at t = 25 + 19 = 44 s
    last_on = 44.0
    if max_green < last_on:  # max-out: the signal head ends the green whatever the detectors say
        assert end_of_green == pytest.approx(max_green)
    elif passage > 5.0:  # the platoon holds the green; the gap after its last vehicle ends it
        assert end_of_green == pytest.approx(last_on + passage, abs=1.0)
    else:  # a 5 s headway is already a gap: the green ends at the first check after min green
        assert 20.0 <= end_of_green <= 19.0 + passage + 1.0
