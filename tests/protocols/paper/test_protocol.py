"""The paper protocol's options: when its runs load numba for the compiled kernels."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest

from v2i.errors import ConfigError
from v2i.protocols.bsm import BsmProtocol
from v2i.protocols.paper import PaperProtocol, dynamic_map
from v2i.simulation import Simulation


@pytest.mark.parametrize("cls", [PaperProtocol, BsmProtocol])
@pytest.mark.parametrize("bad", ["yes", 1, 0.0, "true"])
def test_compiled_must_be_true_false_or_none(cls, bad):
    with pytest.raises(ConfigError, match=r"compiled must be True .*False .*None .*got"):
        cls(compiled=bad)
    for ok in (None, True, False):
        assert cls(compiled=ok).compiled is ok


def test_the_cli_names_a_bad_value(capsys):
    from v2i.cli import main

    assert main(["run", "--comm", "ideal", "--duration", "10", "--param", "protocol.compiled=maybe"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "protocol.compiled" in err[0] and "maybe" in err[0]


def test_the_rule(monkeypatch):
    pytest.importorskip("numba")
    budget = dynamic_map.CompileBudget
    assert not any(budget(x).active for x in (None, True, False))  # numba is loaded: nothing to load
    loaded = []
    monkeypatch.setattr(dynamic_map, "load_compiled", lambda: loaded.append(1))
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    assert not budget(False).active
    b = budget(True)
    b.tick()
    assert loaded == [1] and not b.active
    b = budget(None)
    b.handed(dynamic_map.COMPILE_AFTER)  # enough rows, not enough ticks
    for _ in range(dynamic_map.COMPILE_AFTER_TICKS - 1):
        b.tick()
    assert loaded == [1] and b.active
    b.tick()
    assert loaded == [1, 1] and not b.active
    b = budget(None)
    for _ in range(dynamic_map.COMPILE_AFTER_TICKS):
        b.tick()
    b.handed(dynamic_map.COMPILE_AFTER - 1)
    assert loaded == [1, 1] and b.active
    b.handed(1)
    assert loaded == [1, 1, 1]
    monkeypatch.setattr(dynamic_map, "USE_COMPILED", False)
    assert not budget(True).active and not budget(None).active


def test_a_run_of_known_length_loads_numba_once_the_rest_would_repay_it(monkeypatch):
    pytest.importorskip("numba")
    loaded = []
    monkeypatch.setattr(dynamic_map, "load_compiled", lambda: loaded.append(1))
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    first, rest = dynamic_map.PROJECT_AFTER_TICKS, dynamic_map.COMPILE_AFTER_TICKS

    def run(total, rows_per_tick, ticks):
        b = dynamic_map.CompileBudget(None)
        b.expect(total)
        for _ in range(ticks):
            b.handed(rows_per_tick)
            b.tick()
        return b

    b = run(first + rest, 1, first - 1)
    assert b.active and not loaded  # too early to tell the rate
    b.handed(1)
    b.tick()
    assert not b.active and loaded == [1]  # the rest is long enough and carries rows
    assert run(first + rest - 1, 5, first).active  # what is left is too short
    assert run(10 * rest, 0, first).active  # no rows: nothing for the kernels to do
    assert len(loaded) == 1


_FRESH = """
import io, json, sys
from v2i.simulation import Simulation
from v2i.protocols.paper import dynamic_map
from v2i.comm import ideal
from v2i.control import election

def run(protocol, **options):
    trace = io.StringIO()
    sim = Simulation("grid", comm="ideal", protocol=protocol, protocol_options=options, controller="election",
                     duration=120, seed=1, trace=trace)
    r = sim.run().to_dict()
    r.pop("wall_time_s")
    return json.dumps(r, sort_keys=True) + trace.getvalue(), sim

dynamic_map.COMPILE_AFTER = 10**9
dynamic_map.COMPILE_AFTER_TICKS = 100
dynamic_map.PROJECT_AFTER_TICKS = 10**9  # the rule of a run of unknown length
small = run("paper")[1]
print("numba" in sys.modules, small.comm._kernels is not None)       # a small run loads nothing
dynamic_map.COMPILE_AFTER = 2_000                                    # reached within the run
base = {}
for protocol in ("paper", "bsm"):
    switched, sim = run(protocol)
    print("numba" in sys.modules, sim.comm._kernels is not None)
    for module in (dynamic_map, ideal, election):
        module.USE_COMPILED = False
    print(run(protocol)[0] == switched)                              # the same as numpy alone
    for module in (dynamic_map, ideal, election):
        module.USE_COMPILED = True
print(run("paper", compiled=True)[1].protocol.compiled)
"""


def test_a_fresh_process_loads_numba_when_asked_or_once_the_run_has_repaid_it():
    # In a fresh process: a run below the rule's budget stays on numpy; one that reaches it loads
    # numba mid-run, and from then on runs the kernels, the ideal channel's included, with the
    # same results and trace as numpy alone.
    out = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "True", "True", "True", "True", "True", "True", "True"]


def test_the_ideal_channel_run_is_the_same_compiled_or_not(monkeypatch):
    from v2i.comm import ideal
    from v2i.control import election

    pytest.importorskip("numba")  # loaded: every layer's kernels run where allowed

    def run(use):
        for module in (dynamic_map, election, ideal):
            monkeypatch.setattr(module, "USE_COMPILED", use)
        trace = io.StringIO()
        sim = Simulation("grid", comm="ideal", controller="election", duration=150, seed=3, trace=trace)
        r = sim.run().to_dict()
        r.pop("wall_time_s")
        return r, trace.getvalue(), sim.comm._kernels is not None

    compiled, plain = run(True), run(False)
    assert compiled[2] and not plain[2]
    assert compiled[:2] == plain[:2] and compiled[0]["messages_delivered"] > 0
