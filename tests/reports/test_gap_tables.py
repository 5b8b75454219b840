"""Gaps, best bounds and Benders bounds on hand-made cells."""

from __future__ import annotations

import pytest

from tests.reports.hand_cells import cell, frame
from uavbench.reports.gap_tables import benders_iterations, benders_table, best_bound_table, gap_cells, gap_summary
from uavbench.reports.route_problems import solve_cells


def test_best_bound_against_best_known() -> None:
    cells = frame(
        [
            cell("a", "flow", "highs", "P1", "optimal", 1.0, optimised_cost=10.0, optimised_bound=10.0),
            cell("b", "flow", "cbc", "P1", "time_limit", 100.0, optimised_cost=12.0, optimised_bound=8.0),
            cell("c", "star", "none", "P1", "feasible", 0.1, optimised_cost=11.0, optimised_bound=None),
            cell("d", "flow", "cpsat", "P2", "time_limit", 100.0, optimised_cost=20.0, optimised_bound=15.0),
        ]
    )
    table = best_bound_table(solve_cells(cells)).set_index("problem")
    p1 = table.loc["P1 λ=0.5"]
    assert p1["best_known"] == 10.0 and p1["best_bound"] == 10.0 and p1["closed"]
    assert p1["best_known_by"] == "flow/highs" and p1["best_bound_by"] == "flow/highs"
    p2 = table.loc["P2 λ=0.5"]
    assert p2["gap"] == pytest.approx((20.0 - 15.0) / 20.0) and not p2["closed"]
    assert p2["routes_ran"] == 1 and p2["routes_solved"] == 0


def test_gap_summary_counts_open_gaps() -> None:
    cells = frame(
        [
            cell("a", "flow", "highs", "P1", "optimal", 1.0, gap=0.0),
            cell("b", "flow", "highs", "P2", "time_limit", 100.0, gap=0.25),
            cell("c", "flow", "highs", "P3", "time_limit", 100.0, gap=None),
            cell("d", "flow", "highs", "P4", "optimal", 1.0, gap=1e-9, extra={"root_gap": 0.5}),
        ]
    )
    summary = gap_summary(solve_cells(cells)).iloc[0]
    assert summary["cells"] == 4 and summary["with_gap"] == 3 and summary["open"] == 1
    assert summary["max_gap"] == 0.25
    assert summary["with_root_gap"] == 1 and summary["median_root_gap"] == 0.5


def test_benders_iterations_from_the_trace() -> None:
    trace = [
        {"iteration": 1, "lower_bound": 1.0, "upper_bound": None, "best_upper_bound": None},
        {"iteration": 2, "lower_bound": 1.5, "upper_bound": 3.0, "best_upper_bound": 3.0},
        {"iteration": 3, "lower_bound": 2.0, "upper_bound": 2.5, "best_upper_bound": 2.5},
    ]
    cells = frame(
        [
            cell("a", "benders", "highs", "P1", "optimal", 1.0, trace=trace),
            cell("b", "flow", "highs", "P1", "optimal", 1.0, trace=246),  # a MILP's iteration count, not bounds
        ]
    )
    sc = solve_cells(cells)
    iters = benders_iterations(sc)
    assert iters["iteration"].tolist() == [1, 2, 3] and set(iters["route"]) == {"benders/highs"}
    row = benders_table(iters, sc).iloc[0]
    assert row["iterations"] == 3 and row["first_lower_bound"] == 1.0 and row["last_lower_bound"] == 2.0
    assert row["last_best_upper_bound"] == 2.5 and row["gap"] == pytest.approx(0.5 / 2.5)


def test_gap_cells_name_the_problem_and_leave_out_cells_that_never_ran() -> None:
    cells = frame(
        [
            cell("b", "flow", "highs", "P2", "time_limit", 100.0, gap=0.25, extra={"root_gap": 0.5}),
            cell("a", "flow", "highs", "P1", "optimal", 1.0, gap=0.0),
            cell("c", "flow", "cbc", "P1", "optimal", 2.0, gap=0.0),
            cell("d", "flow", "osqp", "P1", "not_applicable", 0.0),
        ]
    )
    table = gap_cells(solve_cells(cells))
    assert table.columns.tolist() == [
        "class",
        "problem",
        "route",
        "status",
        "objective",
        "bound",
        "gap",
        "root_gap",
        "optimised_cost",
        "optimised_bound",
        "nodes",
        "solve_time_s",
    ]
    # sorted by class, problem name and route; the not_applicable cell never ran
    assert table[["problem", "route"]].values.tolist() == [
        ["P1 λ=0.5", "flow/cbc"],
        ["P1 λ=0.5", "flow/highs"],
        ["P2 λ=0.5", "flow/highs"],
    ]
    assert table["root_gap"].iloc[2] == 0.5 and table["root_gap"].iloc[:2].isna().all()
    assert table.index.tolist() == [0, 1, 2]
