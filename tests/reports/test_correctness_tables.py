"""Correctness tables on hand-made cells: statuses, mismatches, disagreements, failures."""

from __future__ import annotations

import pandas as pd

from tests.reports.hand_cells import cell, frame, timing_cells
from uavbench.reports.correctness_tables import disagreement_table, failure_table, mismatch_table, status_table


def test_correctness_lists_every_mismatch_and_disagreement() -> None:
    cells = frame(
        [
            cell(
                "a",
                "flow",
                "highs",
                "P1",
                "mismatch",
                1.0,
                run_status="optimal",
                message="claims optimal 12",
                cross_check={"disagreements": ["flow/highs claims optimal 12, but dp found 10"]},
                checker={"agrees": True},
            ),
            cell("b", "dp", "none", "P1", "optimal", 1.0),
            cell("c", "flow", "cbc", "P1", "crashed", 1.0, message="the worker died (SIGSEGV)\nmore"),
        ]
    )
    mism = mismatch_table(cells)
    assert len(mism) == 1 and mism["route"].iloc[0] == "flow/highs" and "dp found 10" in mism["cross_check"].iloc[0]
    dis = pd.DataFrame(
        [
            {
                "group_key": "P1",
                "code_revision": "r1",
                "cell_key": "a",
                "other_cell_key": "b",
                "kind": "worse_than_other",
                "value": 12.0,
                "other_value": 10.0,
                "detail": "...",
            }
        ]
    )
    table = disagreement_table(dis, cells)
    assert table[["at_fault", "contradicted_by", "kind"]].values.tolist() == [["flow/highs", "dp", "worse_than_other"]]
    fail = failure_table(cells, ["crashed"])
    assert fail["message"].tolist() == ["the worker died (SIGSEGV)"]


def test_status_table_counts_per_class() -> None:
    table = status_table(timing_cells()).set_index("class")
    assert table.loc["multi-return", "cells"] == 6
    assert table.loc["multi-return", "optimal"] == 3 and table.loc["multi-return", "not_applicable"] == 2
