"""TrafficProcess: SUMO in a child process (libsumo from the PyPI wheels), stepped beside the V2I work."""

from __future__ import annotations

import json

import attrs
import numpy as np
import pytest

from v2i.config import RunConfig
from v2i.errors import ConfigError, SimulationError
from v2i.resolve import make_simulation, run_config
from v2i.scenario import TripList
from v2i.scenarios import single_junction
from v2i.traffic import process as process_mod
from v2i.traffic.base import TrafficBackend
from v2i.traffic.process import TrafficProcess
from v2i.traffic.sumo import SumoBackend


@pytest.fixture(autouse=True, scope="module")
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("V2I_CACHE_DIR", str(tmp_path_factory.mktemp("sumo-cache")))
        yield


def _cfg(process: bool, **kw) -> RunConfig:
    base = dict(traffic="sumo", comm="statistical", controller="election", duration=120.0, seed=3)
    base.update(kw)
    return RunConfig(**base, params={"traffic.process": "true"} if process else {})


def _same(a, b) -> None:
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):
        d.pop("wall_time_s")
    assert json.dumps(da, sort_keys=True) == json.dumps(db, sort_keys=True)


def _assert_sumo_runs_here():
    """A run asking for SUMO in its own process runs it in this one."""
    sim = make_simulation(_cfg(True, duration=10.0))
    try:
        assert isinstance(sim.traffic, SumoBackend)
    finally:
        sim.close()


def _load(scenario, seed=0):
    trips = scenario.realise(np.random.default_rng(seed)).trips
    b = TrafficProcess(SumoBackend())
    b.load(scenario, trips, np.random.default_rng(seed + 1))
    return b


def test_a_run_in_a_child_process_is_the_run_in_process(tmp_path):
    a = run_config(_cfg(False), trace=tmp_path / "a.jsonl")
    b = run_config(_cfg(True), trace=tmp_path / "b.jsonl")
    _same(a, b)  # the setting is not in the result either: it changes none
    assert (tmp_path / "a.jsonl").read_text() == (tmp_path / "b.jsonl").read_text()


def test_grid_with_every_junction_deciding_is_the_same():
    kw = dict(scenario="grid", duration=90.0, penetration=0.8, equipped_junctions=1.0)
    _same(run_config(_cfg(False, **kw)), run_config(_cfg(True, **kw)))


def test_the_simulation_drives_the_child_and_the_next_run_reuses_it():
    sim = make_simulation(_cfg(True, duration=30.0))
    assert isinstance(sim.traffic, TrafficProcess) and isinstance(sim.traffic, TrafficBackend)
    proc = sim.traffic._proc
    assert proc.is_alive() and np.isnan(sim.traffic.child_cpu_s)
    sim.run()
    assert sim.traffic.child_cpu_s > 0  # the child's CPU for the run, told when it closed SUMO
    assert proc.is_alive() and any(p is proc for p, _ in process_mod._IDLE)  # waiting for the next run
    again = make_simulation(_cfg(True, duration=30.0))
    try:
        assert again.traffic._proc is proc
    finally:
        again.close()


def test_a_dead_idle_child_is_replaced_and_few_are_kept():
    sc = single_junction(demand=100, duration=60)
    runs = [_load(sc) for _ in range(process_mod.MAX_IDLE + 1)]
    for b in runs:
        b.close()
    assert len(process_mod._IDLE) == process_mod.MAX_IDLE
    dead, _ = process_mod._IDLE[-1]
    dead.kill()
    dead.join()
    b = _load(sc)
    try:
        assert b._proc is not dead and b._proc.is_alive()
    finally:
        b.close()


def test_a_process_that_may_not_start_children_runs_sumo_itself(monkeypatch):
    monkeypatch.setattr(process_mod, "can_start_children", lambda: False)
    _assert_sumo_runs_here()


def test_two_sumo_runs_side_by_side_in_one_process():
    sc = single_junction(demand=600, duration=60)
    a, b = _load(sc, seed=1), _load(sc, seed=1)
    try:
        for _ in range(20):
            a.step(1.0)
            b.step(1.0)
        va, vb = a.vehicles(), b.vehicles()
        assert va.id.size > 0 and a.time == b.time == 20.0
        for col in ("id", "x", "y", "speed", "edge"):
            assert np.array_equal(getattr(va, col), getattr(vb, col), equal_nan=True)
        assert a.counts() == b.counts()
    finally:
        a.close()
        b.close()
    a.close()  # twice is fine


def test_reads_after_a_step_are_the_reads_of_the_backend():
    sc = single_junction(demand=900, duration=60)
    b = _load(sc)
    try:
        b.vehicles(frozenset({"x", "y"}), equipped_only=True)
        b.step(30.0)
        ahead = b.vehicles(frozenset({"x", "y"}), equipped_only=True)  # read by the child after the step
        again = b._call("vehicles", frozenset({"x", "y"}), equipped_only=True)
        full = b.vehicles()  # other arguments: asked for
        assert ahead.id.size > 0 and np.array_equal(ahead.x, again.x) and np.array_equal(ahead.id, again.id)
        assert full.id.size >= ahead.id.size and not np.isnan(full.speed).any()
    finally:
        b.close()


def test_a_bad_signal_request_is_raised_at_the_next_call_that_waits():
    b = _load(single_junction(demand=100, duration=60))
    try:
        b.set_signal("X", {})  # sent without waiting
        with pytest.raises(ConfigError, match="unknown junction 'X'.*C"):
            b.counts()
        assert b.counts().inserted >= 0  # the backend goes on
    finally:
        b.close()


def test_a_bad_signal_request_sent_with_a_step_is_raised_at_the_next_call_that_waits():
    b = _load(single_junction(demand=100, duration=60))
    try:
        b.set_signal("X", {})  # goes with the step
        b.step(1.0)  # returns at once
        with pytest.raises(ConfigError, match="unknown junction 'X'.*C"):
            b.vehicles()
        assert b.time == 0.0  # the step was not run after the failed request
        b.step(1.0)
        assert b.time == 1.0  # the backend goes on
    finally:
        b.close()


def test_a_sumo_error_in_the_child_names_the_time():
    sc = single_junction(demand=0, duration=60)
    # C2N cannot be reached from W2C (the scenario's connections go straight on).
    sc = attrs.evolve(sc, demand=TripList([(0.0, "W2C", "C2E"), (10.0, "W2C", "C2N")]))
    b = _load(sc)
    try:
        b.step(30.0)  # returns at once
        with pytest.raises(SimulationError, match=r"t=10 s.*no valid route"):
            b.vehicles()
    finally:
        b.close()


def test_a_child_that_dies_is_a_simulation_error():
    b = _load(single_junction(demand=100, duration=60))
    b._proc.kill()
    b._proc.join()
    with pytest.raises(SimulationError, match="process ended unexpectedly"):
        b.counts()
    with pytest.raises(SimulationError, match="not running"):
        b.step(1.0)
    with pytest.raises(SimulationError, match="not running"):
        b.set_signal("C", {})  # refused at once, not kept for a message that never goes


def test_process_is_refused_with_the_gui():
    with pytest.raises(ConfigError, match="process=True and gui=True exclude each other"):
        SumoBackend(gui=True, process=True)


def test_the_cli_parameter_is_checked():
    with pytest.raises(ConfigError, match="traffic.process"):
        make_simulation(RunConfig(traffic="sumo", duration=10.0, params={"traffic.process": "maybe"}))


def test_the_child_has_the_environment_of_its_parent(tmp_path, monkeypatch):
    sc = single_junction(demand=100, duration=60)
    _load(sc).close()  # a child started before the change (and the fork server with it)
    cache = tmp_path / "cache"
    monkeypatch.setenv("V2I_CACHE_DIR", str(cache))
    monkeypatch.chdir(tmp_path)
    _load(sc).close()
    assert cache.is_dir() and any(cache.iterdir())  # the net was built in the parent's cache


def test_a_sweep_worker_keeps_sumo_in_process(monkeypatch):
    from v2i.experiments import executors, orphans

    monkeypatch.setattr(process_mod, "_CHILDREN", True)
    monkeypatch.setattr(orphans, "exit_with_sweep", lambda pid: None)
    assert process_mod.can_start_children()
    executors._init_worker(0)  # what each pool worker runs first
    assert not process_mod.can_start_children()
    _assert_sumo_runs_here()


def test_highway_env_in_a_child_process_is_the_same_run():
    pytest.importorskip("highway_env")
    kw = dict(traffic="highway", scenario="grid", duration=60.0, penetration=0.8)
    a, b = run_config(_cfg(False, **kw)), run_config(_cfg(True, **kw))
    _same(a, b)
    assert a.inserted > 0
