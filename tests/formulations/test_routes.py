"""Conformance of every (formulation, solver) route on small instances with known answers.

The optimum of each case is known independently: by exhaustive enumeration (K <= 6) and by the
dynamic program (which is itself checked against enumeration in test_dp.py). Every answer must pass
the checker and agree to 1e-6 relative; optimality is claimed with a 1e-9 gap tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.enumeration import enumerate_optimum
from tests.reference_data import BENDERS_CASE
from uavbench.formulations import get_formulation
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.solvers import REQUIRED_SOLVERS, Capability, SolveOptions, get_solver, solver_names
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.fileformat import import_coefficients
from uavbench.instances.generate import generate
from uavbench.solve import run_solve, solve_with_weights

REFERENCE = BENDERS_CASE
REFERENCE_OPTIMUM = 895.2498744759

CASES = {
    "K4-uniform-lambda0.5": (generate(4, seed=11), {"lam": 0.5}),
    "K5-clustered-weights": (generate(5, seed=12, layout="clustered"), {"weights": (1.0, 40.0)}),
    "K6-uniform-lambda0.3": (generate(6, seed=13), {"lam": 0.3}),
    "K6-corner-weights": (generate(6, seed=14, depot="corner", data_mbit=(100.0, 800.0)), {"weights": (0.01, 1.0)}),
    "K7-clustered-lambda0.8": (generate(7, seed=15, layout="clustered"), {"lam": 0.8}),
}
MILP_FORMULATIONS = ["flow", "flow-strong", "position", "hamiltonian", "tsp-mtz"]
DP_FOR = {"flow": "multi", "flow-strong": "multi", "position": "multi", "hamiltonian": "single"}


def solver_or_skip(name: str):
    adapter = get_solver(name)
    probe = adapter.probe()
    if not probe.available:
        if name in REQUIRED_SOLVERS:
            pytest.fail(f"required solver {name} unavailable: {probe.reason}")
        pytest.skip(f"optional solver {name} unavailable: {probe.reason}")
    return adapter


def expected_cost(instance, formulation: str, weights: Weights) -> float:
    if formulation == "tsp-mtz":
        ev = evaluate(instance, solve_dp(instance, Weights(1, 0), Weights(0, 1), "single"))
        return ev.energy_j
    trips = solve_dp(instance, weights, mode=DP_FOR[formulation])
    ev = evaluate(instance, trips)
    return weights.cost(ev.energy_j, ev.aoi_sum_s)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("formulation", MILP_FORMULATIONS)
@pytest.mark.parametrize("solver", solver_names())
def test_route_agrees_with_exact_optimum(case, formulation, solver):
    adapter = solver_or_skip(solver)
    instance, objective = CASES[case]
    result = run_solve(instance, formulation, solver, time_limit_s=120, **objective)
    if Capability.MIP not in adapter.capabilities:
        # a route the adapter cannot take is refused from its capability set, with the reason
        assert result.status == "not_applicable" and "integer" in result.message
        return
    assert result.status == "optimal", result.message
    assert result.checker["agrees"]
    weights = Weights(result.optimised["weights"]["energy"], result.optimised["weights"]["aoi_sum"])
    expected = expected_cost(instance, formulation, weights)
    assert result.optimised["cost"] == pytest.approx(expected, rel=1e-6)
    if instance.num_sensors <= 6 and formulation != "tsp-mtz":
        mode = DP_FOR[formulation]
        assert result.optimised["cost"] == pytest.approx(enumerate_optimum(instance, weights, mode), rel=1e-6)
    if formulation == "hamiltonian" or formulation == "tsp-mtz":
        assert len(result.trips) == 1
    if result.bound is not None:
        assert result.bound <= result.objective + 1e-6 * max(1.0, abs(result.objective))


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("formulation", ["dp", "dp-hamiltonian", "dp-tsp", "star"])
def test_direct_routes(case, formulation):
    instance, objective = CASES[case]
    result = run_solve(instance, formulation, None, **objective)
    assert result.checker["agrees"]
    if formulation == "star":
        assert result.trips == [[s] for s in instance.sensors]
        return
    assert result.status == "optimal"
    weights = Weights(result.optimised["weights"]["energy"], result.optimised["weights"]["aoi_sum"])
    mode = "multi" if formulation == "dp" else "single"
    if instance.num_sensors <= 6:
        assert result.optimised["cost"] == pytest.approx(enumerate_optimum(instance, weights, mode), rel=1e-9)


@pytest.mark.parametrize("solver", solver_names())
@pytest.mark.parametrize("formulation", ["flow", "flow-strong", "position"])
def test_reference_instance_optimum(formulation, solver):
    """The authors' K = 8 coefficients with --weights 1,1: their objective, optimum 895.2498744759."""
    adapter = solver_or_skip(solver)
    instance = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    result = run_solve(instance, formulation, solver, weights=(1.0, 1.0), time_limit_s=300)
    if Capability.MIP not in adapter.capabilities:
        assert result.status == "not_applicable" and "integer" in result.message
        return
    assert result.status == "optimal", result.message
    assert result.objective == pytest.approx(REFERENCE_OPTIMUM, rel=1e-9)


def test_reference_instance_dp_optimum():
    instance = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    result = run_solve(instance, "dp", None, weights=(1.0, 1.0))
    assert result.objective == pytest.approx(REFERENCE_OPTIMUM, rel=1e-12)


def root_bound(instance, formulation: str, weights: Weights) -> float:
    built = get_formulation(formulation).build(instance, weights)
    relaxed = built.model.with_objective(built.model.objective)
    relaxed.is_integer = np.zeros_like(relaxed.is_integer)
    res = get_solver("highs").solve(relaxed, SolveOptions())
    return float(res.objective)


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_strong_flow_has_same_optimum_and_higher_root_bound(seed):
    instance = generate(6, seed=seed)
    weights = Weights(1.0, 30.0)
    plain, strong = root_bound(instance, "flow", weights), root_bound(instance, "flow-strong", weights)
    assert strong >= plain - 1e-9
    highs = get_solver("highs")
    form_plain, form_strong = get_formulation("flow"), get_formulation("flow-strong")
    a = solve_with_weights(instance, form_plain, highs, weights, SolveOptions())
    b = solve_with_weights(instance, form_strong, highs, weights, SolveOptions())
    assert a.objective == pytest.approx(b.objective, rel=1e-9)


def test_strong_flow_root_bound_on_reference_instance():
    instance = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    plain = root_bound(instance, "flow", Weights(1, 1))
    strong = root_bound(instance, "flow-strong", Weights(1, 1))
    assert plain == pytest.approx(647.02, abs=0.01)  # as measured on the authors' case
    assert strong >= 761.18
    assert strong < REFERENCE_OPTIMUM


@pytest.mark.parametrize(("formulation", "solver"), [("dp-tsp", None), ("tsp-mtz", "highs")])
def test_energy_only_routes_report_their_bound(formulation, solver):
    """An energy-only route solved to optimality reports a bound: the scaled energy bound when the
    request has no AoI weight, its own value otherwise (issue 14)."""
    inst = generate(6, seed=3)
    for weights in ((1.0, 0.0), (2.5, 0.0), (1.0, 30.0)):
        result = run_solve(inst, formulation, solver, weights=weights)
        assert result.status == "optimal" and result.checker["agrees"]
        assert result.bound == pytest.approx(result.objective, rel=1e-9)
        assert result.gap == pytest.approx(0.0, abs=1e-9)
