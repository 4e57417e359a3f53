import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.protocols.paper.dynamic_map import APPROACHING, LEAVING, DynamicMap


def test_fields_and_state_from_distance():
    m = DynamicMap(depth=4)
    m.upsert([0], [10], 0.0, [100.0], [0.0], conn=[5])
    m.upsert([0], [10], 0.5, [80.0], [0.0])
    row = m.find([0], [10])[0]
    assert m.conn[row] == 5 and m.fst[row] == 0.0 and m.lst[row] == 0.5
    assert m.r[row] == 80 and m.cos[row] == 1.0 and m.sin[row] == 0.0 and m.state[row] == APPROACHING
    m.upsert([0], [10], 1.0, [0.0], [-130.0])
    assert m.state[row] == LEAVING and m.sin[row] == -1.0
    m.upsert([0], [10], 1.5, [0.0], [-130.0])  # not moving: state kept
    assert m.state[row] == LEAVING
    t, x, y = m.trajectory(row)
    assert t.tolist() == [0.0, 0.5, 1.0, 1.5] and x.tolist() == [100, 80, 0, 0]


def test_trajectory_ring_keeps_latest_in_order():
    m = DynamicMap(depth=3)
    for k in range(5):
        m.upsert([1], [2], float(k), [float(10 - k)], [0.0])
    t, x, _ = m.trajectory(0)
    assert t.tolist() == [2.0, 3.0, 4.0]


def test_expiry_after_map_length_and_synchronisation():
    m = DynamicMap()
    m.upsert([0, 0, 1], [1, 2, 1], [0.0, 3.0, 3.0], [5, 5, 5], [0, 0, 0])
    assert m.synchronised(np.array([0, 1, 2]), 4.0, 2.0).tolist() == [False, True, True]
    m.expire(5.0, 5.0)  # heard at 0.0: exactly map_length old, kept
    assert len(m) == 3
    m.expire(5.1, 5.0)
    assert len(m) == 2 and m.synchronised(np.array([0]), 4.0, 2.0).tolist() == [True]


def test_repeated_key_in_one_batch_keeps_every_entry():
    m = DynamicMap()
    m.upsert([0, 0], [3, 3], [1.0, 0.5], [10.0, 20.0], [0.0, 0.0])
    t, x, _ = m.trajectory(0)
    assert t.tolist() == [0.5, 1.0] and x.tolist() == [20.0, 10.0] and m.state[0] == APPROACHING


@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5), st.floats(0, 50)), max_size=60))
def test_table_stays_sorted_and_unique(rows):
    m = DynamicMap()
    for o, k, t in rows:
        m.upsert([o], [k], t, [1.0], [1.0])
    assert np.all(np.diff(m.ck) > 0)
    assert len(m) == len({(o, k) for o, k, _ in rows})
    m.remove_owners(np.array([0, 1]))
    assert not np.isin(m.owner, [0, 1]).any()


def test_reported_speed_is_kept():
    m = DynamicMap()
    m.upsert([0], [1], 0.0, [10.0], [0.0], speed=[12.5])
    m.upsert([0], [2], 0.0, [10.0], [0.0])
    assert m.speed[m.find([0], [1])[0]] == 12.5 and np.isnan(m.speed[m.find([0], [2])[0]])


def _columns(m):
    names = ("ck", "owner", "key", "conn", "traj_n", "state", "fst", "lst", "x", "y", "r", "cos", "sin", "speed")
    return {n: getattr(m, n).copy() for n in names} | {
        "traj_t": m.traj_t.copy(),
        "traj_x": m.traj_x.copy(),
        "traj_y": m.traj_y.copy(),
    }


def _same(a, b):
    ca, cb = _columns(a), _columns(b)
    return all(np.array_equal(ca[k], cb[k], equal_nan=True) for k in ca)


_entry = st.tuples(
    st.integers(0, 2),  # owner
    st.integers(0, 3),  # key
    st.sampled_from([0.0, 0.5, 1.0, 1.5]),  # t
    st.sampled_from([0.0, 0.01, 3.0, -4.0, 100.0]),  # x
    st.sampled_from([0.0, 0.02, 4.0, -130.0]),  # y
    st.integers(-1, 3),  # conn
    st.sampled_from([np.nan, 0.0, 12.5]),  # speed
)


@settings(deadline=None)
@given(st.lists(st.lists(_entry, max_size=14), max_size=6), st.integers(2, 4))
def test_a_batch_is_its_entries_one_by_one_in_time_order(batches, depth):
    # A key repeated in a batch is applied entry by entry, ordered by time (ties: batch order).
    batch, single = DynamicMap(depth), DynamicMap(depth)
    for rows in batches:
        if not rows:
            continue
        o, k, t, x, y, c, s = (np.array(col) for col in zip(*rows))
        batch.upsert(o, k, t, x, y, heard=t + 0.1, conn=c, speed=s)
        for i in sorted(range(len(rows)), key=lambda i: (o[i], k[i], t[i])):
            single.upsert(
                o[i : i + 1],
                k[i : i + 1],
                t[i : i + 1],
                x[i : i + 1],
                y[i : i + 1],
                heard=t[i : i + 1] + 0.1,
                conn=c[i : i + 1],
                speed=s[i : i + 1],
            )
    assert _same(batch, single)


@settings(deadline=None)  # the first example compiles the kernel (or loads it from numba's cache)
@given(st.lists(st.lists(_entry, max_size=14), max_size=6), st.integers(2, 4), st.booleans())
def test_compiled_upsert_leaves_the_numpy_table(batches, depth, given_fields):
    import numba  # noqa: F401  (the compiled upsert is used where numba is loaded)

    from v2i.protocols.paper import dynamic_map

    assert dynamic_map.compiled() is not None
    tables = []
    for use in (True, False):
        dynamic_map.USE_COMPILED = use
        try:
            m = DynamicMap(depth)
            for k, rows in enumerate(batches):
                if not rows:
                    m.expire(float(k), 1.0)
                    continue
                o, key, t, x, y, c, s = (np.array(col) for col in zip(*rows))
                extra = dict(heard=t + 0.25, conn=c, speed=s) if given_fields else {}
                m.upsert(o, key, t, x, y, **extra)
            tables.append(m)
        finally:
            dynamic_map.USE_COMPILED = True
    assert _same(*tables)


def test_owners_and_synchronisation_by_lookup():
    m = DynamicMap()
    m.upsert([0, 0, 2, 5], [1, 2, 1, 1], [0.0, 3.0, 3.0, 0.0], [5, 5, 5, 5], [0, 0, 0, 0])
    assert m.synchronised(np.array([5, 0, 2, 7]), 4.0, 2.0).tolist() == [False, False, True, True]
    m.remove_owners(np.array([5, 9, 0]))
    assert m.owner.tolist() == [2]
