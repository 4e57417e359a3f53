"""The RSU's defences, one check at a time, on hand-made batches of messages."""

import numpy as np
import pytest

from v2i.scenarios import single_junction
from v2i.security import AUTH_DIGEST_BYTES, Auth, Credentials, DefenceParams, Plausibility, RateLimit, Signer
from v2i.types import VEHICLE_BASE, Kind, messages

REPORT = int(Kind.REPORT)


def _signed(n_trips=4):
    creds = Credentials(n_trips, 1, np.random.default_rng(1))
    return creds, Signer(creds, AUTH_DIGEST_BYTES)


def _report(src, t=10.0, recv=10.0, x=0.0, y=-80.0, speed=10.0, n=1):
    return messages(n, kind=REPORT, src=src, dst=0, conn=0, size=30, sent=t, recv=recv, x=x, y=y, stamp=t, speed=speed)


def test_auth_bytes_are_the_1609_2_digest_layout():
    # version, content, hashId, header (psid, generationTime, presence), signer digest, P-256 signature
    assert AUTH_DIGEST_BYTES == 3 + 10 + 9 + 66
    _, signer = _signed()
    m = signer.sign(_report(VEHICLE_BASE))
    assert m["size"][0] == 30 + AUTH_DIGEST_BYTES
    assert m["signer"][0] == VEHICLE_BASE and m["token"][0] != 0


def test_auth_rejects_each_reason_and_accepts_an_honest_message():
    creds, signer = _signed()
    auth = Auth(DefenceParams(), creds, 1)
    honest = signer.sign(_report(VEHICLE_BASE))
    unsigned = _report(VEHICLE_BASE + 1)
    ghost = signer.sign(_report(VEHICLE_BASE + 99), signer=np.array([VEHICLE_BASE + 99]))
    forged = signer.sign(_report(VEHICLE_BASE + 2))
    forged["x"] += 50.0  # changed after signing
    stale = signer.sign(_report(VEHICLE_BASE + 3, t=5.0, recv=10.0))
    other = signer.sign(_report(VEHICLE_BASE + 1), signer=np.array([VEHICLE_BASE + 2]))
    batch = np.concatenate([honest, unsigned, ghost, forged, stale, other])
    why = auth.judge(batch, 10.0)
    assert why.tolist() == ["", "unsigned", "unknown_signer", "bad_signature", "stale", "signer_mismatch"]
    # The same message again is a replay, in the next batch or within one.
    assert auth.judge(honest, 10.5).tolist() == ["replayed"]
    again = signer.sign(_report(VEHICLE_BASE, t=11.0, recv=11.0))
    assert auth.judge(np.concatenate([again, again]), 11.0).tolist() == ["", "replayed"]


def test_auth_accepts_messages_that_arrive_out_of_their_signing_order():
    creds, signer = _signed()
    auth = Auth(DefenceParams(), creds, 1)
    first = signer.sign(_report(VEHICLE_BASE, t=10.3, recv=10.3))
    second = signer.sign(_report(VEHICLE_BASE, t=10.0, recv=10.0))
    assert auth.judge(np.concatenate([second, first]), 10.5).tolist() == ["", ""]


def _plausibility():
    sc = single_junction()
    return Plausibility(DefenceParams(), sc.network), sc.network


def test_plausibility_rejects_positions_off_the_lanes_and_vehicles_appearing_near_the_light():
    check, net = _plausibility()
    j = net.junctions[0]
    e = net.edge(j.incoming[0])
    x, y = e.point_at(np.array([e.length - 200.0]))
    far_on_lane = _report(VEHICLE_BASE, x=x[0], y=y[0])
    xo, yo = j.x + 80.0, j.y + 80.0  # in a field
    off = _report(VEHICLE_BASE + 1, x=xo, y=yo)
    xn, yn = e.point_at(np.array([e.length - 10.0]))
    appeared = _report(VEHICLE_BASE + 2, x=xn[0], y=yn[0], speed=0.0)
    why = check.judge(np.concatenate([far_on_lane, off, appeared]), 10.0)
    assert why.tolist() == ["", "off_lane", "appeared"]


def test_plausibility_follows_each_trajectory():
    check, net = _plausibility()
    e = net.edge(net.junctions[0].incoming[0])

    def at(src, pos, t, speed):
        x, y = e.point_at(np.array([pos]))
        return _report(src, t=t, recv=t, x=x[0], y=y[0], speed=speed)

    # An honest vehicle at 10 m/s, a jumper, and one that reports 10 m/s but stands still.
    for k in range(8):
        t = 10.0 + 0.5 * k
        batch = np.concatenate(
            [
                at(VEHICLE_BASE, 5 * k, t, 10.0),
                at(VEHICLE_BASE + 1, 5 * k, t, 10.0),
                at(VEHICLE_BASE + 2, 10.0, t, 10.0),
            ]
        )
        if k == 4:
            batch[1] = at(VEHICLE_BASE + 1, 250.0, t, 10.0)[0]
        why = check.judge(batch, t).tolist()
        assert why[0] == ""
        if k == 4:
            assert why[1] == "too_fast"
        if k == 7:
            assert why[2] == "speed_mismatch"


def test_plausibility_rejects_requests_from_vehicles_not_elected():
    check, _ = _plausibility()
    req = messages(2, kind=int(Kind.REQUEST), src=[VEHICLE_BASE, VEHICLE_BASE + 1], dst=0, recv=12.0, value=0)
    check.saw_elected(np.array([0]), np.array([VEHICLE_BASE]), np.array([11.5]))
    assert check.judge(req, 12.0).tolist() == ["", "unsolicited"]


def test_rate_limit_is_a_token_bucket_and_bans_a_flooder():
    p = DefenceParams(rate=2.0, burst=3.0, ban=5.0)
    rl = RateLimit(p, 1)
    flood = _report(VEHICLE_BASE, n=10)
    flood["recv"] = 10.0 + 0.01 * np.arange(10)
    honest = _report(VEHICLE_BASE + 1, n=2)
    honest["recv"] = [10.0, 10.5]
    why = rl.judge(np.concatenate([flood, honest]), 10.0).tolist()
    assert why[:3] == ["", "", ""] and set(why[3:10]) == {"rate"}
    assert why[10:] == ["", ""]
    assert rl.to_close().tolist() == [0]
    later = _report(VEHICLE_BASE, t=14.0, recv=14.0)
    assert rl.judge(later, 14.0).tolist() == ["rate"]  # banned for 5 s from 10.03 s
    assert rl.judge(_report(VEHICLE_BASE, t=16.0, recv=16.0), 16.0).tolist() == [""]


@pytest.mark.parametrize("name", ["max_age", "rate", "lane_tolerance"])
def test_defence_params_refuse_bad_values(name):
    from v2i.errors import ConfigError

    with pytest.raises(ConfigError, match=name):
        DefenceParams(**{name: -1.0})
