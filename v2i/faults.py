"""Faults injected into a run: RSU outages, radio blackouts, dropped connections, malformed messages.

Each fault is a run option, given like any parameter (``--param
rsu_outage=J3:300-600``, a TOML row's ``params``, ``Simulation(...,
params={"rsu_outage": "J3:300-600"})``) and checked by the resolver
(:func:`v2i.resolve.resolve`); docs/faults.md describes them:

``rsu_outage``
    ``JUNCTION:START-END[,JUNCTION:START-END...]`` (s): the junction's RSU is
    down within each window: it sends nothing (no beacon, no "elected"),
    every message that reaches it is lost, and the junction runs its program
    (the open-loop cycle it would run without an RSU) until the window ends.
``radio_blackout``
    ``START-END[,START-END...]`` (s): every frame delivered within the window
    is lost (the channel is jammed); every equipped junction runs its
    program meanwhile (no report can reach its map).
``disconnect``
    ``T[,T...]`` (s): at each time, the next position report a vehicle sends
    is lost with its TCP connection (the connection breaks mid-report: both
    ends see it closed; the vehicle connects again when it next hears the RSU).
``malformed``
    ``RATE`` (messages/s over the whole network): messages with a wrong type,
    NaN or infinite coordinates, an oversize payload or an unknown
    connection id arrive at random RSUs (drawn from the run's ``faults``
    stream); the RSUs reject them (:mod:`v2i.protocols.screen`), as they reject
    any such message whatever its origin.

A run without a fault builds none of this: its results are those of the
same seed before faults existed. Every fault is counted in
:attr:`v2i.result.Result.faults` and written to the trace (``fault`` and
``fallback`` records, :mod:`v2i.trace`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

import attrs
import numpy as np

from .errors import ConfigError
from .validate import did_you_mean
from .protocols.screen import MAX_PAYLOAD_BYTES, REASONS
from .types import MESSAGE_DTYPE, VEHICLE_BASE, Delivered, Kind, messages

#: The run options that describe faults (``--param NAME=VALUE``), with their syntax.
PARAMS: dict[str, str] = {
    "rsu_outage": "JUNCTION:START-END[,JUNCTION:START-END...] (s)",
    "radio_blackout": "START-END[,START-END...] (s)",
    "disconnect": "T[,T...] (s)",
    "malformed": "RATE (messages/s, >= 0)",
}

_NUM = r"[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?"
_WINDOW = re.compile(rf"^\s*({_NUM})\s*-\s*({_NUM})\s*$")
_REPORT = int(Kind.REPORT)


@attrs.frozen
class Window:
    """A time window of a fault, ``[start, end)`` in s, at one junction (``junction``) or everywhere (None)."""

    start: float
    end: float
    junction: str | None = None

    def covers(self, t: float) -> bool:
        """Whether ``t`` (s) is within the window."""
        return self.start <= t < self.end


def _fail(name: str, value: Any, rule: str) -> ConfigError:
    return ConfigError(f"{name} must be {rule}, got {value!r}")


def _window(name: str, value: Any, text: str) -> tuple[float, float]:
    m = _WINDOW.match(text)
    if not m:
        raise _fail(name, value, f"{PARAMS[name]} with each window START-END in seconds")
    start, end = float(m.group(1)), float(m.group(2))
    if not start < end:
        raise ConfigError(f"{name}: window {text.strip()!r} must end after it starts (START < END), got {value!r}")
    return start, end


def _items(name: str, value: Any) -> list[str]:
    if isinstance(value, (list, tuple)):
        parts = [str(x) for x in value]
    elif isinstance(value, str):
        parts = value.split(",")
    else:
        raise _fail(name, value, f"text {PARAMS[name]}")
    parts = [p.strip() for p in parts]
    if not parts or any(not p for p in parts):
        raise _fail(name, value, f"{PARAMS[name]} with no empty item")
    return parts


@attrs.frozen(kw_only=True)
class Faults:
    """The faults of one run (all empty: no fault).

    Attributes
    ----------
    rsu_outage : tuple of Window
        Outages of RSUs, each at one junction.
    radio_blackout : tuple of Window
        Windows in which every delivered frame is lost.
    disconnect : tuple of float
        s, times at which a vehicle's connection breaks during its next report.
    malformed : float
        messages/s, rate of malformed messages arriving at the RSUs.
    """

    rsu_outage: tuple[Window, ...] = ()
    radio_blackout: tuple[Window, ...] = ()
    disconnect: tuple[float, ...] = ()
    malformed: float = 0.0

    @property
    def any(self) -> bool:
        """Whether any fault is set."""
        return bool(self.rsu_outage or self.radio_blackout or self.disconnect or self.malformed > 0)

    @classmethod
    def parse(cls, values: Mapping[str, Any]) -> Faults:
        """The faults of the run options ``values`` (name in :data:`PARAMS` -> text or value).

        Raises
        ------
        ConfigError
            Naming the option, the value and the rule it breaks (syntax,
            a window that ends before it starts, a negative rate).
        """
        out: dict[str, Any] = {}
        for name, value in values.items():
            if name == "rsu_outage":
                wins = []
                for item in _items(name, value):
                    junction, colon, window = item.partition(":")
                    if not colon or not junction.strip():
                        raise _fail(name, value, f"{PARAMS[name]}: each item JUNCTION:START-END")
                    wins.append(Window(*_window(name, value, window), junction=junction.strip()))
                out[name] = tuple(wins)
            elif name == "radio_blackout":
                out[name] = tuple(Window(*_window(name, value, item)) for item in _items(name, value))
            elif name == "disconnect":
                times = []
                for item in _items(name, value):
                    try:
                        t = float(item)
                    except ValueError:
                        raise _fail(name, value, f"{PARAMS[name]}: times in seconds") from None
                    if not (t >= 0 and math.isfinite(t)):
                        raise _fail(name, value, f"{PARAMS[name]}: times >= 0 and finite")
                    times.append(t)
                out[name] = tuple(sorted(times))
            elif name == "malformed":
                try:
                    rate = float(value) if not isinstance(value, bool) else math.nan
                except (TypeError, ValueError):
                    rate = math.nan
                if not (rate >= 0 and math.isfinite(rate)):
                    raise _fail(name, value, "a rate in messages/s, >= 0 and finite")
                out[name] = rate
            else:
                raise ConfigError(f"unknown fault {name!r} (faults: {', '.join(PARAMS)})")
        return cls(**out)

    def check(self, junction_ids: list[str], duration: float) -> None:
        """Check the faults against the scenario: junctions that exist, windows within the run.

        Raises
        ------
        ConfigError
            An unknown junction (with the valid ones and the closest), a
            window or a time outside ``[0, duration]``.
        """
        for w in self.rsu_outage:
            if w.junction not in junction_ids:
                shown = ", ".join(junction_ids[:12]) + (", ..." if len(junction_ids) > 12 else "")
                raise ConfigError(
                    f"rsu_outage: junction {w.junction!r} is not a junction of the scenario (junctions: {shown})"
                    f"{did_you_mean(w.junction, junction_ids)}"
                )
        for name, wins in (("rsu_outage", self.rsu_outage), ("radio_blackout", self.radio_blackout)):
            for w in wins:
                if w.end > duration:
                    where = f"{w.junction}:" if w.junction else ""
                    raise ConfigError(
                        f"{name}: window {where}{w.start:g}-{w.end:g} must lie within the run "
                        f"[0, {duration:g}] s, got end {w.end:g} s"
                    )
        for t in self.disconnect:
            if t > duration:
                raise ConfigError(f"disconnect: time {t:g} s must lie within the run [0, {duration:g}] s")


class FaultyLink:
    """The comm backend as the V2I protocol sees it while faults are set.

    Sends from an RSU that is down are not handed to the radio (a down unit
    transmits nothing); the report a ``disconnect`` fault falls on is dropped
    and its connection closed. Everything else goes to the backend unchanged.
    """

    def __init__(self, comm: Any, injector: FaultInjector) -> None:
        self._comm = comm
        self._inj = injector

    def __getattr__(self, name: str) -> Any:
        return getattr(self._comm, name)

    def broadcast(self, msgs: np.ndarray, t: float) -> None:
        """UDP broadcast of the rows whose sender is up."""
        self._comm.broadcast(self._inj.sendable(msgs), t)

    def unicast(self, msgs: np.ndarray, t: float) -> None:
        """UDP unicast of the rows whose sender is up."""
        self._comm.unicast(self._inj.sendable(msgs), t)

    def send(self, msgs: np.ndarray, t: float) -> None:
        """TCP send of the rows whose sender is up, less the report a disconnect falls on."""
        msgs = self._inj.sendable(msgs)
        msgs, broken = self._inj.break_report(msgs, t)
        if msgs.size:
            self._comm.send(msgs, t)
        if broken is not None:
            self._comm.close(np.array([broken], np.int64), t)


class FaultInjector:
    """Applies the :class:`Faults` of one run, counts them and tells which junctions fall back.

    Parameters
    ----------
    faults : Faults
    network : Network
    equipped : array of int
        Indices of the junctions with an RSU.
    rng : numpy.random.Generator
        The run's ``faults`` stream (malformed messages: times, RSUs, kinds).
    """

    def __init__(self, faults: Faults, network: Any, equipped: np.ndarray, rng: np.random.Generator) -> None:
        self.faults = faults
        self.network = network
        self.equipped = np.asarray(equipped, np.int64)
        self.rng = rng
        idx = network.junction_index
        has_rsu = {network.junctions[k].id for k in self.equipped.tolist()}
        for w in faults.rsu_outage:
            if w.junction not in has_rsu:
                raise ConfigError(
                    f"rsu_outage: junction {w.junction!r} has no RSU in this run (equipped: "
                    f"{', '.join(sorted(has_rsu)) or 'none'}); give equipped_junctions by id to choose them"
                )
        self._outages = [(idx[w.junction], w) for w in faults.rsu_outage]
        self._disconnects = list(faults.disconnect)
        self._down = np.zeros(len(network.junctions), bool)  # RSUs down now
        self._blackout = False
        self._started: set[int] = set()  # windows (by position) already begun
        self._fallback: dict[int, tuple[float, str]] = {}  # junction -> (since, cause)
        self._next_malformed = self._draw_gap(0.0)
        self._kind = 0
        self.records: list[dict[str, Any]] = []
        self.counts: dict[str, float] = {
            "rsu_outage": 0,
            "rsu_outage_lost": 0,
            "radio_blackout": 0,
            "radio_blackout_lost": 0,
            "disconnect": 0,
            "malformed_injected": 0,
            "fallback": 0,
            "fallback_s": 0.0,
        }

    def link(self, comm: Any) -> FaultyLink:
        """The view of ``comm`` to hand the V2I protocol."""
        return FaultyLink(comm, self)

    # -- windows and fallbacks -------------------------------------------------------
    def update(self, t: float) -> tuple[list[int], list[int]]:
        """Open and close the windows at ``t`` (s); return (junctions that fall back, junctions that resume)."""
        windows = [(k, j, w, "rsu_outage") for k, (j, w) in enumerate(self._outages)]
        base = len(windows)
        windows += [(base + k, -1, w, "radio_blackout") for k, w in enumerate(self.faults.radio_blackout)]
        down = np.zeros_like(self._down)
        blackout = False
        for key, j, w, kind in windows:
            if not w.covers(t):
                continue
            if key not in self._started:
                self._started.add(key)
                self.counts[kind] += 1
                rec = {"kind": "fault", "t": t, "fault": kind, "start": w.start, "end": w.end}
                if j >= 0:
                    rec["junction"] = w.junction
                self.records.append(rec)
            if j >= 0:
                down[j] = True
            else:
                blackout = True
        self._down, self._blackout = down, blackout
        want = set(np.flatnonzero(down).tolist())
        if blackout:
            want |= set(self.equipped.tolist())
        start = sorted(want - set(self._fallback))
        end = sorted(set(self._fallback) - want)
        for j in start:
            cause = "rsu_outage" if down[j] else "radio_blackout"
            self._fallback[j] = (t, cause)
            self.counts["fallback"] += 1
            self.records.append(self._fallback_record(j, t, None))
        for j in end:
            self.records.append(self._fallback_record(j, t, t))
            since, _ = self._fallback.pop(j)
            self.counts["fallback_s"] += t - since
        return start, end

    def _fallback_record(self, j: int, t: float, end: float | None) -> dict[str, Any]:
        since, cause = self._fallback[j]
        junction = self.network.junctions[j].id
        return {"kind": "fallback", "t": t, "junction": junction, "start": since, "end": end, "cause": cause}

    def closing_records(self, t: float) -> list[dict[str, Any]]:
        """The ``fallback`` records of the fallbacks still running when the run stops at ``t`` (s)."""
        return [self._fallback_record(j, t, t) for j in sorted(self._fallback)]

    def counts_at(self, t: float) -> dict[str, float]:
        """The fault counters at ``t`` (s): ``fallback_s`` (junction-seconds) includes the fallbacks running."""
        out = dict(self.counts)
        out["fallback_s"] += sum(t - since for since, _ in self._fallback.values())
        return out

    # -- sends ------------------------------------------------------------------------
    def sendable(self, msgs: np.ndarray) -> np.ndarray:
        """The rows whose sender is not a down RSU."""
        if not self._down.any() or msgs.size == 0:
            return msgs
        src = msgs["src"]
        rsu = (src >= 0) & (src < VEHICLE_BASE)
        dead = np.zeros(msgs.size, bool)
        dead[rsu] = self._down[src[rsu]]
        return msgs[~dead] if dead.any() else msgs

    def break_report(self, msgs: np.ndarray, t: float) -> tuple[np.ndarray, int | None]:
        """Drop the report a due ``disconnect`` falls on; return the rows left and the connection to close."""
        if not self._disconnects or self._disconnects[0] > t + 1e-9 or msgs.size == 0:
            return msgs, None
        reports = np.flatnonzero((msgs["kind"] == _REPORT) & (msgs["conn"] >= 0))
        if reports.size == 0:
            return msgs, None
        r = int(reports[0])
        self._disconnects.pop(0)
        self.counts["disconnect"] += 1
        conn = int(msgs["conn"][r])
        self.records.append(
            {
                "kind": "fault",
                "t": t,
                "fault": "disconnect",
                "vehicle": int(msgs["src"][r]) - VEHICLE_BASE,
                "conn": conn,
            }
        )
        return np.delete(msgs, r), conn

    # -- deliveries -------------------------------------------------------------------
    def deliver(self, d: Delivered, t: float) -> Delivered:
        """What reaches the applications of what the radio delivered by ``t``: losses applied, malformed rows added."""
        msgs = d.messages
        bad = self._malformed(t)
        if bad.size:  # they arrive like any message: lost as well to a blackout or a down RSU
            msgs = np.concatenate([msgs, bad]) if msgs.size else bad
        if msgs.size and self._blackout:
            self.counts["radio_blackout_lost"] += int(msgs.size)
            msgs = msgs[:0]
        if msgs.size and self._down.any():
            dst = msgs["dst"]
            rsu = (dst >= 0) & (dst < VEHICLE_BASE)
            lost = np.zeros(msgs.size, bool)
            lost[rsu] = self._down[dst[rsu]]
            if lost.any():
                self.counts["rsu_outage_lost"] += int(lost.sum())
                msgs = msgs[~lost]
        if msgs is d.messages:
            return d
        return Delivered(msgs, d.events)

    def _draw_gap(self, t: float) -> float:
        rate = self.faults.malformed
        return t + self.rng.exponential(1.0 / rate) if rate > 0 else math.inf

    def _malformed(self, t: float) -> np.ndarray:
        """The malformed messages due by ``t`` (a Poisson process of rate ``malformed``), one kind after another."""
        if self._next_malformed > t or self.equipped.size == 0:
            return np.zeros(0, MESSAGE_DTYPE)
        times = []
        while self._next_malformed <= t:
            times.append(self._next_malformed)
            self._next_malformed = self._draw_gap(self._next_malformed)
        n = len(times)
        dst = self.equipped[self.rng.integers(0, self.equipped.size, n)]
        out = messages(
            n,
            kind=_REPORT,
            src=VEHICLE_BASE + self.rng.integers(0, 1 << 20, n),
            dst=dst,
            conn=-1,
            size=30,
            sent=np.array(times),
            recv=np.array(times),
            stamp=np.array(times),
        )
        j = self.network.junctions
        for r in range(n):
            reason = REASONS[self._kind % len(REASONS)]
            self._kind += 1
            out["x"][r], out["y"][r] = j[int(dst[r])].x + 10.0, j[int(dst[r])].y
            if reason == "wrong_type":
                out["kind"][r] = 99  # no kind of v2i.types.Kind
            elif reason == "non_finite":  # NaN and infinity in turn
                out["x"][r] = np.nan if (self._kind // len(REASONS)) % 2 == 0 else np.inf
            elif reason == "oversize":
                out["size"][r] = 4 * MAX_PAYLOAD_BYTES
            # "unknown_conn": a report on no connection (conn -1) is the row as built
            self.counts["malformed_injected"] += 1
            self.records.append(
                {"kind": "fault", "t": times[r], "fault": "malformed", "reason": reason, "junction": j[int(dst[r])].id}
            )
        return out

    def take_records(self) -> list[dict[str, Any]]:
        """The trace records since the last call."""
        out, self.records = self.records, []
        return out


__all__ = ["PARAMS", "FaultInjector", "Faults", "FaultyLink", "Window"]
