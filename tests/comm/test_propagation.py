"""Path loss models, fading and link-budget ranges."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.comm import propagation as pr
from v2i.errors import ConfigError

F = 5.890e9


def test_free_space_range_is_about_110_m():
    p = pr.Propagation(pr.PropagationParams(fading="none"), F)
    r = p.range_m(0.0, -89.0)
    assert 110.0 < r < 118.0
    lam = pr.C / F
    assert r == pytest.approx(lam / (4 * math.pi) * 10 ** (89 / 20), abs=0.1)


def test_friis_slope_is_20_db_per_decade():
    loss = pr.friis_loss_db(np.array([10.0, 100.0]), F)
    assert loss[1] - loss[0] == pytest.approx(20.0)


def test_log_distance_exponent():
    loss = pr.log_distance_loss_db(np.array([10.0, 100.0]), F, 3.0)
    assert loss[1] - loss[0] == pytest.approx(30.0)
    assert pr.log_distance_loss_db(np.array([0.5]), F, 3.0)[0] == pytest.approx(pr.friis_loss_db(0.5, F))


def test_two_ray_ground_is_friis_then_40_db_per_decade():
    ht = hr = 1.895
    dc = 4 * math.pi * ht * hr / (pr.C / F)
    near = pr.two_ray_ground_loss_db(np.array([dc / 2]), F, ht, hr)
    assert near[0] == pytest.approx(pr.friis_loss_db(dc / 2, F)[()])
    far = pr.two_ray_ground_loss_db(np.array([2 * dc, 20 * dc]), F, ht, hr)
    assert far[1] - far[0] == pytest.approx(40.0)


def test_two_ray_interference_oscillates_around_friis_and_decays_faster_far_away():
    d = np.linspace(5, 1000, 200_000)
    tri = pr.two_ray_interference_loss_db(d, F, 1.895, 1.895)
    fs = pr.friis_loss_db(d, F)
    # constructive and destructive interference both occur (Sommer et al. 2012, Fig. 2)
    assert (tri < fs - 3).any() and (tri > fs + 8).any()
    # up to 6 dB of gain at most: |1 + Gamma e^{i phi}| <= 2
    assert (tri >= fs - 6.03).all()
    far = pr.two_ray_interference_loss_db(np.array([2000.0, 20000.0]), F, 1.895, 1.895)
    assert far[1] - far[0] == pytest.approx(40.0, abs=1.0)


def test_gains_and_heights_enter_the_budget():
    params = pr.PropagationParams(fading="none", rsu_antenna_gain_dbi=3.0, vehicle_antenna_gain_dbi=2.0)
    p = pr.Propagation(params, F)
    base = pr.Propagation(pr.PropagationParams(fading="none"), F)
    d = np.array([50.0])
    assert p.mean_rx_dbm(0, d, tx_is_rsu=True)[0] - base.mean_rx_dbm(0, d)[0] == pytest.approx(5.0)
    two = pr.Propagation(pr.PropagationParams(model="two_ray_ground", rsu_antenna_height_m=6.0), F)
    assert two.mean_rx_dbm(0, np.array([1000.0]), tx_is_rsu=True)[0] > two.mean_rx_dbm(0, np.array([1000.0]))[0]


def test_nakagami_mean_is_one_and_m_one_is_rayleigh():
    rng = np.random.default_rng(1)
    g = pr.nakagami_gain(3.0, 200_000, rng)
    assert g.mean() == pytest.approx(1.0, abs=0.01)
    assert g.var() == pytest.approx(1 / 3, abs=0.01)
    g1 = pr.nakagami_gain(1.0, 200_000, rng)
    assert np.mean(g1 > 1.0) == pytest.approx(math.exp(-1), abs=0.01)


def test_distance_dependent_shape():
    p = pr.Propagation(pr.PropagationParams(nakagami_m=3.0, nakagami_m_far=1.5, nakagami_breakpoint_m=80.0), F)
    assert list(p.nakagami_m_at(np.array([10.0, 79.0, 80.0, 300.0]))) == [3.0, 3.0, 1.5, 1.5]
    g = p.fading_gain(np.full(100_000, 200.0), np.random.default_rng(2))
    assert g.var() == pytest.approx(1 / 1.5, abs=0.02)


def test_delivery_probability_matches_monte_carlo():
    p = pr.Propagation(pr.PropagationParams(), F)
    rng = np.random.default_rng(3)
    for d in (60.0, 114.0, 150.0):
        mean = p.mean_rx_dbm(0.0, np.array([d]))[0]
        faded = mean + 10 * np.log10(p.fading_gain(np.full(50_000, d), rng))
        assert np.mean(faded >= -89.0) == pytest.approx(p.delivery_probability(0.0, np.array([d]), -89.0)[0], abs=0.01)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 5000.0), min_size=1, max_size=20), st.sampled_from(pr.MODELS))
def test_loss_is_finite_for_any_distance(ds, model):
    p = pr.Propagation(pr.PropagationParams(model=model), F)
    loss = p.path_loss_db(np.array(ds))
    assert np.all(np.isfinite(loss))


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_bad_distance_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="distance"):
        pr.friis_loss_db(np.array([10.0, bad]), F)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"model": "ray_tracing"}, "model"),
        ({"nakagami_m": 0.2}, "nakagami_m"),
        ({"eps_r": 0.5}, "eps_r"),
        ({"vehicle_antenna_height_m": -1.0}, "vehicle_antenna_height_m"),
        ({"fading": "rice"}, "fading"),
    ],
)
def test_bad_parameters_name_themselves(kw, name):
    with pytest.raises(ConfigError, match=name):
        pr.PropagationParams(**kw)


def test_bad_power_and_frequency():
    with pytest.raises(ConfigError, match="tx_power_dbm"):
        pr.Propagation().mean_rx_dbm(math.nan, np.array([1.0]))
    with pytest.raises(ConfigError, match="frequency_hz"):
        pr.Propagation(frequency_hz=-5.0)


@pytest.mark.parametrize("model", ["free_space", "two_ray_ground", "two_ray_interference", "log_distance"])
def test_range_memo_gives_the_computed_range(model, monkeypatch):
    """A range found again comes from the memo, equal to the bit to a fresh computation, per parameters and flags."""
    monkeypatch.setattr(pr, "_RANGES", {})
    p = pr.Propagation(pr.PropagationParams(model=model))
    first = p.range_m(20.0, -85.0, tx_is_rsu=True)
    assert len(pr._RANGES) == 1
    calls = []
    real = p.mean_rx_dbm
    monkeypatch.setattr(p, "mean_rx_dbm", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert p.range_m(20.0, -85.0, tx_is_rsu=True) == first and not calls  # from the memo
    other = p.range_m(20.0, -85.0)  # other flags: computed
    assert calls == [1]
    monkeypatch.setattr(pr, "_RANGES", {})
    assert p.range_m(20.0, -85.0, tx_is_rsu=True) == first and p.range_m(20.0, -85.0) == other
    q = pr.Propagation(pr.PropagationParams(model=model, vehicle_antenna_height_m=3.0))
    assert q.range_m(20.0, -85.0) == pr.Propagation(q.params).range_m(20.0, -85.0)
    with pytest.raises(ConfigError):
        p.range_m(float("nan"), -85.0)
