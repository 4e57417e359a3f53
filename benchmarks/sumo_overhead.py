"""Overhead of running SUMO through v2i, and the automaton's speed-up over SUMO.

On the Manhattan grid (docs/scenarios.md, 1800 s):

* ``fixed_ratio``: the fixed cycle through ``SumoBackend`` (``make_simulation``,
  penetration 0), against bare libsumo running the same built ``.net.xml``
  and the same trips file with the same SUMO options (a ``simulationStep``
  loop only, the net's own open-loop program). Target <= 1.3.
* ``election_ratio``: the election controller with the ideal channel at 100 %
  equipped junctions and 80 % penetration through ``SumoBackend``, against the
  same bare loop. Target <= 2.0.
* ``ca_speedup``: the same fixed-cycle run on the automaton; SUMO's wall time
  over the automaton's (target >= 5); ``ca_speedup_election`` likewise for the
  election run.
* ``closed_loop_ratio``: the automaton's election run over bare libsumo's
  fixed program (target <= 1.0).
* ``election_ratio_process``: the same election run with SUMO in its own
  process (``--param traffic.process=true``, docs/performance.md, "The SUMO
  backend in its own process"), each step beside the V2I work of its
  interval; ``process_same_result`` checks its result is the in-process
  run's. Its CPU is given for both processes (``sumo_elect_process`` and
  ``sumo_elect_process_child``).

``--comm`` picks the radio model of the election runs (default ``ideal``;
``statistical`` is the closed loop of the paper's set-up).

Wall times include loading (network from the build cache, which is warmed
first, trips, SUMO start). Each figure is the minimum over ``--repeat`` runs.

Usage: ``uv run python benchmarks/sumo_overhead.py [--json] [--repeat N] [--seed S] [--duration T] [--comm M]``
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from v2i.config import RunConfig
from v2i.rng import Streams
from v2i.scenarios import manhattan_grid
from v2i.resolve import make_simulation
from v2i.traffic import sumo_build
from v2i.traffic.sumo import SumoVehicleType, _vehicle_getters, sumo_options, trips_xml


def bare_libsumo(seed: int, duration: float, penetration: float, read: str | None = None) -> float:
    """Wall time (s) of bare libsumo on the grid's built net and the run's trips.

    With ``read="subscriptions"``, each vehicle is also subscribed to the
    four variables SumoBackend reads and all results are fetched once per
    step; with ``read="getters"``, those four variables of every vehicle are
    read with libsumo's getters into numpy columns every step, as
    SumoBackend reads them (the cheaper of the two in libsumo: the floor of
    a backend that hands the full state to Python every step).
    """
    import libsumo

    sc = manhattan_grid(penetration=penetration, duration=duration)
    streams = Streams.from_seed(seed)
    trips = sc.realise(streams.demand).trips  # the trips the Simulation draws
    sumo_seed = int(streams.traffic.integers(0, 2**31 - 1))  # the seed SumoBackend gives SUMO
    built = sumo_build.build(sc.network)
    with tempfile.TemporaryDirectory() as tmp:
        route = Path(tmp) / "trips.rou.xml"
        t0 = time.perf_counter()
        route.write_text(trips_xml(sc, trips, SumoVehicleType()))
        opts = sumo_options(net_file=built.net_file, route_file=route, step_length=sc.step_length, seed=sumo_seed)
        libsumo.start([str(sumo_build.binary("sumo")), *opts])
        # SumoBackend runs SUMO's steps labelled 0 .. duration: the same count here
        tc = libsumo.constants
        sub = (tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION)
        id_list, position, speed, lane, lane_pos, _ = _vehicle_getters(libsumo)
        while libsumo.simulation.getTime() <= duration + 1e-9:
            libsumo.simulationStep()
            if read == "subscriptions":
                for vid in libsumo.simulation.getDepartedIDList():
                    libsumo.vehicle.subscribe(vid, sub)
                libsumo.vehicle.getAllSubscriptionResults()
            elif read == "getters":
                names = id_list()
                n = len(names)
                np.fromiter(itertools.chain.from_iterable(map(position, names)), float, 2 * n)
                np.fromiter(map(speed, names), float, n)
                np.fromiter(map(lane_pos, names), float, n)
                list(map(lane, names))
        libsumo.close()
        return time.perf_counter() - t0


def v2i_run(
    traffic: str,
    controller: str,
    seed: int,
    duration: float,
    penetration: float,
    comm: str = "ideal",
    process: bool = False,
) -> tuple[float, dict]:
    cfg = RunConfig(
        params={"traffic.process": "true"} if process else {},
        scenario="grid",
        traffic=traffic,
        comm=comm,
        controller=controller,
        penetration=penetration,
        equipped_junctions=1.0,
        duration=duration,
        seed=seed,
    )
    t0 = time.perf_counter()
    sim = make_simulation(cfg)
    r = sim.run().to_dict()
    wall = time.perf_counter() - t0
    if process:
        r["_child_cpu_s"] = getattr(sim.traffic, "child_cpu_s", float("nan"))  # SUMO's process
    return wall, r


def _without_wall_time(r: dict) -> dict:
    """A result without what differs between two runs of one configuration: the wall time."""
    r = json.loads(json.dumps(r))
    r.pop("wall_time_s", None)
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeat", type=int, default=1, help="runs per figure (minimum taken)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=1800.0, help="s of simulated time")
    ap.add_argument("--comm", default="ideal", help="radio model of the election runs (ideal, statistical, event)")
    a = ap.parse_args(argv)
    sumo_build.build(manhattan_grid().network)  # warm the build cache

    cpu: dict[str, float] = {}  # s of CPU per figure (the steadier figure on a shared machine)

    def best(fn, *args, name):
        runs = []
        for _ in range(max(1, a.repeat)):
            c0 = time.process_time()
            runs.append(fn(*args))
            cpu[name] = min(cpu.get(name, float("inf")), time.process_time() - c0)
        return min(runs, key=lambda r: r[0] if isinstance(r, tuple) else r)

    bare_fixed = best(bare_libsumo, a.seed, a.duration, 0.0, name="bare_fixed")
    bare_elect = best(bare_libsumo, a.seed, a.duration, 0.8, name="bare_elect")
    bare_read = best(bare_libsumo, a.seed, a.duration, 0.0, "subscriptions", name="bare_read")
    bare_getters = best(bare_libsumo, a.seed, a.duration, 0.0, "getters", name="bare_getters")
    sumo_fixed, r_sf = best(v2i_run, "sumo", "fixed", a.seed, a.duration, 0.0, name="sumo_fixed")
    sumo_elect, r_se = best(v2i_run, "sumo", "election", a.seed, a.duration, 0.8, a.comm, name="sumo_elect")
    sumo_proc, r_sp = best(
        v2i_run, "sumo", "election", a.seed, a.duration, 0.8, a.comm, True, name="sumo_elect_process"
    )
    cpu["sumo_elect_process_child"] = r_sp.pop("_child_cpu_s")  # the fastest run's
    ca_fixed, r_cf = best(v2i_run, "ca", "fixed", a.seed, a.duration, 0.0, name="ca_fixed")
    ca_elect, r_ce = best(v2i_run, "ca", "election", a.seed, a.duration, 0.8, a.comm, name="ca_elect")
    out = {
        "seed": a.seed,
        "duration": a.duration,
        "repeat": a.repeat,
        "comm": a.comm,
        "bare_libsumo_fixed_s": bare_fixed,
        "bare_libsumo_election_trips_s": bare_elect,
        "bare_libsumo_with_state_read_s": bare_read,
        "bare_libsumo_with_getter_read_s": bare_getters,
        "sumo_fixed_s": sumo_fixed,
        "sumo_election_s": sumo_elect,
        "sumo_election_process_s": sumo_proc,
        "election_ratio_process": sumo_proc / bare_elect,
        "process_same_result": _without_wall_time(r_sp) == _without_wall_time(r_se),
        "ca_fixed_s": ca_fixed,
        "ca_election_s": ca_elect,
        "fixed_ratio": sumo_fixed / bare_fixed,
        "election_ratio": sumo_elect / bare_elect,
        "read_floor_ratio": bare_read / bare_fixed,
        "getter_read_floor_ratio": bare_getters / bare_fixed,
        "ca_speedup": sumo_fixed / ca_fixed,
        "ca_speedup_election": sumo_elect / ca_elect,
        "closed_loop_ratio": ca_elect / bare_fixed,
        "cpu_s": cpu,
        "cpu_ratios": {
            "fixed_ratio": cpu["sumo_fixed"] / cpu["bare_fixed"],
            "election_ratio": cpu["sumo_elect"] / cpu["bare_elect"],
            "ca_speedup": cpu["sumo_fixed"] / cpu["ca_fixed"],
            "ca_speedup_election": cpu["sumo_elect"] / cpu["ca_elect"],
            "closed_loop_ratio": cpu["ca_elect"] / cpu["bare_fixed"],
            "read_floor_ratio": cpu["bare_read"] / cpu["bare_fixed"],
            "getter_read_floor_ratio": cpu["bare_getters"] / cpu["bare_fixed"],
        },
        "ended": {
            "sumo_fixed": r_sf["ended"],
            "sumo_election": r_se["ended"],
            "ca_fixed": r_cf["ended"],
            "ca_election": r_ce["ended"],
        },
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"grid {a.duration:g} s, seed {a.seed}, best of {a.repeat}")
        print(f"  bare libsumo (fixed program)    {bare_fixed:7.2f} s")
        print(f"  bare libsumo + subscriptions    {bare_read:7.2f} s   ratio {out['read_floor_ratio']:.2f}")
        print(
            f"  bare libsumo + getters read     {bare_getters:7.2f} s   ratio {out['getter_read_floor_ratio']:.2f} (the floor)"
        )
        print(f"  SumoBackend fixed cycle         {sumo_fixed:7.2f} s   ratio {out['fixed_ratio']:.2f} (target <= 1.3)")
        print(
            f"  SumoBackend election 100%/80%   {sumo_elect:7.2f} s   ratio {out['election_ratio']:.2f} (target <= 2.0)"
        )
        print(
            f"  the same, SUMO in its own process {sumo_proc:5.2f} s   ratio {out['election_ratio_process']:.2f}"
            f" (same result: {out['process_same_result']})"
        )
        print(f"  automaton fixed cycle           {ca_fixed:7.2f} s   speed-up {out['ca_speedup']:.1f}x (target >= 5)")
        print(
            f"  automaton election 100%/80%     {ca_elect:7.2f} s   speed-up {out['ca_speedup_election']:.1f}x, "
            f"{out['closed_loop_ratio']:.2f}x bare libsumo (target <= 1.0)"
        )
        print(f"  ended: {out['ended']}")
        print("  the same ratios on CPU time: " + ", ".join(f"{k} {v:.2f}" for k, v in out["cpu_ratios"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
