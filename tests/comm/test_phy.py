"""802.11p airtimes, frame sizes, EDCA and per-rate thresholds."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from v2i.comm import phy
from v2i.errors import ConfigError


def test_pinned_airtimes_of_a_30_byte_payload():
    assert phy.data_airtime_s(30, "udp", 27e6) == pytest.approx(72e-6)
    assert phy.data_airtime_s(30, "tcp", 27e6) == pytest.approx(80e-6)


def test_ack_at_basic_rate():
    assert phy.ack_airtime_s(6e6) == pytest.approx(64e-6)  # 14 B: 134 bits -> 3 symbols
    assert phy.ack_airtime_s(3e6) == pytest.approx(40e-6 + 6 * 8e-6)


def test_frame_sizes_from_the_stack():
    assert phy.frame_bytes(30, "udp") == 30 + 24 + 4 + 8 + 20 + 8
    assert phy.frame_bytes(30, "tcp") == 30 + 24 + 4 + 8 + 20 + 20


def test_timing_constants():
    assert phy.SLOT_S == 13e-6 and phy.SIFS_S == 32e-6
    assert phy.aifs_s("AC_BE") == pytest.approx(32e-6 + 6 * 13e-6)
    assert phy.aifs_s("AC_VO") == pytest.approx(32e-6 + 2 * 13e-6)
    assert phy.EDCA == {"AC_BK": (9, 15, 1023), "AC_BE": (6, 15, 1023), "AC_VI": (3, 7, 15), "AC_VO": (2, 3, 7)}


def test_min_sinr_grows_with_rate_and_gives_minus_110_dbm_noise():
    sinrs = [phy.MIN_SINR_DB[r] for r in phy.RATES_BPS]
    assert sinrs == sorted(sinrs) and sinrs[0] == 4.0 and sinrs[-1] == 21.0
    assert phy.noise_floor_dbm(-89.0, 27e6) == pytest.approx(-110.0)


@given(st.integers(0, 1472), st.sampled_from(phy.RATES_BPS))
def test_airtime_is_whole_symbols_and_monotone(payload, rate):
    t = phy.data_airtime_s(payload, "udp", rate)
    symbols = (t - 40e-6) / 8e-6
    assert symbols == pytest.approx(round(symbols))
    symbols = round(symbols)
    assert phy.data_airtime_s(payload + 1, "udp", rate) >= t if payload < 1472 else True
    bits = 16 + 8 * (payload + 64) + 6
    assert symbols * phy.N_DBPS[rate] >= bits > (symbols - 1) * phy.N_DBPS[rate]


@pytest.mark.parametrize("rate", [5e6, 54e6, math.nan, "fast"])
def test_unknown_rate(rate):
    with pytest.raises(ConfigError, match="802.11p rate"):
        phy.airtime_s(100, rate)


def test_unknown_ac_and_oversized_payload():
    with pytest.raises(ConfigError, match="access category"):
        phy.aifs_s("AC_XX")
    with pytest.raises(ConfigError, match="MTU"):
        phy.frame_bytes(1473, "udp")
    with pytest.raises(ConfigError, match="MTU"):
        phy.frame_bytes(-1, "tcp")
    with pytest.raises(ConfigError, match="access_category"):
        phy.MacParams(access_category="AC_XX")
    with pytest.raises(ConfigError, match="basic_rate_bps"):
        phy.MacParams(basic_rate_bps=7e6)
    with pytest.raises(ConfigError, match="cs_threshold_dbm"):
        phy.MacParams(cs_threshold_dbm=math.inf)
