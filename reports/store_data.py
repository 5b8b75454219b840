"""Read a results store of the benchmark matrix, read-only, into pandas frames.

The store is the SQLite file that ``uavbench run`` writes (see :mod:`uavbench.matrix.store`). It is
opened read-only, so a report can be made while a run is still writing into it. JSON columns are
decoded into Python objects. Whether the store is empty, partial (a run that did not complete, or
fewer cells than its run planned) or complete is judged by :func:`completeness`.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from uavbench.errors import UserError
from uavbench.matrix import ownership
from uavbench.matrix.store import (
    CELL_COLUMNS,
    JSON_COLUMNS,
    describe_error,
    mark_dead_runs_if_writable,
    open_for_reading,
)
from uavbench.status import FAILURES, in_order

TABLES = ("cells", "disagreements", "runs", "normalisations", "instance_sets")
RUN_JSON_COLUMNS = ("argv", "machine", "packages")
#: statuses of a failed cell, counted and listed by the reports: the same definition that ``--rerun failed``
#: uses (:data:`~uavbench.status.FAILURES`)
FAILURE_STATUSES = in_order(FAILURES)


@dataclass
class StoreData:
    path: str
    cells: pd.DataFrame
    disagreements: pd.DataFrame
    runs: pd.DataFrame
    normalisations: pd.DataFrame
    instance_sets: pd.DataFrame
    missing_tables: list[str] = field(default_factory=list)
    #: cells of other code revisions than the one reported on (left out of ``cells``)
    other_revisions: dict[str, int] = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return bool(self.cells.empty)


@dataclass
class Completeness:
    state: str  # "empty", "partial" or "complete"
    lines: list[str]


def _decode(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            return value
    return value


def read_store(path: str | Path, revision: str | None = None) -> StoreData:
    """All tables of the store. ``cells`` holds one code revision: ``revision`` if given, else the
    revision of the latest run (or, without runs, the one with most cells); the others are counted
    in ``other_revisions``."""
    p = Path(path)
    mark_dead_runs_if_writable(p)  # a run whose runner is gone is interrupted, not running
    db = open_for_reading(p)  # one line for a missing, foreign, locked or corrupt file
    try:
        names = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        frames: dict[str, pd.DataFrame] = {}
        for table in TABLES:
            if table in names:
                frames[table] = pd.read_sql_query(f"SELECT * FROM {table}", db)
            else:
                frames[table] = pd.DataFrame()
    except (sqlite3.Error, pd.errors.DatabaseError) as exc:
        raise UserError(describe_error(str(p), exc)) from None
    finally:
        db.close()
    cells = frames["cells"]
    for column in CELL_COLUMNS:
        if column not in cells.columns:
            cells[column] = None
    for column in JSON_COLUMNS:
        cells[column] = cells[column].map(_decode).astype(object)
    runs = frames["runs"]
    for column in RUN_JSON_COLUMNS:
        if column in runs.columns:
            runs[column] = runs[column].map(_decode).astype(object)
    if not runs.empty and "state" in runs.columns:  # a store that could not be written: judge here
        dead = set(ownership.dead_runs(runs.to_dict("records")))
        runs.loc[runs["run_id"].isin(dead), "state"] = "interrupted"
    chosen = revision or _default_revision(cells, runs)
    others: dict[str, int] = {}
    if chosen is not None and not cells.empty:
        counts = cells["code_revision"].fillna("?").value_counts()
        others = {str(k): int(v) for k, v in counts.items() if k != chosen}
        if revision is not None and chosen not in counts.index:
            raise UserError(
                f"the store holds no cells of revision {revision!r} (it has: {', '.join(map(str, counts.index))})"
            )
        cells = cells[cells["code_revision"] == chosen].reset_index(drop=True)
    return StoreData(
        path=str(p),
        cells=cells,
        disagreements=frames["disagreements"],
        runs=runs,
        normalisations=frames["normalisations"],
        instance_sets=frames["instance_sets"],
        missing_tables=[t for t in TABLES if t not in names],
        other_revisions=others,
    )


def _default_revision(cells: pd.DataFrame, runs: pd.DataFrame) -> str | None:
    if cells.empty:
        return None
    present = set(cells["code_revision"].dropna())
    if not runs.empty and "code_revision" in runs.columns and "started_at" in runs.columns:
        ordered = runs.sort_values("started_at", na_position="first")
        for rev in reversed(list(ordered["code_revision"])):
            if rev in present:
                return str(rev)
    counts = cells["code_revision"].value_counts()
    return str(counts.index[0]) if len(counts) else None


def completeness(data: StoreData) -> Completeness:
    """Plain sentences on what the store holds: empty, partial or complete."""
    lines: list[str] = []
    if data.missing_tables:
        lines.append(
            f"The store lacks the table(s) {', '.join(data.missing_tables)}; what they would show is left out."
        )
    if data.empty:
        if data.other_revisions:
            lines.insert(0, "The store holds no cells of the chosen code revision.")
        else:
            lines.insert(0, "The store holds no cells: no matrix has stored a result in it yet.")
        return Completeness("empty", lines)
    partial = False
    runs = data.runs
    if runs.empty:
        lines.append("The store records no run, so whether its matrix is complete cannot be told.")
        partial = True
    else:
        revision = data.cells["code_revision"].iloc[0]
        for _, run in runs.iterrows():
            state = run.get("state")
            name = run.get("config_name")
            if state != "complete":
                judged = not pd.isna(run.get("heartbeat_at", None))
                how = {
                    "running": "still running" if judged else "still running, or stopped without a word (killed)",
                    "interrupted": "interrupted",
                    "failed": "failed",
                }.get(str(state), str(state))
                line = (
                    f"Run {run.get('run_id')} of matrix {name!r} is {how}: {_int(run.get('cells_run'))} cell(s) "
                    f"stored by it of {_int(run.get('cells_planned'))} planned"
                )
                if state != "running" and _completed_later(runs, run):
                    lines.append(line + "; another run of the same matrix and code completed it.")
                    continue
                lines.append(line + ".")
                partial = True
        latest = runs[runs["code_revision"] == revision] if "code_revision" in runs.columns else runs
        for name, group in latest.groupby("config_name", dropna=False):
            last = group.sort_values("started_at", na_position="first").iloc[-1]
            planned = _int(last.get("cells_planned"))
            stored = int((data.cells["config_name"] == name).sum())
            if planned is not None and stored < planned:
                lines.append(f"Matrix {name!r} planned {planned} cells; the store holds {stored} of them.")
                partial = True
    if data.other_revisions:
        rest = ", ".join(f"{n} of {rev}" for rev, n in data.other_revisions.items())
        lines.append(
            f"Cells of other code revisions are left out ({rest}); this report covers "
            f"{len(data.cells)} cells of revision {data.cells['code_revision'].iloc[0]}."
        )
    if partial:
        lines.insert(0, "This store is partial: the tables and figures below cover only the cells it holds.")
        return Completeness("partial", lines)
    lines.insert(0, f"The store holds {len(data.cells)} cells; every recorded run completed.")
    return Completeness("complete", lines)


def _completed_later(runs: pd.DataFrame, run: pd.Series) -> bool:
    """Another run of the same matrix (name and text) and code revision completed: every cell it
    planned, which are this run's cells too, is stored (cells are never removed)."""
    if "code_revision" not in runs.columns:
        return False
    same = (runs["config_name"] == run.get("config_name")) & (runs["code_revision"] == run.get("code_revision"))
    if "config_text" in runs.columns:
        same &= runs["config_text"] == run.get("config_text")
    return not runs[same & (runs["state"] == "complete") & (runs["run_id"] != run.get("run_id"))].empty


def _int(value: Any) -> int | None:
    try:
        if value is None or pd.isna(value):
            return None
        return int(value)
    except (TypeError, ValueError):
        return None
