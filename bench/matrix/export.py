"""Export the results store for sharing: CSV (JSON columns as text) or Parquet (through pandas and
pyarrow), one row per stored cell."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.store import CELL_COLUMNS, describe_error, mark_dead_runs_if_writable, open_for_reading

FORMATS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}


def read_cells(db_path: str | Path, config_name: str | None = None) -> Any:
    """The ``cells`` table as a pandas DataFrame (JSON columns left as text)."""
    import pandas as pd

    mark_dead_runs_if_writable(db_path)
    db = open_for_reading(db_path)  # one line for a missing, foreign, locked or corrupt file
    try:
        query = "SELECT * FROM cells"
        params: tuple[Any, ...] = ()
        if config_name is not None:
            query += " WHERE config_name = ?"
            params = (config_name,)
        frame = pd.read_sql_query(query + " ORDER BY finished_at, cell_key", db, params=params)
    except (sqlite3.Error, pd.errors.DatabaseError) as exc:
        raise UserError(describe_error(str(db_path), exc)) from None
    finally:
        db.close()
    return frame[[c for c in CELL_COLUMNS if c in frame.columns]]


def export(db_path: str | Path, out_path: str | Path, config_name: str | None = None) -> int:
    """Write the store's cells to ``out_path`` (format from the suffix); returns the number of rows."""
    fmt = FORMATS.get(Path(out_path).suffix.lower())
    if fmt is None:
        raise UserError(f"cannot tell the export format of {str(out_path)!r}: use .csv or .parquet")
    frame = read_cells(db_path, config_name)
    if fmt == "csv":
        frame.to_csv(out_path, index=False)
    else:
        try:
            frame.to_parquet(out_path, index=False, engine="pyarrow")
        except ImportError as exc:
            raise UserError(f"Parquet export needs pyarrow: {exc}") from None
    return len(frame)


def parse_json_columns(frame: Any) -> Any:
    """Decode the JSON text columns of an exported or read frame back into Python objects."""
    from uavbench.matrix.store import JSON_COLUMNS

    out = frame.copy()
    for c in JSON_COLUMNS:
        if c in out.columns:
            out[c] = out[c].map(lambda v: json.loads(v) if isinstance(v, str) else v)
    return out
