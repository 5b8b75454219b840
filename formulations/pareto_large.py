"""The front methods past the dynamic program, in their own module so that :mod:`uavbench.formulations.pareto`
(whose ``build_front`` dispatches to them) and they import no circle: the two-phase exact front as a
:class:`~uavbench.formulations.pareto_front.Front` with its lower bound set, and ``certified``.
Users import them from :mod:`uavbench.formulations.pareto_methods` (its docstring says what they do)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uavbench.formulations import FormulationError
from uavbench.formulations.pareto_front import Front, FrontPoint
from uavbench.formulations.solvers.base import SolverAdapter
from uavbench.instances.instance import Instance


def two_phase_exact_front(
    instance: Instance,
    adapter: SolverAdapter,
    *,
    time_limit_s: float | None = None,
    threads: int = 1,
    energy_extreme: Any = None,
) -> Front:
    """The two-phase exact front (:mod:`uavbench.formulations.pareto_exact`), with the lower bound
    set and ``hv_gap`` of :mod:`uavbench.formulations.pareto_exact_bound`."""
    k = instance.num_sensors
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
    route: str = "auto",
) -> Front:
    """Upper set, lower bound set and hypervolume gap within the time given; ``adapter`` (a MILP
    solver) runs the exact stage, or the exact energy end and the weighted branch-price-and-cut
    solves. ``route``: "auto" (module docstring), "exact-fill" or "heuristic" (to compare them)."""
    from uavbench.formulations.pareto_certified import certified_front, to_dict

    if time_limit_s is None:
        raise FormulationError("method 'certified' needs --time-limit SEC (its budget)")
    k = instance.num_sensors
    budget = time_limit_s
    if route not in ("auto", "exact-fill", "heuristic"):
        raise FormulationError(f"unknown certified route {route!r}: auto, exact-fill or heuristic")
    small = k <= EXACT_FILL_MAX_K if route == "auto" else route == "exact-fill"
    if adapter is not None and small and extremes is None:
        start = time.perf_counter()
        front = _exact_then_fill(instance, time_limit_s, adapter)
        if front is not None:
            return front
        budget = max(time_limit_s - (time.perf_counter() - start), 0.1)  # the heuristic route, in the time left
    cf = certified_front(instance, budget, seed=seed, extremes=extremes, adapter=adapter)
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


#: ``certified`` up to this K runs the two-phase exact method first and fills the boxes it left
#: open by the Pareto local search (:func:`_exact_then_fill`). Measured: at K = 20 the two-phase
#: method leaves 2-4 of 24-37 pairs open in 600 s; at K = 25 it has 6 points and 5 of 9 pairs
#: open after 1800 s, so the heuristic route serves above
EXACT_FILL_MAX_K = 20
#: ... with this share of the budget for the fill
EXACT_FILL_SHARE = 0.15


def _exact_then_fill(instance: Instance, time_limit_s: float, adapter: SolverAdapter) -> Front | None:
    """A certified front for small K: the two-phase method for most of the budget (exact where its
    proof closed), then the Pareto local search of :mod:`uavbench.formulations.pareto_fill` from its
    points for the rest; its solutions add to the upper set inside the boxes left open. The lower
    bound set is the exact front's (:mod:`uavbench.formulations.pareto_exact_bound`). None if the
    two-phase method did not reach both extremes (the caller then runs the heuristic route)."""
    from uavbench.formulations.pareto_certified import hv_upper
    from uavbench.formulations.pareto_dp import nondominated_indices
    from uavbench.formulations.pareto_exact import BranchAndCutEnergyExtreme, two_phase_front
    from uavbench.formulations.pareto_exact_bound import partial_front_bound, relative_gap
    from uavbench.formulations.pareto_fill import fill_front
    from uavbench.instances.evaluation import evaluate

    start = time.perf_counter()
    k = instance.num_sensors
    result = two_phase_front(
        instance,
        adapter,
        time_limit_s=(1 - EXACT_FILL_SHARE) * time_limit_s,
        energy_extreme=BranchAndCutEnergyExtreme(adapter, 1),
    )
    proven = sorted((p.energy, p.aoi_sum, p.trips, p.found_s) for p in result.points)
    bound = partial_front_bound([(e, a) for e, a, _t, _s in proven], result.proof, k)
    if bound is None:
        return None
    found = list(proven)
    if not result.complete:
        for trips in fill_front(instance, [t for _e, _a, t, _s in proven], start + time_limit_s):
            ev = evaluate(instance, trips)  # the checker, as for every reported point
            found.append((ev.energy_j, ev.aoi_sum_s, ev.trips, time.perf_counter() - start))
    e = [f[0] for f in found]
    a = [f[1] for f in found]
    keep = sorted(nondominated_indices(np.array(e), np.array(a), 1e-9 * max(e), 1e-9 * max(a)), key=lambda i: e[i])
    upper = [found[i] for i in keep]
    hv_u = hv_upper(np.array([(f[0], f[1] / k) for f in upper]), bound.norm)
    front = Front(
        method="certified",
        formulation="two-phase + fill",
        solver=adapter.name,
        instance=instance.name,
        num_sensors=k,
        mode="multi",
        complete=result.complete,
        status="certified",
        time_s=time.perf_counter() - start,
        points=[FrontPoint(e_, a_ / k, a_, t_, found_s=s_) for e_, a_, t_, s_ in upper],
        solves=result.solves,
        extra={
            "route": "two-phase exact method, then the Pareto local search in the boxes it left open",
            "proven_points": len(proven),
            "open_stretches": bound.open_stretches,
            "hv_upper": hv_u,
            "hv_lower": bound.hv_lower,
            "extremes": bound.norm,
            "proof": result.proof,
        },
    )
    front.lower_bound_set = [[e_, a_] for e_, a_ in bound.vertices]
    front.hv_gap = relative_gap(bound.hv_lower, hv_u)
    return front
