import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from v2i.control.base import SignalTiming, program_timing
from v2i.control.signal import DueBank, SignalHead
from v2i.scenarios import single_junction


def _junction():
    return single_junction().network.junctions[0]


def test_open_loop_program_is_42_green_3_yellow():
    j = _junction()
    h = SignalHead(j, program_timing(j))
    changes = h.advance(180.0)
    assert [t for t, _ in changes] == [42, 45, 87, 90, 132, 135, 177, 180]
    assert changes[0][1] == {"W2C": "y", "S2C": "r"} and changes[1][1] == {"W2C": "r", "S2C": "G"}
    assert np.allclose(np.diff(h.onsets), 45.0)


def test_request_waits_for_min_state_and_goes_through_yellow():
    h = SignalHead(_junction(), SignalTiming(min_state=8, max_state=(45, 45), yellow=3))
    h.request(1, 1.0)
    assert h.advance(4.9) == []
    ((t, c),) = h.advance(5.0)  # yellow at 8 - 3 s so that the state lasts 8 s
    assert t == 5.0 and c == {"W2C": "y", "S2C": "r"}
    ((t, c),) = h.advance(8.0)
    assert t == 8.0 and c["S2C"] == "G"


def test_request_for_current_phase_holds_until_max():
    h = SignalHead(_junction(), SignalTiming(min_state=8, max_state=(45, 45), yellow=3))
    h.request(0, 1.0)
    assert [t for t, _ in h.advance(45.0)] == [42.0, 45.0]


@settings(max_examples=60, deadline=None)
@given(
    min_state=st.floats(4.0, 20.0),
    extra=st.floats(0.0, 60.0),
    yellow=st.floats(0.0, 3.5),
    all_red=st.floats(0.0, 0.5),
    seed=st.integers(0, 10_000),
)
def test_p1_and_state_durations_under_random_requests(min_state, extra, yellow, all_red, seed):
    """P1: never two phases green/yellow together; min and max state durations respected."""
    j = _junction()
    tm = SignalTiming(min_state=min_state, max_state=(min_state + extra,) * 2, yellow=yellow, all_red=all_red)
    h = SignalHead(j, tm)
    rng = np.random.default_rng(seed)
    t = 0.0
    for _ in range(400):
        t += 0.5
        if rng.random() < 0.3:
            h.request(int(rng.integers(0, 2)), t)
        for _tc, colors in h.advance(t):
            lit = [e for e, c in colors.items() if c in "Gy"]
            assert len(lit) <= 1
        lit = [e for e, c in h.colors(t).items() if c in "Gy"]
        assert len(lit) <= 1
    gaps = np.diff(h.onsets)
    assert np.all(gaps >= min_state - 1e-6)
    assert np.all(gaps <= min_state + extra + 1e-6)


@settings(max_examples=60, deadline=None)
@given(
    min_state=st.floats(4.0, 20.0),
    extra=st.floats(0.0, 60.0),
    yellow=st.floats(0.0, 3.5),
    all_red=st.floats(0.0, 0.5),
    seed=st.integers(0, 10_000),
)
def test_due_is_the_next_transition(min_state, extra, yellow, all_red, seed):
    """Before ``due`` advance changes nothing; at ``due`` it makes a change; the bound bank follows."""
    tm = SignalTiming(min_state=min_state, max_state=(min_state + extra,) * 2, yellow=yellow, all_red=all_red)
    h, twin = SignalHead(_junction(), tm), SignalHead(_junction(), tm)
    bank = np.full(3, -1.0)
    h.bind(bank, 2)
    rng = np.random.default_rng(seed)
    t = 0.0
    for _ in range(300):
        t += float(rng.choice([0.1, 0.5, 1.0]))
        if rng.random() < 0.3:
            ph = int(rng.integers(0, 2))
            h.request(ph, t)
            twin.request(ph, t)
        assert bank[2] == h.due
        want = twin.advance(t)  # the reference: advanced at every step
        if h.due > t + 1e-9:
            assert want == []
        else:
            assert h.advance(t) == want and want
        assert h.due > t + 1e-9 and bank[2] == h.due
        assert (h.phase, h.target, h.onset) == (twin.phase, twin.target, twin.onset)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 6))
def test_due_bank_keeps_the_earliest(seed, n):
    """``DueBank.earliest`` is the minimum of the slots after any sequence of writes, earlier or later."""
    rng = np.random.default_rng(seed)
    bank = DueBank(np.full(n, np.inf))
    for _ in range(200):
        slot = int(rng.integers(0, n))
        t = float(rng.choice([rng.uniform(0, 100), np.inf, bank.due[slot]]))
        bank.set(slot, t)
        if rng.random() < 0.5:
            assert bank.earliest() == bank.due.min()
    assert bank.earliest() == bank.due.min()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), all_red=st.floats(0.0, 2.0))
def test_advance_without_colours_runs_the_same_transitions(seed, all_red):
    """``advance(t, colours=False)`` makes the changes ``advance(t)`` makes, at the same times, without their colours."""
    tm = SignalTiming(min_state=8.0, max_state=(30.0, 30.0), yellow=3.0, all_red=all_red)
    h, twin = SignalHead(_junction(), tm), SignalHead(_junction(), tm)
    rng = np.random.default_rng(seed)
    t = 0.0
    for _ in range(200):
        t += float(rng.choice([0.5, 1.0, 4.0]))
        if rng.random() < 0.3:
            ph = int(rng.integers(0, 2))
            h.request(ph, t)
            twin.request(ph, t)
        got, want = h.advance(t, colours=False), twin.advance(t)
        assert [tc for tc, _ in got] == [tc for tc, _ in want]
        assert all(c is None for _, c in got)
        assert (h.phase, h.target, h.onset, h.pending, h.due) == (
            twin.phase,
            twin.target,
            twin.onset,
            twin.pending,
            twin.due,
        )
    assert h.onsets == twin.onsets


def test_request_for_the_running_state_changes_nothing():
    """Asking for the phase that is green, with nothing pending, leaves the head as it was (its due time included)."""
    tm = SignalTiming(min_state=8.0, max_state=(30.0, 30.0), yellow=3.0)
    h = SignalHead(_junction(), tm)
    bank = np.full(1, -1.0)
    h.bind(bank, 0)
    before = (h.phase, h.pending, h.target, h.due)
    h.request(h.phase, 5.0)
    assert (h.phase, h.pending, h.target, h.due) == before and bank[0] == h.due
    h.request(1 - h.phase, 6.0)  # a real request: the yellow starts at once (the minimum allows it from 5 s)
    assert h.pending == 1 - h.phase and h.due == 6.0
    h.request(h.phase, 7.0)  # withdraws it
    assert h.pending is None and h.due == before[3]
