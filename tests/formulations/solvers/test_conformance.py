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
from uavbench.formulations.solvers.base import dual_objective, farkas_value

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


def mip_adapter(name: str, model):
    """The adapter if it takes integer programs; otherwise check that it says so (can_solve and
    solve both refuse, with a reason) and return None."""
    adapter = available(name)
    if Capability.MIP in adapter.capabilities:
        return adapter
    reason = adapter.can_solve(model)
    assert reason is not None and "integer" in reason
    res = adapter.solve(model, OPTS)
    assert res.status == Status.NOT_APPLICABLE and res.message
    assert not res.has_solution
    return None


@pytest.mark.parametrize("name", solver_names())
def test_knapsack_optimum(name):
    adapter = mip_adapter(name, knapsack())
    if adapter is None:
        return
    res = adapter.solve(knapsack(), OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-9.0, abs=1e-7)
    assert np.allclose(res.x, [1, 1, 0], atol=1e-6)
    assert res.bound is not None and res.bound <= res.objective + 1e-7


@pytest.mark.parametrize("name", solver_names())
def test_mixed_integer_with_continuous(name):
    model = mixed()
    adapter = mip_adapter(name, model)
    if adapter is None:
        return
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
    model = implied_integer_flow()
    adapter = mip_adapter(name, model)
    if adapter is None:
        return
    assert adapter.can_solve(model) is None
    res = adapter.solve(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(4.0, abs=1e-7)
    assert np.allclose(res.x, [1, 2, 1], atol=1e-6)


@pytest.mark.parametrize("name", solver_names())
def test_infeasible_is_reported(name):
    adapter = mip_adapter(name, infeasible())
    if adapter is None:
        return
    res = adapter.solve(infeasible(), OPTS)
    assert res.status == Status.INFEASIBLE, res.message
    assert not res.has_solution


@pytest.mark.parametrize("name", solver_names())
def test_objective_constant_is_included(name):
    model = knapsack().with_objective(knapsack().objective, constant=10.0)
    adapter = mip_adapter(name, model)
    if adapter is None:
        return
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


# -- LPs with duals and Farkas certificates (solve_lp), in the conventions of LPResult -------------


def lp_two_rows():
    """min 2x + 3y  s.t.  x + y >= 4,  x - y <= 1,  0 <= x, y <= 10: x = 2.5, y = 1.5, value 9.5;
    row duals (2.5, -0.5) (lower side of the first, upper side of the second), no bound active."""
    b = ModelBuilder("lp_two_rows")
    x = b.add_var("x", 0, 10, cost=2)
    y = b.add_var("y", 0, 10, cost=3)
    b.add_row([(x, 1), (y, 1)], lower=4, name="cover")
    b.add_row([(x, 1), (y, -1)], upper=1, name="spread")
    return b.build()


def lp_bound_and_equality():
    """min -x - y + z/2  s.t.  x + 2y <= 4,  z - y = 0.5,  0 <= x <= 1, y, z >= 0: x = 1, y = 1.5, z = 2,
    value -1.5; row duals (-0.25, 0.5), the upper bound of x priced -0.75 (its reduced cost)."""
    b = ModelBuilder("lp_bound_and_equality")
    x = b.add_var("x", 0, 1, cost=-1)
    y = b.add_var("y", 0, float("inf"), cost=-1)
    z = b.add_var("z", 0, float("inf"), cost=0.5)
    b.add_row([(x, 1), (y, 2)], upper=4, name="budget")
    b.add_row([(z, 1), (y, -1)], 0.5, 0.5, name="link")
    return b.build()


def lp_infeasible_by_bounds():
    """x + y >= 3 with x, y in [0, 1]: a certificate must price the upper bounds."""
    b = ModelBuilder("lp_infeasible_by_bounds")
    x = b.add_var("x", 0, 1)
    y = b.add_var("y", 0, 1)
    b.add_row([(x, 1), (y, 1)], lower=3)
    return b.build()


def lp_infeasible_by_rows():
    """x + y >= 3 and x + y <= 1 with x, y free: the certificate (1, -1) up to scale, value 2."""
    b = ModelBuilder("lp_infeasible_by_rows")
    x = b.add_var("x", -float("inf"), float("inf"))
    y = b.add_var("y", -float("inf"), float("inf"))
    b.add_row([(x, 1), (y, 1)], lower=3)
    b.add_row([(x, 1), (y, 1)], upper=1)
    return b.build()


def lp_adapter(name: str):
    adapter = available(name)
    if Capability.LP_DUALS not in adapter.capabilities:
        res = adapter.solve_lp(lp_two_rows(), OPTS)
        assert res.status == Status.NOT_APPLICABLE and res.message
        return None
    return adapter


@pytest.mark.parametrize("name", solver_names())
@pytest.mark.parametrize(
    "case, x, value, row_duals, col_duals",
    [
        (lp_two_rows, [2.5, 1.5], 9.5, [2.5, -0.5], [0.0, 0.0]),
        (lp_bound_and_equality, [1.0, 1.5, 2.0], -1.5, [-0.25, 0.5], [-0.75, 0.0, 0.0]),
    ],
)
def test_lp_duals(name, case, x, value, row_duals, col_duals):
    adapter = lp_adapter(name)
    if adapter is None:
        return
    model = case()
    res = adapter.solve_lp(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(value, abs=1e-6)
    assert np.allclose(res.x, x, atol=1e-6)
    assert np.allclose(res.row_duals, row_duals, atol=1e-6)
    assert np.allclose(res.col_duals, col_duals, atol=1e-6)
    # c = A^T y + z, and strong duality in LPResult's sign conventions
    assert np.allclose(model.matrix.T @ res.row_duals + res.col_duals, model.objective, atol=1e-6)
    assert dual_objective(model, res.row_duals, res.col_duals) == pytest.approx(value, abs=1e-6)


@pytest.mark.parametrize("name", solver_names())
@pytest.mark.parametrize("case", [lp_infeasible_by_bounds, lp_infeasible_by_rows])
def test_lp_farkas_certificate(name, case):
    adapter = lp_adapter(name)
    if adapter is None:
        return
    if Capability.FARKAS_RAYS not in adapter.capabilities:
        pytest.skip(f"{name} states no Farkas rays")
    model = case()
    res = adapter.solve_lp(model, OPTS)
    assert res.status == Status.INFEASIBLE, res.message
    rows = np.asarray(res.farkas_rows, dtype=float)
    scale = np.abs(rows).max()
    assert scale > 0
    rows = rows / scale
    cols = None if res.farkas_cols is None else np.asarray(res.farkas_cols, dtype=float) / scale
    if cols is not None:
        assert np.allclose(model.matrix.T @ rows + cols, 0.0, atol=1e-6)
    assert farkas_value(model, rows, cols) > 1e-3
    if case is lp_infeasible_by_rows:
        assert np.allclose(rows, [1.0, -1.0], atol=1e-6)
        assert farkas_value(model, rows, cols) == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("name", solver_names())
def test_lp_refuses_integer_models(name):
    adapter = available(name)
    res = adapter.solve_lp(knapsack(), OPTS)
    assert res.status == Status.NOT_APPLICABLE
