"""The result store of a sweep: one SQLite file, one row per (configuration, seed).

Design
------
* stdlib :mod:`sqlite3` in WAL mode (readers never block the writer, and a
  reader can follow a sweep while it runs) with a busy timeout, so several
  processes may write the same store: each write waits for the lock instead of
  failing.
* A row is written only when its run is complete, in one transaction
  (``INSERT ... ON CONFLICT DO UPDATE``); a sweep killed half-way therefore
  leaves whole rows or none, never a partial one. The sweep writes from the
  parent process only, so workers never touch the file.
* ``(config_key, seed)`` is the primary key: a configuration is identified by
  :meth:`v2i.config.RunConfig.key` (a hash of everything but the seed), so a
  rerun of the same experiment finds its finished rows and skips them. A row
  with status ``done`` is never overwritten; a ``failed`` row is replaced when
  the run is retried.
* Every row keeps every indicator (``result_json``: the whole
  :meth:`v2i.result.Result.to_dict`, and one column per indicator of the CLI
  contract for plain SQL), the run's configuration, the full parameter set
  it ran with, its wall time and its provenance (versions, platform, git
  commit).
* The ``meta`` table holds :data:`SCHEMA_VERSION`; a store written with
  another schema is refused with :class:`IncompatibleStore` when it is
  opened, i.e. before any run starts.

pandas is optional (extra ``v2i[pandas]``, also in the dev group):
:meth:`Store.to_frame` imports it on use and says what to install when it is
missing; everything else works on plain dicts.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from .. import __version__
from ..config import RunConfig
from ..convert import json_default, number_or_none
from ..errors import BackendUnavailable, ConfigError
from ..result import CONTRACT_KEYS
from ..scenarios import SETTINGS

#: Layout version of the file. Bump it whenever a column or a meaning changes;
#: a store with another version is refused rather than silently mixed.
SCHEMA_VERSION = 1

#: Indicators of the CLI contract kept as their own columns (also in result_json):
#: the contract's keys from ``inserted`` to ``messages_delivered`` (v2i.result.CONTRACT_KEYS,
#: docs/indicators.md), written once there.
INDICATOR_COLUMNS = CONTRACT_KEYS[CONTRACT_KEYS.index("inserted") : CONTRACT_KEYS.index("messages_delivered") + 1]

#: RunConfig fields, in the order of the CSV's first columns: the layers, then the run
#: settings of the scenarios (v2i.scenarios.SETTINGS), then the seed.
CONFIG_COLUMNS = ("scenario", "traffic", "comm", "protocol", "controller", "source", *SETTINGS, "seed")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (
    name  TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    config_key      TEXT    NOT NULL,
    seed            INTEGER NOT NULL,
    status          TEXT    NOT NULL CHECK (status IN ('done', 'failed')),
    error           TEXT,
    experiment      TEXT,
    scenario        TEXT,
    traffic         TEXT,
    comm            TEXT,
    controller      TEXT,
    config_json     TEXT    NOT NULL,
    params_json     TEXT,
    result_json     TEXT,
    wall_time_s     REAL,
    attempts        INTEGER NOT NULL DEFAULT 1,
    provenance_json TEXT    NOT NULL,
    finished_at     TEXT    NOT NULL,
    {", ".join(f"{c} REAL" for c in INDICATOR_COLUMNS)},
    PRIMARY KEY (config_key, seed)
);
"""


class IncompatibleStore(ConfigError):
    """The file is not a v2i store, or one written with another schema version."""


def _dumps(obj: Any) -> str:
    # sort_keys: byte-identical JSON for identical values, whatever the order
    # they were produced in (the pool returns results in completion order).
    return json.dumps(obj, sort_keys=True, default=json_default)


class Store:
    """A sweep's SQLite result store.

    Parameters
    ----------
    path : str or Path
        File of the store; created (with its folder) when missing.
    timeout : float
        s, how long a write waits for another writer's lock.

    Raises
    ------
    IncompatibleStore
        The file is not a SQLite database, not a v2i store, or a store with
        another :data:`SCHEMA_VERSION`.
    """

    def __init__(self, path: str | Path, *, timeout: float = 60.0) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise IncompatibleStore(f"store {str(self.path)!r} is a folder, not a file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
            self._db.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
            self._check_and_init()
        except sqlite3.DatabaseError as e:
            raise IncompatibleStore(f"store {str(self.path)!r} is not a usable SQLite database ({e})") from e

    # -- opening ---------------------------------------------------------------
    def _check_and_init(self) -> None:
        db = self._db
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if tables and "meta" not in tables:
            raise IncompatibleStore(
                f"store {str(self.path)!r} is a SQLite file but not a v2i result store "
                f"(tables: {', '.join(sorted(tables))})"
            )
        if "meta" in tables:
            meta = dict(db.execute("SELECT name, value FROM meta"))
            version = meta.get("schema_version")
            if version != str(SCHEMA_VERSION):
                raise IncompatibleStore(
                    f"store {str(self.path)!r} has schema version {version} (written by v2i "
                    f"{meta.get('v2i_version', '?')}); this v2i {__version__} reads version {SCHEMA_VERSION}: "
                    "use another --store path, or the v2i version that wrote it"
                )
        # WAL: the sweep's writer and any reader (v2i results while it runs) do not block each other.
        mode = db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":  # pragma: no cover - only on file systems without shared memory
            raise IncompatibleStore(f"store {str(self.path)!r}: cannot enable WAL mode (got {mode!r})")
        # NORMAL in WAL mode: a commit survives the process being killed (what a sweep must
        # withstand); only a power cut may lose the last commits, never corrupt the file.
        db.execute("PRAGMA synchronous = NORMAL")
        with self._transaction():
            # statement by statement: executescript() would COMMIT the open transaction itself
            for statement in filter(str.strip, _SCHEMA.split(";")):
                db.execute(statement)
            db.execute(
                "INSERT OR IGNORE INTO meta (name, value) VALUES ('schema_version', ?), ('v2i_version', ?), "
                "('created_at', ?)",
                (str(SCHEMA_VERSION), __version__, _now()),
            )

    def _transaction(self):
        return _Transaction(self._db)

    def close(self) -> None:
        """Close the database."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- writing ---------------------------------------------------------------
    def record(
        self,
        cfg: RunConfig,
        *,
        status: str,
        result: Mapping[str, Any] | None = None,
        error: str | None = None,
        wall_time_s: float | None = None,
        provenance: Mapping[str, Any] | None = None,
        params: Mapping[str, Any] | None = None,
        experiment: str | None = None,
        attempts: int = 1,
    ) -> bool:
        """Write the row of one finished run, in one transaction.

        Returns
        -------
        bool
            False when a ``done`` row already existed (it is kept as it is).
        """
        if status not in ("done", "failed"):
            raise ValueError(f"status must be 'done' or 'failed', got {status!r}")
        result = dict(result) if result is not None else None
        row = {
            "config_key": cfg.key(),
            "seed": cfg.seed,
            "status": status,
            "error": error,
            "experiment": experiment,
            "scenario": cfg.scenario,
            "traffic": cfg.traffic,
            "comm": cfg.comm,
            "controller": cfg.controller,
            "config_json": _dumps(cfg.to_dict()),
            "params_json": _dumps(dict(params)) if params is not None else None,
            "result_json": _dumps(result) if result is not None else None,
            "wall_time_s": wall_time_s,
            "attempts": attempts,
            "provenance_json": _dumps(dict(provenance or {})),
            "finished_at": _now(),
        }
        for c in INDICATOR_COLUMNS:
            row[c] = number_or_none(result.get(c)) if result else None
        cols = list(row)
        updates = ", ".join(f"{c} = excluded.{c}" for c in cols if c not in ("config_key", "seed"))
        sql = (
            f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))}) "
            f"ON CONFLICT (config_key, seed) DO UPDATE SET {updates} WHERE runs.status != 'done'"
        )
        with self._transaction():
            cur = self._db.execute(sql, [row[c] for c in cols])
        return cur.rowcount > 0

    # -- reading ---------------------------------------------------------------
    def done_keys(self) -> set[tuple[str, int]]:
        """``(config_key, seed)`` of every run finished with status ``done``."""
        return {(k, s) for k, s in self._db.execute("SELECT config_key, seed FROM runs WHERE status = 'done'")}

    def statuses(self) -> dict[tuple[str, int], str]:
        """``(configuration key, seed) -> status`` of every stored run."""
        return {(k, s): st for k, s, st in self._db.execute("SELECT config_key, seed, status FROM runs")}

    def count(self, status: str | None = None) -> int:
        """The number of stored runs, of one ``status`` if given."""
        if status is None:
            return self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        return self._db.execute("SELECT COUNT(*) FROM runs WHERE status = ?", (status,)).fetchone()[0]

    def meta(self) -> dict[str, str]:
        """The store's metadata (name -> value)."""
        return dict(self._db.execute("SELECT name, value FROM meta"))

    def rows(self, *, status: str | None = None) -> Iterator[dict[str, Any]]:
        """Stored rows as dicts, JSON columns decoded, in a stable order (configuration, seed)."""
        sql = "SELECT * FROM runs" + (" WHERE status = ?" if status else "") + " ORDER BY config_key, seed"
        cur = self._db.execute(sql, (status,) if status else ())
        names = [d[0] for d in cur.description]
        for values in cur:
            row = dict(zip(names, values))
            for c in ("config_json", "params_json", "result_json", "provenance_json"):
                row[c[: -len("_json")]] = json.loads(row.pop(c)) if row[c] is not None else None
            yield row

    def records(self, *, status: str | None = None) -> list[dict[str, Any]]:
        """One flat dict per run: the CSV's rows (see :func:`flatten`)."""
        return [flatten(r) for r in self.rows(status=status)]

    def param_names(self) -> list[str]:
        """Names of the parameter overrides used by any stored run (sorted)."""
        names: set[str] = set()
        for (blob,) in self._db.execute("SELECT config_json FROM runs"):
            names.update((json.loads(blob).get("params") or {}).keys())
        return sorted(names)

    def columns(self, records: Iterable[Mapping[str, Any]] | None = None) -> list[str]:
        """Column order of :meth:`records` (parameters first, then the run's keys, then bookkeeping)."""
        return record_columns(self.records() if records is None else records)

    def to_frame(self, *, status: str | None = None):
        """The runs as a :class:`pandas.DataFrame` (one row per run, columns of :meth:`records`).

        Raises
        ------
        BackendUnavailable
            pandas is not installed (``pip install 'v2i[pandas]'``).
        """
        try:
            import pandas as pd
        except ImportError as e:
            raise BackendUnavailable("Store.to_frame needs pandas: pip install 'v2i[pandas]'") from e
        recs = self.records(status=status)
        return pd.DataFrame.from_records(recs, columns=record_columns(recs))


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (ROLLBACK on error).

    IMMEDIATE takes the write lock at the start, so two writers queue on the
    busy timeout instead of one failing with "database is locked" mid-way.
    """

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type, exc, tb) -> None:
        self.db.execute("ROLLBACK" if exc_type else "COMMIT")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


# -- flat records (CSV, DataFrame, tables) ---------------------------------------

#: Bookkeeping columns appended after the run's own keys.
TAIL_COLUMNS = ("status", "error", "attempts", "config_key", "experiment", "finished_at")


def flatten(row: Mapping[str, Any]) -> dict[str, Any]:
    """One run as a flat dict: configuration, parameter overrides, the result's keys, bookkeeping.

    Where the configuration and the result share a key (``duration``,
    ``penetration``...), the configuration's value is kept unless it is None
    (the scenario's default), in which case the value the run reports is used.
    """
    config = dict(row.get("config") or {})
    # Rows written before the protocol was a run setting ran the paper's.
    config.setdefault("protocol", "paper")
    params = config.pop("params", {}) or {}
    out: dict[str, Any] = {}
    for c in CONFIG_COLUMNS:
        value = config.get(c)
        out[c] = "+".join(value) if isinstance(value, list) else value
    for name, value in sorted(params.items()):
        out[name] = value
    for name, value in _contract_order(row.get("result") or {}):
        if name in out:
            if out[name] is None and not isinstance(value, (dict, list)):
                out[name] = value
            continue
        out[name] = json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else value
    if "wall_time_s" not in out or out["wall_time_s"] is None:
        out["wall_time_s"] = row.get("wall_time_s")
    for c in TAIL_COLUMNS:
        out[c] = row.get(c)
    return out


def _contract_order(result: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The result's items: the CLI contract's keys in their documented order, then the rest sorted."""
    from ..result import CONTRACT_KEYS

    first = [(k, result[k]) for k in CONTRACT_KEYS if k in result]
    return first + sorted((k, val) for k, val in result.items() if k not in CONTRACT_KEYS)


def record_columns(records: Iterable[Mapping[str, Any]]) -> list[str]:
    """Union of the records' keys: configuration first, then first-seen order, bookkeeping last."""
    cols: list[str] = list(CONFIG_COLUMNS)
    seen = set(cols) | set(TAIL_COLUMNS)
    for r in records:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols + list(TAIL_COLUMNS)
