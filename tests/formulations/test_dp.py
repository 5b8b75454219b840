"""The dynamic program against exhaustive enumeration (K <= 6) on many objectives."""

import pytest

from tests.enumeration import enumerate_optimum, enumerate_points
from uavbench.formulations.base import FormulationError
from uavbench.formulations.dp import solve_dp
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

CASES = [
    (generate(4, seed=0), Weights(1.0, 1.0)),
    (generate(5, seed=1, layout="clustered"), Weights(1.0, 50.0)),
    (generate(6, seed=2), Weights(0.001, 1.0)),
    (generate(6, seed=3, depot="corner"), Weights(1.0, 0.0)),
    (generate(6, seed=4, data_mbit=(50.0, 900.0)), Weights(0.0, 1.0)),
    (
        make_instance(
            [[0, 3, 9, 2], [1, 0, 4, 8], [7, 2, 0, 6], [3, 5, 1, 0]],
            [[0, 5, 1, 4], [2, 0, 3, 9], [8, 1, 0, 2], [6, 7, 2, 0]],
            warn_triangle=False,
        ),
        Weights(1.0, 2.0),
    ),
]


def cost(inst, weights, trips):
    ev = evaluate(inst, trips)
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


@pytest.mark.parametrize(("inst", "weights"), CASES)
@pytest.mark.parametrize("mode", ["multi", "single"])
def test_dp_equals_enumeration(inst, weights, mode):
    trips = solve_dp(inst, weights, mode=mode)
    if mode == "single":
        assert len(trips) == 1
    assert cost(inst, weights, trips) == pytest.approx(enumerate_optimum(inst, weights, mode), rel=1e-12)


@pytest.mark.parametrize("mode", ["multi", "single"])
def test_lexicographic_extremes_by_enumeration(mode):
    inst = generate(6, seed=5)
    points = enumerate_points(inst, mode)
    e_best = min(e for e, _ in points)
    a_at_e = min(a for e, a in points if e <= e_best * (1 + 1e-9))
    a_best = min(a for _, a in points)
    e_at_a = min(e for e, a in points if a <= a_best * (1 + 1e-9))
    e_ev = evaluate(inst, solve_dp(inst, Weights(1, 0), Weights(0, 1), mode))
    a_ev = evaluate(inst, solve_dp(inst, Weights(0, 1), Weights(1, 0), mode))
    assert (e_ev.energy_j, e_ev.avg_aoi_s) == pytest.approx((e_best, a_at_e), rel=1e-12)
    assert (a_ev.energy_j, a_ev.avg_aoi_s) == pytest.approx((e_at_a, a_best), rel=1e-12)


def test_star_is_the_aoi_extreme_under_triangle_inequality():
    inst = generate(6, seed=6)
    trips = solve_dp(inst, Weights(0, 1), Weights(1, 0))
    assert sorted(trips) == [[s] for s in range(1, 7)]


def test_single_sensor():
    inst = make_instance([[0, 2], [3, 0]], [[0, 5], [7, 0]])
    assert solve_dp(inst, Weights(1, 1)) == [[1]]


def test_size_limit_is_a_clear_error():
    with pytest.raises(FormulationError, match="limited to K <= 16"):
        solve_dp(generate(17, seed=0), Weights(1, 1))
