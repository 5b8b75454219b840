"""The runs' tables on a hand-made run: what ran where, package versions, the cells' machines."""

from __future__ import annotations

import pandas as pd

from uavbench.reports.run_tables import MACHINE_KEYS, machines_table, packages_table, runs_table

MACHINE = {
    "hostname": "h1",
    "cpu_model": "cpu",
    "cpu_count": 2,
    "usable_cores": 1,
    "python": "3.11",
    "platform": "linux",
}


def test_runs_table_puts_the_machine_beside_the_run() -> None:
    runs = pd.DataFrame(
        [
            {"run_id": "r2", "started_at": 2.0, "state": "complete", "machine": MACHINE, "packages": {"highspy": "1"}},
            {"run_id": "r1", "started_at": 1.0, "state": "interrupted", "machine": None, "packages": {"highspy": None}},
        ]
    )
    table = runs_table(runs)
    assert table.columns.tolist()[-len(MACHINE_KEYS) :] == list(MACHINE_KEYS)
    assert table["run_id"].tolist() == ["r1", "r2"]  # by start time
    assert table.iloc[1][list(MACHINE_KEYS)].tolist() == list(MACHINE.values())
    assert table.iloc[0][list(MACHINE_KEYS)].isna().all()  # no machine recorded
    packages = packages_table(runs).set_index("package")
    assert packages.loc["highspy"].to_dict() == {"r1": "not installed", "r2": "1"}


def test_machines_table_counts_the_cells_of_each_machine() -> None:
    cells = pd.DataFrame([{**MACHINE, "executor": "local"}] * 3 + [{**MACHINE, "hostname": "h2", "executor": "dask"}])
    table = machines_table(cells).set_index("hostname")
    assert table.loc["h1", "cells"] == 3 and table.loc["h2", "cells"] == 1
    assert table.loc["h2", "cpu_count"] == "2"  # as text: the machines as the workers reported them
