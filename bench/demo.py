"""The default job: one small generated instance, solved every way the suite knows, cross-checked.

Every argument is checked before anything is printed. Exit codes: 0 every exact route agrees; 3 some
route reached the time limit (the others agree); 4 a disagreement, a mismatch or a failed route.
"""

from __future__ import annotations

import sys

from uavbench.errors import UserError
from uavbench.formulations.solvers import Capability, SolveOptions, get_solver, solver_names
from uavbench.instances.evaluation import relative_difference
from uavbench.instances.generate import generate
from uavbench.normalisation import compute_normalisation
from uavbench.result import RunResult
from uavbench.solve import resolve_solver, run_solve
from uavbench.status import HAS_ANSWER, PROVEN, Status

DEFAULT_SOLVER = "highs"
MULTI_ROUTES = [("dp", None), ("flow", "MILP"), ("position", "MILP"), ("position-rcf", "MILP"), ("heuristic", None)]
BASELINES = [("dp-hamiltonian", None), ("hamiltonian", "MILP"), ("tsp-mtz", "MILP"), ("dp-tsp", None), ("star", None)]
EXACT_MULTI = ("dp", "flow", "flow-strong", "position", "position-rcf", "benders-bc-strong")


def _routes(solver: str | None) -> list[tuple[str, str | None]]:
    """The demo's routes; "MILP" stands for the chosen solver (HiGHS by default)."""
    milp = solver or DEFAULT_SOLVER
    routes = [(f, milp if s == "MILP" else s) for f, s in MULTI_ROUTES]
    names = [solver] if solver is not None else solver_names()
    for name in names:
        adapter = get_solver(name)
        if Capability.MIP in adapter.capabilities and adapter.probe().available:
            routes.append(("flow-strong", name))
            if Capability.LAZY_CONSTRAINTS in adapter.capabilities:
                routes.append(("benders-bc-strong", name))
    return routes + [(f, milp if s == "MILP" else s) for f, s in BASELINES]


def _validate(num_sensors: int, lam: float, solver: str | None, time_limit_s: float) -> None:
    if num_sensors < 1:
        raise UserError(f"--sensors must be >= 1, got {num_sensors}")
    if not 0.0 <= lam <= 1.0:
        raise UserError(f"lambda must lie in [0, 1], got {lam}")
    if not time_limit_s > 0:
        raise UserError(f"--time-limit must be positive, got {time_limit_s}")
    if solver is not None:
        adapter = resolve_solver(solver)
        if Capability.MIP not in adapter.capabilities:
            raise UserError(f"solver {solver!r} solves no integer programs: give a MILP --solver")


def run_demo(
    num_sensors: int = 8,
    seed: int = 1,
    lam: float = 0.5,
    solver: str | None = None,
    time_limit_s: float = 60.0,
) -> int:
    _validate(num_sensors, lam, solver, time_limit_s)
    instance = generate(num_sensors, seed=seed)
    routes = _routes(solver)
    milp = resolve_solver(solver or DEFAULT_SOLVER)
    options = SolveOptions(time_limit_s=time_limit_s)
    norm = compute_normalisation(instance, None, milp, options)
    print(
        f"instance {instance.name}: K = {num_sensors} sensors, uniform in a 1000 m square, depot at the centre, "
        f"MR speed, lambda = {lam}; time limit {time_limit_s:g} s per route"
    )
    results: list[RunResult] = []
    header = (
        f"{'formulation':<18} {'solver':<13} {'status':<15} {'objective':>10} {'energy J':>10} "
        f"{'avg AoI s':>10} {'time s':>8}  trips"
    )
    print(header)
    print("-" * len(header))
    for formulation, route_solver in routes:
        r = run_solve(instance, formulation, route_solver, lam=lam, normalisation=norm, time_limit_s=time_limit_s)
        results.append(r)
        obj = "-" if r.objective is None else f"{r.objective:.6f}"
        energy = "-" if r.energy_j is None else f"{r.energy_j:.1f}"
        aoi = "-" if r.avg_aoi_s is None else f"{r.avg_aoi_s:.2f}"
        trips = "" if r.trips is None else " ".join("-".join(map(str, t)) for t in r.trips)
        print(
            f"{formulation:<18} {r.solver:<13} {r.status:<15} {obj:>10} {energy:>10} {aoi:>10} "
            f"{r.solve_time_s + r.build_time_s:>8.3f}  {trips}"
        )
        sys.stdout.flush()
    return _summary(results, time_limit_s)


def _summary(results: list[RunResult], time_limit_s: float) -> int:
    multi = [r for r in results if r.formulation in EXACT_MULTI and r.status in PROVEN]
    timed_out = [r for r in results if r.status == Status.TIME_LIMIT]
    too_large = [r for r in results if r.status == Status.NOT_APPLICABLE and r.formulation.startswith("dp")]
    failed = [r for r in results if r.status not in HAS_ANSWER and r not in too_large]
    print()
    if not multi:
        print("no exact multi-return route finished: nothing to compare")
        bad: list[RunResult] = []
    else:
        reference = next((r for r in multi if r.formulation == "dp"), multi[0])
        bad = [r for r in multi if relative_difference(r.objective or 0.0, reference.objective or 0.0) > 1e-6]
        print(
            f"multi-return optimum {reference.objective:.9f} ({reference.formulation}/{reference.solver}); "
            f"{len(multi)} exact routes agree: {'yes' if not bad else 'NO'}"
        )
    for r in too_large:
        print(f"  not applicable at this K: {r.formulation} ({r.message})")
    for r in timed_out:
        print(f"  time limit of {time_limit_s:g} s reached: {r.formulation}/{r.solver}")
    for r in bad + failed:
        print(f"  problem: {r.formulation}/{r.solver} {r.status} {r.objective} {r.message}")
    if bad or failed or not multi:
        return 4
    return 3 if timed_out else 0
