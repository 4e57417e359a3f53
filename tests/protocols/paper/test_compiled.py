"""The paper protocol's compiled loops give what its numpy code gives (v2i.protocols.paper.compiled).

Each kernel runs only where numba is loaded already (by the comm model); a
run with them and the same run without them (``dynamic_map.USE_COMPILED``
False) must be the same to the bit: maps, messages handed to the radio,
requests and counts.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.control import election
from v2i.params import V2IParams
from v2i.protocols.paper import dynamic_map
from v2i.protocols.paper.intersection import IntersectionApp
from v2i.protocols.paper.vehicle import OPEN, VehicleApp
from v2i.scenarios import single_junction
from v2i.simulation import Simulation
from v2i.types import EVENT_DTYPE, VEHICLE_BASE, Event, Kind, VehicleStates, messages


def _same(a, b) -> bool:
    """Two maps hold the same records, field for field (both blocks, nan where nan)."""
    return np.array_equal(a._i, b._i) and np.array_equal(a._f, b._f, equal_nan=True)


@pytest.fixture
def kernels():
    import numba  # noqa: F401  (the kernels run where numba is loaded)

    assert dynamic_map.compiled() is not None
    return dynamic_map.compiled()


def _both(fn):
    """``fn()`` with the kernels, then with numpy alone."""
    out = []
    for use in (True, False):
        dynamic_map.USE_COMPILED = use
        try:
            out.append(fn())
        finally:
            dynamic_map.USE_COMPILED = True
    return out


@settings(deadline=None)  # the first example loads the kernel
@given(
    st.lists(st.tuples(st.integers(0, 3), st.sampled_from([0.0, -0.0, 0.5, 1.0, np.inf, -np.inf, np.nan])), max_size=40)
)
def test_lex_order_is_numpys_lexsort(entries):
    import numba  # noqa: F401

    kernels = dynamic_map.compiled()
    ck = np.array([e[0] for e in entries], np.int64)
    t = np.array([e[1] for e in entries], float)
    assert kernels.lex_order(ck, t).tolist() == np.lexsort((t, ck)).tolist()


class _Radio:
    """Records what an application hands to the radio (bytes), and numbers the connections it opens."""

    def __init__(self) -> None:
        self.calls: list = []
        self._conn = 100

    def send(self, msgs, t):
        self.calls.append(("send", msgs.dtype.str, msgs.tobytes(), t))

    def broadcast(self, msgs, t):
        self.calls.append(("broadcast", msgs.dtype.str, msgs.tobytes(), t))

    def connect(self, src, dst, t):
        conns = np.arange(self._conn, self._conn + np.size(src), dtype=np.int64)
        self._conn += conns.size
        self.calls.append(("connect", np.asarray(src).tobytes(), np.asarray(dst).tobytes(), t))
        return conns

    def close(self, conns, t):
        self.calls.append(("close", np.asarray(conns).tobytes(), t))


def _events(rows):
    ev = np.zeros(len(rows), EVENT_DTYPE)
    for i, r in enumerate(rows):
        ev[i] = r
    return ev


def test_rsu_receive_screens_maps_and_requests_as_numpy(kernels):
    net = single_junction(400, 1.0, duration=100).network
    params = V2IParams()
    v1, v2, v3 = VEHICLE_BASE + 1, VEHICLE_BASE + 2, VEHICLE_BASE + 3
    est = int(Event.ESTABLISHED)
    deliveries = [
        (messages(0), _events([(4, est, 0.1, v1, 0), (7, est, 0.2, v2, 0), (300, est, 0.2, v3, 0)])),
        (
            messages(
                9,
                kind=int(Kind.REPORT),
                src=[v1, v2, v1, v2, v1, v3, v1, v2, v1],
                dst=[0, 0, 0, 0, 0, 0, 0, 0, VEHICLE_BASE + 9],
                conn=[4, 7, 4, 7, 4, 300, 4, 5, 4],
                size=30,
                sent=0.3,
                recv=[0.31, 0.32, 0.33, 0.3, 0.35, 0.36, 0.37, 0.38, 0.39],
                x=[10.0, 0.0, 8.0, -3.0, 8.0, 1.0, np.nan, 5.0, 1.0],
                y=[-100.0, 50.0, -90.0, 20.0, -90.0, 2.0, 1.0, 5.0, 1.0],
                stamp=[0.3, 0.3, 0.32, 0.29, 0.32, 0.3, 0.3, 0.3, 0.3],
                speed=[12.0, np.nan, 11.0, 3.0, 11.0, 0.0, 1.0, 1.0, 1.0],
            ),
            _events([]),
        ),
        (
            messages(
                4,
                kind=[int(Kind.REQUEST), int(Kind.REQUEST), 42, int(Kind.BEACON)],
                src=[v1, v2, v1, 0],
                dst=0,
                conn=[4, 7, 4, -1],
                size=[30, 30, 30, 5000],
                recv=0.6,
                value=[0, 1, 0, 0],
                x=1.0,
                y=2.0,
                stamp=0.5,
            ),
            _events([(7, int(Event.CLOSED), 0.7, v2, 0), (9, int(Event.FAILED), 0.7, v1, 0)]),
        ),
    ]

    def run():
        rsu = IntersectionApp(net, np.array([0]), params)
        for msgs, events in deliveries:
            rsu.receive(msgs, events)
        return rsu

    a, b = _both(run)
    assert _same(a.map, b.map) and len(a.map) == 1  # v1 and v2 went with their connections
    assert a.requests == b.requests and len(a.requests) == 2
    assert a.screen.rejected == b.screen.rejected and sum(a.screen.rejected.values()) == 4
    assert np.array_equal(a.screen._peer[: b.screen._peer.shape[0]], b.screen._peer)
    assert np.array_equal(a._approaches(), b._approaches()) and np.array_equal(
        a._synchronised(0.9), b._synchronised(0.9)
    )


def test_vehicle_receive_and_tick_as_numpy(kernels):
    params = V2IParams()
    rng = np.random.default_rng(4)
    n_trips = 30
    beacon = int(Kind.BEACON)

    def run():
        app = VehicleApp(n_trips, params, tick=0.5, rng=np.random.default_rng(1))
        radio = _Radio()
        for k in range(24):
            t = 0.5 * k
            ids = np.sort(rng.choice(n_trips, 20, replace=False)) if k % 6 == 0 else app.ids
            # A read in the backend's order (not by id), with unequipped vehicles among the rows.
            read = np.concatenate([rng.permutation(ids), n_trips + np.arange(5)])
            app.observe_states(
                VehicleStates(
                    id=read,
                    x=rng.uniform(-200, 200, read.size),
                    y=rng.uniform(-200, 200, read.size),
                    speed=rng.uniform(0, 14, read.size),
                    edge=(read % 4).astype(np.int32),
                    pos=np.zeros(read.size),
                    equipped=read < n_trips,
                    depart_time=np.zeros(read.size),
                )
            )
            rx = rng.choice(ids, 25) + VEHICLE_BASE
            msgs = messages(
                25, kind=beacon, src=rng.integers(0, 3, 25), dst=rx, recv=t + 0.01, x=rng.uniform(-50, 50, 25)
            )
            opened = (app.state == 1).nonzero()[0]  # OPENING: the radio answers with events
            rows = [(app.conn[v], int(Event.ESTABLISHED), t, v + VEHICLE_BASE, app.target[v]) for v in opened[::2]]
            rows += [(app.conn[v], int(Event.CLOSED), t, v + VEHICLE_BASE, app.target[v]) for v in opened[1::3]]
            live = (app.state == OPEN).nonzero()[0]
            if live.size:  # elections: over the open connection, a stale one, and of a vehicle gone
                el = messages(
                    3, kind=int(Kind.ELECTED), src=0, dst=live[:1].repeat(3) + VEHICLE_BASE, conn=app.conn[live[0]]
                )
                el["conn"][1] += 1000
                el["dst"][2] = VEHICLE_BASE + np.setdiff1d(np.arange(n_trips), app.ids)[0]
                msgs = np.concatenate([msgs, el])
            app.receive(msgs, _events(rows), radio, t)
            app.tick(radio, t)
        return app, radio.calls

    state = rng.bit_generator.state

    def again():
        rng.bit_generator.state = state  # the same inputs for both
        return run()

    (a, calls_a), (b, calls_b) = _both(again)
    assert calls_a == calls_b
    sent_kinds = {c[2][0] for c in calls_a if c[0] == "send"}  # a message row starts with its kind
    assert sent_kinds == {int(Kind.REPORT), int(Kind.REQUEST)}
    assert _same(a.map, b.map) and len(a.map)
    for name in ("state", "target", "conn", "next_report", "ids", "x", "y", "edge", "speed", "_at"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize(
    "protocol, params",
    [("paper", {"malformed": "0.5", "disconnect": "40,80"}), ("bsm", {"malformed": "0.5"})],
)
def test_a_run_with_the_kernels_is_the_numpy_run(protocol, params, monkeypatch):
    def run(use):
        monkeypatch.setattr(dynamic_map, "USE_COMPILED", use)
        monkeypatch.setattr(election, "USE_COMPILED", use)
        trace = io.StringIO()
        sim = Simulation(
            "single-junction", comm="statistical", protocol=protocol, duration=120, seed=5, params=params, trace=trace
        )
        r = sim.run().to_dict()
        r.pop("wall_time_s")
        return r, trace.getvalue()

    compiled, plain = run(True), run(False)
    assert compiled == plain
    assert compiled[0]["messages_sent"] > 0 and compiled[0]["faults"]["malformed_injected"] > 0


def test_the_compiled_screen_accepts_and_counts_as_numpy(kernels):
    from v2i.protocols.screen import Screen, to_rsus

    v = VEHICLE_BASE + 7
    m = messages(9, kind=int(Kind.REPORT), src=v, dst=0, conn=3, size=30, x=1.0, y=2.0, stamp=1.0)
    m["kind"][1] = 42
    m["x"][2] = np.nan
    m["size"][3] = 99999
    m["conn"][4] = 9
    m["dst"][5] = v  # to a vehicle: not the screen's
    m["kind"][6] = int(Kind.BSM)
    m["conn"][6] = -1
    m["stamp"][7] = np.inf
    screens = []
    for _ in range(2):
        s = Screen()
        s.learn(_events([(3, int(Event.ESTABLISHED), 1.0, v, 0)]))
        screens.append(s)
    a, b = screens
    assert a.screened(kernels.screened, m).tolist() == b.accepted(m, to_rsus(m)).tolist() == [0, 6, 8]
    assert a.rejected == b.rejected == {"wrong_type": 1, "non_finite": 2, "oversize": 1, "unknown_conn": 1}
