"""Granular intra-trip moves: every priced delta equals the recomputed trip cost."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.formulations.heuristic_split import Arcs
from uavbench.formulations.heuristic_trip_moves import TripPrefix, apply_or_opt, apply_two_opt, best_trip_move
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate


def trip_cost(ae: np.ndarray, bt: np.ndarray, trip: list[int]) -> float:
    stops = [0, *trip, 0]
    return float(sum(ae[stops[k], stops[k + 1]] + k * bt[stops[k], stops[k + 1]] for k in range(len(stops) - 1)))


@pytest.mark.parametrize("seed", range(4))
def test_two_opt_and_or_opt_deltas_equal_recomputation(seed):
    rng = np.random.default_rng(seed)
    n = 14
    ae = rng.uniform(1, 5, (n + 1, n + 1))  # asymmetric, no triangle inequality
    bt = rng.uniform(0, 3, (n + 1, n + 1))
    for _ in range(300):
        m = int(rng.integers(3, n + 1))
        trip = [int(s) for s in rng.permutation(np.arange(1, n + 1))[:m]]
        pre = TripPrefix(ae, bt, trip)
        base = trip_cost(ae, bt, trip)
        x, y = sorted(int(v) for v in rng.choice(np.arange(1, m + 1), 2, replace=False))
        delta = pre.two_opt_delta(np.array([x]), np.array([y]))[0]
        assert delta == pytest.approx(trip_cost(ae, bt, apply_two_opt(trip, x, y)) - base, abs=1e-9)
        length = int(rng.integers(1, min(3, m - 1) + 1))
        x = int(rng.integers(1, m - length + 2))
        y = x + length - 1
        z = int(rng.choice([z for z in range(m + 1) if z < x - 1 or z > y]))
        rev = bool(rng.integers(2))
        delta = pre.or_opt_delta(np.array([x]), np.array([y]), np.array([z]), np.array([rev]))[0]
        moved = apply_or_opt(trip, x, y, z, rev)
        assert sorted(moved) == sorted(trip)
        assert delta == pytest.approx(trip_cost(ae, bt, moved) - base, abs=1e-9)


def test_best_move_delta_matches_the_checker_on_a_long_trip():
    inst = generate(90, seed=3)
    weights = Weights(1e-5, 1e-4)
    arcs = Arcs(inst, weights)
    trip = list(range(1, 91))
    for _ in range(5):
        found = best_trip_move(arcs.ae, arcs.bt, trip, arcs.neighbours)
        assert found is not None
        delta, new = found
        before, after = evaluate(inst, [trip]), evaluate(inst, [new])
        change = weights.cost(after.energy_j, after.aoi_sum_s) - weights.cost(before.energy_j, before.aoi_sum_s)
        assert delta == pytest.approx(change, rel=1e-9, abs=1e-9)
        assert delta < 0  # the identity order of a random instance is far from locally optimal
        trip = new
