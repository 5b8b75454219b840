"""Trip enumeration and the box dynamic program of the two-phase front, against brute force.

The reference lists every elementary trip by permutations and computes its values from the
instance's matrices here; the fronts come from exhaustive enumeration (tests/enumeration.py) and
the bi-objective DP.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import uavbench.formulations.pareto_columns as pc
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_exact import two_phase_front
from uavbench.formulations.solvers import get_solver
from uavbench.formulations.walk_bound import lower_bound
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate

HIGHS = get_solver("highs")
# labels=False below: these tests are of the MILP and trip-enumeration routes, which the label
# program (pareto_labels, on by default) would otherwise pre-empt at the energy end


def _all_trips(inst, w: Weights, u: np.ndarray) -> dict[frozenset, list[tuple[float, float, float]]]:
    e, t = np.asarray(inst.energy_j), np.asarray(inst.time_s)
    k = inst.num_sensors
    out: dict[frozenset, list[tuple[float, float, float]]] = {}
    for size in range(1, k + 1):
        for comb in itertools.combinations(range(1, k + 1), size):
            for perm in itertools.permutations(comb):
                stops = [0, *perm, 0]
                en = sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
                ao = sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)))
                rc = w.energy * en + w.aoi_sum * ao - sum(u[s - 1] for s in perm)
                out.setdefault(frozenset(perm), []).append((en, ao, rc))
    return out


@pytest.mark.parametrize("w", [Weights(1.0, 0.0), Weights(0.01, 1.0), Weights(1.0, 0.3)])
def test_enumeration_lists_every_trip_within_the_gap(w: Weights) -> None:
    inst = generate(6, seed=3)
    k = inst.num_sensors
    e, t = np.asarray(inst.energy_j), np.asarray(inst.time_s)
    lb = lower_bound(inst, w)
    brute = _all_trips(inst, w, lb.duals)
    rcs = sorted(rc for v in brute.values() for _e, _a, rc in v)
    assert rcs[0] >= -1e-7 * abs(lb.value)  # the duals price every trip >= 0
    for gap in (rcs[len(rcs) // 200], rcs[len(rcs) // 10]):
        cols = pc.enumerate_trips(inst, w, lb.duals, gap)
        got: dict[frozenset, set] = {}
        for m, en, ao, trip in zip(cols.masks, cols.energy, cols.aoi, cols.trips, strict=True):
            members = frozenset(i + 1 for i in range(k) if (int(m) >> i) & 1)
            assert set(trip) == members
            stops = [0, *trip, 0]
            e_t = sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True))
            a_t = sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)))
            assert e_t == pytest.approx(en, rel=1e-12) and a_t == pytest.approx(ao, rel=1e-12)
            got.setdefault(members, set()).add((round(en, 6), round(ao, 6)))
        ref: dict[frozenset, set] = {}
        for members, v in brute.items():
            inside = [(en, ao) for en, ao, rc in v if rc <= gap]
            nd = {
                (round(en, 6), round(ao, 6))
                for en, ao in inside
                if not any(e2 <= en and a2 <= ao and (e2, a2) != (en, ao) for e2, a2 in inside)
            }
            if nd:
                ref[members] = nd
        assert got == ref


def test_enumeration_stops_at_its_label_cap() -> None:
    inst = generate(7, seed=2)
    w = Weights(1.0, 0.5)
    lb = lower_bound(inst, w)
    with pytest.raises(pc.EnumerationStopped):
        pc.enumerate_trips(inst, w, lb.duals, abs(lb.value), label_cap=10)


@pytest.mark.parametrize("seed", [0])
def test_the_box_dp_and_its_milp_fallback_agree_with_enumeration(seed: int, monkeypatch) -> None:
    from tests.enumeration import enumerate_points

    inst = generate(6, seed=seed, depot="corner")
    k = inst.num_sensors
    pts = sorted(enumerate_points(inst))
    ref: list[tuple[float, float]] = []
    for en, ao in pts:
        if not ref or ao < ref[-1][1] * (1 - 1e-9):
            if ref and en <= ref[-1][0] * (1 + 1e-9):
                ref[-1] = (en, ao)
            else:
                ref.append((en, ao))
    dp = build_front(inst, "pareto-dp", "dp").objective_array()
    np.testing.assert_allclose(np.array(ref), dp, rtol=1e-7)
    by_dp = two_phase_front(inst, HIGHS, staircase=False, labels=False)  # the wide-box routes (staircase fallbacks)
    assert by_dp.complete and by_dp.solves == 0  # every box closed by its dynamic program
    monkeypatch.setattr(pc, "DP_LABEL_CAP", 0)  # the box DP gives up: MILPs over the same trips
    by_milp = two_phase_front(inst, HIGHS, staircase=False, labels=False)
    assert by_milp.complete and by_milp.solves > 0
    assert any("box_dp" in r for r in by_milp.proof["pairs"])
    for result in (by_dp, by_milp):
        got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
        np.testing.assert_allclose(got, dp, rtol=1e-7)
        for p in result.points:
            ev = evaluate(inst, p.trips)
            assert ev.energy_j == pytest.approx(p.energy, rel=1e-12)


def test_a_box_too_wide_to_enumerate_is_split_by_weighted_solves(monkeypatch) -> None:
    inst = generate(6, seed=1)
    k = inst.num_sensors
    monkeypatch.setattr(pc, "LABEL_CAP", 40)
    result = two_phase_front(inst, HIGHS, staircase=False, labels=False)
    assert result.complete
    pairs = result.proof["pairs"]
    assert any(str(r.get("enumeration", "")).startswith("stopped") for r in pairs)
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)
