"""The SQLite store: one row per (configuration, seed), whole rows only, schema checks, safe writers."""

from __future__ import annotations

import multiprocessing
import sqlite3

import pytest

from v2i.config import RunConfig
from v2i.experiments.store import SCHEMA_VERSION, IncompatibleStore, Store
from v2i.experiments.sweep import execute, provenance


def _done(store: Store, cfg: RunConfig, ended: int = 3) -> bool:
    result = {"scenario": cfg.scenario, "seed": cfg.seed, "ended": ended, "running": 1, "wall_time_s": 0.1}
    return store.record(
        cfg,
        status="done",
        result=result,
        wall_time_s=0.1,
        provenance=provenance(),
        params=cfg.v2i_params().to_dict(),
        experiment="t",
    )


def test_wal_mode_and_schema_version(tmp_path):
    with Store(tmp_path / "s.sqlite") as s:
        assert s.meta()["schema_version"] == str(SCHEMA_VERSION)
    db = sqlite3.connect(tmp_path / "s.sqlite")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_done_row_is_kept_failed_row_is_replaced(tmp_path):
    cfg = RunConfig(penetration=0.2, seed=3)
    with Store(tmp_path / "s.sqlite") as s:
        assert s.record(cfg, status="failed", error="boom", provenance={})
        assert s.statuses() == {(cfg.key(), 3): "failed"}
        assert _done(s, cfg, ended=5)
        assert not _done(s, cfg, ended=99)  # a done row is never overwritten
        assert not s.record(cfg, status="failed", error="late", provenance={})
        (row,) = list(s.rows())
        assert row["status"] == "done" and row["ended"] == 5 and row["result"]["ended"] == 5
        assert row["error"] is None
        assert s.done_keys() == {(cfg.key(), 3)}
        assert s.count() == 1


def test_row_keeps_configuration_parameters_and_provenance(tmp_path):
    cfg = RunConfig(penetration=0.2, seed=1, params={"d_min": 80.0})
    with Store(tmp_path / "s.sqlite") as s:
        _done(s, cfg)
        (row,) = list(s.rows())
    assert row["config"] == cfg.to_dict()
    assert RunConfig.from_dict(row["config"]) == cfg
    assert row["params"]["d_min"] == 80.0 and row["params"]["alpha"] == 2.0  # the full set, defaults included
    for key in ("v2i", "git_commit", "sumo", "numpy", "numpy_simd", "numba", "blas", "python", "platform"):
        assert key in row["provenance"]
    assert row["provenance"]["sumo"] and row["provenance"]["numba"]


def test_records_columns_parameters_first_then_run_keys(tmp_path):
    with Store(tmp_path / "s.sqlite") as s:
        for seed in (0, 1):
            _done(s, RunConfig(penetration=0.5, seed=seed, params={"d_min": 80.0}))
        recs = s.records()
        cols = s.columns()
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
    assert cols.index("d_min") < cols.index("ended") < cols.index("status")
    assert [r["seed"] for r in recs] == [0, 1] and all(r["penetration"] == 0.5 for r in recs)


def test_to_frame(tmp_path):
    pd = pytest.importorskip("pandas")
    with Store(tmp_path / "s.sqlite") as s:
        for seed in range(3):
            _done(s, RunConfig(seed=seed), ended=seed)
        df = s.to_frame()
    assert isinstance(df, pd.DataFrame)
    assert list(df["ended"]) == [0, 1, 2] and list(df["seed"]) == [0, 1, 2]


def test_incompatible_schema_is_refused(tmp_path):
    path = tmp_path / "old.sqlite"
    Store(path).close()
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = '0' WHERE name = 'schema_version'")
    db.commit()
    db.close()
    with pytest.raises(IncompatibleStore, match="schema version 0 .* reads version 1"):
        Store(path)


def test_not_a_store_is_refused(tmp_path):
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE t (x)")
    db.commit()
    db.close()
    with pytest.raises(IncompatibleStore, match="not a v2i result store"):
        Store(other)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(IncompatibleStore, match="not a usable SQLite database"):
        Store(junk)


def _writer(path: str, worker: int, n: int) -> None:
    with Store(path) as s:
        for i in range(n):
            _done(s, RunConfig(penetration=round(0.1 * worker, 1), seed=i))


def test_several_processes_write_safely(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    Store(path).close()
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(path, w, 10)) for w in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0] * 4
    with Store(path) as s:
        assert s.count("done") == 40
        assert len(s.done_keys()) == 40


def test_execute_returns_data_not_exceptions():
    bad = RunConfig(traffic="nope", duration=10.0)
    out = execute(bad)
    assert out["status"] == "failed" and "unknown traffic backend 'nope'" in out["error"]
    good = execute(RunConfig(duration=10.0))
    assert good["status"] == "done" and good["result"]["duration"] == 10.0 and good["wall_time_s"] > 0


def test_protocol_is_part_of_the_configuration_and_old_keys_stay(tmp_path):
    import hashlib
    import json

    from v2i.convert import json_default

    paper, bsm = RunConfig(penetration=0.2), RunConfig(penetration=0.2, protocol="bsm")
    assert paper.key() != bsm.key()
    # The key of a paper run is the one it had before the protocol was a setting: old stores resume.
    d = paper.to_dict()
    d.pop("seed")
    d.pop("protocol")
    old = hashlib.sha256(json.dumps(d, sort_keys=True, default=json_default).encode()).hexdigest()[:16]
    assert paper.key() == old
    with Store(tmp_path / "s.sqlite") as s:
        _done(s, paper)
        _done(s, bsm)
        # A row written before the protocol existed has no protocol in its configuration.
        s._db.execute(
            "UPDATE runs SET config_json = json_remove(config_json, '$.protocol') WHERE config_key = ?", (paper.key(),)
        )
        recs = sorted(s.records(), key=lambda r: r["protocol"])
    assert [r["protocol"] for r in recs] == ["bsm", "paper"]
