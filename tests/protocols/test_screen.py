"""The RSU's check of what it receives: each malformed kind is rejected and counted once."""

import numpy as np

from v2i.protocols.screen import MAX_PAYLOAD_BYTES, REASONS, Screen
from v2i.types import EVENT_DTYPE, VEHICLE_BASE, Event, Kind, messages

V = VEHICLE_BASE + 7


def _screen():
    s = Screen()
    ev = np.zeros(1, EVENT_DTYPE)
    ev[0] = (3, int(Event.ESTABLISHED), 1.0, V, 0)
    s.learn(ev)
    return s


def test_each_reason():
    s = _screen()
    m = messages(7, kind=int(Kind.REPORT), src=V, dst=0, conn=3, size=30, x=1.0, y=2.0, stamp=1.0)
    m["kind"][1] = 42  # wrong type
    m["x"][2] = np.nan  # non-finite
    m["y"][3] = -np.inf
    m["size"][4] = MAX_PAYLOAD_BYTES + 1  # oversize
    m["conn"][5] = 9  # unknown connection
    m["dst"][6] = 1  # connection 3 is to RSU 0, not 1
    keep = s.keep(m)
    assert keep.tolist() == [True, False, False, False, False, False, False]
    assert s.rejected == {"wrong_type": 1, "non_finite": 2, "oversize": 1, "unknown_conn": 2}
    assert list(s.rejected) == list(REASONS)


def test_counted_once_under_the_first_reason_and_vehicle_rows_untouched():
    s = _screen()
    m = messages(2, kind=42, src=V, dst=0, conn=-1, size=-1, x=np.nan)
    m["dst"][1] = V  # to a vehicle: not the RSU's check
    assert s.keep(m).tolist() == [False, True]
    assert s.counts() == {"malformed_rejected.wrong_type": 1}


def test_beacons_heard_by_rsus_and_udp_bsms_pass():
    s = Screen()
    m = messages(2, kind=int(Kind.BEACON), src=1, dst=0, size=30, x=1.0, y=1.0)
    m["kind"][1] = int(Kind.BSM)
    m["src"][1] = V
    assert s.keep(m).all() and s.counts() == {}


def test_accepted_rows_are_the_kept_rows_to_rsus():
    from v2i.protocols.screen import to_rsus

    m = messages(6, kind=int(Kind.REPORT), src=V, dst=0, conn=3, size=30, x=1.0, y=2.0, stamp=1.0)
    m["dst"][1] = V  # to a vehicle
    m["x"][2] = np.nan
    m["kind"][4] = int(Kind.BEACON)  # another RSU's beacon: passes
    m["conn"][5] = 8
    a, b = _screen(), _screen()
    rows = to_rsus(m)
    assert rows.tolist() == [0, 2, 3, 4, 5]
    accepted = a.accepted(m, rows)
    keep = b.keep(m)
    assert accepted.tolist() == [0, 3, 4] and np.flatnonzero(keep & (m["dst"] < VEHICLE_BASE)).tolist() == [0, 3, 4]
    assert a.rejected == b.rejected == {"wrong_type": 0, "non_finite": 1, "oversize": 0, "unknown_conn": 1}
