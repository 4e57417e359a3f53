"""The run trace: a header, signal and election records, a sample (queues, RSU maps) per step."""

from __future__ import annotations

import io
import json

import numpy as np

from v2i.scenarios import single_junction
from v2i.simulation import Simulation
from v2i.trace import HALTING_SPEED, VERSION


def test_records():
    sc = single_junction(demand=900, duration=100, penetration=0.5)
    buf = io.StringIO()
    sim = Simulation(sc, traffic="ca", controller="election", seed=0, trace=buf, comm="ideal")
    queues, rsu = [], []
    while sim.time < 100 - 1e-9:
        sim.step()
        vs = sim.vehicles()
        slow = np.asarray(vs.speed) < HALTING_SPEED
        queues.append({e: int((slow & (vs.edge == sc.network.edge_index[e])).sum()) for e in ("W2C", "S2C")})
        rsu.append(len(sim.protocol.known_vehicles(0, sim.time).id))
    sim.close()
    recs = [json.loads(line) for line in buf.getvalue().splitlines()]
    head = recs[0]
    assert head["kind"] == "run" and head["version"] == VERSION and head["traffic"] == "ca"
    assert head["junctions"] == {"C": {"incoming": ["W2C", "S2C"], "phases": [["W2C"], ["S2C"]], "equipped": True}}
    samples = [r for r in recs if r["kind"] == "sample"]
    assert [s["t"] for s in samples] == [float(k) for k in range(1, 101)]
    assert [s["queues"] for s in samples] == queues
    assert [s["connected"]["C"] for s in samples] == rsu
    assert max(rsu) > 0 and max(q["W2C"] + q["S2C"] for q in queues) > 0
    assert any(r["kind"] == "election" for r in recs)


def test_no_trace_no_records():
    sim = Simulation(single_junction(duration=10), controller="fixed", comm="ideal")
    sim.run()  # nothing to write: no error, no file


def test_tracing_changes_no_result():
    def run(trace):
        sim = Simulation(
            single_junction(demand=700, duration=200, penetration=0.5),
            traffic="ca",
            controller="election",
            comm="statistical",
            seed=2,
            trace=trace,
        )
        r = sim.run().to_dict()
        r.pop("wall_time_s")
        return r, sim.trip_log

    (a, la), (b, lb) = run(None), run(io.StringIO())
    assert a == b
    assert np.array_equal(la.arrived, lb.arrived, equal_nan=True)
