"""The campaign store: one SQLite file in WAL mode, written by one process, the driver.

Tables:

* `runs`: one row per finished run (`COLUMNS`), keyed by the run's key. A run is written in
  one transaction with its log, as soon as it comes back, so a driver killed at any moment
  (`kill -9` included) loses at most the runs still in flight, and never leaves half a
  row: SQLite's WAL journal makes each commit atomic. The key is the primary key, so a run
  is never stored twice.
* `logs`: the run log of each run (`RunLog.to_dict()`, strict JSON, zlib-compressed),
  unless the campaign ran with `--no-logs`.
* `campaigns`: one row per `auvplan campaign run`: the spec (its text and its validated
  form), its hash, the engine (`ray`, or `inline`), the cluster address, the workers, the
  counts, when it started and finished and how it ended.

A second driver on the same store is refused (an advisory lock on `<store>.lock`, released
by the kernel when the driver dies), so there is always one writer; readers (`auvplan
campaign report`) can read while a campaign runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from auvplan.campaign.spec import CampaignError

__all__ = ["COLUMNS", "SCHEMA_VERSION", "Store", "open_store"]

#: auvplan's SQLite application_id ("AUVP").
APPLICATION_ID = 0x41555650
SCHEMA_VERSION = 1

#: The `runs` table: (column, SQLite type, meaning). The order is the table's.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("key", "TEXT PRIMARY KEY", "hash of (mission after overrides, seed, replan, version)"),
    ("campaign", "TEXT NOT NULL", "the campaign's name"),
    ("mission", "TEXT NOT NULL", "the bundled scenario's name or the mission file's path"),
    ("overrides", "TEXT NOT NULL", "JSON object: dotted path -> value of this run"),
    ("seed", "INTEGER NOT NULL", "the run's seed"),
    ("replan", "INTEGER NOT NULL", "1: with the replanner"),
    ("repeat", "INTEGER NOT NULL", "index of the repeat, from 0"),
    ("algorithm", "TEXT", "adapter.algorithm of the run's mission"),
    ("scenario", "TEXT", "the mission file's name field"),
    ("mission_type", "TEXT", "pipeline_tracking or whale_tracking"),
    ("outcome", "TEXT", "completed, aborted or failed; NULL when the run had an error"),
    ("reason", "TEXT", "why, in words"),
    ("steps", "INTEGER", "simulation steps"),
    ("energy_used", "REAL", "Wh"),
    ("battery_start", "REAL", "Wh"),
    ("duration_s", "REAL", "mission time: steps x vehicle.energy.step_seconds"),
    ("replans", "INTEGER", "adapter calls after the initial plan"),
    ("adapter_calls", "INTEGER", "all adapter calls, the initial plan included"),
    ("planning_s_total", "REAL", "seconds of all adapter calls"),
    ("first_plan_s", "REAL", "seconds of the initial plan (pipelines)"),
    ("latency_median_s", "REAL", "median seconds of the replans"),
    ("latency_p95_s", "REAL", "95th percentile of the replans' seconds"),
    ("latency_max_s", "REAL", "longest replan, seconds"),
    ("latencies_s", "TEXT", "JSON list: seconds of each replan"),
    ("first_perceived_step", "INTEGER", "whale: first sighting"),
    ("tracking_steps", "INTEGER", "whale: steps followed"),
    ("returned_to_start", "INTEGER", "whale: 1 when the vehicle returned to the start"),
    ("track_lost_step", "INTEGER", "whale: the step the track was lost; NULL: never lost"),
    ("follow_energy_wh", "REAL", "whale: energy of the followTarget steps, Wh"),
    ("follow_steps", "INTEGER", "whale: followTarget steps taken"),
    ("inspected_fraction", "REAL", "pipeline: share of the pipeline inspected"),
    ("surfaced", "INTEGER", "1 when the run ended at the surface"),
    ("wall_s", "REAL", "wall-clock seconds of the run in its worker"),
    ("host", "TEXT", "the worker's host name"),
    ("auvplan_version", "TEXT", "auvplan's version in the worker"),
    ("finished_at", "TEXT", "UTC time the run finished (ISO 8601)"),
    ("campaign_id", "INTEGER", "campaigns.id of the invocation that ran it"),
    ("error", "TEXT", "NULL, or why the run has no result (exception, timeout, lost worker)"),
    ("traceback", "TEXT", "the exception's traceback"),
)
COLUMN_NAMES: tuple[str, ...] = tuple(c[0] for c in COLUMNS)
_BOOL_COLUMNS = ("replan", "returned_to_start", "surfaced")

_CAMPAIGN_COLUMNS = (
    ("id", "INTEGER PRIMARY KEY AUTOINCREMENT"),
    ("name", "TEXT NOT NULL"),
    ("spec_hash", "TEXT NOT NULL"),
    ("spec", "TEXT NOT NULL"),
    ("spec_text", "TEXT"),
    ("spec_path", "TEXT"),
    ("engine", "TEXT NOT NULL"),
    ("address", "TEXT"),
    ("cluster", "TEXT"),
    ("workers", "INTEGER"),
    ("timeout_s", "REAL"),
    ("store_logs", "INTEGER"),
    ("auvplan_version", "TEXT"),
    ("ray_version", "TEXT"),
    ("host", "TEXT"),
    ("started_at", "TEXT"),
    ("finished_at", "TEXT"),
    ("status", "TEXT"),
    ("runs_planned", "INTEGER"),
    ("runs_skipped", "INTEGER"),
    ("runs_done", "INTEGER"),
    ("runs_failed", "INTEGER"),
)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _schema_sql() -> list[str]:
    runs = ",\n  ".join(f"{name} {kind}" for name, kind, _ in COLUMNS)
    campaigns = ",\n  ".join(f"{name} {kind}" for name, kind in _CAMPAIGN_COLUMNS)
    return [
        f"CREATE TABLE IF NOT EXISTS campaigns (\n  {campaigns}\n)",
        f"CREATE TABLE IF NOT EXISTS runs (\n  {runs}\n)",
        "CREATE TABLE IF NOT EXISTS logs (\n  key TEXT PRIMARY KEY REFERENCES runs(key) "
        "ON DELETE CASCADE,\n  encoding TEXT NOT NULL,\n  log BLOB NOT NULL\n)",
        "CREATE INDEX IF NOT EXISTS runs_campaign ON runs(campaign)",
        "CREATE INDEX IF NOT EXISTS runs_mission ON runs(mission)",
    ]


class Store:
    """A campaign store. `Store(path, write=True)` is the driver's (one at a time);
    `Store(path)` reads."""

    def __init__(self, path: str | Path, write: bool = False):
        self.path = Path(path)
        self.write = write
        self._lock_fd: int | None = None
        if self.path.is_dir():
            raise CampaignError(f"--store: '{self.path}' is a directory; give a file")
        if not write and not self.path.exists():
            raise CampaignError(f"'{self.path}': no such campaign store")
        if write:
            parent = self.path.parent
            if not parent.is_dir():
                raise CampaignError(f"--store: directory '{parent}' does not exist")
            self._lock()
        try:
            self.conn = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None)
            self.conn.row_factory = sqlite3.Row
            self._check_and_create()
        except sqlite3.DatabaseError as exc:
            self._unlock()
            raise CampaignError(
                f"'{self.path}' is not an auvplan campaign store (SQLite: {exc})"
            ) from None

    # ------------------------------------------------------------------ setup
    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # Windows: no advisory lock; keep to one driver by hand
            return
        lock = self.path.with_name(self.path.name + ".lock")
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise CampaignError(
                f"--store: another campaign driver is writing to '{self.path}' (one writer "
                "at a time); wait for it, or use another store"
            ) from None
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._lock_fd)
            self._lock_fd = None

    def _check_and_create(self) -> None:
        c = self.conn
        app = c.execute("PRAGMA application_id").fetchone()[0]
        tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if app != APPLICATION_ID and tables:
            raise CampaignError(
                f"'{self.path}' is an SQLite file, but not an auvplan campaign store "
                f"(it has tables {', '.join(sorted(tables)[:5])})"
            )
        version = c.execute("PRAGMA user_version").fetchone()[0]
        if tables and version > SCHEMA_VERSION:
            raise CampaignError(
                f"'{self.path}' was written by a newer auvplan (store schema {version}; this "
                f"one reads {SCHEMA_VERSION})"
            )
        if not self.write:
            if not tables:
                raise CampaignError(f"'{self.path}' is not an auvplan campaign store (empty)")
            return
        c.execute("PRAGMA journal_mode=WAL")
        c.execute("PRAGMA synchronous=NORMAL")  # WAL: durable across a process crash
        c.execute("PRAGMA foreign_keys=ON")
        with self.transaction():
            for sql in _schema_sql():
                c.execute(sql)
            have = self._run_columns()
            for name, kind, _ in COLUMNS:  # a store from before a column was added
                if name not in have:
                    c.execute(f"ALTER TABLE runs ADD COLUMN {name} {kind}")
            c.execute(f"PRAGMA application_id={APPLICATION_ID}")
            c.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    def close(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            if self.write:
                self.conn.execute("PRAGMA wal_checkpoint(PASSIVE)")
            self.conn.close()
        self._unlock()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ campaigns
    def begin_campaign(self, **fields: Any) -> int:
        fields.setdefault("started_at", _now())
        fields.setdefault("host", socket.gethostname())
        fields.setdefault("status", "running")
        names = list(fields)
        with self.transaction() as c:
            cur = c.execute(
                f"INSERT INTO campaigns ({', '.join(names)}) VALUES "
                f"({', '.join('?' for _ in names)})",
                [fields[n] for n in names],
            )
        assert cur.lastrowid is not None
        return int(cur.lastrowid)

    def end_campaign(self, campaign_id: int, **fields: Any) -> None:
        fields.setdefault("finished_at", _now())
        sets = ", ".join(f"{n} = ?" for n in fields)
        with self.transaction() as c:
            c.execute(f"UPDATE campaigns SET {sets} WHERE id = ?", [*fields.values(), campaign_id])

    def campaigns(self) -> list[dict[str, Any]]:
        cur = self.conn.execute("SELECT * FROM campaigns ORDER BY id")
        return [dict(r) for r in cur]

    # ------------------------------------------------------------------ runs
    def keys(self) -> set[str]:
        """The keys of every stored run."""
        return {r[0] for r in self.conn.execute("SELECT key FROM runs")}

    def failed_keys(self) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT key FROM runs WHERE error IS NOT NULL")}

    def delete(self, keys: Iterable[str]) -> int:
        """Remove runs (and their logs), e.g. failed runs before they are tried again."""
        n = 0
        with self.transaction() as c:
            for k in keys:
                c.execute("DELETE FROM logs WHERE key = ?", (k,))
                n += c.execute("DELETE FROM runs WHERE key = ?", (k,)).rowcount
        return n

    def add(self, results: Sequence[Any], campaign_id: int | None = None) -> int:
        """Store finished runs (RunResults) in one transaction; a key already stored is
        left as it is. Returns how many rows were added."""
        placeholders = ", ".join("?" for _ in COLUMN_NAMES)
        sql = (
            f"INSERT INTO runs ({', '.join(COLUMN_NAMES)}) VALUES ({placeholders}) "
            "ON CONFLICT(key) DO NOTHING"
        )
        added = 0
        with self.transaction() as c:
            for res in results:
                row = dict(res.row)
                if campaign_id is not None:
                    row["campaign_id"] = campaign_id
                values = [_sql_value(row.get(n)) for n in COLUMN_NAMES]
                if c.execute(sql, values).rowcount == 1:
                    added += 1
                    if res.log_blob is not None:
                        c.execute(
                            "INSERT OR REPLACE INTO logs (key, encoding, log) VALUES (?, ?, ?)",
                            (row["key"], "json+zlib", res.log_blob),
                        )
        return added

    def _run_columns(self) -> set[str]:
        return {str(r[1]) for r in self.conn.execute("PRAGMA table_info(runs)")}

    def rows(self, campaigns: Sequence[str] = ()) -> list[dict[str, Any]]:
        """Every stored run as a dict (booleans as bool, overrides parsed); a column that a
        store written before it existed lacks reads None."""
        have = self._run_columns()
        sql = (
            "SELECT "
            + ", ".join(n if n in have else f"NULL AS {n}" for n in COLUMN_NAMES)
            + " FROM runs"
        )
        args: list[Any] = []
        if campaigns:
            sql += f" WHERE campaign IN ({', '.join('?' for _ in campaigns)})"
            args = list(campaigns)
        sql += " ORDER BY campaign, mission, overrides, replan DESC, seed, repeat"
        return [_py_row(r) for r in self.conn.execute(sql, args)]

    def log(self, key: str) -> dict[str, Any] | None:
        """The stored run log of `key` (the JSON of `auvplan run --json`), or None."""
        from auvplan.campaign.runs import decode_log

        r = self.conn.execute("SELECT encoding, log FROM logs WHERE key = ?", (key,)).fetchone()
        if r is None:
            return None
        if r[0] != "json+zlib":
            raise CampaignError(f"'{self.path}': log of {key} has an unknown encoding {r[0]!r}")
        return decode_log(r[1])

    def count(self) -> int:
        return int(self.conn.execute("SELECT count(*) FROM runs").fetchone()[0])

    def integrity(self) -> str:
        return str(self.conn.execute("PRAGMA integrity_check").fetchone()[0])


def _sql_value(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, dict | list):
        return json.dumps(v, sort_keys=True)
    return v


def _py_row(r: Mapping[str, Any]) -> dict[str, Any]:
    row = dict(r)
    for name in _BOOL_COLUMNS:
        if row.get(name) is not None:
            row[name] = bool(row[name])
    row["overrides"] = json.loads(row["overrides"]) if row.get("overrides") else {}
    row["latencies_s"] = json.loads(row["latencies_s"]) if row.get("latencies_s") else []
    return row


def open_store(path: str | Path, write: bool = False) -> Store:
    return Store(path, write=write)
