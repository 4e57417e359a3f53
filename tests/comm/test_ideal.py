"""The ideal channel: instant, lossless delivery within its range."""

import math

import numpy as np
import pytest

from v2i.comm import VEHICLE_BASE, Event, IdealComm, Kind, messages
from v2i.errors import ConfigError


def _attach(m, dists):
    m.attach(np.array([0]), np.array([[0.0, 0.0]]))
    ids = VEHICLE_BASE + np.arange(len(dists), dtype=np.int64)
    m.update_positions(ids, np.column_stack([dists, np.zeros(len(dists))]), 0.0)
    return ids


def test_broadcast_reaches_everyone_in_range_at_once():
    m = IdealComm(range_m=100.0)
    ids = _attach(m, [50.0, 99.0, 101.0])
    m.broadcast(messages(1, kind=Kind.BEACON, src=0, size=30, sent=2.0), 2.0)
    d = m.advance(2.0)
    assert sorted(d.messages["dst"].tolist()) == ids[:2].tolist()
    assert np.all(d.messages["recv"] == 2.0)
    assert m.stats().udp_received == 2 and m.stats().dropped == 0


def test_tcp_handshake_and_delivery_are_instant():
    m = IdealComm()
    ids = _attach(m, [10.0])
    c = m.connect(ids, np.array([0]), 1.0)
    d = m.advance(1.0)
    assert d.events["event"].tolist() == [Event.ESTABLISHED]
    m.send(messages(3, kind=Kind.REPORT, src=ids[0], conn=c[0], size=30, sent=1.5), 1.5)
    d = m.advance(1.5)
    assert d.messages.size == 3 and np.all(d.messages["dst"] == 0)
    st = m.stats()
    assert st.tcp_delay_sum == 0.0 and st.tcp_bytes_received_by_rsus == 90 and st.tcp_bytes_sent_by_vehicles == 90


def test_unreachable_peer_fails_and_gone_vehicle_closes():
    m = IdealComm(range_m=50.0)
    ids = _attach(m, [10.0, 80.0])
    c = m.connect(ids, np.array([0, 0]), 0.0)
    ev = m.advance(0.0).events
    assert dict(zip(ev["conn"].tolist(), ev["event"].tolist())) == {
        int(c[0]): Event.ESTABLISHED,
        int(c[1]): Event.FAILED,
    }
    m.update_positions(ids[1:], np.array([[80.0, 0.0]]), 1.0)
    ev = m.advance(1.0).events
    assert ev["conn"].tolist() == [int(c[0])] and ev["event"].tolist() == [Event.CLOSED]


def test_bad_range():
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError, match="range_m"):
            IdealComm(range_m=bad)
    for bad in ("100", True, "far", [100.0]):
        with pytest.raises(ConfigError, match="range_m must be a number > 0.*None.*link_budget"):
            IdealComm(range_m=bad)


def test_default_range_is_the_link_budget_of_the_run():
    from v2i.comm.propagation import Propagation, PropagationParams
    from v2i.params import V2IParams

    m = IdealComm()
    m.attach(np.array([0]), np.array([[0.0, 0.0]]), V2IParams())
    # Free space, 0 dBm, -89 dBm, 5.890 GHz: lambda / (4 pi) * 10**(89 / 20) = 114.2 m.
    lam = 299_792_458.0 / 5.890e9
    assert m.range_m == pytest.approx(lam / (4 * math.pi) * 10 ** (89 / 20), abs=0.05)
    # Computed from the parameters, not a constant: 6 dB more power doubles the free-space range.
    m.attach(np.array([0]), np.array([[0.0, 0.0]]), V2IParams(tx_power_dbm=6.0206))
    assert m.range_m == pytest.approx(2 * lam / (4 * math.pi) * 10 ** (89 / 20), abs=0.1)
    # ... and follows the propagation model.
    prop = PropagationParams(model="log_distance", path_loss_exponent=3.0)
    m = IdealComm(propagation=prop)
    m.attach(np.array([0]), np.array([[0.0, 0.0]]), V2IParams())
    assert m.range_m == pytest.approx(Propagation(prop).range_m(0.0, -89.0, tx_is_rsu=True))
    assert m.range_m < 60.0


def test_nodes_beyond_the_link_budget_are_not_heard_and_none_is_unlimited():
    from v2i.params import V2IParams

    for range_m, heard in (("link_budget", 1), (None, 2), (math.inf, 2)):
        m = IdealComm(range_m=range_m)
        m.attach(np.array([0]), np.array([[0.0, 0.0]]), V2IParams())
        ids = VEHICLE_BASE + np.arange(2, dtype=np.int64)
        m.update_positions(ids, np.array([[100.0, 0.0], [130.0, 0.0]]), 0.0)
        m.broadcast(messages(1, kind=Kind.BEACON, src=0, size=30, sent=0.0), 0.0)
        assert m.advance(0.0).messages.size == heard, range_m


def _reachable(pos, a, b, r):
    return a != b and a in pos and b in pos and np.hypot(*(np.subtract(pos[a], pos[b]))) <= r


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("range_m", [60.0, 1e12])
def test_moving_nodes_against_a_row_by_row_reference(seed, range_m):
    # Broadcasts, connections and sends over many position updates, each row checked against the
    # channel's rules applied one row at a time: the receivers of a broadcast, a send delivered
    # while both ends are within range and its connection broken at the first that is not, the
    # connections of a node gone closed; deliveries come in time order.
    rng = np.random.default_rng(seed)
    rsu_xy = np.array([[0.0, 0.0], [100.0, 0.0], [50.0, 80.0]])
    m = IdealComm(range_m=range_m)
    m.attach(np.arange(3), rsu_xy)
    veh = VEHICLE_BASE + np.arange(25, dtype=np.int64)
    state = {}  # conn -> open?
    ends = {}
    for step in range(40):
        t = float(step)
        present = np.sort(rng.choice(veh, size=int(rng.integers(5, 25)), replace=False))
        xy = rng.uniform(-60, 160, (present.size, 2))
        m.update_positions(present, xy, t)
        pos = {int(i): tuple(p) for i, p in zip(present, xy)} | {k: tuple(p) for k, p in enumerate(rsu_xy)}
        ev = m.advance(t).events
        for c in ev["conn"][ev["event"] == Event.CLOSED].tolist():
            assert state[c] and not (ends[c][0] in pos and ends[c][1] in pos)
            state[c] = False
        for c, open_ in state.items():  # a connection with an end gone is closed
            assert not open_ or (ends[c][0] in pos and ends[c][1] in pos)
        # Connections from some vehicles to random RSUs.
        src = rng.choice(present, size=3)
        dst = rng.integers(0, 3, 3)
        ids = m.connect(src, dst, t)
        ev = m.advance(t).events
        for c, s, d in zip(ids.tolist(), src.tolist(), dst.tolist()):
            ends[c] = (s, d)
            state[c] = _reachable(pos, s, d, range_m)
            k = ev["event"][ev["conn"] == c]
            assert k.tolist() == [Event.ESTABLISHED if state[c] else Event.FAILED]
        # Reports over random connections (some closed, some unknown), from either end.
        conns = rng.integers(-1, len(ends) + 2, 12)
        frm = [ends[c][int(rng.integers(0, 2))] if c in ends else int(veh[0]) for c in conns.tolist()]
        m.send(messages(12, kind=Kind.REPORT, src=np.array(frm), conn=conns, size=30, sent=t), t)
        # Beacons of every RSU and of two vehicles.
        senders = np.concatenate([np.arange(3), rng.choice(veh, 2)])
        m.broadcast(messages(senders.size, kind=Kind.BEACON, src=senders, size=30, sent=t), t)
        d = m.advance(t)
        assert np.all(np.diff(d.messages["recv"]) >= 0)
        tcp = d.messages[d.messages["conn"] >= 0]
        want = []
        for c, s in zip(conns.tolist(), frm):
            if c in state and state[c] and s in ends[c]:
                peer = ends[c][1] if ends[c][0] == s else ends[c][0]
                if _reachable(pos, s, peer, range_m):
                    want.append((c, peer))
                else:
                    state[c] = False
        assert list(zip(tcp["conn"].tolist(), tcp["dst"].tolist())) == want
        closed = d.events["conn"][d.events["event"] == Event.CLOSED].tolist()
        assert sorted(closed) == sorted({c for c in closed}) and all(not state[c] for c in closed)
        udp = d.messages[d.messages["conn"] < 0]
        want = [
            (int(s), j) for s in senders.tolist() if s in pos for j in sorted(pos) if _reachable(pos, s, j, range_m)
        ]
        assert list(zip(udp["src"].tolist(), udp["dst"].tolist())) == want


def test_beacons_handed_over_later_use_the_positions_then():
    # Rows handed over after their call wait for the clock; by then the positions may have changed.
    m = IdealComm(range_m=100.0)
    ids = _attach(m, [50.0, 150.0])
    m.broadcast(messages(2, kind=Kind.BEACON, src=0, size=30, sent=np.array([0.7, 0.2])), 0.0)
    d = m.advance(0.5)
    assert d.messages["recv"].tolist() == [0.2] and d.messages["dst"].tolist() == [ids[0]]
    m.update_positions(ids, np.array([[150.0, 0.0], [50.0, 0.0]]), 1.0)  # the 0.7 s row goes first
    d = m.advance(1.0)
    assert d.messages["recv"].tolist() == [0.7] and d.messages["dst"].tolist() == [ids[0]]
    m.broadcast(messages(1, kind=Kind.BEACON, src=0, size=30, sent=1.0), 1.0)
    assert m.advance(1.0).messages["dst"].tolist() == [ids[1]]
