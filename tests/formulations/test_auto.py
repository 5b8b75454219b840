"""``auto`` and the exact route it picks above the dp range (``position-rcf``) agree with ``dp``."""

from __future__ import annotations

import pytest

from uavbench.formulations.auto import BPC_MIN_K, DP_MAX_K, auto_route
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.position_rcf import solve_exact, surviving_arcs
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.formulations.walk_bound import lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.solve import run_solve


def cost(inst, weights, trips) -> float:
    ev = evaluate(inst, trips)
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


def test_rule():
    assert auto_route(1) == "dp" and auto_route(DP_MAX_K) == "dp"
    assert auto_route(DP_MAX_K + 1) == "position-rcf" and auto_route(200) == "position-rcf"
    inst = generate(20, seed=1)
    assert auto_route(20, Weights(1.0, 0.0), inst) == "energy-bc"
    assert auto_route(20, Weights(1.0, 1e-4), inst) == "position-bc"
    assert auto_route(20, Weights(1e-6, 1.0), inst) in ("position-bc", "position-rcf")
    big = generate(BPC_MIN_K, seed=1)
    assert auto_route(BPC_MIN_K, Weights(1.0, 0.0), big) == "energy-bc"
    assert auto_route(BPC_MIN_K, Weights(0.0, 1.0), big) == "bpc"
    assert auto_route(BPC_MIN_K, Weights(1.0, 1e-9), big) == "position-bc"  # lambda_eq near 0


def test_auto_above_bpc_min_k_agrees_with_position_rcf():
    """From BPC_MIN_K on, auto answers mid-range weights by bpc; position-rcf must agree."""
    inst = generate(BPC_MIN_K, seed=2)
    auto = run_solve(inst, "auto", "highs", lam=0.5, time_limit_s=120)
    rcf = run_solve(inst, "position-rcf", "highs", lam=0.5, time_limit_s=120)
    assert auto.status == "optimal" and rcf.status == "optimal" and auto.checker["agrees"]
    assert auto.extra["auto_route"] == "bpc"
    assert auto.objective == pytest.approx(rcf.objective, rel=1e-7)


@pytest.mark.parametrize("weights", [(1.0, 0.0), (1.0, 0.02)])
def test_auto_at_the_energy_end_agrees_with_dp(weights):
    inst = generate(13, seed=8)
    auto = run_solve(inst, "auto", "highs", weights=weights, time_limit_s=120)
    dp = run_solve(inst, "dp", None, weights=weights)
    assert auto.status == "optimal" and auto.extra["auto_route"] in ("energy-bc", "position-bc")
    assert auto.objective == pytest.approx(dp.objective, rel=1e-7)


@pytest.mark.parametrize(
    ("k", "seed", "objective"),
    [
        (6, 1, {"lam": 0.5}),
        (9, 2, {"weights": (1.0, 30.0)}),
        (12, 7, {"weights": (7e-6, 1.5e-4)}),
        (13, 3, {"weights": (7e-6, 1.5e-4)}),
        (14, 4, {"weights": (7e-6, 1.5e-4)}),
        (14, 5, {"weights": (3e-6, 2e-4)}),
        (14, 6, {"weights": (1e-5, 1e-3)}),
    ],
)
def test_auto_agrees_with_dp(k, seed, objective):
    inst = generate(k, seed=seed, layout="clustered" if seed % 2 else "uniform")
    auto = run_solve(inst, "auto", "highs", time_limit_s=120, **objective)
    dp = run_solve(inst, "dp", None, **objective)
    assert auto.status == "optimal", auto.message
    assert auto.checker["agrees"]
    if k <= DP_MAX_K:
        assert auto.extra["auto_route"] == "dp"
    else:
        assert auto.extra["auto_route"] == auto_route(k, Weights(*objective["weights"]), inst)
    assert auto.objective == pytest.approx(dp.objective, rel=1e-6, abs=1e-9)
    assert auto.bound <= dp.objective + 1e-6 * max(1.0, abs(dp.objective))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_position_rcf_with_the_milp_agrees_with_dp(seed):
    """Force the MILP step: a deliberately poor incumbent leaves a gap the bound cannot close."""
    inst = generate(12, seed=seed)
    weights = Weights(7e-6, 1.5e-4)
    poor = [[s] for s in inst.sensors]  # the star
    res = solve_exact(
        inst, weights, get_solver("highs"), SolveOptions(time_limit_s=60), incumbent=poor, heuristic_iterations=0
    )
    optimum = cost(inst, weights, solve_dp(inst, weights))
    assert res.status == "optimal"
    assert cost(inst, weights, res.trips) == pytest.approx(optimum, rel=1e-9)
    assert res.bound <= optimum * (1 + 1e-9)


def test_fixing_keeps_every_arc_of_a_solution_within_the_gap():
    inst = generate(10, seed=7)
    weights = Weights(7e-6, 1.5e-4)
    bound = lower_bound(inst, weights)
    optimum_trips = solve_dp(inst, weights)
    optimum = cost(inst, weights, optimum_trips)
    gap = optimum - bound.value + 1e-12
    tails, heads, pos, _ = surviving_arcs(inst, weights, bound.duals, gap)
    kept = set(zip(tails.tolist(), heads.tolist(), pos.tolist(), strict=True))
    for trip in optimum_trips:
        stops = [0, *trip, 0]
        for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)):
            assert (a, b, p) in kept
