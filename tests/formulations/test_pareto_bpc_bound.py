"""Box bounds from the bpc root (formulations/pareto_bpc_bound.py) against brute force.

Every elementary trip is listed by permutations and priced here from the instance's matrices and
the returned duals (subset-row penalties floor(hits / 2) * penalty); optima and fronts come from
exhaustive enumeration (tests/enumeration.py) and the bi-objective DP.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import uavbench.formulations.pareto_columns as pc
from tests.enumeration import enumerate_optimum, enumerate_points
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_bpc_bound import bpc_box_bound
from uavbench.formulations.pareto_exact import two_phase_front
from uavbench.formulations.solvers import get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate

HIGHS = get_solver("highs")
# labels=False below: these tests are of the MILP and trip-enumeration routes, which the label
# program (pareto_labels, on by default) would otherwise pre-empt at the energy end
#: (K, seed, weights): the first two have subset-row cuts with nonzero duals after 3 rounds
CASES = [(8, 1, Weights(0.3, 1.0)), (8, 2, Weights(0.02, 1.0)), (7, 0, Weights(1.0, 0.05))]


def _trips(inst, w: Weights, bound) -> list[tuple[frozenset, float, float, float]]:
    """(members, energy, AoI sum, reduced cost) of every elementary trip."""
    e, t = np.asarray(inst.energy_j), np.asarray(inst.time_s)
    k = inst.num_sensors
    out = []
    for size in range(1, k + 1):
        for comb in itertools.combinations(range(1, k + 1), size):
            pen = sum(p * (sum(1 for s in comb if mask >> (s - 1) & 1) // 2) for mask, p in bound.cuts)
            duals = sum(bound.duals[s - 1] for s in comb)
            for perm in itertools.permutations(comb):
                stops = [0, *perm, 0]
                en = sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
                ao = sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)))
                out.append((frozenset(comb), en, ao, w.energy * en + w.aoi_sum * ao - duals - bound.mu + pen))
    return out


def _bound(k: int, seed: int, w: Weights):
    inst = generate(k, seed=seed)
    bound = bpc_box_bound(inst, w, [[[s] for s in inst.sensors]], cut_rounds=3)
    assert bound is not None and bound.value is not None
    return inst, bound


@pytest.mark.parametrize(("k", "seed", "w"), CASES)
def test_every_trip_prices_nonnegative_and_the_bound_is_below_the_optimum(k: int, seed: int, w: Weights) -> None:
    inst, bound = _bound(k, seed, w)
    rcs = np.array([rc for *_x, rc in _trips(inst, w, bound)])
    assert rcs.min() >= -1e-9 * abs(bound.value)
    if k <= 7:
        best = enumerate_optimum(inst, w)
    else:  # the weighted optimum is a point of the front (the DP's, enumeration-checked elsewhere)
        front = build_front(inst, "pareto-dp", "dp").objective_array()
        best = float((w.energy * front[:, 0] + w.aoi_sum * k * front[:, 1]).min())
    assert bound.value <= best * (1 + 1e-12)
    if k == 8:
        assert bound.cuts and all(p > 0 for _m, p in bound.cuts)  # the penalties are exercised


@pytest.mark.parametrize(("k", "seed", "w"), CASES[:2])
def test_enumeration_under_bpc_duals_lists_every_trip_within_the_gap(k: int, seed: int, w: Weights) -> None:
    inst, bound = _bound(k, seed, w)
    brute = _trips(inst, w, bound)
    rcs = sorted(rc for *_x, rc in brute)
    for gap in (rcs[len(rcs) // 300], rcs[len(rcs) // 30]):
        cols = pc.enumerate_trips(inst, w, bound.duals, gap, mu=bound.mu, cuts=bound.cuts)
        got = {
            (m, round(en, 6), round(ao, 6))
            for m, en, ao in zip(cols.masks.tolist(), cols.energy, cols.aoi, strict=True)
        }
        rc = pc.trip_reduced_costs(cols, w, bound.duals, k, bound.mu, bound.cuts)
        e, t = np.asarray(inst.energy_j), np.asarray(inst.time_s)
        for trip, en, ao, r in zip(cols.trips, cols.energy, cols.aoi, rc, strict=True):
            stops = [0, *trip, 0]
            e_t = sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
            a_t = sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)))
            assert (e_t, a_t) == pytest.approx((en, ao), rel=1e-12)
            assert r <= gap + 1e-6 * abs(bound.value)
        inside: dict[frozenset, list[tuple[float, float]]] = {}
        for members, en, ao, r in brute:
            if r <= gap:
                inside.setdefault(members, []).append((en, ao))
        ref = set()
        for members, pts in inside.items():
            mask = sum(1 << (s - 1) for s in members)
            for en, ao in pts:
                if not any(e2 <= en and a2 <= ao and (e2, a2) != (en, ao) for e2, a2 in pts):
                    ref.add((mask, round(en, 6), round(ao, 6)))
        assert got == ref


def _exhaustive_front(inst) -> np.ndarray:
    front: list[tuple[float, float]] = []
    for e, a in sorted(enumerate_points(inst)):
        if not front or a < front[-1][1] * (1 - 1e-9):
            if front and e <= front[-1][0] * (1 + 1e-9):
                front[-1] = (e, a)
            else:
                front.append((e, a))
    return np.array(front)


@pytest.mark.parametrize(("k", "seed"), [(6, 2), (8, 1)])
def test_two_phase_over_bpc_box_bounds_agrees_with_the_dp(k: int, seed: int) -> None:
    inst = generate(k, seed=seed)
    result = two_phase_front(inst, HIGHS, box_bound="bpc", labels=False)
    assert result.complete and result.proof["all_closed"]
    assert any(r.get("bound") == "bpc" for r in result.proof["pairs"])
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)
    if k <= 6:
        np.testing.assert_allclose(got, _exhaustive_front(inst), rtol=1e-7)
    for p in result.points:
        ev = evaluate(inst, p.trips)
        assert (ev.energy_j, ev.aoi_sum_s) == pytest.approx((p.energy, p.aoi_sum), rel=1e-12)


def test_a_box_whose_staircase_stops_is_deferred_and_still_closed(monkeypatch) -> None:
    import uavbench.formulations.pareto_staircase as ps

    inst = generate(7, seed=1)
    k = inst.num_sensors
    real = ps.close_box

    def capped(*args, **kwargs):
        return real(*args, **{**kwargs, "label_cap": 5})  # every box closing stops at its cap

    monkeypatch.setattr(ps, "close_box", capped)
    result = two_phase_front(inst, HIGHS, labels=False)
    assert result.complete and result.proof["all_closed"]
    deferred = [r for r in result.proof["pairs"] if "deferred" in r]
    assert deferred and all(r["outcome"] in ("closed", "split") for r in deferred)
    assert any("under bpc duals" in str(r["deferred"].get("stopped", "")) for r in deferred)
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)


@pytest.mark.parametrize("route", ["position-rcf", "bpc"])
def test_a_hull_pair_too_wide_to_enumerate_waits_for_its_weighted_solve(monkeypatch, route: str) -> None:
    import uavbench.formulations.pareto_pair as pp
    import uavbench.formulations.pareto_staircase as ps

    inst = generate(7, seed=1)
    k = inst.num_sensors
    monkeypatch.setattr(ps, "PHASE1_LABEL_CAP", 5)  # every phase 1 enumeration stops at its cap
    # the weighted solves by bpc (as from K = 22) or by position-rcf
    monkeypatch.setattr(pp, "WEIGHTED_BY_BPC_MIN_K", 1 if route == "bpc" else 99)
    result = two_phase_front(inst, HIGHS, labels=False, box_bound="qroute")
    assert result.complete and result.proof["all_closed"]
    pairs = result.proof["pairs"]
    waited = [i for i, r in enumerate(pairs) if "deferred" in r.get("deferred", {}).get("phase1", {})]
    assert waited
    # each came back behind every pair not deferred, and then had its weighted solve
    first_waited = min(waited)
    assert all("deferred" in r for r in pairs[first_waited:])
    assert all(pairs[i]["phase1"]["status"] == "optimal" for i in waited)
    assert all(pairs[i]["phase1"]["route"] == route for i in waited)
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)
