import pytest

from v2i.errors import ConfigError
from v2i.scenarios import SCENARIOS, build, manhattan_grid, single_junction
from v2i.scenarios.single_junction import DEFAULT_DEMAND


def test_equipped_junctions_is_the_name_of_every_scenario():
    assert single_junction().equipped_junctions == 1.0
    assert single_junction(equipped_junctions=0).equipped_junctions == 0.0
    assert single_junction(equipped_junctions=("C",)).equipped_junctions == 1.0
    assert single_junction(equipped_junctions=()).equipped_junctions == 0.0
    assert manhattan_grid(equipped_junctions=0.5).equipped_junctions == 0.5
    assert build("single-junction", equipped_junctions=0).equipped_junctions == 0.0


def test_old_keyword_still_works_with_a_warning():
    with pytest.warns(DeprecationWarning, match="equipped_junctions"):
        sc = single_junction(equipped=False)
    assert sc.equipped_junctions == 0.0
    with pytest.warns(DeprecationWarning), pytest.raises(ConfigError, match="equipped must be True or False"):
        single_junction(equipped=0.5)


@pytest.mark.parametrize("value", [0.5, True, ("J0",), "X"])
def test_a_single_junction_is_equipped_or_not(value):
    with pytest.raises(ConfigError, match="equipped_junctions"):
        single_junction(equipped_junctions=value)


def test_one_default_demand():
    import inspect

    from v2i.cli import build_parser

    assert inspect.signature(single_junction).parameters["demand"].default == DEFAULT_DEMAND
    demo = build_parser().parse_args(["demo"])
    assert demo.demand == DEFAULT_DEMAND
    assert SCENARIOS.get("single-junction")("single-junction", {}).demand.flows[0].rate == DEFAULT_DEMAND
