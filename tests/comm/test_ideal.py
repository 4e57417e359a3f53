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
    assert dict(zip(ev["conn"].tolist(), ev["event"].tolist())) == {int(c[0]): Event.ESTABLISHED, int(c[1]): Event.FAILED}
    m.update_positions(ids[1:], np.array([[80.0, 0.0]]), 1.0)
    ev = m.advance(1.0).events
    assert ev["conn"].tolist() == [int(c[0])] and ev["event"].tolist() == [Event.CLOSED]


def test_bad_range():
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError, match="range_m"):
            IdealComm(range_m=bad)
