"""Each attack on both protocols, and each defence against its attack (short single-junction runs)."""

import numpy as np
import pytest

from v2i.config import RunConfig
from v2i.resolve import run_config
from v2i.security import ATTACKS

SEEDS = (0, 1)
RUN = dict(scenario="single-junction", comm="ideal", duration=300.0)


def _run(seed, **kw):
    return run_config(RunConfig(**RUN, seed=seed, **kw))


@pytest.fixture(scope="module")
def clean():
    return {s: _run(s) for s in SEEDS}


@pytest.fixture(scope="module")
def noise(clean):
    """Spread of the attack-free runs over the seeds: (travel time s, ended)."""
    tt = [clean[s].mean_travel_time for s in SEEDS]
    return float(np.ptp(tt)), float(np.ptp([clean[s].ended for s in SEEDS]))


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
@pytest.mark.parametrize("attack", list(ATTACKS))
def test_every_attack_runs_on_both_protocols_and_costs_airtime(attack, protocol):
    kw = dict(scenario="single-junction", comm="ideal", duration=120.0, seed=2, protocol=protocol)
    base = run_config(RunConfig(**kw))
    a = run_config(RunConfig(**kw, attack=attack, params={"attack.share": "0.2"}))
    assert a.attack_extra["attackers"] >= 1 and a.attack_extra["attack_messages"] > 0
    if attack == "flood":  # its frames go through the radio model: thousands more than the honest ones change
        assert a.messages_sent > base.messages_sent + a.attack_extra["attack_messages"] // 2
    again = run_config(RunConfig(**kw, attack=attack, params={"attack.share": "0.2"}))
    assert again.to_dict() | {"wall_time_s": 0} == a.to_dict() | {"wall_time_s": 0}


def test_a_roadside_attacker_holds_the_light(clean, noise):
    damage = np.mean([_run(s, attack="roadside").mean_travel_time - clean[s].mean_travel_time for s in SEEDS])
    assert damage > max(noise[0], 1.0)


@pytest.mark.parametrize(
    "attack, defence, reason",
    [
        ("roadside", "auth", "unsigned"),
        ("roadside", "plausibility", "appeared"),
        ("ghost", "auth", "unknown_signer"),
        ("ghost", "plausibility", "appeared"),
        ("replay", "auth", "stale"),
        ("falsify", "plausibility", "appeared"),
        ("flood", "ratelimit", "rate"),
    ],
)
def test_each_defence_brings_its_attack_back_within_the_noise(clean, noise, attack, defence, reason):
    runs = {s: _run(s, attack=attack, defence=defence) for s in SEEDS}
    assert all(r.rejected[reason] > 0 for r in runs.values())
    tt = np.mean([abs(runs[s].mean_travel_time - clean[s].mean_travel_time) for s in SEEDS])
    ended = np.mean([abs(runs[s].ended - clean[s].ended) for s in SEEDS])
    assert tt <= max(noise[0], 0.5) and ended <= max(noise[1], 2.0)
