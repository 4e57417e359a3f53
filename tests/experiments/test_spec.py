"""Experiment specs: the grid, seeds, include points, the TOML form, and every check before a run."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.config import RunConfig
from v2i.errors import ConfigError, IncompatibleBackends, UnknownBackend
from v2i.experiments import Experiment
from v2i.experiments.spec import coerce_value, parse_assignment


def test_product_times_seeds_seed_major():
    exp = Experiment(
        base=RunConfig(duration=30.0), grid={"penetration": [0.0, 0.5], "demand": [300, 600, 900]}, seeds=3
    )
    runs = exp.check()
    assert len(runs) == 2 * 3 * 3
    assert [r.seed for r in runs[:6]] == [0] * 6  # seed-major: every configuration before the next seed
    assert {(r.penetration, r.demand) for r in runs} == {(p, d) for p in (0.0, 0.5) for d in (300.0, 600.0, 900.0)}
    assert len({(r.key(), r.seed) for r in runs}) == len(runs)


def test_include_and_controllers_axis():
    exp = Experiment(
        base=RunConfig(scenario="grid", duration=60.0),
        grid={"equipped_junctions": [0.5, 1.0]},
        controllers=["election", "fixed"],
        include=[{"penetration": 0.0, "controller": "fixed"}],
        seeds=[4, 9],
    )
    configs = exp.configs()
    assert len(configs) == 2 * 2 + 1
    assert configs[-1].controller == "fixed" and configs[-1].penetration == 0.0
    assert exp.swept == ("equipped_junctions", "controller", "penetration")
    assert {r.seed for r in exp.runs()} == {4, 9}


def test_param_axis_goes_into_params():
    exp = Experiment(base=RunConfig(duration=30.0, params={"alpha": 3.0}), grid={"d_min": ["50", "150"]})
    cfgs = exp.check()
    assert [c.param_dict for c in cfgs] == [{"alpha": 3.0, "d_min": 50.0}, {"alpha": 3.0, "d_min": 150.0}]


def test_backend_and_attack_options_go_into_params_and_are_checked_per_backend():
    exp = Experiment(
        base=RunConfig(scenario="grid", comm="ideal", duration=30.0, attack="flood", params={"attack.rate": "5"}),
        grid={"comm.range_m": ["100", "300"], "traffic": ["ca", "sumo"]},
    )
    cfgs = exp.check()
    assert len(cfgs) == 4 and {c.param_dict["comm.range_m"] for c in cfgs} == {"100", "300"}
    assert all(c.param_dict["attack.rate"] == "5" for c in cfgs)
    # An option of one backend only: refused where the configuration's backend has none.
    exp = Experiment(
        base=RunConfig(duration=30.0, params={"traffic.process": "true"}), grid={"traffic": ["sumo", "ca"]}
    )
    with pytest.raises(ConfigError, match="unknown option traffic.process of traffic backend 'ca'"):
        exp.check()


@settings(max_examples=30, deadline=None)
@given(
    pens=st.lists(st.sampled_from([0.0, 0.1, 0.2, 0.5, 0.8, 1.0]), min_size=1, max_size=4, unique=True),
    demands=st.lists(st.integers(0, 1500), min_size=1, max_size=3, unique=True),
    n_seeds=st.integers(1, 4),
)
def test_every_run_once_with_distinct_keys(pens, demands, n_seeds):
    exp = Experiment(grid={"penetration": pens, "demand": demands}, seeds=n_seeds)
    runs = exp.runs()
    assert len(runs) == len(pens) * len(demands) * n_seeds
    assert len({(r.key(), r.seed) for r in runs}) == len(runs)
    assert len({r.key() for r in runs}) == len(pens) * len(demands)


def test_toml_round_trip(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text("""
name = "demo"
seeds = 2
controllers = ["election", "fixed"]

[base]
scenario = "single-junction"
traffic = "ca"
duration = 30

[base.params]
d_min = 80.0

[grid]
penetration = [0.0, 0.5]

[[include]]
penetration = 1.0
controller = "fixed"
""")
    exp = Experiment.from_toml(path)
    assert exp.name == "demo" and exp.seeds == (0, 1)
    assert exp.base.duration == 30.0 and exp.base.param_dict == {"d_min": 80.0}
    assert len(exp.check()) == (2 * 2 + 1) * 2
    assert Experiment.from_dict(exp.to_dict()) == exp


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("seeds = [1, 2\n", "invalid TOML"),
        ("sedes = 3\n", "did you mean 'seeds'"),
        ("[grid]\npenetraton = [0.1]\n", "did you mean 'penetration'"),
        ("[grid]\npenetration = []\n", "no values"),
        ("[grid]\n", "empty"),
        ("[grid]\npenetration = [0.5, 1.5]\n", "penetration must be within \\[0, 1\\], got 1.5"),
        ("[grid]\npenetration = 0.5\n", "must be a list"),
        ("[base]\nseed = 3\n", "must not set 'seed'"),
        ("[base]\nduration = -5\n", "duration must be > 0"),
        ("[grid]\nseed = [1, 2]\n", "the seed is not a grid axis"),
        ("seeds = 0\n", "seeds must be an integer >= 1"),
        ("[grid]\npenetration = [0.5, 0.5]\n", "repeats a value"),
    ],
)
def test_bad_toml_fails_with_a_clear_message(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        Experiment.from_toml(path).check()


def test_missing_file():
    with pytest.raises(ConfigError, match="cannot read experiment file"):
        Experiment.from_toml("/nonexistent/exp.toml")


@pytest.mark.parametrize(
    ("base", "kind", "close"),
    [
        ({"traffic": "sumoo"}, "traffic backend", "sumo"),
        ({"comm": "idael"}, "comm backend", "ideal"),
        ({"controller": "electon"}, "controller", "election"),
    ],
)
def test_unknown_registry_name_suggests_the_closest(base, kind, close):
    exp = Experiment(base=RunConfig(**base), grid={"penetration": [0.0, 0.5]})
    with pytest.raises(UnknownBackend, match=f"unknown {kind} .*did you mean '{close}'"):
        exp.check()


def test_unknown_grid_parameter_suggests_the_closest():
    with pytest.raises(ConfigError, match="unknown parameter 'd_mn'.*did you mean 'd_min'"):
        Experiment(grid={"d_mn": [1.0]})


def test_cross_field_rule_of_v2iparams_is_checked_up_front():
    # min_state_duration > max_state_duration only at one grid point: the sweep must refuse before running.
    exp = Experiment(grid={"min_state_duration": [8.0, 50.0]})
    with pytest.raises(ConfigError, match="min_state_duration .* must not exceed max_state_duration"):
        exp.check()


def test_unknown_base_param_is_refused():
    exp = Experiment(base=RunConfig(params={"alpah": 2.5}))
    with pytest.raises(ConfigError, match="unknown parameter 'alpah'.*did you mean 'alpha'"):
        exp.check()


def test_incompatible_source_is_refused():
    exp = Experiment(base=RunConfig(controller="fixed", source="v2i"))
    with pytest.raises(IncompatibleBackends, match="cannot read source 'v2i'"):
        exp.check()


def test_duplicate_configuration_is_refused():
    exp = Experiment(grid={"penetration": [0.5]}, include=[{"penetration": 0.5}])
    with pytest.raises(ConfigError, match="are the same run"):
        exp.configs()


def test_coerce_and_parse_assignment():
    assert parse_assignment("penetration=0,0.2,0.5") == ("penetration", ["0", "0.2", "0.5"])
    assert parse_assignment("equipped-junctions=0.25,1") == ("equipped_junctions", ["0.25", "1"])
    assert parse_assignment("penetration=") == ("penetration", [])
    with pytest.raises(ConfigError, match="NAME=V1"):
        parse_assignment("penetration")
    assert coerce_value("penetration", "0.2") == 0.2
    assert coerce_value("equipped_junctions", "J0+J5") == ("J0", "J5")
    assert coerce_value("duration", "none") is None
    assert coerce_value("payload_bytes", "40") == 40
    assert math.isinf(coerce_value("connect_distance", "inf"))
    with pytest.raises(ConfigError, match="penetration must be a number"):
        coerce_value("penetration", "lots")
