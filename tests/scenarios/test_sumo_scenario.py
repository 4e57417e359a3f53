"""The user's SUMO files by name, the same way everywhere: ``Simulation``, the TOML spec, ``v2i sweep``, ``v2i run``."""

from __future__ import annotations

import json

import pytest

from v2i.cli import main
from v2i.config import RunConfig
from v2i.errors import ConfigError
from v2i.experiments.spec import Experiment
from v2i.experiments.store import Store
from v2i.scenarios.test_set import shipped_scenarios
from v2i.simulation import Simulation

CROSS = shipped_scenarios()["cross"]
CROSS_DIR = CROSS.parent / "cross"


def test_simulation_by_name_runs_a_sumocfg_and_net_with_routes():
    a = Simulation("sumo", sumocfg=CROSS, comm="ideal", controller="program", duration=30.0)
    assert a.scenario.name == "cross" and a.scenario.sumo is not None
    r = a.run()
    assert r.inserted > 0
    b = Simulation(
        "sumo",
        net_file=CROSS_DIR / "cross.net.xml",
        routes=[str(CROSS_DIR / "cross.rou.xml")],
        comm="ideal",
        controller="program",
        duration=30.0,
    )
    assert b.run().inserted == r.inserted  # the same files, the same vehicles


@pytest.mark.parametrize(
    "settings,words",
    [
        ({"sumocfg": "nowhere.sumocfg"}, ["sumocfg: no such file", "nowhere.sumocfg"]),
        ({"net_file": str(CROSS_DIR / "cross.net.xml"), "routes": ("nope.rou.xml",)}, ["routes", "nope.rou.xml"]),
        ({"sumocfg": str(CROSS), "routes": ("x.rou.xml",)}, ["sumocfg names its own"]),
        ({"routes": ("x.rou.xml",)}, ["needs sumocfg, or net_file"]),
    ],
)
def test_bad_files_are_refused_naming_them(settings, words):
    with pytest.raises(ConfigError) as e:
        Simulation("sumo", **settings)
    for w in words:
        assert w in str(e.value)


def test_a_sumo_file_given_to_another_scenario_says_which_takes_it():
    with pytest.raises(ConfigError, match="sumocfg does not apply to scenario 'grid'.*scenario 'sumo' takes it"):
        Simulation("grid", sumocfg=CROSS)


def test_toml_spec_checks_and_keys_the_files(tmp_path):
    toml = tmp_path / "city.toml"
    toml.write_text(
        f"""
name = "city"
seeds = 1
[base]
scenario = "sumo"
net_file = "{CROSS_DIR / "cross.net.xml"}"
routes = ["{CROSS_DIR / "cross.rou.xml"}"]
traffic = "sumo"
comm = "ideal"
duration = 20
[grid]
controller = ["program", "fixed"]
"""
    )
    exp = Experiment.from_toml(toml)
    runs = exp.check()
    assert len(runs) == 2 and runs[0].routes == (str(CROSS_DIR / "cross.rou.xml"),)
    assert RunConfig(routes=f"{CROSS_DIR}/a.rou.xml,{CROSS_DIR}/b.rou.xml").routes[1].endswith("b.rou.xml")
    # Settings added later stay out of the key of a run that does not give them: stores resume.
    assert "sumocfg" not in RunConfig().to_dict() and "routes" not in RunConfig().to_dict()
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.read_text().replace("cross.rou.xml", "nope.rou.xml"))
    with pytest.raises(ConfigError, match="nope.rou.xml"):
        Experiment.from_toml(bad).check()


def test_sweep_and_run_take_the_files(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    args = ["--sumocfg", str(CROSS), "--traffic", "sumo", "--comm", "ideal", "--duration", "20"]
    code = main(["sweep", *args, "--controller", "program", "--store", str(store), "--quiet", "--sequential"])
    assert code == 0, capsys.readouterr().err
    with Store(store) as s:
        (rec,) = s.records()
    assert rec["scenario"] == "sumo" and rec["sumocfg"] == str(CROSS) and rec["status"] == "done"
    capsys.readouterr()
    assert main(["run", *args, "--controller", "program", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "cross" and out["inserted"] == rec["inserted"]
    assert main(["run", "--sumocfg", str(tmp_path / "none.sumocfg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --sumocfg: no such file {str(tmp_path / 'none.sumocfg')!r}"]
    assert main(["sweep", "--routes", "x.rou.xml", "--store", str(store), "--quiet", "--sequential"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs sumocfg, or net_file" in err[0]
