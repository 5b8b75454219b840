"""Front methods against exhaustive enumeration: every non-dominated point, point for point.

The reference front is derived here from the enumeration of every solution (tests/enumeration.py)
with a filter written in this file; no code of the methods is shared.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tests.enumeration import enumerate_points
from uavbench.formulations import FormulationError
from uavbench.formulations.pareto import build_front, lambda_grid
from uavbench.formulations.solvers import get_solver
from uavbench.instances.evaluation import evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance

RTOL = 1e-7


def _random_matrices(seed: int, n: int = 6):
    rng = np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_instance(
            rng.uniform(1, 10, (n, n)), rng.uniform(1, 10, (n, n)), name=f"rand{seed}", warn_triangle=False
        )


CASES = {
    "uniform-k6": generate(6, seed=2),
    "clustered-k6-corner": generate(6, seed=3, layout="clustered", depot="corner"),
    "uniform-k6-max-corner": generate(6, seed=2, depot="corner", speed="MAX"),
    "uniform-k7-me-data": generate(7, seed=4, speed="ME", data_mbit=(50.0, 900.0)),
    "random-matrices": _random_matrices(0),
    "random-matrices-2": _random_matrices(3),
}
_REFERENCE: dict[tuple[str, str], np.ndarray] = {}


def reference_front(name: str, mode: str) -> np.ndarray:
    """(E, average AoI) of every non-dominated solution, by enumeration and a plain sweep."""
    if (name, mode) not in _REFERENCE:
        pts = sorted(enumerate_points(CASES[name], mode))
        scale_e = max(p[0] for p in pts)
        scale_a = max(p[1] for p in pts)
        front: list[tuple[float, float]] = []
        for e, a in pts:  # ascending energy, then AoI
            if front and e - front[-1][0] <= 1e-9 * scale_e:
                if a < front[-1][1] - 1e-9 * scale_a:
                    front[-1] = (e, a)  # same energy within rounding, better AoI
                continue
            if not front or a < front[-1][1] - 1e-9 * scale_a:
                front.append((e, a))
        _REFERENCE[name, mode] = np.array(front)
    return _REFERENCE[name, mode]


def assert_same_front(front, ref: np.ndarray) -> None:
    got = front.objective_array()
    assert len(got) == len(ref), (len(got), len(ref))
    np.testing.assert_allclose(got, ref, rtol=RTOL)


def assert_points_check(front, instance) -> None:
    energies = [p.energy_j for p in front.points]
    assert energies == sorted(energies)
    for p in front.points:
        ev = evaluate(instance, p.trips)
        assert ev.energy_j == pytest.approx(p.energy_j, rel=1e-12)
        assert ev.avg_aoi_s == pytest.approx(p.avg_aoi_s, rel=1e-12)


def on_front(points: np.ndarray, ref: np.ndarray) -> bool:
    return all(np.isclose(ref, p, rtol=RTOL).all(axis=1).any() for p in points)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("mode", ["multi", "single"])
def test_pareto_dp_equals_enumeration(name, mode):
    inst = CASES[name]
    front = build_front(inst, "pareto-dp", "dp" if mode == "multi" else "dp-hamiltonian")
    assert front.complete and front.status == "exact" and front.mode == mode
    assert_same_front(front, reference_front(name, mode))
    assert_points_check(front, inst)


@pytest.mark.parametrize("name", ["uniform-k6", "uniform-k7-me-data", "random-matrices"])
def test_epsilon_over_dp_equals_enumeration(name):
    inst = CASES[name]
    front = build_front(inst, "epsilon", "dp")
    assert front.complete
    assert_same_front(front, reference_front(name, "multi"))
    assert_points_check(front, inst)


def test_epsilon_single_mode_over_dp():
    name = "uniform-k6-max-corner"
    ref = reference_front(name, "single")
    assert len(ref) > 1  # a case where the single tour has a real trade-off
    assert_same_front(build_front(CASES[name], "epsilon", "dp-hamiltonian"), ref)


@pytest.mark.parametrize(
    ("name", "formulation", "mode"),
    [
        ("uniform-k6", "flow-strong", "multi"),
        ("random-matrices-2", "flow", "multi"),
        ("uniform-k6-max-corner", "hamiltonian", "single"),
    ],
)
def test_epsilon_over_milp_equals_enumeration(name, formulation, mode):
    inst = CASES[name]
    front = build_front(inst, "epsilon", formulation, get_solver("highs"))
    assert front.complete and front.solver == "highs" and front.mode == mode
    assert_same_front(front, reference_front(name, mode))
    assert_points_check(front, inst)


@pytest.mark.parametrize("name", ["uniform-k6", "uniform-k7-me-data", "random-matrices", "clustered-k6-corner"])
def test_weighted_sum_points_lie_on_the_exact_front(name):
    inst = CASES[name]
    ref = reference_front(name, "multi")
    ws = build_front(inst, "weighted-sum", "dp")
    assert not ws.complete and ws.status == "finished"
    got = ws.objective_array()
    assert on_front(got, ref)
    # the two ends are the lexicographic extremes of the front
    np.testing.assert_allclose(got[0], ref[0], rtol=RTOL)
    np.testing.assert_allclose(got[-1], ref[-1], rtol=RTOL)
    # every grid lambda is accounted for, once
    lambdas = sorted(lam for p in ws.points for lam in p.lambdas)
    assert lambdas == lambda_grid(0.01)
    assert_points_check(ws, inst)


def test_weighted_sum_bisection_equals_every_lambda():
    inst = CASES["uniform-k7-me-data"]
    fast = build_front(inst, "weighted-sum", "dp")
    full = build_front(inst, "weighted-sum", "dp", every_lambda=True)
    np.testing.assert_allclose(fast.objective_array(), full.objective_array(), rtol=1e-12)
    assert [p.lambdas for p in fast.points] == [p.lambdas for p in full.points]
    assert fast.solves < full.solves


def test_weighted_sum_over_milp_lies_on_the_exact_front():
    ws = build_front(CASES["uniform-k6"], "weighted-sum", "flow-strong", get_solver("highs"), lambda_step=0.05)
    assert on_front(ws.objective_array(), reference_front("uniform-k6", "multi"))
    assert len(ws.points) >= 3


def test_time_limit_gives_a_partial_exact_subset():
    inst = generate(7, seed=11)
    front = build_front(inst, "epsilon", "flow", get_solver("highs"), time_limit_s=0.5)
    assert front.status == "time_limit" and not front.complete
    exact = build_front(inst, "pareto-dp", "dp").objective_array()
    assert on_front(front.objective_array(), exact)


def test_exact_methods_agree_at_k9():
    inst = generate(9, seed=5, depot="corner")
    a = build_front(inst, "pareto-dp", "dp")
    b = build_front(inst, "epsilon", "dp")
    assert len(a.points) > 15
    np.testing.assert_allclose(a.objective_array(), b.objective_array(), rtol=RTOL)


@pytest.mark.parametrize(
    ("method", "formulation", "fragment"),
    [
        ("epsilon", "tsp-mtz", "energy alone"),
        ("pareto-dp", "flow", "dynamic program only"),
        ("nosuch", "dp", "unknown front method"),
    ],
)
def test_bad_requests(method, formulation, fragment):
    adapter = get_solver("highs") if formulation != "dp" else None
    with pytest.raises(FormulationError, match=fragment):
        build_front(CASES["uniform-k6"], method, formulation, adapter)


def test_lambda_step_must_divide_one():
    with pytest.raises(FormulationError, match="divide 1"):
        build_front(CASES["uniform-k6"], "weighted-sum", "dp", lambda_step=0.3)
