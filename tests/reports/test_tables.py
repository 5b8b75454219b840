"""tables.py gathers every table of the report under one import: each name is its home module's."""

from __future__ import annotations

from uavbench.reports import (
    correctness_tables,
    gap_tables,
    refinement_tables,
    route_problems,
    run_tables,
    tables,
    timing_tables,
)


def test_every_table_name_is_importable_from_tables() -> None:
    homes = (route_problems, timing_tables, correctness_tables, gap_tables, refinement_tables, run_tables)
    for name in tables.__all__:
        owners = [m for m in homes if name in vars(m)]
        assert owners, name
        assert getattr(tables, name) is getattr(owners[0], name), name
    assert {"timing_table", "gap_cells", "runs_table", "refinement_table", "mismatch_table"} <= set(tables.__all__)
