"""Presets (v2i.presets): resolution, recording, errors, and the preset applied on a real SUMO run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from v2i import Simulation
from v2i.cli import main
from v2i.config import RunConfig
from v2i.errors import ConfigError
from v2i.presets import PRESETS, check_preset, preset_traffic_params
from v2i.resolve import resolve
from v2i.traffic.sumo import EQUIPPED_TYPE, SumoVehicleType


def test_check_preset_names_the_valid_ones():
    assert check_preset(None) is None
    assert check_preset("paper2016") == "paper2016"
    with pytest.raises(ConfigError, match=r"unknown preset 'paper2017' \(presets: paper2016\).*paper2016"):
        check_preset("paper2017")
    with pytest.raises(ConfigError, match="preset must be a preset name"):
        check_preset(3)


def test_a_preset_sets_only_traffic_physics():
    for preset in PRESETS.values():
        for backend, params in preset.traffic.items():
            assert params, backend
            for name in params:  # traffic.X names: never a controller's, the radio's or V2IParams'
                assert not name.startswith(("comm.", "protocol.")), name


def test_resolve_applies_the_preset_and_explicit_params_win():
    parts = resolve(scenario="grid", traffic="sumo", controller="fixed", preset="paper2016")
    b = parts.traffic
    assert parts.preset == "paper2016"
    assert b.vehicle_type == SumoVehicleType(speed_dev=0.0, emergency_decel=4.5)
    assert (b.net.limit_turn_speed, b.net.junction_radius, b.net.corner_detail) == (-1.0, 1.5, 0)
    assert (b.routing.adaptation_weight, b.routing.pre_period) == (0.5, 1.0)
    assert (b.time_to_teleport, b.time_to_impatience) == (300.0, 300.0)
    parts = resolve(
        scenario="grid",
        traffic="sumo",
        preset="paper2016",
        params={"traffic.time_to_teleport": "-1", "traffic.vehicle_type.speed_dev": "0.1"},
    )
    b = parts.traffic
    assert b.time_to_teleport == -1.0  # the explicit value
    assert b.vehicle_type == SumoVehicleType(speed_dev=0.1, emergency_decel=4.5)  # fields of one group merged
    whole = SumoVehicleType(sigma=0.0)
    b = resolve(scenario="grid", traffic="sumo", preset="paper2016", traffic_options={"vehicle_type": whole}).traffic
    assert b.vehicle_type is whole  # a whole group given wins over the preset's fields
    assert resolve(scenario="grid", traffic="sumo").preset is None


def test_the_automaton_takes_its_calibrated_values():
    parts = resolve(scenario="grid", traffic="ca", preset="paper2016")
    assert parts.traffic.dawdle_prob == 0.18
    assert (
        resolve(
            scenario="grid", traffic="ca", preset="paper2016", params={"traffic.dawdle_prob": "0.1"}
        ).traffic.dawdle_prob
        == 0.1
    )
    assert resolve(scenario="grid", traffic="ca").traffic.dawdle_prob == 0.1
    r = Simulation("grid", traffic="ca", controller="fixed", penetration=0.0, duration=600, preset="paper2016").run()
    assert r.preset == "paper2016"
    plain = Simulation("grid", traffic="ca", controller="fixed", penetration=0.0, duration=600).run()
    assert (r.ended, r.mean_travel_time) != (plain.ended, plain.mean_travel_time)  # the preset moved the physics


def test_preset_errors():
    with pytest.raises(ConfigError, match="unknown preset 'paper'"):
        resolve(scenario="grid", traffic="sumo", preset="paper")
    with pytest.raises(ConfigError, match="preset 'paper2016' has no settings for traffic backend 'highway'"):
        preset_traffic_params("paper2016", "highway")
    from v2i.traffic.sumo import SumoBackend

    with pytest.raises(ConfigError, match="applies to a traffic backend given by name"):
        resolve(scenario="grid", traffic=SumoBackend(), preset="paper2016")


def test_runconfig_records_the_preset_and_keeps_old_keys():
    plain = RunConfig(scenario="grid", traffic="sumo")
    assert "preset" not in plain.to_dict()  # stores written before presets keep their keys
    cfg = RunConfig(scenario="grid", traffic="sumo", preset="paper2016")
    assert cfg.to_dict()["preset"] == "paper2016"
    assert cfg.key() != plain.key()
    assert RunConfig.from_dict(cfg.to_dict()) == cfg


def test_cli_unknown_preset_exits_2_with_one_line(capsys):
    code = main(["run", "--traffic", "sumo", "--preset", "paper2061", "--duration", "10"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and "paper2016" in err


def test_sumo_run_reads_the_preset_back_from_libsumo():
    libsumo = pytest.importorskip("libsumo")
    for preset, turn_capped in ((None, True), ("paper2016", False)):
        parts = resolve(scenario="grid", traffic="sumo", controller="fixed", penetration=0.5, preset=preset)
        sc = parts.scenario
        rng = np.random.default_rng(0)
        b = parts.traffic
        b.load(sc, sc.realise(rng).trips, rng)
        try:
            internal = [lane for lane in libsumo.lane.getIDList() if lane.startswith(":")]
            speeds = np.array([libsumo.lane.getMaxSpeed(lane) for lane in internal])
            # SUMO 1.0's turn-speed cap slows turns inside junctions; the 2016 nets had none.
            assert bool((speeds < 13.0).any()) == turn_capped
            emergency = libsumo.vehicletype.getEmergencyDecel(EQUIPPED_TYPE)
            if preset is None:
                assert emergency == 9.0
                assert float(libsumo.simulation.getOption("time-to-teleport")) == -1
            else:
                assert emergency == 4.5
                assert float(libsumo.simulation.getOption("time-to-teleport")) == 300
                assert float(libsumo.simulation.getOption("time-to-impatience")) == 300
                assert float(libsumo.simulation.getOption("device.rerouting.adaptation-weight")) == 0.5
                assert float(libsumo.simulation.getOption("device.rerouting.pre-period")) == 1
        finally:
            b.close()


def test_preset_is_in_the_result_and_json(capsys):
    pytest.importorskip("libsumo")
    r = Simulation("single-junction", traffic="sumo", controller="fixed", duration=30, preset="paper2016").run()
    assert r.preset == "paper2016"
    assert r.traffic_extra["net"] == {"limit_turn_speed": -1.0, "junction_radius": 1.5, "corner_detail": 0}
    assert r.traffic_extra["vehicle_type"]["emergency_decel"] == 4.5
    code = main(["run", "--traffic", "sumo", "--controller", "fixed", "--duration", "30", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["preset"] is None
    assert "net" not in d["traffic_extra"] and "emergency_decel" not in d["traffic_extra"]["vehicle_type"]


def test_sweep_store_records_the_preset(tmp_path, capsys):
    pytest.importorskip("libsumo")
    from v2i.experiments.store import Store

    db = tmp_path / "s.sqlite"
    code = main(
        [
            "sweep",
            "--traffic",
            "sumo",
            "--controller",
            "fixed",
            "--preset",
            "paper2016",
            "--duration",
            "20",
            "--seeds",
            "1",
            "--sequential",
            "--quiet",
            "--store",
            str(db),
        ]
    )
    assert code == 0, capsys.readouterr().err
    with Store(db) as s:
        (row,) = list(s.rows())
    assert row["config"]["preset"] == "paper2016" and row["result"]["preset"] == "paper2016"


def test_reproduce_runs_every_configuration_under_the_preset():
    from v2i.experiments.reproduce import experiment

    exp = experiment("grid", traffic="sumo", seeds=1, quick=True, preset="paper2016")
    assert {cfg.preset for cfg in exp.configs()} == {"paper2016"}
    assert {cfg.preset for cfg in experiment("grid", traffic="sumo", seeds=1, quick=True).configs()} == {None}
