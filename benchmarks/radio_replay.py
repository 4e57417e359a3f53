"""CPU time of the statistical radio alone, on the recorded calls of one closed-loop run.

Runs the closed loop once (the chosen traffic, election, statistical radio)
and records every call the loop makes into the radio model
(``update_positions``, ``broadcast``, ``unicast``, ``connect``, ``send``,
``close``, ``advance``, ``stats``) with its arguments and answer, and the
model as constructed. Then it replays the calls against a fresh copy of the
model and checks every answer (deliveries, connection events, ids,
counters) byte for byte against the recording: a change that alters what the
radio delivers fails here.

The time is split in two: the position updates (the carrier-sense graph, the
MAC fixed point, the hidden-terminal tables) and the message pipeline (every
other call, and the draw of what was queued before each position update,
which ``update_positions`` does first). ``links_s`` is the part of the
pipeline spent drawing unicast frames (``_links``: fading, collisions, MAC
retries and timings).

``--save PATH`` keeps the recording (a pickle) and ``--load PATH`` replays
one, so that two versions of the model can be timed on the same calls.

Usage::

    uv run python benchmarks/radio_replay.py [--scenario grid] [--traffic ca] [--protocol paper]
        [--penetration 0.8] [--equipped-junctions 1.0] [--duration 1800] [--seed 0]
        [--repeat 3] [--save PATH | --load PATH] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import pickle
import time

import numpy as np

from v2i.comm.base import CommStats, Delivered
from v2i.comm.statistical import Statistical80211p
from v2i.config import RunConfig
from v2i.resolve import run_config

CALLS = ("update_positions", "broadcast", "unicast", "connect", "send", "close", "advance", "stats")


def _copy(x):
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, (list, tuple)):
        return type(x)(_copy(v) for v in x)
    return copy.deepcopy(x)


def _answer(r):
    """A comparable copy of what a call returned."""
    if r is None:
        return None
    if isinstance(r, Delivered):
        return ("delivered", r.messages.copy(), r.events.copy())
    if isinstance(r, np.ndarray):
        return ("array", r.copy())
    if isinstance(r, CommStats):
        return ("stats", repr(r))
    raise TypeError(f"unexpected answer {type(r).__name__}")


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if a[0] != b[0]:
        return False
    if a[0] == "stats":
        return a[1] == b[1]
    return all(x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in zip(a[1:], b[1:]))


def record(cfg: RunConfig) -> tuple[Statistical80211p, list, float]:
    """Run ``cfg``; the model as constructed, its calls (name, arguments, answer) and the run's CPU s."""
    log: list = []
    model0: list = []
    cls = Statistical80211p
    saved = {name: getattr(cls, name) for name in (*CALLS, "attach")}

    def attach(self, *args):
        model0.append(copy.deepcopy(self))
        log.append(("attach", _copy(args), None))
        return saved["attach"](self, *args)

    def wrap(name):
        f = saved[name]

        def call(self, *args):
            a = _copy(args)
            r = f(self, *args)
            log.append((name, a, _answer(r)))
            return r

        return call

    cls.attach = attach
    for name in CALLS:
        setattr(cls, name, wrap(name))
    try:
        t0 = time.process_time()
        run_config(cfg)
        cpu = time.process_time() - t0
    finally:
        for name, f in saved.items():
            setattr(cls, name, f)
    if len(model0) != 1:
        raise RuntimeError(f"the run attached {len(model0)} statistical models, expected one (comm='statistical')")
    return model0[0], log, cpu


def replay(model0: Statistical80211p, log: list) -> dict:
    """CPU s of the calls replayed on a copy of ``model0``: total, position updates, message pipeline, link draws."""
    model = copy.deepcopy(model0)
    clock = time.process_time
    total = positions = 0.0
    links = [0.0]
    draw = model._links

    def timed_links(*args):
        # The unicast link draws (part of the pipeline's time), timed on their own.
        t0 = clock()
        out = draw(*args)
        links[0] += clock() - t0
        return out

    model._links = timed_links
    bad = []
    for k, (name, args, want) in enumerate(log):
        args = copy.deepcopy(args) if name == "attach" else _copy(args)  # the stream and rows as recorded
        if name == "update_positions":
            # update_positions first draws what was queued (the pipeline's work), then moves the nodes.
            t0 = clock()
            model._due(float(args[2]), True)
            t1 = clock()
            r = model.update_positions(*args)
            t2 = clock()
            total += t2 - t0
            positions += t2 - t1
        else:
            t0 = clock()
            r = getattr(model, name)(*args)
            total += clock() - t0
        if not _same(want, _answer(r)):
            bad.append(k)
    if bad:
        raise AssertionError(f"{len(bad)} of {len(log)} calls differ from the recording, the first: {bad[0]}")
    return {"total_s": total, "positions_s": positions, "pipeline_s": total - positions, "links_s": links[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="grid")
    ap.add_argument("--traffic", default="ca")
    ap.add_argument("--protocol", default="paper")
    ap.add_argument("--penetration", type=float, default=0.8)
    ap.add_argument("--equipped-junctions", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=1800.0, help="s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3, help="replays (the best is kept)")
    ap.add_argument("--save", metavar="PATH", help="keep the recording in PATH (a pickle)")
    ap.add_argument("--load", metavar="PATH", help="replay the recording in PATH instead of running")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    run_cpu = None
    if a.load:
        with open(a.load, "rb") as fh:
            model0, log, meta = pickle.load(fh)
    else:
        cfg = RunConfig(
            scenario=a.scenario,
            traffic=a.traffic,
            comm="statistical",
            controller="election",
            protocol=a.protocol,
            penetration=a.penetration,
            equipped_junctions=a.equipped_junctions,
            duration=a.duration,
            seed=a.seed,
        )
        model0, log, run_cpu = record(cfg)
        meta = {k: getattr(a, k) for k in ("scenario", "traffic", "protocol", "penetration", "duration", "seed")}
        meta["equipped_junctions"] = a.equipped_junctions
        if a.save:
            with open(a.save, "wb") as fh:
                pickle.dump((model0, log, meta), fh, protocol=5)
    replay(model0, log)  # loads (or compiles) the kernels
    runs = [replay(model0, log) for _ in range(a.repeat)]
    best = min(runs, key=lambda r: r["total_s"])
    out = {**meta, "calls": len(log), "run_cpu_s": run_cpu, **best, "repeat": a.repeat}
    if a.json:
        print(json.dumps(out))
        return
    print(
        f"{meta['scenario']}, {meta['traffic']}, {meta['protocol']}, {meta['duration']:g} s: {len(log)} calls into "
        f"the statistical radio, replayed in {best['total_s']:.3f} s of CPU (best of {a.repeat}; every answer "
        f"checked): message pipeline {best['pipeline_s']:.3f} s (of which unicast link draws {best['links_s']:.3f} s), "
        f"position updates {best['positions_s']:.3f} s"
    )


if __name__ == "__main__":
    main()
