"""`v2i sweep`, `v2i results` and `v2i reproduce` through the real entry point."""

from __future__ import annotations

import csv
import io
import json
import sqlite3

import pytest

from v2i.cli import main
from v2i.experiments import Store
from v2i.result import CONTRACT_KEYS

SMALL = ["--duration", "40", "--demand", "600"]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "Traceback" not in err[0]
    return err[0]


def test_sweep_with_flags_then_results_csv(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    rc = main(
        [
            "sweep",
            *SMALL,
            "--grid",
            "penetration=0,0.5",
            "--grid",
            "equipped_junctions=0,1",
            "--seeds",
            "2",
            "--workers",
            "2",
            "--store",
            str(store),
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "8 of 8 runs done, 0 failed" in out
    assert "| penetration | equipped junctions | done | failed |" in out
    assert main(["results", str(store), "--csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 8
    cols = list(rows[0])
    assert cols[:17] == [
        "scenario",
        "traffic",
        "comm",
        "protocol",
        "controller",
        "source",
        "demand",
        "penetration",
        "equipped_junctions",
        "duration",
        "step_length",
        "net_file",
        "grid_size",
        "sumocfg",
        "routes",
        "additional",
        "seed",
    ]
    assert {r["protocol"] for r in rows} == {"paper"}
    assert set(CONTRACT_KEYS) <= set(cols)
    assert {(r["penetration"], r["equipped_junctions"]) for r in rows} == {
        (p, e) for p in ("0.0", "0.5") for e in ("0.0", "1.0")
    }
    # a rerun of the same command runs nothing
    assert (
        main(
            [
                "sweep",
                *SMALL,
                "--grid",
                "penetration=0,0.5",
                "--grid",
                "equipped_junctions=0,1",
                "--seeds",
                "2",
                "--store",
                str(store),
                "--quiet",
            ]
        )
        == 0
    )
    assert "8 of 8 runs done" in capsys.readouterr().out
    assert main(["results", str(store), "--paper", "--rows", "equipped_junctions", "--indicators", "inserted"]) == 0
    assert "**Inserted vehicles**" in capsys.readouterr().out


def test_sweep_from_toml_with_flag_override(tmp_path, capsys):
    exp = tmp_path / "exp.toml"
    exp.write_text('name = "t"\nseeds = 1\n[base]\nduration = 30\n[grid]\npenetration = [0.0, 1.0]\n')
    rc = main(
        [
            "sweep",
            str(exp),
            "--seed",
            "5",
            "--sequential",
            "--quiet",
            "--store",
            str(tmp_path / "t.sqlite"),
            "--param",
            "d_min=80",
        ]
    )
    assert rc == 0
    with Store(tmp_path / "t.sqlite") as s:
        rows = list(s.rows())
    assert [r["seed"] for r in rows] == [5, 5]
    assert all(r["config"]["params"] == {"d_min": 80.0} and r["experiment"] == "t" for r in rows)


def test_sweep_over_protocols_by_flag_and_toml(tmp_path, capsys):
    store = tmp_path / "p.sqlite"
    rc = main(
        ["sweep", *SMALL, "--penetration", "0.8", "--protocol", "bsm", "--sequential", "--quiet", "--store", str(store)]
    )
    assert rc == 0
    exp = tmp_path / "exp.toml"
    exp.write_text(
        'name = "p"\nseeds = 1\n[base]\nduration = 40\npenetration = 0.8\n[grid]\nprotocol = ["paper", "bsm"]\n'
    )
    assert main(["sweep", str(exp), "--sequential", "--quiet", "--store", str(store)]) == 0
    with Store(store) as s:
        rows = list(s.rows())
    protocols = sorted((r["config"]["protocol"], r["result"]["protocol"]) for r in rows)
    assert protocols == [("bsm", "bsm"), ("bsm", "bsm"), ("paper", "paper")]
    bsm = [r for r in rows if r["config"]["protocol"] == "bsm"]
    assert all(r["result"]["tcp_delay_mean"] is None and r["result"]["protocol_extra"]["bsm_sent"] > 0 for r in bsm)
    assert main(["sweep", *SMALL, "--protocol", "bms", "--store", str(tmp_path / "x.sqlite")]) == 2
    assert "did you mean 'bsm'" in _one_error_line(capsys)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--grid", "penetration=0,1.5"], "penetration must be within [0, 1], got 1.5"),
        (["--grid", "penetraton=0,1"], "did you mean 'penetration'"),
        (["--grid", "penetration="], "has no values"),
        (["--traffic", "sumoo"], "did you mean 'sumo'"),
        (["--param", "alpah=3"], "did you mean 'alpha'"),
        (["--param", "min_state_duration=60"], "must not exceed max_state_duration"),
        (["--seeds", "0"], "--seeds must be an integer >= 1"),
        (["--workers", "0"], "--workers must be an integer >= 1"),
    ],
)
def test_bad_sweep_input_exits_2_in_one_line_before_any_run(tmp_path, capsys, args, message):
    store = tmp_path / "never.sqlite"
    assert main(["sweep", *SMALL, "--store", str(store), *args]) == 2
    assert message in _one_error_line(capsys)
    assert not store.exists()


def test_malformed_toml_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\npenetration = [0.1]\n")
    assert main(["sweep", str(bad), "--store", str(tmp_path / "x.sqlite")]) == 2
    assert "invalid TOML" in _one_error_line(capsys)


def test_incompatible_store_exits_2(tmp_path, capsys):
    path = tmp_path / "old.sqlite"
    Store(path).close()
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = '99' WHERE name = 'schema_version'")
    db.commit()
    db.close()
    assert main(["sweep", *SMALL, "--store", str(path)]) == 2
    assert "schema version 99" in _one_error_line(capsys)
    assert main(["results", str(tmp_path / "missing.sqlite")]) == 2
    assert "no store at" in _one_error_line(capsys)


def test_unknown_junction_ids_are_refused_up_front(tmp_path, capsys):
    rc = main(
        [
            "sweep",
            "--scenario",
            "grid",
            "--duration",
            "20",
            "--store",
            str(tmp_path / "f.sqlite"),
            "--equipped-junctions",
            "J00,NOPE",
        ]
    )
    assert rc == 2 and "unknown junction id(s)" in _one_error_line(capsys)


def test_failed_runs_make_the_sweep_exit_1_with_a_summary(tmp_path, capsys):
    store = tmp_path / "f.sqlite"
    rc = main(
        [
            "sweep",
            *SMALL,
            "--grid",
            "penetration=0,0.5",
            "--seeds",
            "2",
            "--store",
            str(store),
            "--quiet",
            "--runner",
            "sweep_runners:fail_half",
            "--workers",
            "2",
        ]
    )
    captured = capsys.readouterr()
    assert rc == 1
    assert "error: 2 of 4 runs failed:" in captured.err
    assert "RuntimeError: injected failure at penetration 0.5" in captured.err
    assert "2 of 4 runs done, 2 failed" in captured.out
    assert main(["sweep", *SMALL, "--runner", "nomodule:f", "--store", str(store)]) == 2
    assert "--runner nomodule:f" in _one_error_line(capsys)


def test_reproduce_quick_junction(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = main(
        [
            "reproduce",
            "junction",
            "--quick",
            "--traffic",
            "ca",
            "--comm",
            "ideal",
            "--out",
            str(out),
            "--workers",
            "2",
            "--quiet",
        ]
    )
    printed = capsys.readouterr().out
    assert rc == 0
    assert "**Mean action interval (s)**" in printed and "demand (veh/h/lane) \\ penetration" in printed
    for name in ("results.sqlite", "tables.md", "tables.tex", "tables.csv", "manifest.json"):
        assert (out / name).is_file()
    figs = {p.name for p in (out / "figures").iterdir()}
    assert "junction_mean_action_interval_surface.pdf" in figs and "junction_ended_ratio_heatmap.png" in figs
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"]["done"] == 6 and manifest["runs"]["failed"] == 0
    assert manifest["provenance"]["numpy"] and "tables.md" in manifest["files"]
    assert manifest["experiment"]["grid"]["demand"] == [300.0, 900.0]
    # open-loop at penetration 0: the action interval is the half cycle (docs/indicators.md)
    assert "| 300 | 45.00 |" in printed


def test_example_experiment_file_runs(tmp_path, capsys):
    from pathlib import Path

    example = Path(__file__).parents[2] / "examples" / "sweep_penetration.toml"
    rc = main(
        ["sweep", str(example), "--seeds", "1", "--duration", "30", "--store", str(tmp_path / "e.sqlite"), "--quiet"]
    )
    assert rc == 0 and "8 of 8 runs done, 0 failed" in capsys.readouterr().out


@pytest.mark.parametrize("content", [b"", b"x", b"not a database at all"])
def test_results_never_writes_to_the_file_it_reads(tmp_path, capsys, content):
    f = tmp_path / "empty.sqlite"
    f.write_bytes(content)
    assert main(["results", str(f)]) == 2
    assert "not a v2i result store" in _one_error_line(capsys)
    assert f.read_bytes() == content  # used to be rewritten into a v2i store
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.sqlite"]  # no -wal / -shm either


def test_results_on_a_foreign_sqlite_file_leaves_it_alone(tmp_path, capsys):
    f = tmp_path / "other.sqlite"
    db = sqlite3.connect(f)
    db.close()  # a valid, empty SQLite database
    before = f.read_bytes()
    assert main(["results", str(f)]) == 2
    _one_error_line(capsys)
    assert f.read_bytes() == before


@pytest.fixture
def small_store(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    assert (
        main(["sweep", "--duration", "20", "--grid", "penetration=0", "--sequential", "--quiet", "--store", str(store)])
        == 0
    )
    capsys.readouterr()
    return store


def test_results_unknown_indicator_exits_2(small_store, capsys):
    assert main(["results", str(small_store), "--indicators", "nonsense"]) == 2
    assert "unknown indicator 'nonsense'" in _one_error_line(capsys)
    assert main(["results", str(small_store), "--indicators", "mean_travel_tme"]) == 2
    assert "did you mean 'mean_travel_time'" in _one_error_line(capsys)


@pytest.mark.parametrize("where", ["missing/out.md", "."])
def test_results_out_is_checked_before_reading(small_store, tmp_path, capsys, where):
    assert main(["results", str(small_store), "--out", str(tmp_path / where)]) == 2
    line = _one_error_line(capsys)
    assert "--out" in line and ("does not exist" in line or "is a folder" in line)


@pytest.mark.parametrize("controller", ["gapout", "maxpressure", "sotl"])
def test_sweep_runs_actuated_controllers_on_their_default_source(tmp_path, capsys, controller):
    # `v2i run --controller gapout` ran while `v2i sweep --controller gapout` was refused.
    store = tmp_path / "s.sqlite"
    assert (
        main(
            [
                "sweep",
                "--controller",
                controller,
                "--duration",
                "20",
                "--grid",
                "penetration=0.5",
                "--sequential",
                "--quiet",
                "--store",
                str(store),
            ]
        )
        == 0
    )
    assert "1 of 1 runs done, 0 failed" in capsys.readouterr().out
