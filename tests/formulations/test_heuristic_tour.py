"""The closed-tour engine: exact symmetrisation, consistent incremental cost, optimal on small tours,
deterministic for a seed."""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest

from uavbench.formulations.heuristic_tour import TourSearch, improve_tour, symmetrise, tour_cost
from uavbench.instances.generate import generate


def test_symmetrise_is_exact_on_physical_energy_and_flags_other_matrices():
    inst = generate(12, seed=4, layout="clustered")
    energy = np.asarray(inst.energy_j, dtype=float)
    sym, err = symmetrise(energy)
    assert err <= 1e-9 * energy.max()
    rng = np.random.default_rng(0)
    for _ in range(20):
        tour = [0, *rng.permutation(np.arange(1, 13)).tolist()]
        assert tour_cost(sym, tour) == pytest.approx(tour_cost(energy, tour), rel=1e-12)
    _, err = symmetrise(rng.uniform(1, 10, (8, 8)))
    assert err > 1e-3


@pytest.mark.parametrize("lin_kernighan", [False, True])
def test_incremental_cost_and_positions_stay_consistent_over_kicks(lin_kernighan):
    inst = generate(50, seed=5)
    sym, _ = symmetrise(np.asarray(inst.energy_j, dtype=float))
    search = TourSearch(sym, list(range(51)), lin_kernighan=lin_kernighan)
    search.optimise()
    rng = random.Random(1)
    for _ in range(150):
        search.kick(rng)
        search.local_search()
        assert search.cost == pytest.approx(tour_cost(sym, search.tour), rel=1e-9)
        assert sorted(search.tour) == list(range(51))
        assert all(search.pos[v] == i for i, v in enumerate(search.tour))


@pytest.mark.parametrize("seed", range(5))
def test_finds_the_optimal_tour_of_small_random_symmetric_matrices(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, (9, 2))
    dist = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    if seed % 2:
        dist = dist + rng.uniform(0, 30, (9, 9))
        dist = (dist + dist.T) / 2  # symmetric, no longer metric
    best = min(tour_cost(dist, [0, *p]) for p in itertools.permutations(range(1, 9)))
    tour, cost, _ = improve_tour(dist, list(range(9)), iterations=300, seed=seed)
    assert cost == pytest.approx(best, rel=1e-9)
    assert sorted(tour) == list(range(9))


def test_same_seed_same_tour():
    inst = generate(60, seed=6)
    sym, _ = symmetrise(np.asarray(inst.energy_j, dtype=float))
    first = improve_tour(sym, list(range(61)), iterations=200, seed=3)
    again = improve_tour(sym, list(range(61)), iterations=200, seed=3)
    assert first == again
