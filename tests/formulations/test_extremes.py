"""The exact lexicographic extremes at scale agree with the lexicographic dynamic program."""

from __future__ import annotations

import numpy as np
import pytest

from tests.enumeration import enumerate_points
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.extremes import aoi_extreme, energy_extreme
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

ENERGY, AOI = Weights(1.0, 0.0), Weights(0.0, 1.0)


def lex(inst, first, second):
    ev = evaluate(inst, solve_dp(inst, first, second, "multi"))
    return ev.energy_j, ev.aoi_sum_s


@pytest.mark.parametrize(
    ("k", "seed", "layout"), [(2, 1, "uniform"), (6, 2, "clustered"), (9, 3, "uniform"), (12, 4, "clustered")]
)
def test_both_ends_equal_the_dp(k, seed, layout):
    inst = generate(k, seed=seed, layout=layout)
    trips, stats = energy_extreme(inst, get_solver("highs"), SolveOptions(time_limit_s=60))
    ev = evaluate(inst, trips)
    e_ref, a_ref = lex(inst, ENERGY, AOI)
    assert ev.energy_j == pytest.approx(e_ref, rel=1e-9)
    assert ev.aoi_sum_s == pytest.approx(a_ref, rel=1e-9)
    assert stats["unique_up_to_orientation"] is True
    closed = aoi_extreme(inst)
    assert closed is not None
    ev = evaluate(inst, closed[0])
    e_ref, a_ref = lex(inst, AOI, ENERGY)
    assert ev.aoi_sum_s == pytest.approx(a_ref, rel=1e-9)
    assert ev.energy_j == pytest.approx(e_ref, rel=1e-9)


def test_collinear_sensors_beat_the_star_at_the_aoi_end():
    # depot 0, sensors on one ray: 2 lies exactly between 1 and the depot, so 1 -> 2 -> 0 costs no AoI
    xs = np.array([0.0, 2.0, 1.0, 5.0])
    t = np.abs(xs[:, None] - xs[None, :])
    e = 10.0 * t + 3.0 * (np.arange(4) > 0)[:, None]  # flight plus hover at the tail
    np.fill_diagonal(e, 0.0)
    inst = make_instance(t, e, warn_triangle=False)
    trips, stats = aoi_extreme(inst)
    assert not stats["star"]
    ev = evaluate(inst, trips)
    best = min(p for p in enumerate_points(inst) if p[1] <= min(q[1] for q in enumerate_points(inst)) + 1e-12)
    assert ev.avg_aoi_s == pytest.approx(best[1]) and ev.energy_j == pytest.approx(best[0])
    assert ev.energy_j < evaluate(inst, [[s] for s in inst.sensors]).energy_j


def test_time_matrix_without_the_triangle_inequality_is_left_to_the_milp():
    t = np.array([[0, 10, 1], [1, 0, 1], [10, 1, 0]], dtype=float)
    inst = make_instance(t, np.ones((3, 3)), warn_triangle=False)
    assert aoi_extreme(inst) is None


def test_tied_minimum_energy_tours_are_all_found():
    # a square with the depot at a corner: two tours of equal energy up to orientation are the
    # same tour; make a genuine tie with a symmetric layout (depot at the centre of a square)
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    inst = make_instance(d, d, warn_triangle=False)
    trips, stats = energy_extreme(inst, get_solver("highs"), SolveOptions(time_limit_s=60))
    ev = evaluate(inst, trips)
    e_ref, a_ref = lex(inst, ENERGY, AOI)
    assert ev.energy_j == pytest.approx(e_ref, rel=1e-9) and ev.aoi_sum_s == pytest.approx(a_ref, rel=1e-9)
    assert stats["tied_tours"] >= 2 and stats["unique_up_to_orientation"] is False
