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
5. **Branching on the number of trips.** Near the energy end the root LP flies a fractional number
   of trips (uniform K = 30, lambda = 0.1: 2.28 trips, bound 0.45 % below the incumbent), and fixing
   it is the strongest branching there is: the same LP with ``sum_j z_0j0 = t`` is 0.16 % below at
   t = 3, 0.41 % at t = 2 and above the incumbent for every other t. The LP value is convex in t
   (a right-hand side), so scanning t outwards from the LP's value until the bound passes the
   incumbent proves every other t out. Each remaining t is a piece of its own: cut rounds under
   its row, reduced-cost fixing by its own (much higher) LP bound, and its MILP, cheapest bound
   first; the problem's bound is the least of the pieces' bounds.
5b. **Hand-over to branch-price-and-cut.** If the gap after the scan is still above
   ``HANDOVER_GAP`` (``HANDOVER_GAP_SHORT`` when every count left has >= ``HANDOVER_MIN_TRIPS``
   trips), the position model's LP is too weak for its tree (clustered K = 30 at
   lambda 0.2-0.5, 3-7 trips: 0.5-1 % after the scan); ``bpc``, whose set-partitioning bound over
   elementary trips is much stronger there, gets the rest of the time, from this incumbent and pool,
   its root kept to the trip counts the scan left.
6. **MIP.** The rest, with the cut rows, from the incumbent on the chosen adapter. An integral point
   of the position model has no subtour (positions grow along every path), so one solve per piece
   suffices. The MILP also gets integer columns for the aggregated arcs x_ij and the trip sizes
   n_p (tied to z by equalities), which it can branch on: uniform K = 30 at lambda 0.1, 60 s, went
   from 3 unproven (gap 0.15-0.22 %) to 3 proven in 51-58 s.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import DirectResult, FormulationInfo, MipDecomposition
from uavbench.formulations.model import LinearModel
from uavbench.formulations.tour_cuts import CUT_TOL, violated_subtours
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import LPResult, SolveOptions, SolverAdapter

#: root LP rounds at most
MAX_ROUNDS = 40
#: share of the time limit for the heuristic incumbent (cap in seconds), and for the q-route bound
HEURISTIC_SHARE = 0.1
HEURISTIC_MAX_S = 10.0
BOUND_SHARE = 0.2
#: the 2-cycle rows of position-rcf (heavy in the root LP)
TWO_CYCLE_ROWS = False
#: split by the number of trips when the root LP's trip count is fractional (step 5)
SPLIT_BY_TRIPS = True
#: after the trip-count scan, a relative gap above this hands the rest of the time to ``bpc``
#: (step 5b): the position model's LP is then too weak for its tree. Measured (K = 30, quiet core,
#: 60 s): the sweep cases position-bc proves or nearly proves had 0.30-0.48 % (uniform, lambda 0.1;
#: bpc failed one of them), those bpc proves and it did not 0.53-0.67 % (clustered, lambda 0.2-0.3)
HANDOVER_GAP = 0.005
#: the same threshold where the scan left only counts of at least HANDOVER_MIN_TRIPS trips (shorter
#: trips: bpc's labelling stays small there). Measured: the 12 sweep cases this rule adds (gap
#: 0.3-0.5 %, >= 3 trips) went from 2-32 s (one open) to 1.4-17.6 s, all proven
HANDOVER_GAP_SHORT = 0.003
HANDOVER_MIN_TRIPS = 3
#: what the answer reports of the ``bpc`` run it handed over to
BPC_KEYS = ("root_bound", "root_time_s", "nodes", "cuts", "enumeration", "enumerated_routes", "pricing_time_s")
#: give the MILP integer columns for the aggregated arcs and the trip sizes (branching candidates)
AGGREGATE_COLUMNS = True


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


def _with_row(model: LinearModel, coefs: np.ndarray, lower: float, upper: float, name: str) -> LinearModel:
    """The model with one more row ``lower <= coefs @ x <= upper``."""
    return replace(
        model,
        matrix=sp.vstack([model.matrix, sp.csr_matrix(coefs[None, :])], format="csr"),
        row_lower=np.append(model.row_lower, lower),
        row_upper=np.append(model.row_upper, upper),
        row_names=[*model.row_names, name],
    )


def _with_aggregates(model: LinearModel, tails: np.ndarray, heads: np.ndarray, pos: np.ndarray) -> LinearModel:
    """The model with integer columns for the aggregated arcs ``x_ij = sum_p z_ijp`` and the trip
    sizes ``n_p = sum_i z_i0p`` (trips of p sensors), each tied to its z by an equality row, so that
    the MILP can branch on them (the z columns keep their indices: the new ones come after)."""
    n = model.num_vars
    arc_key = tails * (int(heads.max()) + 1) + heads
    arcs, arc_of = np.unique(arc_key, return_inverse=True)
    ret = heads == 0
    sizes, size_of = np.unique(pos[ret], return_inverse=True)
    na, ns = len(arcs), len(sizes)
    # rows: sum_p z_ijp - x_ij = 0 (one per arc), sum_i z_i0p - n_p = 0 (one per size)
    rows = np.concatenate([arc_of, na + size_of, np.arange(na), na + np.arange(ns)])
    cols = np.concatenate([np.arange(n), np.nonzero(ret)[0], n + np.arange(na), n + na + np.arange(ns)])
    vals = np.concatenate([np.ones(n), np.ones(int(ret.sum())), -np.ones(na + ns)])
    link = sp.csr_matrix((vals, (rows, cols)), shape=(na + ns, n + na + ns))
    wide = sp.hstack([model.matrix, sp.csr_matrix((model.num_rows, na + ns))], format="csr")
    width = int(heads.max()) + 1
    return LinearModel(
        name=model.name,
        var_names=[*model.var_names, *(f"x_{a // width}_{a % width}" for a in arcs), *(f"n_{q}" for q in sizes)],
        lb=np.concatenate([model.lb, np.zeros(na + ns)]),
        ub=np.concatenate([model.ub, np.ones(na), np.full(ns, float(len(np.unique(heads[heads > 0]))))]),
        is_integer=np.concatenate([model.is_integer, np.ones(na + ns, dtype=bool)]),
        implied_integer=np.concatenate([model.implied_integer, np.zeros(na + ns, dtype=bool)]),
        objective=np.concatenate([model.objective, np.zeros(na + ns)]),
        objective_constant=model.objective_constant,
        matrix=sp.vstack([wide, link], format="csr"),
        row_lower=np.concatenate([model.row_lower, np.zeros(na + ns)]),
        row_upper=np.concatenate([model.row_upper, np.zeros(na + ns)]),
        row_names=[*model.row_names, *(f"agg_{a}" for a in range(na)), *(f"size_{q}" for q in sizes)],
        metadata=dict(model.metadata),
    )


def _aggregated_values(model: LinearModel, z_cols: int, z: np.ndarray) -> np.ndarray:
    """Values of the aggregated columns of :func:`_with_aggregates` at the point ``z``."""
    link = model.matrix[model.num_rows - (model.num_vars - z_cols) :]
    return np.asarray(link[:, :z_cols] @ z).ravel()


def _aggregate(
    n: int, tails: np.ndarray, heads: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    key = tails * n + heads
    total = np.bincount(key, weights=x, minlength=n * n)
    nz = np.nonzero(total > CUT_TOL)[0]
    return nz // n, nz % n, total[nz]


def _hand_over(
    instance: Instance,
    weights: Weights,
    adapter: SolverAdapter,
    options: SolveOptions,
    trips: Trips,
    pool: list[tuple[int, ...]],
    span: tuple[int, int],
    start: float,
    bound: float,
    finish: Callable[[str, Trips | None, float | None, float | None, str], DirectResult],
) -> DirectResult:
    """Step 5b: the rest of the time to branch-price-and-cut over trips (``bpc``), from this
    route's incumbent and pool, its root restricted to the trip counts ``span`` that the scan left
    (every other count was proved no better than the incumbent); the answer's bound is the better
    of the two routes' bounds."""
    from uavbench.formulations.bpc import BranchPriceCut

    limit = options.time_limit_s
    bpc = BranchPriceCut(instance, weights, adapter, options)
    bpc.start = start
    bpc.deadline = None if limit is None else start + float(limit)
    bpc.offer(trips)
    res = bpc.run([list(t) for t in pool] + [list(t) for t in trips], trips=span)
    extra_bpc = {key: v for key, v in res.extra.items() if key in BPC_KEYS}
    extra_bpc["status"] = res.status
    cost = bpc.ub
    best = bound if res.bound is None else max(bound, float(res.bound))
    if res.status == "optimal":
        best = cost
    tol = max(options.mip_abs_gap, options.mip_rel_gap * abs(cost))
    proven = cost - min(best, cost) <= tol
    result = finish("optimal" if proven else "time_limit", bpc.best, cost, min(best, cost), res.message)
    result.extra["handed_over"] = extra_bpc
    return result


def solve_position_bc(
    instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions
) -> DirectResult:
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
    trips, ub, heuristic_stats = solve_heuristic(instance, weights, deadline=start + heuristic_s, iterations=iterations)
    extra["heuristic_cost"] = ub
    extra["heuristic_time_s"] = time.perf_counter() - start
    pool = sorted(heuristic_stats.pool)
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
    caps: frozenset[Capability] = getattr(adapter, "capabilities", frozenset())
    departs = (tails == 0).astype(float)
    sets: list[np.ndarray] = []
    seen: set[bytes] = set()
    counts = {"lp_solves": 0}

    def cut_loop(model: LinearModel, t_: np.ndarray, h_: np.ndarray) -> LPResult | None:
        """Cut rounds on the LP of ``model`` (its columns' arcs t_ -> h_) until no DFJ row is
        violated; the last LP, or None (time limit, no LP, or not optimal)."""
        relaxed = replace(model, is_integer=np.zeros(model.num_vars, dtype=bool))
        for _ in range(MAX_ROUNDS):
            if limit is not None and time.perf_counter() - start > limit:
                return None
            lp = adapter.solve_lp(_with_sets(relaxed, t_, h_, sets), replace(options, time_limit_s=left()))
            counts["lp_solves"] += 1
            if lp.status == Status.INFEASIBLE:
                return lp
            if lp.status != Status.OPTIMAL or lp.x is None:
                return None
            found = violated_subtours(k + 1, *_aggregate(k + 1, t_, h_, np.asarray(lp.x)), directed=True)
            fresh = [s for s in found if s.tobytes() not in seen]
            if not fresh:
                return lp
            seen.update(s.tobytes() for s in fresh)
            sets.extend(fresh)
        return None

    keep = np.ones(len(tails), dtype=bool)
    lp_bound = None
    root_lp = None
    if Capability.LP_DUALS in caps:
        root_lp = cut_loop(base, tails, heads)
        if root_lp is None and limit is not None and time.perf_counter() - start > limit:
            return finish("time_limit", trips, ub, best_bound, "time limit in the root cutting-plane loop")
        if root_lp is not None and root_lp.status == Status.OPTIMAL:
            lp_bound = float(root_lp.objective or 0.0)  # optimal: the contract gives an objective
            best_bound = max(best_bound, min(lp_bound, ub))
            keep = np.asarray(root_lp.col_duals, dtype=float) <= ub - lp_bound + tol
            if x0 is not None:
                keep |= x0 > 0.5
    extra.update(root_time_s=time.perf_counter() - start - lb.time_s - float(extra["heuristic_time_s"]))  # type: ignore[arg-type]
    extra.update(root_lp_bound=lp_bound, root_rounds=counts["lp_solves"])
    extra["columns_after_fixing"] = int(keep.sum())
    if ub - best_bound <= tol:
        extra["cuts"] = {"subtour_fractional": len(sets)}
        return finish("optimal", trips, ub, best_bound, "closed at the root")
    inc_trips = len(trips)

    # step 5: the pieces (number of trips t, LP bound); None: one piece, t free
    pieces: list[tuple[float, int | None]] = [(best_bound, None)]
    trip_lp = None if root_lp is None else float(departs @ np.asarray(root_lp.x, dtype=float))
    if SPLIT_BY_TRIPS and trip_lp is not None and abs(trip_lp - round(trip_lp)) > 1e-6:
        scan_model = _with_sets(_columns(base, keep), tails[keep], heads[keep], sets)
        relaxed = replace(scan_model, is_integer=np.zeros(scan_model.num_vars, dtype=bool))
        scanned: dict[int, float] = {}
        for first, step in ((int(np.floor(trip_lp)), -1), (int(np.ceil(trip_lp)), 1)):
            t_scan = first
            while 1 <= t_scan <= k:
                if limit is not None and time.perf_counter() - start > limit:
                    return finish("time_limit", trips, ub, best_bound, "time limit while scanning trip counts")
                scan = _with_row(relaxed, departs[keep], t_scan, t_scan, "trips")
                lp = adapter.solve_lp(scan, replace(options, time_limit_s=left()))
                counts["lp_solves"] += 1
                if lp.status == Status.INFEASIBLE:
                    value = np.inf
                elif lp.status == Status.OPTIMAL:
                    value = float(lp.objective)
                else:
                    return finish("time_limit", trips, ub, best_bound, "no LP while scanning trip counts")
                scanned[t_scan] = value
                if value >= ub - tol:
                    break  # convex in t: every t further out is above the incumbent too
                t_scan += step
        pieces = sorted((v, t) for t, v in scanned.items() if v < ub - tol)
        extra["trip_scan"] = {str(t): v for t, v in sorted(scanned.items())}
        best_bound = max(best_bound, min([ub, *(v for v, _ in pieces)]))

    scan_gap = (ub - best_bound) / max(abs(ub), 1e-12)
    extra["scan_gap"] = scan_gap
    counts_left = [t for _, t in pieces if t is not None]
    span = (min(counts_left), max(counts_left)) if counts_left else (0, 10**9)
    if counts_left and span[0] >= HANDOVER_MIN_TRIPS:
        wide = scan_gap > HANDOVER_GAP_SHORT
    else:
        wide = scan_gap > HANDOVER_GAP
    if wide and (limit is None or time.perf_counter() - start < limit):
        extra["handover_trips"] = list(span) if counts_left else None
        return _hand_over(instance, weights, adapter, options, trips, pool, span, start, best_bound, finish)

    piece_log: list[dict[str, object]] = []
    piece_bounds: list[float] = []
    nodes = 0
    timed_out = False
    for index, (piece_lb, t) in enumerate(pieces):
        if timed_out or (limit is not None and time.perf_counter() - start > limit):
            timed_out = True
            piece_bounds += [v for v, _ in pieces[index:]]
            break
        log: dict[str, object] = {"trips": t, "lp_bound": piece_lb}
        piece_log.append(log)
        cols = keep.copy()
        mine = x0 is not None and (t is None or t == inc_trips)
        if t is not None:
            model = _with_row(_columns(base, cols), departs[cols], t, t, "trips")
            lp = cut_loop(model, tails[cols], heads[cols])
            if lp is None and limit is not None and time.perf_counter() - start > limit:
                timed_out = True
                piece_bounds.append(piece_lb)
                continue
            if lp is not None and lp.status == Status.INFEASIBLE:
                piece_bounds.append(np.inf)
                continue
            if lp is not None:  # else (no LP): the piece's MILP without its own fixing
                piece_lb = max(piece_lb, float(lp.objective or 0.0))
                log["lp_bound"] = piece_lb
                if piece_lb >= ub - tol:
                    piece_bounds.append(piece_lb)
                    continue
                cols[keep] = np.asarray(lp.col_duals, dtype=float) <= ub - piece_lb + tol
                if mine:
                    cols |= x0 > 0.5  # type: ignore[operator]
        model = _with_sets(_columns(base, cols), tails[cols], heads[cols], sets)
        if t is not None:
            model = _with_row(model, departs[cols], t, t, "trips")
        start_x = x0[cols] if (mine and Capability.MIP_START in caps) else None  # type: ignore[index]
        if start_x is None:
            model = _with_row(model, model.objective, -np.inf, ub + tol, "cutoff")
        if AGGREGATE_COLUMNS:
            z_cols = model.num_vars
            model = _with_aggregates(model, tails[cols], heads[cols], pos[cols])
            if start_x is not None:
                start_x = np.concatenate([start_x, _aggregated_values(model, z_cols, start_x)])
        log["columns"] = int(cols.sum())
        reason = adapter.can_solve(model)
        if reason is not None:
            return finish("error", None, None, None, reason)
        res = adapter.solve(model, replace(options, time_limit_s=left(), mip_start=start_x))
        nodes += int(res.nodes or 0)
        log.update(status=res.status.value, time_s=res.solve_time_s, nodes=res.nodes)
        extra["milp_time_s"] = float(extra.get("milp_time_s", 0.0)) + res.solve_time_s  # type: ignore[arg-type]
        extra["model_size"] = {"variables": model.num_vars, "rows": model.num_rows, "nonzeros": int(model.matrix.nnz)}
        if res.status in (Status.ERROR, Status.NOT_APPLICABLE, Status.UNBOUNDED):
            return finish("error", trips, ub, best_bound, res.message)
        if res.status == Status.INFEASIBLE:
            piece_bounds.append(ub)  # nothing in this piece beats the incumbent (its arcs were kept)
            continue
        if res.x is not None:
            cand = decode(tails[cols], heads[cols], np.asarray(res.x)[: int(cols.sum())], k)
            try:
                ev = evaluate(instance, cand)
                cost = weights.cost(ev.energy_j, ev.aoi_sum_s)
                if cost < ub:
                    trips, ub = cand, cost
            except ValueError:
                pass
        if res.status == Status.OPTIMAL:
            piece_bounds.append(ub if res.objective is None else min(ub, float(res.objective)))
        else:
            piece_bounds.append(max(piece_lb, float(res.bound)) if res.bound is not None else piece_lb)
            timed_out = limit is not None and time.perf_counter() - start > limit
    extra["nodes"] = nodes
    extra["cuts"] = {"subtour_fractional": len(sets)}
    extra["lp_solves"] = counts["lp_solves"]
    if len(pieces) != 1 or pieces[0][1] is not None:
        extra["pieces"] = piece_log
    best_bound = max(best_bound, min([ub, *piece_bounds]))
    proven = ub - best_bound <= tol
    return finish("optimal" if proven else "time_limit", trips, ub, ub if proven else best_bound, "")


class PositionBcFormulation(MipDecomposition):
    """Exact at every weight: energy-end branch-and-cut, else position-rcf plus root subtour cuts and
    LP reduced-cost fixing (module docstring)."""

    info = FormulationInfo(
        "position-bc",
        "decomposition",
        "multi",
        False,
        "exact at every weight: DFJ branch-and-cut at b = 0, else position-rcf + root min-cut rows + LP fixing",
    )

    run = staticmethod(solve_position_bc)
