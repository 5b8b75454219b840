"""A fast heuristic for large K: giant tour, optimal split, then iterated local search.

The cost of one trip ``0 -> s_1 -> ... -> s_m -> 0`` under weights (a, b) is
``a * E(trip) + b * sum_p p * T(s_p, s_{p+1})`` (the checker's recursive AoI). The parts:

* **Giant tours** (:mod:`heuristic_tour`): a closed tour through the depot and the sensors improved
  by 2-opt, Or-opt and Or-3opt (a depth-3 Lin-Kernighan step) on neighbour lists, iterated by
  double bridges; the nearest-neighbour tour and (with a layout) the angular sweep; each in both
  directions.
* **Split** (:mod:`heuristic_split`): each giant tour is cut into consecutive trips optimally by
  dynamic programming over cut points (Beasley 1983, Prins 2004); the best split is the start.
* **Local search** (:mod:`heuristic_search`): relocation, swap and 2-opt* between trips, and inside
  a trip the batch of all relocations, reversals and swaps (short trips) or granular 2-opt / Or-opt
  priced by prefix sums (long trips, :mod:`heuristic_trip_moves`), all in O(1) per move.
* **Iterated local search**: ruin and recreate, local search on the touched trips, annealing
  acceptance on an iteration-count schedule; the best is re-split along its giant tour when it
  improves, and polished at the end.

**The energy end** (b = 0): the objective is the energy of one closed walk through the depot and the
sensors. On the suite's matrices (symmetric flight part plus the hover at the tail) it is exactly a
symmetric TSP over ``min(E_ij, E_i0 + E_0j)`` (a return to the depot between two sensors being
allowed), so there the tour engine *is* the search, with the whole iteration budget (kicks), and the
split only inserts the returns that pay. When the matrix is not of that kind the tour is a start
like the others and the iterated local search runs as at b > 0.

**Iterations and determinism.** ``iterations`` is the search budget: kicks of the tour engine at the
energy end, ruin-and-recreate iterations otherwise (defaults :func:`default_iterations`). Every
choice comes from the seed. Given explicitly (``HeuristicFormulation(iterations=N)``, ``uavbench
solve --iterations N``), the clock does not stop the search, so the answer is the same on any machine
under any load (the run may then exceed the time limit); by default the time budget (``--time-limit``,
10 s) can end the search first, and ``extra['stopped_by']`` says which did.

**Lower bound** (reported in ``bound``): the larger of two valid bounds. (1) The tour bound of
:mod:`uavbench.formulations.tour_bound`: a Held-Karp 1-tree bound over the energy (plus the AoI
arcs' times) with the depot shortcut, plus b times the AoI sum's shortest-path bound; tight at the
energy end and exact at the AoI end. (2) When b > 0, the LP relaxation over *q-routes* (walks from
the depot with a visit count, arc costs a E + b p T, 2-cycles forbidden; Christofides, Mingozzi &
Toth 1981), at least as strong as the ``position`` LP, by column generation
(:mod:`uavbench.formulations.walk_bound`; master LP by HiGHS, pricing by an exact O(K^3) dynamic
program; every round a valid Lagrangian bound, ``extra['bound_converged']`` whether it finished),
strong in the middle of the trade-off. The search gets ``1 - BOUND_SHARE`` of the budget (at the
energy end all but ``TOUR_BOUND_MAX_S``), the bounds the rest.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavbench.formulations.base import DirectFormulation, DirectResult, FormulationInfo
from uavbench.formulations.heuristic_search import IMPROVE_RTOL, Search
from uavbench.formulations.heuristic_split import (
    Arcs,
    chain_trips,
    nearest_neighbour_tour,
    split_tour,
    sweep_tour,
)
from uavbench.formulations.heuristic_tour import improve_tour, symmetrise
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

__all__ = [
    "Arcs",
    "HeuristicFormulation",
    "HeuristicStats",
    "Search",
    "chain_trips",
    "default_iterations",
    "solve_heuristic",
    "split_tour",
]

DEFAULT_TIME_LIMIT_S = 10.0
#: share of the time budget given to the lower bound (the rest to the search)
BOUND_SHARE = 0.4
#: at the energy end the bound (Held-Karp only) gets at most this many seconds
TOUR_BOUND_MAX_S = 1.5
#: start and end temperature of the annealing, relative to the best cost
TEMPERATURES = (1e-3, 1e-5)
#: most sensors removed by one ruin step
MAX_RUIN = 25
#: symmetrisation error (relative) under which the tour engine prices the energy end exactly
EXACT_TOUR_RTOL = 1e-9


# -- the driver --------------------------------------------------------------------------------------


@dataclass
class HeuristicStats:
    iterations: int = 0
    improvements: int = 0
    start_cost: float = 0.0
    start_method: str = ""
    search_time_s: float = 0.0
    stopped_by: str = "iterations"
    #: kicks of the tour engine, and whether it priced the objective exactly (energy end)
    tour_kicks: int = 0
    tour_exact: bool = False
    #: distinct trips of accepted solutions (columns for the bound's master problem)
    pool: set[tuple[int, ...]] = field(default_factory=set)


def _pool(pool: set[tuple[int, ...]], trips: Sequence[Sequence[int]], cap: int) -> None:
    for t in trips:
        if t and len(pool) < cap:
            pool.add(tuple(t))


def default_iterations(k: int) -> int:
    """The iteration cap of the iterated local search: 40 K up to K = 63, then 160000 / K (an
    iteration costs about K), so that on one unloaded core of the measuring machine the cap, not the
    default budget, ends the search at every K (about 5 s at K = 100 and 200; 1-2 s at K <= 30)."""
    return int(max(300, min(40 * k, 160000 // max(k, 1))))


def default_tour_iterations(k: int) -> int:
    """Kicks of the tour engine at the energy end: 100 K (at least 1000); at K = 200 the default
    10 s budget, not this cap, ends them (a kick costs 1-3 ms there)."""
    return int(max(1000, 100 * k))


def start_tour_iterations(k: int) -> int:
    """Kicks of the tour engine for the giant-tour start when b > 0 (a fraction of a second)."""
    return int(min(2 * k, 400))


def tour_matrix(arcs: Arcs, energy_end: bool) -> tuple[np.ndarray, bool]:
    """The symmetric matrix of the tour engine, and whether a closed tour's cost under it is the
    exact objective of the walk (energy end, matrix = symmetric part + potentials; module
    docstring). At the energy end a sensor pair may pass through the depot (``min(E_ij, E_i0 +
    E_0j)``, the split then inserting the return); otherwise the heuristic's dissimilarity."""
    if not energy_end:
        return arcs.dist / 2.0, False
    c = arcs.ae.copy()
    c[1:, 1:] = np.minimum(c[1:, 1:], c[1:, :1] + c[:1, 1:])
    sym, err = symmetrise(c)
    scale = float(np.abs(c).max()) if c.size else 0.0
    return sym, err <= EXACT_TOUR_RTOL * max(scale, 1e-300)


def solve_heuristic(
    instance: Instance,
    weights: Weights,
    deadline: float | None = None,
    seed: int = 0,
    iterations: int | None = None,
) -> tuple[Trips, float, HeuristicStats]:
    """Best trips found, their cost (weighted, without constant), and search statistics.
    ``iterations``: the search budget (module docstring); ``deadline`` a ``time.perf_counter()``
    value that may end it earlier (None: the iterations alone decide, deterministically)."""
    start_clock = time.perf_counter()
    arcs = Arcs(instance, weights)
    n = arcs.n
    stats = HeuristicStats()
    rng = np.random.default_rng(seed)
    energy_end = weights.aoi_sum == 0
    starts: list[tuple[str, list[int]]] = []
    nn = nearest_neighbour_tour(arcs)
    tour_only = False
    if n >= 3:
        dist, exact = tour_matrix(arcs, energy_end)
        tour_only = energy_end and exact
        if tour_only:
            kicks = default_tour_iterations(n) if iterations is None else iterations
        else:
            kicks = start_tour_iterations(n)
        tour, _, stats.tour_kicks = improve_tour(dist, [0, *nn], kicks, seed=seed, deadline=deadline)
        stats.tour_exact = tour_only
        at = tour.index(0)
        giant = tour[at + 1 :] + tour[:at]
        starts += [("tour", giant), ("tour reversed", giant[::-1])]
        if tour_only and deadline is not None and time.perf_counter() > deadline:
            stats.stopped_by = "time"
    starts += [("nearest-neighbour", nn), ("nearest-neighbour reversed", nn[::-1])]
    sweep = sweep_tour(instance)
    if sweep is not None:
        starts += [("sweep", sweep), ("sweep reversed", sweep[::-1])]
    best_cost, best_trips, stats.start_method = math.inf, [], ""
    for name, order in starts:
        c, trips = split_tour(arcs, order)
        if c < best_cost - 1e-15:
            best_cost, best_trips, stats.start_method = c, trips, name
    stats.start_cost = best_cost
    search = Search(arcs, best_trips)
    search.local_search(rng)
    best = search.snapshot()
    best_cost = search.total
    current_cost = best_cost
    if tour_only:
        cap = 0  # the tour engine had the budget; the local search below only polishes
    else:
        cap = default_iterations(n) if iterations is None else iterations
    pool_cap = 30 * n
    _pool(stats.pool, search.trips, pool_cap)
    t0, t1 = TEMPERATURES  # simulated-annealing temperatures, relative to the best cost
    for it in range(cap):
        if deadline is not None and time.perf_counter() > deadline:
            stats.stopped_by = "time"
            break
        stats.iterations = it + 1
        before = search.snapshot()
        count = int(rng.integers(2, max(3, min(n // 4, MAX_RUIN)) + 1))
        removed, touched = search.ruin(rng, min(count, n))
        touched |= search.recreate(removed, rng)
        search.local_search(rng, {r for r in touched if search.trips[r]}, removed)
        new_cost = search.total
        temp = best_cost * t0 * (t1 / t0) ** (it / max(1, cap - 1))
        if new_cost < best_cost - IMPROVE_RTOL * best_cost:
            # re-split the new best along its giant tour; keep whichever is cheaper
            split_cost, split_trips = split_tour(arcs, chain_trips(arcs, search.solution()))
            if split_cost < new_cost - IMPROVE_RTOL * new_cost:
                search = Search(arcs, split_trips)
                search.local_search(rng)
                new_cost = search.total
            best_cost, best = new_cost, search.snapshot()
            current_cost = new_cost
            stats.improvements += 1
            _pool(stats.pool, search.trips, pool_cap)
        elif new_cost < current_cost or rng.random() < math.exp(-(new_cost - current_cost) / max(temp, 1e-300)):
            current_cost = new_cost
            _pool(stats.pool, search.trips, pool_cap)
        else:
            search.restore(before)
    search.restore(best)
    search.local_search(rng)
    trips = search.solution()
    cost = arcs.solution_cost(trips)
    stats.search_time_s = time.perf_counter() - start_clock
    return trips, cost, stats


class HeuristicFormulation(DirectFormulation):
    """Giant tour + optimal split + iterated local search, with a lower bound (see the module
    docstring). ``seed`` fixes the search; ``iterations`` given makes it reproducible (the
    iterations, not the clock, end it); None: :func:`default_iterations` within the time budget."""

    info = FormulationInfo(
        "heuristic",
        "direct",
        "multi",
        False,
        "giant-tour split + iterated local search; bound max(Held-Karp tour bound, q-route column generation)",
        exact=False,
    )

    def __init__(self, seed: int = 0, iterations: int | None = None, with_bound: bool = True) -> None:
        self.seed = seed
        self.iterations = iterations
        self.with_bound = with_bound

    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        start = time.perf_counter()
        budget = DEFAULT_TIME_LIMIT_S if time_limit_s is None else float(time_limit_s)
        energy_end = weights.aoi_sum == 0
        if not self.with_bound:
            bound_budget = 0.0
        elif energy_end:
            bound_budget = min(TOUR_BOUND_MAX_S, BOUND_SHARE * budget)
        else:
            bound_budget = BOUND_SHARE * budget
        reproducible = self.iterations is not None
        deadline = None if reproducible else start + budget - bound_budget
        trips, cost, stats = solve_heuristic(
            instance, weights, deadline=deadline, seed=self.seed, iterations=self.iterations
        )
        extra: dict[str, object] = {
            "iterations": stats.iterations,
            "tour_kicks": stats.tour_kicks,
            "tour_exact": stats.tour_exact,
            "improvements": stats.improvements,
            "start_cost": stats.start_cost,
            "start_method": stats.start_method,
            "search_time_s": stats.search_time_s,
            "stopped_by": stats.stopped_by,
            "seed": self.seed,
            "reproducible": reproducible,
        }
        bound: float | None = None
        if self.with_bound:
            left = budget - (time.perf_counter() - start)
            remaining = max(left, bound_budget) if reproducible else max(0.0, left)
            bound = self._bound(instance, weights, cost, stats, trips, remaining, extra)
        proven = bound is not None and cost - bound <= 1e-9 * max(abs(cost), 1e-10)
        return DirectResult(
            status="optimal" if proven else "feasible",
            trips=trips,
            objective=cost,
            bound=bound,
            solve_time_s=time.perf_counter() - start,
            message="" if proven else "heuristic answer; gap to the lower bound reported",
            extra=extra,
        )

    @staticmethod
    def _bound(
        instance: Instance,
        weights: Weights,
        cost: float,
        stats: HeuristicStats,
        trips: Trips,
        remaining: float,
        extra: dict[str, object],
    ) -> float | None:
        """max(tour bound, q-route bound when b > 0), capped at the answer's cost; parts in extra."""
        from uavbench.formulations.tour_bound import tour_lower_bound
        from uavbench.formulations.walk_bound import lower_bound

        clock = time.perf_counter()
        tour_share = remaining if weights.aoi_sum == 0 else min(TOUR_BOUND_MAX_S, 0.3 * remaining)
        tb = tour_lower_bound(instance, weights, upper=cost, time_limit_s=tour_share)
        values = [tb.value]
        extra["bound_tour"] = tb.value
        extra["bound_tour_method"] = tb.method
        extra["bound_tour_time_s"] = tb.time_s
        extra["bound_aoi_min_s"] = tb.aoi_min_s
        methods = ["tour"]
        if weights.aoi_sum > 0:
            left = max(0.0, remaining - (time.perf_counter() - clock))
            columns = [list(t) for t in sorted(stats.pool)] + trips
            lb = lower_bound(instance, weights, time_limit_s=left, incumbent=columns)
            extra["bound_qroute"] = lb.value
            extra["bound_method"] = lb.method
            extra["bound_rounds"] = lb.iterations
            extra["bound_converged"] = lb.converged
            extra["bound_columns"] = lb.columns
            if lb.value is not None:
                values.append(lb.value)
                methods.append("q-route")
        best = max(values)
        extra["bound_from"] = methods[values.index(best)]
        extra["bound_time_s"] = time.perf_counter() - clock
        return min(best, cost) if math.isfinite(best) else None
