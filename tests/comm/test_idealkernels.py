"""The ideal channel's compiled loops against its numpy code: the same rows, events and counters."""

from __future__ import annotations

import attrs
import numpy as np
import pytest

from v2i.comm import VEHICLE_BASE, IdealComm, Kind, ideal, messages

pytest.importorskip("numba")


def _script(m: IdealComm, seed: int, range_m: float) -> list:
    """A random run of the channel: what each call gave back, every delivery and the counters."""
    rng = np.random.default_rng(seed)
    m.attach(np.arange(4), np.array([[0.0, 0.0], [100.0, 0.0], [50.0, 80.0], [200.0, 200.0]]))
    veh = VEHICLE_BASE + np.arange(40, dtype=np.int64)
    out = []
    opened = np.zeros(0, np.int64)
    for step in range(60):
        t = 0.5 * step
        if step % 2 == 0:
            present = np.sort(rng.choice(veh, size=int(rng.integers(0, 40)), replace=False))
            m.update_positions(rng.permutation(present), rng.uniform(-80, 260, (present.size, 2)), t)
        else:
            present = m.nodes.ids[m.nodes.ids >= VEHICLE_BASE]
        if present.size:
            src = rng.choice(present, size=int(rng.integers(1, 5)))
            ids = m.connect(src, rng.integers(0, 5, src.size), t)  # RSU 4 does not exist
            out.append(ids)
            opened = np.concatenate([opened, ids])
        n = int(rng.integers(0, 30))
        if n and opened.size:
            conn = rng.choice(np.concatenate([opened, [-1, 10_000]]), n)
            c = np.clip(conn, 0, m.conns.n - 1)
            ends = np.where(rng.random(n) < 0.5, m.conns.src[c], m.conns.dst[c])
            sent = t + rng.choice([0.0, 0.1, 0.3, 0.7, np.nan, np.inf, -1.0], n)
            m.send(messages(n, kind=Kind.REPORT, src=ends, conn=conn, size=rng.integers(1, 60, n), sent=sent), t)
        senders = np.concatenate([np.arange(5), rng.choice(veh, 3)])  # RSU 4 absent, vehicles maybe
        sent = t + rng.choice([0.0, 0.2, 0.45, np.nan], senders.size)
        m.broadcast(messages(senders.size, kind=Kind.BEACON, src=senders, size=30, sent=sent), t)
        k = int(rng.integers(0, 4))
        m.unicast(messages(k, kind=Kind.BEACON, src=rng.choice(veh, k), dst=rng.integers(0, 4, k), size=30, sent=t), t)
        if opened.size and rng.random() < 0.2:
            m.close(rng.choice(opened, 2), t)
        for until in (t, t + 0.25):
            d = m.advance(until)
            out += [d.messages.tobytes(), d.events.tobytes()]
    out.append(attrs.asdict(m.stats()))
    return out


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("range_m", [60.0, 114.0, 1e9])
def test_compiled_channel_is_the_numpy_channel(monkeypatch, seed, range_m):
    want = _script(IdealComm(range_m=range_m), seed, range_m)
    monkeypatch.setattr(ideal, "USE_COMPILED", False)
    got = _script(IdealComm(range_m=range_m), seed, range_m)
    assert len(got) == len(want)
    st = want[-1]  # the script reaches every branch: deliveries, drops, failed and broken connections
    assert st["tcp_delivered"] and st["udp_received"] and st["dropped"] and st["connections_failed"]
    assert st["tcp_delivered"] < st["tcp_sent"]
    for g, w in zip(got, want):
        assert np.array_equal(g, w) if isinstance(g, np.ndarray) else g == w


def test_the_channel_compiles_once_numba_is_loaded(monkeypatch):
    m = IdealComm(range_m=100.0)
    m.attach(np.array([0]), np.array([[0.0, 0.0]]))
    m.update_positions(VEHICLE_BASE + np.arange(2), np.array([[10.0, 0.0], [150.0, 0.0]]), 0.0)
    assert m._kernels is not None  # numba is loaded in the test process
    monkeypatch.setattr(ideal, "USE_COMPILED", False)
    m.attach(np.array([0]), np.array([[0.0, 0.0]]))
    m.update_positions(VEHICLE_BASE + np.arange(2), np.array([[10.0, 0.0], [150.0, 0.0]]), 0.0)
    assert m._kernels is None


def test_split_rows_is_pending_split():
    from v2i.comm.idealkernels import split_rows
    from v2i.comm.pending import split

    rng = np.random.default_rng(3)
    for n in (0, 1, 5, 50):
        sent = rng.choice([0.0, 1.0, 2.0, 2.5, np.nan, np.inf, -np.inf], n)
        msgs = messages(n, kind=Kind.REPORT, src=VEHICLE_BASE, size=30, sent=sent)
        for g, w in zip(split_rows(msgs, 2.0), split(msgs, 2.0)):
            assert np.array_equal(np.asarray(g).tobytes(), np.asarray(w).tobytes()) if np.ndim(w) else g == w
