"""Random valid runs on every traffic and comm backend: P1, conservation, no NaN or negative indicator, determinism.

Scenarios are single junctions of random demand and grids of random size
(``manhattan_grid(rows, cols)``) with random demand, equipped shares,
controllers, protocols, parameters, seeds and faults. Settings: tests/fuzzing.py.
"""

from __future__ import annotations

import io
import json

import attrs
import pytest
from fuzzing import fuzz
from hypothesis import event, given
from hypothesis import strategies as st

from v2i.scenarios import manhattan_grid, single_junction
from v2i.scenarios.manhattan import demand_scale, grid_demand
from v2i.simulation import Simulation
from v2i.testing import bad_indicators, conflicting_greens

TRAFFIC = ("ca", "sumo", "highway")
COMM = ("ideal", "statistical", "event")
CONTROLLERS = ("election", "fixed", "gapout", "maxpressure", "sotl", "webster")


@st.composite
def runs(draw):
    """A random valid run description: (scenario, keywords of Simulation)."""
    duration = float(draw(st.sampled_from([20, 30, 40])))
    penetration = draw(st.floats(0.0, 1.0))
    if draw(st.booleans()):
        sc = single_junction(
            demand=draw(st.floats(0.0, 1500.0)),
            penetration=penetration,
            duration=duration,
            equipped_junctions=draw(st.sampled_from([0.0, 1.0])),
            edge_length=draw(st.sampled_from([120.0, 300.0])),
        )
    else:
        rows, cols = draw(st.integers(2, 3)), draw(st.integers(2, 3))
        sc = manhattan_grid(
            equipped_junctions=draw(st.floats(0.0, 1.0)),
            penetration=penetration,
            duration=duration,
            rows=rows,
            cols=cols,
            spacing=draw(st.sampled_from([100.0, 200.0])),
        )
        scale = draw(st.floats(1.0, 10.0)) * demand_scale(sc.network, rows, cols)
        sc = attrs.evolve(sc, demand=grid_demand(sc.network, scale=scale))
    params = {}
    if draw(st.booleans()):
        params["min_state_duration"] = draw(st.floats(4.0, 20.0))
        params["max_state_duration"] = params["min_state_duration"] + draw(st.floats(0.0, 40.0))
    if draw(st.booleans()):
        params["d_min"] = draw(st.floats(10.0, 200.0))
    if draw(st.booleans()):
        a = draw(st.floats(0.0, duration - 1.0))
        params["radio_blackout"] = f"{a:.3f}-{a + draw(st.floats(0.5, duration - a)):.3f}"
        params["malformed"] = draw(st.floats(0.0, 2.0))
    kw = dict(
        controller=draw(st.sampled_from(CONTROLLERS)),
        protocol=draw(st.sampled_from(("paper", "bsm"))),
        seed=draw(st.integers(0, 2**31)),
        params=params,
    )
    return sc, kw


def _run(sc, traffic, comm, kw):
    buf = io.StringIO()
    r = Simulation(sc, traffic=traffic, comm=comm, trace=buf, **kw).run()
    d = r.to_dict()
    d.pop("wall_time_s")
    return d, [json.loads(line) for line in buf.getvalue().splitlines()]


@pytest.mark.parametrize("traffic", TRAFFIC)
@fuzz(3)
@given(run=runs(), comm=st.sampled_from(COMM))
def test_random_valid_runs_keep_the_invariants(traffic, comm, run):
    """Each traffic backend with a random comm backend (the first example is the simplest run)."""
    sc, kw = run
    event(f"{traffic} x {comm}")  # shown by --hypothesis-show-statistics
    event(f"{sc.name} {len(sc.network.junctions)} junction(s), {kw['protocol']}, {kw['controller']}")
    a, recs = _run(sc, traffic, comm, kw)
    assert conflicting_greens(recs) == []
    assert bad_indicators(a) == []
    b, recs_b = _run(sc, traffic, comm, kw)
    assert a == b
    assert [x for x in recs if x["kind"] != "sample"] == [x for x in recs_b if x["kind"] != "sample"]
