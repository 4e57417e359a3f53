"""The signal head: one junction's light state machine with its timing rules.

A *state* lasts from its green onset to the next state's green onset,
clearance (yellow, then all-red) included (docs/model.md, section "8. Action"). The head

* switches automatically when a state reaches its maximum duration;
* switches on request, but never before the minimum duration: a request made
  earlier waits, and a newer request replaces it;
* always goes through the clearance, so two approaches of different phases are
  never green or yellow together (P1).

Transitions happen at their exact times, whatever the tick at which
:meth:`SignalHead.advance` is called.
"""

from __future__ import annotations

import numpy as np

from ..scenario import GREEN_LETTERS, Junction
from .base import SignalTiming

GREEN, YELLOW, RED = "G", "y", "r"


def approach_colors(junction: Junction, links: str) -> dict[str, str]:
    """Colour of every incoming edge of ``junction`` for a state string over its links.

    An approach is green (``"G"``) while one of its links is green, else
    yellow (``"y"``) while one of its links is yellow, else red (``"r"``);
    links of crossings and bicycle-only lanes are not approaches.

    Parameters
    ----------
    junction : Junction
        A light with links (``junction.links``, as a SUMO light has them).
    links : str
        One SUMO signal letter per link (``"GGrry"``).
    """
    out = dict.fromkeys(junction.incoming, RED)
    for link, c in zip(junction.links, links):
        if link.from_edge not in out:
            continue  # a crossing's or a bicycle lane's link
        if c in GREEN_LETTERS:
            out[link.from_edge] = GREEN
        elif c in "yY" and out[link.from_edge] == RED:
            out[link.from_edge] = YELLOW
    return out


class DueBank:
    """The next-transition times of a run's heads (:meth:`SignalHead.bind`), and the earliest of them.

    The loop asks :meth:`earliest` at every instant and advances heads only
    when one is due; the earliest is kept as the heads write their times,
    recomputed (one array minimum) only when the head that held it moves
    it later.

    Parameters
    ----------
    due : ndarray of float
        s, one slot per head (kept, not copied: ``due[slot]`` is the head's :attr:`SignalHead.due`).
    """

    __slots__ = ("due", "_min", "_stale")

    def __init__(self, due: np.ndarray) -> None:
        self.due = due
        self._min = float("inf")
        self._stale = True

    def set(self, slot: int, t: float) -> None:
        """Write head ``slot``'s next transition time ``t`` (s)."""
        due = self.due
        old = due[slot]
        due[slot] = t
        if t < self._min:
            self._min = t
        elif old <= self._min and t != old:
            self._stale = True  # the earliest head moved later

    def earliest(self) -> float:
        """s, the earliest next transition of all heads (inf for none)."""
        if self._stale:
            self._min = float(self.due.min()) if self.due.size else float("inf")
            self._stale = False
        return self._min


class SignalHead:
    """The light of one junction.

    Parameters
    ----------
    junction : Junction
        Its phases give which incoming edges are green in which phase.
    timing : SignalTiming
    """

    def __init__(self, junction: Junction, timing: SignalTiming) -> None:
        if len(timing.max_state) != len(junction.phases):
            raise ValueError("timing.max_state needs one entry per phase")
        self.junction = junction
        self.timing = timing
        self.n = len(junction.phases)
        self.phase = 0
        self.onset = 0.0
        self._start_at_offset(junction.offset)
        self.target: int | None = None  # phase being switched to (clearance running)
        self.clear_start = 0.0
        self.pending: int | None = None
        self._requested_at = 0.0
        self._red_shown = False
        #: Green onset times of new states (for the mean action interval).
        self.onsets: list[float] = [0.0]
        self._bank = None  # see bind
        self._slot = 0
        # A retime (fallback to the program) never switches before the time it was made.
        self._not_before = float("-inf")
        self._next_timing: SignalTiming | None = None  # timing to take at the next green onset
        #: s, earliest time at which :meth:`advance` changes anything (the next transition, as things stand).
        self.due = self._next_due()

    def bind(self, bank: DueBank | np.ndarray, slot: int) -> None:
        """Keep ``bank.due[slot]`` (a :class:`DueBank`, or a float array, shared by all heads of a run) equal to :attr:`due`.

        The loop then advances only the heads whose transition has come,
        with one array comparison instead of a call per junction, and none
        while the bank's earliest time is still to come.
        """
        if isinstance(bank, np.ndarray):
            bank = DueBank(bank)
        self._bank, self._slot = bank, int(slot)
        bank.set(self._slot, self.due)

    def _set_due(self) -> None:
        self.due = self._next_due()
        if self._bank is not None:
            self._bank.set(self._slot, self.due)

    def _next_due(self) -> float:
        """The time of the next transition :meth:`advance` would run (the conditions it tests, in its order)."""
        tm = self.timing
        if self.target is None:
            auto = self.onset + tm.max_state[self.phase] - tm.clearance
            if self.pending is not None:
                return max(
                    min(max(self.onset + tm.min_state - tm.clearance, self._requested_at), auto), self._not_before
                )
            return max(auto, self._not_before)
        if tm.all_red > 0 and not self._red_shown:
            return self.clear_start + tm.yellow
        return self.clear_start + tm.clearance

    def _start_at_offset(self, offset: float) -> None:
        # Phase 0's green onset is at ``offset`` modulo the cycle: find the
        # state running at t = 0 and its onset (<= 0).
        cycle = sum(self.timing.max_state)
        t = -(offset % cycle) if offset else 0.0
        k = 0
        while t + self.timing.max_state[k] <= 0:
            t += self.timing.max_state[k]
            k = (k + 1) % self.n
        self.phase, self.onset = k, t

    # -- queries ---------------------------------------------------------------
    @property
    def in_clearance(self) -> bool:
        """Whether the light is in the yellow or all-red before a new state."""
        return self.target is not None

    def age(self, t: float) -> float:
        """s, time since the current state's green onset at ``t`` (s)."""
        return t - self.onset

    def colors(self, t: float) -> dict[str, str]:
        """Colour of every incoming edge at time ``t`` (after :meth:`advance`).

        With links (a SUMO light), an approach is green while one of its
        links is, else yellow while one of its links is.
        """
        links = self.link_state(t)
        if links is not None:
            return approach_colors(self.junction, links)
        green = self.junction.phases[self.phase].green
        if self.target is None:
            return {e: GREEN if e in green else RED for e in self.junction.incoming}
        yellow = t < self.clear_start + self.timing.yellow_after(self.phase)
        return {e: (YELLOW if yellow else RED) if e in green else RED for e in self.junction.incoming}

    def link_state(self, t: float) -> str | None:
        """The light's state string over its links at ``t`` (None for a light without links).

        During green, the phase's own state. During the clearance towards the
        next phase, a link green in both keeps its green, a link green now
        but not next shows yellow (then red in the all-red), any other link
        red; letters that are not signals (``O`` off, ``s`` stop) are kept.
        """
        j = self.junction
        if not j.links:
            return None
        cur = j.phases[self.phase].state
        if self.target is None:
            return cur
        nxt = j.phases[self.target].state
        yellow = t < self.clear_start + self.timing.yellow_after(self.phase)
        out = []
        for c, n in zip(cur, nxt):
            if c in "Gg":
                out.append(c if n in GREEN_LETTERS else ("y" if yellow else "r"))
            elif c in "Os" or (c == "o" and n == "o"):
                out.append(c)
            else:
                out.append("r")
        return "".join(out)

    # -- commands --------------------------------------------------------------
    def retime(self, timing: SignalTiming, t: float) -> None:
        """Run under ``timing`` from ``t`` (s) on: at once during a green, from the next green onset in a clearance.

        The state running keeps its onset; a switch the new timing makes
        overdue happens at ``t``, never earlier (a fallback to the program,
        docs/faults.md). A pending request is dropped.
        """
        if len(timing.max_state) != self.n:
            raise ValueError("timing.max_state needs one entry per phase")
        self.pending = None
        self._not_before = float(t)
        if self.target is None:
            self.timing = timing
        else:
            self._next_timing = timing
        self._set_due()

    def request(self, phase: int, t: float) -> None:
        """Ask for ``phase`` to be green as soon as the rules allow."""
        if not 0 <= phase < self.n:
            raise ValueError(f"junction {self.junction.id!r}: phase {phase} out of range 0..{self.n - 1}")
        if self.target is not None:
            return  # a clearance is running; the next state is decided
        if phase == self.phase and self.pending is None:
            return  # the state asked for runs, nothing pending: nothing changes (the request time is read only with a pending one)
        self.pending = None if phase == self.phase else phase
        self._requested_at = t
        self._set_due()

    def advance(self, t: float, colours: bool = True) -> list[tuple[float, dict[str, str] | None]]:
        """Run every transition due by ``t``; return ``(time, colours)`` of each change, in order.

        With ``colours=False`` the colours are left out (``None``): the
        same transitions, without building a dict per change for a caller
        that only needs to know that something changed.
        """
        changes: list[tuple[float, dict[str, str] | None]] = []
        tm = self.timing
        eps = 1e-9
        while True:
            if self.target is None:
                clearance = tm.clearance_after(self.phase)
                # A light with one phase has nothing to switch to: it stays green.
                auto = self.onset + tm.max_state[self.phase] - clearance if self.n > 1 else float("inf")
                if self.pending is not None:
                    # A request switches at once once the minimum is served,
                    # and never later than the automatic switch.
                    earliest = self.onset + tm.min_state - clearance
                    start, target = min(max(earliest, self._requested_at), auto), self.pending
                else:
                    start, target = auto, (self.phase + 1) % self.n
                start = max(start, self._not_before)
                if start > t + eps:
                    self._set_due()
                    return changes
                self.target, self.clear_start, self.pending = target, start, None
                self._red_shown = False
                changes.append((start, self.colors(start) if colours else None))
                continue
            red_at = self.clear_start + tm.yellow_after(self.phase)
            if tm.all_red_after(self.phase) > 0 and not self._red_shown and red_at <= t + eps:
                self._red_shown = True
                changes.append((red_at, self.colors(red_at) if colours else None))
            green_at = self.clear_start + tm.clearance_after(self.phase)
            if green_at > t + eps:
                self._set_due()
                return changes
            self.phase, self.onset, self.target = self.target, green_at, None
            if self._next_timing is not None:
                self.timing, self._next_timing = self._next_timing, None
            self.onsets.append(green_at)
            changes.append((green_at, self.colors(green_at) if colours else None))
