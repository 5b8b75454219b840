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
strong in the middle of the trade-off. At b > 0 the bounds run first, on the start solution (the
q-route bound at most ``QROUTE_SHARE`` of the budget, from duals sharing each start trip's cost
among its sensors, no incumbent columns, at most ``MAX_COLUMNS_PER_ROUND`` columns a round; the
tour bound at most ``TOUR_BOUND_SHARE``, skipped when even its ceiling, the shortcut cost of the start's trips run
one after the other, is below the q-route value), then the search gets what is left; at the energy end the
tour engine gets all but ``min(TOUR_BOUND_MAX_S, BOUND_SHARE * budget)``, the bound comes after.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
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
#: at the energy end: share of the budget kept for the (Held-Karp) bound, at most TOUR_BOUND_MAX_S
BOUND_SHARE = 0.4
#: the Held-Karp tour bound gets at most this many seconds
TOUR_BOUND_MAX_S = 1.5
#: at b > 0, most of the budget the q-route bound and the tour bound may take (before the search;
#: a converged q-route bound gives the rest of its share to the search, and the tour bound is
#: skipped when its ceiling, :func:`tour_bound_ceiling`, is below the q-route bound)
QROUTE_SHARE = 0.63
#: Wentges smoothing of the q-route bound from the start duals: measured at K = 200 (5 CPU s,
#: uniform seed 0) lambda 0.1 reached 6.3 / 1.7 / 1.2 % below the heuristic at 0.7 / 0.95 / 0.98;
#: the whole heuristic (10 CPU s, lambda 0.1, uniform + clustered seeds 0-4): gaps median 0.70 /
#: 0.71 %, worst 1.01 / 1.10 % at 0.95 / 0.98 (0.98 helps uniform, hurts clustered); lambda 0.5 and
#: 0.9 converged alike
QROUTE_SMOOTHING = 0.95
TOUR_BOUND_SHARE = 0.08
#: with an iteration budget the clock stops the run only past this many times the time limit, and
#: not before SAFETY_MIN_S (a safety stop, reported: the answer is then not reproducible)
SAFETY_FACTOR = 10.0
SAFETY_MIN_S = 120.0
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
    on_start: Callable[[Trips], None] | None = None,
    safety_deadline: float | None = None,
) -> tuple[Trips, float, HeuristicStats]:
    """Best trips found, their cost (weighted, without constant), and search statistics.
    ``iterations``: the search budget (module docstring); ``deadline`` a ``time.perf_counter()``
    value that may end it earlier (None: the iterations alone decide, deterministically).
    ``safety_deadline``: a last-resort clock stop for the count-driven run (``stopped_by`` then says
    ``"safety clock"``: the answer is no longer reproducible). ``on_start(trips)`` is called once
    with the start solution, before the iterated local search (the formulation computes its bounds
    there, so that the search gets whatever time they leave)."""
    stop_at = deadline if deadline is not None else safety_deadline
    stop_reason = "time" if deadline is not None else "safety clock"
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
        tour, _, stats.tour_kicks = improve_tour(dist, [0, *nn], kicks, seed=seed, deadline=stop_at)
        stats.tour_exact = tour_only
        at = tour.index(0)
        giant = tour[at + 1 :] + tour[:at]
        starts += [("tour", giant), ("tour reversed", giant[::-1])]
        if stats.tour_kicks < kicks and stop_at is not None and time.perf_counter() > stop_at:
            stats.stopped_by = stop_reason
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
    if on_start is not None:
        on_start(search.solution())
    if tour_only:
        cap = 0  # the tour engine had the budget; the local search below only polishes
    else:
        cap = default_iterations(n) if iterations is None else iterations
    pool_cap = 30 * n
    _pool(stats.pool, search.trips, pool_cap)
    t0, t1 = TEMPERATURES  # simulated-annealing temperatures, relative to the best cost
    for it in range(cap):
        if stop_at is not None and time.perf_counter() > stop_at:
            stats.stopped_by = stop_reason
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
        reproducible = self.iterations is not None
        extra: dict[str, object] = {}
        bound: list[float | None] = [None]
        if not self.with_bound:
            search_end = start + budget
            on_start = None
        elif energy_end:
            # the tour engine is the search: the (Held-Karp) bound comes after it, on its answer
            search_end = start + budget - min(TOUR_BOUND_MAX_S, BOUND_SHARE * budget)
            on_start = None
        else:
            # b > 0: the bounds first, on the start solution (a converged q-route bound ends
            # early and leaves its time to the search), then the search until the budget ends
            search_end = start + budget

            def on_start(trips: Trips) -> None:
                # never more than what the start left of the budget
                left = max(0.05, start + budget - time.perf_counter())
                bound[0] = self._bound(instance, weights, trips, budget, extra, left=left)

        trips, cost, stats = solve_heuristic(
            instance,
            weights,
            deadline=None if reproducible else search_end,
            seed=self.seed,
            iterations=self.iterations,
            on_start=on_start,
            safety_deadline=start + max(SAFETY_FACTOR * budget, SAFETY_MIN_S) if reproducible else None,
        )
        extra.update(
            {
                "iterations": stats.iterations,
                "tour_kicks": stats.tour_kicks,
                "tour_exact": stats.tour_exact,
                "improvements": stats.improvements,
                "start_cost": stats.start_cost,
                "start_method": stats.start_method,
                "search_time_s": stats.search_time_s,
                "stopped_by": stats.stopped_by,
                "seed": self.seed,
                "reproducible": reproducible and stats.stopped_by != "safety clock",
            }
        )
        if self.with_bound and energy_end:
            left = budget - (time.perf_counter() - start)
            bound[0] = self._bound(instance, weights, trips, max(left, 0.05), extra, upper=cost)
        value = None if bound[0] is None else min(bound[0], cost)
        proven = value is not None and cost - value <= 1e-9 * max(abs(cost), 1e-10)
        message = "" if proven else "heuristic answer; gap to the lower bound reported"
        if stats.stopped_by == "safety clock":
            message += (
                f"; the safety clock (max({SAFETY_FACTOR:g} x the time limit, {SAFETY_MIN_S:g} s)) "
                "stopped the iteration budget early: this answer is not reproducible"
            )
        return DirectResult(
            status="optimal" if proven else "feasible",
            trips=trips,
            objective=cost,
            bound=value,
            solve_time_s=time.perf_counter() - start,
            message=message.lstrip("; "),
            extra=extra,
        )

    @staticmethod
    def _bound(
        instance: Instance,
        weights: Weights,
        trips: Trips,
        budget: float,
        extra: dict[str, object],
        upper: float | None = None,
        left: float | None = None,
    ) -> float | None:
        """max(tour bound, q-route bound when b > 0); parts and their times in extra. At b > 0 the
        q-route bound gets at most ``QROUTE_SHARE * budget`` seconds, started from the duals that
        share each trip's cost of ``trips`` among its sensors (:func:`start_duals`), and the tour
        bound at most ``TOUR_BOUND_SHARE * budget`` (``TOUR_BOUND_MAX_S``); at b = 0 the tour bound
        gets ``budget``."""
        from uavbench.formulations.tour_bound import tour_bound_ceiling, tour_lower_bound
        from uavbench.formulations.walk_bound import MAX_COLUMNS_PER_ROUND, QRoutePricer, lower_bound

        clock = time.perf_counter()
        values: list[float] = []
        methods: list[str] = []
        if weights.aoi_sum > 0:
            pricer = QRoutePricer(instance, weights)
            if upper is None:
                upper = float(sum(pricer.walk_cost(t) for t in trips if t))
            lb = lower_bound(
                instance,
                weights,
                time_limit_s=min(QROUTE_SHARE * budget, 0.8 * (left if left is not None else budget)),
                initial_duals=start_duals(pricer, trips),
                max_columns=MAX_COLUMNS_PER_ROUND,
                smoothing=QROUTE_SMOOTHING,
            )
            extra["bound_qroute"] = lb.value
            extra["bound_method"] = lb.method
            extra["bound_rounds"] = lb.iterations
            extra["bound_converged"] = lb.converged
            extra["bound_columns"] = lb.columns
            extra["bound_qroute_time_s"] = lb.time_s
            if lb.value is not None:
                values.append(lb.value)
                methods.append("q-route")
            tour_share = min(TOUR_BOUND_MAX_S, TOUR_BOUND_SHARE * budget)
            if left is not None:
                tour_share = max(0.01, min(tour_share, left - (time.perf_counter() - clock)))
            if lb.value is not None and lb.value >= tour_bound_ceiling(instance, weights, trips):
                # the tour bound cannot beat the q-route bound: its time goes to the search
                extra["bound_tour"] = None
                extra["bound_from"] = "q-route"
                extra["bound_time_s"] = time.perf_counter() - clock
                return lb.value
        else:
            tour_share = budget
        tb = tour_lower_bound(instance, weights, upper=upper, time_limit_s=tour_share)
        values.append(tb.value)
        methods.append("tour")
        extra["bound_tour"] = tb.value
        extra["bound_tour_method"] = tb.method
        extra["bound_tour_time_s"] = tb.time_s
        extra["bound_aoi_min_s"] = tb.aoi_min_s
        best = max(values)
        extra["bound_from"] = methods[values.index(best)]
        extra["bound_time_s"] = time.perf_counter() - clock
        return best if math.isfinite(best) else None


def start_duals(pricer: object, trips: Trips) -> np.ndarray:
    """Duals for the q-route bound's first round: each trip's cost shared among its sensors in
    proportion to what removing each saves (any duals give a valid Lagrangian bound; these make the
    first one close to the answer instead of far below it)."""
    walk_cost = pricer.walk_cost  # type: ignore[attr-defined]
    k = int(pricer.k)  # type: ignore[attr-defined]
    u = np.zeros(k)
    for t in trips:
        if not t:
            continue
        c = walk_cost(t)
        if len(t) == 1:
            u[t[0] - 1] = c
            continue
        save = np.maximum([c - walk_cost([x for x in t if x != j]) for j in t], 1e-300)
        u[np.asarray(t) - 1] = c * save / save.sum()
    return u
