"""CPU time of the automaton's fixed-cycle grid run, numpy rule against compiled rule.

The run behind ``ca_speedup`` (``benchmarks/sumo_overhead.py``): the paper's
grid, fixed cycle, penetration 0, ``--duration`` s (default 1800), seed 0,
through ``Simulation.run``. Measured in this process after a warm-up run of
each (imports and numba's cache load excluded), the two alternated,
``time.process_time``, minimum of ``--repeat``; and the one-off cost of a
fresh process: ``import numba`` and the first call of the cached kernels.

Usage: ``uv run python benchmarks/ca_cost.py [--repeat N] [--duration T] [--scenario NAME] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (minimum taken)")
    ap.add_argument("--duration", type=float, default=1800.0, help="s of simulated time")
    ap.add_argument("--scenario", default="grid")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)

    c0 = time.process_time()
    from v2i.resolve import resolve
    from v2i.simulation import Simulation

    import_v2i = time.process_time() - c0

    def run(compiled: bool, duration: float) -> float:
        sim = Simulation(
            resolve(
                scenario=a.scenario,
                traffic="ca",
                controller="fixed",
                penetration=0.0,
                duration=duration,
                seed=a.seed,
                traffic_options={"compiled": compiled},
            )
        )
        c = time.process_time()
        sim.run()
        return time.process_time() - c

    c0 = time.process_time()
    run(False, 10.0)  # scipy's import and the routing's first call
    warm_numpy = time.process_time() - c0
    c0 = time.process_time()
    import numba  # noqa: F401

    import_numba = time.process_time() - c0
    c0 = time.process_time()
    run(True, 10.0)  # the kernels' cache load (or their compilation, the first time)
    first_kernel = time.process_time() - c0
    best = {"numpy": float("inf"), "compiled": float("inf")}
    for _ in range(max(1, a.repeat)):
        best["numpy"] = min(best["numpy"], run(False, a.duration))
        best["compiled"] = min(best["compiled"], run(True, a.duration))
    out = {
        "scenario": a.scenario,
        "duration": a.duration,
        "seed": a.seed,
        "repeat": a.repeat,
        "numpy_cpu_s": best["numpy"],
        "compiled_cpu_s": best["compiled"],
        "speedup": best["numpy"] / best["compiled"],
        "import_v2i_cpu_s": import_v2i,
        "first_numpy_run_10s_cpu_s": warm_numpy,
        "import_numba_cpu_s": import_numba,
        "first_compiled_run_10s_cpu_s": first_kernel,
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"automaton, {a.scenario}, fixed cycle, {a.duration:.0f} s, seed {a.seed} (CPU s, best of {a.repeat}):")
        print(f"  numpy rule      {out['numpy_cpu_s']:.3f}")
        print(f"  compiled rule   {out['compiled_cpu_s']:.3f}   ({out['speedup']:.2f}x)")
        print(f"  one-off: import v2i {import_v2i:.2f}, first 10 s run {warm_numpy:.2f}, ", end="")
        print(f"import numba {import_numba:.2f}, first compiled 10 s run {first_kernel:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
