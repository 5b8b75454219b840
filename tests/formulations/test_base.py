"""The route protocol: every registered formulation, whatever its kind, is run through one
``solve_route(instance, weights, adapter, options)``; its answer agrees with the dynamic program and
with the independent checker."""

from __future__ import annotations

import pytest

from uavbench.errors import UserError
from uavbench.formulations import (
    DecompositionFormulation,
    DirectFormulation,
    FormulationError,
    MilpFormulation,
    formulation_names,
    get_formulation,
)
from uavbench.formulations.base import Route
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.solve import solve_with_weights

KINDS = {
    MilpFormulation: ("milp", "a MILP solver"),
    DirectFormulation: ("direct", None),
    DecompositionFormulation: ("decomposition", "a solver"),
}


def _as_route(form: Route) -> Route:  # mypy checks that every kind satisfies the protocol
    return form


@pytest.mark.parametrize("name", formulation_names())
def test_every_formulation_is_a_route_of_its_kind(name):
    form = _as_route(get_formulation(name))
    (expected,) = [kind for base, kind in KINDS.items() if isinstance(form, base)]
    assert (form.route_kind, form.required_solver) == expected
    assert callable(form.solve_route) and form.info.name == name


def test_the_three_kinds_answer_alike_through_solve_route():
    instance, weights = generate(4, seed=11), Weights(1.0, 30.0)
    options = SolveOptions(time_limit_s=60.0)
    highs = get_solver("highs")
    answers = {
        name: get_formulation(name).solve_route(instance, weights, adapter, options)
        for name, adapter in (("dp", None), ("flow-strong", highs), ("benders", highs))
    }
    costs = {
        name: weights.cost(evaluate(instance, a.trips).energy_j, evaluate(instance, a.trips).aoi_sum_s)
        for name, a in answers.items()
    }
    assert all(a.status == "optimal" for a in answers.values()), {n: a.status for n, a in answers.items()}
    assert max(costs.values()) - min(costs.values()) <= 1e-6 * min(costs.values())
    for name, a in answers.items():  # each route's claim is what the checker recomputes
        assert a.objective == pytest.approx(costs[name], rel=1e-6)
    milp = answers["flow-strong"]
    assert milp.build_time_s > 0 and isinstance(milp.extra["model_size"], dict)


def test_a_route_without_the_solver_it_needs_is_one_clear_error():
    instance = generate(4, seed=11)
    with pytest.raises(FormulationError, match="needs a solver"):
        get_formulation("benders").solve_route(instance, Weights(1.0, 1.0), None, SolveOptions())
    with pytest.raises(UserError, match=r"'flow' needs a MILP solver \(--solver\)"):
        solve_with_weights(instance, get_formulation("flow"), None, Weights(1.0, 1.0), SolveOptions())
