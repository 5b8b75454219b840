"""The Pareto local search that fills the certified upper set: trip costs as the checker's, a
non-dominated archive, and points of the exact front found between the supported ones."""

from __future__ import annotations

import time

import numpy as np
import pytest

from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_fill import Archive, TripCosts, fill_front, neighbours
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import paper_instance


def test_trip_costs_are_the_checkers() -> None:
    inst = paper_instance(9, seed=2)
    cost = TripCosts(inst)
    sol = ((3, 1, 7), (2,), (9, 8, 4, 6, 5))
    ev = evaluate(inst, [list(t) for t in sol])
    e, a = cost.total(sol)
    assert e == pytest.approx(ev.energy_j, rel=1e-12)
    assert a == pytest.approx(ev.aoi_sum_s, rel=1e-12)


def test_archive_keeps_only_non_dominated_points() -> None:
    arch = Archive()
    assert arch.insert(2.0, 2.0, ((1,),))
    assert not arch.insert(3.0, 3.0, ((2,),))  # dominated
    assert not arch.insert(2.0, 2.0, ((3,),))  # equal
    assert arch.insert(1.0, 3.0, ((4,),))
    assert arch.insert(3.0, 1.0, ((5,),))
    assert arch.insert(1.5, 1.5, ((6,),))  # dominates (2, 2) only
    assert arch.energy == [1.0, 1.5, 3.0] and arch.aoi == [3.0, 1.5, 1.0]


def test_neighbours_are_partitions_of_the_sensors() -> None:
    sol = ((1, 2, 3), (4, 5))
    nbs = neighbours(sol)
    assert ((1,), (2, 3), (4, 5)) in nbs and ((1, 2, 3, 4, 5),) in nbs and ((1, 2, 3), (5, 4)) in nbs
    for nb in nbs:
        assert sorted(s for t in nb for s in t) == [1, 2, 3, 4, 5]


def test_fill_front_finds_unsupported_exact_points_and_never_beats_the_front() -> None:
    inst = paper_instance(8, seed=1)
    k = inst.num_sensors
    exact = build_front(inst, "pareto-dp", "dp")
    ends = [exact.points[0].trips, exact.points[-1].trips]
    got = fill_front(inst, ends, time.perf_counter() + 5.0)
    pts = np.array([(evaluate(inst, t).energy_j, evaluate(inst, t).aoi_sum_s / k) for t in got])
    ex = exact.objective_array()
    assert len(got) > 2
    for e, a in pts:  # each point is weakly dominated by an exact one
        assert np.any((ex[:, 0] <= e * (1 + 1e-9)) & (ex[:, 1] <= a * (1 + 1e-9)))
    for i in range(len(pts)):  # mutually non-dominated
        others = np.delete(pts, i, axis=0)
        assert not np.any((others[:, 0] <= pts[i, 0] * (1 + 1e-10)) & (others[:, 1] <= pts[i, 1] * (1 + 1e-10)))
    on_front = sum(bool(np.any(np.all(np.isclose(ex, p, rtol=1e-9), axis=1))) for p in pts)
    assert on_front >= 3  # exact points beyond the two ends it started from
