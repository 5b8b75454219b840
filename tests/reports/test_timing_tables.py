"""Timing per route and class on hand-made cells, the expected numbers worked out by hand."""

from __future__ import annotations

import math

import pytest

from tests.reports.hand_cells import cell, frame, timing_cells
from uavbench.reports.route_problems import answer_class, route_problem, solve_cells
from uavbench.reports.timing_tables import VIRTUAL_BEST, idle_routes, timing_table


def test_timing_table_by_hand() -> None:
    rp = route_problem(solve_cells(timing_cells()))
    table = timing_table(rp).set_index("route")
    # A: sqrt((10 + 10)(40 + 10)) - 10 = sqrt(1000) - 10
    a = math.sqrt(1000.0) - 10.0
    # B: P2 counted at the time limit: sqrt((5 + 10)(100 + 10)) - 10 = sqrt(1650) - 10
    b = math.sqrt(1650.0) - 10.0
    # virtual best: P1 by B (5 s), P2 by A (40 s): sqrt(15 * 50) - 10 = sqrt(750) - 10
    vb = math.sqrt(750.0) - 10.0
    assert a == pytest.approx(21.6227766, abs=1e-7)
    assert b == pytest.approx(30.6201920, abs=1e-7)
    assert vb == pytest.approx(17.3861279, abs=1e-7)
    assert table.loc["flow/highs", "sgm_solve_s"] == pytest.approx(a)
    assert table.loc["flow/cbc", "sgm_solve_s"] == pytest.approx(b)
    assert table.loc[VIRTUAL_BEST, "sgm_solve_s"] == pytest.approx(vb)
    assert table.loc["flow/highs", "scaled"] == pytest.approx(1.0)
    assert table.loc["flow/cbc", "scaled"] == pytest.approx(b / a)
    assert table.loc[VIRTUAL_BEST, "scaled"] == pytest.approx(vb / a)
    assert table.loc["flow/highs", "solved"] == 2 and table.loc["flow/cbc", "solved"] == 1
    assert table.loc[VIRTUAL_BEST, "solved"] == 2
    # build time apart: B built in 2 s twice -> 2 s; A in 0.5 s twice -> 0.5 s
    assert table.loc["flow/cbc", "sgm_build_s"] == pytest.approx(2.0)
    assert table.loc["flow/highs", "sgm_build_s"] == pytest.approx(0.5)
    # the route that could take no problem is not in the table, but named
    assert "flow/osqp" not in table.index
    assert idle_routes(rp) == {"multi-return": ["flow/osqp"]}
    assert "flow/osqp" in timing_table(rp, include_idle=True)["route"].tolist()
    # the virtual best comes first, then the routes from the fastest
    assert timing_table(rp)["route"].tolist() == [VIRTUAL_BEST, "flow/highs", "flow/cbc"]


def test_a_route_missing_a_problem_counts_it_at_the_time_limit() -> None:
    cells = timing_cells()
    cells = cells[cells["cell_key"] != "a2"]  # route A never ran on P2
    rp = route_problem(solve_cells(cells))
    table = timing_table(rp).set_index("route")
    # A: P1 in 10 s, P2 missing -> 100 s: sqrt(20 * 110) - 10
    assert table.loc["flow/highs", "sgm_solve_s"] == pytest.approx(math.sqrt(2200.0) - 10.0)
    assert table.loc["flow/highs", "attempted"] == 1
    assert table.loc["flow/highs", "sgm_solve_ran_s"] == pytest.approx(10.0)


def test_classes_are_kept_apart() -> None:
    cells = frame(
        [
            cell("a", "dp", "none", "P1", "optimal", 1.0),
            cell("b", "dp-tsp", "none", "Q1", "optimal", 2.0, mode="single", energy_only=True),
            cell("c", "dp-hamiltonian", "none", "R1", "optimal", 3.0, mode="single"),
        ]
    )
    table = timing_table(route_problem(solve_cells(cells)))
    assert sorted(table["class"].unique()) == ["energy only (single)", "multi-return", "single tour"]
    assert (table.loc[table["route"] != VIRTUAL_BEST, "scaled"] == 1.0).all()


def test_routes_that_answer_without_proof_are_their_own_class() -> None:
    # flow/highs proves both problems; the star answers both in microseconds, the heuristic answers
    # P1 and proves it (its bound closed) and answers P2 without proof
    cells = frame(
        [
            cell("a1", "flow", "highs", "P1", "optimal", 10.0),
            cell("a2", "flow", "highs", "P2", "optimal", 40.0),
            cell("s1", "star", "none", "P1", "feasible", 2e-5, formulation_kind="direct"),
            cell("s2", "star", "none", "P2", "feasible", 2e-5, formulation_kind="direct"),
            cell("h1", "heuristic", "none", "P1", "optimal", 6.0, formulation_kind="direct"),
            cell("h2", "heuristic", "none", "P2", "feasible", 15.0, formulation_kind="direct"),
        ]
    )
    table = timing_table(route_problem(solve_cells(cells)))
    exact = table[table["class"] == "multi-return"].set_index("route")
    answers = table[table["class"] == answer_class("multi-return")].set_index("route")
    assert set(exact.index) == {"flow/highs", VIRTUAL_BEST} and set(answers.index) == {"star", "heuristic"}
    # the exact class is as if the star and heuristic were absent: scaled 1, virtual best = flow/highs
    assert exact.loc["flow/highs", "scaled"] == pytest.approx(1.0)
    assert exact.loc[VIRTUAL_BEST, "sgm_solve_s"] == pytest.approx(exact.loc["flow/highs", "sgm_solve_s"])
    # answers at their own time: sqrt((6 + 10)(15 + 10)) - 10 = 20 - 10 = 10 s for the heuristic
    assert answers.loc["heuristic", "sgm_solve_s"] == pytest.approx(10.0)
    assert answers.loc["heuristic", "solved"] == 2 and answers.loc["heuristic", "proven"] == 1
    assert answers.loc["star", "sgm_solve_s"] == pytest.approx(2e-5, rel=1e-3)
    assert answers.loc["star", "solved"] == 2 and answers.loc["star", "proven"] == 0
    assert answers["scaled"].isna().all()
    # an answer route that fails on a problem is still charged at the time limit there
    cells.loc[cells["cell_key"] == "h2", "status"] = "error"
    again = timing_table(route_problem(solve_cells(cells))).set_index("route")
    assert again.loc["heuristic", "solved"] == 1
    assert again.loc["heuristic", "sgm_solve_s"] == pytest.approx(math.sqrt(16.0 * 110.0) - 10.0)
