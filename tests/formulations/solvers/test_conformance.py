"""Every solver adapter against canonical small problems with answers known by hand.

In the spirit of cvxpy's solver tests: the same problems, every adapter, the same expectations.
An adapter that is not installed is skipped only if it is optional (Gurobi); a required one failing
to import is a failure.
"""

from __future__ import annotations

import numpy as np
import pytest
from uavbench.formulations.model import Cut, ModelBuilder
from uavbench.formulations.solvers import REQUIRED_SOLVERS, Capability, SolveOptions, Status, get_solver, solver_names

OPTS = SolveOptions(time_limit_s=30, threads=1)


def available(name: str):
    adapter = get_solver(name)
    probe = adapter.probe()
    if not probe.available:
        if name in REQUIRED_SOLVERS:
            pytest.fail(f"required solver {name} unavailable: {probe.reason}")
        pytest.skip(f"optional solver {name} unavailable: {probe.reason}")
    return adapter


def knapsack():
    """max 5a + 4b + 3c s.t. 2a + 3b + c <= 5, binaries: optimum a = b = 1 (value 9), as min -9."""
    b = ModelBuilder("knapsack")
    a_ = b.add_var("a", 0, 1, integer=True, cost=-5)
    b_ = b.add_var("b", 0, 1, integer=True, cost=-4)
    c_ = b.add_var("c", 0, 1, integer=True, cost=-3)
    b.add_row([(a_, 2), (b_, 3), (c_, 1)], upper=5)
    return b.build()


def mixed():
    """min -x - 2y, x + y <= 3.5, y <= 2.5 (y integer), 0 <= x <= 10: y = 2, x = 1.5, value -5.5."""
    b = ModelBuilder("mixed")
    x = b.add_var("x", 0, 10, cost=-1)
    y = b.add_var("y", 0, 10, integer=True, cost=-2)
    b.add_row([(x, 2), (y, 2)], upper=7)
    b.add_row([(y, 1)], upper=2.5)
    return b.build()


def implied_integer_flow():
    """min y1 + 2 y2 with y1 = 1 + z, y2 = 2 - z, z binary, y continuous (implied integer): z = 1, value 4."""
    b = ModelBuilder("implied")
    z = b.add_var("z", 0, 1, integer=True)
    y1 = b.add_var("y1", 0, 5, cost=1, implied_integer=True)
    y2 = b.add_var("y2", 0, 5, cost=2, implied_integer=True)
    b.add_row([(y1, 1), (z, -1)], 1, 1)
    b.add_row([(y2, 1), (z, 1)], 2, 2)
    return b.build()


def infeasible():
    b = ModelBuilder("infeasible")
    u = b.add_var("u", 0, 1, integer=True)
    v = b.add_var("v", 0, 1, integer=True)
    b.add_row([(u, 1), (v, 1)], lower=3)
    return b.build()


@pytest.mark.parametrize("name", solver_names())
def test_knapsack_optimum(name):
    adapter = available(name)
    res = adapter.solve(knapsack(), OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-9.0, abs=1e-7)
    assert np.allclose(res.x, [1, 1, 0], atol=1e-6)
    assert res.bound is not None and res.bound <= res.objective + 1e-7


@pytest.mark.parametrize("name", solver_names())
def test_mixed_integer_with_continuous(name):
    adapter = available(name)
    model = mixed()
    reason = adapter.can_solve(model)
    if Capability.CONTINUOUS not in adapter.capabilities:
        assert reason is not None and "continuous" in reason
        return
    assert reason is None
    res = adapter.solve(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-5.5, abs=1e-7)
    assert res.x[1] == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("name", solver_names())
def test_implied_integer_continuous_accepted(name):
    adapter = available(name)
    model = implied_integer_flow()
    assert adapter.can_solve(model) is None
    res = adapter.solve(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(4.0, abs=1e-7)
    assert np.allclose(res.x, [1, 2, 1], atol=1e-6)


@pytest.mark.parametrize("name", solver_names())
def test_infeasible_is_reported(name):
    adapter = available(name)
    res = adapter.solve(infeasible(), OPTS)
    assert res.status == Status.INFEASIBLE, res.message
    assert not res.has_solution


@pytest.mark.parametrize("name", solver_names())
def test_objective_constant_is_included(name):
    adapter = available(name)
    model = knapsack().with_objective(knapsack().objective, constant=10.0)
    res = adapter.solve(model, OPTS)
    assert res.objective == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("name", solver_names())
def test_lazy_constraints_reject_incumbents(name):
    """A separator that forbids taking a and b together moves the knapsack optimum from a + b (9)
    to a + c (8); the adapter must hand it integral incumbents and honour its rows."""
    adapter = available(name)
    model = knapsack()
    calls = []

    def forbid_a_and_b(x):
        calls.append(x.copy())
        assert np.all(np.abs(x[model.is_integer] - np.round(x[model.is_integer])) == 0)
        if x[0] + x[1] > 1.5:
            return [Cut((0, 1), (1.0, 1.0), upper=1.0, kind="lazy")]
        return []

    if Capability.LAZY_CONSTRAINTS not in adapter.capabilities:
        res = adapter.solve(model, OPTS, separator=forbid_a_and_b)
        assert res.status == Status.NOT_APPLICABLE
        return
    res = adapter.solve(model, OPTS, separator=forbid_a_and_b)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-8.0, abs=1e-7)
    assert np.allclose(res.x, [1, 0, 1], atol=1e-6)
    assert calls, "the separator was never called"
