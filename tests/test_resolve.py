"""The one resolver: every entry point gives the same verdict on the same configuration."""

import math

import pytest

from v2i import control, traffic
from v2i.cli import main
from v2i.comm import IdealComm
from v2i.config import RunConfig
from v2i.control.sources import SOURCES
from v2i.errors import ConfigError, IncompatibleBackends, UnknownBackend
from v2i.experiments.spec import Experiment
from v2i.params import V2IParams
from v2i.resolve import check_output_path, check_time_grid, resolve
from v2i.scenarios import single_junction
from v2i.simulation import Simulation

COMBOS = [(c, s, t) for c in control.CONTROLLERS for s in SOURCES for t in traffic.BACKENDS]


def _python(controller, source, backend):
    try:
        sim = Simulation("single-junction", traffic=backend, controller=controller, source=source, duration=1.0)
    except (ConfigError, UnknownBackend, IncompatibleBackends) as e:
        return "refused", str(e)
    sim.close()
    return "accepted", None


def _check(controller, source, backend):
    exp = Experiment(
        base=RunConfig(traffic=backend, controller=controller, source=source, duration=1.0), grid={"penetration": [0.5]}
    )
    try:
        exp.check()
    except (ConfigError, UnknownBackend, IncompatibleBackends) as e:
        return "refused", str(e)
    return "accepted", None


def _cli(capsys, controller, source, backend):
    code = main(
        ["run", "--traffic", backend, "--controller", controller, "--source", source, "--duration", "1", "--json"]
    )
    out, err = capsys.readouterr()
    if code == 0:
        return "accepted", None
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    return "refused", err.strip()[len("error: ") :]


def test_simulation_takes_run_settings_only_with_a_scenario_name():
    with pytest.raises(ConfigError, match="duration applies to a scenario given by name"):
        Simulation(single_junction(), duration=10.0)


@pytest.mark.parametrize("controller, source, backend", COMBOS)
def test_every_entry_point_gives_the_same_verdict(capsys, controller, source, backend):
    py = _python(controller, source, backend)
    sweep = _check(controller, source, backend)
    cli = _cli(capsys, controller, source, backend)
    assert py == sweep, (py, sweep)
    assert py[0] == cli[0], (py, cli)
    if py[0] == "refused":
        assert cli[1] == py[1]
    # the verdict itself: a controller reads exactly the sources it declares, on every backend
    factory = control.CONTROLLERS.get(controller)
    assert (py[0] == "accepted") == (source in factory.sources)


@pytest.mark.parametrize("controller", ["gapout", "maxpressure", "sotl"])
def test_sweep_accepts_the_detectors_source_that_run_accepts(controller):
    # Experiment.check() used to add a 'detectors' need that no traffic backend declares.
    runs = Experiment(base=RunConfig(controller=controller, duration=30.0), grid={"penetration": [0.5]}).check()
    assert runs[0].controller == controller
    assert resolve(runs[0]).source == "detectors"


def test_a_scenario_name_builds_the_scenario():
    sim = Simulation("single-junction")
    assert sim.scenario.name == "single-junction" and sim.scenario.duration == 600.0


@pytest.mark.parametrize("value", [42, 3.5, ["single-junction"]])
def test_a_scenario_of_the_wrong_type_is_a_config_error(value):
    with pytest.raises(ConfigError, match=r"scenario must be a Scenario or a scenario name \(single-junction"):
        Simulation(value)


def test_an_unknown_scenario_name_suggests_the_closest():
    with pytest.raises(UnknownBackend, match="did you mean 'single-junction'"):
        Simulation("single_junction")


def test_params_as_a_mapping_is_checked_and_used():
    sim = Simulation(single_junction(), params={"d_min": 80})
    assert sim.params.d_min == 80.0
    sim = Simulation(single_junction(), comm="ideal", params={"d_min": "80", "comm.range_m": "110"})
    assert sim.params.d_min == 80.0 and sim.comm.range_m == 110.0
    with pytest.raises(ConfigError, match="did you mean 'd_min'"):
        Simulation(single_junction(), params={"dmin": 80})
    with pytest.raises(ConfigError, match="d_min must be > 0"):
        Simulation(single_junction(), params={"d_min": -1})


@pytest.mark.parametrize("value", [5, "d_min=80", 1.0])
def test_params_of_the_wrong_type_is_a_config_error(value):
    with pytest.raises(ConfigError, match=r"params must be a V2IParams, a mapping"):
        Simulation(single_junction(), params=value)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"traffic": 3}, ["traffic must be a traffic backend name (ca, sumo", "got 3"]),
        ({"comm": object()}, ["comm must be a comm backend name (ideal"]),
        ({"controller": 7}, ["controller must be a controller name (fixed"]),
        ({"source": 1}, ["source must be an information source name (v2i"]),
        ({"seed": -1}, ["seed must be an integer >= 0, got -1"]),
        ({"seed": 1.5}, ["seed must be an integer >= 0, got 1.5"]),
        ({"controller_options": [1]}, ["controller_options must be a mapping"]),
        ({"trace": 5}, ["trace must be a path or a text file"]),
    ],
)
def test_arguments_of_the_wrong_type_are_config_errors(kw, words):
    with pytest.raises(ConfigError) as e:
        Simulation(single_junction(), **kw)
    for w in words:
        assert w in str(e.value)


def test_ideal_comm_range_must_be_a_number():
    with pytest.raises(ConfigError, match="range_m must be a number > 0.*got '100'"):
        IdealComm(range_m="100")


def test_v2iparams_unknown_field_suggests_the_closest():
    with pytest.raises(ConfigError, match=r"unknown parameter 'dmin' of V2IParams .*did you mean 'd_min'\?"):
        V2IParams(dmin=80)
    with pytest.raises(ConfigError, match="keyword arguments only"):
        V2IParams(80)


def test_runconfig_unknown_field_suggests_the_closest():
    with pytest.raises(ConfigError, match="did you mean 'penetration'"):
        RunConfig(penetraton=0.5)


def test_controller_options_are_checked_against_the_controllers_parameters():
    sim = Simulation(single_junction(), controller="gapout", controller_options={"min_green": "9"})
    assert sim._options == {"min_green": 9.0}
    with pytest.raises(ConfigError, match="unknown parameter 'min_gren'"):
        Simulation(single_junction(), controller="gapout", controller_options={"min_gren": 9})


def test_a_user_factory_is_accepted():
    from v2i.control.fixed import FixedCycle

    sim = Simulation(single_junction(duration=10), controller=FixedCycle)
    assert sim.controller_name == "FixedCycle" and sim.source == "none"
    sim.close()


def test_time_grid_rule():
    check_time_grid(600.0, 0.5)
    check_time_grid(30.0, 0.1)  # 300 steps, whatever the float rounding
    with pytest.raises(ConfigError, match="must not exceed duration"):
        check_time_grid(30.0, 100.0)
    with pytest.raises(ConfigError, match=r"whole number of traffic steps .* 81 steps make 29.97 s, 82 steps 30.34 s"):
        check_time_grid(30.0, 0.37)


def test_output_path_checks(tmp_path):
    assert check_output_path(tmp_path / "t.jsonl", "trace") == tmp_path / "t.jsonl"
    assert not (tmp_path / "t.jsonl").exists()  # checking writes nothing
    with pytest.raises(ConfigError, match="does not exist"):
        check_output_path(tmp_path / "missing" / "t.jsonl", "trace")
    with pytest.raises(ConfigError, match="is a folder"):
        check_output_path(tmp_path, "trace")
    existing = tmp_path / "old.jsonl"
    existing.write_text("keep")
    check_output_path(existing, "trace")
    assert existing.read_text() == "keep"


def test_resolve_takes_a_runconfig_and_keywords_alike():
    a = resolve(RunConfig(controller="fixed", penetration=0.2, duration=60.0, seed=4))
    b = resolve(controller="fixed", penetration=0.2, duration=60.0, seed=4)
    assert (a.controller_name, a.source, a.seed, a.scenario.duration, a.scenario.penetration) == (
        b.controller_name,
        b.source,
        b.seed,
        b.scenario.duration,
        b.scenario.penetration,
    )
    with pytest.raises(ConfigError, match="did you mean 'penetration'"):
        resolve(penetraton=0.2)


def test_same_seed_same_result_through_every_entry_point():
    from v2i.resolve import run_config

    a = run_config(RunConfig(duration=60.0, seed=2, penetration=0.5)).to_dict()
    b = Simulation("single-junction", duration=60.0, seed=2, penetration=0.5).run().to_dict()
    for k in ("inserted", "ended", "mean_travel_time", "messages_sent"):
        assert a[k] == b[k] or (isinstance(a[k], float) and math.isclose(a[k], b[k], rel_tol=0, abs_tol=0))


def test_short_reprs():
    from v2i import comm, traffic
    from v2i.scenarios import manhattan_grid

    objs = [
        Simulation(single_junction(duration=10)),
        single_junction(),
        manhattan_grid(),
        *(traffic.make_backend(n) for n in traffic.BACKENDS.names()),
        *(comm.make_backend(n) for n in ("ideal", "statistical", "event")),
    ]
    for o in objs:
        assert len(repr(o)) < 200, repr(o)
    assert repr(single_junction()).startswith("Scenario('single-junction', 1 junctions")


def test_a_second_run_says_why_not():
    from v2i.errors import V2IError

    sim = Simulation(single_junction(duration=10))
    sim.run()
    with pytest.raises(V2IError, match="has run already.*Build a new Simulation"):
        sim.run()


def test_help_shows_defaults_and_where_options_apply(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: ca)" in out and "(default: election)" in out and "(default: 0)" in out
    assert "not the grid" in out and "applies to net only" in out


def test_one_default_radio_for_run_simulation_sweep_and_demo():
    from v2i.cli import build_parser
    from v2i.config import DEFAULTS

    assert DEFAULTS["comm"] == "statistical"
    parser = build_parser()
    assert parser.parse_args(["run"]).comm == parser.parse_args(["demo"]).comm == DEFAULTS["comm"]
    assert RunConfig().comm == DEFAULTS["comm"]
    sim = Simulation(single_junction(duration=10))
    assert sim.comm.name == DEFAULTS["comm"]
    sim.close()


def test_variant_params_of_the_election_s_readings():
    from v2i.resolve import variant_params

    assert variant_params("default") == {} and variant_params(None) == {}
    assert variant_params("priority_clock=restart+on_failure=program") == {
        "priority_clock": "restart",
        "on_failure": "program",
    }
    with pytest.raises(ConfigError, match="did you mean 'lead'"):
        variant_params("leed=closest")
    with pytest.raises(ConfigError, match="reading lead must be one of"):
        variant_params("lead=nearest")
    with pytest.raises(ConfigError, match="READING=VALUE"):
        variant_params("lead")


def test_a_reading_at_its_default_keeps_the_configuration_key():
    assert RunConfig(params={"lead": "approaching"}).key() == RunConfig().key()
    assert RunConfig(params={"lead": "closest"}).key() != RunConfig().key()


def test_cli_variant_is_recorded_and_bad_ones_exit_2(capsys):
    import json

    assert main(["run", "--duration", "30", "--variant", "on_failure=program", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["readings"]["on_failure"] == "program"
    assert main(["run", "--duration", "30", "--variant", "map_sync=maybe"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: reading map_sync must be one of") and err.count("\n") == 1
