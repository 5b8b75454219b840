"""The lower bound set of an exact front cut short, against the exact front of the dynamic program.

The reference front is ``pareto-dp``'s; the two-phase proof is a real run's. Stretches are opened by
marking pairs of that proof open and taking away the points strictly inside them, as a time limit
would leave them: the points taken away must lie on or above the lower bound set, and its gap
must cover them.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import pytest

from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_certified import hv_upper
from uavbench.formulations.pareto_exact_bound import partial_front_bound, proof_halfplanes
from uavbench.formulations.pareto_methods import exact_front
from uavbench.formulations.solvers import get_solver
from uavbench.instances.generate import paper_instance

HIGHS = get_solver("highs")
K = 10


@pytest.fixture(scope="module")
def case():
    inst = paper_instance(K, seed=3)
    dp = build_front(inst, "pareto-dp", "dp")
    exact = np.array([(p.energy_j, p.aoi_sum_s) for p in dp.points])
    front = exact_front(inst, HIGHS, time_limit_s=300, force_route="two-phase")
    assert front.complete
    return inst, exact, front


def _lower_at(vertices: np.ndarray, e: float) -> float:
    """The least A of the polyline at energy e (vertical pieces count with their lower end)."""
    ys = [
        min(y0, y1) if x1 == x0 else y0 + (y1 - y0) * (e - x0) / (x1 - x0)
        for (x0, y0), (x1, y1) in zip(vertices[:-1], vertices[1:], strict=True)
        if x0 <= e <= x1
    ]
    return min(ys) if ys else (float(vertices[-1, 1]) if e > vertices[-1, 0] else np.inf)


def _below(vertices: Sequence[Sequence[float]] | None, points: np.ndarray) -> list[tuple[float, float]]:
    """Points (E, average AoI) strictly below the polyline (E read a hair to the right: a point and
    the same vertex differ in the last digits)."""
    assert vertices is not None
    v = np.asarray(vertices, dtype=float)
    return [(e, a) for e, a in points if a < _lower_at(v, e * (1 + 1e-9)) * (1 - 1e-9)]


def _ext(exact: np.ndarray) -> dict[str, float]:
    return {
        "e_min": float(exact[:, 0].min()),
        "e_max": float(exact[:, 0].max()),
        "a_min": float(exact[:, 1].min()) / K,
        "a_max": float(exact[:, 1].max()) / K,
    }


def test_a_complete_front_has_gap_zero_and_its_own_staircase(case) -> None:
    _inst, exact, front = case
    assert front.hv_gap is not None and abs(front.hv_gap) < 1e-9
    assert front.extra["open_stretches"] == 0
    avg = exact / [1, K]
    assert _below(front.lower_bound_set, avg) == []
    # every exact point is a vertex of the lower set
    verts = np.asarray(front.lower_bound_set)
    for e, a in avg:
        assert np.isclose(verts, [e, a], rtol=1e-7).all(axis=1).any()


def test_every_recorded_half_plane_holds_for_every_front_point(case) -> None:
    _inst, exact, front = case
    planes = proof_halfplanes(front.extra["proof"])
    assert planes  # the pairs recorded their bounds
    for we, wa, value in planes:
        least = float((we * exact[:, 0] + wa * exact[:, 1]).min())
        assert least >= value - 1e-9 * abs(value), (we, wa, value, least)


def test_opened_stretches_keep_the_missing_points_above_the_lower_set(case) -> None:
    _inst, exact, front = case
    proof = front.extra["proof"]
    points = [(p.energy_j, p.aoi_sum_s) for p in front.points]
    hv_exact = hv_upper(exact / [1, K], _ext(exact))
    opened = 0
    for i, pair in enumerate(proof["pairs"]):
        lo, hi = pair["left"][0], pair["right"][0]
        inside = [(e, a) for e, a in points if lo * (1 + 1e-9) < e < hi * (1 - 1e-9)]
        cut = copy.deepcopy(proof)
        cut["pairs"][i]["outcome"] = "open"
        left = [p for p in points if p not in inside]
        bound = partial_front_bound(left, cut, K)
        assert bound is not None and bound.open_stretches >= 1
        missing = np.array(inside, dtype=float).reshape(-1, 2) / [1, K]
        assert _below(bound.vertices, missing) == []  # never above an exact point
        assert _below(bound.vertices, exact / [1, K]) == []
        # the exact front's hypervolume lies between the upper set's and the lower set's
        assert bound.hv_upper <= hv_exact * (1 + 1e-9) and hv_exact <= bound.hv_lower * (1 + 1e-9)
        if inside:
            opened += 1
            assert bound.hv_gap > 0
    assert opened >= 1  # some pair held points of its own


def test_a_time_limit_reports_a_valid_lower_set_or_no_claim(case) -> None:
    inst, exact, _front = case
    for limit in (1.0, 2.0, 4.0):
        front = exact_front(inst, HIGHS, time_limit_s=limit, force_route="two-phase")
        if front.hv_gap is None:  # the extremes were not both found: no lower set
            assert not front.complete and front.lower_bound_set is None
            continue
        assert _below(front.lower_bound_set, exact / [1, K]) == []
        assert (front.hv_gap > 0) or front.complete


@pytest.mark.parametrize("limit", [3.0, 120.0])
def test_certified_at_small_k_is_exact_where_proven_and_filled_where_open(limit: float) -> None:
    """Whichever way the budget falls (the two-phase method closes, is cut short and filled, or
    does not reach its extremes and hands over to the heuristic route), the answer is certified:
    checked points, a lower set below the exact front, and hv_upper <= hv(exact) <= hv_lower."""
    from uavbench.formulations.pareto_methods import certified
    from uavbench.instances.evaluation import evaluate

    k = 13
    inst = paper_instance(k, seed=0)
    exact = np.array([(p.energy_j, p.aoi_sum_s) for p in build_front(inst, "pareto-dp", "dp").points])
    front = certified(inst, limit, adapter=HIGHS)
    assert front.status == "certified"
    for p in front.points:  # every point from the checker
        ev = evaluate(inst, p.trips)
        assert ev.energy_j == pytest.approx(p.energy_j, rel=1e-9)
        assert ev.avg_aoi_s == pytest.approx(p.avg_aoi_s, rel=1e-9)
    if front.hv_gap is None:  # the heuristic route found no lower set in the time left
        assert front.formulation == "heuristic" and limit < 60
        return
    assert _below(front.lower_bound_set, exact / [1, k]) == []
    ext = front.extra["extremes"]
    if front.formulation == "heuristic":  # its extremes are the upper set's own: check the order only
        assert front.hv_gap >= 0 and limit < 60
        return
    hv_exact = hv_upper(exact / [1, k], ext)
    assert front.extra["hv_upper"] <= hv_exact * (1 + 1e-9) <= front.extra["hv_lower"] * (1 + 1e-9)
    if front.complete:
        assert abs(front.hv_gap) < 1e-9 and len(front.points) == len(exact)
    else:
        assert front.hv_gap > 0 and front.extra["proven_points"] <= len(front.points)
    if limit >= 60:
        assert front.complete  # K = 13 closes in about 5 CPU s
