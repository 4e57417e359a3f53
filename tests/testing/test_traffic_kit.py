"""The traffic conformance kit catches backends that break the contract."""

from __future__ import annotations

import attrs
import numpy as np
import pytest

from v2i.scenarios import single_junction
from v2i.testing import ContractViolation, check_traffic_backend
from v2i.traffic.ca import CellularAutomaton

SC = single_junction(demand=900, duration=200)


class RunsRed(CellularAutomaton):
    def set_signal(self, junction, state):  # shows green whatever it is told
        super().set_signal(junction, {e: "G" for e in state})


class MiscountsEnded(CellularAutomaton):
    def counts(self):
        c = super().counts()
        return attrs.evolve(c, ended=c.ended + (c.running > 0))


class Speeding(CellularAutomaton):
    def vehicles(self):
        vs = super().vehicles()
        return attrs.evolve(vs, speed=vs.speed * 1.5)


class OffItsEdge(CellularAutomaton):
    def vehicles(self):
        vs = super().vehicles()
        return attrs.evolve(vs, y=vs.y + 5.0)


class OwnRandomness(CellularAutomaton):
    def load(self, scenario, trips, rng):
        super().load(scenario, trips, np.random.default_rng())


class LaxSignals(CellularAutomaton):
    def set_signal(self, junction, state):
        try:
            super().set_signal(junction, state)
        except ValueError:
            pass


class ClosesOnce(CellularAutomaton):
    def close(self):
        if getattr(self, "_was_closed", False):
            raise RuntimeError("already closed")
        self._was_closed = True
        super().close()


class ForgetsArrivals(CellularAutomaton):
    def trip_log(self):
        log = super().trip_log()
        arr = log.arrived.copy()
        arr[np.flatnonzero(np.isfinite(arr))[:1]] = np.nan
        return attrs.evolve(log, arrived=arr)


@pytest.mark.parametrize(
    "cls, rule",
    [
        (RunsRed, "red light"),
        (MiscountsEnded, "conservation"),
        (Speeding, "speed"),
        (OffItsEdge, "from edge"),
        (OwnRandomness, "same seed"),
        (LaxSignals, "ConfigError"),
        (ForgetsArrivals, "arrivals"),
    ],
)
def test_kit_names_the_broken_rule(cls, rule):
    with pytest.raises(ContractViolation, match=rule):
        check_traffic_backend(cls, SC)


def test_close_twice_must_be_safe():
    with pytest.raises(RuntimeError):
        check_traffic_backend(ClosesOnce, SC, duration=20)


def test_not_a_backend():
    with pytest.raises(ContractViolation, match="protocol"):
        check_traffic_backend(object, SC)


def test_a_conforming_backend_passes_and_gets_a_summary():
    out = check_traffic_backend(CellularAutomaton, SC)
    assert out["steps"] == 200 and out["inserted"] == out["ended"] + out["running"]
