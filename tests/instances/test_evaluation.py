import numpy as np
import pytest

from uavbench.instances.evaluation import SolutionError, Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

# depot 0, sensors 1..3; asymmetric so that direction matters
T = [[0, 2, 3, 4], [5, 0, 6, 7], [8, 9, 0, 10], [11, 12, 13, 0]]
E = [[0, 1, 1, 1], [2, 0, 2, 2], [3, 3, 0, 3], [4, 4, 4, 0]]


def test_aoi_by_hand_two_trips():
    inst = make_instance(T, E, warn_triangle=False)
    ev = evaluate(inst, [[1, 2], [3]])
    # trip 0-1-2-0: A_2 = T_20 = 8; A_1 = T_12 + A_2 = 6 + 8 = 14; trip 0-3-0: A_3 = T_30 = 11
    assert ev.sensor_aoi_s == (14.0, 8.0, 11.0)
    assert ev.aoi_sum_s == 33.0 and ev.avg_aoi_s == 11.0
    # energy: E01 + E12 + E20 + E03 + E30 = 1 + 2 + 3 + 1 + 4
    assert ev.energy_j == 11.0


def test_aoi_identity_seven_on_random_routes():
    """Eq. (7): the AoI sum equals sum over arcs of (sensors visited so far on the trip) * T_ij."""
    rng = np.random.default_rng(0)
    inst = generate(9, seed=3)
    for _ in range(20):
        order = rng.permutation(np.arange(1, 10)).tolist()
        cuts = sorted(rng.choice(np.arange(1, 9), size=3, replace=False).tolist())
        trips = [order[a:b] for a, b in zip([0, *cuts], [*cuts, 9], strict=True)]
        weighted = 0.0
        for trip in trips:
            stops = [0, *trip, 0]
            weighted += sum(k * inst.time_s[stops[k], stops[k + 1]] for k in range(len(stops) - 1))
        assert evaluate(inst, trips).aoi_sum_s == pytest.approx(weighted, rel=1e-12)


@pytest.mark.parametrize(
    ("trips", "message"),
    [
        ([[1, 2]], r"sensors \[3\] are never visited"),
        ([[1, 2], [2, 3]], "visited twice"),
        ([[1, 2, 3, 4]], "sensors are 1..3"),
        ([[1, 2, 3], []], "empty"),
        ([[0, 1, 2, 3]], "sensors are 1..3"),
        ([[1.5, 2, 3]], "not a sensor id"),
    ],
)
def test_invalid_solutions_rejected(trips, message):
    inst = make_instance(T, E, warn_triangle=False)
    with pytest.raises(SolutionError, match=message):
        evaluate(inst, trips)


def test_weights_and_validation():
    w = Weights(2.0, 3.0, constant=-1.0)
    assert w.cost(10.0, 1.0) == 23.0 and w.value(10.0, 1.0) == 22.0
    with pytest.raises(ValueError):
        Weights(0.0, 0.0)
    with pytest.raises(ValueError):
        Weights(-1.0, 1.0)
