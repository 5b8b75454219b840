"""One route, end to end: instance -> formulation -> solver adapter -> result -> checker.

Every answer goes through :func:`uavbench.instances.evaluation.evaluate`; a solver's claim that the
checker does not reproduce (to 1e-6 relative) is reported as ``mismatch``, never as solved.
"""

from __future__ import annotations

from uavbench.errors import UserError
from uavbench.formulations import (
    Formulation,
    FormulationError,
    UnknownFormulation,
    get_formulation,
)
from uavbench.formulations.base import DirectResult, Route, optimised_weights
from uavbench.formulations.solvers import SolveOptions, SolverAdapter, UnknownSolver, get_solver
from uavbench.instances.evaluation import SolutionError, Weights, evaluate, relative_difference
from uavbench.instances.instance import Instance
from uavbench.normalisation import Normalisation, compute_normalisation
from uavbench.result import RunResult
from uavbench.user_input import check_threads, check_weights

CHECK_RTOL = 1e-6
#: solver name reported for formulations that need none
NO_SOLVER = "none"
#: formulations that need an adapter but have a default one: ``auto`` only uses the solver above
#: K = 12 (else it answers by the dynamic program), so it should not need the user to name one
DEFAULT_SOLVERS = {"auto": "highs"}


def resolve_formulation(name: str) -> Formulation:
    try:
        return get_formulation(name)
    except UnknownFormulation as exc:
        raise UserError(str(exc)) from None


def resolve_solver(name: str) -> SolverAdapter:
    try:
        adapter = get_solver(name)
    except UnknownSolver as exc:
        raise UserError(str(exc)) from None
    probe = adapter.probe()
    if not probe.available:
        raise UserError(f"solver {name!r} is not available: {probe.reason}")
    return adapter


def _base_result(instance: Instance, formulation: Route, solver: str, weights: Weights) -> RunResult:
    return RunResult(
        status="error",
        formulation=formulation.info.name,
        solver=solver,
        instance=instance.name,
        instance_hash=instance.content_hash(),
        num_sensors=instance.num_sensors,
        weights={"energy": weights.energy, "aoi_sum": weights.aoi_sum, "constant": weights.constant},
    )


def _check(
    result: RunResult,
    instance: Instance,
    trips: list[list[int]],
    requested: Weights,
    optimised: Weights,
    claimed_cost: float | None,
    bound_cost: float | None,
    proven: bool,
    optimises_request: bool,
) -> RunResult:
    """Recompute the answer; set objective, bound, gap and the final status."""
    try:
        ev = evaluate(instance, trips)
    except SolutionError as exc:
        result.status = "mismatch"
        result.message = f"the solver's answer is not a valid route: {exc}"
        result.trips = trips
        return result
    own_cost = optimised.cost(ev.energy_j, ev.aoi_sum_s)
    diff = relative_difference(own_cost, claimed_cost) if claimed_cost is not None else 0.0
    result.trips = ev.trips
    result.energy_j = ev.energy_j
    result.aoi_sum_s = ev.aoi_sum_s
    result.avg_aoi_s = ev.avg_aoi_s
    result.objective = requested.value(ev.energy_j, ev.aoi_sum_s)
    result.optimised = {
        "weights": {"energy": optimised.energy, "aoi_sum": optimised.aoi_sum},
        "cost": own_cost,
        "claimed_cost": claimed_cost,
        "bound": bound_cost,
    }
    result.checker = {"cost": own_cost, "claimed_cost": claimed_cost, "relative_difference": diff}
    if bound_cost is not None and optimises_request:
        result.bound = requested.constant + bound_cost
        result.gap = max(0.0, own_cost - bound_cost) / max(abs(own_cost), 1e-10)
    elif bound_cost is not None:
        _energy_only_bound(result, requested, optimised, ev.energy_j, ev.aoi_sum_s, bound_cost, proven)
    if claimed_cost is not None and diff > CHECK_RTOL:
        result.status = "mismatch"
        result.message = (
            f"solver claims cost {claimed_cost:.12g}, checker recomputes {own_cost:.12g} "
            f"(relative difference {diff:.2e})"
        )
        return result
    if bound_cost is not None and bound_cost > own_cost * (1 + CHECK_RTOL) + 1e-12:
        result.status = "mismatch"
        result.message = f"solver's bound {bound_cost:.12g} exceeds the checked cost {own_cost:.12g}"
        return result
    result.checker["agrees"] = True
    if not proven:
        return result
    result.status = "optimal"
    return result


def _energy_only_bound(
    result: RunResult,
    requested: Weights,
    optimised: Weights,
    energy_j: float,
    aoi_sum_s: float,
    bound_cost: float,
    proven: bool,
) -> None:
    """The bound of a route that optimises energy alone (``tsp-mtz``, ``dp-tsp``), in the requested
    objective's terms, over that route's own solutions (its mode): with no AoI weight requested the
    energy bound scales (requested = constant + a E); otherwise only a proven optimum of the route's
    own problem bounds it, by its value (bound = objective, gap 0)."""
    own = requested.cost(energy_j, aoi_sum_s)
    if requested.aoi_sum == 0 and optimised.aoi_sum == 0 and optimised.energy > 0:
        bound = requested.energy * bound_cost / optimised.energy
    elif proven:
        bound = own
    else:
        return
    result.bound = requested.constant + bound
    result.gap = max(0.0, own - bound) / max(abs(own), 1e-10)


def solve_with_weights(
    instance: Instance,
    formulation: Route,
    adapter: SolverAdapter | None,
    weights: Weights,
    options: SolveOptions,
) -> RunResult:
    """Run one route for fixed weights and check its answer."""
    solver_name = adapter.name if adapter is not None else NO_SOLVER
    result = _base_result(instance, formulation, solver_name, weights)
    result.threads = options.threads
    result.time_limit_s = options.time_limit_s
    optimised = optimised_weights(formulation.info, weights)
    # an energy-only route answers the request itself when the request is energy alone
    optimises_request = not formulation.info.energy_only or (weights.energy == 1.0 and weights.aoi_sum == 0.0)
    if adapter is not None:
        result.solver_version = adapter.version()
    if adapter is None and formulation.required_solver is not None:
        raise UserError(f"formulation {formulation.info.name!r} needs {formulation.required_solver} (--solver)")
    try:
        answer = formulation.solve_route(instance, optimised, adapter, options)
    except FormulationError as exc:
        result.status = "not_applicable"
        result.message = str(exc)
        return result
    return _finish(result, instance, answer, weights, optimised, optimises_request)


#: what a route that found no trips may say of itself; anything else is an error
_STATUSES_WITHOUT_TRIPS = ("time_limit", "error", "not_applicable", "infeasible", "unbounded")


def _finish(
    result: RunResult,
    instance: Instance,
    answer: DirectResult,
    requested: Weights,
    optimised: Weights,
    optimises_request: bool,
) -> RunResult:
    """The route's answer, checked: trips recomputed, claims compared, the final status."""
    result.solve_time_s = answer.solve_time_s
    result.build_time_s = answer.build_time_s
    result.message = answer.message
    result.extra.update(answer.extra)
    counted = answer.extra.get("nodes")
    if answer.nodes is not None:
        result.nodes = answer.nodes
    elif isinstance(counted, int):
        result.nodes = counted
    if answer.trips is None:
        result.status = answer.status if answer.status in _STATUSES_WITHOUT_TRIPS else "error"
        if answer.bound_without_trips and answer.bound is not None and optimises_request:
            result.bound = requested.constant + answer.bound
        return result
    result.status = "feasible"
    checked = _check(
        result,
        instance,
        answer.trips,
        requested,
        optimised,
        answer.objective,
        answer.bound,
        proven=answer.status == "optimal",
        optimises_request=optimises_request,
    )
    if answer.status == "time_limit" and checked.status == "feasible":
        checked.status = "time_limit"  # a time-limited method's best answer, checked
    return checked


def run_solve(
    instance: Instance,
    formulation: str,
    solver: str | None,
    *,
    weights: tuple[float, float] | None = None,
    lam: float | None = None,
    time_limit_s: float | None = None,
    threads: int = 1,
    normalisation: Normalisation | None = None,
    verbose: bool = False,
    subproblem_solver: str | None = None,
    iterations: int | None = None,
    seed: int | None = None,
    normalisation_method: str = "exact",
) -> RunResult:
    """The library entry point behind ``uavbench solve``: give raw weights (a, b) or lambda.

    ``subproblem_solver`` names the LP adapter of a decomposition's subproblems (Benders); None
    lets the method choose (Benders: its closed form). ``iterations`` and ``seed`` set the
    heuristic's search budget and seed (given iterations, the clock no longer ends its search).
    ``normalisation_method`` (``exact`` or ``approx``) says how the P2 extremes are found for
    ``lam``; the solver given normalises even when the formulation itself needs none (heuristic, dp)."""
    if (weights is None) == (lam is None):
        raise UserError("give exactly one of --weights A,B and --lambda L")
    check_threads(threads)
    if time_limit_s is not None and not time_limit_s > 0:
        raise UserError(f"--time-limit must be positive, got {time_limit_s}")
    form = resolve_formulation(formulation)
    if iterations is not None or seed is not None:
        from uavbench.formulations.heuristic import HeuristicFormulation

        if not isinstance(form, HeuristicFormulation):
            raise UserError(f"--iterations and --seed apply to the heuristic only, not {formulation!r}")
        if iterations is not None:
            if iterations < 1:
                raise UserError(f"--iterations must be >= 1, got {iterations}")
            form.iterations = int(iterations)
        if seed is not None:
            form.seed = int(seed)
    needs_solver = form.required_solver is not None
    if solver is None:
        solver = DEFAULT_SOLVERS.get(form.info.name)
    adapter = resolve_solver(solver) if (needs_solver and solver not in (None, NO_SOLVER)) else None
    if needs_solver and adapter is None:
        raise UserError(f"formulation {formulation!r} needs a solver: give --solver")
    if subproblem_solver is not None:
        if form.route_kind != "decomposition":
            raise UserError(f"--subproblem-solver applies to decomposition formulations only, not {formulation!r}")
        if subproblem_solver != "closed-form":
            resolve_solver(subproblem_solver)
    options = SolveOptions(
        time_limit_s=time_limit_s, threads=threads, verbose=verbose, subproblem_solver=subproblem_solver
    )
    if lam is not None:
        if normalisation is None:
            norm_adapter = adapter
            if norm_adapter is None and solver not in (None, NO_SOLVER):
                norm_adapter = resolve_solver(solver)
            normalisation = compute_normalisation(instance, form, norm_adapter, options, normalisation_method)
        w = normalisation.weights(lam, instance.num_sensors)
    else:
        assert weights is not None
        try:
            w = Weights(*check_weights(float(weights[0]), float(weights[1])))
        except ValueError as exc:
            raise UserError(f"bad --weights: {exc}") from None
    result = solve_with_weights(instance, form, adapter, w, options)
    if normalisation is not None:
        result.normalisation = normalisation.to_dict()
        result.extra["lambda"] = lam
    return result
