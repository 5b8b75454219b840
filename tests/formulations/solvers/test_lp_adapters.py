"""The LP adapters behind the Benders subproblem (HiGHS, Clarabel, OSQP) on canonical LPs whose
primal and dual solutions are known by hand, and on infeasible LPs whose Farkas certificate must
prove infeasibility, all in the sign conventions of :class:`LPResult` (``c = A^T y + z``; ``y > 0``
prices a lower side, ``y < 0`` an upper side; a certificate has ``A^T y + z = 0`` and a positive
:func:`farkas_value`).

test_conformance.py runs two LPs through every adapter; these add ranged rows, free and negative
bounds, equality-only infeasibility, and the real Benders subproblem, for the three adapters the
Benders routes use. Interior-point and first-order answers are accepted to 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.formulations.benders_cuts import BendersData, Subproblem
from uavbench.formulations.model import ModelBuilder
from uavbench.formulations.solvers import SolveOptions, Status, get_solver
from uavbench.formulations.solvers.base import dual_objective, farkas_value
from uavbench.formulations.solvers.lponly import LpOnlyAdapter
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate

LP_SOLVERS = ["highs", "clarabel", "osqp"]
OPTS = SolveOptions(time_limit_s=30, threads=1)
TOL = 1e-6
INF = float("inf")


def adapter(name: str):
    a = get_solver(name)
    probe = a.probe()
    if not probe.available:  # all three are required dependencies of the project
        pytest.fail(f"required LP solver {name} unavailable: {probe.reason}")
    return a


def ranged_row():
    """min -x - 2y  s.t.  1 <= x + y <= 4,  -x + y <= 2,  x, y >= 0.

    Optimum x = 1, y = 3 (value -7) where the ranged row's upper side and the second row are tight:
    -1 = y1 - y2, -2 = y1 + y2 give y = (-1.5, -0.5), both upper sides; no bound active."""
    b = ModelBuilder("ranged_row")
    x = b.add_var("x", 0, INF, cost=-1)
    y = b.add_var("y", 0, INF, cost=-2)
    b.add_row([(x, 1), (y, 1)], lower=1, upper=4, name="ranged")
    b.add_row([(x, -1), (y, 1)], upper=2, name="slope")
    return b.build()


def free_and_negative_bound():
    """min 3x + y  s.t.  x + y = 2,  x - y <= 4,  -1 <= x <= 5,  y free.

    y = 2 - x makes the cost 2x + 2, so x sits at its lower bound -1, y = 3, value 0. The equality's
    dual is 1 (from y's column: 1 = y1), x's lower bound is priced 3 - 1 = 2; the inequality is slack."""
    b = ModelBuilder("free_and_negative_bound")
    x = b.add_var("x", -1, 5, cost=3)
    y = b.add_var("y", -INF, INF, cost=1)
    b.add_row([(x, 1), (y, 1)], 2, 2, name="sum")
    b.add_row([(x, 1), (y, -1)], upper=4, name="spread")
    return b.build()


def three_rows_one_slack():
    """min x + y + z  s.t.  x + y >= 2,  y + z >= 2,  x + z >= 2,  x + y + z <= 10,  x, y, z >= 0.

    By symmetry x = y = z = 1, value 3; each covering row's dual is 1/2 (1 = y_a + y_c and so on),
    the cap row is slack (dual 0)."""
    b = ModelBuilder("three_rows_one_slack")
    x = b.add_var("x", 0, INF, cost=1)
    y = b.add_var("y", 0, INF, cost=1)
    z = b.add_var("z", 0, INF, cost=1)
    b.add_row([(x, 1), (y, 1)], lower=2, name="xy")
    b.add_row([(y, 1), (z, 1)], lower=2, name="yz")
    b.add_row([(x, 1), (z, 1)], lower=2, name="xz")
    b.add_row([(x, 1), (y, 1), (z, 1)], upper=10, name="cap")
    return b.build()


def infeasible_equalities():
    """x + y = 1 and x + y = 3 with x, y free: certificate (-1, 1) up to scale, value 2."""
    b = ModelBuilder("infeasible_equalities")
    x = b.add_var("x", -INF, INF)
    y = b.add_var("y", -INF, INF)
    b.add_row([(x, 1), (y, 1)], 1, 1, name="one")
    b.add_row([(x, 1), (y, 1)], 3, 3, name="three")
    return b.build()


def infeasible_equality_and_bounds():
    """x + y = 3 with x, y in [0, 1]: the row priced 1 and both upper bounds -1 (value 1), up to scale."""
    b = ModelBuilder("infeasible_equality_and_bounds")
    x = b.add_var("x", 0, 1)
    y = b.add_var("y", 0, 1)
    b.add_row([(x, 1), (y, 1)], 3, 3, name="sum")
    return b.build()


@pytest.mark.parametrize("name", LP_SOLVERS)
@pytest.mark.parametrize(
    "case, x, value, row_duals, col_duals",
    [
        (ranged_row, [1.0, 3.0], -7.0, [-1.5, -0.5], [0.0, 0.0]),
        (free_and_negative_bound, [-1.0, 3.0], 0.0, [1.0, 0.0], [2.0, 0.0]),
        (three_rows_one_slack, [1.0, 1.0, 1.0], 3.0, [0.5, 0.5, 0.5, 0.0], [0.0, 0.0, 0.0]),
    ],
)
def test_known_primal_and_dual(name, case, x, value, row_duals, col_duals):
    model = case()
    res = adapter(name).solve_lp(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(value, abs=TOL)
    assert np.allclose(res.x, x, atol=TOL)
    assert np.allclose(res.row_duals, row_duals, atol=TOL)
    assert np.allclose(res.col_duals, col_duals, atol=TOL)
    assert np.allclose(model.matrix.T @ res.row_duals + res.col_duals, model.objective, atol=TOL)
    assert dual_objective(model, res.row_duals, res.col_duals) == pytest.approx(value, abs=TOL)


def _certificate(model, res):
    assert res.status == Status.INFEASIBLE, res.message
    rows = np.asarray(res.farkas_rows, dtype=float)
    cols = None if res.farkas_cols is None else np.asarray(res.farkas_cols, dtype=float)
    scale = float(np.abs(rows).max())
    assert scale > 0
    rows = rows / scale
    cols = None if cols is None else cols / scale
    if cols is not None:
        assert np.allclose(model.matrix.T @ rows + cols, 0.0, atol=TOL)
    assert farkas_value(model, rows, cols) > 1e-3
    return rows, cols


@pytest.mark.parametrize("name", LP_SOLVERS)
def test_farkas_certificate_of_equalities(name):
    model = infeasible_equalities()
    rows, cols = _certificate(model, adapter(name).solve_lp(model, OPTS))
    assert np.allclose(rows, [-1.0, 1.0], atol=TOL)
    assert farkas_value(model, rows, cols) == pytest.approx(2.0, abs=TOL)


@pytest.mark.parametrize("name", LP_SOLVERS)
def test_farkas_certificate_prices_bounds(name):
    model = infeasible_equality_and_bounds()
    rows, cols = _certificate(model, adapter(name).solve_lp(model, OPTS))
    assert rows == pytest.approx([1.0], abs=TOL)
    z = -(model.matrix.T @ rows) if cols is None else cols
    assert np.allclose(z, [-1.0, -1.0], atol=TOL)
    assert farkas_value(model, rows, cols) == pytest.approx(1.0, abs=TOL)


def _x_of(data: BendersData, trips_or_cycles: list[list[int]], closed: bool) -> np.ndarray:
    """0/1 arc vector: trips from and back to the depot, or (closed) cycles among sensors."""
    x = np.zeros(data.num_arcs)
    for seq in trips_or_cycles:
        path = [*seq, seq[0]] if closed else [0, *seq, 0]
        for a, b in zip(path, path[1:], strict=False):
            x[data.position[a, b]] = 1.0
    return x


@pytest.mark.parametrize("name", LP_SOLVERS)
def test_benders_subproblem_value_and_duals(name):
    """P5 at the x of known trips: its value is the weighted AoI sum the checker computes, and the
    duals satisfy c = A^T y + z with the dual objective equal to it (strong duality)."""
    instance = generate(5, seed=3)
    weights = Weights(1.0, 2.0)
    data = BendersData.of(instance, weights)
    trips = [[2, 5, 1], [4], [3]]
    expected = weights.aoi_sum * evaluate(instance, trips).aoi_sum_s
    for tight in (False, True):
        model = Subproblem(data, tight).model(_x_of(data, trips, closed=False))
        res = adapter(name).solve_lp(model, OPTS)
        assert res.status == Status.OPTIMAL, res.message
        rel = TOL * max(1.0, expected)
        assert res.objective == pytest.approx(expected, abs=rel)
        assert np.allclose(model.matrix.T @ res.row_duals + res.col_duals, model.objective, atol=rel)
        assert dual_objective(model, res.row_duals, res.col_duals) == pytest.approx(expected, abs=rel)


@pytest.mark.parametrize("name", LP_SOLVERS)
def test_benders_subproblem_with_subtour_is_certified_infeasible(name):
    """Sensors 2 and 4 on a cycle that misses the depot (Lemma 1): P5 has no flow, and the adapter's
    certificate proves it."""
    instance = generate(5, seed=3)
    data = BendersData.of(instance, Weights(1.0, 2.0))
    x = _x_of(data, [[1, 3], [5]], closed=False) + _x_of(data, [[2, 4]], closed=True)
    model = Subproblem(data, tight=False).model(x)
    _certificate(model, adapter(name).solve_lp(model, OPTS))


@pytest.mark.parametrize("name", ["clarabel", "osqp"])
def test_lp_only_adapters_refuse_what_they_cannot_do(name):
    a = adapter(name)
    assert isinstance(a, LpOnlyAdapter)
    b = ModelBuilder("one_binary")
    v = b.add_var("v", 0, 1, integer=True, cost=-1)
    b.add_row([(v, 1)], upper=1)
    integer_model = b.build()
    assert a.solve_lp(integer_model, OPTS).status == Status.NOT_APPLICABLE
    res = a.solve(integer_model, OPTS)
    assert res.status == Status.NOT_APPLICABLE and "integer" in res.message
    res = a.solve(ranged_row(), OPTS, separator=lambda values: [])
    assert res.status == Status.NOT_APPLICABLE and "lazy" in res.message
    # a continuous model goes through solve too, as its LP without duals
    res = a.solve(ranged_row(), OPTS)
    assert res.status == Status.OPTIMAL
    assert res.objective == pytest.approx(-7.0, abs=TOL)


@pytest.mark.parametrize("name", ["clarabel", "osqp"])
def test_lp_only_adapter_failure_is_a_result(name, monkeypatch):
    a = adapter(name)

    def broken(model, options):
        raise RuntimeError("solver exploded\nwith a second line")

    monkeypatch.setattr(a, "_solve_lp", broken)
    res = a.solve_lp(ranged_row(), OPTS)
    assert res.status == Status.ERROR
    assert "solver exploded" in res.message and "\n" not in res.message


@pytest.mark.parametrize("name", ["clarabel", "osqp"])
def test_inexactness_is_stated(name):
    res = adapter(name).solve_lp(three_rows_one_slack(), OPTS)
    assert res.status == Status.OPTIMAL
    assert res.extra.get("inexact") in (True, False)
