"""The OBU application: report clocks."""

import numpy as np
import pytest

from v2i.comm.base import Kind
from v2i.comm.ideal import IdealComm
from v2i.params import V2IParams
from v2i.scenarios import single_junction
from v2i.simulation import Simulation


class _Recording(IdealComm):
    def __init__(self):
        super().__init__()
        self.report_times = []

    def send(self, msgs, t):
        self.report_times.append(msgs["sent"][msgs["kind"] == Kind.REPORT].copy())
        return super().send(msgs, t)


def _phases(report_phase, duration=120.0):
    comm = _Recording()
    sim = Simulation(
        single_junction(demand=600, penetration=1.0, duration=duration),
        traffic="ca",
        comm=comm,
        controller="election",
        params=V2IParams(report_phase=report_phase),
        seed=0,
    )
    sim.run()
    sent = np.concatenate(comm.report_times)
    assert sent.size > 100
    return np.mod(sent, 0.5)


def test_report_clocks_have_phases_of_their_own():
    # About 100 connections, each with its own phase: every fifth of the
    # interval holds some reports (an empty fifth has odds below 1e-8), none
    # holds most, and few reports sit on the application tick.
    ph = _phases("random", duration=300.0)
    counts = np.histogram(ph, bins=5, range=(0, 0.5))[0]
    assert counts.min() > 0 and counts.max() < 0.5 * ph.size
    assert np.mean((ph < 1e-3) | (ph > 0.5 - 1e-3)) < 0.1


def test_tick_reading_puts_every_report_on_the_tick():
    ph = _phases("tick")
    assert np.all((ph < 1e-6) | (ph > 0.5 - 1e-6))


def test_bad_report_phase():
    with pytest.raises(ValueError, match="report_phase"):
        V2IParams(report_phase="sometimes")


def test_compiled_loops_give_the_numpy_run(monkeypatch):
    # The statistical radio loads numba: the map's upsert, the vehicle's tick and the batch
    # election then run compiled. Without them (numpy only) the run is the same, to the trace.
    import io

    from v2i.control import election
    from v2i.protocols.paper import dynamic_map

    def run(use):
        monkeypatch.setattr(dynamic_map, "USE_COMPILED", use)
        monkeypatch.setattr(election, "USE_COMPILED", use)
        trace = io.StringIO()
        sim = Simulation("grid", comm="statistical", controller="election", duration=150, seed=3, trace=trace)
        r = sim.run().to_dict()
        r.pop("wall_time_s")
        return r, trace.getvalue(), dynamic_map.compiled() is not None

    compiled, plain = run(True), run(False)
    assert compiled[2] and not plain[2]  # numba was loaded by the radio
    assert compiled[:2] == plain[:2] and compiled[0]["messages_sent"] > 0
