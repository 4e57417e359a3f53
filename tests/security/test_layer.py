"""The security layer in a run: off, it changes nothing; on, it is recorded and checked like any setting."""

import json

import numpy as np
import pytest

from v2i.cli import main
from v2i.config import RunConfig
from v2i.errors import ConfigError
from v2i.resolve import run_config
from v2i.rng import STREAMS, Streams
from v2i.security import AUTH_DIGEST_BYTES

# The ideal channel: it only counts bytes, so authentication must change nothing else there.
RUN = dict(scenario="single-junction", comm="ideal", duration=300.0, seed=3)
TRAFFIC = ("inserted", "ended", "running", "waiting", "mean_travel_time", "mean_action_interval", "messages_sent")


def _run(**kw):
    return run_config(RunConfig(**{**RUN, **kw})).to_dict()


@pytest.fixture(scope="module")
def clean():
    return {p: _run(protocol=p) for p in ("paper", "bsm")}


def test_the_security_stream_comes_after_the_others():
    # Appended: the first five streams of a seed are what they were.
    old = np.random.SeedSequence(7).spawn(5)
    s = Streams.from_seed(7)
    for name, child in zip(STREAMS[:5], old):
        assert getattr(s, name).random() == np.random.default_rng(child).random()
    assert STREAMS[-1] == "security"


def test_no_attack_no_defence_keeps_the_key_and_the_result(clean):
    assert RunConfig(**RUN).key() == RunConfig(**RUN, attack=None, defence=()).key()
    assert RunConfig(**RUN).key() != RunConfig(**RUN, attack="ghost").key()
    assert "attack" not in RunConfig(**RUN).to_dict()
    d = clean["paper"]
    assert d["attack"] is None and d["defence"] == [] and d["rejected"] == {} and d["attack_extra"] == {}


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
@pytest.mark.parametrize("defence", ["plausibility", "ratelimit"])
def test_checks_cost_nothing_without_an_attack(clean, protocol, defence):
    d = _run(protocol=protocol, defence=defence)
    assert not any(d["rejected"].values())
    for k in (*TRAFFIC, "rsu_throughput_bps", "messages_delivered"):
        assert d[k] == clean[protocol][k], k


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_auth_without_an_attack_changes_only_the_bytes(clean, protocol):
    d = _run(protocol=protocol, defence="auth")
    c = clean[protocol]
    assert not any(d["rejected"].values())
    for k in (*TRAFFIC, "messages_delivered"):
        assert d[k] == c[k], k
    if protocol == "paper":
        # Every TCP message the RSUs receive carries the signature's bytes (ideal channel: the same messages).
        extra = d["rsu_throughput_bps"] - c["rsu_throughput_bps"]
        per_message = c["rsu_throughput_bps"] / (8 * 30)  # messages/s at 30 B each
        assert extra == pytest.approx(per_message * 8 * AUTH_DIGEST_BYTES, rel=1e-9)
    else:
        assert d["protocol_extra"]["bsm_heard_by_rsus"] == c["protocol_extra"]["bsm_heard_by_rsus"]


def test_the_attack_and_defences_are_recorded():
    d = _run(attack="roadside", defence="ratelimit,auth", params={"attack.ghosts": "2"})
    assert d["attack"] == "roadside" and d["defence"] == ["auth", "ratelimit"]
    assert d["attack_extra"]["attackers"] == 1 and d["attack_extra"]["attack_messages"] > 0
    assert d["rejected"]["unsigned"] > 0 and "rate" in d["rejected"]
    cfg = RunConfig(**RUN, attack="roadside", defence="ratelimit,auth")
    assert cfg.to_dict()["defence"] == ["ratelimit", "auth"]
    assert json.loads(json.dumps(d)) == d


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(attack="falsfy"), "did you mean 'falsify'"),
        (dict(defence="auht"), "did you mean 'auth'"),
        (dict(defence=7), "defence must be"),
        (dict(attack="ghost", params={"attack.sharee": "0.1"}), "attack.sharee.*did you mean attack.share"),
        (dict(attack="ghost", params={"attack.share": "1.5"}), r"attack.share must be within \[0, 1\]"),
        (dict(params={"attack.share": "0.1"}), "applies to a run with an attack"),
        (dict(defence="auth", params={"defence.max_age": "-1"}), "defence.max_age must be > 0"),
        (dict(params={"defence.rate": "3"}), "applies to a run with a defence"),
    ],
)
def test_bad_attacks_and_defences_are_refused_with_the_rule(kw, match):
    with pytest.raises(ConfigError, match=match):
        run_config(RunConfig(**{**RUN, "duration": 1.0, **kw}))


def test_the_cli_refuses_a_bad_attack_in_one_line(capsys):
    code = main(["run", "--attack", "gost", "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert "did you mean 'ghost'" in err


def test_a_sweep_can_name_the_defences_as_one_grid_value():
    from v2i.experiments.spec import Experiment

    exp = Experiment(name="s", base=RunConfig(**RUN), grid={"defence": ["auth+ratelimit", "plausibility"]})
    assert [c.defence for c in exp.configs()] == [("auth", "ratelimit"), ("plausibility",)]
