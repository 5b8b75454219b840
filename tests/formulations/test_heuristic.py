"""The heuristic and its q-route lower bound: checker, dp optimum, determinism, bound validity."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from uavbench.formulations import get_formulation
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.heuristic import Arcs, HeuristicFormulation, Search, solve_heuristic, split_tour
from uavbench.formulations.position import PositionFormulation
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.formulations.walk_bound import QRoutePricer, lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance
from uavbench.solve import run_solve

LAMBDA_LIKE = Weights(7e-6, 1.5e-4)  # about what lambda = 0.5 gives on the default instances

CASES = [
    (generate(5, seed=1), Weights(1.0, 1.0)),
    (generate(6, seed=2, layout="clustered"), Weights(1e-5, 1e-3)),
    (generate(7, seed=3, depot="corner"), LAMBDA_LIKE),
    (generate(8, seed=4, data_mbit=(50.0, 900.0)), Weights(1e-4, 1e-5)),
    (generate(9, seed=5), LAMBDA_LIKE),
    (generate(10, seed=6, layout="clustered"), LAMBDA_LIKE),
    (generate(10, seed=7), Weights(0.0, 1.0)),
    (generate(11, seed=8), Weights(1.0, 0.0)),
    (generate(12, seed=9), LAMBDA_LIKE),
]


def cost(inst, weights, trips) -> float:
    ev = evaluate(inst, trips)
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


def test_split_is_optimal_over_all_cuts():
    inst = generate(7, seed=21)
    arcs = Arcs(inst, LAMBDA_LIKE)
    order = [3, 1, 7, 2, 6, 4, 5]
    value, trips = split_tour(arcs, order)
    best = np.inf
    for mask in range(1 << (len(order) - 1)):
        cuts = [i + 1 for i in range(len(order) - 1) if mask >> i & 1]
        bounds = [0, *cuts, len(order)]
        best = min(best, sum(arcs.trip_cost(order[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)))
    assert value == pytest.approx(best, rel=1e-12)
    assert value == pytest.approx(cost(inst, LAMBDA_LIKE, trips), rel=1e-12)
    assert [s for t in trips for s in t] == order


@pytest.mark.parametrize(("inst", "weights"), CASES)
def test_bound_le_optimum_le_heuristic_and_equal_on_small_k(inst, weights):
    result = HeuristicFormulation(iterations=300).solve(inst, weights, time_limit_s=60)
    optimum = cost(inst, weights, solve_dp(inst, weights))
    found = cost(inst, weights, result.trips)
    assert result.objective == pytest.approx(found, rel=1e-9)
    assert result.bound is not None
    tol = 1e-9 * max(1.0, abs(optimum))
    assert result.bound <= optimum + tol <= found + 2 * tol
    # on these small cases the search finds the optimum
    assert found == pytest.approx(optimum, rel=1e-9)


def test_same_seed_same_answer_and_other_seeds_valid():
    inst = generate(30, seed=31)
    first = solve_heuristic(inst, LAMBDA_LIKE, seed=3, iterations=150)
    again = solve_heuristic(inst, LAMBDA_LIKE, seed=3, iterations=150)
    assert first[0] == again[0] and first[1] == again[1]
    other = solve_heuristic(inst, LAMBDA_LIKE, seed=4, iterations=150)
    assert other[1] == pytest.approx(cost(inst, LAMBDA_LIKE, other[0]), rel=1e-9)


def test_search_state_stays_consistent():
    """After many ruin-and-recreate steps and local search, the incremental data (ages, prefix
    energies, trip costs) equal a recomputation, and every sensor is in exactly one trip."""
    inst = generate(40, seed=41, layout="clustered")
    arcs = Arcs(inst, LAMBDA_LIKE)
    _, trips = split_tour(arcs, list(range(1, 41)))
    search = Search(arcs, trips)
    rng = np.random.default_rng(0)
    search.local_search(rng)
    for _ in range(40):
        removed, touched = search.ruin(rng, 8)
        touched |= search.recreate(removed, rng)
        search.local_search(rng, {r for r in touched if search.trips[r]}, removed)
        assert sorted(s for t in search.trips for s in t) == list(range(1, 41))
        assert search.total == pytest.approx(arcs.solution_cost(search.solution()), rel=1e-9)
    fresh = Search(arcs, search.solution())
    for name in ("pos", "pred", "succ", "age", "cume", "sa"):
        assert np.allclose(getattr(search, name)[1:], getattr(fresh, name)[1:]), name


def test_matrix_only_instance_without_triangle_inequality():
    rng = np.random.default_rng(5)
    t = rng.uniform(1, 10, size=(8, 8))
    e = rng.uniform(1, 10, size=(8, 8))
    inst = make_instance(t, e, warn_triangle=False)
    weights = Weights(1.0, 0.3)
    result = HeuristicFormulation(iterations=200).solve(inst, weights, time_limit_s=60)
    optimum = cost(inst, weights, solve_dp(inst, weights))
    assert result.bound <= optimum * (1 + 1e-9)
    assert cost(inst, weights, result.trips) == pytest.approx(optimum, rel=1e-9)


def test_pipeline_reports_bound_and_gap():
    inst = generate(10, seed=51)
    result = run_solve(inst, "heuristic", None, lam=0.5, time_limit_s=10)
    assert result.status in ("optimal", "feasible")
    assert result.checker["agrees"]
    assert result.bound is not None and result.gap is not None
    dp = run_solve(inst, "dp", None, lam=0.5)
    assert result.bound <= dp.objective + 1e-9 and result.objective == pytest.approx(dp.objective, rel=1e-9)
    assert get_formulation("heuristic").info.mode == "multi"


def test_time_budget_is_respected_on_a_large_instance():
    inst = generate(120, seed=61)
    result = HeuristicFormulation().solve(inst, LAMBDA_LIKE, time_limit_s=3.0)
    assert result.solve_time_s < 3.0 + 1.5  # the budget plus one iteration and the LP's last round
    assert result.bound is not None and result.bound <= result.objective
    assert sorted(s for t in result.trips for s in t) == list(range(1, 121))


# -- the q-route bound -----------------------------------------------------------------------------


@pytest.mark.parametrize(("inst", "weights"), CASES[2:7])
def test_qroute_bound_without_2cycle_elimination_is_the_position_lp(inst, weights):
    model = PositionFormulation().build(inst, weights).model
    relaxed = replace(model, is_integer=np.zeros(model.num_vars, dtype=bool))
    lp = get_solver("highs").solve_lp(relaxed, SolveOptions())
    plain = lower_bound(inst, weights, two_cycle_free=False)
    strong = lower_bound(inst, weights)
    assert plain.converged and strong.converged
    assert plain.value == pytest.approx(lp.objective, rel=1e-6)
    optimum = cost(inst, weights, solve_dp(inst, weights))
    assert plain.value <= strong.value * (1 + 1e-9) <= optimum * (1 + 2e-9)


def test_subgradient_bound_is_valid():
    inst, weights = CASES[5]
    sub = lower_bound(inst, weights, use_lp=False, max_rounds=300)
    optimum = cost(inst, weights, solve_dp(inst, weights))
    assert sub.value is not None and sub.value <= optimum * (1 + 1e-9)


def test_arc_reduced_costs_match_enumeration():
    """Least reduced cost of a 2-cycle-free walk through each (arc, position), by brute force."""
    inst = generate(5, seed=71, layout="clustered")
    weights = Weights(1e-5, 1e-3)
    pricer = QRoutePricer(inst, weights)
    duals = lower_bound(inst, weights).duals
    assert duals is not None
    last, sensor_arcs, closing, departing = pricer.arc_reduced_costs(duals, gap=1e9)
    assert last == 5
    best: dict[tuple[int, int, int], float] = {}
    lowest = np.inf
    for size in range(1, last + 1):
        for walk in itertools.product(range(1, 6), repeat=size):
            if any(walk[i] == walk[i + 1] for i in range(size - 1)):
                continue
            if any(walk[i] == walk[i + 2] for i in range(size - 2)):
                continue
            rc = pricer.walk_cost(walk) - sum(duals[s - 1] for s in walk)
            lowest = min(lowest, rc)
            stops = [0, *walk, 0]
            for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)):
                best[a, b, p] = min(best.get((a, b, p), np.inf), rc)
    assert lowest >= -1e-9  # the duals price every walk non-negatively
    for (a, b, p), rc in best.items():
        mine = departing[b - 1] if a == 0 else closing[p - 1][a - 1] if b == 0 else sensor_arcs[p - 1][a - 1, b - 1]
        assert mine == pytest.approx(rc, abs=1e-12)


# -- issue 14: the whole range of weights, reproducibility, long trips -------------------------------

SWEEP = [
    Weights(1.0, 0.0),
    Weights(1.0, 1e-3),
    Weights(1.0, 0.05),
    Weights(1.0, 1.0),
    Weights(1e-3, 1.0),
    Weights(0.0, 1.0),
]


@pytest.mark.parametrize("seed", range(3))
def test_bound_le_dp_le_heuristic_across_the_weights_and_answers_checked(seed):
    inst = generate(8, seed=100 + seed, layout=("uniform", "clustered")[seed % 2])
    for weights in SWEEP:
        result = HeuristicFormulation(iterations=60, seed=seed).solve(inst, weights, time_limit_s=30)
        found = cost(inst, weights, result.trips)
        optimum = cost(inst, weights, solve_dp(inst, weights))
        assert result.objective == pytest.approx(found, rel=1e-9)
        tol = 1e-9 * max(1.0, abs(optimum))
        assert result.bound is not None
        assert result.bound <= optimum + tol <= found + 2 * tol, weights


def test_bound_valid_on_a_non_metric_matrix_at_both_ends():
    rng = np.random.default_rng(8)
    inst = make_instance(rng.uniform(1, 10, (9, 9)), rng.uniform(1, 10, (9, 9)), warn_triangle=False)
    for weights in (Weights(1.0, 0.0), Weights(0.0, 1.0), Weights(1.0, 0.2)):
        result = HeuristicFormulation(iterations=100).solve(inst, weights, time_limit_s=30)
        optimum = cost(inst, weights, solve_dp(inst, weights))
        assert result.bound <= optimum * (1 + 1e-9) <= cost(inst, weights, result.trips) * (1 + 2e-9)


@pytest.mark.parametrize("weights", [Weights(1.0, 0.0), LAMBDA_LIKE])
def test_an_iteration_budget_fixes_the_answer_whatever_the_clock(weights):
    """Given iterations, a tiny time limit (standing in for a loaded machine) gives the same answer as
    a generous one: the clock does not stop the search."""
    inst = generate(40, seed=9)
    tight = HeuristicFormulation(iterations=60, seed=5).solve(inst, weights, time_limit_s=0.01)
    loose = HeuristicFormulation(iterations=60, seed=5).solve(inst, weights, time_limit_s=60)
    assert tight.trips == loose.trips and tight.objective == loose.objective
    assert tight.extra["reproducible"] and tight.extra["stopped_by"] == "iterations"


def test_energy_end_uses_the_tour_engine_and_reports_a_tight_bound():
    inst = generate(60, seed=12)
    result = run_solve(inst, "heuristic", None, weights=(1.0, 0.0), time_limit_s=30, iterations=300, seed=1)
    assert result.checker["agrees"] and result.extra["tour_exact"]
    assert result.extra["bound_from"] == "tour"
    assert result.gap is not None and result.gap < 0.01  # hover makes the total gap small; flight about 1 %


def test_long_trip_granular_moves_keep_the_state_consistent():
    inst = generate(90, seed=13)
    weights = Weights(1e-5, 1e-6)  # near the energy end: one long trip
    arcs = Arcs(inst, weights)
    search = Search(arcs, [list(range(1, 91))])
    search.local_search(np.random.default_rng(0))
    assert search.total == pytest.approx(arcs.solution_cost(search.solution()), rel=1e-9)
    assert search.total < arcs.trip_cost(list(range(1, 91)))
    assert sorted(s for t in search.trips for s in t) == list(range(1, 91))


#: the paper's P2 weights at K = 200 are of this size (1 / energy range, 1 / (K * AoI range))
P2_LIKE = [Weights(6.9e-7, 1.8e-7), Weights(3.9e-7, 9.0e-7), Weights(7.7e-8, 1.6e-6), Weights(7.7e-7, 0.0)]


@pytest.mark.parametrize("seed", range(2))
def test_bound_valid_at_p2_sized_weights_against_dp(seed):
    """The bound (start duals, column cap, tour bound) stays below the DP optimum at weights as
    small as P2's, where absolute solver tolerances could otherwise matter."""
    inst = generate(8, seed=300 + seed, layout=("uniform", "clustered")[seed % 2])
    for weights in P2_LIKE:
        result = HeuristicFormulation(iterations=40, seed=seed).solve(inst, weights, time_limit_s=30)
        optimum = cost(inst, weights, solve_dp(inst, weights))
        assert result.bound is not None
        assert result.bound <= optimum * (1 + 1e-9) <= cost(inst, weights, result.trips) * (1 + 2e-9), weights
        assert result.bound >= 0.9 * optimum, weights  # useful, not only valid


def test_the_safety_clock_stops_an_iteration_budget_and_says_so(monkeypatch):
    import uavbench.formulations.heuristic as heuristic

    monkeypatch.setattr(heuristic, "SAFETY_FACTOR", 0.0)
    monkeypatch.setattr(heuristic, "SAFETY_MIN_S", 0.0)
    inst = generate(30, seed=4)
    result = HeuristicFormulation(iterations=10**6).solve(inst, LAMBDA_LIKE, time_limit_s=1.0)
    assert result.extra["stopped_by"] == "safety clock" and not result.extra["reproducible"]
    assert "not reproducible" in result.message
    assert sorted(s for t in result.trips for s in t) == list(range(1, 31))
