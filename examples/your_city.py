"""Your own SUMO scenario, untouched: its own programs against the election.
=========================================================================

Runs SUMO's shipped scenarios (the eclipse-sumo wheel's ``tools/game/``) and
netgenerate networks with guessed lights, on SUMO and on the automaton, with
each light's own program (``program``) and with the election at 50 %
penetration, and prints a table of ended vehicles and mean travel time.
With your own files: ``from_sumo("my_city.sumocfg")`` (or ``v2i run
--sumocfg my_city.sumocfg --controller program``).

Usage: ``python examples/your_city.py [--quick] [--duration S] [--seed N]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile

from v2i.errors import V2IError
from v2i.markdown import markdown_table
from v2i.scenarios.from_sumo import from_sumo
from v2i.scenarios.test_set import generated_networks, shipped_scenarios
from v2i.simulation import Simulation


def run(scenario, traffic: str, controller: str, seed: int):
    return Simulation(scenario, traffic=traffic, comm="ideal", controller=controller, seed=seed).run()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--quick", action="store_true", help="two scenarios, 120 s")
    ap.add_argument("--duration", type=float, default=None, help="s (default 600, 120 with --quick)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--traffic", default="sumo,ca", help="backends, comma-separated (default: sumo,ca)")
    a = ap.parse_args()
    duration = a.duration if a.duration is not None else (120.0 if a.quick else 600.0)
    cases = dict(shipped_scenarios())
    with tempfile.TemporaryDirectory() as tmp:
        if a.quick:
            cases = {k: cases[k] for k in ("cross_demo",) if k in cases}
            cases["netgenerate grid"] = generated_networks(tmp)["grid"]
        else:
            cases.update({f"netgenerate {k}": p for k, p in generated_networks(tmp).items()})
        head = (
            "scenario",
            "traffic",
            "ended (program)",
            "ended (election)",
            "travel time program (s)",
            "travel time election (s)",
            "change",
        )
        rows = []
        program: dict[tuple[str, str], object] = {}
        for name, path in cases.items():
            for traffic in a.traffic.split(","):
                try:
                    kw = dict(duration=duration, penetration=0.5)
                    sc = from_sumo(path, **kw) if str(path).endswith(".sumocfg") else from_sumo(net=path, **kw)
                    p = run(sc, traffic, "program", a.seed)
                    e = run(sc, traffic, "election", a.seed)
                except V2IError as err:
                    rows.append((name, traffic, f"error: {err}", "", "", "", ""))
                    continue
                program[name, traffic] = p
                tp, te = p.mean_travel_time, e.mean_travel_time
                change = f"{100 * (te - tp) / tp:+.1f} %" if tp and te else "n/a"
                rows.append((name, traffic, p.ended, e.ended, _fmt(tp), _fmt(te), change))
                print(f"{name} on {traffic} done", file=sys.stderr, flush=True)
        print(markdown_table(head, rows, align="llrrrrr"))
        if {"sumo", "ca"} <= set(a.traffic.split(",")):
            print()
            print(automaton_vs_sumo(program, list(cases)))


def automaton_vs_sumo(program, names) -> str:
    """The automaton against SUMO, both running each light's own program: ended vehicles and mean travel time."""
    head = ("scenario", "ended SUMO", "ended automaton", "change", "travel time SUMO (s)", "automaton (s)", "change")
    rows = []
    for name in names:
        s, c = program.get((name, "sumo")), program.get((name, "ca"))
        if s is None or c is None:
            continue
        rows.append(
            (
                name,
                s.ended,
                c.ended,
                _change(c.ended, s.ended),
                _fmt(s.mean_travel_time),
                _fmt(c.mean_travel_time),
                _change(c.mean_travel_time, s.mean_travel_time),
            )
        )
    return markdown_table(head, rows, align="lrrrrrr")


def _change(x, ref) -> str:
    return f"{100 * (x - ref) / ref:+.1f} %" if x is not None and ref else "n/a"


def _fmt(x) -> str:
    return f"{x:.1f}" if x is not None else "n/a"


if __name__ == "__main__":
    main()
