"""Attacks on the election, and the RSU's defences: the damage table.
====================================================================

    uv run python examples/security.py [--quick] [--protocol paper|bsm] [--seeds N] [--comm ideal|statistical|event]

Full runs: 600 s on the single junction, 900 s on the paper's 4 x 4 grid;
``--quick``: 120 s and a 2 x 2 grid for 300 s.

For each attack (docs/security.md), the damage it does: mean travel time
(s) and vehicles ended, each as the difference from the attack-free run of
the same seed (positive travel time, negative ended: worse), without a
defence and with each defence alone; on the single junction and on the
Manhattan grid, averaged over the seeds. The attack-free row gives the
noise: the spread (max - min) of the attack-free runs over the seeds.
``--quick`` (what the docs build runs) makes every run short.
"""

import argparse
import time

import numpy as np

from v2i.config import RunConfig
from v2i.markdown import markdown_table
from v2i.resolve import run_config
from v2i.security import ATTACKS, DEFENCES

parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
parser.add_argument("--quick", action="store_true", help="short runs on a 2 x 2 grid (for CI and the docs)")
parser.add_argument("--protocol", default="paper", help="V2I application protocol (paper or bsm)")
parser.add_argument("--comm", default="ideal", help="comm backend (ideal, statistical, event)")
parser.add_argument("--seeds", type=int, default=None, help="seeds per configuration (default 2, 1 with --quick)")
parser.add_argument("--only", choices=("junction", "grid"), default=None, help="run one scenario only")
args = parser.parse_args()
seeds = range(args.seeds if args.seeds is not None else (1 if args.quick else 2))
# s: a grid trip is several 500 m blocks long, so the grid runs longer than the junction.
SCENARIOS = {
    "single junction": dict(scenario="single-junction", duration=120.0 if args.quick else 600.0),
    "grid": dict(scenario="grid", grid_size="2x2", duration=300.0)
    if args.quick
    else dict(scenario="grid", duration=900.0),
}
if args.only == "junction":
    SCENARIOS.pop("grid")
elif args.only == "grid":
    SCENARIOS.pop("single junction")
DEFENCE_COLUMNS = (None, *DEFENCES)


def run(scenario: dict, seed: int, attack=None, defence=None):
    cfg = RunConfig(
        **scenario,
        protocol=args.protocol,
        comm=args.comm,
        seed=seed,
        attack=attack,
        defence=defence or (),
    )
    r = run_config(cfg)
    return (np.nan if r.mean_travel_time is None else r.mean_travel_time), r.ended


t0 = time.perf_counter()
for label, scenario in SCENARIOS.items():
    clean = {s: run(scenario, s) for s in seeds}
    tt = [clean[s][0] for s in seeds]
    ended = [clean[s][1] for s in seeds]
    rows = [
        (
            "none",
            f"{np.mean(tt):.1f} s, {np.mean(ended):.0f} ended",
            *[f"noise {np.ptp(tt):.1f} s, {np.ptp(ended):.0f}"] * len(DEFENCES),
        )
    ]
    for attack in ATTACKS:
        cells = [attack]
        for defence in DEFENCE_COLUMNS:
            d = [run(scenario, s, attack, defence) for s in seeds]
            dtt = np.mean([d[i][0] - clean[s][0] for i, s in enumerate(seeds)])
            dend = np.mean([d[i][1] - clean[s][1] for i, s in enumerate(seeds)])
            cells.append(f"{dtt:+.1f} s, {dend:+.0f}")
        rows.append(tuple(cells))
    grid = f" ({scenario['grid_size']})" if "grid_size" in scenario else ""
    print(
        f"{label}{grid}: protocol {args.protocol}, comm {args.comm}, {scenario['duration']:g} s, "
        f"seeds {list(seeds)}; damage = attacked - attack-free (travel time, ended)"
    )
    print()
    head = ("attack", "no defence", *DEFENCES)
    print(markdown_table(head, rows, align="l" + "r" * (len(head) - 1), pad=True))
    print()
print(f"({time.perf_counter() - t0:.0f} s wall)")
