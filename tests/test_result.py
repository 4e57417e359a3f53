"""The indicator definitions (v2i.result.INDICATORS) cover Result exactly, and feed its docstring."""

import attrs

from v2i.result import CONTRACT_KEYS, INDICATORS, Result


def test_every_result_field_is_defined_once_in_order():
    assert [i.name for i in INDICATORS] == [f.name for f in attrs.fields(Result)]


def test_every_contract_key_is_defined():
    assert set(CONTRACT_KEYS) <= {i.name for i in INDICATORS}


def test_groups_units_and_definitions_are_filled():
    for ind in INDICATORS:
        assert ind.group in {"traffic", "communication", "protocol", "faults", "security", "description"}, ind.name
        assert ind.definition and not ind.definition.endswith("."), ind.name
    units = {i.name: i.unit for i in INDICATORS}
    assert units["mean_travel_time"] == "s"
    assert units["rsu_throughput_bps"] == "bit/s"


def test_the_docstring_lists_every_field_with_its_unit():
    doc = Result.__doc__
    for ind in INDICATORS:
        assert f"\n    {ind.name} : " in doc, ind.name
    assert "tcp_delay_mean : float | None\n        s, mean end-to-end delay" in doc
