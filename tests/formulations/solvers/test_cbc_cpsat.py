"""Adapter-specific tests of CBC (PuLP's bundled binary) and CP-SAT, on the real solvers."""

from __future__ import annotations

import glob
import os
import tempfile

import numpy as np
import pytest

from uavbench.formulations.dp import solve_dp
from uavbench.formulations.flow import FlowFormulation, StrongFlowFormulation
from uavbench.formulations.model import INF, ModelBuilder
from uavbench.formulations.solvers import SolveOptions, Status, get_solver
from uavbench.formulations.solvers.cpsat import scale_objective
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate

SOLVERS = ("cbc", "cpsat")


def rows_and_bounds():
    """Ranged, one-sided, free and equality rows, negative bounds: min x + 2y, optimum x = -1, y = -2."""
    b = ModelBuilder("rows and bounds")
    x = b.add_var("x", -10, 10, integer=True, cost=1)
    y = b.add_var("y", -5, 5, integer=True, cost=2)
    z = b.add_var("z", 3, 3, integer=True, cost=1)  # fixed: its cost goes to the constant
    b.add_row([(x, 1), (y, 1)], -3, 4)
    b.add_row([(x, 1), (y, -1)], -2, 2)
    b.add_row([(x, 1), (y, 1), (z, 1)], -INF, INF)  # free row: no restriction
    b.add_row([(z, 1)], 3, 3)
    return b.build(objective_constant=0.5)


@pytest.mark.parametrize("name", SOLVERS)
def test_rows_bounds_and_constant(name):
    res = get_solver(name).solve(rows_and_bounds(), SolveOptions(time_limit_s=10))
    assert res.status == Status.OPTIMAL, res.message
    assert np.allclose(res.x, [-1, -2, 3])
    assert res.objective == pytest.approx(-5 + 3 + 0.5, abs=1e-9)
    assert res.bound == pytest.approx(res.objective, abs=1e-6) and res.bound <= res.objective


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize("weights", [Weights(1.0, 30.0), Weights(0.01234, 0.0567)])
@pytest.mark.parametrize("formulation", [FlowFormulation, StrongFlowFormulation])
def test_routing_optimum_matches_dp(name, weights, formulation):
    inst = generate(7, seed=3)
    built = formulation().build(inst, weights)
    res = get_solver(name).solve(built.model, SolveOptions(time_limit_s=60))
    assert res.status == Status.OPTIMAL, res.message
    ev = evaluate(inst, built.decode(res.x))
    dp = evaluate(inst, solve_dp(inst, weights))
    optimum = weights.cost(dp.energy_j, dp.aoi_sum_s)
    assert res.objective == pytest.approx(optimum, rel=1e-9)
    assert weights.cost(ev.energy_j, ev.aoi_sum_s) == pytest.approx(optimum, rel=1e-9)
    assert res.bound is not None and res.bound <= res.objective
    assert res.bound == pytest.approx(optimum, rel=1e-9)
    assert res.nodes is not None and res.solve_time_s > 0 and res.build_time_s > 0


@pytest.fixture(scope="module")
def k14():
    return StrongFlowFormulation().build(generate(14, seed=3), Weights(1.0, 30.0)).model


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize("limit", [0.0, 0.05])
def test_time_limit_is_clean(name, limit, k14):
    res = get_solver(name).solve(k14, SolveOptions(time_limit_s=limit))
    assert res.status == Status.TIME_LIMIT, res.message
    assert res.solve_time_s < limit + 2.0
    if res.has_solution:
        assert k14.max_violation(res.x) <= 1e-6
        assert res.objective == pytest.approx(k14.objective_value(res.x), rel=1e-12)
        assert res.bound is None or res.bound <= res.objective + 1e-6
    else:
        assert res.objective is None
    if res.bound is not None:  # a valid lower bound: the optimum is 136204.8646562...
        assert res.bound <= 136204.8647


@pytest.mark.parametrize("name", SOLVERS)
def test_mip_start_is_used(name, k14):
    start = get_solver("highs").solve(k14, SolveOptions(time_limit_s=60))
    assert start.status == Status.OPTIMAL, start.message
    res = get_solver(name).solve(k14, SolveOptions(time_limit_s=2.0, mip_start=start.x))
    assert res.status in (Status.TIME_LIMIT, Status.OPTIMAL), res.message
    assert res.has_solution
    assert res.objective <= start.objective * (1 + 1e-9)


@pytest.mark.parametrize("name", SOLVERS)
def test_bad_input_becomes_error(name, k14):
    res = get_solver(name).solve(k14, SolveOptions(mip_start=np.zeros(3)))
    assert res.status == Status.ERROR
    assert "mip_start" in res.message and "\n" not in res.message


def test_cbc_relative_gap_is_honoured(k14):
    res = get_solver("cbc").solve(k14, SolveOptions(time_limit_s=60, mip_rel_gap=0.05))
    assert res.status == Status.OPTIMAL, res.message
    assert res.bound is not None and res.gap is not None and res.gap <= 0.05


def test_cbc_leaves_no_temporary_files():
    pattern = os.path.join(tempfile.gettempdir(), "uavbench-cbc-*")
    before = set(glob.glob(pattern))
    get_solver("cbc").solve(rows_and_bounds(), SolveOptions())
    get_solver("cbc").solve(rows_and_bounds(), SolveOptions(mip_start=np.zeros(1)))  # an error path
    assert set(glob.glob(pattern)) == before


def test_cbc_infeasible_row_with_crossed_bounds():
    b = ModelBuilder("crossed")
    x = b.add_var("x", 0, 10, integer=True, cost=1)
    b.add_row([(x, 1)], 3, 2)
    res = get_solver("cbc").solve(b.build(), SolveOptions())
    assert res.status == Status.INFEASIBLE and not res.has_solution


def test_cpsat_refuses_what_it_cannot_take():
    cpsat = get_solver("cpsat")
    b = ModelBuilder("unbounded")
    x = b.add_var("x", 0, INF, integer=True, cost=1)
    b.add_row([(x, 1)], lower=1)
    reason = cpsat.can_solve(b.build())
    assert reason is not None and "finite bounds" in reason
    res = cpsat.solve(b.build(), SolveOptions())
    assert res.status == Status.NOT_APPLICABLE and res.message == reason

    b = ModelBuilder("fractional")
    x = b.add_var("x", 0, 5, integer=True, cost=1)
    b.add_row([(x, 0.5)], lower=1)
    reason = cpsat.can_solve(b.build())
    assert reason is not None and "integer row coefficients" in reason


def test_cpsat_no_bound_before_it_has_one():
    """CP-SAT says 0 when it has proved no bound yet, even where 0 is above the optimum (-9)."""
    b = ModelBuilder("knapsack")
    cols = [b.add_var(n, 0, 1, integer=True, cost=c) for n, c in (("a", -5), ("b", -4), ("c", -3))]
    b.add_row(list(zip(cols, (2, 3, 1), strict=True)), upper=5)
    res = get_solver("cpsat").solve(b.build(), SolveOptions(time_limit_s=0.0))
    if res.bound is not None:
        assert res.bound <= -9 + 1e-9


def test_cpsat_objective_scaling_precision():
    """Target 1e-12 per coefficient; the 2**53 activity cap can stop it a little short (1.2e-12 here)."""
    model = FlowFormulation().build(generate(7, seed=3), Weights(0.01234, 0.0567)).model
    terms = np.flatnonzero((model.objective != 0) & (model.lb != model.ub))
    magnitude = np.maximum(np.abs(model.lb[terms]), np.abs(model.ub[terms]))
    scale, q, rel, abs_err = scale_objective(model.objective[terms], magnitude)
    assert np.log2(scale) == int(np.log2(scale))  # a power of two
    assert rel <= 1e-11
    assert float(np.sum(np.abs(q) * magnitude)) <= 2.0**53
    assert np.all(np.abs(q / scale - model.objective[terms]) <= rel * np.abs(model.objective[terms]))
    assert abs_err < 1e-9
