"""The runs: what ran where and how it ended, package versions per run, and the cells' machines."""

from __future__ import annotations

from typing import Any

import pandas as pd

#: what each run and each cell records of its machine
MACHINE_KEYS = ("hostname", "cpu_model", "cpu_count", "usable_cores", "python", "platform")


def runs_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Each run of the runner: what ran, where, and how it ended."""
    rows = []
    for _, r in runs.sort_values("started_at").iterrows() if not runs.empty else []:
        machine = r.get("machine") if isinstance(r.get("machine"), dict) else {}
        rows.append(
            {
                "run_id": r.get("run_id"),
                "config": r.get("config_name"),
                "source": r.get("config_source"),
                "state": r.get("state"),
                "started_at": r.get("started_at"),
                "finished_at": r.get("finished_at"),
                "cells_planned": r.get("cells_planned"),
                "cells_run": r.get("cells_run"),
                "wall_time_s": r.get("wall_time_s"),
                "executor": r.get("executor"),
                "code_revision": r.get("code_revision"),
                "git_revision": r.get("git_revision"),
                **{key: machine.get(key) for key in MACHINE_KEYS},
            }
        )
    columns = [
        "run_id",
        "config",
        "source",
        "state",
        "started_at",
        "finished_at",
        "cells_planned",
        "cells_run",
        "wall_time_s",
        "executor",
        "code_revision",
        "git_revision",
        *MACHINE_KEYS,
    ]
    return pd.DataFrame(rows, columns=columns)


def packages_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Package versions, one column per run (the runner's own environment)."""
    table: dict[str, dict[str, Any]] = {}
    for _, r in runs.sort_values("started_at").iterrows() if not runs.empty else []:
        packages = r.get("packages") if isinstance(r.get("packages"), dict) else {}
        table[str(r.get("run_id"))] = {k: (v if v is not None else "not installed") for k, v in packages.items()}
    if not table:
        return pd.DataFrame(columns=["package"])
    out = pd.DataFrame(table)
    out.index.name = "package"
    return out.reset_index()


def machines_table(cells: pd.DataFrame) -> pd.DataFrame:
    """The machines the cells ran on (each worker reports its own), with the number of cells."""
    keys = [*MACHINE_KEYS, "executor"]
    if cells.empty:
        return pd.DataFrame(columns=[*keys, "cells"])
    part = cells[keys].astype(str)
    return part.value_counts().rename("cells").reset_index()
