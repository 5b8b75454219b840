"""Fronts in the results store: one row per front cell, one row per point with the time it was found.

Two tables beside the store's own (created if missing, so opening an older store migrates it, and
opening it twice changes nothing):

* ``fronts``: keyed by ``front_key`` (a hash of the code revision, instance and front parameters):
  instance, method, route, solver, time limit, status, ``complete``, time, ``hv_gap``, the
  ``lower_bound_set`` vertices (JSON) and ``extra`` (JSON: the proof of an exact front, ...).
* ``front_points``: (``front_key``, ``idx``) -> energy_j, avg_aoi_s, aoi_sum_s, ``found_s`` (seconds
  from the method's start), trips (JSON).

A front and its points are written in one transaction, so a killed runner leaves whole fronts only.
The functions take an open :class:`uavbench.matrix.store.Store` or a plain sqlite3 connection.
"""

from __future__ import annotations

import json
import sqlite3
from typing import Any

FRONT_COLUMNS: dict[str, str] = {
    "front_key": "TEXT PRIMARY KEY",
    "run_id": "TEXT",
    "config_name": "TEXT",
    "code_revision": "TEXT",
    "instance_set": "TEXT",
    "instance_name": "TEXT",
    "instance_hash": "TEXT",
    "num_sensors": "INTEGER",
    "method": "TEXT",
    "route": "TEXT",
    "solver": "TEXT",
    "time_limit_s": "REAL",
    "threads": "INTEGER",
    "status": "TEXT",
    "complete": "INTEGER",
    "time_s": "REAL",
    "points": "INTEGER",
    "hv_gap": "REAL",
    "lower_bound_set": "TEXT",
    "message": "TEXT",
    "extra": "TEXT",
    "finished_at": "TEXT",
}
_JSON = ("lower_bound_set", "extra")

FRONT_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS fronts ({", ".join(f'"{c}" {t}' for c, t in FRONT_COLUMNS.items())});
CREATE TABLE IF NOT EXISTS front_points (
    front_key TEXT, idx INTEGER, energy_j REAL, avg_aoi_s REAL, aoi_sum_s REAL, found_s REAL, trips TEXT,
    PRIMARY KEY (front_key, idx)
);
"""


def _db(store: Any) -> sqlite3.Connection:
    return store.db if hasattr(store, "db") else store


def ensure_tables(store: Any) -> None:
    """Create the front tables (idempotent), and add any column a newer uavbench knows."""
    db = _db(store)
    db.executescript(FRONT_SCHEMA)
    have = {r[1] for r in db.execute("PRAGMA table_info(fronts)")}
    for column, sql_type in FRONT_COLUMNS.items():
        if column not in have:
            db.execute(f'ALTER TABLE fronts ADD COLUMN "{column}" {sql_type.replace(" PRIMARY KEY", "")}')


def has_fronts(db: sqlite3.Connection) -> bool:
    names = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    return "fronts" in names and "front_points" in names


def stored_keys(store: Any) -> dict[str, str]:
    db = _db(store)
    if not has_fronts(db):
        return {}
    return {r[0]: r[1] for r in db.execute("SELECT front_key, status FROM fronts")}


def put_front(store: Any, row: dict[str, Any], points: list[dict[str, Any]], replace: bool = False) -> bool:
    """Store one front cell and its points in one transaction; False if it was stored already
    (and ``replace`` is off)."""
    db = _db(store)
    ensure_tables(db)
    cols = [c for c in FRONT_COLUMNS if c in row]
    values = [
        json.dumps(row[c], default=float)
        if c in _JSON and row[c] is not None
        else int(row[c])
        if isinstance(row[c], bool)
        else row[c]
        for c in cols
    ]
    quoted = ", ".join(f'"{c}"' for c in cols)
    db.execute("BEGIN IMMEDIATE")
    try:
        exists = db.execute("SELECT 1 FROM fronts WHERE front_key = ?", (row["front_key"],)).fetchone()
        if exists and not replace:
            db.execute("ROLLBACK")
            return False
        db.execute("DELETE FROM fronts WHERE front_key = ?", (row["front_key"],))
        db.execute("DELETE FROM front_points WHERE front_key = ?", (row["front_key"],))
        db.execute(f"INSERT INTO fronts ({quoted}) VALUES ({', '.join('?' * len(cols))})", values)
        db.executemany(
            "INSERT INTO front_points VALUES (?, ?, ?, ?, ?, ?, ?)",
            [
                (
                    row["front_key"],
                    i,
                    p["energy_j"],
                    p["avg_aoi_s"],
                    p.get("aoi_sum_s"),
                    p.get("found_s"),
                    json.dumps(p.get("trips")),
                )
                for i, p in enumerate(points)
            ],
        )
        db.execute("COMMIT")
    except BaseException:
        db.execute("ROLLBACK")
        raise
    return True


def load_fronts(store: Any) -> list[dict[str, Any]]:
    """Every stored front with its points (``points``: dicts sorted by energy), JSON decoded."""
    db = _db(store)
    if not has_fronts(db):
        return []
    db_rows = db.execute("SELECT * FROM fronts ORDER BY instance_name, method, route").fetchall()
    names = [d[0] for d in db.execute("SELECT * FROM fronts LIMIT 0").description]
    out = []
    for r in db_rows:
        d = dict(zip(names, r, strict=True))
        for c in _JSON:
            if d.get(c) is not None:
                d[c] = json.loads(d[c])
        d["complete"] = bool(d.get("complete"))
        pts = db.execute(
            "SELECT energy_j, avg_aoi_s, aoi_sum_s, found_s, trips FROM front_points WHERE front_key = ? "
            "ORDER BY energy_j, avg_aoi_s",
            (d["front_key"],),
        ).fetchall()
        d["points"] = [
            {"energy_j": e, "avg_aoi_s": a, "aoi_sum_s": s, "found_s": f, "trips": json.loads(t) if t else None}
            for e, a, s, f, t in pts
        ]
        out.append(d)
    return out
