"""The label program over routes against exhaustive enumeration and the bi-objective DP.

References: every solution enumerated (tests/enumeration.py, filtered as in test_pareto.py) and
``pareto-dp``; nothing of the program is shared with them.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.formulations.test_pareto import CASES, reference_front
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_labels import (
    MAX_SENSORS,
    WEIGHTED_MAX_SENSORS,
    CompletionTables,
    LabelsStopped,
    WeightedCompletion,
    box_front_by_labels,
)
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import generate, paper_instance


def _dp_points(inst):  # (E, AoI sum, trips) of pareto-dp, by energy
    f = build_front(inst, "pareto-dp", "dp")
    return sorted((p.energy_j, p.aoi_sum_s, p.trips) for p in f.points)


def _checked(inst, points) -> None:
    for e, a, trips in points:  # every point passes the checker with the values reported
        ev = evaluate(inst, trips)
        assert ev.energy_j == pytest.approx(e, rel=1e-12)
        assert ev.aoi_sum_s == pytest.approx(a, rel=1e-12)


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_box_of_the_two_extremes_holds_the_enumerated_front(name: str) -> None:
    inst = CASES[name]
    k = inst.num_sensors
    ref = reference_front(name, "multi")  # (E, average AoI)
    ends = _dp_points(inst)
    lo, hi = ends[0], ends[-1]
    assert (lo[0], lo[1] / k) == pytest.approx(tuple(ref[0]), rel=1e-9)
    res = box_front_by_labels(inst, ((lo[0], lo[1]), (hi[0], hi[1])), [lo, hi])
    got = np.array([(lo[0], lo[1] / k), *((e, a / k) for e, a, _ in res.points), (hi[0], hi[1] / k)])
    assert got.shape == ref.shape, (len(got), len(ref))
    np.testing.assert_allclose(got, ref, rtol=1e-7)
    _checked(inst, res.points)


@pytest.mark.parametrize(("k", "seed"), [(9, 0), (11, 2)])
def test_every_box_between_two_front_points_agrees_with_the_dp(k: int, seed: int) -> None:
    inst = paper_instance(k, seed=seed)
    dp = _dp_points(inst)
    tables = CompletionTables(inst)
    n = len(dp)
    for i, j in [(0, n // 4), (0, 2), (n // 4, n // 2), (n // 3, n - 1), (0, n - 1)]:
        if j <= i + 1:
            continue
        z1, z2 = dp[i], dp[j]
        # the neighbours of the box's corners only (no point inside is known)
        known = [dp[max(i - 1, 0)], z1, z2, dp[min(j + 1, n - 1)]]
        res = box_front_by_labels(inst, ((z1[0], z1[1]), (z2[0], z2[1])), known, tables)
        want = [(e, a) for e, a, _ in dp[i + 1 : j]]
        got = [(e, a) for e, a, _ in res.points]
        assert len(got) == len(want), (i, j, len(got), len(want))
        np.testing.assert_allclose(got, want, rtol=1e-9)
        _checked(inst, res.points)


def test_known_points_inside_prune_and_come_back() -> None:
    inst = paper_instance(10, seed=3)
    dp = _dp_points(inst)
    z1, z2 = dp[0], dp[-1]
    box = ((z1[0], z1[1]), (z2[0], z2[1]))
    bare = box_front_by_labels(inst, box, [z1, z2])
    helped = box_front_by_labels(inst, box, dp[::3])  # every third front point known
    got = np.array([(e, a) for e, a, _ in helped.points])
    np.testing.assert_allclose(got, np.array([(e, a) for e, a, _ in bare.points]), rtol=1e-12)
    assert len(got) == len(dp) - 2
    assert helped.labels < bare.labels


def test_the_caps_stop_it_without_a_claim() -> None:
    inst = paper_instance(10, seed=3)
    dp = _dp_points(inst)
    box = ((dp[0][0], dp[0][1]), (dp[-1][0], dp[-1][1]))
    with pytest.raises(LabelsStopped, match="labels"):
        box_front_by_labels(inst, box, [dp[0], dp[-1]], label_cap=100)
    with pytest.raises(LabelsStopped, match="labels"):
        box_front_by_labels(inst, box, [dp[0], dp[-1]], total_cap=1000)


def test_the_completion_table_is_exact_for_a_path_and_refuses_large_k() -> None:
    inst = generate(7, seed=5)
    tables = CompletionTables(inst)
    e = np.asarray(inst.energy_j)
    # from sensor 1 over {2, 3}: the best of the orders, each step direct or through the depot
    step = np.minimum(e[1:, 1:], e[1:, :1] + e[:1, 1:])
    best = min(step[0, 1] + step[1, 2] + e[3, 0], step[0, 2] + step[2, 1] + e[2, 0])
    # float32, scaled down by its slack: a lower bound, and a close one
    assert best * (1 - 2 * CompletionTables.SLACK) <= tables.h_energy[0b110, 0] <= best
    with pytest.raises(ValueError, match=f"K <= {MAX_SENSORS}"):
        CompletionTables(generate(MAX_SENSORS + 1, seed=0))
    with pytest.raises(ValueError, match=f"K <= {WEIGHTED_MAX_SENSORS}"):
        WeightedCompletion(generate(WEIGHTED_MAX_SENSORS + 1, seed=0), 1.0)


@pytest.mark.parametrize("name", ["random-matrices", "uniform-k7-me-data", "clustered-k6-corner"])
def test_the_weighted_table_from_the_depot_is_the_weighted_optimum(name: str) -> None:
    inst = CASES[name]
    k = inst.num_sensors
    ref = reference_front(name, "multi")  # (E, average AoI) of every non-dominated solution
    for mu in (0.0, 0.01, 0.3, 5.0):
        table = WeightedCompletion(inst, mu)
        best = min(mu * e + a * k for e, a in ref)  # the weighted optimum lies on the front
        assert table.h_depot[(1 << k) - 1] == pytest.approx(best, rel=1e-5)


@pytest.mark.parametrize(("k", "seed"), [(10, 3), (12, 0)])
def test_the_half_plane_prunes_and_keeps_every_point(k: int, seed: int) -> None:
    inst = paper_instance(k, seed=seed)
    dp = _dp_points(inst)
    tables = CompletionTables(inst)
    n = len(dp)
    for i, j in [(0, n // 4), (n // 4, n // 2), (0, n - 1)]:
        z1, z2 = dp[i], dp[j]
        weighted = WeightedCompletion(inst, (z1[1] - z2[1]) / (z2[0] - z1[0]))
        box = ((z1[0], z1[1]), (z2[0], z2[1]))
        # every third point inside known, as a local search would give them
        known = [z1, z2, *dp[i + 1 : j : 3]]
        plain = box_front_by_labels(inst, box, known, tables)
        cut = box_front_by_labels(inst, box, known, tables, weighted=weighted)
        want = np.array([(e, a) for e, a, _ in dp[i + 1 : j]])
        for res in (plain, cut):
            np.testing.assert_allclose(np.array([(e, a) for e, a, _ in res.points]), want, rtol=1e-9)
            _checked(inst, res.points)
        assert cut.labels < plain.labels


@pytest.mark.parametrize(("k", "seed", "drop"), [(10, 2, (0, 4)), (12, 1, (3, 7, 11))])
def test_a_table_without_some_sensors_is_a_lower_bound_that_keeps_every_point(k: int, seed: int, drop) -> None:
    inst = paper_instance(k, seed=seed)
    dp = _dp_points(inst)
    tables = CompletionTables(inst)
    n = len(dp)
    z1, z2 = dp[0], dp[n // 3]
    mu = (z1[1] - z2[1]) / (z2[0] - z1[0])
    full = WeightedCompletion(inst, mu)
    reduced = WeightedCompletion(inst, mu, drop=drop)
    rng = np.random.default_rng(0)
    rest = rng.integers(0, 1 << k, size=4000)
    sizes = np.array([bin(int(r)).count("1") for r in rest])
    for j in range(k):
        at = ((rest >> j) & 1) == 0  # j is the current sensor: not still to collect
        r, p = rest[at], rng.integers(1, k - sizes[at] + 1)
        exact = full.route_bound(r, j, p)
        np.testing.assert_allclose(
            exact, [full.table[bin(int(m)).count("1")][full.rank[m], j, q] for m, q in zip(r, p, strict=True)]
        )
        lower = reduced.route_bound(r, j, p)
        assert np.all(lower <= exact * (1 + 1e-6))
        assert np.mean(lower) > 0.5 * np.mean(exact)  # a bound that still bites
    assert np.all(reduced.depot_bound(rest) <= full.depot_bound(rest) * (1 + 1e-6))
    box = ((z1[0], z1[1]), (z2[0], z2[1]))
    known = [z1, z2, *dp[1 : n // 3 : 3]]
    plain = box_front_by_labels(inst, box, known, tables)
    cut = box_front_by_labels(inst, box, known, tables, weighted=reduced)
    want = np.array([(e, a) for e, a, _ in dp[1 : n // 3]])
    np.testing.assert_allclose(np.array([(e, a) for e, a, _ in cut.points]), want, rtol=1e-9)
    _checked(inst, cut.points)
    assert cut.labels < plain.labels
