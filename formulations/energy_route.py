"""Minimum-energy routes from branch-and-cut tours: the ``tsp-bc`` and ``energy-bc`` formulations.

:func:`min_energy_route` solves the TSP of :func:`~uavbench.formulations.tour_cuts.tour_problem` by
:func:`~uavbench.formulations.tsp_bc.solve_tour` and turns the tour into trips: in the multi-return
mode a leg cheaper through the depot starts a new trip, and where both ways cost the same energy
the split that minimises the AoI is taken (an exact dynamic program over those legs); of a
symmetric tour's two orientations (same energy, different AoI) the one of least AoI is returned.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from uavbench.formulations.base import DirectResult, FormulationInfo, MipDecomposition
from uavbench.formulations.tour_cuts import TourProblem, tour_problem
from uavbench.formulations.tsp_bc import nearest_neighbour, solve_tour, two_opt
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter

#: share of the time limit for the heuristic incumbent, and its cap in seconds
HEURISTIC_SHARE = 0.1
HEURISTIC_MAX_S = 2.0


def _aoi_sum(instance: Instance, trip: list[int]) -> float:
    t = instance.time_s
    stops = [*trip, 0]
    legs = np.array([t[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True)])
    return float(np.cumsum(legs[::-1]).sum())


def split_order(instance: Instance, problem: TourProblem, order: list[int]) -> Trips:
    """Trips of a tour: split where the depot is cheaper, and at tied legs where the AoI gains."""
    if problem.mode == "single" or not order:
        return [list(order)]
    legs = list(zip(order[:-1], order[1:], strict=True))
    forced = [k + 1 for k, (a, b) in enumerate(legs) if problem.via_depot[a, b]]
    free = [k + 1 for k, (a, b) in enumerate(legs) if problem.tie[a, b]]
    points = sorted({0, len(order), *forced, *free})
    must = {0, len(order), *forced}
    best: dict[int, tuple[float, list[list[int]]]] = {0: (0.0, [])}
    for j in points[1:]:
        options = []
        for i in points:
            if i >= j or i not in best:
                continue
            if any(f in must for f in points if i < f < j):
                continue
            options.append((best[i][0] + _aoi_sum(instance, order[i:j]), best[i][1] + [order[i:j]]))
        best[j] = min(options, key=lambda o: o[0])
    return [list(t) for t in best[len(order)][1]]


def route_of_tour(instance: Instance, problem: TourProblem, order: list[int]) -> Trips:
    """The trips of a tour in its orientation of least AoI (both orientations if symmetric)."""
    candidates = [split_order(instance, problem, order)]
    if problem.symmetric:
        candidates.append(split_order(instance, problem, order[::-1]))
    return min(candidates, key=lambda trips: evaluate(instance, trips).aoi_sum_s)


def incumbent_order(instance: Instance, problem: TourProblem, budget_s: float) -> list[int]:
    """A good tour: the heuristic's minimum-energy trips chained, or nearest neighbour, + 2-opt."""
    from uavbench.formulations.heuristic import Arcs, chain_trips, solve_heuristic

    orders = [nearest_neighbour(problem.cost)]
    if problem.mode == "multi" and instance.num_sensors >= 2:
        weights = Weights(1.0, 0.0)
        iterations = min(2000, 20 * instance.num_sensors)
        trips, _, _ = solve_heuristic(instance, weights, deadline=time.perf_counter() + budget_s, iterations=iterations)
        orders.append(chain_trips(Arcs(instance, weights), trips))
    if problem.symmetric:
        orders = [two_opt(problem.cost, o) for o in orders]
    return min(orders, key=problem.tour_cost)


def _budget(options: SolveOptions) -> float:
    limit = getattr(options, "time_limit_s", None)
    return HEURISTIC_MAX_S if limit is None else min(HEURISTIC_MAX_S, HEURISTIC_SHARE * limit)


def min_energy_route(
    instance: Instance, mode: str, adapter: SolverAdapter, options: SolveOptions
) -> tuple[str, Trips | None, float | None, float | None, dict[str, object]]:
    """(status, trips, energy, energy bound, stats) of the minimum-energy route of the mode."""
    start = time.perf_counter()
    problem = tour_problem(instance, mode)
    order = incumbent_order(instance, problem, _budget(options))
    incumbent_s = time.perf_counter() - start
    limit = getattr(options, "time_limit_s", None)
    rest = replace(options, time_limit_s=None if limit is None else max(1e-3, limit - incumbent_s))
    res = solve_tour(problem, adapter, rest, incumbent=order)
    stats = dict(res.stats)
    stats.update(incumbent_time_s=incumbent_s, incumbent_energy=problem.tour_cost(order) + problem.offset)
    if not res.order:
        return res.status, None, None, None, stats
    trips = route_of_tour(instance, problem, res.order)
    energy = evaluate(instance, trips).energy_j
    bound = None if res.bound is None else res.bound + problem.offset
    return res.status, trips, energy, bound, stats


# -- the formulations -----------------------------------------------------------------------------------


def _direct(instance: Instance, mode: str, adapter: SolverAdapter, options: SolveOptions) -> DirectResult:
    start = time.perf_counter()
    status, trips, energy, bound, stats = min_energy_route(instance, mode, adapter, options)
    extra: dict[str, object] = {
        "bc_status": status,
        "bc_objective": energy,
        "bc_bound": bound,
        "bc_gap": None if energy is None or bound is None else max(0.0, energy - bound) / max(abs(energy), 1e-10),
        "cuts": {
            "subtour_fractional": stats.get("fractional_cuts", 0),
            "subtour_integral": stats.get("integral_cuts", 0),
            "blossom": stats.get("blossom_cuts", 0),
        },
        "branch_and_cut": {k: v for k, v in stats.items() if k != "mip_log"},
    }
    if isinstance(stats.get("nodes"), int):
        extra["nodes"] = stats["nodes"]
    message = "" if status == "optimal" else "time limit reached"
    return DirectResult(status, trips, energy, bound, time.perf_counter() - start, message, extra)


def solve_tsp_bc(instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions) -> DirectResult:
    """The minimum-energy single tour (the weights do not enter: this route is the energy end)."""
    return _direct(instance, "single", adapter, options)


def solve_energy_bc(
    instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions
) -> DirectResult:
    """The minimum-energy multi-return route (the weights do not enter: this route is the energy end)."""
    return _direct(instance, "multi", adapter, options)


class TspBcFormulation(MipDecomposition):
    """Minimum-energy single tour by DFJ branch-and-cut (the TSP baseline, like tsp-mtz and dp-tsp)."""

    run = staticmethod(solve_tsp_bc)
    info = FormulationInfo(
        "tsp-bc",
        "decomposition",
        "single",
        True,
        "minimum-energy single tour: DFJ branch-and-cut (min-cut + blossom rows, pricing, reduced-cost fixing)",
    )


class EnergyBcFormulation(MipDecomposition):
    """Minimum-energy multi-return route (the E_min end): DFJ branch-and-cut over min(E_ij, E_i0 + E_0j)."""

    run = staticmethod(solve_energy_bc)
    info = FormulationInfo(
        "energy-bc",
        "decomposition",
        "multi",
        True,
        "minimum-energy multi-return route: tour over min(E_ij, E_i0+E_0j) by DFJ branch-and-cut",
    )
