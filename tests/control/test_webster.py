import math

import numpy as np
import pytest

from v2i.control.webster import Webster, WebsterParams, webster_cycle, webster_greens, window_flows
from v2i.errors import ConfigError
from v2i.params import V2IParams
from v2i.scenarios import manhattan_grid, single_junction
from v2i.simulation import Simulation
from v2i.testing.fakes import FreeFlowTraffic


def test_cycle_and_splits_follow_the_formula():
    y = np.array([0.3, 0.2])
    assert webster_cycle(y, 4.0) == pytest.approx((1.5 * 8 + 5) / 0.5)  # 34 s
    g = webster_greens(y, WebsterParams(min_cycle=10.0), clearance=3.0)
    eff = (34.0 - 8.0) * y / 0.5
    assert g == pytest.approx(eff + 4.0 - 3.0)
    assert (g + 3.0).sum() == pytest.approx(34.0)  # the states add up to the cycle
    assert webster_cycle(np.array([0.6, 0.5]), 4.0) == math.inf


def test_single_junction_from_its_demand():
    sc = single_junction(demand=600.0)
    ctl = Webster(sc.network.junctions[0], V2IParams(), scenario=sc)
    assert ctl.flows.tolist() == pytest.approx([600.0, 600.0])
    # y = 600/1800 per phase, Y = 2/3: C0 = (1.5*8 + 5) / (1/3) = 51 s, equal splits
    assert ctl.cycle == pytest.approx(51.0)
    assert ctl.greens[0] == pytest.approx(ctl.greens[1])


def test_bounds_and_oversaturation():
    sc = single_junction(demand=1000.0)  # Y = 1.11 >= 1
    ctl = Webster(sc.network.junctions[0], V2IParams(), scenario=sc)
    assert ctl.cycle == pytest.approx(120.0)
    sc = single_junction(demand=50.0)  # C0 = 18.4 s < min_cycle
    ctl = Webster(sc.network.junctions[0], V2IParams(), scenario=sc, min_cycle=40.0)
    assert ctl.cycle == pytest.approx(40.0)
    with pytest.raises(ConfigError, match="max_cycle"):
        WebsterParams(min_cycle=90.0, max_cycle=60.0)
    with pytest.raises(ConfigError, match="lost_time"):
        WebsterParams(lost_time=-1.0)


def test_grid_flows_conserve_the_demand():
    sc = manhattan_grid()
    bounds, flows = window_flows(sc)
    assert bounds.tolist() == [0.0, 900.0, 1800.0]
    idx = sc.network.edge_index
    entries = [e.id for e in sc.network.edges if e.from_node[0] in "WESN"]
    # every trip enters on its origin edge: the entry edges carry the border zones' trips
    for w, b in enumerate(bounds[:-1]):
        block_rates = sum(
            blk.count / (blk.end - blk.begin) * 3600.0
            for blk in sc.demand.blocks
            if blk.begin <= b < blk.end and set(blk.origins) <= set(entries)
        )
        assert flows[w, [idx[x] for x in entries]].sum() == pytest.approx(block_rates)
    assert (flows[1] >= flows[0] - 1e-9).all()  # the second window is the busier one


def test_open_loop_plan_is_what_the_light_runs():
    sc = single_junction(demand=600.0, duration=200.0)
    sim = Simulation(sc, traffic=FreeFlowTraffic(), controller="webster", comm="ideal")
    sim.run()
    ctl = sim.controllers[0]
    states = np.diff(sim.heads[0].onsets)
    assert states.tolist() == pytest.approx(
        list(ctl.timing.max_state) * (len(states) // 2) + list(ctl.timing.max_state[: len(states) % 2])
    )
    assert sim.source == "none"
