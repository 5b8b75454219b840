"""Tests specific to the Gurobi (matrix API) and Pyomo-HiGHS (modelling layer) adapters.

All on real solvers.

Gurobi is optional: its tests skip with the probe's reason when it is missing or unlicensed. The
pip wheel's licence is size-limited, and a model above it must give one clear message.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tests.reference_data import BENDERS_CASE
from uavbench.formulations.model import INF, Cut, LinearModel, ModelBuilder
from uavbench.formulations.solvers import SolveOptions, Status, get_solver

OPTS = SolveOptions(time_limit_s=30, threads=1)
REFERENCE = str(BENDERS_CASE)
REFERENCE_OPTIMUM = 895.2498744759


def gurobi():
    adapter = get_solver("gurobi")
    probe = adapter.probe()
    if not probe.available:
        pytest.skip(f"optional solver gurobi unavailable: {probe.reason}")
    return adapter


def pyomo_highs():
    adapter = get_solver("pyomo-highs")
    probe = adapter.probe()
    assert probe.available, probe.reason  # a required solver
    return adapter


def knapsack(constant: float = 0.0) -> LinearModel:
    b = ModelBuilder("knapsack")
    a_ = b.add_var("a", 0, 1, integer=True, cost=-5)
    b_ = b.add_var("b", 0, 1, integer=True, cost=-4)
    c_ = b.add_var("c", 0, 1, integer=True, cost=-3)
    b.add_row([(a_, 2), (b_, 3), (c_, 1)], upper=5)
    return b.build(objective_constant=constant)


def wide_model(num_vars: int, num_rows: int) -> LinearModel:
    """min sum x, x_j >= 1 on the first num_rows columns (one row each): value num_rows."""
    b = ModelBuilder(f"wide{num_vars}x{num_rows}")
    cols = [b.add_var(f"x{j}", 0, 10, cost=1) for j in range(num_vars)]
    for r in range(num_rows):
        b.add_row([(cols[r % num_vars], 1)], lower=1)
    return b.build()


def tsp(n: int, seed: int) -> tuple[LinearModel, dict[int, tuple[int, int]], float]:
    """Symmetric TSP with degree rows only (subtours left to a separator), brute-force optimum."""
    rng = np.random.default_rng(seed)
    # two far-apart clusters: the degree rows alone pick one cycle per cluster, a subtour pair
    pts = rng.uniform(0, 10, size=(n, 2)) + np.where(np.arange(n) < n // 2, 0.0, 100.0)[:, None]
    dist = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    b = ModelBuilder("tsp")
    edge = {}
    for i, j in itertools.combinations(range(n), 2):
        edge[b.add_var(f"x_{i}_{j}", 0, 1, integer=True, cost=float(dist[i, j]))] = (i, j)
    for k in range(n):
        b.add_row([(v, 1.0) for v, (i, j) in edge.items() if k in (i, j)], 2, 2, name=f"deg{k}")
    best = min(
        sum(dist[t[a], t[(a + 1) % n]] for a in range(n))
        for t in ((0, *p) for p in itertools.permutations(range(1, n)))
    )
    return b.build(), edge, float(best)


def subtour_separator(edge: dict[int, tuple[int, int]], n: int, seen: list[np.ndarray]):
    def separate(x: np.ndarray) -> list[Cut]:
        seen.append(x.copy())
        parent = list(range(n))

        def find(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for v, (i, j) in edge.items():
            if x[v] > 0.5:
                parent[find(i)] = find(j)
        comps: dict[int, list[int]] = {}
        for k in range(n):
            comps.setdefault(find(k), []).append(k)
        if len(comps) == 1:
            return []
        cuts = []
        for members in comps.values():
            inside = [v for v, (i, j) in edge.items() if i in members and j in members]
            cuts.append(Cut(tuple(inside), (1.0,) * len(inside), upper=len(members) - 1, kind="subtour"))
        return cuts

    return separate


def routing_case():
    from uavbench.formulations.dp import solve_dp
    from uavbench.formulations.flow import StrongFlowFormulation
    from uavbench.instances.evaluation import Weights, evaluate
    from uavbench.instances.generate import generate

    inst = generate(7, seed=3)
    w = Weights(1.0, 30.0)
    ev = evaluate(inst, solve_dp(inst, w))
    return inst, w, StrongFlowFormulation().build(inst, w), w.cost(ev.energy_j, ev.aoi_sum_s)


def check_routing(res, case) -> None:
    from uavbench.instances.evaluation import evaluate

    inst, w, built, dp = case
    assert res.status == Status.OPTIMAL, res.message
    ev = evaluate(inst, built.decode(res.x))
    assert w.cost(ev.energy_j, ev.aoi_sum_s) == pytest.approx(dp, rel=1e-6)
    assert res.objective == pytest.approx(dp, rel=1e-6)
    assert res.bound is not None and res.bound <= res.objective * (1 + 1e-6)


# ---------------------------------------------------------------------------------------- Gurobi
def test_gurobi_probe_reports_missing_package(monkeypatch):
    from uavbench.formulations.solvers.gurobi import GurobiAdapter

    adapter = GurobiAdapter()

    def no_gurobipy():
        raise ModuleNotFoundError("No module named 'gurobipy'")

    monkeypatch.setattr(adapter, "_import", no_gurobipy)
    probe = adapter.probe()
    assert not probe.available
    assert "gurobipy" in probe.reason and "\n" not in probe.reason


def test_gurobi_probe_reports_licence_failure(monkeypatch):
    """With gurobipy present but no licence, the probe's reason is the licence message (one line)."""
    pytest.importorskip("gurobipy", reason="optional package gurobipy is not installed (the probe stops at the import)")
    from uavbench.formulations.solvers.gurobi import GurobiAdapter

    adapter = GurobiAdapter()

    def no_licence():
        raise RuntimeError("No Gurobi license found (user x, host y)")

    monkeypatch.setattr(adapter, "_environment", no_licence)
    probe = adapter.probe()
    assert not probe.available and "license" in probe.reason and "\n" not in probe.reason


def test_gurobi_licence_refuses_k40_flow_model_with_one_message():
    from uavbench.formulations.flow import StrongFlowFormulation
    from uavbench.instances.evaluation import Weights
    from uavbench.instances.generate import generate

    adapter = gurobi()
    if not adapter.licence_size_limited():
        pytest.skip("this Gurobi licence is not size-limited")
    model = StrongFlowFormulation().build(generate(40, seed=3), Weights(1.0, 30.0)).model
    reason = adapter.can_solve(model)
    assert reason is not None and "size-limited licence refuses this model" in reason
    assert f"{model.num_vars} variables" in reason
    res = adapter.solve(model, OPTS)
    assert res.status == Status.NOT_APPLICABLE
    assert res.message == reason and not res.has_solution


def test_gurobi_licence_error_from_optimize_is_one_message(monkeypatch):
    """If the up-front size check lets a too-large model through, Gurobi's error 10010 at optimize()
    still becomes the same single message, not an exception."""
    import uavbench.formulations.solvers.gurobi as mod

    adapter = gurobi()
    if not adapter.licence_size_limited():
        pytest.skip("this Gurobi licence is not size-limited")
    monkeypatch.setattr(mod, "SIZE_LIMIT_VARS", 10**9)
    monkeypatch.setattr(mod, "SIZE_LIMIT_ROWS", 10**9)
    model = wide_model(2001, 10)
    assert adapter.can_solve(model) is None
    res = adapter.solve(model, OPTS)
    assert res.status == Status.NOT_APPLICABLE, res.message
    assert "size-limited licence refuses this model (2001 variables, 10 rows" in res.message


def test_gurobi_licence_limit_is_inclusive():
    adapter = gurobi()
    model = wide_model(2000, 2000)
    assert adapter.can_solve(model) is None
    res = adapter.solve(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(2000.0)
    if adapter.licence_size_limited():
        assert "2001 rows" in (adapter.can_solve(wide_model(2000, 2001)) or "")


def test_gurobi_routing_model_matches_dp():
    check_routing(gurobi().solve(routing_case()[2].model, OPTS), routing_case())


def test_gurobi_lazy_subtour_cuts_find_the_tour():
    adapter = gurobi()
    n = 8
    model, edge, best = tsp(n, seed=5)
    seen: list[np.ndarray] = []
    res = adapter.solve(model, OPTS, separator=subtour_separator(edge, n, seen))
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(best, rel=1e-9)
    assert seen and all(np.array_equal(x, np.round(x)) for x in seen)  # rounded before separating
    assert res.lazy_rows_added >= 2  # at least the two clusters' subtours were cut
    assert subtour_separator(edge, n, [])(np.round(res.x)) == []  # the answer is one tour


def test_gurobi_separator_exception_is_an_error_not_a_crash():
    def broken(x):
        raise ValueError("separator bug")

    res = gurobi().solve(knapsack(), OPTS, separator=broken)
    assert res.status == Status.ERROR
    assert "separator bug" in res.message and "\n" not in res.message


def test_gurobi_constant_in_objective_and_bound():
    res = gurobi().solve(knapsack(constant=10.0), OPTS)
    assert res.objective == pytest.approx(1.0) and res.bound == pytest.approx(1.0)


def test_gurobi_time_limit_zero_and_unbounded():
    adapter = gurobi()
    res = adapter.solve(knapsack(), SolveOptions(time_limit_s=0.0))
    assert res.status == Status.TIME_LIMIT and res.message
    b = ModelBuilder("unbounded")
    x = b.add_var("x", 0, INF, integer=True, cost=-1)
    y = b.add_var("y", 0, INF, cost=-1)
    b.add_row([(x, 1), (y, -1)], upper=1)
    assert adapter.solve(b.build(), OPTS).status == Status.UNBOUNDED


def test_gurobi_mip_start_is_passed():
    adapter = gurobi()
    start = np.array([1.0, 0.0, 1.0])
    m, x = adapter._build(knapsack(), SolveOptions(mip_start=start))
    try:
        assert np.array_equal(np.asarray(x.Start), start)
    finally:
        m.dispose()
    res = adapter.solve(knapsack(), SolveOptions(mip_start=start))
    assert res.status == Status.OPTIMAL and res.objective == pytest.approx(-9.0)


def test_gurobi_ranged_and_free_rows():
    b = ModelBuilder("ranged")
    x = b.add_var("x", -INF, INF, cost=1)
    y = b.add_var("y", 0, 5, cost=-1)
    b.add_row([(x, 1), (y, 1)], 2, 4)  # ranged: two Gurobi rows
    b.add_row([(x, 1)])  # free: dropped
    res = gurobi().solve(b.build(objective_constant=3), OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-5.0) and np.allclose(res.x, [-3, 5])


# ----------------------------------------------------------------------------------- Pyomo-HiGHS
def test_pyomo_routing_model_matches_dp():
    check_routing(pyomo_highs().solve(routing_case()[2].model, OPTS), routing_case())


def test_pyomo_reference_instance_optimum():
    from uavbench.formulations.flow import StrongFlowFormulation
    from uavbench.instances.evaluation import Weights
    from uavbench.instances.fileformat import import_coefficients

    inst = import_coefficients(f"{REFERENCE}/T_coef.dat", f"{REFERENCE}/E_coef.dat")
    model = StrongFlowFormulation().build(inst, Weights(1, 1)).model
    res = pyomo_highs().solve(model, OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(REFERENCE_OPTIMUM, rel=1e-9)
    assert res.nodes is not None and res.nodes >= 0
    assert res.build_time_s > 0 and res.solve_time_s > 0
    assert {"pyomo_solve_overhead_s", "pyomo_load_s"} <= set(res.extra)


def test_pyomo_translation_keeps_the_direct_lp():
    """Columns in the model's order, same bounds, costs, rows and matrix as highs.py passes, so that
    the two routes run the same search and their time difference is the modelling layer's."""
    import highspy
    import pyomo.core.expr as expr_mod
    import pyomo.environ as pyo
    import scipy.sparse as sp
    from pyomo.contrib.solver.solvers.highs import Highs

    from uavbench.formulations.solvers.pyomo_highs import _pyomo_model, _translate

    model = routing_case()[2].model
    pm, empty = _pyomo_model(pyo, expr_mod, model)
    assert empty == []
    opt = Highs()
    _translate(opt, pm)
    lp = opt._solver_model.getLp()  # the highspy.Highs object Pyomo loaded (internal attribute)
    assert (lp.num_col_, lp.num_row_) == (model.num_vars, model.num_rows)
    assert np.allclose(lp.col_cost_, model.objective)
    assert np.array_equal(lp.col_lower_, model.lb) and np.array_equal(lp.col_upper_, model.ub)
    assert np.array_equal(lp.row_lower_, model.row_lower) and np.array_equal(lp.row_upper_, model.row_upper)
    a = lp.a_matrix_
    cls = sp.csr_matrix if a.format_ == highspy.MatrixFormat.kRowwise else sp.csc_matrix
    mat = cls((a.value_, a.index_, a.start_), shape=(lp.num_row_, lp.num_col_))
    assert abs(mat - model.matrix).max() == 0


def test_pyomo_separator_not_applicable():
    res = pyomo_highs().solve(knapsack(), OPTS, separator=lambda x: [])
    assert res.status == Status.NOT_APPLICABLE and "lazy" in res.message


def test_pyomo_constant_in_objective_and_bound():
    res = pyomo_highs().solve(knapsack(constant=10.0), OPTS)
    assert res.objective == pytest.approx(1.0) and res.bound == pytest.approx(1.0)


def test_pyomo_time_limit_zero():
    res = pyomo_highs().solve(routing_case()[2].model, SolveOptions(time_limit_s=0.0))
    assert res.status == Status.TIME_LIMIT, res.message
    if res.has_solution:
        assert res.objective is not None


def test_pyomo_unmentioned_column_empty_and_free_rows():
    """A column no row or objective mentions still gets a value; an empty row is kept out of Pyomo
    (which rejects constant constraints) and decides feasibility itself."""
    b = ModelBuilder("odd")
    x = b.add_var("x", 1, 4, integer=True, cost=1)
    b.add_var("lonely", 2, 3)
    b.add_row([(x, 1)], lower=2)
    b.add_row([], -1, 1)  # empty, satisfied by 0
    b.add_row([(x, 1)])  # free
    res = pyomo_highs().solve(b.build(objective_constant=0.5), OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(2.5)
    assert res.x[0] == pytest.approx(2.0) and 2.0 <= res.x[1] <= 3.0
    b.add_row([], lower=1)  # empty and excludes 0
    res = pyomo_highs().solve(b.build(), OPTS)
    assert res.status == Status.INFEASIBLE


def test_pyomo_exception_becomes_one_line_error(monkeypatch):
    import uavbench.formulations.solvers.pyomo_highs as mod

    def boom(*args):
        raise RuntimeError("translation failed\nsecond line")

    monkeypatch.setattr(mod, "_pyomo_model", boom)
    res = pyomo_highs().solve(knapsack(), OPTS)
    assert res.status == Status.ERROR and res.message == "pyomo-highs: RuntimeError: translation failed"


@pytest.mark.parametrize("name", ["gurobi", "pyomo-highs"])
def test_lp_bound_equals_objective(name):
    adapter = gurobi() if name == "gurobi" else pyomo_highs()
    b = ModelBuilder("lp")
    x = b.add_var("x", 0, 10, cost=-1)
    y = b.add_var("y", 0, 10, cost=-2)
    b.add_row([(x, 1), (y, 1)], upper=3.5)
    res = adapter.solve(b.build(objective_constant=1.0), OPTS)
    assert res.status == Status.OPTIMAL, res.message
    assert res.objective == pytest.approx(-6.0) and res.bound == pytest.approx(-6.0)
    assert res.nodes == 0
    assert math.isfinite(res.build_time_s)
