"""The staircase route of one pair (formulations/pareto_pair.py): boxes closed at their own weights
give the same front as the bi-objective DP (itself checked against exhaustive enumeration)."""

from __future__ import annotations

import numpy as np

from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_exact import two_phase_front
from uavbench.formulations.solvers import get_solver
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import generate

HIGHS = get_solver("highs")
# labels=False below: these tests are of the MILP and trip-enumeration routes, which the label
# program (pareto_labels, on by default) would otherwise pre-empt at the energy end


def test_boxes_closed_at_their_own_weights_agree_with_the_dp() -> None:
    inst = generate(10, seed=0)
    k = inst.num_sensors
    result = two_phase_front(inst, HIGHS, labels=False)
    assert result.complete and result.proof["all_closed"]
    moved = [r for r in result.proof["pairs"] if r.get("box_weights", {}).get("slope_factor", 1.0) != 1.0]
    assert moved  # some box was closed at weights other than its segment's normal
    assert any("skipped" in r.get("phase1", {}) for r in result.proof["pairs"])  # off-hull pairs: no phase 1
    got = np.array(sorted((p.energy, p.aoi_sum / k) for p in result.points))
    np.testing.assert_allclose(got, build_front(inst, "pareto-dp", "dp").objective_array(), rtol=1e-7)
    for p in result.points:
        ev = evaluate(inst, p.trips)
        assert np.isclose(ev.energy_j, p.energy, rtol=1e-12) and np.isclose(ev.aoi_sum_s, p.aoi_sum, rtol=1e-12)
