"""Cases specific to the two SCIP routes (PySCIPOpt and OR-Tools MathOpt/GSCIP), beyond conformance:
the lazy path under stress (errors, re-returned rows, continuous variables in the rows, a start the
separator rejects), statuses, and agreement with the DP on a real routing model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavbench.formulations.model import Cut, ModelBuilder
from uavbench.formulations.solvers import SolveOptions, Status, get_solver

NAMES = ["scip", "mathopt-scip"]
OPTS = SolveOptions(time_limit_s=30)


def knapsack(constant: float = 0.0):
    b = ModelBuilder("knapsack")
    a = b.add_var("a", 0, 1, integer=True, cost=-5)
    bb = b.add_var("b", 0, 1, integer=True, cost=-4)
    c = b.add_var("c", 0, 1, integer=True, cost=-3)
    b.add_row([(a, 2), (bb, 3), (c, 1)], upper=5)
    return b.build(objective_constant=constant)


def forbid_a_and_b(x):
    return [Cut((0, 1), (1.0, 1.0), upper=1.0, kind="lazy")] if x[0] + x[1] > 1.5 else []


@pytest.fixture(params=NAMES)
def adapter(request):
    return get_solver(request.param)


def test_probe_and_capabilities(adapter):
    assert adapter.probe().available
    assert adapter.can_solve(knapsack(), lazy=True) is None


def test_bound_and_constant(adapter):
    res = adapter.solve(knapsack(constant=10.0), OPTS)
    assert res.status == Status.OPTIMAL
    assert res.objective == pytest.approx(1.0, abs=1e-9)
    assert res.bound == pytest.approx(1.0, abs=1e-9)
    assert res.nodes is not None and res.build_time_s > 0 and res.solve_time_s > 0


def test_unbounded(adapter):
    b = ModelBuilder("unbounded")
    x = b.add_var("x", 0, math.inf, cost=-1)
    y = b.add_var("y", 0, 3, integer=True)
    b.add_row([(x, 1), (y, -1)], lower=0)
    res = adapter.solve(b.build(), OPTS)
    assert res.status == Status.UNBOUNDED, res.message
    assert res.x is None and res.objective is None


def test_infeasible_lp(adapter):
    b = ModelBuilder("infeasible_lp")
    x = b.add_var("x", 0, 1, cost=1)
    b.add_row([(x, 1)], lower=2)
    res = adapter.solve(b.build(), OPTS)
    assert res.status == Status.INFEASIBLE and res.bound is None and not res.has_solution


@pytest.mark.parametrize("start", [[1.0, 1.0, 0.0], [1.0, np.nan, np.nan]])
def test_mip_start(adapter, start):
    res = adapter.solve(knapsack(), SolveOptions(mip_start=np.array(start)))
    assert res.status == Status.OPTIMAL and res.objective == pytest.approx(-9.0)


def test_mip_start_rejected_by_separator(adapter):
    """The user's start is a candidate like any other: the separator must see it and may reject it."""
    seen = []

    def sep(x):
        seen.append(tuple(x))
        return forbid_a_and_b(x)

    res = adapter.solve(knapsack(), SolveOptions(mip_start=np.array([1.0, 1.0, 0.0])), separator=sep)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-8.0, abs=1e-9)
    assert (1.0, 1.0, 0.0) in seen


def test_bad_mip_start_is_error(adapter):
    res = adapter.solve(knapsack(), SolveOptions(mip_start=np.array([1.0, 0.0])))
    assert res.status == Status.ERROR and "mip_start" in res.message


def test_separator_exception_is_error(adapter):
    calls = []

    def boom(x):
        calls.append(1)
        raise ValueError("kaboom\nsecond line")

    res = adapter.solve(knapsack(), OPTS, separator=boom)
    assert res.status == Status.ERROR
    assert "kaboom" in res.message and "\n" not in res.message
    assert calls


def test_separator_junk_is_error(adapter):
    res = adapter.solve(knapsack(), OPTS, separator=lambda x: ["not a cut"])
    assert res.status == Status.ERROR and "Cut" in res.message


def test_late_separator_exception_is_error(adapter):
    """Failing after some incumbents were accepted still gives ERROR, never the last incumbent."""
    calls = []

    def late(x):
        calls.append(1)
        if len(calls) >= 2:
            raise RuntimeError("late failure")
        return []

    res = adapter.solve(knapsack(), OPTS, separator=late)
    if len(calls) >= 2:
        assert res.status == Status.ERROR and "late failure" in res.message
    else:  # solved with a single candidate: nothing failed
        assert res.status == Status.OPTIMAL


def test_rows_re_returned_every_call(adapter):
    """A separator that returns the same (already added) row at every call must not loop."""
    row = Cut((0, 1), (1.0, 1.0), upper=1.0)
    res = adapter.solve(knapsack(), OPTS, separator=lambda x: [row])
    assert res.status == Status.OPTIMAL and res.objective == pytest.approx(-8.0)
    assert res.lazy_rows_added >= 1


def test_no_good_rows_until_infeasible(adapter):
    """Every incumbent is forbidden: the only right answer is INFEASIBLE."""

    def nogood(x):
        ones = [i for i in range(3) if x[i] > 0.5]
        return [Cut((0, 1, 2), tuple(1.0 if x[i] > 0.5 else -1.0 for i in range(3)), upper=len(ones) - 1.0)]

    b = ModelBuilder("cover")
    v = [b.add_var(f"v{i}", 0, 1, integer=True, cost=-(i + 1)) for i in range(3)]
    b.add_row([(j, 1) for j in v], lower=1)
    res = adapter.solve(b.build(), OPTS, separator=nogood)
    assert res.status == Status.INFEASIBLE, res.message
    assert res.lazy_rows_added == 7  # every nonempty subset of three items, each rejected once


def test_benders_like_continuous_rows(adapter):
    """min theta with theta >= (z - 3.3)^2 given lazily by tangents, z integer in [0, 10]: fractional
    coefficients, a continuous variable in the rows, tiny final violations. Optimum z = 3, 0.09."""
    b = ModelBuilder("benders")
    z = b.add_var("z", 0, 10, integer=True)
    theta = b.add_var("theta", 0, math.inf, cost=1.0)
    b.add_row([(z, 1), (theta, 0.0)], lower=0)
    model = b.build()

    def tangent(x):
        zv, tv = x[z], x[theta]
        f = (zv - 3.3) ** 2
        if tv >= f - 1e-9:
            return []
        g = 2 * (zv - 3.3)  # theta >= f + g (z - zv)  <=>  theta - g z >= f - g zv
        return [Cut((theta, z), (1.0, -g), lower=f - g * zv, kind="benders")]

    res = adapter.solve(model, OPTS, separator=tangent)
    assert res.status == Status.OPTIMAL, res.message
    assert res.x[z] == pytest.approx(3.0, abs=1e-6)
    assert res.objective == pytest.approx(0.09, abs=1e-6)
    assert res.lazy_rows_added >= 1


def test_time_limit_without_solution_is_clean(adapter):
    from uavbench.formulations.flow import StrongFlowFormulation
    from uavbench.instances.evaluation import Weights
    from uavbench.instances.generate import generate

    built = StrongFlowFormulation().build(generate(14, seed=3), Weights(1.0, 30.0))
    res = adapter.solve(built.model, SolveOptions(time_limit_s=0.01))
    assert res.status == Status.TIME_LIMIT, res.message
    assert res.solve_time_s < 5.0
    if res.x is None:
        assert res.objective is None


@pytest.mark.slow
def test_flow_model_matches_dp_and_no_good_rows(adapter):
    """The strong flow model at K = 7 agrees with the DP optimum; forbidding the two best arc patterns
    lazily gives the third best, as found by adding the same rows to the model up front."""
    from uavbench.formulations.dp import solve_dp
    from uavbench.formulations.flow import StrongFlowFormulation
    from uavbench.instances.evaluation import Weights, evaluate, relative_difference
    from uavbench.instances.generate import generate

    inst = generate(7, seed=3)
    w = Weights(1.0, 30.0)
    built = StrongFlowFormulation().build(inst, w)
    model = built.model
    res = adapter.solve(model, SolveOptions(time_limit_s=120, threads=1))
    assert res.status == Status.OPTIMAL, res.message
    ev = evaluate(inst, built.decode(res.x))
    dp_ev = evaluate(inst, solve_dp(inst, w))
    assert relative_difference(res.objective, w.cost(ev.energy_j, ev.aoi_sum_s)) < 1e-6
    assert relative_difference(res.objective, w.cost(dp_ev.energy_j, dp_ev.aoi_sum_s)) < 1e-6

    ints = np.flatnonzero(model.is_integer)

    def nogood(x):
        ones = [j for j in ints if x[j] > 0.5]
        coefs = tuple(1.0 if x[j] > 0.5 else -1.0 for j in ints)
        return Cut(tuple(int(j) for j in ints), coefs, upper=len(ones) - 1.0, kind="nogood")

    forbidden = [nogood(res.x)]
    second = adapter.solve(model.with_rows(forbidden), OPTS)
    forbidden.append(nogood(second.x))
    third = adapter.solve(model.with_rows(forbidden), OPTS)
    lazy = adapter.solve(model, OPTS, separator=lambda x: [c for c in forbidden if c.violation(x) > 0.5])
    assert lazy.status == Status.OPTIMAL, lazy.message
    assert relative_difference(lazy.objective, third.objective) < 1e-6
    assert max(c.violation(np.round(lazy.x)) for c in forbidden) == 0.0
    assert lazy.lazy_rows_added >= 2
