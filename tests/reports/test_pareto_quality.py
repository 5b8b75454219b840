"""Quality indicators on hand-made fronts whose values are worked out by hand.

Exact front (J, s): (1000, 30), (2000, 20), (3000, 10). Its extremes give E in [1000, 3000] and
A in [10, 30], so it normalises to (0, 1), (0.5, 0.5), (1, 0) and the reference point is
(1.1, 1.1), i.e. (3200 J, 32 s).
Hypervolume of the exact front: 0.5 * 0.1 + 0.5 * 0.6 + 0.1 * 1.1 = 0.46.
"""

import numpy as np
import pytest

from uavbench.reports.pareto_quality import Extremes, count_matches, front_quality, hypervolume

EXACT = np.array([[1000.0, 30.0], [2000.0, 20.0], [3000.0, 10.0]])


def test_extremes_and_reference_point():
    ext = Extremes.of_front(EXACT[::-1])
    assert (ext.e_min, ext.a_max, ext.e_max, ext.a_min) == (1000.0, 30.0, 3000.0, 10.0)
    assert ext.reference_point() == pytest.approx((3200.0, 32.0))
    np.testing.assert_allclose(ext.normalise(EXACT), [[0, 1], [0.5, 0.5], [1, 0]])


def test_exact_front_against_itself():
    q = front_quality(EXACT, EXACT)
    assert q.hypervolume == pytest.approx(0.46)
    assert q.hypervolume_ratio == pytest.approx(1.0)
    assert q.igd_plus == pytest.approx(0.0, abs=1e-15)
    assert q.epsilon_additive == pytest.approx(0.0, abs=1e-15)
    assert (q.points, q.exact_points, q.recovered, q.share_recovered) == (3, 3, 3, 1.0)


def test_missing_middle_point():
    # (0.5, 0.5) is missed: HV = 1 * 0.1 + 0.1 * 1.1 = 0.21; its IGD+ distance is
    # sqrt(0 + 0.5^2) = 0.5 to either end, so IGD+ = 0.5 / 3; epsilon = 0.5
    q = front_quality(EXACT[[0, 2]], EXACT)
    assert q.hypervolume == pytest.approx(0.21)
    assert q.hypervolume_ratio == pytest.approx(0.21 / 0.46)
    assert q.igd_plus == pytest.approx(1 / 6)
    assert q.epsilon_additive == pytest.approx(0.5)
    assert (q.points, q.recovered) == (2, 2)
    assert q.share_recovered == pytest.approx(2 / 3)


def test_worse_middle_point():
    # (2500, 25) normalises to (0.75, 0.75): HV = 0.75 * 0.1 + 0.25 * 0.35 + 0.1 * 1.1 = 0.2725;
    # IGD+ = sqrt(2 * 0.25^2) / 3; epsilon = 0.25
    approx = np.array([[1000.0, 30.0], [2500.0, 25.0], [3000.0, 10.0]])
    q = front_quality(approx, EXACT)
    assert q.hypervolume == pytest.approx(0.2725)
    assert q.igd_plus == pytest.approx(np.sqrt(2 * 0.25**2) / 3)
    assert q.epsilon_additive == pytest.approx(0.25)
    assert q.recovered == 2


def test_dominated_and_duplicate_points_are_dropped():
    approx = np.array([[1000.0, 30.0], [1000.0, 30.0], [2100.0, 21.0], [2000.0, 20.0], [3000.0, 10.0]])
    q = front_quality(approx, EXACT)
    assert q.points == 3 and q.recovered == 3
    assert q.hypervolume_ratio == pytest.approx(1.0)


def test_points_beyond_the_reference_point_add_no_volume():
    ext = Extremes.of_front(EXACT)
    assert hypervolume(np.array([[3300.0, 5.0]]), ext) == 0.0
    # (0, 1) alone: 1.1 * 0.1
    assert hypervolume(np.array([[1000.0, 30.0], [3300.0, 5.0]]), ext) == pytest.approx(0.11)


def test_matching_tolerance():
    assert count_matches(EXACT * (1 + 1e-8), EXACT) == 3
    assert count_matches(EXACT * (1 + 1e-4), EXACT) == 0
