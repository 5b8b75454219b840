"""``--formulation auto``: the fastest exact route for the instance's size, chosen by K alone.

The rule, from measurements on one thread at lambda = 0.5 on uniform instances (medians of 5
seeds, build + solve; ``bench/benchmarks/scale_figures.py`` for the larger K):

* K <= ``DP_MAX_K`` (12): ``dp``, the exact dynamic program, which needs no solver (0.09 s at
  K = 11, 0.18 s at K = 12; its time grows as 3^K: 0.37 s at K = 13, 0.77 s at K = 14);
* larger K: ``position-rcf`` on the chosen MILP adapter -- heuristic incumbent, 2-cycle-free
  q-route bound, reduced-cost fixing, then the reduced position MILP (0.29 s at K = 13 and 14, about
  1-3 s at K = 30, tens of seconds at K = 50), where plain ``position`` takes 20-35 s at K = 30 and
  does not finish K = 50 in a minute.

The result says which route answered (``extra['auto_route']``). The adapter must solve MILPs even
when ``dp`` ends up answering, so that one (auto, solver) cell means the same thing at every K.
"""

from __future__ import annotations

from uavbench.formulations.base import DecompositionFormulation, DirectResult, FormulationInfo
from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

DP_MAX_K = 12


def auto_route(num_sensors: int) -> str:
    """The exact route ``auto`` delegates to for K sensors."""
    return "dp" if num_sensors <= DP_MAX_K else "position-rcf"


class AutoFormulation(DecompositionFormulation):
    """Delegates to ``dp`` for K <= DP_MAX_K and to ``position-rcf`` above (module docstring)."""

    info = FormulationInfo(
        "auto",
        "decomposition",
        "multi",
        False,
        f"fastest exact route by size: dp for K <= {DP_MAX_K}, position-rcf above",
    )

    def can_use(self, adapter: object) -> str | None:
        from uavbench.formulations.solvers import Capability

        if Capability.MIP not in getattr(adapter, "capabilities", frozenset()):
            return f"{getattr(adapter, 'name', adapter)} solves no integer programs"
        return None

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        from uavbench.formulations.dp import DPFormulation
        from uavbench.formulations.position_rcf import solve_exact
        from uavbench.formulations.solvers import SolveOptions

        assert isinstance(options, SolveOptions)
        route = auto_route(instance.num_sensors)
        if route == "dp":
            result = DPFormulation().solve(instance, weights, options.time_limit_s)
        else:
            result = solve_exact(instance, weights, adapter, options)
        result.extra["auto_route"] = route
        return result
