"""The exact lexicographic extremes of the energy-AoI front, which define the P2 scalarisation.

The paper normalises with A_min from the star and (E_min, A_max) from "the TSP solution". Both are
ambiguous as stated: a tour and its reverse have the same energy but different AoI, several
min-energy solutions can exist, and matrices that break the triangle inequality make the star and
the single tour no longer extreme. The well-defined version is lexicographic: (A_min, E_max) =
minimise AoI, then energy among AoI-optimal solutions; (E_min, A_max) = minimise energy, then AoI.
These two points are the ends of the Pareto front, so P2's terms both lie in [0, 1] on it.
"""

from __future__ import annotations

import time

import numpy as np

from uavbench.errors import UserError
from uavbench.formulations import Formulation, MilpFormulation, get_formulation
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.model import Cut
from uavbench.formulations.solvers import SolveOptions, SolverAdapter, Status
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance
from uavbench.solve import Normalisation

#: up to this K the extremes come from the exact dynamic program (about 2 s at K = 14)
DP_NORMALISATION_MAX_K = 14
ENERGY = Weights(1.0, 0.0)
AOI = Weights(0.0, 1.0)


def _lexicographic_milp(
    instance: Instance, formulation: MilpFormulation, adapter: SolverAdapter, first: str, options: SolveOptions
) -> Trips:
    built = formulation.build(instance, Weights(1.0, 1.0))
    if built.aoi_coefs is None:
        raise UserError(f"formulation {formulation.info.name!r} cannot express AoI, so it cannot normalise")
    coefs = {"energy": built.energy_coefs, "aoi": built.aoi_coefs}
    second = "aoi" if first == "energy" else "energy"
    stage1 = adapter.solve(built.model.with_objective(coefs[first]), options)
    if stage1.status == Status.TIME_LIMIT:
        raise UserError(
            f"normalisation (the exact lexicographic extremes) hit the time limit while minimising {first} "
            f"with {formulation.info.name}/{adapter.name}: raise --time-limit, or use --weights"
        )
    if stage1.status != Status.OPTIMAL or stage1.objective is None:
        raise UserError(f"normalisation failed: minimising {first} ended '{stage1.status.value}' {stage1.message}")
    best = stage1.objective
    nz = np.nonzero(coefs[first])[0]
    cap = Cut(tuple(int(i) for i in nz), tuple(float(v) for v in coefs[first][nz]), upper=best * (1 + 1e-9) + 1e-9)
    stage2 = adapter.solve(built.model.with_rows([cap]).with_objective(coefs[second]), options)
    if stage2.status == Status.TIME_LIMIT:
        raise UserError(
            f"normalisation (the exact lexicographic extremes) hit the time limit while minimising {second} "
            f"at the best {first} with {formulation.info.name}/{adapter.name}: raise --time-limit, or use --weights"
        )
    if stage2.status != Status.OPTIMAL or stage2.x is None:
        raise UserError(f"normalisation failed: minimising {second} at best {first} ended '{stage2.status.value}'")
    return built.decode(stage2.x)


def compute_normalisation(
    instance: Instance, formulation: Formulation | None, adapter: SolverAdapter | None, options: SolveOptions
) -> Normalisation:
    """Exact extremes: by dynamic programming for small K, else by two lexicographic MILP solves each
    (with the requested formulation if it is a multi-return MILP, otherwise ``position``)."""
    start = time.perf_counter()
    if instance.num_sensors <= DP_NORMALISATION_MAX_K:
        a_trips = solve_dp(instance, AOI, ENERGY, "multi")
        e_trips = solve_dp(instance, ENERGY, AOI, "multi")
        method = "dp"
    else:
        if adapter is None:
            raise UserError(
                f"K = {instance.num_sensors} is too large for exact normalisation by dynamic programming "
                f"(K <= {DP_NORMALISATION_MAX_K}): give a MILP --solver"
            )
        milp = formulation
        if not (isinstance(milp, MilpFormulation) and milp.info.mode == "multi" and not milp.info.energy_only):
            milp = get_formulation("position")
        assert isinstance(milp, MilpFormulation)
        a_trips = _lexicographic_milp(instance, milp, adapter, "aoi", options)
        e_trips = _lexicographic_milp(instance, milp, adapter, "energy", options)
        method = f"lexicographic {milp.info.name}/{adapter.name}"
    a_ev, e_ev = evaluate(instance, a_trips), evaluate(instance, e_trips)
    return Normalisation(
        e_min=e_ev.energy_j,
        e_max=a_ev.energy_j,
        a_min=a_ev.avg_aoi_s,
        a_max=e_ev.avg_aoi_s,
        method=method,
        time_s=time.perf_counter() - start,
    )
