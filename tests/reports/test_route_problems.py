"""The cells annotated and pooled per route and problem, on hand-made cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.reports.hand_cells import cell, frame, timing_cells
from uavbench.reports.route_problems import (
    cells_of_kind,
    route_problem,
    shifted_geometric_mean,
    solve_cells,
    solved_matrix,
    time_matrix,
)
from uavbench.reports.timing_tables import timing_table


def test_shifted_geometric_mean_by_hand() -> None:
    # (0 + 10)(10 + 10)(30 + 10) = 8000, cube root 20, minus the shift: 10
    assert shifted_geometric_mean([0.0, 10.0, 30.0]) == pytest.approx(10.0, rel=1e-12)
    # sqrt((6 + 10)(15 + 10)) = sqrt(400) = 20 -> 10
    assert shifted_geometric_mean([6.0, 15.0]) == pytest.approx(10.0, rel=1e-12)
    # shift 1: sqrt((1 + 1)(7 + 1)) - 1 = 4 - 1 = 3
    assert shifted_geometric_mean([1.0, 7.0], shift=1.0) == pytest.approx(3.0, rel=1e-12)
    assert shifted_geometric_mean([0.0, 0.0]) == 0.0  # exactly, not 1e-15
    assert math.isnan(shifted_geometric_mean([]))
    with pytest.raises(ValueError):
        shifted_geometric_mean([float("inf")])


def test_repeats_of_one_problem_pool_into_one() -> None:
    cells = frame(
        [
            cell("a", "dp", "none", "P1", "optimal", 1.0, repeat=0),
            cell("b", "dp", "none", "P1", "optimal", 3.0, repeat=1),
        ]
    )
    rp = route_problem(solve_cells(cells))
    assert len(rp) == 1 and rp["counted_s"].iloc[0] == pytest.approx(2.0) and bool(rp["solved"].iloc[0])
    table = timing_table(rp).set_index("route")
    assert table.loc["dp", "problems"] == 1 and table.loc["dp", "sgm_solve_s"] == pytest.approx(2.0)


def test_solved_matrix_holds_the_solved_times_and_inf_elsewhere() -> None:
    rp = route_problem(solve_cells(timing_cells()))
    table = solved_matrix(rp, "counted_s")
    # P1: cbc 5 s, highs 10 s; P2: cbc reached the limit, highs 40 s; osqp could take neither
    assert table.index.tolist() == ["P1", "P2"]
    assert table.columns.tolist() == ["flow/cbc", "flow/highs", "flow/osqp"]
    assert table.values.tolist() == [[5.0, 10.0, np.inf], [np.inf, 40.0, np.inf]]
    assert time_matrix(rp, "multi-return").equals(table)
    assert time_matrix(rp, "single tour").empty


def test_cells_of_kind_split_routing_from_refinement_cells() -> None:
    cells = frame(
        [
            cell("s", "dp", "none", "P1", "optimal", 1.0),
            cell("old", "dp", "none", "P2", "optimal", 1.0, kind=None),  # a store from before kinds
            cell("r", "dp", "clarabel", "P1", "feasible", 2.0, kind="refine"),
        ]
    )
    assert cells_of_kind(cells, "solve")["cell_key"].tolist() == ["s", "old"]
    assert cells_of_kind(cells, "refine")["cell_key"].tolist() == ["r"]
    assert solve_cells(cells).equals(cells_of_kind(cells, "solve"))
    assert cells_of_kind(frame([]), "refine").empty
