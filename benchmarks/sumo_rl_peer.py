"""Max-pressure on SUMO through v2i against sumo-rl's environment on the same grid (the peer a user would pick).

On the Manhattan grid (docs/scenarios.md, 1800 s, seed 0), in one process:

* ``v2i_maxpressure_s``: ``v2i run`` with the SUMO backend, the max-pressure
  controller on its detectors at every junction, no equipped vehicle (no
  radio traffic: the peer has none);
* ``sumo_rl_s``: sumo-rl's multi-agent ``SumoEnvironment`` on the same built
  ``.net.xml`` and the same trips, through libsumo (``LIBSUMO_AS_TRACI``),
  the 16 traffic lights as agents deciding every 5 s (``delta_time=5``; the
  actions are drawn from each agent's action space, seeded: the policy's
  own cost is not what is compared).

``ratio`` is the first over the second (target <= 1.0). Each figure is the
minimum over ``--repeat`` runs, with the CPU time of the process beside the
wall time. sumo-rl is not a dependency of v2i: ``uv pip install sumo-rl``
first (it needs ``SUMO_HOME``, which this script sets from the
``eclipse-sumo`` wheel).

Usage: ``uv run python benchmarks/sumo_rl_peer.py [--json] [--repeat N] [--duration T]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from v2i.config import RunConfig
from v2i.resolve import run_config
from v2i.rng import Streams
from v2i.scenarios import manhattan_grid
from v2i.traffic import sumo_build
from v2i.traffic.sumo import SumoVehicleType, trips_xml


def v2i_maxpressure(seed: int, duration: float) -> float:
    """Wall time (s) of the max-pressure run through the SUMO backend."""
    cfg = RunConfig(
        scenario="grid",
        traffic="sumo",
        controller="maxpressure",
        penetration=0.0,
        equipped_junctions=1.0,
        duration=duration,
        seed=seed,
    )
    t0 = time.perf_counter()
    run_config(cfg)
    return time.perf_counter() - t0


def sumo_rl_run(seed: int, duration: float) -> float:
    """Wall time (s) of sumo-rl's environment over ``duration`` s on the grid's net and trips."""
    import sumo

    os.environ.setdefault("SUMO_HOME", sumo.SUMO_HOME)
    os.environ["LIBSUMO_AS_TRACI"] = "1"
    import libsumo
    import sumo_rl.environment.env as sumo_rl_env
    from sumo_rl import SumoEnvironment

    # LIBSUMO_AS_TRACI makes ``import traci`` give libsumo only in a process
    # that has not imported traci yet, and libsumo imports traci's Python
    # modules itself (libsumo/__init__.py): after the v2i run, sumo-rl would
    # silently talk to a SUMO subprocess over TraCI's socket. Hand it libsumo,
    # as a fresh process with the variable set would.
    sumo_rl_env.traci = libsumo
    sumo_rl_env.LIBSUMO = True

    sc = manhattan_grid(duration=duration)
    streams = Streams.from_seed(seed)
    trips = sc.realise(streams.demand).trips
    built = sumo_build.build(sc.network)
    with tempfile.TemporaryDirectory() as tmp:
        route = Path(tmp) / "trips.rou.xml"
        t0 = time.perf_counter()
        route.write_text(trips_xml(sc, trips, SumoVehicleType()))
        env = SumoEnvironment(
            net_file=str(built.net_file),
            route_file=str(route),
            num_seconds=int(duration),
            delta_time=5,
            single_agent=False,
            sumo_seed=seed,
            sumo_warnings=False,
        )
        env.reset(seed=seed)
        for k, ts in enumerate(env.ts_ids):
            env.action_spaces(ts).seed(seed + k)
        done = False
        while not done:
            actions = {ts: env.action_spaces(ts).sample() for ts in env.ts_ids}
            _, _, dones, _ = env.step(actions)
            done = dones["__all__"]
        env.close()
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeat", type=int, default=1, help="runs per figure (minimum taken)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=1800.0, help="s of simulated time")
    a = ap.parse_args(argv)
    sumo_build.build(manhattan_grid().network)  # warm the build cache
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    for name, fn in (("v2i_maxpressure", v2i_maxpressure), ("sumo_rl", sumo_rl_run)):
        for _ in range(max(1, a.repeat)):
            c0 = time.process_time()
            w = fn(a.seed, a.duration)
            wall[name] = min(wall.get(name, float("inf")), w)
            cpu[name] = min(cpu.get(name, float("inf")), time.process_time() - c0)
    out = {
        "seed": a.seed,
        "duration": a.duration,
        "repeat": a.repeat,
        "v2i_maxpressure_s": wall["v2i_maxpressure"],
        "sumo_rl_s": wall["sumo_rl"],
        "ratio": wall["v2i_maxpressure"] / wall["sumo_rl"],
        "cpu_s": cpu,
        "cpu_ratio": cpu["v2i_maxpressure"] / cpu["sumo_rl"],
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"grid {a.duration:g} s, seed {a.seed}, best of {a.repeat}")
        print(
            f"  v2i, SUMO, max-pressure on detectors  {out['v2i_maxpressure_s']:7.2f} s (CPU {cpu['v2i_maxpressure']:.2f} s)"
        )
        print(f"  sumo-rl, 16 agents every 5 s          {out['sumo_rl_s']:7.2f} s (CPU {cpu['sumo_rl']:.2f} s)")
        print(f"  ratio {out['ratio']:.2f} (CPU {out['cpu_ratio']:.2f}; target <= 1.0)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
