"""The report's tables, computed with pandas from the cells of a results store: one import for them all.

They live in one module per part of the report: :mod:`~uavbench.reports.route_problems` (the cells
annotated and pooled per route and problem, and the conventions every table follows),
:mod:`~uavbench.reports.timing_tables`, :mod:`~uavbench.reports.correctness_tables`,
:mod:`~uavbench.reports.gap_tables`, :mod:`~uavbench.reports.refinement_tables` and
:mod:`~uavbench.reports.run_tables`.
"""

from __future__ import annotations

from uavbench.reports.correctness_tables import disagreement_table, failure_table, mismatch_table, status_table
from uavbench.reports.gap_tables import (
    GAP_CLOSED,
    benders_iterations,
    benders_table,
    best_bound_table,
    gap_cells,
    gap_summary,
)
from uavbench.reports.refinement_tables import refinement_cells, refinement_table, sca_history
from uavbench.reports.route_problems import (
    ANSWERED,
    ANSWERS_WITHOUT_PROOF,
    CHECKED,
    SHIFT_S,
    SOLVED,
    annotate,
    answer_class,
    approximate_normalisation,
    cells_of_kind,
    is_answer_class,
    is_exact,
    objective_label,
    problem_class,
    route_label,
    route_problem,
    shifted_geometric_mean,
    solve_cells,
    solved_matrix,
    time_matrix,
)
from uavbench.reports.run_tables import machines_table, packages_table, runs_table
from uavbench.reports.timing_tables import VIRTUAL_BEST, idle_routes, timing_table

__all__ = [
    "ANSWERED",
    "ANSWERS_WITHOUT_PROOF",
    "CHECKED",
    "GAP_CLOSED",
    "SHIFT_S",
    "SOLVED",
    "VIRTUAL_BEST",
    "annotate",
    "answer_class",
    "approximate_normalisation",
    "benders_iterations",
    "benders_table",
    "best_bound_table",
    "cells_of_kind",
    "disagreement_table",
    "failure_table",
    "gap_cells",
    "gap_summary",
    "idle_routes",
    "is_answer_class",
    "is_exact",
    "machines_table",
    "mismatch_table",
    "objective_label",
    "packages_table",
    "problem_class",
    "refinement_cells",
    "refinement_table",
    "route_label",
    "route_problem",
    "runs_table",
    "sca_history",
    "shifted_geometric_mean",
    "solve_cells",
    "solved_matrix",
    "status_table",
    "time_matrix",
    "timing_table",
]
