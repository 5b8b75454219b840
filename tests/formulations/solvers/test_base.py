"""The adapter contract that SolverAdapter's template methods enforce once, for every adapter.

The adapters here are deliberately faulty stand-ins (the one kind allowed): each breaks one rule in
its own hook, and the base must turn that into a clear result, calling the hook exactly once. The
real adapters meet the same contract in test_conformance.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.formulations.model import Cut, ModelBuilder
from uavbench.formulations.solvers import get_solver
from uavbench.formulations.solvers.base import (
    BendersProblem,
    Capability,
    LPResult,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    SolverUnavailable,
    Status,
)

OPTS = SolveOptions(time_limit_s=10)


def two_vars():
    """min -x - y, x + y <= 1, binaries: optimum -1."""
    b = ModelBuilder("two")
    x = b.add_var("x", 0, 1, integer=True, cost=-1)
    y = b.add_var("y", 0, 1, integer=True, cost=-1)
    b.add_row([(x, 1), (y, 1)], upper=1)
    return b.build()


def lp_model():
    """min x, x >= 1 (continuous): optimum 1."""
    b = ModelBuilder("lp")
    x = b.add_var("x", 0, 10, cost=1)
    b.add_row([(x, 1)], lower=1)
    return b.build()


class Scripted(SolverAdapter):
    """Answers whatever it is told to, and counts how often its hooks run."""

    name = "scripted"
    package = "uavbench"
    capabilities = frozenset({Capability.MIP, Capability.CONTINUOUS, Capability.FRACTIONAL_ROWS, Capability.LP_DUALS})

    def __init__(self, answer=None, lp_answer=None, raises=None):
        self.answer = answer
        self.lp_answer = lp_answer
        self.raises = raises
        self.calls = 0

    def _import(self):
        return None

    def _solve(self, model, options, separator):
        self.calls += 1
        if self.raises is not None:
            raise self.raises
        return self.answer

    def _solve_lp(self, model, options):
        self.calls += 1
        if self.raises is not None:
            raise self.raises
        return self.lp_answer


def test_optimal_without_a_solution_becomes_one_error():
    adapter = Scripted(SolverResult(Status.OPTIMAL, objective=-1.0, bound=-1.0, message="solved", nodes=3))
    res = adapter.solve(two_vars(), OPTS)
    assert adapter.calls == 1
    assert res.status == Status.ERROR and not res.has_solution
    assert res.message == "scripted: the solver reported optimal without a solution (solved)"
    assert res.nodes == 3 and res.bound is None


def test_a_solution_of_the_wrong_length_becomes_an_error():
    adapter = Scripted(SolverResult(Status.OPTIMAL, x=np.zeros(3), objective=0.0))
    res = adapter.solve(two_vars(), OPTS)
    assert res.status == Status.ERROR and not res.has_solution
    assert "shape (3,)" in res.message and "\n" not in res.message


def test_a_non_finite_solution_becomes_an_error():
    adapter = Scripted(SolverResult(Status.TIME_LIMIT, x=np.array([np.nan, 0.0]), objective=0.0))
    res = adapter.solve(two_vars(), OPTS)
    assert res.status == Status.ERROR and "not finite" in res.message


@pytest.mark.parametrize("status", [Status.FEASIBLE, Status.MISMATCH, Status.CRASHED, "solved"])
def test_a_status_outside_the_solver_vocabulary_becomes_an_error(status):
    adapter = Scripted(SolverResult(status, x=np.array([1.0, 0.0]), objective=-1.0))
    res = adapter.solve(two_vars(), OPTS)
    assert res.status == Status.ERROR and not res.has_solution
    assert "status" in res.message


@pytest.mark.parametrize("status", [Status.INFEASIBLE, Status.UNBOUNDED, Status.NOT_APPLICABLE])
def test_a_claim_without_an_answer_carries_no_point(status):
    adapter = Scripted(SolverResult(status, x=np.array([1.0, 0.0]), objective=-1.0, bound=-1.0))
    res = adapter.solve(two_vars(), OPTS)
    assert res.status == status
    assert res.x is None and res.objective is None and res.bound is None


def test_a_valid_answer_passes_unchanged_but_an_infinite_bound_is_none():
    x = np.array([1.0, 0.0])
    adapter = Scripted(SolverResult(Status.TIME_LIMIT, x=x, objective=-1.0, bound=-np.inf, message="limit"))
    res = adapter.solve(two_vars(), OPTS)
    assert res.status == Status.TIME_LIMIT and res.message == "limit"
    assert np.array_equal(res.x, x) and res.objective == -1.0 and res.bound is None


def test_an_exception_in_the_hook_is_one_line_error():
    adapter = Scripted(raises=RuntimeError("native failure\nsecond line"))
    res = adapter.solve(two_vars(), OPTS)
    assert adapter.calls == 1
    assert res.status == Status.ERROR and res.message == "scripted: RuntimeError: native failure"


def test_an_unavailable_solver_still_raises():
    adapter = Scripted(raises=SolverUnavailable("no licence"))
    with pytest.raises(SolverUnavailable, match="no licence"):
        adapter.solve(two_vars(), OPTS)


def test_a_separator_is_refused_before_the_hook_runs():
    adapter = Scripted(SolverResult(Status.OPTIMAL, x=np.array([1.0, 0.0])))
    adapter.lazy_refusal = "it takes no callbacks"
    res = adapter.solve(two_vars(), OPTS, separator=lambda x: [Cut((0,), (1.0,), 0.0, 0.0)])
    assert adapter.calls == 0
    assert res.status == Status.NOT_APPLICABLE
    assert res.message == "scripted has no working lazy-constraint callback (it takes no callbacks)"


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        (SolveOptions(threads=0), "threads"),
        (SolveOptions(time_limit_s=float("nan")), "time limit"),
        (SolveOptions(mip_rel_gap=-1.0), "mip_rel_gap"),
        (SolveOptions(mip_start=np.zeros(5)), "mip_start has 5 values for 2 variables"),
    ],
)
def test_bad_options_are_an_error_before_the_hook_runs(options, fragment):
    adapter = Scripted(SolverResult(Status.OPTIMAL, x=np.array([1.0, 0.0])))
    res = adapter.solve(two_vars(), options)
    assert adapter.calls == 0
    assert res.status == Status.ERROR and fragment in res.message


def test_a_model_beyond_the_capabilities_is_not_applicable_before_the_hook_runs():
    adapter = Scripted(SolverResult(Status.OPTIMAL, x=np.array([1.0, 0.0])))
    adapter.capabilities = frozenset({Capability.CONTINUOUS})
    res = adapter.solve(two_vars(), OPTS)
    assert adapter.calls == 0
    assert res.status == Status.NOT_APPLICABLE and res.message == "scripted solves no integer programs"


def test_an_optimal_lp_answer_without_duals_becomes_an_error():
    adapter = Scripted(lp_answer=LPResult(Status.OPTIMAL, x=np.array([1.0]), objective=1.0))
    res = adapter.solve_lp(lp_model(), OPTS)
    assert adapter.calls == 1
    assert res.status == Status.ERROR and "row_duals is missing" in res.message


def test_an_infeasible_lp_answer_needs_its_certificate():
    adapter = Scripted(lp_answer=LPResult(Status.INFEASIBLE, x=np.array([1.0])))
    res = adapter.solve_lp(lp_model(), OPTS)
    assert res.status == Status.ERROR and "farkas_rows is missing" in res.message
    good = Scripted(lp_answer=LPResult(Status.INFEASIBLE, x=np.array([1.0]), farkas_rows=np.array([1.0])))
    res = good.solve_lp(lp_model(), OPTS)
    assert res.status == Status.INFEASIBLE and res.x is None


def test_lp_and_benders_need_their_capability():
    adapter = Scripted(lp_answer=LPResult(Status.OPTIMAL))
    adapter.capabilities = frozenset({Capability.CONTINUOUS})
    assert adapter.solve_lp(lp_model(), OPTS).status == Status.NOT_APPLICABLE
    res = adapter.solve_benders(BendersProblem(lp_model(), []), OPTS)
    assert adapter.calls == 0
    assert res.status == Status.NOT_APPLICABLE and "Benders" in res.message


def test_a_real_adapter_answers_through_the_same_contract():
    res = get_solver("highs").solve(two_vars(), OPTS)
    assert res.status == Status.OPTIMAL and res.x.shape == (2,)
    assert res.objective == pytest.approx(-1.0)
    bad = get_solver("highs").solve(two_vars(), SolveOptions(mip_start=np.zeros(3)))
    assert bad.status == Status.ERROR and bad.message == "highs: mip_start has 3 values for 2 variables"
