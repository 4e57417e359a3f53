"""CPU time of the V2I application layer and the election alone, on the recorded I/O of one run.

Runs the closed loop once (automaton, election, the chosen radio) and records
what the loop received from the traffic and the comm backend (the vehicle
states of every step, every delivery, the connection ids) and every call it
made to the comm backend. Then it replays the run with both backends
replaced by the recording: what is left is the V2I protocol (receive, tick,
observe), the RSU table, the election and the loop's own work (signal
heads, requests). Every call the replay makes to the comm backend is checked
against the recording (arguments byte for byte), and the elections and
green onsets against the run's: a change that alters what the layer sends
fails here.

The layer runs as in a run on that radio: where the radio loads numba (the
statistical and event-level models), the dynamic map's upsert, the vehicle
tick and the batch election run compiled (docs/performance.md); ``--numpy``
keeps them to their numpy code.

Usage::

    uv run python benchmarks/app_layer.py [--scenario grid] [--comm statistical] [--protocol paper]
        [--duration 1800] [--repeat 3] [--numpy] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from v2i.config import RunConfig
from v2i.resolve import make_simulation


def _key(a):
    return (a.dtype.str, a.shape, a.tobytes()) if isinstance(a, np.ndarray) else a


class _Traffic:
    """The recorded vehicle states, one per step."""

    def __init__(self, states, t0: float) -> None:
        self._states = iter(states)
        self.time = t0

    def step(self, dt: float) -> None:
        self.time += dt

    def vehicles(self, *args, **kwargs):
        return next(self._states)

    def set_signal(self, *args, **kwargs) -> None:
        pass


class _Comm:
    """The recorded comm backend: checks each call against the recording and returns its answer."""

    def __init__(self, log) -> None:
        self._log, self.calls = log, 0

    def _call(self, name, args):
        rec_name, rec_args, answer = self._log[self.calls]
        if rec_name != name or (rec_args is not None and [_key(a) for a in args] != rec_args):
            raise AssertionError(f"call {self.calls}: {name} differs from the recording ({rec_name})")
        self.calls += 1
        return answer

    # The radio's methods as methods (not looked up through __getattr__ at each call): the
    # replay's own cost is what it adds to the layer's figure.
    def broadcast(self, *args):
        return self._call("broadcast", args)

    def send(self, *args):
        return self._call("send", args)

    def unicast(self, *args):
        return self._call("unicast", args)

    def connect(self, *args):
        return self._call("connect", args)

    def close(self, *args):
        return self._call("close", args)

    def advance(self, *args):
        return self._call("advance", args)

    def update_positions(self, *args):
        return self._call("update_positions", ())


class _CommDue(_Comm):
    """The recorded comm backend of a radio with ``next_due`` (the loop asks it before each advance)."""

    def next_due(self, *args):
        return self._call("next_due", args)


def record(cfg: RunConfig):
    """Run ``cfg``; the comm calls (name, arguments, answer), the vehicle states, the elections and onsets."""
    sim = make_simulation(cfg)
    log, states = [], []
    comm = sim.comm
    names = ["broadcast", "send", "unicast", "connect", "close", "advance", "update_positions"]
    if callable(getattr(comm, "next_due", None)):  # the loop's bound on empty advances, recorded with them
        names.append("next_due")
    for name in names:
        f = getattr(comm, name)

        def wrapped(*args, _f=f, _name=name):
            answer = _f(*args)
            log.append((_name, [_key(a) for a in args] if _name != "update_positions" else None, answer))
            return answer

        setattr(comm, name, wrapped)
    read = sim.traffic.vehicles

    def vehicles(*args, **kwargs):
        v = read(*args, **kwargs)
        states.append(v)
        return v

    sim.traffic.vehicles = vehicles
    t0 = time.process_time()
    while sim.time < sim.scenario.duration - 1e-9:
        sim.step()
    cpu = time.process_time() - t0
    sim.close()
    return log, states, sim.elections, [list(h.onsets) for h in sim.heads], cpu


def replay(cfg: RunConfig, log, states, elections, onsets) -> float:
    """CPU s of the loop on the recording (the comm calls checked)."""
    sim = make_simulation(cfg)
    t0 = float(sim.traffic.time)
    sim.traffic.close()
    sim.traffic = _Traffic(states, t0)
    recorded = _CommDue if any(name == "next_due" for name, _, _ in log) else _Comm
    sim.comm = sim._link = recorded(log)
    start = time.process_time()
    while sim.time < sim.scenario.duration - 1e-9:
        sim.step()
    cpu = time.process_time() - start
    if sim.comm.calls != len(log) or sim.elections != elections or [list(h.onsets) for h in sim.heads] != onsets:
        raise AssertionError("the replay differs from the run")
    return cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="grid")
    ap.add_argument("--comm", default="statistical")
    ap.add_argument("--protocol", default="paper")
    ap.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3, help="replays (the best is kept)")
    ap.add_argument("--numpy", action="store_true", help="no compiled loops, even where numba is loaded")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    cfg = RunConfig(
        scenario=a.scenario,
        traffic="ca",
        comm=a.comm,
        protocol=a.protocol,
        controller="election",
        duration=a.duration,
        seed=a.seed,
    )
    log, states, elections, onsets, run_cpu = record(cfg)
    compiled = "numba" in sys.modules and not a.numpy
    if a.numpy:
        from v2i.control import election
        from v2i.protocols.paper import dynamic_map

        dynamic_map.USE_COMPILED = election.USE_COMPILED = False
    elif compiled:
        replay(cfg, log, states, elections, onsets)  # the kernels' first call loads (or compiles) them
    best = min(replay(cfg, log, states, elections, onsets) for _ in range(a.repeat))
    out = {
        "scenario": a.scenario,
        "comm": a.comm,
        "protocol": a.protocol,
        "compiled": compiled,
        "run_cpu_s": run_cpu,
        "app_layer_cpu_s": best,
        "comm_calls": len(log),
        "elections": int(elections),
    }
    if a.json:
        print(json.dumps(out))
        return
    print(
        f"{a.scenario}, {a.comm}, {a.protocol}: the run {run_cpu:.2f} s of CPU; the application layer and the "
        f"election alone {best:.3f} s (best of {a.repeat}{', compiled' if compiled else ''}; "
        f"{len(log)} comm calls checked)"
    )


if __name__ == "__main__":
    main()
