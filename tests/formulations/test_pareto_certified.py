"""The certified front: upper set from the checker, lower bound set below every exact point, gap."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_certified import (
    bpc_weighted,
    branch_and_cut_energy_end,
    certified_front,
    hv_lower,
    hv_upper,
    lower_boundary,
)
from uavbench.formulations.solvers import get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate, paper_instance


def test_lower_boundary_of_hand_made_halfplanes() -> None:
    # E >= 1, A >= 1, E + A >= 4, 2E + A >= 6 (normal form w_E E + w_A A >= b)
    hp = [(1.0, 0.0, 1.0), (0.0, 1.0, 1.0), (1.0, 1.0, 4.0), (2.0, 1.0, 6.0)]
    verts = lower_boundary(hp)
    # by hand: at E = 1 the binding line is 2E + A >= 6 -> A = 4; it meets E + A = 4 at E = 2, A = 2;
    # E + A = 4 meets A = 1 at E = 3
    np.testing.assert_allclose(verts, [(1.0, 4.0), (2.0, 2.0), (3.0, 1.0)])


def test_hypervolumes_of_a_hand_made_case() -> None:
    ext = {"e_min": 0.0, "a_max": 1.0, "e_max": 1.0, "a_min": 0.0}
    # the ideal corner alone: the whole reference box 1.1 x 1.1
    assert hv_lower([(0.0, 0.0)], ext) == pytest.approx(1.21)
    # the two ends: a staircase of area 1.1 * 0.1 + 0.1 * 1.1 + 1 * 0.1... by hand: 1.21 - 1.0 = 0.21
    assert hv_upper(np.array([(0.0, 1.0), (1.0, 0.0)]), ext) == pytest.approx(0.21)
    # the line from (0, 1) to (1, 0): the box less the triangle below it, 1.21 - 0.5
    assert hv_lower([(0.0, 1.0), (1.0, 0.0)], ext) == pytest.approx(0.71)


@pytest.mark.parametrize("inst", [generate(7, seed=3), paper_instance(8, seed=1)], ids=["uniform-k7", "paper-k8"])
def test_lower_bound_set_is_never_above_an_exact_point(inst) -> None:
    k = inst.num_sensors
    exact = build_front(inst, "pareto-dp", "dp").objective_array()
    cf = certified_front(inst, 6.0, adapter=get_solver("highs"))
    assert cf.halfplanes and cf.lower_bound_set
    for we, wa, b in cf.halfplanes:  # every half-plane holds at every exact point
        assert np.all(we * exact[:, 0] + wa * exact[:, 1] * k >= b - 1e-9 * abs(b))
    verts = np.array(cf.lower_bound_set)
    for e, a in exact:  # and the boundary passes below (or through) each exact point
        assert e >= verts[0, 0] * (1 - 1e-12)
        below = np.interp(e, verts[:, 0], verts[:, 1])
        assert a >= below * (1 - 1e-9)
    # the upper set: checked, non-dominated, and no better than the exact front
    for p in cf.points:
        ev = evaluate(inst, p.trips)
        assert ev.energy_j == pytest.approx(p.energy, rel=1e-12)
        assert np.any((exact[:, 0] <= p.energy * (1 + 1e-9)) & (exact[:, 1] <= p.aoi_sum / k * (1 + 1e-9)))
    assert cf.hv_gap is not None and 0.0 <= cf.hv_gap < 1.0
    assert cf.hv_upper <= cf.hv_lower
    # hv_gap is the one the returned sets give
    pts = np.array([(p.energy, p.aoi_sum / k) for p in cf.points])
    hu, hl = hv_upper(pts, cf.extremes), hv_lower(cf.lower_bound_set, cf.extremes)
    assert cf.hv_gap == pytest.approx((hl - hu) / hl, rel=1e-12)


def test_energy_end_bound_is_below_the_exact_minimum_energy_and_its_route_attains_it() -> None:
    inst = paper_instance(10, seed=4)
    exact = build_front(inst, "pareto-dp", "dp").objective_array()
    got = branch_and_cut_energy_end(inst, 30.0, get_solver("highs"))
    assert got is not None
    bound, trips = got
    assert bound <= exact[:, 0].min()
    assert trips is not None and evaluate(inst, trips).energy_j == pytest.approx(exact[:, 0].min(), rel=1e-9)


@pytest.mark.parametrize("ratio", [0.5, 20.0, 500.0])
def test_bpc_half_plane_holds_at_every_exact_point(ratio: float) -> None:
    inst = paper_instance(9, seed=2)
    k = inst.num_sensors
    exact = build_front(inst, "pareto-dp", "dp").objective_array()
    w = Weights(1.0, ratio)
    got = bpc_weighted(inst, w, 30.0, get_solver("highs"))
    assert got is not None
    trips, bound = got
    values = w.energy * exact[:, 0] + w.aoi_sum * exact[:, 1] * k
    assert bound <= values.min() * (1 + 1e-9)
    ev = evaluate(inst, trips)  # bpc finishes here: its point is a weighted optimum
    assert w.energy * ev.energy_j + w.aoi_sum * ev.aoi_sum_s == pytest.approx(values.min(), rel=1e-7)
    assert bound == pytest.approx(values.min(), rel=1e-6)
