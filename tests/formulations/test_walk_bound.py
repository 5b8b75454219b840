"""The q-route bound's pricing: the early stop of its layers never changes the Lagrangian value, its
duals price every walk non-negatively, and the bound stays below exact optima (exhaustive enumeration,
dp) at many weights including both ends and the smoothing the heuristic uses."""

from __future__ import annotations

import numpy as np
import pytest

from tests.enumeration import enumerate_optimum
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.heuristic import QROUTE_SMOOTHING, start_duals
from uavbench.formulations.walk_bound import MAX_COLUMNS_PER_ROUND, QRoutePricer, lagrangian_value, lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

#: both ends, the middle, and weights of the size of P2's at K = 200 (lambda 0.1, 0.5, 0.9)
WEIGHTS = [
    Weights(1.0, 0.0),
    Weights(0.0, 1.0),
    Weights(1e-5, 1e-3),
    Weights(6.9e-7, 1.8e-7),
    Weights(3.9e-7, 9.0e-7),
    Weights(7.7e-8, 1.6e-6),
]


def non_metric(seed: int, k: int):
    rng = np.random.default_rng(seed)
    e = rng.uniform(1, 10, (k + 1, k + 1))
    t = rng.uniform(1, 10, (k + 1, k + 1))
    return make_instance(e, t, warn_triangle=False)


def cost(inst, weights: Weights, trips) -> float:
    ev = evaluate(inst, trips)
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


def dual_vectors(pricer: QRoutePricer, rng: np.random.Generator) -> list[np.ndarray]:
    k = pricer.k
    star = np.array([pricer.walk_cost([j]) for j in range(1, k + 1)])
    return [np.zeros(k), star, 3 * star, rng.uniform(0, 2, k) * star, star * (rng.uniform(size=k) < 0.2) * 10]


@pytest.mark.parametrize(
    "inst",
    [generate(12, seed=1), generate(12, seed=2, layout="clustered"), non_metric(3, 10), generate(40, seed=4)],
    ids=["uniform12", "clustered12", "nonmetric10", "uniform40"],
)
def test_layer_stop_keeps_the_exact_least_ratio(inst):
    """price() stops its layers early; the least reduced cost per visit, min(0, r*), (hence L(u))
    must equal the one of the full dynamic program over all K layers, and its per-count values stay
    below the exact ones."""
    rng = np.random.default_rng(7)
    for weights in WEIGHTS:
        pricer = QRoutePricer(inst, weights)
        for u in dual_vectors(pricer, rng):
            best, _ = pricer.price(u)
            _layers, _closes, full = pricer._forward(u, lambda *_: False)
            exact = lagrangian_value(u, full)
            # the stop keeps min(0, r*) exactly: L(u) exact whenever some walk has a negative
            # reduced cost (every round of the column generation but the last), else sum(u)
            expected = min(exact, float(u.sum()))
            assert lagrangian_value(u, best) == pytest.approx(expected, rel=1e-12, abs=1e-12)
            assert np.all(best <= full + 1e-12 * np.abs(full).max())


@pytest.mark.parametrize("seed", range(3))
def test_bound_below_the_enumerated_optimum_at_every_weight(seed):
    inst = [generate(6, seed=seed), generate(6, seed=seed, layout="clustered"), non_metric(seed, 6)][seed]
    for weights in WEIGHTS:
        optimum = enumerate_optimum(inst, weights)
        pricer = QRoutePricer(inst, weights)
        star = [[j] for j in range(1, 7)]
        for kw in ({}, {"smoothing": QROUTE_SMOOTHING, "max_columns": MAX_COLUMNS_PER_ROUND}):
            lb = lower_bound(inst, weights, initial_duals=start_duals(pricer, star), **kw)
            assert lb.value is not None and lb.value <= optimum * (1 + 1e-9) + 1e-12, (weights, kw)


@pytest.mark.parametrize("weights", WEIGHTS[2:])
def test_bound_below_dp_and_its_duals_price_every_walk_nonnegatively(weights):
    inst = generate(10, seed=11, layout="clustered")
    optimum = cost(inst, weights, solve_dp(inst, weights))
    pricer = QRoutePricer(inst, weights)
    lb = lower_bound(inst, weights, smoothing=QROUTE_SMOOTHING, max_columns=MAX_COLUMNS_PER_ROUND)
    assert lb.converged and lb.value is not None and lb.duals is not None
    assert lb.value <= optimum * (1 + 1e-9)
    assert lb.value >= 0.9 * optimum  # useful, not only valid
    assert float(lb.duals.sum()) == pytest.approx(lb.value, rel=1e-9)
    _layers, _closes, full = pricer._forward(lb.duals, lambda *_: False)
    assert full.min() >= -1e-9 * abs(lb.value)


def test_time_limited_bound_is_valid_at_k_40():
    """Cut off far from convergence, at P2-sized weights near the energy end: still below the
    heuristic's answer (every round's L(u) is a valid bound)."""
    from uavbench.formulations.heuristic import HeuristicFormulation

    inst = generate(40, seed=5)
    weights = WEIGHTS[3]
    result = HeuristicFormulation(iterations=200, seed=0).solve(inst, weights, time_limit_s=20)
    pricer = QRoutePricer(inst, weights)
    for limit in (0.05, 0.3):
        lb = lower_bound(
            inst,
            weights,
            time_limit_s=limit,
            initial_duals=start_duals(pricer, result.trips),
            smoothing=QROUTE_SMOOTHING,
            max_columns=MAX_COLUMNS_PER_ROUND,
        )
        assert lb.value is not None and lb.value <= result.objective * (1 + 1e-9)
