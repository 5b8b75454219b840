"""Tour costs (potentials, the depot shortcut of the multi-return mode) and the DFJ/blossom separation."""

from __future__ import annotations

import numpy as np

from uavbench.formulations.tour_cuts import (
    cut_value,
    symmetric_potentials,
    tour_problem,
    violated_blossoms,
    violated_subtours,
)
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance


def test_hover_energy_is_a_potential_and_the_rest_is_symmetric():
    inst = generate(9, seed=3)
    p = tour_problem(inst, "single")
    assert p.symmetric
    assert np.allclose(p.cost, p.cost.T)
    order = [3, 1, 4, 2, 9, 5, 8, 6, 7]
    stops = [0, *order, 0]
    energy = sum(inst.energy_j[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
    assert p.tour_cost(order) + p.offset == np.float64(energy) or abs(p.tour_cost(order) + p.offset - energy) < 1e-7


def test_asymmetric_matrix_has_no_potentials():
    m = np.array([[0.0, 1.0, 5.0], [2.0, 0.0, 1.0], [1.0, 9.0, 0.0]])
    assert symmetric_potentials(m, 1e-9) is None


def test_multi_mode_flies_through_the_depot_where_that_is_cheaper():
    t = np.ones((4, 4))
    e = np.array([[0, 1, 1, 1], [1, 0, 10, 10], [1, 10, 0, 10], [1, 10, 10, 0]], dtype=float)
    p = tour_problem(make_instance(t, e, warn_triangle=False), "multi")
    assert p.via_depot[1, 2] and p.cost[1, 2] == 2.0
    assert not tour_problem(make_instance(t, e, warn_triangle=False), "single").via_depot.any()


def _two_triangles():
    """Edges of two disjoint triangles {0,1,2} and {3,4,5} at 1 plus a 0.5 bridge pair: connected,
    every degree 2 or more, but x(delta({3,4,5})) = 1 < 2."""
    tails = np.array([0, 1, 0, 3, 4, 3, 2, 1])
    heads = np.array([1, 2, 2, 4, 5, 5, 3, 5])
    values = np.array([1, 1, 1, 1, 1, 1, 0.5, 0.5])
    return tails, heads, values


def test_fractional_min_cut_finds_the_known_violated_set():
    tails, heads, values = _two_triangles()
    sets = violated_subtours(6, tails, heads, values, directed=False)
    assert any(set(np.nonzero(s)[0]) == {3, 4, 5} for s in sets)
    assert all(v < 2 - 1e-6 for v in cut_value(np.array(sets), tails, heads, values, False))


def test_integral_subtours_are_the_components():
    tails = np.array([0, 1, 2, 3, 4, 5])
    heads = np.array([1, 2, 0, 4, 5, 3])
    sets = violated_subtours(6, tails, heads, np.ones(6), directed=True)
    assert [set(np.nonzero(s)[0]) for s in sets] == [{3, 4, 5}]


def test_a_tour_violates_nothing():
    n = 7
    tails = np.arange(n)
    heads = (tails + 1) % n
    assert violated_subtours(n, np.minimum(tails, heads), np.maximum(tails, heads), np.ones(n), directed=False) == []
    assert violated_subtours(n, tails, heads, np.ones(n), directed=True) == []


def test_directed_fractional_cut():
    # 0 -> 1 -> 2 -> 0 at 1; 3 <-> 4 cycle at 0.9 with 0.1 in from 2 and 0.1 out to 0
    tails = np.array([0, 1, 2, 3, 4, 2, 4])
    heads = np.array([1, 2, 0, 4, 3, 3, 0])
    values = np.array([1, 1, 0.9, 0.9, 0.9, 0.1, 0.1])
    sets = violated_subtours(5, tails, heads, values, directed=True)
    assert any(set(np.nonzero(s)[0]) == {3, 4} for s in sets)


def test_blossom_of_the_classic_fractional_2_matching():
    # two triangles at 1/2 joined by three edges at 1: the textbook point a blossom cuts off
    tails = np.array([0, 1, 0, 3, 4, 3, 0, 1, 2])
    heads = np.array([1, 2, 2, 4, 5, 5, 3, 4, 5])
    values = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1, 1, 1])
    assert violated_subtours(6, tails, heads, values, directed=False) == []
    found = violated_blossoms(6, tails, heads, values)
    assert found
    handle, teeth = found[0]
    assert len(teeth) == 3
    cross = handle[tails] != handle[heads]
    assert values[cross].sum() - 2 * values[teeth].sum() < 1 - len(teeth)
