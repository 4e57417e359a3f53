"""The row utilities the columnar comm models share."""

from __future__ import annotations

import numpy as np
import pytest

from v2i.comm.base import MESSAGE_DTYPE
from v2i.comm.pending import BROADCAST, SEND, PendingRows, RowPool, join
from v2i.comm.radio import position_args
from v2i.errors import ConfigError


def _rows(n, start=0.0):
    m = np.zeros(n, MESSAGE_DTYPE)
    m["src"] = np.arange(n)
    m["sent"] = start + np.arange(n)
    return m


def test_join_keeps_order_and_values():
    parts = [_rows(3), _rows(1, 10.0), _rows(0), _rows(2, 20.0)]
    out = join(parts, MESSAGE_DTYPE)
    assert out.dtype == MESSAGE_DTYPE
    assert np.array_equal(out, np.concatenate(parts))
    assert join([], MESSAGE_DTYPE).dtype == MESSAGE_DTYPE and join([], float).size == 0
    assert np.array_equal(join([np.arange(3), np.arange(2)], np.int64), [0, 1, 2, 0, 1])


def test_row_pool_take_and_put_back():
    pool = RowPool("t", t=float, conn=np.int64)
    pool.add(t=np.array([3.0, 1.0]), conn=np.array([7, 8]))
    pool.add(t=2.0, conn=np.array([9]))  # a scalar column is repeated
    assert pool.min_key == 1.0 and pool.size() == 3
    cols = pool.take()
    assert cols["t"].tolist() == [3.0, 1.0, 2.0] and cols["conn"].tolist() == [7, 8, 9]
    assert pool.min_key == np.inf and pool.size() == 0
    pool.put_back(cols, cols["t"] > 1.5)
    assert pool.min_key == 2.0 and pool.take()["conn"].tolist() == [7, 9]


def test_pending_rows_by_operation_in_time_order():
    q = PendingRows()
    q.add(SEND, _rows(3, 5.0), np.array([5.0, 7.0, 6.0]))
    q.add(BROADCAST, _rows(2, 1.0), np.array([1.0, 9.0]))
    assert q.min_tau == 1.0 and len(q) == 5
    out = q.take(6.5)
    assert [(op, tau.tolist()) for op, _, tau in out] == [(BROADCAST, [1.0]), (SEND, [5.0, 6.0])]
    assert out[1][1]["sent"].tolist() == [5.0, 7.0]  # rows follow their times
    assert q.min_tau == 7.0 and len(q) == 2
    assert q.take(6.9) == []


def test_position_args():
    t, ids, xy = position_args([1, 2], [[0, 0], [1, 1]], 3)
    assert t == 3.0 and ids.dtype == np.int64 and xy.shape == (2, 2)
    with pytest.raises(ConfigError, match="finite"):
        position_args([1], [[np.nan, 0]], 0)
    with pytest.raises(ConfigError, match="2 ids but 1 positions"):
        position_args([1, 2], [[0, 0]], 0)


def test_row_pool_take_due_keeps_the_rest_in_order():
    pool = RowPool("t", t=float, conn=np.int64)
    pool.add(t=np.array([1.0, 5.0, 2.0]), conn=np.array([1, 2, 3]))
    pool.add(t=np.array([9.0]), conn=np.array([4]))
    pool.add(t=np.array([0.5]), conn=np.array([5]))
    due = pool.take_due(2.0)
    assert due["conn"].tolist() == [1, 3, 5] and due["t"].tolist() == [1.0, 2.0, 0.5]
    assert pool.min_key == 5.0
    assert pool.take()["conn"].tolist() == [2, 4]


def test_take_rows_and_join_copy_the_bytes_of_numpy_indexing():
    from v2i.comm.pending import take_rows

    rng = np.random.default_rng(3)
    rows = _rows(50)
    rows["x"], rows["kind"] = rng.random(50), rng.integers(0, 7, 50)
    idx = rng.integers(0, 50, 80)
    mask = rng.random(50) < 0.4
    assert take_rows(rows, idx).tobytes() == rows[idx].tobytes()
    assert take_rows(rows, mask).tobytes() == rows[mask].tobytes()
    assert take_rows(rows, idx).dtype == MESSAGE_DTYPE
    parts = [rows[:3], rows[10:11], rows[:0], rows[::7]]
    assert join(parts).tobytes() == np.concatenate(parts).tobytes()


def test_row_pool_put_with_known_bounds():
    pool = RowPool("t", t=float, conn=np.int64)
    pool.put(np.array([4.0, 2.0]), np.array([1, 2]), lo=2.0, hi=4.0)
    pool.put(np.zeros(0), np.zeros(0, np.int64))  # no rows: nothing queued
    pool.put(np.array([1.0]), np.array([3]))  # bounds from the key column
    assert pool.min_key == 1.0 and pool.size() == 3
    assert pool.take_due(3.0)["conn"].tolist() == [2, 3] and pool.min_key == 4.0


def test_row_pool_take_due_of_parts_with_messages():
    pool = RowPool("t", t=float, msg=MESSAGE_DTYPE)
    pool.put(np.array([1.0, 5.0, 2.0]), _rows(3))
    pool.put(np.array([9.0, 8.0]), _rows(2, 10.0))
    pool.put(np.array([3.0]), _rows(1, 20.0))
    due = pool.take_due(3.0)
    assert due["t"].tolist() == [1.0, 2.0, 3.0] and due["msg"]["sent"].tolist() == [0.0, 2.0, 20.0]
    assert pool.min_key == 5.0 and pool.size() == 3
    assert pool.take_due(4.0)["t"].size == 0 and pool.size() == 3
    rest = pool.take_due(100.0)
    assert rest["t"].tolist() == [5.0, 9.0, 8.0] and rest["msg"]["sent"].tolist() == [1.0, 10.0, 11.0]
    assert pool.min_key == np.inf and pool.size() == 0


def test_pending_rows_with_a_compiled_order():
    from v2i.comm import statkernels as sk

    for order in (None, sk.time_order):
        q = PendingRows(order)
        q.add(SEND, _rows(4), np.array([3.0, 1.0, 2.0, 1.0]))
        ((op, m, tau),) = q.take(5.0)
        assert op == SEND and tau.tolist() == [1.0, 1.0, 2.0, 3.0] and m["src"].tolist() == [1, 3, 2, 0]


@pytest.mark.parametrize("seed", range(4))
def test_pending_rows_with_a_compiled_sort_take_the_same_rows(seed):
    """``sort`` (the order and both takes in one compiled call) against ``order`` and numpy's takes."""
    from v2i.comm import statkernels as sk

    rng = np.random.default_rng(seed)
    a, b = PendingRows(sk.time_order), PendingRows(sk.time_order, sort=sk.time_sorted)
    for step in range(30):
        for _ in range(int(rng.integers(0, 3))):
            op, n = int(rng.integers(0, 3)), int(rng.integers(1, 12))
            rows = _rows(n, step)
            rows["dst"] = rng.integers(0, 100, n)
            tau = step + np.round(rng.uniform(0, 2, n), 1)  # ties, and rows in order now and then
            if rng.random() < 0.3:
                tau.sort()
            a.add(op, rows, tau)
            b.add(op, rows, tau)
        ta, tb = a.take(step + 0.5), b.take(step + 0.5)
        assert len(ta) == len(tb)
        for (op1, m1, t1), (op2, m2, t2) in zip(ta, tb):
            assert op1 == op2 and m1.tobytes() == m2.tobytes() and m1.dtype == m2.dtype
            assert t1.tobytes() == t2.tobytes()
        assert a.min_tau == b.min_tau


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("seed", range(5))
def test_row_pool_take_due_is_the_joined_rows_masked(seed, compiled):
    """Parts wholly due, wholly later and straddling, taken over many instants: the rows of one joined mask each time."""
    from v2i.comm.pending import SEGMENT_DTYPE
    from v2i.comm.statistical import _split_part

    rng = np.random.default_rng(seed)
    pool = RowPool("seg.at", _split_part if compiled else None, msg=MESSAGE_DTYPE, seg=SEGMENT_DTYPE)
    queued = []  # (key, msg row, seg row) in the order added
    for step in range(40):
        for _ in range(int(rng.integers(0, 3))):
            n = int(rng.integers(1, 6))
            seg = np.zeros(n, SEGMENT_DTYPE)
            seg["at"], seg["cd"] = step + rng.choice([0.2, 0.7, 1.5, 3.0, 12.0], n), rng.integers(0, 99, n)
            msg = _rows(n, 100.0 * step)
            pool.put(msg, seg)
            queued += list(zip(seg["at"], msg, seg))
        until = step + 0.5
        got = pool.take_due(until)
        want = [(m, s) for k, m, s in queued if k <= until]
        queued = [q for q in queued if q[0] > until]
        assert got["msg"].tobytes() == b"".join(m.tobytes() for m, _ in want)
        assert got["seg"].tobytes() == b"".join(s.tobytes() for _, s in want)
        assert pool.size() == len(queued) and pool.min_key == min((q[0] for q in queued), default=np.inf)
        assert len(pool._parts) <= 9


def test_handover_batch_is_handover_rows_taken():
    from v2i.comm import statkernels as sk

    rng = np.random.default_rng(4)
    rows = _rows(30)
    rows["sent"] = rng.choice([np.nan, 1.0, 2.0, 2.5, 3.0, np.inf], 30)
    rows["x"] = rng.random(30)
    now_rows, later_rows, tau, invalid = sk.handover_rows(rows["sent"], 2.0)
    now, later, tau2, lo, hi, invalid2 = sk.handover_batch(rows, 2.0)
    want = rows.take(now_rows)
    want["sent"][np.isnan(want["sent"])] = 2.0
    assert now.tobytes() == want.tobytes() and later.tobytes() == rows.take(later_rows).tobytes()
    assert np.array_equal(tau, tau2) and (lo, hi, invalid2) == (tau.min(), tau.max(), invalid)
