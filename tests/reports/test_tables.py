"""The report's tables on hand-made cells, with the expected numbers worked out by hand."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from uavbench.reports import tables as T


def cell(key: str, formulation: str, solver: str, problem: str, status: str, solve_s: float, **kw: object) -> dict:
    row = {
        "cell_key": key,
        "kind": "solve",
        "formulation": formulation,
        "solver": solver,
        "mode": "multi",
        "energy_only": False,
        "formulation_kind": "milp",
        "status": status,
        "run_status": status,
        "solve_time_s": solve_s,
        "build_time_s": 0.5,
        "time_limit_s": 100.0,
        "group_key": problem,
        "instance_name": problem,
        "instance_hash": problem,
        "num_sensors": 5,
        "lam": 0.5,
        "weight_a": None,
        "weight_b": None,
        "nodes": 10,
        "optimised_cost": None,
        "optimised_bound": None,
        "objective": None,
        "bound": None,
        "gap": None,
        "message": "",
        "checker": {},
        "cross_check": {},
        "extra": {},
        "trace": None,
        "wall_time_s": solve_s + 1.0,
        "code_revision": "r1",
    }
    row.update(kw)
    return row


def frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(rows)


def test_shifted_geometric_mean_by_hand() -> None:
    # (0 + 10)(10 + 10)(30 + 10) = 8000, cube root 20, minus the shift: 10
    assert T.shifted_geometric_mean([0.0, 10.0, 30.0]) == pytest.approx(10.0, rel=1e-12)
    # sqrt((6 + 10)(15 + 10)) = sqrt(400) = 20 -> 10
    assert T.shifted_geometric_mean([6.0, 15.0]) == pytest.approx(10.0, rel=1e-12)
    # shift 1: sqrt((1 + 1)(7 + 1)) - 1 = 4 - 1 = 3
    assert T.shifted_geometric_mean([1.0, 7.0], shift=1.0) == pytest.approx(3.0, rel=1e-12)
    assert T.shifted_geometric_mean([0.0, 0.0]) == 0.0  # exactly, not 1e-15
    assert math.isnan(T.shifted_geometric_mean([]))
    with pytest.raises(ValueError):
        T.shifted_geometric_mean([float("inf")])


def timing_cells() -> pd.DataFrame:
    # two problems, time limit 100 s; route A solves both (10 s, 40 s); route B solves P1 in 5 s and
    # reaches the time limit on P2; route C cannot take either problem
    return frame(
        [
            cell("a1", "flow", "highs", "P1", "optimal", 10.0),
            cell("a2", "flow", "highs", "P2", "optimal", 40.0),
            cell("b1", "flow", "cbc", "P1", "optimal", 5.0, build_time_s=2.0),
            cell("b2", "flow", "cbc", "P2", "time_limit", 100.02, build_time_s=2.0),
            cell("c1", "flow", "osqp", "P1", "not_applicable", 0.0),
            cell("c2", "flow", "osqp", "P2", "not_applicable", 0.0),
        ]
    )


def test_timing_table_by_hand() -> None:
    rp = T.route_problem(T.solve_cells(timing_cells()))
    table = T.timing_table(rp).set_index("route")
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
    assert table.loc[T.VIRTUAL_BEST, "sgm_solve_s"] == pytest.approx(vb)
    assert table.loc["flow/highs", "scaled"] == pytest.approx(1.0)
    assert table.loc["flow/cbc", "scaled"] == pytest.approx(b / a)
    assert table.loc[T.VIRTUAL_BEST, "scaled"] == pytest.approx(vb / a)
    assert table.loc["flow/highs", "solved"] == 2 and table.loc["flow/cbc", "solved"] == 1
    assert table.loc[T.VIRTUAL_BEST, "solved"] == 2
    # build time apart: B built in 2 s twice -> 2 s; A in 0.5 s twice -> 0.5 s
    assert table.loc["flow/cbc", "sgm_build_s"] == pytest.approx(2.0)
    assert table.loc["flow/highs", "sgm_build_s"] == pytest.approx(0.5)
    # the route that could take no problem is not in the table, but named
    assert "flow/osqp" not in table.index
    assert T.idle_routes(rp) == {"multi-return": ["flow/osqp"]}
    assert "flow/osqp" in T.timing_table(rp, include_idle=True)["route"].tolist()
    # the virtual best comes first, then the routes from the fastest
    assert T.timing_table(rp)["route"].tolist() == [T.VIRTUAL_BEST, "flow/highs", "flow/cbc"]


def test_a_route_missing_a_problem_counts_it_at_the_time_limit() -> None:
    cells = timing_cells()
    cells = cells[cells["cell_key"] != "a2"]  # route A never ran on P2
    rp = T.route_problem(T.solve_cells(cells))
    table = T.timing_table(rp).set_index("route")
    # A: P1 in 10 s, P2 missing -> 100 s: sqrt(20 * 110) - 10
    assert table.loc["flow/highs", "sgm_solve_s"] == pytest.approx(math.sqrt(2200.0) - 10.0)
    assert table.loc["flow/highs", "attempted"] == 1
    assert table.loc["flow/highs", "sgm_solve_ran_s"] == pytest.approx(10.0)


def test_repeats_of_one_problem_pool_into_one() -> None:
    cells = frame(
        [
            cell("a", "dp", "none", "P1", "optimal", 1.0, repeat=0),
            cell("b", "dp", "none", "P1", "optimal", 3.0, repeat=1),
        ]
    )
    rp = T.route_problem(T.solve_cells(cells))
    assert len(rp) == 1 and rp["counted_s"].iloc[0] == pytest.approx(2.0) and bool(rp["solved"].iloc[0])
    table = T.timing_table(rp).set_index("route")
    assert table.loc["dp", "problems"] == 1 and table.loc["dp", "sgm_solve_s"] == pytest.approx(2.0)


def test_classes_are_kept_apart() -> None:
    cells = frame(
        [
            cell("a", "dp", "none", "P1", "optimal", 1.0),
            cell("b", "dp-tsp", "none", "Q1", "optimal", 2.0, mode="single", energy_only=True),
            cell("c", "dp-hamiltonian", "none", "R1", "optimal", 3.0, mode="single"),
        ]
    )
    table = T.timing_table(T.route_problem(T.solve_cells(cells)))
    assert sorted(table["class"].unique()) == ["energy only (single)", "multi-return", "single tour"]
    assert (table.loc[table["route"] != T.VIRTUAL_BEST, "scaled"] == 1.0).all()


def test_best_bound_against_best_known() -> None:
    cells = frame(
        [
            cell("a", "flow", "highs", "P1", "optimal", 1.0, optimised_cost=10.0, optimised_bound=10.0),
            cell("b", "flow", "cbc", "P1", "time_limit", 100.0, optimised_cost=12.0, optimised_bound=8.0),
            cell("c", "star", "none", "P1", "feasible", 0.1, optimised_cost=11.0, optimised_bound=None),
            cell("d", "flow", "cpsat", "P2", "time_limit", 100.0, optimised_cost=20.0, optimised_bound=15.0),
        ]
    )
    table = T.best_bound_table(T.solve_cells(cells)).set_index("problem")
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
    summary = T.gap_summary(T.solve_cells(cells)).iloc[0]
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
    sc = T.solve_cells(cells)
    iters = T.benders_iterations(sc)
    assert iters["iteration"].tolist() == [1, 2, 3] and set(iters["route"]) == {"benders/highs"}
    row = T.benders_table(iters, sc).iloc[0]
    assert row["iterations"] == 3 and row["first_lower_bound"] == 1.0 and row["last_lower_bound"] == 2.0
    assert row["last_best_upper_bound"] == 2.5 and row["gap"] == pytest.approx(0.5 / 2.5)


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
    mism = T.mismatch_table(cells)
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
    table = T.disagreement_table(dis, cells)
    assert table[["at_fault", "contradicted_by", "kind"]].values.tolist() == [["flow/highs", "dp", "worse_than_other"]]
    fail = T.failure_table(cells, ["crashed"])
    assert fail["message"].tolist() == ["the worker died (SIGSEGV)"]


def test_status_table_counts_per_class() -> None:
    table = T.status_table(timing_cells()).set_index("class")
    assert table.loc["multi-return", "cells"] == 6
    assert table.loc["multi-return", "optimal"] == 3 and table.loc["multi-return", "not_applicable"] == 2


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
    table = T.timing_table(T.route_problem(T.solve_cells(cells)))
    exact = table[table["class"] == "multi-return"].set_index("route")
    answers = table[table["class"] == T.answer_class("multi-return")].set_index("route")
    assert set(exact.index) == {"flow/highs", T.VIRTUAL_BEST} and set(answers.index) == {"star", "heuristic"}
    # the exact class is as if the star and heuristic were absent: scaled 1, virtual best = flow/highs
    assert exact.loc["flow/highs", "scaled"] == pytest.approx(1.0)
    assert exact.loc[T.VIRTUAL_BEST, "sgm_solve_s"] == pytest.approx(exact.loc["flow/highs", "sgm_solve_s"])
    # answers at their own time: sqrt((6 + 10)(15 + 10)) - 10 = 20 - 10 = 10 s for the heuristic
    assert answers.loc["heuristic", "sgm_solve_s"] == pytest.approx(10.0)
    assert answers.loc["heuristic", "solved"] == 2 and answers.loc["heuristic", "proven"] == 1
    assert answers.loc["star", "sgm_solve_s"] == pytest.approx(2e-5, rel=1e-3)
    assert answers.loc["star", "solved"] == 2 and answers.loc["star", "proven"] == 0
    assert answers["scaled"].isna().all()
    # an answer route that fails on a problem is still charged at the time limit there
    cells.loc[cells["cell_key"] == "h2", "status"] = "error"
    again = T.timing_table(T.route_problem(T.solve_cells(cells))).set_index("route")
    assert again.loc["heuristic", "solved"] == 1
    assert again.loc["heuristic", "sgm_solve_s"] == pytest.approx(math.sqrt(16.0 * 110.0) - 10.0)
