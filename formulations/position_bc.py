"""Exact weighted solves across the whole weight range: the position model with subtour cuts.

``position-rcf`` is strong where the AoI weight matters and weak near the energy end: there the
q-route bound (and the LP of the position model) lets fractional trips share sensors, and almost no
arc can be fixed. This route adds the machinery of the travelling-salesman branch-and-cut:

1. **Energy end exactly.** Weights with no AoI part (``b = 0``, lambda = 0) are the minimum-energy
   route: the DFJ branch-and-cut of :mod:`uavbench.formulations.energy_route` answers them.
2. **Incumbent, q-route bound, fixing** as in ``position-rcf`` (heuristic, 2-cycle-free q-route
   column generation, reduced-cost fixing of the position-indexed arcs).
3. **Root cutting planes.** The LP of the reduced position model with, on the aggregated arcs
   ``x_ij = sum_p z_ijp``, the connectivity (DFJ) rows ``x(arcs entering S) >= 1`` for every set S of
   sensors, separated on the fractional point by minimum cuts (maximum flow from the depot); each
   set must be entered by some trip. On uniform K = 25 instances at weights (1, 0.3) these rows lift
   the root from 4.7 % to 0.16 % below the heuristic's cost.
4. **LP reduced-cost fixing.** A column whose reduced cost at the root exceeds UB - LB is in no
   better solution and is dropped.
5. **MIP.** The rest, with the cut rows, from the incumbent on the chosen adapter. An integral point
   of the position model has no subtour (positions grow along every path), so one solve suffices.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import DecompositionFormulation, DirectResult, FormulationInfo, needs_mip
from uavbench.formulations.model import LinearModel
from uavbench.formulations.tour_cuts import CUT_TOL, violated_subtours
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

#: root LP rounds at most
MAX_ROUNDS = 40
#: share of the time limit for the heuristic incumbent (cap in seconds), and for the q-route bound
HEURISTIC_SHARE = 0.1
HEURISTIC_MAX_S = 10.0
BOUND_SHARE = 0.2
#: the 2-cycle rows of position-rcf (heavy in the root LP)
TWO_CYCLE_ROWS = False


def _columns(model: LinearModel, keep: np.ndarray) -> LinearModel:
    """The model restricted to the kept columns (the others fixed to 0)."""
    return LinearModel(
        name=model.name,
        var_names=[v for v, k in zip(model.var_names, keep, strict=True) if k],
        lb=model.lb[keep],
        ub=model.ub[keep],
        is_integer=model.is_integer[keep],
        implied_integer=model.implied_integer[keep],
        objective=model.objective[keep],
        objective_constant=model.objective_constant,
        matrix=model.matrix[:, np.nonzero(keep)[0]].tocsr(),
        row_lower=model.row_lower,
        row_upper=model.row_upper,
        row_names=model.row_names,
        metadata=dict(model.metadata),
    )


def _with_sets(model: LinearModel, tails: np.ndarray, heads: np.ndarray, sets: list[np.ndarray]) -> LinearModel:
    """The model with the connectivity rows of the given sensor sets over the aggregated arcs."""
    if not sets:
        return model
    cross = np.array([~s[tails] & s[heads] for s in sets], dtype=float)
    return LinearModel(
        name=model.name,
        var_names=model.var_names,
        lb=model.lb,
        ub=model.ub,
        is_integer=model.is_integer,
        implied_integer=model.implied_integer,
        objective=model.objective,
        objective_constant=model.objective_constant,
        matrix=sp.vstack([model.matrix, sp.csr_matrix(cross)], format="csr"),
        row_lower=np.concatenate([model.row_lower, np.ones(len(sets))]),
        row_upper=np.concatenate([model.row_upper, np.full(len(sets), np.inf)]),
        row_names=[*model.row_names, *(f"dfj_{r}" for r in range(len(sets)))],
        metadata=dict(model.metadata),
    )


def _aggregate(
    n: int, tails: np.ndarray, heads: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    key = tails * n + heads
    total = np.bincount(key, weights=x, minlength=n * n)
    nz = np.nonzero(total > CUT_TOL)[0]
    return nz // n, nz % n, total[nz]


def solve_position_bc(instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
    """Exact weighted optimum (module docstring); ``extra`` reports every stage."""
    from uavbench.formulations.heuristic import default_iterations, solve_heuristic
    from uavbench.formulations.position_rcf import decode, reduced_position_model, start_vector, surviving_arcs
    from uavbench.formulations.solvers import Capability, SolveOptions, Status
    from uavbench.formulations.walk_bound import lower_bound

    assert isinstance(options, SolveOptions)
    start = time.perf_counter()
    limit = options.time_limit_s
    k = instance.num_sensors
    extra: dict[str, object] = {}

    def left() -> float | None:
        return None if limit is None else max(1e-3, limit - (time.perf_counter() - start))

    def finish(status: str, trips: Trips | None, cost: float | None, bound: float | None, msg: str) -> DirectResult:
        extra["bc_status"], extra["bc_objective"], extra["bc_bound"] = status, cost, bound
        if cost is not None and bound is not None:
            extra["bc_gap"] = max(0.0, cost - bound) / max(abs(cost), 1e-10)
        return DirectResult(status, trips, cost, bound, time.perf_counter() - start, msg, extra)

    if weights.aoi_sum == 0.0 and weights.energy > 0.0:
        from uavbench.formulations.energy_route import min_energy_route

        status, trips, energy, bound, stats = min_energy_route(instance, "multi", adapter, options)
        extra["route"] = "energy-bc"
        extra["branch_and_cut"] = {key: v for key, v in stats.items() if key != "mip_log"}
        extra["nodes"] = stats.get("nodes", 0)
        extra["cuts"] = {
            "subtour_fractional": stats.get("fractional_cuts", 0),
            "subtour_integral": stats.get("integral_cuts", 0),
            "blossom": stats.get("blossom_cuts", 0),
        }
        scale = weights.energy
        cost = None if energy is None else scale * energy
        return finish(status, trips, cost, None if bound is None else scale * bound, "")
    heuristic_s = HEURISTIC_MAX_S if limit is None else min(HEURISTIC_MAX_S, HEURISTIC_SHARE * limit)
    iterations = min(default_iterations(k), 20 * k)
    trips, ub, heuristic = solve_heuristic(instance, weights, deadline=start + heuristic_s, iterations=iterations)
    extra["heuristic_cost"] = ub
    extra["heuristic_time_s"] = time.perf_counter() - start
    pool = sorted(heuristic.pool)
    lb = lower_bound(instance, weights, time_limit_s=None if limit is None else BOUND_SHARE * limit, incumbent=pool)
    extra["qroute_bound"] = lb.value
    extra["qroute_time_s"] = lb.time_s
    tol = max(options.mip_abs_gap, options.mip_rel_gap * abs(ub))
    if lb.value is None or lb.duals is None:
        return finish("time_limit", trips, ub, None, "no q-route bound in time")
    best_bound = min(lb.value, ub)
    if ub - best_bound <= tol:
        return finish("optimal", trips, ub, best_bound, "closed by the q-route bound")
    tails, heads, pos, _ = surviving_arcs(instance, weights, lb.duals, ub - lb.value + tol)
    base = reduced_position_model(instance, weights, tails, heads, pos, two_cycle_rows=TWO_CYCLE_ROWS)
    extra["qroute_arcs_left"] = int(len(tails))
    x0 = start_vector(tails, heads, pos, trips)
    keep = np.ones(len(tails), dtype=bool)
    sets: list[np.ndarray] = []
    seen: set[bytes] = set()
    rounds = 0
    lp_bound = None
    caps: frozenset[Capability] = getattr(adapter, "capabilities", frozenset())
    if Capability.LP_DUALS in caps:
        relaxed = replace(base, is_integer=np.zeros(len(tails), dtype=bool))
        for rounds in range(1, MAX_ROUNDS + 1):  # noqa: B007 (rounds is reported)
            if limit is not None and time.perf_counter() - start > limit:
                return finish("time_limit", trips, ub, best_bound, "time limit in the root cutting-plane loop")
            lp = adapter.solve_lp(_with_sets(relaxed, tails, heads, sets), replace(options, time_limit_s=left()))  # type: ignore[attr-defined]
            if lp.status != Status.OPTIMAL or lp.x is None:
                break
            found = violated_subtours(k + 1, *_aggregate(k + 1, tails, heads, np.asarray(lp.x)), directed=True)
            fresh = [s for s in found if s.tobytes() not in seen]
            if fresh:
                seen.update(s.tobytes() for s in fresh)
                sets += fresh
                continue
            lp_bound = float(lp.objective)
            best_bound = max(best_bound, min(lp_bound, ub))
            z = np.asarray(lp.col_duals, dtype=float)
            keep = z <= ub - lp_bound + tol
            if x0 is not None:
                keep |= x0 > 0.5
            break
    extra.update(root_time_s=time.perf_counter() - start - lb.time_s - float(extra["heuristic_time_s"]))  # type: ignore[arg-type]
    extra.update(root_lp_bound=lp_bound, root_rounds=rounds, cuts={"subtour_fractional": len(sets)})
    extra["columns_after_fixing"] = int(keep.sum())
    if ub - best_bound <= tol:
        return finish("optimal", trips, ub, best_bound, "closed at the root")
    model = _with_sets(_columns(base, keep), tails[keep], heads[keep], sets)
    start_x = x0[keep] if (x0 is not None and Capability.MIP_START in caps) else None
    reason = adapter.can_solve(model)  # type: ignore[attr-defined]
    if reason is not None:
        return finish("error", None, None, None, reason)
    res = adapter.solve(model, replace(options, time_limit_s=left(), mip_start=start_x))  # type: ignore[attr-defined]
    extra["milp_time_s"] = res.solve_time_s
    extra["nodes"] = int(res.nodes or 0)
    extra["model_size"] = {"variables": model.num_vars, "rows": model.num_rows, "nonzeros": int(model.matrix.nnz)}
    if res.status in (Status.ERROR, Status.NOT_APPLICABLE, Status.UNBOUNDED):
        return finish("error", trips, ub, best_bound, res.message)
    if res.status == Status.INFEASIBLE:
        return finish("optimal", trips, ub, ub, "nothing better than the incumbent in the fixed model")
    if res.x is not None:
        cand = decode(tails[keep], heads[keep], np.asarray(res.x), k)
        try:
            ev = evaluate(instance, cand)
            cost = weights.cost(ev.energy_j, ev.aoi_sum_s)
            if cost < ub:
                trips, ub = cand, cost
        except ValueError:
            pass
    if res.bound is not None:
        best_bound = max(best_bound, min(float(res.bound), ub))
    proven = res.status == Status.OPTIMAL or ub - best_bound <= tol
    return finish("optimal" if proven else "time_limit", trips, ub, ub if proven else best_bound, res.message)


class PositionBcFormulation(DecompositionFormulation):
    """Exact at every weight: energy-end branch-and-cut, else position-rcf plus root subtour cuts and
    LP reduced-cost fixing (module docstring)."""

    info = FormulationInfo(
        "position-bc",
        "decomposition",
        "multi",
        False,
        "exact at every weight: DFJ branch-and-cut at b = 0, else position-rcf + root min-cut rows + LP fixing",
    )

    def can_use(self, adapter: object) -> str | None:
        return needs_mip(adapter)

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        return solve_position_bc(instance, weights, adapter, options)
