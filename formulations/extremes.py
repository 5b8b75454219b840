"""The exact lexicographic extremes of the energy-AoI front at any size (the P2 normalisation).

(E_min, A_max): minimum energy, then minimum AoI among the minimum-energy routes. The energy is
proven by the DFJ branch-and-cut (:mod:`uavbench.formulations.tsp_bc`) over the multi-return tour
costs ``min(E_ij, E_i0 + E_0j)``; then every other tour of the same energy (within
:data:`~uavbench.formulations.dp.TIE_RTOL`) is searched for with no-good rows that exclude the tours
found so far and a cutoff row at E_min, re-using the first run's rows and its root reduced costs
(which leave only a handful of edges). Usually that search is infeasible at once, which proves the
optimal tour unique up to orientation; A_max is the least AoI over the tied tours, both
orientations and every energy-neutral split (:func:`~uavbench.formulations.energy_route.route_of_tour`).

(A_min, E_max): when ``T_ij + T_j0 >= T_i0`` for all sensors (true under the triangle inequality),
a sensor's AoI is at least ``T_i0``, so ``A_min = sum_i T_i0 / K`` and a route attains it exactly
when each of its sensor-to-sensor arcs is *tight* (``T_ij + T_j0 = T_i0``). The star is one such
route; when tight arcs exist (collinear sensors) the least energy among these routes is a maximum
weight matching over the tight arcs (the saving of i -> j over the star's two legs is
``E_i0 + E_0j - E_ij``), solved exactly by :func:`scipy.optimize.linear_sum_assignment`; the tight
arcs form a DAG (``T_j0 < T_i0``), so any matching is a set of trips. Otherwise None (the caller
then falls back to a lexicographic MILP).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavbench.formulations.dp import TIE_RTOL
from uavbench.formulations.energy_route import incumbent_order, route_of_tour
from uavbench.formulations.model import Cut
from uavbench.formulations.tour_cuts import tour_problem
from uavbench.formulations.tsp_bc import TourBranchAndCut, solve_tour
from uavbench.instances.evaluation import Trips, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter

#: at most this many distinct minimum-energy tours are enumerated for the AoI tie-break
MAX_TIED_TOURS = 20


class ExtremeTimeLimit(Exception):
    """The time limit ended a stage; the message says which."""


def _left(deadline: float | None, stage: str) -> float | None:
    if deadline is None:
        return None
    left = deadline - time.perf_counter()
    if left <= 0:
        raise ExtremeTimeLimit(stage)
    return left


def _no_good(bc: TourBranchAndCut, order: list[int]) -> Cut:
    idx = np.nonzero(bc.edge_vector(order) > 0.5)[0]
    return Cut(tuple(int(i) for i in idx), (1.0,) * len(idx), upper=float(len(idx) - 1), kind="nogood")


def energy_extreme(
    instance: Instance, adapter: SolverAdapter, options: SolveOptions, mode: str = "multi"
) -> tuple[Trips, dict[str, object]]:
    """The exact (E_min, A_max) route and its certificate (module docstring)."""
    start = time.perf_counter()
    limit = getattr(options, "time_limit_s", None)
    deadline = None if limit is None else start + limit
    problem = tour_problem(instance, mode)
    budget = 2.0 if limit is None else min(2.0, 0.1 * limit)
    order = incumbent_order(instance, problem, budget)
    stage = "minimising energy"
    bc = TourBranchAndCut(problem, adapter, options, deadline)
    res = solve_tour(problem, adapter, replace(options, time_limit_s=_left(deadline, stage)), incumbent=order, run=bc)
    if res.status != "optimal":
        raise ExtremeTimeLimit(stage)
    tie = TIE_RTOL * max(1.0, abs(res.cost + problem.offset))
    cutoff = res.cost + tie
    tied = [res.order]
    stage = "proving the minimum-energy tour unique (no-good re-solve)"
    stats: dict[str, object] = {"energy_stage": {k: v for k, v in res.stats.items() if k != "mip_log"}}
    searches = 0
    if problem.n > 3:
        while True:
            if len(tied) > MAX_TIED_TOURS:
                raise ExtremeTimeLimit(f"more than {MAX_TIED_TOURS} tours of minimum energy")
            rows = [_no_good(bc, o) for o in tied]
            every = tuple(range(len(bc.all_tails)))
            rows.append(Cut(every, tuple(float(c) for c in bc.all_cost), upper=cutoff, kind="cutoff"))
            opts = replace(options, time_limit_s=_left(deadline, stage))
            nxt = solve_tour(problem, adapter, opts, extra_rows=rows, run=bc, cutoff=cutoff)
            searches += 1
            if nxt.status == "infeasible" or (nxt.status == "optimal" and nxt.cost > cutoff):
                break
            if nxt.status != "optimal":
                raise ExtremeTimeLimit(stage)
            tied.append(nxt.order)
    else:
        others = [[2, 1]] if problem.n == 3 and not problem.symmetric else []  # the reverse is the same tour
        tied += [o for o in others if o != res.order and problem.tour_cost(o) <= cutoff]
    routes = [route_of_tour(instance, problem, o) for o in tied]
    trips = min(routes, key=lambda t: evaluate(instance, t).aoi_sum_s)
    stats.update(
        tied_tours=len(tied),
        unique_up_to_orientation=len(tied) == 1,
        nogood_searches=searches,
        edges_left=int(bc.active.sum()),
        time_s=time.perf_counter() - start,
    )
    return trips, stats


def aoi_extreme(instance: Instance) -> tuple[Trips, dict[str, object]] | None:
    """The exact (A_min, E_max) route when ``T_ij + T_j0 >= T_i0`` holds (module docstring), else None."""
    t = np.asarray(instance.time_s, dtype=float)
    e = np.asarray(instance.energy_j, dtype=float)
    k = instance.num_sensors
    to_depot = t[1:, 0]
    a_min = float(to_depot.sum())
    scale = TIE_RTOL * max(1.0, a_min)
    slack = t[1:, 1:] + to_depot[None, :] - to_depot[:, None]  # slack[i, j] for sensors i -> j
    np.fill_diagonal(slack, np.inf)
    if slack.min(initial=np.inf) < -scale:
        return None
    off = ~np.eye(k, dtype=bool)
    if np.any(t[1:, 1:][off] <= 0):
        return None
    tight = slack <= scale / max(1, k * k)
    saving = e[1:, 0][:, None] + e[0, 1:][None, :] - e[1:, 1:]
    use = tight & (saving > 0)
    succ: dict[int, int] = {}
    if use.any():
        weight = np.where(use, saving, 0.0)
        rows, cols = linear_sum_assignment(weight, maximize=True)
        succ = {int(i) + 1: int(j) + 1 for i, j in zip(rows, cols, strict=True) if use[i, j]}
    heads = set(succ.values())
    trips: Trips = []
    for first in range(1, k + 1):
        if first in heads:
            continue
        trip, node = [first], first
        while node in succ:
            node = succ[node]
            trip.append(node)
        trips.append(trip)
    return trips, {"tight_arcs": int(tight.sum()), "merged_legs": len(succ), "star": not succ}
