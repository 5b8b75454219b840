"""The results store: one SQLite file in WAL mode, one row per cell, written as the cell finishes.

Durability: every cell is written in its own transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``, with
``synchronous=FULL``), so a runner killed at any moment, by SIGKILL too, leaves every committed cell
intact and none half-written; SQLite rolls an unfinished transaction back on the next open.
``cell_key`` is the primary key, so no cell is ever stored twice, whichever runs write it.

Tables:

* ``cells``: one row per cell, keyed by ``cell_key`` (a hash of the code revision, the instance's
  content hash and every solve parameter). ``run_status`` is what the cell reported, ``status`` what it
  counts as after the cross-route check (``mismatch`` when another route contradicts it). JSON columns:
  ``instance_spec``, ``weights``, ``trips``, ``trace`` (iteration traces), ``normalisation``,
  ``checker``, ``cross_check``, ``extra``, ``packages``.
* ``disagreements``: each cross-route contradiction, the cell at fault and the cell contradicting it.
* ``runs``: each invocation of the runner, its config text, executor and outcome.
* ``normalisations``: the lexicographic extremes of each instance, per code revision.
* ``instance_sets``: which instances (hash, name, how made) belong to which set of which config.
* ``leases``: which run has claimed which cell, until when (see :mod:`uavbench.matrix.ownership`).

Faults of the store itself (disk full, locked by another process, read-only, corrupt, another
program's SQLite file) end the command with one line naming the fault (a :class:`UserError`); every
cell committed before stays stored. A file that holds tables but no uavbench ``meta`` table is another
program's and is never written to.
"""

from __future__ import annotations

import functools
import json
import os
import sqlite3
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from uavbench.errors import UserError
from uavbench.matrix import ownership
from uavbench.matrix.crosscheck import check_group
from uavbench.status import FAILURES, in_order

F = TypeVar("F", bound=Callable[..., Any])

SCHEMA_VERSION = 1

#: column name -> SQL type; the order is the table's
CELL_COLUMNS: dict[str, str] = {
    "cell_key": "TEXT PRIMARY KEY",
    "run_id": "TEXT",
    "config_name": "TEXT",
    "code_revision": "TEXT",
    "git_revision": "TEXT",
    "kind": "TEXT",
    "instance_set": "TEXT",
    "instance_name": "TEXT",
    "instance_hash": "TEXT",
    "instance_spec": "TEXT",
    "num_sensors": "INTEGER",
    "formulation": "TEXT",
    "formulation_kind": "TEXT",
    "mode": "TEXT",
    "energy_only": "INTEGER",
    "solver": "TEXT",
    "solver_version": "TEXT",
    "lam": "REAL",
    "weight_a": "REAL",
    "weight_b": "REAL",
    "weights": "TEXT",
    "repeat": "INTEGER",
    "time_limit_s": "REAL",
    "grace_s": "REAL",
    "memory_mb": "INTEGER",
    "threads": "INTEGER",
    "status": "TEXT",
    "run_status": "TEXT",
    "message": "TEXT",
    "objective": "REAL",
    "bound": "REAL",
    "gap": "REAL",
    "energy_j": "REAL",
    "avg_aoi_s": "REAL",
    "aoi_sum_s": "REAL",
    "optimised_cost": "REAL",
    "optimised_bound": "REAL",
    "nodes": "INTEGER",
    "build_time_s": "REAL",
    "solve_time_s": "REAL",
    "wall_time_s": "REAL",
    "overhead_s": "REAL",
    "peak_rss_mb": "REAL",
    "exit_code": "INTEGER",
    "signal": "INTEGER",
    "trips": "TEXT",
    "trace": "TEXT",
    "normalisation": "TEXT",
    "checker": "TEXT",
    "cross_check": "TEXT",
    "extra": "TEXT",
    "log_tail": "TEXT",
    "packages": "TEXT",
    "python": "TEXT",
    "platform": "TEXT",
    "cpu_model": "TEXT",
    "cpu_count": "INTEGER",
    "usable_cores": "INTEGER",
    "hostname": "TEXT",
    "executor": "TEXT",
    "worker_code_revision": "TEXT",
    "group_key": "TEXT",
    "started_at": "TEXT",
    "finished_at": "TEXT",
}
JSON_COLUMNS = (
    "instance_spec",
    "weights",
    "trips",
    "trace",
    "normalisation",
    "checker",
    "cross_check",
    "extra",
    "packages",
)
#: statuses ``--rerun failed`` runs again: the one definition of a failed cell, which reports count too
FAILED_STATUSES = in_order(FAILURES)

_SCHEMA = (
    f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS cells ({", ".join(f'"{c}" {t}' for c, t in CELL_COLUMNS.items())});
CREATE INDEX IF NOT EXISTS cells_group ON cells (group_key, code_revision);
CREATE INDEX IF NOT EXISTS cells_run ON cells (run_id);
CREATE TABLE IF NOT EXISTS disagreements (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    group_key TEXT, code_revision TEXT, cell_key TEXT, other_cell_key TEXT,
    kind TEXT, value REAL, other_value REAL, detail TEXT
);
CREATE INDEX IF NOT EXISTS disagreements_group ON disagreements (group_key, code_revision);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY, config_name TEXT, config_source TEXT, config_text TEXT,
    started_at TEXT, finished_at TEXT, state TEXT, code_revision TEXT, git_revision TEXT,
    executor TEXT, jobs INTEGER, argv TEXT, machine TEXT, packages TEXT,
    cells_planned INTEGER, cells_run INTEGER, wall_time_s REAL,
    owner_host TEXT, owner_node TEXT, owner_pid INTEGER, owner_started REAL, heartbeat_at REAL
);
CREATE TABLE IF NOT EXISTS normalisations (
    instance_hash TEXT, code_revision TEXT, data TEXT, PRIMARY KEY (instance_hash, code_revision)
);
CREATE TABLE IF NOT EXISTS instance_sets (
    config_name TEXT, set_name TEXT, instance_hash TEXT, instance_name TEXT, spec TEXT,
    PRIMARY KEY (config_name, set_name, instance_hash)
);
"""
    + ownership.LEASES_SCHEMA
    + ";\n"
)


def now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _encode(column: str, value: Any) -> Any:
    if column in JSON_COLUMNS and value is not None:
        return json.dumps(value, default=float, sort_keys=True)
    if isinstance(value, bool):
        return int(value)
    return value


def lock_timeout_s() -> float:
    """How long a command waits for another process's write lock (UAVBENCH_LOCK_TIMEOUT_S, default 60)."""
    try:
        value = float(os.environ.get("UAVBENCH_LOCK_TIMEOUT_S", "60"))
    except ValueError:
        return 60.0
    return value if value >= 0 else 60.0


def describe_error(path: str, exc: BaseException) -> str:
    """One line for a failure of the SQLite file at ``path``."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    low = text.lower()
    where = f"results store {path!r}"
    if "disk is full" in low or "database or disk is full" in low:
        return f"{where}: disk full ({text}); every cell stored before is kept, free space and run again to resume"
    if "locked" in low or "busy" in low:
        return (
            f"{where} is locked by another process (waited {lock_timeout_s():g} s; "
            "UAVBENCH_LOCK_TIMEOUT_S waits longer)"
        )
    if "readonly" in low or "read-only" in low:
        return f"{where} is read-only ({text}): give --db a writable file"
    if "malformed" in low or "not a database" in low or "corrupt" in low:
        return f"{where} is corrupt ({text}): restore it from a copy, or give --db a new file"
    if "unable to open" in low:
        return f"cannot open {where} ({text})"
    if "disk i/o" in low:
        return f"{where}: disk I/O error ({text}); every cell stored before is kept"
    return f"{where}: {text}"


def _guarded(method: F) -> F:
    """Turn SQLite's failures (and undecodable JSON) in a store method into one-line UserErrors."""

    @functools.wraps(method)
    def wrapper(self: Store, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except sqlite3.Error as exc:
            raise UserError(describe_error(self.path, exc)) from None

    return wrapper  # type: ignore[return-value]


def foreign_reason(db: sqlite3.Connection) -> str | None:
    """Why the open SQLite file is not a uavbench results store (None: it is one, or it is empty)."""
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not tables:
        return None
    if "meta" not in tables:
        return f"it holds another program's tables ({', '.join(sorted(tables)[:5])}) and no uavbench 'meta' table"
    row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    if row is None:
        return "its 'meta' table records no uavbench schema version"
    if "cells" in tables:
        cols = {r[1]: r for r in db.execute("PRAGMA table_info(cells)")}
        if "cell_key" not in cols or not cols["cell_key"][5]:
            return "its 'cells' table is not uavbench's (no primary key cell_key)"
    return None


class Store:
    """The one writer of a results file (readers may open it concurrently)."""

    def __init__(self, path: str | Path, rtol: float = 1e-6) -> None:
        self.path = str(path)
        self.rtol = rtol
        if os.path.isdir(self.path):
            raise UserError(f"results store {self.path!r} is a directory")
        if os.path.isfile(self.path) and os.path.getsize(self.path) > 0:
            _check_file(Path(self.path))  # another program's file is left untouched
        try:
            self.db = sqlite3.connect(self.path, timeout=lock_timeout_s(), isolation_level=None)
        except sqlite3.Error as exc:
            raise UserError(describe_error(self.path, exc)) from None
        try:
            self.db.row_factory = sqlite3.Row
            self.db.execute(f"PRAGMA busy_timeout={int(lock_timeout_s() * 1000)}")
            why = foreign_reason(self.db)
            if why is not None:
                raise UserError(
                    f"{self.path!r} is not a uavbench results store: {why}; "
                    "give --db a new file (this one is left untouched)"
                )
            mode = self.db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            self.db.execute("PRAGMA synchronous=FULL")
            if str(mode).lower() != "wal":
                raise UserError(f"results store {self.path!r} cannot use WAL mode (journal mode {mode})")
            # one transaction: a second runner opening the file meanwhile sees no half-made store
            self.db.executescript(
                f"BEGIN IMMEDIATE;\n{_SCHEMA}\nINSERT OR IGNORE INTO meta VALUES "
                f"('schema_version', '{SCHEMA_VERSION}');\nCOMMIT;"
            )
            self._write(self._migrate)
            problem = read_problem(self.db, decode_json=False)  # before hours of work go into it
            if problem is not None:
                raise UserError(f"results store {self.path!r} is corrupt: {problem}")
        except sqlite3.Error as exc:
            self.db.close()
            raise UserError(describe_error(self.path, exc)) from None
        except UserError:
            self.db.close()
            raise

    def _migrate(self) -> None:
        row = self.db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if not str(row[0]).isdigit():
            raise UserError(f"results store {self.path!r} is corrupt: schema version {row[0]!r}")
        elif int(row[0]) > SCHEMA_VERSION:
            raise UserError(f"results store {self.path!r} has schema {row[0]}, newer than this uavbench's")
        for table, columns in (("cells", CELL_COLUMNS), ("runs", ownership.OWNER_COLUMNS)):
            have = {r[1] for r in self.db.execute(f"PRAGMA table_info({table})")}
            for column, sql_type in columns.items():
                if column not in have:
                    self.db.execute(f'ALTER TABLE {table} ADD COLUMN "{column}" {sql_type.replace(" PRIMARY KEY", "")}')

    def _write(self, work: Callable[[], Any]) -> Any:
        """Run ``work`` in one write transaction. A failed COMMIT may already have rolled back
        (SQLITE_FULL does): roll back only what is still open, so the cause is what gets reported."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            out = work()
            self.db.execute("COMMIT")
            return out
        except BaseException:
            if self.db.in_transaction:
                try:
                    self.db.execute("ROLLBACK")
                except sqlite3.Error:
                    pass
            raise

    def close(self) -> None:
        self.db.close()

    # ------------------------------------------------------------------ reads

    @_guarded
    def stored_statuses(self, keys: list[str]) -> dict[str, str]:
        return {k: v[0] for k, v in self.stored(keys).items()}

    @_guarded
    def stored(self, keys: list[str]) -> dict[str, tuple[str, str | None]]:
        """Stored cells among ``keys``: key -> (status, run_id)."""
        out: dict[str, tuple[str, str | None]] = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i : i + 500]
            q = f"SELECT cell_key, status, run_id FROM cells WHERE cell_key IN ({','.join('?' * len(chunk))})"
            out.update({r[0]: (r[1], r[2]) for r in self.db.execute(q, chunk)})
        return out

    @_guarded
    def cells(self, where: str = "", params: tuple[Any, ...] = ()) -> list[dict[str, Any]]:
        rows = self.db.execute(f"SELECT * FROM cells {where}", params).fetchall()
        out = []
        for r in rows:
            d = dict(r)
            for c in JSON_COLUMNS:
                if d.get(c) is not None:
                    try:
                        d[c] = json.loads(d[c])
                    except (TypeError, ValueError):
                        raise UserError(
                            f"results store {self.path!r} is corrupt: cell {d.get('cell_key')!r} "
                            f"holds no valid JSON in column {c!r}"
                        ) from None
            out.append(d)
        return out

    @_guarded
    def disagreements(self, code_revision: str | None = None) -> list[dict[str, Any]]:
        if code_revision is None:
            rows = self.db.execute("SELECT * FROM disagreements ORDER BY id").fetchall()
        else:
            rows = self.db.execute(
                "SELECT * FROM disagreements WHERE code_revision = ? ORDER BY id", (code_revision,)
            ).fetchall()
        return [dict(r) for r in rows]

    @_guarded
    def normalisation(self, instance_hash: str, code_revision: str) -> dict[str, Any] | None:
        row = self.db.execute(
            "SELECT data FROM normalisations WHERE instance_hash = ? AND code_revision = ?",
            (instance_hash, code_revision),
        ).fetchone()
        if row is None:
            return None
        try:
            return dict(json.loads(row[0]))
        except (TypeError, ValueError):
            return None  # computed again (and replaced) rather than trusted

    # ------------------------------------------------------------------ writes

    @_guarded
    def put_normalisation(self, instance_hash: str, code_revision: str, data: dict[str, Any]) -> None:
        self._write(
            lambda: self.db.execute(
                "INSERT OR REPLACE INTO normalisations VALUES (?, ?, ?)",
                (instance_hash, code_revision, json.dumps(data, sort_keys=True)),
            )
        )

    @_guarded
    def put_instance_sets(self, rows: list[tuple[str, str, str, str, dict[str, Any]]]) -> None:
        self._write(
            lambda: self.db.executemany(
                "INSERT OR REPLACE INTO instance_sets VALUES (?, ?, ?, ?, ?)",
                [(c, s, h, n, json.dumps(spec, sort_keys=True)) for c, s, h, n, spec in rows],
            )
        )

    @_guarded
    def begin_run(self, run: dict[str, Any]) -> None:
        cols = list(run)
        self._write(
            lambda: self.db.execute(
                f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})",
                [json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v for v in run.values()],
            )
        )

    @_guarded
    def end_run(self, run_id: str, **fields: Any) -> None:
        """Record how the run ended and free whatever leases it still holds."""
        sets = ", ".join(f"{k} = ?" for k in fields)

        def work() -> None:
            self.db.execute(f"UPDATE runs SET {sets} WHERE run_id = ?", [*fields.values(), run_id])
            self.db.execute("DELETE FROM leases WHERE run_id = ?", (run_id,))

        self._write(work)

    @_guarded
    def mark_dead_runs(self) -> list[str]:
        """Mark the runs whose runner is gone interrupted (see :mod:`uavbench.matrix.ownership`)."""
        return ownership.mark_dead(self.db)

    @_guarded
    def claim(
        self, run_id: str, keys: list[str], expected: dict[str, str | None], limit: int | None = None
    ) -> tuple[list[str], list[str], list[str]]:
        """Lease up to ``limit`` cells for ``run_id``: (claimed, stored meanwhile by another run, leased
        by another live run)."""
        return ownership.claim(self.db, run_id, keys, expected, limit)

    @_guarded
    def put_cell(self, row: dict[str, Any], replace: bool = False) -> bool:
        """Store one cell, release its lease and re-check its group, in one transaction. Returns False
        when the cell was already stored and ``replace`` is off (another run got there first)."""
        cols = [c for c in CELL_COLUMNS if c in row]
        values = [_encode(c, row[c]) for c in cols]
        quoted = ", ".join(f'"{c}"' for c in cols)
        marks = ", ".join("?" * len(cols))
        if replace:
            updates = ", ".join(f'"{c}" = excluded."{c}"' for c in cols if c != "cell_key")
            sql = f"INSERT INTO cells ({quoted}) VALUES ({marks}) ON CONFLICT(cell_key) DO UPDATE SET {updates}"
        else:
            sql = f"INSERT INTO cells ({quoted}) VALUES ({marks}) ON CONFLICT(cell_key) DO NOTHING"

        def work() -> bool:
            changed = self.db.execute(sql, values).rowcount > 0
            self.db.execute("DELETE FROM leases WHERE cell_key = ?", (row["cell_key"],))
            if changed and row.get("group_key"):
                self._check_group(row["group_key"], row["code_revision"])
            return changed

        return bool(self._write(work))

    def _check_group(self, group: str, revision: str) -> None:
        rows = [
            dict(r)
            for r in self.db.execute(
                "SELECT cell_key, run_status, status, cross_check, optimised_cost, optimised_bound, formulation, "
                "solver, repeat FROM cells WHERE group_key = ? AND code_revision = ?",
                (group, revision),
            )
        ]
        verdicts, found = check_group(rows, self.rtol)
        for r in rows:
            v = verdicts[r["cell_key"]]
            encoded = json.dumps(v["cross_check"], sort_keys=True, default=float)
            if v["status"] != r["status"] or encoded != r["cross_check"]:
                self.db.execute(
                    "UPDATE cells SET status = ?, cross_check = ? WHERE cell_key = ?",
                    (v["status"], encoded, r["cell_key"]),
                )
        self.db.execute("DELETE FROM disagreements WHERE group_key = ? AND code_revision = ?", (group, revision))
        self.db.executemany(
            "INSERT INTO disagreements (group_key, code_revision, cell_key, other_cell_key, kind, value, "
            "other_value, detail) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            [(group, revision, d.cell_key, d.other_cell_key, d.kind, d.value, d.other_value, d.detail) for d in found],
        )


# --------------------------------------------------------------------------- readers (report, export)

SQLITE_MAGIC = b"SQLite format 3\x00"
NUMERIC_COLUMNS = tuple(c for c, t in CELL_COLUMNS.items() if t in ("REAL", "INTEGER"))


def _check_file(path: Path) -> None:
    if not path.exists():
        raise UserError(f"results store {str(path)!r} not found")
    if not path.is_file():
        raise UserError(f"results store {str(path)!r} is not a file")
    try:
        with path.open("rb") as fh:
            head = fh.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise UserError(f"cannot read results store {str(path)!r}: {exc.strerror or exc}") from None
    if head != SQLITE_MAGIC:
        raise UserError(f"{str(path)!r} is not an SQLite file, so not a uavbench results store")


def _uri(path: Path, query: str) -> str:
    from urllib.parse import quote

    return f"file:{quote(str(path.resolve()))}?{query}"


def mark_dead_runs_if_writable(path: str | Path) -> list[str]:
    """For ``report`` and ``export``: mark the runs whose runner is gone interrupted, if the store
    can be written at once (a locked, read-only or foreign file is left as it is)."""
    p = Path(path)
    if not (os.access(p, os.W_OK) and os.access(p.parent, os.W_OK)):
        return []
    try:
        db = sqlite3.connect(_uri(p, "mode=rw"), uri=True, timeout=1.0, isolation_level=None)
    except sqlite3.Error:
        return []
    try:
        if foreign_reason(db) is not None:
            return []
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {"runs", "leases", "cells"} <= tables:
            return []
        return ownership.mark_dead(db)
    except sqlite3.Error:
        return []
    finally:
        db.close()


def open_for_reading(path: str | Path) -> sqlite3.Connection:
    """Open a results store read-only, for a report or an export (a run may be writing meanwhile).

    A store on a read-only mount or a read-only file: SQLite needs the WAL's ``-shm`` file, which
    it may not create there, so the file is opened ``immutable`` instead, which is exact as long as
    no ``-wal`` file holds cells (else one line says to copy the store with its ``-wal`` file).
    Checks that it is a uavbench store and not corrupt (``PRAGMA quick_check``, undecodable types);
    every problem is a one-line :class:`UserError`."""
    p = Path(path)
    _check_file(p)
    try:
        db = sqlite3.connect(_uri(p, "mode=ro"), uri=True, timeout=lock_timeout_s())
        db.execute("SELECT count(*) FROM sqlite_master").fetchone()
    except sqlite3.Error as exc:
        if "unable to open" not in str(exc) and "readonly" not in str(exc):  # locked, malformed, ...
            raise UserError(describe_error(str(p), exc)) from None
        wal = Path(str(p) + "-wal")
        if wal.exists() and wal.stat().st_size > 0:
            raise UserError(
                f"cannot read results store {str(p)!r} here ({exc}): its {wal.name} file holds cells "
                "that only a writable copy can read; copy the store with its -wal file elsewhere"
            ) from None
        try:
            db = sqlite3.connect(_uri(p, "immutable=1"), uri=True)
            db.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.Error as exc2:
            raise UserError(describe_error(str(p), exc2)) from None
    try:
        why = foreign_reason(db)
        if why is None and "cells" not in {r[0] for r in db.execute("SELECT name FROM sqlite_master")}:
            why = "it has no 'cells' table"
        if why is not None:
            raise UserError(f"{str(p)!r} is an SQLite file but not a uavbench results store: {why}")
        problem = read_problem(db)
        if problem is not None:
            raise UserError(f"results store {str(p)!r} is corrupt: {problem}")
    except sqlite3.Error as exc:
        db.close()
        raise UserError(describe_error(str(p), exc)) from None
    except UserError:
        db.close()
        raise
    return db


def _has_json_valid(db: sqlite3.Connection) -> bool:
    try:
        db.execute("SELECT json_valid('1')").fetchone()
        return True
    except sqlite3.Error:
        return False


def read_problem(db: sqlite3.Connection, decode_json: bool = True) -> str | None:
    """What makes the store unreadable as a store: damaged pages, text where a number belongs, a JSON
    column that holds no JSON. None if it reads cleanly."""
    check = [r[0] for r in db.execute("PRAGMA quick_check(3)")]
    if check != ["ok"]:
        return f"SQLite's quick_check says: {check[0]}"
    have = {r[1] for r in db.execute("PRAGMA table_info(cells)")}
    numeric = [c for c in NUMERIC_COLUMNS if c in have]
    if numeric:
        where = " OR ".join(f"typeof(\"{c}\") IN ('text', 'blob')" for c in numeric)
        row = db.execute(f"SELECT * FROM cells WHERE {where} LIMIT 1").fetchone()
        if row is not None:
            names = [d[0] for d in db.execute("SELECT * FROM cells LIMIT 0").description]
            values = dict(zip(names, row, strict=True))
            column = next(c for c in numeric if isinstance(values[c], (str, bytes)))
            text = str(values[column])[:40]
            return f"cell {values.get('cell_key')!r} holds {text!r} in the numeric column {column!r}"
    for column in (c for c in JSON_COLUMNS if c in have):
        where = f'"{column}" IS NOT NULL'
        if _has_json_valid(db):  # SQLite checks in C; Python judges only what it rejects (NaN is Python's)
            where += f' AND NOT json_valid("{column}")'
        elif not decode_json:
            continue
        for key, text in db.execute(f'SELECT cell_key, "{column}" FROM cells WHERE {where}'):
            try:
                json.loads(text)
            except (TypeError, ValueError):
                return f"cell {key!r} holds no valid JSON in column {column!r}"
    return None
