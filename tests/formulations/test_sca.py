"""Trajectory refinement by SCA: the authors' reference pass under several conic solvers, and routes.

Every answer is recomputed by the independent checker (``verify_pass`` re-derives data, speed,
distance, endpoints and the exact energy from the waypoints and durations alone); solvers are
compared with each other; nothing is mocked.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.reference_data import SCA_CASE
from uavbench.formulations.sca import (
    Discretisation,
    RefinementError,
    SCAOptions,
    conic_solver_info,
    get_model,
    refine_pass,
    refine_route,
)
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import PhysicalLayout, instance_from_layout
from uavbench.instances.physics import UAVParams
from uavbench.instances.trajectory import evaluate_refined_route, fly_hover_pass, verify_pass
from uavbench.reference_case import load_reference_case

REFERENCE = SCA_CASE
pytestmark = pytest.mark.skipif(not REFERENCE.is_dir(), reason="the authors' reference .mat files are not present")

SOLVERS = ["clarabel", "ecos", "scs", "mosek"]


@pytest.fixture(scope="module")
def case():
    return load_reference_case(REFERENCE)


@pytest.fixture(scope="module")
def results(case):
    """The reference pass under every available conic solver (both schemes for Clarabel)."""
    out = {}
    for name in SOLVERS:
        if conic_solver_info(name).available:
            out[name] = refine_pass(case.spec, name)
    out["clarabel-zeng"] = refine_pass(case.spec, "clarabel", options=SCAOptions(scheme="zeng"))
    return out


def test_reference_case_is_read_as_stored(case) -> None:
    spec = case.spec
    assert spec.radius_m == 50 and spec.v_max_mps == 30 and spec.data_bits == 5e8
    assert spec.time_weight == pytest.approx(3.3215676e-4, rel=1e-6)
    assert spec.energy_weight == pytest.approx(3.60969738e-6, rel=1e-8)
    assert np.hypot(*(np.subtract(spec.entry_xy, spec.sensor_xy))) == pytest.approx(50.0)
    assert spec.params.rate_bps == pytest.approx(2e6 * np.log2(1 + 0.1 * 1e-6 / (1e-14 * 100**2)), rel=1e-12)


def test_every_solver_passes_the_checker(case, results) -> None:
    assert {"clarabel", "ecos", "scs"} <= set(results)
    disc = Discretisation.paper(case.spec.radius_m, case.delta_max_m)
    for name, res in results.items():
        check = verify_pass(case.spec, res.waypoints, res.durations_s, max_segment_m=disc.delta_max_m)
        assert check.ok, (name, check.failures)
        assert res.status == "converged", name
        assert len(res.durations_s) == disc.segments == 101
        assert check.objective == pytest.approx(res.objective, rel=1e-12)
        assert res.compile_time_s > 0 and res.solve_time_s > 0
        assert res.wall_time_s >= res.compile_time_s + res.solve_time_s


def test_clarabel_and_ecos_agree(results) -> None:
    a, b = results["clarabel"].objective, results["ecos"].objective
    assert abs(a - b) / abs(a) < 1e-4
    zeng = results["clarabel-zeng"].objective
    assert abs(a - zeng) / abs(a) < 1e-4


def test_refined_objective_below_fly_hover(case, results) -> None:
    for v in (case.initial_speed_mps, 18.3):  # the script's 18 m/s and the MR speed
        t, e = fly_hover_pass(case.spec, v)
        for res in results.values():
            assert res.objective < case.spec.objective(t, e)
    # the improvement is large: the UAV flies at ~7 m/s and collects on the way instead of hovering
    assert results["clarabel"].objective < 0.8 * results["clarabel"].fly_hover["objective"]


def test_true_objective_never_increases(results) -> None:
    """With every slack re-tightened at each iterate, the subproblems are inner approximations."""
    for name, res in results.items():
        values = [h.true_objective for h in res.history]
        for before, after in zip(values, values[1:], strict=False):
            assert after <= before * (1 + 1e-7), name
        for h in res.history:  # a subproblem's optimum bounds its point's true objective from above
            assert h.true_objective <= h.subproblem_objective * (1 + 1e-6), name


def test_loose_rule_stops_earlier(results) -> None:
    res = results["clarabel"]
    assert res.loose_stop is not None
    assert res.loose_stop["iteration"] <= res.iterations
    assert res.loose_stop["objective"] >= res.objective * (1 - 1e-9)


def test_dpp_resolves_without_recompiling(case, results) -> None:
    model = get_model(
        Discretisation.paper(), case.spec.params.rotor, case.spec.radius_m, case.spec.v_max_mps, "CLARABEL"
    )
    assert model.problem.is_dcp(dpp=True)
    history = results["clarabel"].history
    assert history[0].compile_s > 5 * max(h.compile_s for h in history[1:])


def test_osqp_is_not_applicable(case) -> None:
    info = conic_solver_info("osqp")
    assert not info.applicable and not info.available
    assert "second-order cone" in info.reason
    with pytest.raises(RefinementError, match="not applicable"):
        refine_pass(case.spec, "osqp")


def test_straight_start_as_in_the_authors_script(case) -> None:
    res = refine_pass(case.spec, "clarabel", options=SCAOptions(initial="straight", scheme="zeng", tol=1e-3))
    assert res.check.ok
    assert res.objective < res.fly_hover["objective"]


def test_k5_route_refines_and_verifies() -> None:
    instance = generate(5, seed=3)
    trips = [[1, 2], [3, 4, 5]]
    ev = evaluate(instance, trips)
    out = refine_route(instance.layout, trips, 1e-5, 1e-3, energy_before_j=ev.energy_j, avg_aoi_before_s=ev.avg_aoi_s)
    assert [p.sensor for p in out.passes] == [1, 2, 3, 4, 5]
    assert [p.time_weight for p in out.passes] == pytest.approx([1e-3, 2e-3, 1e-3, 2e-3, 3e-3])
    again = evaluate_refined_route(instance.layout, trips, {p.sensor: (p.waypoints, p.durations_s) for p in out.passes})
    assert again.ok, again.failures
    assert again.energy_j == pytest.approx(out.energy_after_j, rel=1e-12)
    assert out.energy_after_j < out.energy_before_j
    assert out.avg_aoi_after_s < out.avg_aoi_before_s
    assert all(p.objective < p.fly_hover["objective"] for p in out.passes)


def test_overlapping_discs_and_depot_inside_a_disc() -> None:
    sensors = np.array([[30.0, 0.0], [90.0, 0.0], [400.0, 0.0], [400.0, 20.0]])
    layout = PhysicalLayout(np.array([0.0, 0.0]), sensors, np.full(4, 2e8), UAVParams())
    trips = [[1, 2], [3, 4]]
    ev = evaluate(instance_from_layout(layout), trips)
    out = refine_route(layout, trips, 1e-5, 1e-3, energy_before_j=ev.energy_j, avg_aoi_before_s=ev.avg_aoi_s)
    first = out.passes[0]
    np.testing.assert_allclose(first.waypoints[0], [0.0, 0.0], atol=1e-9)  # starts at the depot
    np.testing.assert_allclose(first.waypoints[-1], out.passes[1].waypoints[0], atol=1e-9)  # hand-over
    assert all(p.check.ok for p in out.passes)
