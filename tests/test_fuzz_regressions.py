"""Defects found by fuzzing (tests/test_fuzz_inputs.py), each a clear error now instead of a crash."""

from __future__ import annotations

import pytest

from v2i.cli import main
from v2i.comm.calibration import calibrate
from v2i.config import RunConfig
from v2i.errors import ConfigError
from v2i.experiments.spec import Experiment
from v2i.scenarios import manhattan_grid


@pytest.mark.parametrize("kw, match", [({"approaches": -1}, "approaches must be an integer >= 0, got -1"),
                                       ({"seed": -1}, "seed must be an integer >= 0, got -1")])  # fmt: skip
def test_calibrate_refuses_negative_approaches_and_seed(kw, match):
    # numpy raised "high <= 0" / "expected non-negative integer" from deep inside the cell layout
    with pytest.raises(ConfigError, match=match):
        calibrate(loads=(5,), **kw)


def test_cli_calibrate_exit_2(capsys):
    assert main(["validate-comm", "calibrate", "--approaches", "-1"]) == 2
    assert capsys.readouterr().err.strip() == "error: approaches must be an integer >= 0, got -1"


@pytest.mark.parametrize("params", [False, "-1", 3, [("a", 1, 2)], [("a", 1), ("a", 2)]])
def test_runconfig_params_of_the_wrong_shape(params):
    # TypeError: 'bool' object is not iterable / ValueError: not enough values to unpack
    with pytest.raises(ConfigError, match="params must be a mapping of parameter names to values"):
        RunConfig(params=params)


def test_runconfig_equipped_junctions_ids_must_be_text():
    with pytest.raises(ConfigError, match="equipped_junctions must be a share in"):
        RunConfig(equipped_junctions=[1, "J00"])


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"include": True}, "include must be a list of tables"),
        ({"grid": "-1"}, "grid must be a table of NAME = "),
        ({"grid": False}, "grid must be a table of NAME = "),
        ({"name": None}, "name must be a text"),
        ({"controllers": 3}, "controllers must be a list of controller names"),
        ({"controllers": [""]}, "controllers must be a name"),
    ],
)
def test_experiment_fields_of_the_wrong_type(kw, match):
    # TypeError from attrs' instance_of, or from iterating a bool
    with pytest.raises(ConfigError, match=match):
        Experiment(**kw)


def test_grid_junctions_must_be_ids():
    with pytest.raises(ConfigError, match="junctions must be junction ids"):
        manhattan_grid(junctions=False)


def test_compare_with_no_model(capsys):
    # StopIteration from reading the first model's row of an empty table
    assert main(["validate-comm", "compare", "--models", ""]) == 2
    assert capsys.readouterr().err.strip().startswith("error: models must name at least one comm model")
