"""``--formulation auto``: the fastest exact route for the instance's size and weights.

The rule, from measurements on one thread at lambda = 0.5 on uniform instances (medians of 5
seeds, build + solve; ``bench/benchmarks/scale_figures.py`` for the larger K):

* K <= ``DP_MAX_K`` (12): ``dp``, the exact dynamic program, which needs no solver (0.09 s at
  K = 11, 0.18 s at K = 12; its time grows as 3^K: 0.37 s at K = 13, 0.77 s at K = 14);
* larger K: ``position-rcf`` on the chosen MILP adapter -- heuristic incumbent, 2-cycle-free
  q-route bound, reduced-cost fixing, then the reduced position MILP (0.29 s at K = 13 and 14, about
  1-3 s at K = 30, tens of seconds at K = 50), where plain ``position`` takes 20-35 s at K = 30 and
  does not finish K = 50 in a minute.

Above the dp range the weights decide too (issue 14; uniform K = 25, 1 thread, under load):
weights with no AoI part are the minimum-energy route (``energy-bc``, DFJ branch-and-cut); where
the *equivalent lambda* (:func:`equivalent_lambda`) is at most ``BC_MAX_LAMBDA``, ``position-bc``
(position-rcf plus root subtour cuts and LP fixing) proves lambda = 0.1 and 0.2 in about 20 s where
``position-rcf`` hits 60 s; above it ``position-rcf`` is used. ``position-bc`` itself hands a case
over to ``bpc`` when its gap after the trip-count scan stays large (clustered layouts at lambda
0.2-0.5: see its step 5b).

From K = ``BPC_MIN_K`` (25) on, weights with an equivalent lambda of at least ``BPC_MIN_LAMBDA``
(0.2) go to ``bpc`` (branch-price-and-cut over trips), measured session 6 (1 thread, HiGHS, exact
normalisation; ``bench/benchmarks/results/bpc-2026-12-17-s6/``): at K = 30 over 5 seeds x uniform
and clustered, bpc is the faster exact route in 85 of 90 cases at lambda 0.2-1.0 (median CPU 0.3-2.3 s
against position-bc's 0.9-4.4 s), while at lambda 0.1 position-bc proves more (8 against 6 of 10 within
60 s); at lambda 0.5 bpc is 2-10x faster than position-rcf at K = 25 and 50, and proves every uniform
seed at K = 75 and 100 in seconds to minutes where position-rcf proves none at K = 100.

The result says which route answered (``extra['auto_route']``). The adapter must solve MILPs even
when ``dp`` ends up answering, so that one (auto, solver) cell means the same thing at every K.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavbench.formulations.base import DecompositionFormulation, DirectResult, FormulationInfo, needs_mip
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter

DP_MAX_K = 12
#: above DP_MAX_K, weights whose energy-end share (lambda_eq below) is at most this go to position-bc
BC_MAX_LAMBDA = 1.0
#: from this K on, weights with lambda_eq >= BPC_MIN_LAMBDA go to bpc
BPC_MIN_K = 25
BPC_MIN_LAMBDA = 0.2


def equivalent_lambda(instance: Instance, weights: Weights) -> float:
    """The P2 lambda that the raw weights (a, b) correspond to, with the front's ranges estimated
    cheaply: b dA / (b dA + a dE), dE = E(star) - E(a short tour), dA = AoI sum(tour) - AoI sum(star)
    (the tour: nearest neighbour and 2-opt over the multi-return tour costs, better orientation)."""
    from uavbench.formulations.energy_route import route_of_tour
    from uavbench.formulations.tour_cuts import tour_problem
    from uavbench.formulations.tsp_bc import improve_tour, nearest_neighbour

    if weights.aoi_sum <= 0.0:
        return 0.0
    if weights.energy <= 0.0:
        return 1.0
    problem = tour_problem(instance, "multi")
    order = nearest_neighbour(problem.cost)
    if problem.symmetric:
        order = improve_tour(problem.cost, order, rounds=2)
    tour = evaluate(instance, route_of_tour(instance, problem, order))
    star = evaluate(instance, [[s] for s in instance.sensors])
    d_e = max(star.energy_j - tour.energy_j, 1e-12)
    d_a = max(tour.aoi_sum_s - star.aoi_sum_s, 1e-12)
    return weights.aoi_sum * d_a / (weights.aoi_sum * d_a + weights.energy * d_e)


def auto_route(num_sensors: int, weights: Weights | None = None, instance: Instance | None = None) -> str:
    """The exact route ``auto`` delegates to for K sensors (and, above the dp range, the weights)."""
    if num_sensors <= DP_MAX_K:
        return "dp"
    if weights is None or instance is None:
        return "position-rcf"
    if weights.aoi_sum == 0.0 and weights.energy > 0.0:
        return "energy-bc"
    if num_sensors >= BPC_MIN_K:
        lam = equivalent_lambda(instance, weights)
        if lam >= BPC_MIN_LAMBDA:
            return "bpc"
        return "position-bc" if lam <= BC_MAX_LAMBDA else "position-rcf"
    if BC_MAX_LAMBDA >= 1.0:
        return "position-bc"
    return "position-bc" if equivalent_lambda(instance, weights) <= BC_MAX_LAMBDA else "position-rcf"


class AutoFormulation(DecompositionFormulation):
    """Delegates to ``dp``, ``energy-bc``, ``bpc`` or ``position-bc`` by K and weights (module docstring)."""

    info = FormulationInfo(
        "auto",
        "decomposition",
        "multi",
        False,
        f"fastest exact route by size and weights: dp for K <= {DP_MAX_K}; above, energy-bc at b = 0, "
        f"bpc from K = {BPC_MIN_K} at lambda >= {BPC_MIN_LAMBDA}, position-bc elsewhere",
    )

    def can_use(self, adapter: object) -> str | None:
        return needs_mip(adapter)

    def solve(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions
    ) -> DirectResult:
        from uavbench.formulations.dp import DPFormulation
        from uavbench.formulations.position_rcf import solve_exact

        route = auto_route(instance.num_sensors, weights, instance)
        if route == "dp":
            result = DPFormulation().solve(instance, weights, options.time_limit_s)
        elif route == "bpc":
            from uavbench.formulations.bpc import solve_bpc

            result = solve_bpc(instance, weights, adapter, options)
        elif route in ("energy-bc", "position-bc"):
            from uavbench.formulations.position_bc import solve_position_bc

            result = solve_position_bc(instance, weights, adapter, options)
        else:
            result = solve_exact(instance, weights, adapter, options)
        result.extra["auto_route"] = route
        return result
