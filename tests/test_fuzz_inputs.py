"""Random bad values for every CLI option, TOML spec field and Python entry point.

Each input either is accepted or gets a clear error: a :class:`~v2i.errors.V2IError`
from Python; from the CLI, exit status 2 and one line ``error: ...``, never a
traceback. The runs an accepted input would start are not run: the test
stops at the first step (the input has passed every check by then). A sweep's
store keeps every row already written. Settings: tests/fuzzing.py.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sqlite3
import string

import pytest
from fuzzing import fuzz
from hypothesis import given
from hypothesis import strategies as st

import v2i.comm as comm_mod
import v2i.experiments.sweep as sweep_mod
from v2i.cli import build_parser, main
from v2i.config import RunConfig
from v2i.errors import V2IError
from v2i.experiments.spec import Experiment
from v2i.params import V2IParams
from v2i.resolve import resolve
from v2i.scenarios import manhattan_grid, single_junction
from v2i.simulation import Simulation


class Accepted(BaseException):
    """The input passed every check: the command got as far as running."""


def _stop(*_a, **_k):
    raise Accepted


#: Values that break some rule of most inputs, and some that are valid but extreme.
ADVERSARIAL = [
    "-1", "0", "-0", "nan", "inf", "-inf", "1e309", "1e12", "", " ", "x", "1,2", "none", "=", "a=b", "==",
    "/nonexistent/x", "J99", "0x10", "1.5", "🙂", ".", "..", "-", "--", "1e-320", "2x2", "0x0", "J3:300-200",
    "rsu_outage=J99:1-2", "d_min=-1", "comm.range_m=x", "traffic.nope=1", "C:1-2", "100000x100000",
]  # fmt: skip
TEXT = st.one_of(
    st.sampled_from(ADVERSARIAL),
    st.text(alphabet=string.ascii_letters + string.digits + " .,:=-+_/", max_size=10),
)
VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    TEXT,
    st.lists(st.one_of(st.integers(-5, 5), TEXT), max_size=3),
    st.dictionaries(TEXT, st.one_of(st.integers(-5, 5), TEXT), max_size=2),
)


@pytest.fixture
def no_runs(monkeypatch, tmp_path):
    """Stop where a run, a sweep or a radio model would start; work in a scratch folder; cap each call at 10 s."""
    monkeypatch.setattr(Simulation, "run", _stop)
    monkeypatch.setattr(Simulation, "step", _stop)
    monkeypatch.setattr(sweep_mod, "run_sweep", _stop)
    for name in comm_mod.BACKENDS:
        monkeypatch.setattr(comm_mod.BACKENDS.get(name), "attach", _stop)
    monkeypatch.chdir(tmp_path)
    old = signal.signal(signal.SIGALRM, _stop)
    yield tmp_path
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, old)


def _options(parser: argparse.ArgumentParser, prefix=()):
    """(command words, option string, takes a value) of every option of every command."""
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out += _options(sub, (*prefix, name))
        elif a.option_strings and not isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
            out.append((prefix, a.option_strings[-1], a.nargs != 0))
    return out


OPTIONS = _options(build_parser())
#: Positional arguments a command needs before its options (files written by the ``files`` fixture).
NEEDS = {
    ("sweep",): ["--sequential", "--quiet", "--duration", "10"],
    ("results",): ["{store}"],
    ("plot-run",): ["{trace}", "--out", "x.png"],
    ("reproduce",): ["single", "--sequential", "--quiet"],
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    store, trace = d / "s.sqlite", d / "t.jsonl"
    argv = ["sweep", "--duration", "10", "--grid", "penetration=0,1", "--sequential", "--quiet"]
    assert main([*argv, "--store", str(store)]) == 0
    assert main(["run", "--duration", "10", "--trace", str(trace)]) == 0
    return {"store": str(store), "trace": str(trace)}


def _cli(argv, capsys):
    """Run the CLI; return (exit status or 'accepted', stderr)."""
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        code = main(argv)
    except Accepted:
        code = "accepted"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    return code, capsys.readouterr().err


def _one_line_error(code, err, argv):
    assert code in (0, 2, "accepted"), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)


@pytest.mark.parametrize("words, option, takes_value", OPTIONS, ids=[f"{' '.join(w)} {o}" for w, o, _ in OPTIONS])
@fuzz(2)
@given(value=TEXT)
def test_every_cli_option_gets_a_clear_error(no_runs, files, capsys, words, option, takes_value, value):
    base = [a.format(**files) for a in NEEDS.get(tuple(words), [])]
    argv = [*words, *base, option, *([value] if takes_value else [])]
    if "validate-comm" in words and "compare" not in words:
        argv += ["--duration", "1"] if option != "--duration" and "pdr" not in words else []
    code, err = _cli(argv, capsys)
    _one_line_error(code, err, argv)


def _rows(store):
    with contextlib.closing(sqlite3.connect(store)) as db:
        return sorted(db.execute("SELECT config_key, seed, status, result_json FROM runs").fetchall())


@fuzz(6)
@given(option=st.sampled_from([o for w, o, v in OPTIONS if w == ("sweep",) and v]), value=TEXT)
def test_a_refused_sweep_loses_no_row_of_its_store(no_runs, files, capsys, option, value):
    before = _rows(files["store"])
    argv = ["sweep", "--sequential", "--quiet", "--duration", "10", "--grid", "penetration=0,1"]
    code, err = _cli([*argv, "--store", files["store"], option, value], capsys)
    _one_line_error(code, err, argv)
    assert set(before) <= set(_rows(files["store"]))


def _fields(cls):
    import attrs

    return [f.name for f in attrs.fields(cls) if f.init]


ENTRIES = [
    ("V2IParams", V2IParams, _fields(V2IParams)),
    ("RunConfig", RunConfig, _fields(RunConfig)),
    ("Experiment", Experiment, ["name", "base", "grid", "seeds", "controllers", "include"]),
    ("single_junction", single_junction, ["demand", "penetration", "duration", "equipped_junctions", "edge_length", "speed_limit",
                                          "cycle", "yellow", "step_length"]),
    ("manhattan_grid", manhattan_grid, ["equipped_junctions", "penetration", "duration", "junctions", "rows", "cols",
                                        "step_length", "spacing", "speed_limit", "cycle", "yellow"]),
    ("resolve", resolve, ["scenario", "traffic", "comm", "protocol", "controller", "source", "params", "seed",
                          "controller_options", "traffic_options", "comm_options", "protocol_options", "trace",
                          "demand", "penetration", "equipped_junctions", "duration", "step_length", "net_file",
                          "grid_size"]),
]  # fmt: skip


@pytest.mark.parametrize("label, fn, names", ENTRIES, ids=[e[0] for e in ENTRIES])
@fuzz(15)
@given(data=st.data())
def test_every_python_entry_point_gets_a_clear_error(no_runs, label, fn, names, data):
    kw = data.draw(st.dictionaries(st.sampled_from(names), VALUES, min_size=1, max_size=3), label="keywords")
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        fn(**kw)
    except (V2IError, Accepted):
        pass
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)


SPEC_KEYS = {
    "name": VALUES,
    "seeds": VALUES,
    "controllers": VALUES,
    "base": st.one_of(VALUES, st.dictionaries(st.sampled_from(_fields(RunConfig) + ["params"]), VALUES, max_size=3)),
    "grid": st.one_of(VALUES, st.dictionaries(st.sampled_from(_fields(RunConfig) + _fields(V2IParams)), VALUES)),
    "include": st.one_of(VALUES, st.lists(st.dictionaries(st.sampled_from(_fields(RunConfig)), VALUES), max_size=2)),
    "description": VALUES,
    "nmae": VALUES,
}


@fuzz(40)
@given(spec=st.fixed_dictionaries({}, optional=SPEC_KEYS))
def test_every_toml_spec_field_gets_a_clear_error(no_runs, spec):
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        Experiment.from_dict(spec).check()
    except (V2IError, Accepted):
        pass
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)


@fuzz(20)
@given(text=st.text(max_size=60))
def test_any_toml_text_gets_a_clear_error(no_runs, text):
    p = no_runs / "e.toml"
    p.write_text(text, encoding="utf-8")
    try:
        Experiment.from_toml(p).check()
    except V2IError:
        pass
