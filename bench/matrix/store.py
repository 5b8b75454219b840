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
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.crosscheck import check_group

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
    "instance_spec", "weights", "trips", "trace", "normalisation", "checker", "cross_check", "extra", "packages",
)
#: statuses ``--rerun failed`` runs again
FAILED_STATUSES = ("error", "crashed", "killed", "memory", "mismatch")

_SCHEMA = f"""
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
    cells_planned INTEGER, cells_run INTEGER, wall_time_s REAL
);
CREATE TABLE IF NOT EXISTS normalisations (
    instance_hash TEXT, code_revision TEXT, data TEXT, PRIMARY KEY (instance_hash, code_revision)
);
CREATE TABLE IF NOT EXISTS instance_sets (
    config_name TEXT, set_name TEXT, instance_hash TEXT, instance_name TEXT, spec TEXT,
    PRIMARY KEY (config_name, set_name, instance_hash)
);
"""


def now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _encode(column: str, value: Any) -> Any:
    if column in JSON_COLUMNS and value is not None:
        return json.dumps(value, default=float, sort_keys=True)
    if isinstance(value, bool):
        return int(value)
    return value


class Store:
    """The one writer of a results file (readers may open it concurrently)."""

    def __init__(self, path: str | Path, rtol: float = 1e-6) -> None:
        self.path = str(path)
        self.rtol = rtol
        try:
            self.db = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
            self.db.row_factory = sqlite3.Row
            mode = self.db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.execute("PRAGMA busy_timeout=60000")
            self.db.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise UserError(f"cannot open results store {self.path!r}: {exc}") from None
        if str(mode).lower() != "wal":
            raise UserError(f"results store {self.path!r} cannot use WAL mode (journal mode {mode})")
        self._migrate()

    def _migrate(self) -> None:
        row = self.db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is None:
            self.db.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        elif int(row[0]) > SCHEMA_VERSION:
            raise UserError(f"results store {self.path!r} has schema {row[0]}, newer than this uavbench's")
        have = {r[1] for r in self.db.execute("PRAGMA table_info(cells)")}
        for column, sql_type in CELL_COLUMNS.items():
            if column not in have:
                self.db.execute(f'ALTER TABLE cells ADD COLUMN "{column}" {sql_type.replace(" PRIMARY KEY", "")}')

    def close(self) -> None:
        self.db.close()

    # ------------------------------------------------------------------ reads

    def stored_statuses(self, keys: list[str]) -> dict[str, str]:
        out: dict[str, str] = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i: i + 500]
            q = f"SELECT cell_key, status FROM cells WHERE cell_key IN ({','.join('?' * len(chunk))})"
            out.update({r[0]: r[1] for r in self.db.execute(q, chunk)})
        return out

    def cells(self, where: str = "", params: tuple[Any, ...] = ()) -> list[dict[str, Any]]:
        rows = self.db.execute(f"SELECT * FROM cells {where}", params).fetchall()
        out = []
        for r in rows:
            d = dict(r)
            for c in JSON_COLUMNS:
                if d.get(c) is not None:
                    d[c] = json.loads(d[c])
            out.append(d)
        return out

    def disagreements(self, code_revision: str | None = None) -> list[dict[str, Any]]:
        if code_revision is None:
            rows = self.db.execute("SELECT * FROM disagreements ORDER BY id").fetchall()
        else:
            rows = self.db.execute(
                "SELECT * FROM disagreements WHERE code_revision = ? ORDER BY id", (code_revision,)
            ).fetchall()
        return [dict(r) for r in rows]

    def normalisation(self, instance_hash: str, code_revision: str) -> dict[str, Any] | None:
        row = self.db.execute(
            "SELECT data FROM normalisations WHERE instance_hash = ? AND code_revision = ?",
            (instance_hash, code_revision),
        ).fetchone()
        return None if row is None else json.loads(row[0])

    # ------------------------------------------------------------------ writes

    def put_normalisation(self, instance_hash: str, code_revision: str, data: dict[str, Any]) -> None:
        self.db.execute(
            "INSERT OR REPLACE INTO normalisations VALUES (?, ?, ?)",
            (instance_hash, code_revision, json.dumps(data, sort_keys=True)),
        )

    def put_instance_sets(self, rows: list[tuple[str, str, str, str, dict[str, Any]]]) -> None:
        self.db.execute("BEGIN IMMEDIATE")
        try:
            self.db.executemany(
                "INSERT OR REPLACE INTO instance_sets VALUES (?, ?, ?, ?, ?)",
                [(c, s, h, n, json.dumps(spec, sort_keys=True)) for c, s, h, n, spec in rows],
            )
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise

    def begin_run(self, run: dict[str, Any]) -> None:
        cols = list(run)
        self.db.execute(
            f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})",
            [json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v for v in run.values()],
        )

    def end_run(self, run_id: str, **fields: Any) -> None:
        sets = ", ".join(f"{k} = ?" for k in fields)
        self.db.execute(f"UPDATE runs SET {sets} WHERE run_id = ?", [*fields.values(), run_id])

    def put_cell(self, row: dict[str, Any], replace: bool = False) -> bool:
        """Store one cell and re-check its group, in one transaction. Returns False when the cell was
        already stored and ``replace`` is off (another run got there first)."""
        cols = [c for c in CELL_COLUMNS if c in row]
        values = [_encode(c, row[c]) for c in cols]
        quoted = ", ".join(f'"{c}"' for c in cols)
        marks = ", ".join("?" * len(cols))
        if replace:
            updates = ", ".join(f'"{c}" = excluded."{c}"' for c in cols if c != "cell_key")
            sql = f"INSERT INTO cells ({quoted}) VALUES ({marks}) ON CONFLICT(cell_key) DO UPDATE SET {updates}"
        else:
            sql = f"INSERT INTO cells ({quoted}) VALUES ({marks}) ON CONFLICT(cell_key) DO NOTHING"
        self.db.execute("BEGIN IMMEDIATE")
        try:
            changed = self.db.execute(sql, values).rowcount > 0
            if changed and row.get("group_key"):
                self._check_group(row["group_key"], row["code_revision"])
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        return changed

    def _check_group(self, group: str, revision: str) -> None:
        rows = [dict(r) for r in self.db.execute(
            "SELECT cell_key, run_status, status, cross_check, optimised_cost, optimised_bound, formulation, "
            "solver, repeat FROM cells WHERE group_key = ? AND code_revision = ?",
            (group, revision),
        )]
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
