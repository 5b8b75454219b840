"""HiGHS-specific behaviour that the shared conformance suite cannot see."""

from __future__ import annotations

import highspy
import pytest

from tests.formulations.solvers.test_conformance import knapsack
from uavbench.formulations.solvers import SolveOptions, Status, get_solver


@pytest.mark.parametrize("adapter_name", ["highs", "pyomo-highs"])
def test_runs_after_another_highs_made_a_two_thread_scheduler(adapter_name):
    """HiGHS keeps one thread scheduler per process: a user's own two-thread Highs object used to
    leave every later one-thread solve of ours with model status 'Not Set' (reported as an error)."""
    own = highspy.Highs()
    own.setOptionValue("output_flag", False)
    own.setOptionValue("threads", 2)
    own.addVar(0.0, 1.0)
    own.run()
    res = get_solver(adapter_name).solve(knapsack(), SolveOptions(time_limit_s=30, threads=1))
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-9.0)
