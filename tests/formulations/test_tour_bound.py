"""The tour bound: valid (<= the exact optimum) at every weight, non-metric matrices included; tight
at the AoI end, and a Held-Karp 1-tree that is a minimum spanning tree."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import minimum_spanning_tree

from uavbench.formulations.dp import solve_dp
from uavbench.formulations.tour_bound import aoi_lower_bound, one_tree, tour_lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

WEIGHTS = [
    Weights(1.0, 0.0),
    Weights(0.0, 1.0),
    Weights(1.0, 1.0),
    Weights(1.0, 30.0),
    Weights(1e-5, 1e-3),
    Weights(1e-4, 1e-5),
]


def random_instance(seed: int, k: int) -> object:
    rng = np.random.default_rng(seed)
    return make_instance(rng.uniform(1, 10, (k + 1, k + 1)), rng.uniform(1, 10, (k + 1, k + 1)), warn_triangle=False)


def optimum(inst, weights: Weights) -> float:
    ev = evaluate(inst, solve_dp(inst, weights))
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


CASES = [
    generate(8, seed=s, layout=("uniform", "clustered")[s % 2], depot=("centre", "corner")[s // 2 % 2])
    for s in range(4)
]
CASES += [random_instance(s, 8) for s in range(4)]


@pytest.mark.parametrize("inst", CASES, ids=lambda i: getattr(i, "name", "matrix"))
def test_bound_is_at_most_the_dp_optimum_at_every_weight(inst):
    for weights in WEIGHTS:
        opt = optimum(inst, weights)
        bound = tour_lower_bound(inst, weights)
        assert bound.value <= opt * (1 + 1e-9) + 1e-12, (weights, bound.value, opt)


def test_bound_is_tight_at_both_ends_on_a_physical_instance():
    inst = generate(9, seed=11)
    # AoI end: the star is optimal under the triangle inequality and A_min is its value
    assert tour_lower_bound(inst, Weights(0.0, 1.0)).value == pytest.approx(optimum(inst, Weights(0.0, 1.0)), rel=1e-9)
    star = evaluate(inst, [[s] for s in range(1, 10)])
    assert aoi_lower_bound(inst) == pytest.approx(star.aoi_sum_s, rel=1e-12)
    # energy end: Held-Karp is within a few per cent of the flight part here, far better than the q-route LP
    e_opt = optimum(inst, Weights(1.0, 0.0))
    assert tour_lower_bound(inst, Weights(1.0, 0.0)).value >= 0.99 * e_opt


def test_one_tree_is_a_spanning_tree_plus_two_depot_edges():
    rng = np.random.default_rng(3)
    w = rng.uniform(1, 5, (12, 12))
    w = (w + w.T) / 2
    np.fill_diagonal(w, np.inf)
    value, deg = one_tree(w)
    sub = w[1:, 1:].copy()
    np.fill_diagonal(sub, 0)
    mst = float(minimum_spanning_tree(sub).sum())
    assert value == pytest.approx(mst + float(np.sort(w[0, 1:])[:2].sum()), rel=1e-12)
    assert deg.sum() == 2 * 12 and deg[0] == 2


@pytest.mark.parametrize("inst", CASES[:2] + CASES[4:6], ids=lambda i: getattr(i, "name", "matrix"))
def test_ceiling_is_above_the_tour_bound_for_any_trips(inst):
    """The heuristic skips the tour bound when another bound reaches its ceiling: the ceiling must
    be at least the tour bound, whatever trips it is computed from."""
    from uavbench.formulations.tour_bound import tour_bound_ceiling

    rng = np.random.default_rng(5)
    k = inst.num_sensors
    for weights in WEIGHTS:
        bound = tour_lower_bound(inst, weights).value
        for _ in range(3):
            order = [int(s) for s in rng.permutation(np.arange(1, k + 1))]
            cuts = sorted(rng.choice(np.arange(1, k), size=2, replace=False))
            trips = [order[: cuts[0]], order[cuts[0] : cuts[1]], order[cuts[1] :]]
            assert tour_bound_ceiling(inst, weights, trips) >= bound * (1 - 1e-12) - 1e-12
