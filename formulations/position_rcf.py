"""An exact route for mid-size K: the position model after reduced-cost fixing by the q-route bound.

Three steps, each valid on its own:

1. **Incumbent.** The heuristic (:mod:`uavbench.formulations.heuristic`) gives an upper bound UB
   and a pool of good trips.
2. **Bound and duals.** Column generation over 2-cycle-free q-routes
   (:mod:`uavbench.formulations.walk_bound`) gives a lower bound LB = sum(u) and duals u under
   which no walk has a negative reduced cost. This bound is at least the LP bound of ``position``
   and, on the suite's uniform instances, usually closes most of its gap (Christofides, Mingozzi &
   Toth 1981 for q-routes; the 2-cycle elimination is theirs too).
3. **Reduced-cost fixing, then the MILP.** Every solution costs sum(u) plus the reduced costs of
   its trips (each >= 0), so a solution that flies arc i -> j as the p-th arc of a trip costs at
   least LB + rc(i, j, p), rc the least reduced cost of a walk through that arc at that position
   (forward and backward labels of the same dynamic program). Arcs with LB + rc > UB cannot be in
   any solution better than the incumbent and are left out, as are trips of more sensors than any
   walk of reduced cost <= UB - LB can have. The remaining position-indexed model (the same
   variables and rows as ``position``, plus the valid rows ``z_ijp + z_ji(p+1) <= sum_l z_ljp``
   that keep 2-cycles out of its LP as the bound keeps them out of its walks) is solved by the
   chosen MILP adapter from the incumbent as its MIP start; its optimum is the problem's optimum,
   and its dual bound, raised to LB, is a valid bound for the whole problem. This is the classic
   fixing of Irnich et al. (2010, "Path-reduced costs for eliminating arcs in routing and
   scheduling") applied to the time-dependent arc model of Picard & Queyranne (1978).

When UB - LB is already within the MIP gap tolerance, no MILP is solved.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import (
    DirectResult,
    FormulationInfo,
    MipDecomposition,
    trips_from_successors,
)
from uavbench.formulations.model import LinearModel
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter

#: share of the time limit for the heuristic incumbent, and its cap in seconds
HEURISTIC_SHARE = 0.15
HEURISTIC_MAX_S = 20.0
#: share of the time limit for the column generation (the rest goes to the MILP)
BOUND_SHARE = 0.35
#: add the 2-cycle rows to the reduced MILP
TWO_CYCLE_ROWS = True


def _arc_data(instance: Instance, weights: Weights) -> tuple[np.ndarray, np.ndarray]:
    ae = weights.energy * np.asarray(instance.energy_j, dtype=float)
    bt = weights.aoi_sum * np.asarray(instance.time_s, dtype=float)
    return ae, bt


def surviving_arcs(
    instance: Instance, weights: Weights, duals: np.ndarray, gap: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(tails, heads, positions) of the arcs whose least walk reduced cost is <= gap, and the
    largest trip size left (0 is the depot; the position of an arc is the number of sensors visited
    before it on its trip)."""
    from uavbench.formulations.walk_bound import QRoutePricer

    pricer = QRoutePricer(instance, weights)
    last, sensor_arcs, closing, departing = pricer.arc_reduced_costs(duals, gap)
    k = instance.num_sensors
    tails: list[np.ndarray] = []
    heads: list[np.ndarray] = []
    pos: list[np.ndarray] = []
    j = np.nonzero(departing <= gap)[0]
    tails.append(np.zeros(len(j), dtype=np.int64))
    heads.append(j + 1)
    pos.append(np.zeros(len(j), dtype=np.int64))
    for p, rc in enumerate(sensor_arcs, start=1):
        i, j = np.nonzero(rc <= gap)
        tails.append(i + 1)
        heads.append(j + 1)
        pos.append(np.full(len(i), p, dtype=np.int64))
    for p in range(1, last + 1):
        i = np.nonzero(closing[p - 1] <= gap)[0]
        tails.append(i + 1)
        heads.append(np.zeros(len(i), dtype=np.int64))
        pos.append(np.full(len(i), p, dtype=np.int64))
    del k
    return np.concatenate(tails), np.concatenate(heads), np.concatenate(pos), last


def reduced_position_model(
    instance: Instance,
    weights: Weights,
    tails: np.ndarray,
    heads: np.ndarray,
    pos: np.ndarray,
    two_cycle_rows: bool = True,
) -> LinearModel:
    """The position-indexed model over the given arcs only (rows as in ``position``), plus, if
    asked, the valid rows ``z_ijp + z_ji(p+1) <= sum_l z_ljp`` that forbid 2-cycles in the LP too."""
    k = instance.num_sensors
    ae, bt = _arc_data(instance, weights)
    n = len(tails)
    top = int(pos.max()) + 1 if n else 1
    cost = ae[tails, heads] + pos * bt[tails, heads]
    cols = np.arange(n)
    # rows: enter_j (j = 1..K) at j - 1; pass_{j,p} (p = 1..top) at K + (j - 1) * top + p - 1; balance last
    into = heads > 0
    enter_rows = heads[into] - 1
    pass_in_rows = k + (heads[into] - 1) * top + pos[into]  # arriving with p before: j is the (p+1)-th
    out = tails > 0
    pass_out_rows = k + (tails[out] - 1) * top + pos[out] - 1  # leaving j as its p-th
    depart = tails == 0
    ret = heads == 0
    balance = k + k * top
    rows = np.concatenate([enter_rows, pass_in_rows, pass_out_rows, np.full(depart.sum() + ret.sum(), balance)])
    cidx = np.concatenate([cols[into], cols[into], cols[out], cols[depart], cols[ret]])
    vals = np.concatenate(
        [np.ones(into.sum()), np.ones(into.sum()), -np.ones(out.sum()), np.ones(depart.sum()), -np.ones(ret.sum())]
    )
    num_rows = balance + 1
    names = [f"enter_{j}" for j in range(1, k + 1)]
    names += [f"pass_{j}_{p}" for j in range(1, k + 1) for p in range(1, top + 1)]
    names.append("depot_balance")
    lower = np.zeros(num_rows)
    lower[:k] = 1.0
    upper = lower.copy()
    if two_cycle_rows:
        # no trip flies i -> j -> i: z_ijp + z_ji(p+1) <= (flow into j as its (p+1)-th visit)
        index = {(int(i), int(j), int(p)): c for c, (i, j, p) in enumerate(zip(tails, heads, pos, strict=True))}
        entering: dict[tuple[int, int], list[int]] = {}
        for c, (j, p) in enumerate(zip(heads.tolist(), pos.tolist(), strict=True)):
            if j > 0:
                entering.setdefault((j, p), []).append(c)
        extra_rows: list[np.ndarray] = []
        extra_cols: list[np.ndarray] = []
        extra_vals: list[np.ndarray] = []
        r = num_rows
        for (i, j, p), c in index.items():
            if i == 0 or j == 0:
                continue
            back = index.get((j, i, p + 1))
            if back is None:
                continue
            into_j = np.asarray(entering[j, p], dtype=np.int64)
            terms = np.concatenate([[c, back], into_j])
            coefs = np.concatenate([[1.0, 1.0], -np.ones(len(into_j))])
            extra_rows.append(np.full(len(terms), r))
            extra_cols.append(terms)
            extra_vals.append(coefs)
            names.append(f"no2cycle_{i}_{j}_{p}")
            r += 1
        if extra_rows:
            rows = np.concatenate([rows, *extra_rows])
            cidx = np.concatenate([cidx, *extra_cols])
            vals = np.concatenate([vals, *extra_vals])
            lower = np.concatenate([lower, np.full(r - num_rows, -np.inf)])
            upper = np.concatenate([upper, np.zeros(r - num_rows)])
            num_rows = r
    matrix = sp.csr_matrix((vals, (rows, cidx)), shape=(num_rows, n))
    return LinearModel(
        name="position-rcf",
        var_names=[f"z_{i}_{j}_{p}" for i, j, p in zip(tails.tolist(), heads.tolist(), pos.tolist(), strict=True)],
        lb=np.zeros(n),
        ub=np.ones(n),
        is_integer=np.ones(n, dtype=bool),
        implied_integer=np.zeros(n, dtype=bool),
        objective=cost,
        objective_constant=0.0,
        matrix=matrix,
        row_lower=lower,
        row_upper=upper,
        row_names=names,
        metadata={"formulation": "position-rcf", "num_sensors": k},
    )


def start_vector(tails: np.ndarray, heads: np.ndarray, pos: np.ndarray, trips: Trips) -> np.ndarray | None:
    """The 0/1 vector of the given trips over the arcs (None if an arc of theirs is missing)."""
    index = {(int(i), int(j), int(p)): c for c, (i, j, p) in enumerate(zip(tails, heads, pos, strict=True))}
    x = np.zeros(len(tails))
    for trip in trips:
        stops = [0, *trip, 0]
        for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)):
            c = index.get((a, b, p))
            if c is None:
                return None
            x[c] = 1.0
    return x


def decode(tails: np.ndarray, heads: np.ndarray, x: np.ndarray, k: int) -> Trips:
    succ: dict[int, list[int]] = {}
    for c in np.nonzero(x > 0.5)[0]:
        succ.setdefault(int(tails[c]), []).append(int(heads[c]))
    return trips_from_successors(k, succ)


def solve_exact(
    instance: Instance,
    weights: Weights,
    adapter: SolverAdapter,
    options: SolveOptions,
    incumbent: Trips | None = None,
    seed: int = 0,
    heuristic_iterations: int | None = None,
) -> DirectResult:
    """Heuristic, q-route bound, reduced-cost fixing and the reduced position MILP (module docstring).

    ``incumbent`` is used when the heuristic finds nothing better; ``heuristic_iterations`` = 0
    skips the heuristic (then ``incumbent`` is required)."""
    from dataclasses import replace

    from uavbench.formulations.heuristic import default_iterations, solve_heuristic
    from uavbench.formulations.solvers import Capability, SolveOptions, Status
    from uavbench.formulations.walk_bound import lower_bound

    assert isinstance(options, SolveOptions)
    start = time.perf_counter()
    limit = options.time_limit_s
    k = instance.num_sensors
    extra: dict[str, object] = {}

    def left() -> float | None:
        return None if limit is None else max(0.0, limit - (time.perf_counter() - start))

    pool: list[list[int]] = []
    trips: Trips = []
    ub = np.inf
    if heuristic_iterations != 0:
        heuristic_s = HEURISTIC_MAX_S if limit is None else min(HEURISTIC_MAX_S, HEURISTIC_SHARE * limit)
        iterations = min(default_iterations(k), 20 * k) if heuristic_iterations is None else heuristic_iterations
        trips, ub, stats = solve_heuristic(
            instance, weights, deadline=start + heuristic_s, seed=seed, iterations=iterations
        )
        pool = [list(t) for t in sorted(stats.pool)]
    if incumbent is not None:
        ev = evaluate(instance, incumbent)
        other = weights.cost(ev.energy_j, ev.aoi_sum_s)
        pool += [list(t) for t in incumbent]
        if other < ub:
            trips, ub = [list(t) for t in incumbent], other
    if not trips:
        raise ValueError("solve_exact needs the heuristic or an incumbent")
    extra["heuristic_cost"] = ub
    extra["heuristic_time_s"] = time.perf_counter() - start
    bound_budget = None if limit is None else BOUND_SHARE * limit
    lb = lower_bound(instance, weights, time_limit_s=bound_budget, incumbent=pool)
    extra["qroute_bound"] = lb.value
    extra["qroute_converged"] = lb.converged
    extra["qroute_rounds"] = lb.iterations
    extra["qroute_time_s"] = lb.time_s
    tol = max(options.mip_abs_gap, options.mip_rel_gap * abs(ub))
    if lb.value is None or lb.duals is None:
        return DirectResult("time_limit", trips, ub, None, time.perf_counter() - start, "no bound in time", extra)
    best_bound = min(lb.value, ub)
    if ub - best_bound <= tol:
        extra["fixed_arcs_left"] = 0
        return DirectResult("optimal", trips, ub, best_bound, time.perf_counter() - start, "closed by the bound", extra)
    gap = ub - lb.value + tol
    tails, heads, pos, longest = surviving_arcs(instance, weights, lb.duals, gap)
    extra["fixed_arcs_left"] = int(len(tails))
    extra["longest_trip_left"] = longest
    model = reduced_position_model(instance, weights, tails, heads, pos, two_cycle_rows=TWO_CYCLE_ROWS)
    x0 = start_vector(tails, heads, pos, trips)
    caps: frozenset[Capability] = getattr(adapter, "capabilities", frozenset())
    remaining = left()
    if remaining is not None and remaining <= 0:
        return DirectResult("time_limit", trips, ub, best_bound, time.perf_counter() - start, "time limit", extra)
    milp_options = replace(options, time_limit_s=remaining, mip_start=x0 if Capability.MIP_START in caps else None)
    reason = adapter.can_solve(model)
    if reason is not None:
        return DirectResult("error", None, None, None, time.perf_counter() - start, reason, extra)
    res = adapter.solve(model, milp_options)
    extra["milp_time_s"] = res.solve_time_s
    extra["nodes"] = res.nodes
    extra["model_size"] = {"variables": model.num_vars, "rows": model.num_rows, "nonzeros": int(model.matrix.nnz)}
    if res.status in (Status.ERROR, Status.NOT_APPLICABLE, Status.UNBOUNDED):
        return DirectResult("error", trips, ub, best_bound, time.perf_counter() - start, res.message, extra)
    if res.status == Status.INFEASIBLE:
        # nothing strictly inside the gap: the incumbent is optimal (its arcs were all kept)
        return DirectResult("optimal", trips, ub, ub, time.perf_counter() - start, "reduced model infeasible", extra)
    if res.x is not None:
        cand = decode(tails, heads, np.asarray(res.x), k)
        try:
            ev = evaluate(instance, cand)
            cost = weights.cost(ev.energy_j, ev.aoi_sum_s)
            if cost < ub:
                trips, ub = cand, cost
        except ValueError:
            pass
    if res.bound is not None:
        best_bound = max(best_bound, min(float(res.bound), ub))
    status = "optimal" if res.status == Status.OPTIMAL or ub - best_bound <= tol else "time_limit"
    return DirectResult(status, trips, ub, best_bound, time.perf_counter() - start, res.message, extra)


class PositionRcfFormulation(MipDecomposition):
    """Exact: heuristic incumbent, q-route column-generation bound, reduced-cost fixing, then the
    reduced position MILP on the chosen adapter (see the module docstring)."""

    info = FormulationInfo(
        "position-rcf",
        "decomposition",
        "multi",
        False,
        "position MILP after reduced-cost fixing by the 2-cycle-free q-route bound, heuristic MIP start",
    )

    run = staticmethod(solve_exact)
