"""Faults as run options: RSU outages, radio blackouts, broken connections, malformed messages (docs/faults.md)."""

from __future__ import annotations

import io
import json
import pytest

from v2i.cli import main
from v2i.errors import ConfigError
from v2i.faults import Faults, Window
from v2i.simulation import Simulation
from v2i.testing import bad_indicators, conflicting_greens


def _run(params=None, *, protocol="paper", comm="statistical", duration=300, seed=2, scenario="single-junction", **kw):
    buf = io.StringIO()
    r = Simulation(
        scenario, comm=comm, protocol=protocol, duration=duration, seed=seed, params=params or {}, trace=buf, **kw
    ).run()
    return r, [json.loads(line) for line in buf.getvalue().splitlines()]


def _plain(r):
    d = r.to_dict()
    d.pop("wall_time_s")
    d.pop("faults")
    return d


def test_parse_several_windows_and_junctions():
    f = Faults.parse({"rsu_outage": "J3:300-600, J5:0-10.5,J3:700-800", "radio_blackout": "1-2", "disconnect": "9,3"})
    assert f.rsu_outage == (Window(300, 600, "J3"), Window(0, 10.5, "J5"), Window(700, 800, "J3"))
    assert f.radio_blackout == (Window(1, 2),) and f.disconnect == (3.0, 9.0) and f.any
    assert not Faults.parse({"malformed": "0"}).any


@pytest.mark.parametrize(
    "param, message",
    [
        ("J99:100-200", r"rsu_outage: junction 'J99' is not a junction of the scenario \(junctions: C\)"),
        ("C:200-100", r"rsu_outage: window '200-100' must end after it starts \(START < END\), got 'C:200-100'"),
        ("C:100-400", r"rsu_outage: window C:100-400 must lie within the run \[0, 300\] s, got end 400 s"),
        ("C100-200", r"rsu_outage must be JUNCTION:START-END.*got 'C100-200'"),
        ("C:-5-10", r"rsu_outage must be .* START-END in seconds, got 'C:-5-10'"),
    ],
)
def test_bad_outage_is_refused_naming_parameter_value_and_rule(param, message):
    with pytest.raises(ConfigError, match=message):
        Simulation("single-junction", duration=300, params={"rsu_outage": param})


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("radio_blackout", "50", r"radio_blackout must be START-END"),
        ("radio_blackout", "10-400", r"radio_blackout: window 10-400 must lie within the run"),
        ("disconnect", "soon", r"disconnect must be T\[,T...\] \(s\): times in seconds, got 'soon'"),
        ("disconnect", "1,,2", r"no empty item"),
        ("malformed", "-1", r"malformed must be a rate in messages/s, >= 0 and finite, got '-1'"),
        ("malformed", "nan", r"malformed must be a rate"),
    ],
)
def test_bad_fault_values(name, value, message):
    with pytest.raises(ConfigError, match=message):
        Simulation("single-junction", duration=300, params={name: value})


def test_outage_at_a_junction_without_rsu_is_refused():
    with pytest.raises(ConfigError, match=r"junction 'J00' has no RSU in this run \(equipped: J11\)"):
        Simulation("grid", grid_size="2x2", equipped_junctions=("J11",), duration=60, params={"rsu_outage": "J00:1-2"})


def test_cli_exit_2_one_line(capsys):
    code = main(["run", "--duration", "60", "--param", "rsu_outage=C:30-20"])
    assert code == 2
    assert capsys.readouterr().err.splitlines() == [
        "error: rsu_outage: window '30-20' must end after it starts (START < END), got 'C:30-20'"
    ]


def test_outage_falls_back_to_the_program_and_is_traced():
    r, recs = _run({"rsu_outage": "C:100-200"})
    assert r.faults["rsu_outage"] == 1 and r.faults["fallback"] == 1 and r.faults["fallback_s"] == 100.0
    assert r.faults["rsu_outage_lost"] > 0
    faults = [x for x in recs if x["kind"] == "fault"]
    assert faults == [
        {"kind": "fault", "t": 100.0, "fault": "rsu_outage", "start": 100.0, "end": 200.0, "junction": "C"}
    ]
    fb = [x for x in recs if x["kind"] == "fallback"]
    assert [(x["start"], x["end"], x["cause"]) for x in fb] == [
        (100.0, None, "rsu_outage"),
        (100.0, 200.0, "rsu_outage"),
    ]
    # No election within the window, elections before and after it.
    el = [x["t"] for x in recs if x["kind"] == "election"]
    assert not [t for t in el if 100 <= t < 200]
    assert [t for t in el if t < 100] and [t for t in el if t >= 200]
    # The program's states (42 s green + 3 s yellow) from the first switch inside the window on.
    onsets = [x["t"] for x in recs if x["kind"] == "signal" and "G" in x["state"].values() and 100 <= x["t"] <= 200]
    assert len(onsets) >= 2 and all(b - a == pytest.approx(45.0) for a, b in zip(onsets, onsets[1:]))
    assert conflicting_greens(recs) == [] and bad_indicators(r) == []


def test_blackout_loses_every_frame_and_every_equipped_junction_falls_back():
    r, recs = _run({"radio_blackout": "50-80"}, scenario="grid", grid_size="2x2", duration=120)
    assert r.faults["radio_blackout"] == 1 and r.faults["radio_blackout_lost"] > 0
    fb = [x for x in recs if x["kind"] == "fallback" and x["end"] is not None]
    assert sorted(x["junction"] for x in fb) == ["J00", "J01", "J10", "J11"]
    assert {(x["start"], x["end"]) for x in fb} == {(50.0, 80.0)} and r.faults["fallback_s"] == 4 * 30.0
    assert not [x for x in recs if x["kind"] == "election" and 50 <= x["t"] < 80]
    assert conflicting_greens(recs) == [] and bad_indicators(r) == []


def test_disconnect_breaks_the_connection_mid_report_and_the_vehicle_reconnects():
    base, _ = _run()
    r, recs = _run({"disconnect": "60,120,180"})
    assert r.faults["disconnect"] == 3
    broken = [x for x in recs if x["kind"] == "fault" and x["fault"] == "disconnect"]
    assert [x["t"] for x in broken] == [60.0, 120.0, 180.0]
    assert r.connections_opened > base.connections_opened  # the vehicles connected again
    assert bad_indicators(r) == []


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_malformed_messages_are_all_rejected_and_change_nothing(protocol):
    base, _ = _run(protocol=protocol, duration=200)
    r, recs = _run({"malformed": "0.5"}, protocol=protocol, duration=200)
    rejected = {k: v for k, v in r.faults.items() if k.startswith("malformed_rejected.")}
    assert set(rejected) == {
        f"malformed_rejected.{x}" for x in ("wrong_type", "non_finite", "oversize", "unknown_conn")
    }
    assert sum(rejected.values()) == r.faults["malformed_injected"] > 50
    assert (
        len([x for x in recs if x["kind"] == "fault" and x["fault"] == "malformed"]) == r.faults["malformed_injected"]
    )
    # Rejected at the door: the run is the run without them.
    assert _plain(r) == _plain(base)
    assert base.faults == {}


def test_malformed_to_a_down_rsu_are_lost_with_the_rest():
    r, _ = _run({"malformed": "1", "rsu_outage": "C:0-300"}, duration=300)
    rejected = sum(v for k, v in r.faults.items() if k.startswith("malformed_rejected."))
    assert rejected == 0 and r.faults["rsu_outage_lost"] >= r.faults["malformed_injected"] > 0


@pytest.mark.parametrize("traffic", ["ca", "highway"])
def test_every_fault_at_once_on_bsm_and_the_event_radio(traffic):
    r, recs = _run(
        {"rsu_outage": "C:20-40,C:60-70", "radio_blackout": "80-90", "disconnect": "30", "malformed": "0.2"},
        protocol="bsm",
        comm="event",
        traffic=traffic,
        duration=100,
    )
    assert r.faults["rsu_outage"] == 2 and r.faults["radio_blackout"] == 1 and r.faults["fallback"] == 3
    assert r.faults["disconnect"] == 0  # bsm opens no connection: nothing to break
    assert conflicting_greens(recs) == [] and bad_indicators(r) == []


def test_same_seed_same_faults():
    params = {"rsu_outage": "C:50-90", "malformed": "0.3", "disconnect": "40"}
    (a, ra), (b, rb) = _run(params, duration=150), _run(params, duration=150)
    assert _plain(a) == _plain(b) and a.faults == b.faults
    assert [x for x in ra if x["kind"] != "sample"] == [x for x in rb if x["kind"] != "sample"]


def test_faults_in_an_experiment_file_and_as_a_grid_axis(tmp_path):
    from v2i.experiments.spec import Experiment

    p = tmp_path / "e.toml"
    p.write_text(
        'seeds = 1\n[base]\nduration = 60\n[base.params]\nmalformed = 0.5\n[grid]\nrsu_outage = ["C:10-20", "C:30-50"]\n'
    )
    runs = Experiment.from_toml(p).check()
    assert [dict(r.params) for r in runs] == [
        {"malformed": 0.5, "rsu_outage": "C:10-20"},
        {"malformed": 0.5, "rsu_outage": "C:30-50"},
    ]
    p.write_text('[base]\nduration = 60\n[grid]\nrsu_outage = ["C:10-90"]\n')
    with pytest.raises(ConfigError, match=r"rsu_outage: window C:10-90 must lie within the run \[0, 60\] s"):
        Experiment.from_toml(p).check()
