"""The statistical 802.11p model: link budget, MAC load, TCP timing."""

import math

import numpy as np
import pytest

from v2i.comm import VEHICLE_BASE, Event, Kind, Statistical80211p, messages
from v2i.comm import mac, tcp
from v2i.comm.propagation import PropagationParams
from v2i.errors import ConfigError

from comm_scripts import line, reports


def test_close_vehicles_connect_and_deliver_in_order_with_small_delay():
    m = Statistical80211p()
    ids, xy = line(m, [10.0, 20.0, 30.0])
    conns, msgs, evs = reports(m, ids, xy, 20.0)
    assert {int(e["conn"]) for e in evs if e["event"] == Event.ESTABLISHED} == set(conns.tolist())
    rep = msgs[msgs["kind"] == Kind.REPORT]
    assert rep.size > 90
    for c in conns:
        vals = rep["value"][rep["conn"] == c]
        assert np.all(np.diff(vals) > 0)
        assert np.all(np.diff(rep["recv"][rep["conn"] == c]) >= 0)
    delay = rep["recv"] - rep["sent"]
    # One segment: AIFS + backoff + 80 us + SIFS + 64 us ACK, well under 2 ms without retries.
    assert np.median(delay) < 2e-3
    st = m.stats()
    assert st.tcp_delivered == rep.size and st.tcp_delay_sum == pytest.approx(delay.sum())


def test_out_of_range_vehicle_fails_after_syn_retries():
    m = Statistical80211p(tcp=tcp.TcpParams(syn_retries=2))
    ids, xy = line(m, [600.0])
    conns, msgs, evs = reports(m, ids, xy, 10.0, beacons=False)
    assert [(int(e["conn"]), int(e["event"])) for e in evs] == [(int(conns[0]), Event.FAILED)]
    # SYN at 0, retransmitted after 1 s and 2 s more, given up 4 s after that.
    assert evs["t"][0] == pytest.approx(7.0)
    assert m.stats().connections_failed == 1


def test_beacon_pdr_follows_the_link_budget():
    m = Statistical80211p()
    ids, xy = line(m, [114.0])
    n = 4000
    got = 0
    for k in range(n):
        t = k * 0.01
        m.broadcast(messages(1, kind=Kind.BEACON, src=0, size=30, sent=t), t)
        got += m.advance(t + 0.01).messages.size
    expect = m.prop.delivery_probability(0.0, np.array([114.0]), -89.0, tx_is_rsu=True)[0]
    assert got / n == pytest.approx(expect, abs=0.03)


def test_head_of_line_blocking_holds_later_segments():
    # At the edge of range many segments need a TCP retransmission; the ones after wait for them.
    m = Statistical80211p(propagation=PropagationParams(nakagami_m=1.0))
    ids, xy = line(m, [100.0], seed=3)
    conns, msgs, evs = reports(m, ids, xy, 120.0, beacons=False)
    rep = msgs[msgs["kind"] == Kind.REPORT]
    assert rep.size > 10
    assert m.stats().extra["tcp_retransmissions"] > 0
    recv = rep["recv"]
    assert np.all(np.diff(recv) >= 0)
    # some messages share a release instant: held behind a retransmitted one
    assert np.sum(np.diff(recv) == 0) > 0


def test_finite_load_fixed_point_reduces_to_bianchi_when_saturated():
    n = 10
    w, mstages = mac.backoff_stages("AC_BE")
    i, j = np.nonzero(~np.eye(n, dtype=bool))
    fp = mac.finite_load_fixed_point(np.full(n, 1e6), i, j, w=w, m=mstages, t_busy_s=5e-4, attempts=50, iterations=400)
    tau, p = mac.bianchi_fixed_point(n, w, mstages)
    assert fp["collision_probability"] == pytest.approx(np.full(n, p), rel=1e-3)
    light = mac.finite_load_fixed_point(np.full(n, 2.0), i, j, w=w, m=mstages, t_busy_s=5e-4, attempts=7)
    assert np.all(light["collision_probability"] < 0.01)


def test_same_seed_same_result_and_different_seed_differs():
    def run(seed):
        m = Statistical80211p()
        ids, xy = line(m, [40.0, 90.0, 120.0], seed=seed)
        return reports(m, ids, xy, 20.0)[1]

    a, b, c = run(1), run(1), run(2)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


def test_bad_input():
    m = Statistical80211p()
    ids, xy = line(m, [10.0])
    with pytest.raises(ConfigError, match="finite"):
        m.update_positions(ids, np.array([[math.nan, 0.0]]), 1.0)
    with pytest.raises(ConfigError, match="time"):
        m.advance(math.inf)
    before = m.stats().dropped
    m.unicast(messages(2, kind=Kind.DATA, src=0, dst=[VEHICLE_BASE + 7, ids[0]], size=[30, 5000], sent=0.0), 0.0)
    assert m.stats().dropped == before + 2 and m.stats().extra["oversize"] == 1
    with pytest.raises(ConfigError, match="mac"):
        Statistical80211p(mac="fast")
    from v2i.params import V2IParams

    with pytest.raises(ConfigError, match="data_rate_bps"):
        Statistical80211p().attach(np.array([0]), np.zeros((1, 2)), V2IParams(data_rate_bps=5e6), None)


def test_rto_arithmetic_is_rfc_6298():
    p = tcp.TcpParams(min_rto_s=0.2)
    s, v = tcp.rtt_update(np.array(np.nan), np.array(0.0), np.array(0.1))
    assert (float(s), float(v)) == (0.1, 0.05)
    assert float(tcp.rto(s, v, p)) == pytest.approx(0.3)
    s2, v2 = tcp.rtt_update(s, v, np.array(0.2))
    assert float(s2) == pytest.approx(0.875 * 0.1 + 0.125 * 0.2)
    assert float(v2) == pytest.approx(0.75 * 0.05 + 0.25 * 0.1)
    assert float(tcp.rto(np.array(np.nan), np.array(0.0), p)) == 1.0
    assert float(tcp.backed_off(np.array(1.0), np.array(7), p)) == 60.0
    with pytest.raises(ConfigError, match="min_rto_s"):
        tcp.TcpParams(min_rto_s=-1.0)


@pytest.mark.parametrize("n, half_width", [(0, 10.0), (1, 10.0), (40, 100.0), (300, 600.0), (200, 5000.0)])
def test_pairs_within_finds_every_pair_once(n, half_width):
    from v2i.comm.statistical import pairs_within

    rng = np.random.default_rng(n)
    xy = rng.uniform(-half_width, half_width, (n, 2))
    xy[: n // 3] = np.round(xy[: n // 3] / 57.0) * 57.0  # coincident and cell-aligned points
    r = 114.0
    got = pairs_within(xy, r)
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    want = {(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(d <= r, k=1)))}
    assert len(got) == len(want)
    assert {(min(i, j), max(i, j)) for i, j in got.tolist()} == want


@pytest.mark.parametrize("protocol", ["paper", "bsm"])
def test_an_advance_below_next_due_delivers_and_changes_nothing(protocol, monkeypatch):
    """Every advance of a closed loop (none skipped): below the bound, nothing delivered and the state as it was."""
    import copy

    from v2i import simulation
    from v2i.scenarios import manhattan_grid

    real = Statistical80211p.advance
    below = []

    def advance(self, until):
        bound = self.next_due()
        before = copy.deepcopy(self._stats)
        d = real(self, until)
        if until < bound:
            below.append(until)
            assert d.messages.size == 0 and d.events.size == 0
            assert self.next_due() == bound and self._stats == before
        else:
            assert bound <= until
        return d

    monkeypatch.setattr(simulation, "next_due_of", lambda comm: None)  # the loop calls every advance
    monkeypatch.setattr(Statistical80211p, "advance", advance)
    sc = manhattan_grid(penetration=0.8, duration=30)
    simulation.Simulation(sc, traffic="ca", comm="statistical", seed=2, protocol=protocol).run()
    assert len(below) > 50
