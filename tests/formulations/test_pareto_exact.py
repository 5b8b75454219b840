"""The two-phase exact front method against exhaustive enumeration and the bi-objective DP.

The reference front comes from the enumeration of every solution (tests/enumeration.py) with the
filter of tests/formulations/test_pareto.py; nothing of the method is shared.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.formulations.test_pareto import CASES, reference_front
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_exact import Clock, RegionExtremes, two_phase_front
from uavbench.formulations.pareto_methods import exact_front
from uavbench.formulations.solvers import get_solver
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import generate

HIGHS = get_solver("highs")
SMALL = {
    "uniform-k5": generate(5, seed=1),
    "corner-k6": generate(6, seed=4, depot="corner"),
    "random-matrices": CASES["random-matrices"],
}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_two_phase_agrees_with_enumeration_and_dp(name: str) -> None:
    inst = SMALL[name]
    k = inst.num_sensors
    result = two_phase_front(inst, HIGHS)
    assert result.complete
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    if name in CASES:
        ref = reference_front(name, "multi")
    else:
        from tests.enumeration import enumerate_points

        pts = sorted(enumerate_points(inst))
        front: list[tuple[float, float]] = []
        for e, a in pts:
            if not front or a < front[-1][1] * (1 - 1e-9):
                if front and e <= front[-1][0] * (1 + 1e-9):
                    front[-1] = (e, a)
                else:
                    front.append((e, a))
        ref = np.array(front)
    assert got.shape == ref.shape, (len(got), len(ref))
    np.testing.assert_allclose(got, ref, rtol=1e-7)
    dp = build_front(inst, "pareto-dp", "dp").objective_array()
    np.testing.assert_allclose(got, dp, rtol=1e-7)
    for p in result.points:  # every point passes the checker with the values reported
        ev = evaluate(inst, p.trips)
        assert ev.energy_j == pytest.approx(p.energy, rel=1e-12)
        assert ev.aoi_sum_s == pytest.approx(p.aoi_sum, rel=1e-12)
    proof = result.proof
    assert proof["all_closed"]
    assert proof["pairs"] and all(r["outcome"] in ("closed", "split") for r in proof["pairs"])
    assert {"energy", "aoi"} <= set(proof["extremes"])


def test_a_time_limit_gives_a_partial_front_without_a_claim() -> None:
    inst = SMALL["corner-k6"]
    full = build_front(inst, "pareto-dp", "dp").objective_array()
    result = two_phase_front(inst, HIGHS, time_limit_s=0.05)
    assert not result.complete
    assert not result.proof["all_closed"]
    k = inst.num_sensors
    for p in result.points:  # what it found is on the front
        assert np.isclose(full, [p.energy, p.aoi_sum / k], rtol=1e-7).all(axis=1).any()


class _EnumeratedEnergyEnd:
    """A stand-in route for the energy end (real: exhaustive enumeration), to show the plug."""

    name = "enumeration"

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, instance, which, clock: Clock):
        from tests.enumeration import all_multi_trip_solutions

        self.calls += 1
        best = min(
            all_multi_trip_solutions(list(instance.sensors)),
            key=lambda t: (round(evaluate(instance, t).energy_j, 6), evaluate(instance, t).aoi_sum_s),
        )
        return best, {"route": self.name}


def test_the_energy_extreme_is_pluggable() -> None:
    inst = SMALL["uniform-k5"]
    plug = _EnumeratedEnergyEnd()
    result = two_phase_front(inst, HIGHS, energy_extreme=plug)
    assert plug.calls == 1 and result.complete
    assert result.proof["extremes"]["energy"]["route"] == "enumeration"
    base = two_phase_front(inst, HIGHS, extremes=RegionExtremes(HIGHS))
    a = sorted((p.energy, p.aoi_sum) for p in result.points)
    b = sorted((p.energy, p.aoi_sum) for p in base.points)
    np.testing.assert_allclose(a, b, rtol=1e-9)


def test_method_exact_picks_the_dp_where_it_fits_and_two_phase_above() -> None:
    inst = SMALL["uniform-k5"]
    front = exact_front(inst, None)
    assert front.extra["exact_route"] == "pareto-dp" and front.complete and front.method == "exact"
    forced = exact_front(inst, HIGHS, force_route="two-phase")
    assert forced.complete and forced.extra["proof"]["all_closed"]
    # above the DP the energy end (a TSP) comes from the DFJ branch-and-cut, not the weak reduced MILP
    assert "branch-and-cut" in forced.extra["proof"]["extremes"]["energy"]["route"]
    np.testing.assert_allclose(forced.objective_array(), front.objective_array(), rtol=1e-7)
    assert all(p.found_s is not None and p.found_s >= 0 for p in forced.points)


def test_the_label_program_closes_energy_end_pairs_with_the_dps_points() -> None:
    from uavbench.instances.generate import paper_instance

    inst = paper_instance(12, seed=0)
    dp = build_front(inst, "pareto-dp", "dp").objective_array()
    k = inst.num_sensors
    for labels in (True, False):
        result = two_phase_front(inst, HIGHS, labels=labels)
        assert result.complete
        got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
        np.testing.assert_allclose(got, dp, rtol=1e-7)
        routes = [r.get("route") for r in result.proof["pairs"]]
        assert ("labels" in routes) == labels
