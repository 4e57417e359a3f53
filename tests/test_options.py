import pytest

from v2i.comm.ideal import IdealComm
from v2i.config import RunConfig
from v2i.errors import ConfigError
from v2i.options import backend_kwargs, split
from v2i.resolve import make_simulation


def test_split_routes_names():
    v2i, ctl, backends = split(
        {
            "alpha": "3",
            "gap": "2",
            "comm.range_m": "110",
            "traffic.dawdle_prob": "0.2",
            "protocol.interval": "0.2",
            "attack.share": "0.1",
            "defence.rate": "5",
        }
    )
    assert v2i == {"alpha": "3"} and ctl == {"gap": "2"}
    assert backends == {
        "comm": {"range_m": "110"},
        "traffic": {"dawdle_prob": "0.2"},
        "protocol": {"interval": "0.2"},
        "attack": {"share": "0.1"},
        "defence": {"rate": "5"},
        "fault": {},
    }


def test_backend_kwargs_converts_and_checks():
    assert backend_kwargs("comm", "ideal", IdealComm, {"range_m": "110"}) == {"range_m": 110.0}
    with pytest.raises(ConfigError, match="did you mean comm.range_m"):
        backend_kwargs("comm", "ideal", IdealComm, {"rang_m": "1"})
    # range_m also takes a name (its default, "link_budget"): a word that is no name is refused by the channel.
    kw = backend_kwargs("comm", "ideal", IdealComm, {"range_m": "far"})
    with pytest.raises(ConfigError, match="range_m must be a number > 0.*got 'far'"):
        IdealComm(**kw)


def test_backend_options_reach_the_backends():
    sim = make_simulation(
        RunConfig(duration=10, comm="ideal", params={"comm.range_m": "110", "traffic.dawdle_prob": "0.25"})
    )
    assert sim.comm.range_m == 110.0 and sim.traffic.dawdle_prob == 0.25
    sim.close()


def test_nested_parameter_object():
    sim = make_simulation(RunConfig(duration=10, comm="statistical", params={"comm.propagation.nakagami_m": "2"}))
    assert sim.comm.prop_params.nakagami_m == 2.0
    sim.close()
