"""The star: return to the depot after every sensor (the paper's A_min extreme), in closed form."""

from __future__ import annotations

import time

from uavbench.formulations.base import DirectFormulation, DirectResult, FormulationInfo
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.instance import Instance, triangle_violation


class StarFormulation(DirectFormulation):
    """Optimal (and so reported) only for a pure-AoI objective on T obeying the triangle inequality:
    then every sensor's age is at least its direct time to the depot, which the star attains."""

    info = FormulationInfo("star", "direct", "multi", False, "one trip per sensor (closed form)", exact=False)

    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        start = time.perf_counter()
        trips = [[s] for s in instance.sensors]
        ev = evaluate(instance, trips)
        cost = weights.cost(ev.energy_j, ev.aoi_sum_s)
        proven = weights.energy == 0 and triangle_violation(instance.time_s) is None
        return DirectResult(
            status="optimal" if proven else "feasible",
            trips=trips,
            objective=cost,
            bound=cost if proven else None,
            solve_time_s=time.perf_counter() - start,
            message="" if proven else "closed-form baseline; optimal only for pure AoI under the triangle inequality",
        )
