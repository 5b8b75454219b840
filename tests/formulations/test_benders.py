"""Conformance of the Benders routes (issue 3): the same answers as the direct model and the dynamic
program, checked by the independent checker, on small instances and on the authors' K = 8 case.

* every route x master solver agrees with ``dp`` and the direct ``flow-strong`` optimum to 1e-6;
* the closed-form separation (Lemma 2) and the LP route through HiGHS give the same g(x) and the
  same or equally valid cuts, on random integral x with and without subtours;
* Clarabel and OSQP as the subproblem solver: right answer, or an honest status (the checker and the
  comparison with ``dp`` decide; what happened is recorded with ``record_property``);
* solvers without lazy constraints are not applicable with the reason; the rounding trap of the
  authors' lazy-cut code never turns into a wrong "optimal"; a tiny time limit ends cleanly.

The classic loop is slow by nature (one master MILP per cut), so it runs on the smallest cases only.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tests.formulations.test_routes import CASES, REFERENCE, REFERENCE_OPTIMUM, solver_or_skip
from uavbench.formulations import get_formulation
from uavbench.formulations.benders import BendersBranchAndCutFormulation
from uavbench.formulations.benders_cuts import BendersData, Separation, SeparationResult, cut_value
from uavbench.formulations.solvers import Capability, SolveOptions, SolverAdapter, SolverResult, Status, get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.fileformat import import_coefficients
from uavbench.instances.generate import generate
from uavbench.solve import run_solve, solve_with_weights

RTOL = 1e-6
LIMIT_S = 120

CLASSIC_CASES = ["K4-uniform-lambda0.5", "K5-clustered-weights"]
STRONG_CLASSIC_CASES = [*CLASSIC_CASES, "K7-clustered-lambda0.8"]
PLAIN_BC_CASES = [*CLASSIC_CASES, "K6-uniform-lambda0.3"]
ALL_CASES = list(CASES)
BC_SOLVERS = ["scip", "mathopt-scip", "gurobi"]

ROUTES = (
    [(c, "benders", s) for c in CLASSIC_CASES for s in ("highs", "scip")]
    + [(c, "benders-strong", s) for c in STRONG_CLASSIC_CASES for s in ("highs", "scip")]
    + [(c, "benders-bc", s) for c in PLAIN_BC_CASES for s in BC_SOLVERS]
    + [(c, "benders-bc-strong", s) for c in ALL_CASES for s in BC_SOLVERS]
    + [(c, "benders-scip", "scip") for c in PLAIN_BC_CASES]
)


@functools.cache
def reference_answers(case: str) -> tuple[Weights, float, float]:
    """(optimised weights, dp optimum, direct flow-strong optimum on HiGHS) of a case."""
    instance, objective = CASES[case]
    dp = run_solve(instance, "dp", None, **objective)
    assert dp.status == "optimal" and dp.checker["agrees"]
    weights = Weights(dp.optimised["weights"]["energy"], dp.optimised["weights"]["aoi_sum"])
    direct = run_solve(instance, "flow-strong", "highs", time_limit_s=LIMIT_S, **objective)
    assert direct.status == "optimal", direct.message
    return weights, float(dp.optimised["cost"]), float(direct.optimised["cost"])


def assert_agrees(result, case: str) -> None:
    weights, dp_cost, flow_cost = reference_answers(case)
    assert result.status == "optimal", f"{result.status}: {result.message}"
    assert result.checker["agrees"]
    assert result.optimised["weights"]["energy"] == pytest.approx(weights.energy, rel=1e-12)
    assert result.optimised["weights"]["aoi_sum"] == pytest.approx(weights.aoi_sum, rel=1e-12)
    assert result.optimised["cost"] == pytest.approx(dp_cost, rel=RTOL)
    assert result.optimised["cost"] == pytest.approx(flow_cost, rel=RTOL)
    if result.bound is not None:
        assert result.bound <= result.objective + RTOL * max(1.0, abs(result.objective))


@pytest.mark.parametrize("case, formulation, solver", ROUTES)
def test_benders_route_agrees_with_dp_and_flow(case, formulation, solver, record_property):
    solver_or_skip(solver)
    instance, objective = CASES[case]
    result = run_solve(instance, formulation, solver, time_limit_s=LIMIT_S, **objective)
    record_property("status", result.status)
    record_property("solve_time_s", result.solve_time_s)
    assert_agrees(result, case)
    extra = result.extra
    if formulation.startswith("benders-bc"):
        assert extra["separation"] == "closed-form"
        assert extra["max_optimality_cut_error"] == 0.0  # the closed form is exactly dual feasible
        assert abs(extra["theta_minus_g"]) <= RTOL * max(1.0, result.optimised["cost"])
    if formulation in ("benders", "benders-strong"):
        iterations = extra["iterations"]
        assert extra["num_iterations"] == len(iterations) >= 1
        lbs = [it["lower_bound"] for it in iterations]
        ubs = [it["best_upper_bound"] for it in iterations if it["best_upper_bound"] is not None]
        assert all(b >= a - 1e-9 * max(1.0, abs(a)) for a, b in zip(lbs, lbs[1:], strict=False))
        assert all(b <= a for a, b in zip(ubs, ubs[1:], strict=False))
        assert ubs[-1] == pytest.approx(result.optimised["cost"], rel=1e-9)
        assert lbs[-1] <= ubs[-1] * (1 + 1e-9) + 1e-12
        kinds = {it["cut_type"] for it in iterations}
        assert kinds <= {"optimality", "feasibility", "sec", "none"}
        cuts = extra["optimality_cuts"] + extra["feasibility_cuts"] + extra["sec_cuts"]
        assert cuts == sum(it["cuts_added"] for it in iterations)
        if formulation == "benders":
            assert extra["sec_cuts"] == 0 and not extra["tight"] and not extra["pareto"]


@pytest.mark.parametrize("solver", ["scip", "gurobi"])
def test_reference_instance_with_strong_branch_and_cut(solver):
    """The authors' K = 8 coefficients with --weights 1,1 reach their optimum 895.2498744759."""
    solver_or_skip(solver)
    instance = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    result = run_solve(instance, "benders-bc-strong", solver, weights=(1.0, 1.0), time_limit_s=LIMIT_S)
    assert result.status == "optimal", result.message
    assert result.checker["agrees"]
    assert result.objective == pytest.approx(REFERENCE_OPTIMUM, rel=1e-9)


@pytest.mark.parametrize("solver", ["highs", "cpsat", "cbc"])
@pytest.mark.parametrize("formulation", ["benders-bc", "benders-bc-strong"])
def test_branch_and_cut_needs_lazy_constraints(formulation, solver):
    adapter = solver_or_skip(solver)
    assert Capability.LAZY_CONSTRAINTS not in adapter.capabilities
    instance, objective = CASES["K4-uniform-lambda0.5"]
    result = run_solve(instance, formulation, solver, time_limit_s=LIMIT_S, **objective)
    assert result.status == "not_applicable"
    assert "lazy-constraint" in result.message and solver in result.message
    assert result.trips is None


def test_framework_route_needs_a_framework():
    instance, objective = CASES["K4-uniform-lambda0.5"]
    result = run_solve(instance, "benders-scip", "highs", **objective)
    assert result.status == "not_applicable" and "Benders framework" in result.message


# -- closed form against the LP route -------------------------------------------------------------


def _random_x(data: BendersData, rng: np.random.Generator) -> np.ndarray:
    """A random 0/1 x meeting the master's degree rows: the cycles of a random permutation of the
    sensors, each either cut open into trips through the depot or left as a subtour."""
    k = data.num_sensors
    perm = rng.permutation(np.arange(1, k + 1))
    succ = dict(zip(range(1, k + 1), (int(p) for p in perm), strict=True))
    x = np.zeros(data.num_arcs)
    seen: set[int] = set()
    for start in range(1, k + 1):
        if start in seen:
            continue
        cycle = [start]
        seen.add(start)
        while succ[cycle[-1]] != start:
            cycle.append(succ[cycle[-1]])
            seen.add(cycle[-1])
        if len(cycle) > 1 and rng.random() < 0.35:
            path = [*cycle, cycle[0]]
        else:
            extra_splits = rng.choice(len(cycle), int(rng.integers(0, len(cycle))), replace=False)
            splits = sorted({0, *(int(i) for i in extra_splits)})
            path = []
            for a, b in zip(splits, [*splits[1:], len(cycle)], strict=True):
                path += [0, *cycle[a:b]]
            path.append(0)
        for a, b in zip(path, path[1:], strict=False):
            x[data.position[a, b]] = 1.0
    return x


def _trips_of(data: BendersData, x: np.ndarray) -> list[list[int]] | None:
    """The trips of x followed from the depot, or None if some sensor lies on a subtour."""
    succ = {int(data.tail[a]): int(data.head[a]) for a in np.flatnonzero(x > 0.5) if data.tail[a] != 0}
    trips = []
    for a in np.flatnonzero(x > 0.5):
        if data.tail[a] != 0:
            continue
        trip = [int(data.head[a])]
        while succ[trip[-1]] != 0 and len(trip) <= data.num_sensors:
            trip.append(succ[trip[-1]])
        trips.append(trip)
    visited = sorted(s for t in trips for s in t)
    return trips if visited == list(range(1, data.num_sensors + 1)) else None


CUT_INSTANCES = {
    "K5-uniform-weights": (generate(5, seed=31), Weights(1.0, 30.0)),
    "K6-clustered-small-aoi-weight": (generate(6, seed=32, layout="clustered"), Weights(2e-4, 1e-3)),
}
CUT_CONFIGS = {"P5": (False, False), "P5-pareto": (False, True), "P5+": (True, False), "P5+-pareto": (True, True)}


@pytest.mark.parametrize("config", list(CUT_CONFIGS))
@pytest.mark.parametrize("name", list(CUT_INSTANCES))
def test_closed_form_matches_lp_route(name, config, record_property):
    instance, weights = CUT_INSTANCES[name]
    tight, pareto = CUT_CONFIGS[config]
    data = BendersData.of(instance, weights)
    closed = Separation(data, None, tight=tight, pareto=pareto)
    lp = Separation(data, get_solver("highs"), tight=tight, pareto=pareto)
    rng = np.random.default_rng(7)
    xs = [_random_x(data, rng) for _ in range(24)]
    trips = [_trips_of(data, x) for x in xs]
    feasible = [(x, t) for x, t in zip(xs, trips, strict=True) if t is not None]
    assert feasible and len(feasible) < len(xs)  # both kinds are exercised
    scale = max(1.0, float(np.abs(data.cost_y).max()))
    tol = 1e-7 * scale
    same_everywhere = 0
    core_gap = 0.0
    for x, t in zip(xs, trips, strict=True):
        a, b = closed.separate(x), lp.separate(x)
        assert a.feasible == b.feasible == (t is not None)
        # each cut evaluated at every sampled x and at the core point
        points = [y for y, _ in feasible]
        va = np.array([cut_value(a.cuts[0], y) for y in points])
        vb = np.array([cut_value(b.cuts[0], y) for y in points])
        truth = np.array([weights.aoi_sum * evaluate(instance, s).aoi_sum_s for _, s in feasible])
        if t is not None:
            g = weights.aoi_sum * evaluate(instance, t).aoi_sum_s
            assert a.value == pytest.approx(g, rel=1e-9) and b.value == pytest.approx(g, rel=1e-9)
            assert cut_value(a.cuts[0], x) == pytest.approx(g, abs=tol)  # tight where it was made
            assert cut_value(b.cuts[0], x) == pytest.approx(g, abs=tol)
            assert np.all(va <= truth + tol) and np.all(vb <= truth + tol)  # valid elsewhere
            if pareto:  # Magnanti-Wong: the LP picks the best optimal dual at the core exactly
                core = closed.closed.core
                core_gap = max(core_gap, cut_value(b.cuts[0], core) - cut_value(a.cuts[0], core))
                assert cut_value(a.cuts[0], core) <= cut_value(b.cuts[0], core) + tol
        else:
            assert a.kind == b.kind == "feasibility"
            assert cut_value(a.cuts[0], x) > 1e-6 and cut_value(b.cuts[0], x) > 1e-6  # x is cut off
            assert np.all(va <= 1e-9) and np.all(vb <= 1e-9)  # no feasible x is
            assert np.allclose(va, vb, atol=1e-9)
            assert cut_value(a.cuts[0], x) == pytest.approx(cut_value(b.cuts[0], x), abs=1e-9)
        same_everywhere += bool(np.allclose(va, vb, atol=tol))
    record_property("cuts_equal_at_every_sample", f"{same_everywhere}/{len(xs)}")
    record_property("closed_form_core_shortfall", core_gap)
    if not tight:
        # on P5 the closed form's dual (least gamma, alpha from the trips) is the one HiGHS returns too
        assert same_everywhere == len(xs)


def test_closed_form_sec_cuts_are_subtour_elimination_rows():
    instance, weights = CUT_INSTANCES["K5-uniform-weights"]
    data = BendersData.of(instance, weights)
    sep = Separation(data, None, tight=True, pareto=True, sec=True)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = _random_x(data, rng)
        res = sep.separate(x)
        if _trips_of(data, x) is not None:
            assert res.kind == "optimality"
            continue
        assert res.kind == "sec" and res.cuts
        for cut, cycle in zip(res.cuts, res.cycles, strict=True):
            inside = set(cycle)
            arcs = {data.arcs[i] for i in cut.index}
            assert arcs == {(i, j) for (i, j) in data.arcs if i in inside and j not in inside}
            assert cut.lower == 1.0 and cut.activity(np.concatenate([x, [0.0]])) == 0.0


# -- the rounding trap ----------------------------------------------------------------------------


def _x_of_trips(data: BendersData, trips: list[list[int]]) -> np.ndarray:
    x = np.zeros(data.num_arcs)
    for trip in trips:
        path = [0, *trip, 0]
        for a, b in zip(path, path[1:], strict=False):
            x[data.position[a, b]] = 1.0
    return x


@pytest.mark.parametrize("eps", [1e-7, 6e-7, 5e-6])
def test_rounding_protects_the_lp_route_from_near_integral_values(eps, record_property):
    """Callback values up to ~1e-5 from 0/1 (a MIP solver's integrality tolerance): rounded, the LP
    route sees the incumbent's own subproblem; unrounded it sees another LP - one trip through all K
    sensors loses capacity K * eps on its last arc and turns infeasible. Whatever it returns, its cut
    stays valid at the incumbent (duals and rays do not depend on x)."""
    instance = generate(5, seed=33)
    weights = Weights(1.0, 20.0)
    data = BendersData.of(instance, weights)
    highs = get_solver("highs")
    for trips in ([[3, 1, 5, 2, 4]], [[1, 2], [3, 4, 5]]):
        x = _x_of_trips(data, trips)
        g = weights.aoi_sum * evaluate(instance, trips).aoi_sum_s
        near = np.where(x > 0.5, 1.0 - eps, eps)
        rounded = Separation(data, highs, round_values=True).separate(near)
        assert rounded.feasible and rounded.value == pytest.approx(g, rel=1e-9)
        assert cut_value(rounded.cuts[0], x) == pytest.approx(g, rel=1e-9)
        raw = Separation(data, highs, round_values=False).separate(near)
        record_property(f"raw_{len(trips)}_trips", f"{raw.kind} value={raw.value}")
        if raw.feasible:
            assert cut_value(raw.cuts[0], x) <= g * (1 + 1e-9)
        else:
            assert raw.kind == "feasibility" and len(trips) == 1  # only a full trip loses feasibility
            assert cut_value(raw.cuts[0], x) <= 1e-9  # the ray does not cut off the true incumbent


@pytest.mark.slow
@pytest.mark.parametrize("subproblem", ["highs"])
def test_rounding_trap_never_gives_a_wrong_optimal(subproblem, monkeypatch, record_property):
    """The authors' setting: plain lazy-cut Benders on Gurobi, the LP route, callback values taken as
    they come. The Gurobi adapter rounds before the separator, so that rounding is switched off here
    too (``round_integers`` made the identity) and the separation is told not to round. The suite may
    then be right, or say mismatch/error (bench/solve.py compares the claim C^E x + theta with the
    checker when theta and g disagree) - never report a wrong value as optimal."""
    adapter = solver_or_skip("gurobi")
    import uavbench.formulations.solvers.gurobi as gurobi_module

    off_integral: list[float] = []

    def as_they_come(model, x):
        x = np.asarray(x, dtype=float)
        ints = x[model.is_integer]
        off_integral.append(float(np.abs(ints - np.round(ints)).max(initial=0.0)))
        return x

    monkeypatch.setattr(gurobi_module, "round_integers", as_they_come)
    instance = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    formulation = BendersBranchAndCutFormulation(round_values=False)
    options = SolveOptions(time_limit_s=LIMIT_S, threads=1, subproblem_solver=subproblem)
    result = solve_with_weights(instance, formulation, adapter, Weights(1.0, 1.0), options)
    record_property("status", result.status)
    record_property("objective", result.objective)
    record_property("theta_minus_g", result.extra.get("theta_minus_g"))
    record_property("max_callback_off_integral", max(off_integral, default=0.0))
    assert off_integral, "the separator was never called"
    if result.status == "optimal":
        assert result.objective == pytest.approx(REFERENCE_OPTIMUM, rel=1e-9)
        assert abs(result.extra["theta_minus_g"]) <= RTOL * REFERENCE_OPTIMUM
    else:
        assert result.status in ("mismatch", "error"), result.message


def test_disagreeing_theta_is_a_mismatch_not_an_optimum():
    """What bench/solve.py does with a lazy-cut answer whose theta is not g(x) - the authors' trap,
    forced: a separation that keeps its feasibility cuts but never returns an optimality cut, so the
    solver keeps theta at 0. The claim stays the solver's C^E x + theta, which the checker does not
    reproduce: mismatch, not optimal."""
    instance, _ = CASES["K4-uniform-lambda0.5"]

    class NoOptimalityCuts(BendersBranchAndCutFormulation):
        def _separation(self, data, lp, options, round_values=True):
            sep = super()._separation(data, lp, options, round_values)
            honest = sep.separate

            def separate(values):
                res = honest(values)
                return SeparationResult(True, 0.0, [], "optimality", []) if res.feasible else res

            sep.separate = separate  # type: ignore[method-assign]
            return sep

    weights = reference_answers("K4-uniform-lambda0.5")[0]
    result = solve_with_weights(instance, NoOptimalityCuts(), get_solver("scip"), weights, SolveOptions(threads=1))
    assert result.status == "mismatch", result.message
    assert result.extra["theta_minus_g"] < 0


# -- inexact LP solvers for the subproblem ---------------------------------------------------------

LP_SUB_ROUTES = (
    [(c, "benders-bc-strong", "scip") for c in PLAIN_BC_CASES]
    + [(c, "benders-strong", "highs") for c in CLASSIC_CASES]
    + [("K4-uniform-lambda0.5", "benders-bc", "scip")]
)


@pytest.mark.parametrize("subproblem", ["highs", "clarabel", "osqp"])
@pytest.mark.parametrize("case, formulation, solver", LP_SUB_ROUTES)
def test_lp_subproblem_solver_is_right_or_honest(case, formulation, solver, subproblem, record_property):
    instance, objective = CASES[case]
    result = run_solve(instance, formulation, solver, time_limit_s=LIMIT_S, subproblem_solver=subproblem, **objective)
    extra = result.extra
    record_property("status", result.status)
    record_property("message", result.message)
    for key in ("suspect_cuts", "max_dual_infeasibility", "max_optimality_cut_error", "max_feasibility_cut_error"):
        record_property(key, extra.get(key))
    _, dp_cost, _ = reference_answers(case)
    if result.status in ("error", "mismatch"):
        assert result.message  # said, with its reason
        return
    assert extra["separation"] == f"lp:{subproblem}"
    assert result.checker["agrees"]
    if subproblem == "highs":
        assert extra["suspect_cuts"] == 0  # a simplex vertex is dual feasible to roundoff
        assert result.status == "optimal"
    if result.status == "optimal":
        # an optimal claim rests on cuts whose worst error is within the tolerance, and is right
        assert extra["max_optimality_cut_error"] <= RTOL * max(1.0, result.optimised["cost"])
        assert result.optimised["cost"] == pytest.approx(dp_cost, rel=RTOL)
    else:
        assert result.status in ("feasible", "time_limit")
        assert "not proven" in result.message or result.status == "time_limit"
        assert result.optimised["cost"] >= dp_cost * (1 - RTOL)


def test_unknown_or_unfit_subproblem_solver_is_not_applicable():
    instance, _ = CASES["K4-uniform-lambda0.5"]
    formulation = get_formulation("benders-bc-strong")
    weights = reference_answers("K4-uniform-lambda0.5")[0]
    for name, word in (("cpsat", "lp_duals"), ("no-such-solver", "unknown solver")):
        options = SolveOptions(threads=1, subproblem_solver=name)
        result = solve_with_weights(instance, formulation, get_solver("scip"), weights, options)
        assert result.status == "not_applicable" and word in result.message


# -- limits ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["highs", "scip"])
@pytest.mark.parametrize("limit", [0.01, 0.3])
def test_classic_benders_time_limit_is_clean(solver, limit):
    instance, objective = CASES["K6-corner-weights"]  # the classic loop needs far longer here
    result = run_solve(instance, "benders", solver, time_limit_s=limit, **objective)
    assert result.status == "time_limit", result.message
    assert result.solve_time_s < limit + 5.0
    assert "time limit" in result.message
    if result.trips is not None:  # its best answer so far, checked
        assert result.checker["agrees"]
        if result.bound is not None:
            assert result.bound <= result.objective + 1e-9


class CannedMaster(SolverAdapter):
    """A lazy-constraint "solver" that returns a fixed answer for the master: x of given trips and a
    chosen theta, with a chosen status and bound (what a real solver may hand back)."""

    name = "canned"
    capabilities = frozenset(
        {Capability.MIP, Capability.CONTINUOUS, Capability.FRACTIONAL_ROWS, Capability.LAZY_CONSTRAINTS}
    )

    def __init__(self, trips, theta: float, status: Status, bound_shift: float) -> None:
        self.trips, self.theta, self.status, self.bound_shift = trips, theta, status, bound_shift

    def _import(self):
        return None

    def version(self):
        return None

    def solve(self, model, options, separator=None):
        k = int(model.metadata["num_sensors"])
        arcs = [(i, j) for i in range(k + 1) for j in range(k + 1) if i != j]
        x = np.zeros(model.num_vars)
        for trip in self.trips:
            path = [0, *trip, 0]
            for a, b in zip(path, path[1:], strict=False):
                x[arcs.index((a, b))] = 1.0
        x[len(arcs)] = self.theta  # the master's last column
        objective = float(model.objective @ x)
        return SolverResult(self.status, x=x, objective=objective, bound=objective + self.bound_shift, nodes=1)


@pytest.mark.parametrize(
    "status, theta_over_g, bound_shift, expected",
    [
        (Status.TIME_LIMIT, 5.0, -50.0, "time_limit"),  # a heuristic incumbent: theta above g is fine
        (Status.OPTIMAL, 5.0, 0.0, "mismatch"),  # "optimal" with a bound above the incumbent's true cost
        (Status.OPTIMAL, -5.0, 0.0, "mismatch"),  # theta below g: the trap
        (Status.OPTIMAL, 0.0, 0.0, "optimal"),
    ],
)
def test_theta_against_g_at_the_end(status, theta_over_g, bound_shift, expected):
    instance = generate(4, seed=41)
    weights = Weights(1.0, 10.0)
    trips = [[1, 2], [3, 4]]
    g = weights.aoi_sum * evaluate(instance, trips).aoi_sum_s
    adapter = CannedMaster(trips, g + theta_over_g, status, bound_shift)
    result = solve_with_weights(instance, BendersBranchAndCutFormulation(), adapter, weights, SolveOptions())
    assert result.status == expected, result.message
    assert result.extra["theta_minus_g"] == pytest.approx(theta_over_g, abs=1e-9)
    if expected != "mismatch":
        assert result.checker["agrees"]
        assert result.optimised["cost"] == pytest.approx(weights.cost(*_energy_aoi(instance, trips)), rel=1e-12)


def _energy_aoi(instance, trips):
    ev = evaluate(instance, trips)
    return ev.energy_j, ev.aoi_sum_s
