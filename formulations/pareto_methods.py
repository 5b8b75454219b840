"""The front methods users and scripts rely on past the dynamic program: ``exact`` and ``certified``.

``exact``
    The fastest exact method for the instance's K: the bi-objective dynamic program
    (``pareto-dp``) up to :data:`EXACT_DP_MAX_K`, else the two-phase method over reduced position
    MILPs (:mod:`uavbench.formulations.pareto_exact`) with the given MILP adapter. ``complete`` is
    true only with the proof (the DP ran to the end; every pair of the two-phase method closed,
    recorded in ``extra['proof']``). The two-phase front also carries ``lower_bound_set`` and
    ``hv_gap`` (:mod:`uavbench.formulations.pareto_exact_bound`): 0 when complete, else how far a
    time limit left it from the exact front.
``certified``
    Heuristic upper set, q-route lower bound set and their hypervolume gap within the time given
    (:mod:`uavbench.formulations.pareto_certified`); never ``complete``, status ``certified``.

Both return a :class:`uavbench.formulations.pareto.Front`; every point comes from the checker,
with the time it was found (``found_s``).
"""

from __future__ import annotations

import time
from typing import Any

from uavbench.formulations import FormulationError
from uavbench.formulations.pareto import build_front
from uavbench.formulations.pareto_front import Front, FrontPoint
from uavbench.formulations.solvers.base import SolverAdapter
from uavbench.instances.instance import Instance

__all__ = ["EXACT_DP_MAX_K", "LARGE_METHODS", "certified", "exact_front", "exact_route"]


#: the dynamic program answers ``exact`` up to this K (measured: K = 15 in about 16-110 s, the
#: two-phase MILP method is slower there); above, the two-phase method
EXACT_DP_MAX_K = 15
LARGE_METHODS = ("exact", "certified")


def exact_route(num_sensors: int) -> str:
    return "pareto-dp" if num_sensors <= EXACT_DP_MAX_K else "two-phase"


def exact_front(
    instance: Instance,
    adapter: SolverAdapter | None,
    *,
    time_limit_s: float | None = None,
    threads: int = 1,
    energy_extreme: Any = None,
    force_route: str | None = None,
) -> Front:
    """The exact front by the fastest exact route for K (module docstring)."""
    k = instance.num_sensors
    route = force_route or exact_route(k)
    if route == "pareto-dp":
        front = build_front(instance, "pareto-dp", "dp", None, time_limit_s=time_limit_s)
        front.method = "exact"
        front.extra["exact_route"] = "pareto-dp"
        for p in front.points:
            p.found_s = front.time_s
        return front
    if adapter is None:
        raise FormulationError(f"method 'exact' at K = {k} solves MILPs: it needs a --solver")
    from uavbench.formulations.pareto_exact import BranchAndCutEnergyExtreme, two_phase_front

    start = time.perf_counter()
    result = two_phase_front(
        instance,
        adapter,
        time_limit_s=time_limit_s,
        threads=threads,
        energy_extreme=energy_extreme or BranchAndCutEnergyExtreme(adapter, threads),
    )
    from uavbench.formulations.pareto_exact_bound import partial_front_bound

    pts = sorted(result.points, key=lambda p: (p.energy, p.aoi_sum))
    points = [FrontPoint(p.energy, p.aoi_sum / k, p.aoi_sum, p.trips, found_s=p.found_s) for p in pts]
    bound = partial_front_bound([(p.energy, p.aoi_sum) for p in pts], result.proof, k)
    front = Front(
        method="exact",
        formulation="position-rcf",
        solver=adapter.name,
        instance=instance.name,
        num_sensors=k,
        mode="multi",
        complete=result.complete,
        status="exact" if result.complete else "time_limit",
        time_s=time.perf_counter() - start,
        points=points,
        solves=result.solves,
        message="" if result.complete else "time limit reached: the points found so far (each non-dominated)",
        extra={"exact_route": "two-phase", "proof": result.proof},
    )
    if bound is not None:  # exact where the proof closed, bounded where it is open
        front.lower_bound_set = [[e, a] for e, a in bound.vertices]
        front.hv_gap = bound.hv_gap
        front.extra["open_stretches"] = bound.open_stretches
    return front


def certified(
    instance: Instance,
    time_limit_s: float | None,
    *,
    seed: int = 0,
    extremes: dict[str, float] | None = None,
    adapter: SolverAdapter | None = None,
) -> Front:
    """Upper set, lower bound set and hypervolume gap within the time given; ``adapter`` (a MILP
    solver) runs the exact energy end and the weighted branch-price-and-cut solves."""
    from uavbench.formulations.pareto_certified import certified_front, to_dict

    if time_limit_s is None:
        raise FormulationError("method 'certified' needs --time-limit SEC (its budget)")
    k = instance.num_sensors
    cf = certified_front(instance, time_limit_s, seed=seed, extremes=extremes, adapter=adapter)
    points = [FrontPoint(p.energy, p.aoi_sum / k, p.aoi_sum, p.trips, found_s=p.found_s) for p in cf.points]
    details = to_dict(cf)
    front = Front(
        method="certified",
        formulation="heuristic",
        solver="none" if adapter is None else adapter.name,
        instance=instance.name,
        num_sensors=k,
        mode="multi",
        complete=False,
        status="certified",
        time_s=cf.time_s,
        points=points,
        solves=cf.weights_tried,
        message="" if cf.hv_gap is not None else "no lower bound set in the time given",
        extra={k_: v for k_, v in details.items() if k_ not in ("lower_bound_set", "hv_gap")},
    )
    front.lower_bound_set = details["lower_bound_set"]
    front.hv_gap = cf.hv_gap
    return front
