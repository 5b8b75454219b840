"""position-bc agrees with dp and enumeration at many weights, both ends of the range included."""

from __future__ import annotations

import numpy as np
import pytest

from tests.enumeration import enumerate_optimum
from uavbench.formulations.position_bc import _aggregate
from uavbench.instances.evaluation import Weights
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance
from uavbench.solve import run_solve

WEIGHTS = [(1.0, 0.0), (0.0, 1.0), (1.0, 0.01), (1.0, 0.3), (1.0, 3.0), (1.0, 30.0), (1e-6, 1.0)]


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize(("k", "seed", "layout"), [(6, 1, "uniform"), (10, 2, "clustered")])
def test_agrees_with_dp(k, seed, layout, weights):
    inst = generate(k, seed=seed, layout=layout)
    res = run_solve(inst, "position-bc", "highs", weights=weights, time_limit_s=60)
    dp = run_solve(inst, "dp", None, weights=weights)
    assert res.status == "optimal", res.message
    assert res.checker["agrees"]
    assert res.objective == pytest.approx(dp.objective, rel=1e-7, abs=1e-9)
    assert res.bound <= dp.objective + 1e-7 * max(1.0, abs(dp.objective))


@pytest.mark.parametrize("weights", [(1.0, 0.0), (1.0, 0.05), (0.0, 1.0), (1.0, 5.0)])
def test_agrees_with_enumeration_off_the_triangle_inequality(weights):
    rng = np.random.default_rng(7)
    e = rng.uniform(1.0, 100.0, (6, 6))
    t = rng.uniform(1.0, 10.0, (6, 6))
    inst = make_instance(t, e, warn_triangle=False)
    res = run_solve(inst, "position-bc", "highs", weights=weights, time_limit_s=60)
    assert res.status == "optimal" and res.checker["agrees"]
    assert res.objective == pytest.approx(enumerate_optimum(inst, Weights(*weights)), rel=1e-7, abs=1e-9)


def test_root_cuts_are_used_near_the_energy_end():
    inst = generate(13, seed=3)
    res = run_solve(inst, "position-bc", "highs", weights=(1.0, 0.05), time_limit_s=120)
    dp = run_solve(inst, "dp", None, weights=(1.0, 0.05))
    assert res.status == "optimal"
    assert res.objective == pytest.approx(dp.objective, rel=1e-7)
    assert res.extra.get("qroute_bound") is not None


def test_aggregation_sums_positions():
    tails, heads, x = np.array([0, 0, 1]), np.array([1, 1, 0]), np.array([0.25, 0.5, 1.0])
    t, h, v = _aggregate(2, tails, heads, x)
    assert dict(zip(zip(t.tolist(), h.tolist(), strict=True), v.tolist(), strict=True)) == {(0, 1): 0.75, (1, 0): 1.0}


def test_split_by_the_number_of_trips_agrees_with_dp():
    # the root LP flies a fractional number of trips here: the trip counts are scanned (here the
    # scan alone proves every count out but the incumbent's), and the answer is dp's optimum
    inst = generate(10, seed=3, layout="clustered")
    res = run_solve(inst, "position-bc", "highs", weights=(1.0, 0.3), time_limit_s=120)
    dp = run_solve(inst, "dp", None, weights=(1.0, 0.3))
    assert res.status == "optimal" and res.checker["agrees"]
    assert "trip_scan" in res.extra and min(res.extra["trip_scan"].values()) >= res.objective - 1e-9
    assert res.objective == pytest.approx(dp.objective, rel=1e-7, abs=1e-9)
    assert res.bound <= dp.objective + 1e-7 * abs(dp.objective)


@pytest.mark.parametrize("weights", [(1.0, 0.01), (1.0, 0.3), (1.0, 3.0)])
def test_hand_over_to_bpc_agrees_with_dp(monkeypatch, weights):
    # every root gap hands over (threshold below 0): bpc then answers from this route's incumbent
    import uavbench.formulations.position_bc as position_bc

    monkeypatch.setattr(position_bc, "HANDOVER_GAP", -1.0)
    inst = generate(10, seed=3, layout="clustered")
    res = run_solve(inst, "position-bc", "highs", weights=weights, time_limit_s=120)
    dp = run_solve(inst, "dp", None, weights=weights)
    assert res.status == "optimal" and res.checker["agrees"]
    assert res.objective == pytest.approx(dp.objective, rel=1e-7, abs=1e-9)
    assert res.bound <= dp.objective + 1e-7 * abs(dp.objective)
    if "scan_gap" in res.extra:  # the root did not close it: bpc answered
        assert res.extra["handed_over"]["status"] == "optimal"


def test_aggregated_columns_carry_the_point():
    # the aggregated columns (x_ij, n_p) of a point are its arc and trip-size counts
    from uavbench.formulations.position_bc import _aggregated_values, _with_aggregates
    from uavbench.formulations.position_rcf import reduced_position_model, start_vector

    inst = generate(4, seed=0)
    arcs = [(0, j, 0) for j in range(1, 5)]
    arcs += [(i, j, p) for i in range(1, 5) for j in range(5) if j != i for p in range(1, 5 if j == 0 else 4)]
    tails, heads, pos = (np.array(v) for v in zip(*arcs, strict=True))
    model = reduced_position_model(inst, Weights(1.0, 1.0), tails, heads, pos, two_cycle_rows=False)
    z = start_vector(tails, heads, pos, [[1, 2], [3], [4]])
    wide = _with_aggregates(model, tails, heads, pos)
    full = np.concatenate([z, _aggregated_values(wide, model.num_vars, z)])
    assert wide.max_violation(full) <= 1e-12
    names = dict(zip(wide.var_names[model.num_vars :], full[model.num_vars :].tolist(), strict=True))
    assert names["x_1_2"] == 1.0 and names["x_2_1"] == 0.0 and names["x_0_3"] == 1.0
    assert names["n_1"] == 2.0 and names["n_2"] == 1.0 and names["n_3"] == 0.0
