"""DFJ branch-and-cut (tsp-bc, energy-bc) against dp-tsp, dp and exhaustive enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from tests.enumeration import enumerate_optimum
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.formulations.tour_cuts import tour_problem
from uavbench.formulations.tsp_bc import improve_tour, nearest_neighbour, solve_tour
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance
from uavbench.solve import run_solve

ENERGY, AOI = Weights(1.0, 0.0), Weights(0.0, 1.0)


def random_instance(k: int, seed: int, kind: str):
    """Non-metric matrices: symmetric up to hover-like potentials, or fully asymmetric."""
    rng = np.random.default_rng(seed)
    n = k + 1
    e = rng.uniform(1.0, 100.0, (n, n))
    if kind == "potential":
        e = (e + e.T) / 2 + rng.uniform(0.0, 50.0, n)[:, None]
    t = rng.uniform(1.0, 10.0, (n, n))
    return make_instance(t, e, warn_triangle=False)


CASES = [
    generate(k, seed=k, layout=lay) for k, lay in ((1, "uniform"), (2, "clustered"), (5, "uniform"), (7, "clustered"))
]
CASES += [
    random_instance(k, s, kind)
    for k, s, kind in ((4, 1, "potential"), (6, 2, "asym"), (7, 3, "potential"), (5, 4, "asym"))
]


@pytest.mark.parametrize("inst", CASES, ids=lambda i: f"K{i.num_sensors}")
@pytest.mark.parametrize(("formulation", "mode"), [("tsp-bc", "single"), ("energy-bc", "multi")])
def test_agrees_with_enumeration_and_dp(inst, formulation, mode):
    res = run_solve(inst, formulation, "highs", weights=(1.0, 0.0), time_limit_s=60)
    assert res.status == "optimal", res.message
    assert res.checker["agrees"]
    assert res.energy_j == pytest.approx(enumerate_optimum(inst, ENERGY, mode), rel=1e-9)
    # the AoI breaks ties as the lexicographic dynamic program does (orientation, depot splits)
    lex = evaluate(inst, solve_dp(inst, ENERGY, AOI, mode))
    assert res.aoi_sum_s == pytest.approx(lex.aoi_sum_s, rel=1e-9)
    assert res.bound == pytest.approx(res.energy_j, rel=1e-9)  # bound reported when the request is energy


def test_agrees_with_dp_tsp_at_k12_and_reports_its_certificate():
    inst = generate(12, seed=4, layout="clustered")
    bc = run_solve(inst, "tsp-bc", "highs", weights=(1.0, 0.0))
    dp = run_solve(inst, "dp-tsp", None, weights=(1.0, 0.0))
    assert bc.status == dp.status == "optimal"
    assert bc.energy_j == pytest.approx(dp.energy_j, rel=1e-9)
    assert bc.extra["bc_status"] == "optimal" and bc.extra["bc_gap"] <= 1e-12
    assert set(bc.extra["cuts"]) == {"subtour_fractional", "subtour_integral", "blossom"}
    assert isinstance(bc.nodes, int)


def test_non_metric_multi_route_really_passes_through_the_depot():
    t = np.ones((5, 5))
    e = np.full((5, 5), 50.0)
    e[0, :] = e[:, 0] = 1.0  # every sensor-to-sensor leg is cheaper through the depot
    inst = make_instance(t, e, warn_triangle=False)
    res = run_solve(inst, "energy-bc", "highs", weights=(1.0, 0.0))
    assert res.status == "optimal" and len(res.trips) == 4  # the star
    assert res.energy_j == pytest.approx(enumerate_optimum(inst, ENERGY, "multi"))


@pytest.mark.parametrize("solver", ["cbc", "scip"])
def test_other_adapters_loop_or_take_lazy_rows(solver):
    adapter = get_solver(solver)
    probe = adapter.probe()
    assert probe.available, f"{solver} is a dependency of the project and must be installed: {probe.reason}"
    inst = generate(10, seed=5)
    problem = tour_problem(inst, "single")
    res = solve_tour(problem, adapter, SolveOptions(time_limit_s=60), incumbent=nearest_neighbour(problem.cost))
    ref = evaluate(inst, solve_dp(inst, ENERGY, AOI, "single")).energy_j
    assert res.status == "optimal"
    assert res.cost + problem.offset == pytest.approx(ref, rel=1e-9)


def test_time_limit_returns_the_incumbent_with_a_clear_status():
    inst = generate(60, seed=2)
    res = run_solve(inst, "tsp-bc", "highs", weights=(1.0, 0.0), time_limit_s=0.05)
    assert res.status in ("time_limit", "optimal")
    if res.status == "time_limit" and res.trips:
        assert res.checker["agrees"]


def test_improve_tour_never_worsens():
    problem = tour_problem(generate(30, seed=1), "single")
    start = nearest_neighbour(problem.cost)
    better = improve_tour(problem.cost, start)
    assert sorted(better) == list(range(1, 31))
    assert problem.tour_cost(better) <= problem.tour_cost(start) + 1e-9


def test_lp_rounds_between_mip_rounds_keep_the_optimum():
    # an asymmetric case whose first MIP answers have subtours: the LP cut rounds between the MIP
    # rounds run, and the tour still agrees with the exact dynamic program
    inst = random_instance(11, 1, "asym")
    problem = tour_problem(inst, "single")
    start = nearest_neighbour(problem.cost)
    res = solve_tour(problem, get_solver("highs"), SolveOptions(time_limit_s=120), incumbent=start)
    ref = evaluate(inst, solve_dp(inst, ENERGY, AOI, "single")).energy_j
    assert res.status == "optimal"
    assert int(res.stats["integral_cuts"]) > 0 and int(res.stats["tighten_lps"]) > 0
    assert res.cost + problem.offset == pytest.approx(ref, rel=1e-9)
    assert res.bound == pytest.approx(res.cost, rel=1e-9)
