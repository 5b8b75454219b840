"""The one status vocabulary: its values, its groups, and that every layer uses the same definitions."""

from __future__ import annotations

import json
import sqlite3

from uavbench.formulations.solvers import base as solver_base
from uavbench.matrix import fronts, progress, store
from uavbench.reports import store_data
from uavbench.result import STATUSES, RunResult
from uavbench.status import (
    BROKEN,
    FAILURES,
    HAS_ANSWER,
    MATRIX_STATUSES,
    PROCESS_FAILURES,
    PROVEN,
    RUN_STATUSES,
    SOLVER_STATUSES,
    WRONG_CLAIMS,
    Status,
    in_order,
    is_failure,
)

#: the strings stored rows and JSON have always held
STORED_VALUES = {
    "optimal",
    "time_limit",
    "infeasible",
    "unbounded",
    "error",
    "not_applicable",
    "feasible",
    "mismatch",
    "crashed",
    "killed",
    "memory",
}


def test_values_are_the_stored_strings_and_compare_equal_to_them():
    assert {s.value for s in Status} == STORED_VALUES
    assert Status.OPTIMAL == "optimal" and "time_limit" == Status.TIME_LIMIT
    assert str(Status.MISMATCH) == "mismatch" and f"{Status.KILLED}" == "killed"
    assert json.dumps({"status": Status.FEASIBLE}) == '{"status": "feasible"}'
    con = sqlite3.connect(":memory:")
    con.execute("CREATE TABLE t (s TEXT)")
    con.execute("INSERT INTO t VALUES (?)", (Status.MEMORY,))
    assert con.execute("SELECT s, typeof(s) FROM t").fetchone() == ("memory", "text")


def test_the_layers_nest():
    assert SOLVER_STATUSES < RUN_STATUSES < MATRIX_STATUSES == frozenset(Status)
    assert RUN_STATUSES - SOLVER_STATUSES == {Status.FEASIBLE, Status.MISMATCH}
    assert MATRIX_STATUSES - RUN_STATUSES == PROCESS_FAILURES


def test_groups():
    assert PROVEN == {Status.OPTIMAL}
    assert HAS_ANSWER == {Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT}
    assert BROKEN == {Status.ERROR, Status.CRASHED, Status.KILLED, Status.MEMORY}
    # every instance is feasible and bounded: claiming otherwise is wrong, like a mismatch
    assert WRONG_CLAIMS == {Status.INFEASIBLE, Status.UNBOUNDED, Status.MISMATCH}
    assert FAILURES == BROKEN | WRONG_CLAIMS
    assert not FAILURES & (HAS_ANSWER | {Status.NOT_APPLICABLE})
    assert FAILURES | HAS_ANSWER | {Status.NOT_APPLICABLE} == MATRIX_STATUSES
    assert is_failure("unbounded") and is_failure(Status.CRASHED) and not is_failure("time_limit")


def test_store_rerun_set_and_report_failure_set_are_one_definition():
    assert set(store.FAILED_STATUSES) == set(store_data.FAILURE_STATUSES) == FAILURES
    assert store.FAILED_STATUSES == store_data.FAILURE_STATUSES == in_order(FAILURES)
    assert set(progress.FAILURES) == FAILURES  # the progress line counts the same cells
    assert set(progress.SUMMARY_COLUMNS) == MATRIX_STATUSES  # the closing summary shows every status
    assert set(fronts.FAILED) == BROKEN  # a front cell makes no claim a checker could refute


def test_in_order_is_the_vocabulary_order_as_plain_strings():
    ordered = in_order(FAILURES)
    assert ordered == ("infeasible", "unbounded", "error", "mismatch", "crashed", "killed", "memory")
    assert all(type(s) is str for s in ordered)


def test_compatibility_names():
    assert solver_base.Status is Status
    assert set(STATUSES) == RUN_STATUSES and all(type(s) is str for s in STATUSES)
    run = RunResult(status="optimal", formulation="f", solver="s", instance="i", instance_hash="h", num_sensors=1)
    assert run.solved
    run.status = Status.TIME_LIMIT.value
    assert not run.solved
