"""The closed loop: conservation, determinism, P1, P2, P4, on every traffic model."""

import io
import json

import numpy as np
import pytest

from v2i.config import RunConfig
from v2i.errors import ConfigError, IncompatibleBackends
from v2i.params import V2IParams
from v2i.result import CONTRACT_KEYS
from v2i.scenarios import single_junction
from v2i.resolve import run_config
from v2i.simulation import Simulation
from v2i.testing.fakes import FreeFlowTraffic


def _traffic(name):
    return FreeFlowTraffic() if name == "fake" else name


TRAFFIC = ["fake", "ca"]


def _comparable(r):
    d = r.to_dict()
    d.pop("wall_time_s")
    return d


@pytest.mark.parametrize("traffic", TRAFFIC)
def test_conservation_at_every_step(traffic):
    sim = Simulation(single_junction(900, 0.5, duration=200), traffic=_traffic(traffic), seed=3, comm="ideal")
    while sim.time < 200:
        sim.step()
        c = sim.traffic.counts()
        assert c.inserted == c.ended + c.running
        assert c.running == len(sim.traffic.vehicles())
    sim.close()


@pytest.mark.parametrize("traffic", TRAFFIC)
def test_same_seed_same_result_other_seed_other_result(traffic):
    def run(seed):
        return _comparable(
            Simulation(
                single_junction(700, 0.5, duration=200), traffic=_traffic(traffic), seed=seed, comm="ideal"
            ).run()
        )

    a, b, c = run(5), run(5), run(6)
    assert a == b
    assert a != c


@pytest.mark.parametrize("traffic", TRAFFIC)
def test_p4_penetration_zero_election_equals_fixed_cycle(traffic):
    def run(controller):
        buf = io.StringIO()
        r = Simulation(
            single_junction(800, 0.0, duration=300),
            traffic=_traffic(traffic),
            controller=controller,
            seed=11,
            trace=buf,
            comm="ideal",
        ).run()
        signals = [json.loads(line) for line in buf.getvalue().splitlines()]
        return r, [s for s in signals if s["kind"] == "signal"]

    (e, es), (f, fs) = run("election"), run("fixed")
    for key in ("inserted", "ended", "running", "waiting", "mean_travel_time", "mean_action_interval"):
        assert getattr(e, key) == getattr(f, key), key
    assert es == fs
    assert f.mean_action_interval == 45.0


@pytest.mark.parametrize("traffic", TRAFFIC)
def test_p1_in_the_loop_and_state_durations(traffic):
    params = V2IParams(min_state_duration=8, max_state_duration=45)
    buf = io.StringIO()
    sim = Simulation(
        single_junction(1000, 1.0, duration=400),
        traffic=_traffic(traffic),
        params=params,
        seed=2,
        trace=buf,
        comm="ideal",
    )
    sim.run()
    recs = [json.loads(line) for line in buf.getvalue().splitlines()]
    signals = [r for r in recs if r["kind"] == "signal"]
    assert signals and any(r["kind"] == "election" for r in recs)
    for r in signals:
        assert sum(c in "Gy" for c in r["state"].values()) <= 1
    gaps = np.diff(sim.heads[0].onsets)
    assert gaps.size > 2
    assert gaps.min() >= 8 - 1e-9 and gaps.max() <= 45 + 1e-9


@pytest.mark.parametrize("traffic", TRAFFIC)
def test_p2_unequipped_vehicles_pass_like_anyone(traffic):
    r = Simulation(single_junction(600, 0.5, duration=400), traffic=_traffic(traffic), seed=1, comm="ideal").run()
    assert r.mean_travel_time_unequipped is not None and r.mean_travel_time_equipped is not None
    assert r.ended > 0
    sim = Simulation(single_junction(600, 0.5, duration=400), traffic=_traffic(traffic), seed=1, comm="ideal")
    sim.run()
    log = sim.trip_log
    unequipped_ended = np.sum(~np.isnan(log.arrived) & ~sim.trips.equipped)
    assert unequipped_ended > 0.3 * r.ended


def test_unequipped_junction_runs_open_loop():
    sim = Simulation(
        single_junction(900, 1.0, duration=300, equipped_junctions=0), traffic=FreeFlowTraffic(), comm="ideal", seed=0
    )
    r = sim.run()
    assert r.equipped_junctions == 0 and r.mean_action_interval == 45.0
    assert r.connections_opened == 0 and r.tcp_delay_mean is None


def test_run_config_gives_contract_keys():
    r = run_config(RunConfig(duration=60, seed=1)).to_dict()
    for key in CONTRACT_KEYS:
        assert key in r
    assert r["scenario"] == "single-junction" and r["traffic"] == "ca" and r["controller"] == "election"


def test_incompatible_source_is_refused_naming_both():
    with pytest.raises(IncompatibleBackends, match="fixed.*v2i"):
        Simulation(single_junction(), traffic=FreeFlowTraffic(), controller="fixed", source="v2i", comm="ideal")


def test_unknown_controller_parameter():
    with pytest.raises(ConfigError, match="unknown parameter 'gap'"):
        run_config(RunConfig(duration=10, params={"gap": "2"}))


@pytest.mark.parametrize("scenario", ["single", "grid"])
def test_batched_election_gives_the_same_run_as_per_junction_decisions(scenario, monkeypatch):
    from v2i.scenarios import manhattan_grid

    def run(batch):
        monkeypatch.setattr(Simulation, "batch_decisions", batch)
        sc = (
            single_junction(900, 0.8, duration=300)
            if scenario == "single"
            else manhattan_grid(penetration=0.8, duration=300)
        )
        buf = io.StringIO()
        r = Simulation(sc, traffic="ca", seed=4, trace=buf, comm="ideal").run()
        return _comparable(r), buf.getvalue()

    (a, ta), (b, tb) = run(True), run(False)
    assert a == b and ta == tb
    assert '"election"' in ta


class _Recording:
    """A real traffic backend that records what the Simulation asks of ``vehicles`` (columns, equipped rows only)."""

    def __init__(self, backend):
        self._backend = backend
        self.asked = set()

    def __getattr__(self, name):
        return getattr(self._backend, name)

    def vehicles(self, columns=None, *, equipped_only=False):
        self.asked.add((columns, equipped_only))
        return self._backend.vehicles(columns, equipped_only=equipped_only)


@pytest.mark.parametrize(
    "settings, asked",
    [
        (dict(controller="maxpressure"), {(frozenset({"edge"}), False)}),  # counts over whole edges
        (
            dict(controller="maxpressure", controller_options={"queue": "halting"}),
            {(frozenset({"edge", "speed"}), False)},
        ),
        (dict(controller="maxpressure", controller_options={"far": 150.0}), {(frozenset({"edge", "pos"}), False)}),
        (dict(controller="gapout"), {(frozenset({"edge", "pos"}), False)}),  # loops and counts, no speed
        (dict(controller="sotl"), {(frozenset({"edge", "pos"}), False)}),
        (dict(controller="maxpressure", source="perfect"), {(None, False)}),
        # the radio and the protocol: the equipped vehicles only, the columns the protocol reads
        (dict(controller="election", comm="ideal"), {(frozenset({"x", "y", "edge", "speed"}), True)}),
        (dict(controller="election", comm="ideal", protocol="bsm"), {(frozenset({"x", "y", "speed"}), True)}),
        (dict(controller="election", comm="ideal", trace=io.StringIO()), {(None, False)}),  # the samples: all
        (dict(controller="fixed"), set()),  # open loop: nothing read
    ],
)
def test_the_run_asks_the_backend_for_what_it_reads(settings, asked):
    from v2i.scenarios import manhattan_grid
    from v2i.traffic import make_backend

    traffic = _Recording(make_backend("ca"))
    Simulation(manhattan_grid(penetration=0.5, duration=20), traffic=traffic, seed=1, **settings).run()
    assert traffic.asked == asked


def test_a_protocol_that_does_not_declare_its_reads_gets_every_column():
    from v2i.protocols.paper.protocol import PaperProtocol
    from v2i.scenarios import manhattan_grid
    from v2i.traffic import make_backend

    class MyPaper(PaperProtocol):  # a subclass may read more in its own observe
        pass

    traffic = _Recording(make_backend("ca"))
    sc = manhattan_grid(penetration=0.5, duration=20)
    Simulation(sc, traffic=traffic, seed=1, controller="election", comm="ideal", protocol=MyPaper()).run()
    assert traffic.asked == {(None, True)}


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_the_protocol_is_told_the_run_duration(protocol):
    from v2i.protocols import make_protocol

    told = []
    p = make_protocol(protocol)
    expect = p.expect_duration
    p.expect_duration = lambda d: (told.append(d), expect(d))
    sim = Simulation(single_junction(duration=12), controller="election", comm="ideal", protocol=p)
    assert told == [12.0] and p._budget.total == 24  # 0.5 s ticks
    sim.close()


def test_a_protocol_reading_an_unknown_column_is_refused():
    from v2i.protocols.paper.protocol import PaperProtocol

    class Typo(PaperProtocol):
        reads = frozenset({"x", "heading"})

    with pytest.raises(ConfigError, match=r"reads unknown vehicle column\(s\) \['heading'\]"):
        Simulation(single_junction(duration=10), controller="election", comm="ideal", protocol=Typo())


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_reading_only_what_the_protocol_reads_changes_no_result(protocol):
    """On SUMO, the protocol as it declares its reads, and as a subclass that reads every column."""
    from v2i.protocols import make_protocol
    from v2i.scenarios import manhattan_grid

    def run(p):
        sc = manhattan_grid(penetration=0.8, duration=120)
        return _comparable(
            Simulation(sc, traffic="sumo", comm="statistical", controller="election", seed=5, protocol=p).run()
        )

    builtin = make_protocol(protocol)
    reads_all = type("ReadsAll", (type(builtin),), {})()  # defines no reads of its own
    assert run(make_protocol(protocol)) == run(reads_all)


def test_a_backend_without_the_read_arguments_is_asked_for_everything():
    r = Simulation(single_junction(duration=30), traffic=FreeFlowTraffic(), controller="maxpressure").run()
    assert r.inserted > 0


@pytest.mark.parametrize("traffic", ["ca", "sumo"])
def test_reading_only_what_the_controllers_read_changes_no_result(traffic):
    """Max-pressure and gap-out on detectors as they declare their reads, and as subclasses that read everything."""
    from v2i.control.gapout import GapOut
    from v2i.control.maxpressure import MaxPressure
    from v2i.scenarios import manhattan_grid

    class ReadsAllMaxPressure(MaxPressure):  # a subclass may read more: it is given everything
        pass

    class ReadsAllGapOut(GapOut):
        pass

    def run(controller):
        buf = io.StringIO()
        sc = manhattan_grid(penetration=0.0, duration=120)
        r = Simulation(sc, traffic=traffic, controller=controller, seed=3, trace=buf).run()
        untraced = Simulation(sc, traffic=traffic, controller=controller, seed=3).run()
        assert _comparable(untraced) == _comparable(r)
        d = _comparable(r)
        del d["controller"]  # the name, a class for the subclasses
        return d, buf.getvalue().replace(r.controller, "?")

    assert run("maxpressure") == run(ReadsAllMaxPressure)
    assert run("gapout") == run(ReadsAllGapOut)


class _Counted:
    """A comm backend recorded: its ``advance`` calls and what each one delivered."""

    def __init__(self, advance):
        self._advance, self.calls, self.delivered = advance, 0, []

    def advance(self, until):
        d = self._advance(until)
        self.calls += 1
        if d.messages.size or d.events.size:
            self.delivered.append((until, d.messages.tobytes(), d.events.tobytes()))
        return d


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_skipping_the_empty_pumps_delivers_the_same(protocol, monkeypatch):
    """With the statistical model's ``next_due`` the loop calls ``advance`` less, and gets the same deliveries."""
    from v2i.scenarios import manhattan_grid
    from v2i import simulation

    def run(skip):
        if not skip:
            monkeypatch.setattr(simulation, "next_due_of", lambda comm: None)  # every advance called
        sim = Simulation(
            manhattan_grid(penetration=0.8, duration=60), traffic="ca", comm="statistical", seed=3, protocol=protocol
        )
        rec = _Counted(sim.comm.advance)
        sim.comm.advance = rec.advance  # an instance attribute: next_due_of would refuse the bound, so
        sim.comm.next_due = sim.comm.next_due  # the bound is set beside it (what a wrapper keeping it does)
        r = sim.run()
        monkeypatch.undo()
        return _comparable(r), rec

    (a, ra), (b, rb) = run(True), run(False)
    assert a == b
    assert ra.delivered == rb.delivered and len(ra.delivered) > 50
    assert ra.calls < 0.6 * rb.calls


class _Model:
    def advance(self, until):
        return None

    def next_due(self):
        return 1.0


def test_the_bound_is_used_only_where_it_speaks_for_advance():
    from v2i.simulation import next_due_of

    m = _Model()
    assert next_due_of(m) == m.next_due
    assert next_due_of(object()) is None
    lossy = type("Lossy", (_Model,), {"advance": lambda self, until: None})()  # its own advance, no bound
    assert next_due_of(lossy) is None
    w = _Model()
    w.advance = lambda until: None  # a wrapper of the instance's advance
    assert next_due_of(w) is None
    w.next_due = lambda: 0.0
    assert next_due_of(w) == w.next_due
