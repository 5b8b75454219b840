"""The default job: one small generated instance, solved every way the suite knows, cross-checked."""

from __future__ import annotations

import sys

from uavbench.formulations.solvers import Capability, SolveOptions, get_solver, solver_names
from uavbench.instances.evaluation import relative_difference
from uavbench.instances.generate import generate
from uavbench.normalisation import compute_normalisation
from uavbench.result import RunResult
from uavbench.solve import run_solve

MULTI_ROUTES = [("dp", None), ("flow", "highs"), ("position", "highs"), ("position-rcf", "highs"), ("heuristic", None)]
BASELINES = [("dp-hamiltonian", None), ("hamiltonian", "highs"), ("tsp-mtz", "highs"), ("dp-tsp", None), ("star", None)]


def run_demo(num_sensors: int = 8, seed: int = 1, lam: float = 0.5) -> int:
    instance = generate(num_sensors, seed=seed)
    print(
        f"instance {instance.name}: K = {num_sensors} sensors, uniform in a 1000 m square, depot at the centre, "
        f"MR speed, lambda = {lam}"
    )
    norm = compute_normalisation(instance, None, None, SolveOptions())
    routes = list(MULTI_ROUTES)
    for name in solver_names():
        adapter = get_solver(name)
        if Capability.MIP in adapter.capabilities and adapter.probe().available:
            routes.append(("flow-strong", name))
            if Capability.LAZY_CONSTRAINTS in adapter.capabilities:
                routes.append(("benders-bc-strong", name))
    routes += BASELINES
    results: list[RunResult] = []
    header = (
        f"{'formulation':<18} {'solver':<13} {'status':<15} {'objective':>10} {'energy J':>10} "
        f"{'avg AoI s':>10} {'time s':>8}  trips"
    )
    print(header)
    print("-" * len(header))
    for formulation, solver in routes:
        r = run_solve(instance, formulation, solver, lam=lam, normalisation=norm, time_limit_s=120)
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
    exact_multi = ("dp", "flow", "flow-strong", "position", "position-rcf", "benders-bc-strong")
    multi = [r for r in results if r.formulation in exact_multi and r.status == "optimal"]
    reference = next(r for r in results if r.formulation == "dp")
    bad = [r for r in multi if relative_difference(r.objective or 0.0, reference.objective or 0.0) > 1e-6]
    failed = [r for r in results if r.status not in ("optimal", "feasible")]
    print()
    print(
        f"multi-return optimum {reference.objective:.9f} (dynamic program); "
        f"{len(multi)} exact routes agree: {'yes' if not bad else 'NO'}"
    )
    for r in bad + failed:
        print(f"  problem: {r.formulation}/{r.solver} {r.status} {r.objective} {r.message}")
    return 0 if not bad and not failed else 4
