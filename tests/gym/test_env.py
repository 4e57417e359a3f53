import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import v2i.gym  # noqa: F401  (registers the ids)
from v2i.errors import ConfigError


@pytest.mark.parametrize(
    "env_id, kw",
    [
        ("v2i/SingleJunction-v0", {"source": "perfect", "reward": "waiting"}),
        ("v2i/SingleJunction-v0", {"source": "detectors", "reward": "pressure"}),
        ("v2i/SingleJunction-v0", {"source": "v2i", "reward": "delay"}),
        ("v2i/Grid-v0", {"source": "detectors"}),
    ],
)
def test_check_env_passes_without_warnings(env_id, kw):
    env = gymnasium.make(env_id, duration=60.0, **kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]
    env.close()


def test_action_outside_the_space_is_named():
    env = gymnasium.make("v2i/SingleJunction-v0", duration=30.0).unwrapped
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action 2 is outside the action space Discrete\(2\)"):
        env.step(2)
    grid = gymnasium.make("v2i/Grid-v0", duration=30.0).unwrapped
    grid.reset(seed=0)
    with pytest.raises(ConfigError, match="MultiDiscrete"):
        grid.step(np.zeros(3, np.int64))  # wrong number of junctions


def test_bad_config_is_named():
    with pytest.raises(ConfigError, match="reward"):
        gymnasium.make("v2i/SingleJunction-v0", reward="speed")
    with pytest.raises(ConfigError, match="action_interval"):
        gymnasium.make("v2i/SingleJunction-v0", action_interval=2.5)
    with pytest.raises(ConfigError, match="max_green"):
        gymnasium.make("v2i/SingleJunction-v0", min_green=20.0, max_green=10.0)


def _episode(seed, policy):
    env = gymnasium.make("v2i/SingleJunction-v0", duration=120.0, demand=900.0).unwrapped
    obs, _ = env.reset(seed=seed)
    out = []
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        out.append(r)
        done = term or trunc
    return env, out


def test_same_seed_same_episode():
    assert _episode(5, lambda o: int(o[0] < o[2]))[1] == _episode(5, lambda o: int(o[0] < o[2]))[1]


def test_agent_requests_obey_the_min_green_and_clearance():
    env = gymnasium.make("v2i/SingleJunction-v0", duration=120.0, min_green=15.0).unwrapped
    obs, _ = env.reset(seed=0)
    for _ in range(24):
        obs, *_ = env.step(1 - int(np.argmax(obs[4:6])))  # always ask for the other phase
    states = np.diff(env.sim.heads[0].onsets)
    # a state is at least min green + 3 s yellow, and the switch comes at the first action after it
    assert len(states) >= 4
    assert (states >= 18.0 - 1e-9).all() and (states <= 18.0 + env.config.action_interval + 1e-9).all()


def test_waiting_reward_grows_when_an_approach_is_starved():
    env = gymnasium.make("v2i/SingleJunction-v0", duration=300.0, demand=900.0, max_green=300.0).unwrapped
    env.reset(seed=0)
    rewards = [env.step(0)[1] for _ in range(40)]  # keep approach W2C green: S2C queues up
    assert rewards[-1] < rewards[5] < 0
    obs = env._obs()
    assert obs[3] > 5  # S2C halting count seen by the perfect source


def test_backend_options_are_checked_when_the_env_is_made():
    with pytest.raises(ConfigError, match=r"unknown option traffic\.proces .*did you mean traffic\.process"):
        gymnasium.make("v2i/Grid-v0", duration=30.0, traffic="sumo", traffic_options={"proces": True})
    with pytest.raises(ConfigError, match="range_m"):
        gymnasium.make("v2i/Grid-v0", duration=30.0, comm_options={"range_m": -1.0})


def _sumo_episode(**kw):
    env = gymnasium.make("v2i/Grid-v0", duration=60.0, traffic="sumo", source="v2i", **kw).unwrapped
    obs, _ = env.reset(seed=3)
    out, done = [], False
    while not done:
        obs, r, term, trunc, info = env.step((obs[:, 0] < obs[:, 2]).astype(np.int64))
        out.append((r, obs.tobytes(), sorted(info.items())))
        done = term or trunc
    kind = type(env.sim.traffic).__name__
    env.close()
    return kind, out


def test_sumo_in_its_own_process_gives_the_same_episode():
    kind, own = _sumo_episode(traffic_options={"process": True})
    assert kind == "TrafficProcess"
    assert own == _sumo_episode()[1]
    assert len(own) == 12
