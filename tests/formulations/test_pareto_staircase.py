"""Staircase boxes of the two-phase front against exhaustive enumeration and the bi-objective DP.

The reference fronts come from the enumeration of every solution (tests/enumeration.py); the
bounds are checked against every trip listed by permutations here.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.enumeration import enumerate_points
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_exact import Clock, two_phase_front
from uavbench.formulations.pareto_staircase import Staircase, close_box, least_leaving
from uavbench.formulations.solvers import get_solver
from uavbench.formulations.walk_bound import lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate

HIGHS = get_solver("highs")
# labels=False below: these tests are of the MILP and trip-enumeration routes, which the label
# program (pareto_labels, on by default) would otherwise pre-empt at the energy end


def _front(inst) -> list[tuple[float, float]]:
    """The exhaustive front as (energy, AoI sum)."""
    k = inst.num_sensors
    front: list[tuple[float, float]] = []
    for e, avg in sorted(enumerate_points(inst)):
        a = avg * k
        if not front or a < front[-1][1] * (1 - 1e-9):
            if front and e <= front[-1][0] * (1 + 1e-9):
                front[-1] = (e, a)
            else:
                front.append((e, a))
    return front


def test_least_leaving_sums_bound_every_trip() -> None:
    inst = generate(5, seed=3)
    e, t = np.asarray(inst.energy_j), np.asarray(inst.time_s)
    le, la = least_leaving(inst)
    for size in range(1, 6):
        for perm in itertools.permutations(range(1, 6), size):
            stops = [0, *perm, 0]
            en = sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
            ao = sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)))
            idx = np.array(perm) - 1
            assert le[idx].sum() <= en * (1 + 1e-12)
            assert la[idx].sum() <= ao * (1 + 1e-12)


def test_staircase_local_boxes() -> None:
    w = Weights(1.0, 1.0)
    stairs = Staircase([(0.0, 10.0), (4.0, 6.0), (10.0, 0.0)], w, bound=0.0)
    # corners (4, 10) and (10, 6), gaps 14 and 16
    np.testing.assert_allclose(stairs.gaps, [14.0, 16.0])
    assert stairs.holds(3.0, 9.0) and stairs.holds(5.0, 5.0)
    assert not stairs.holds(5.0, 7.0)  # weakly dominated by (4, 6)
    assert not stairs.holds(4.0, 6.0)  # a staircase point itself
    ok = stairs.alive(np.array([5.0, 5.0, 1.0]), np.array([5.0, 5.0, 1.0]), np.array([15.9, 16.1, 15.0]), 0.0)
    assert ok.tolist() == [True, False, True]  # the point (1, 1) may use the wider gap of box 2


@pytest.mark.parametrize(("seed", "share"), [(0, 0.0), (1, 0.1), (2, 1.0)])
def test_close_box_finds_every_point_between_the_extremes(seed: int, share: float) -> None:
    inst = generate(6, seed=seed, depot="corner")
    front = _front(inst)
    z1, z2 = front[0], front[-1]
    top = max(z1[1] - z2[1], z2[0] - z1[0])
    w = Weights((z1[1] - z2[1]) / top, (z2[0] - z1[0]) / top)
    got = close_box(inst, z1, z2, w, lower_bound(inst, w), HIGHS, 1, Clock(None), first_share=share)
    assert got.record["closed"]
    np.testing.assert_allclose(np.array([(e, a) for e, a, _ in got.points]), np.array(front[1:-1]), rtol=1e-9)
    for e, a, trips in got.points:
        ev = evaluate(inst, trips)
        assert (ev.energy_j, ev.aoi_sum_s) == pytest.approx((e, a), rel=1e-12)
    if share == 0.0:  # the first pass's own points certified the second pass's gap
        assert len(got.record["passes"]) == 2


@pytest.mark.parametrize("seed", [0, 3])
def test_two_phase_by_staircase_agrees_with_the_dp(seed: int) -> None:
    inst = generate(8, seed=seed)
    k = inst.num_sensors
    result = two_phase_front(inst, HIGHS, labels=False)
    assert result.complete
    assert any(r.get("route") == "staircase" and r["outcome"] == "closed" for r in result.proof["pairs"])
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)


def test_phase1_too_wide_falls_back_to_exact_routes(monkeypatch) -> None:
    import uavbench.formulations.pareto_staircase as ps

    inst = generate(6, seed=2)
    k = inst.num_sensors
    monkeypatch.setattr(ps, "PHASE1_LABEL_CAP", 20)  # every phase-1 enumeration stops
    result = two_phase_front(inst, HIGHS, labels=False)
    assert result.complete
    # the stopped enumeration is in the pair's first record, kept under "deferred" (its weighted
    # solve waited behind the other pairs)
    assert any(
        "stopped" in str(r.get("deferred", {}).get("phase1", {}).get("enumeration", "")) for r in result.proof["pairs"]
    )
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)
