import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from v2i.control.base import JunctionView, KnownVehicles
from v2i.control.maxpressure import MaxPressure, pressures
from v2i.errors import ConfigError
from v2i.params import V2IParams
from v2i.scenario import ConstantHeadway, Flow, Scenario
from v2i.scenarios import single_junction
from v2i.simulation import Simulation

J = single_junction().network.junctions[0]  # W2C (phase 0) -> C2E, S2C (phase 1) -> C2N
STRAIGHT = np.array([[1.0, 0.0], [0.0, 1.0]])


def view(queue, out_queue=None, turning=STRAIGHT, phase=0, clearance=False, count=None, out_count=None):
    """A view whose queues are ``queue``/``out_queue``; every vehicle halts unless ``count``/``out_count`` say more."""
    count = queue if count is None else count
    out_count = out_queue if out_count is None else out_count
    return JunctionView(
        junction=J,
        t=50.0,
        phase=phase,
        phase_age=30.0,
        in_clearance=clearance,
        next_phase=None,
        vehicles=KnownVehicles.empty(),
        source="perfect",
        queue=np.array(queue, float),
        out_queue=None if out_queue is None else np.array(out_queue, float),
        count=np.array(count, float),
        out_count=None if out_count is None else np.array(out_count, float),
        turning=turning,
    )


def test_serves_the_phase_with_the_larger_pressure():
    ctl = MaxPressure(J, V2IParams())
    assert ctl.decide(view([2, 5], [0, 0]), 50.0).phase == 1
    assert ctl.decide(view([5, 2], [0, 0]), 50.0) is None  # the current phase is the largest: hold
    assert ctl.decide(view([3, 3], [0, 0]), 50.0) is None  # a tie keeps the current phase


def test_downstream_queue_counts_against_a_movement():
    ctl = MaxPressure(J, V2IParams())
    # approach 0 has the longer queue but its exit is full: 6 - 5 = 1 < 3 - 0
    assert pressures(view([6, 3], [5, 0]), 2, np.array([0, 1])).tolist() == [1.0, 3.0]
    assert ctl.decide(view([6, 3], [5, 0]), 50.0).phase == 1


@given(st.lists(st.floats(0, 50), min_size=2, max_size=2), st.lists(st.floats(0, 50), min_size=2, max_size=2))
def test_choice_is_the_argmax_of_upstream_minus_downstream(q, o):
    ctl = MaxPressure(J, V2IParams())
    w = np.array(q) - STRAIGHT @ np.array(o)
    d = ctl.decide(view(q, o, phase=0), 50.0)
    assert (d is not None and d.phase == 1) == (w[1] > w[0])


def test_unknown_downstream_is_upstream_only():
    ctl = MaxPressure(J, V2IParams())
    assert ctl.decide(view([1, 4], None), 50.0).phase == 1


def test_a_queue_that_creeps_forward_still_counts():
    # approach 0: 6 vehicles creeping up its queue (faster than 0.1 m/s), none halting;
    # approach 1: 4 halting. Varaiya's queue is the vehicles on the link: hold phase 0.
    creeping = view(queue=[0, 4], out_queue=[0, 0], count=[6, 4], out_count=[0, 0])
    assert pressures(creeping, 2, np.array([0, 1])).tolist() == [6.0, 4.0]
    assert MaxPressure(J, V2IParams()).decide(creeping, 50.0) is None
    # the earlier reading (halting vehicles only) sees approach 0 empty and switches
    assert pressures(creeping, 2, np.array([0, 1]), "halting").tolist() == [0.0, 4.0]
    assert MaxPressure(J, V2IParams(), queue="halting").decide(creeping, 50.0).phase == 1


def test_downstream_vehicles_moving_or_not_count_against_a_movement():
    # exit of approach 0 holds 5 vehicles, 1 of them halting
    v = view(queue=[6, 3], out_queue=[1, 0], out_count=[5, 0])
    assert pressures(v, 2, np.array([0, 1])).tolist() == [1.0, 3.0]
    assert pressures(v, 2, np.array([0, 1]), "halting").tolist() == [5.0, 3.0]


def test_bad_parameters():
    with pytest.raises(ConfigError, match="queue"):
        MaxPressure(J, V2IParams(), queue="moving")
    with pytest.raises(ConfigError, match="max_green"):
        MaxPressure(J, V2IParams(), min_green=20.0, max_green=5.0)
    with pytest.raises(ConfigError, match="min_green"):
        MaxPressure(J, V2IParams(), min_green=-1.0)


def _one_approach_run(**options):
    # demand on S2C only: phase 0 (W2C) is green first
    sc = Scenario(
        name="one-approach",
        network=single_junction().network,
        duration=300.0,
        demand=ConstantHeadway([Flow(origin="S2C", destination="C2N", rate=900.0)]),
    )
    sim = Simulation(
        sc, traffic="ca", controller="maxpressure", source="perfect", comm="ideal", controller_options=options
    )
    sim.run()
    return sim.heads[0]


def test_in_a_run_the_only_queued_approach_gets_and_keeps_the_green():
    # halting vehicles only: the free-flowing exit holds no queue, so the green stays
    head = _one_approach_run(queue="halting")
    assert len(head.onsets) == 2 and head.phase == 1
    assert head.onsets[1] < 45.0  # before the fixed cycle would have switched


def test_in_a_run_vehicles_on_the_exit_count_against_the_only_approach():
    # Varaiya's reading: the exit's vehicles (moving ones included) count against the
    # movement, so when the exit holds more than the approach the empty phase wins for
    # min_green; the approach still gets the green first and most of the time
    head = _one_approach_run()
    on = np.array(head.onsets + [300.0])
    served = sum(b - a for k, (a, b) in enumerate(zip(on[:-1], on[1:])) if k % 2 == 1)
    assert head.onsets[1] < 45.0 and len(head.onsets) > 2
    assert served > 0.6 * (300.0 - head.onsets[1])
