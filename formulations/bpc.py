"""``bpc``: branch-price-and-cut over trips for the multi-return problem.

The objective is additive over trips and trips are unlimited, so the problem is a set partition of
the sensors into trips, each priced by its position-weighted (cumulative) route cost. Steps:

1. **Incumbent**: the heuristic (:mod:`uavbench.formulations.heuristic`); its trips and pool seed
   the master.
2. **Root column generation** over ng-routes (:mod:`uavbench.formulations.bpc_pricing`: forward
   labelling by visit count, dominance proved there, completion bounds), heuristic pricing (few
   labels per node) before the exact one. When the converged LP uses cycling columns, the ng
   neighbourhoods grow by those cycles and the cycling columns are dropped (dynamic ng-routes),
   a few times.
3. **Subset-row cuts** (three sensors, multipliers 1/2; :mod:`uavbench.formulations.bpc_master`)
   separated at the root and near it, priced exactly (one parity bit per active cut in the labels).
4. **Reduced-cost fixing at the root**: a solution flying arc i -> j as the p-th arc of a trip costs
   at least ``Z + rc_q(i, j, p) - mu``, Z the converged root LP value, rc_q the least reduced cost of a
   2-cycle-free q-route through that arc at that position under the root duals (the forward and
   backward labels of :class:`~uavbench.formulations.walk_bound.QRoutePricer`; every other trip has a
   reduced cost >= 0 since the pricing found none below, and the cut duals only add penalties >= 0).
   Arcs with that bound above the incumbent leave the pricing graph for the whole tree, position by
   position, as do trips longer than any such walk.
5. **Restricted master MIP** over the pool by the chosen MILP adapter (a primal heuristic), at the
   root; then **route enumeration**: every elementary route whose reduced cost under the root duals
   is at most UB - Z, the cheapest order per visited set (capped in labels and time), and the
   set-partition MIP over them by the adapter, which proves the optimum when it finishes (a
   solution cheaper than the incumbent uses only such routes).
6. **Branching**, best bound first, if the enumeration did not finish. A node whose gap has shrunk to
   half the smallest gap an enumeration failed at is enumerated the same way under its own duals
   and arcs (a solution of its subtree cheaper than the incumbent uses only such routes); when the
   MIP over them finishes, the node is closed without branching.
   Branching itself: on the number of trips when
   fractional, else on an arc (depot arcs included; x_ij = 0: the arc leaves the graph; x_ij = 1:
   every other arc out of i and into j does), chosen by strong branching among the most fractional
   arcs (each child's restricted LP re-solved over the current columns, product score). Columns
   that break a node's decisions get upper bound 0.

Every bound is valid: a node's bound is its converged LP value less K times the pricing tolerance
(a column of reduced cost above -tol may be missing, and a solution has at most K trips); a node
stopped by the time limit keeps its parent's bound. Optimal means incumbent - bound <= max(the
options' gaps, 1e-7 relative).
"""

from __future__ import annotations

import heapq
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from uavbench.formulations.base import DirectResult, FormulationInfo, MipDecomposition
from uavbench.formulations.bpc_master import Master, restricted_mip, separate_subset_rows
from uavbench.formulations.bpc_pricing import Duals, Pricer, TripCosts, grow, ng_neighbourhoods, open_arcs
from uavbench.formulations.solvers.base import Capability
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter

#: the heuristic incumbent: share of the time limit, cap in seconds, iterations per sensor (fewer than
#: position-rcf's 20: the root bound and the restricted master MIP make up for a weaker start)
HEURISTIC_SHARE = 0.15
HEURISTIC_MAX_S = 20.0
HEURISTIC_ITERATIONS_PER_SENSOR = 5
#: relative optimality tolerance floor (LP accuracy)
REL_TOL = 1e-7
#: cut rounds at the root and at nodes of depth <= CUT_DEPTH; cuts per round; total cut cap per sensor
ROOT_CUT_ROUNDS = 12
CUT_DEPTH = 0
CUTS_PER_ROUND = 15
MAX_CUTS_PER_SENSOR = 1.5
MAX_CUTS = 60
#: ng growth rounds at the root
NG_ROUNDS = 4
#: a first, partial pricing stops after this many labels per sensor (the exact one follows if it
#: finds nothing)
LABEL_LIMIT_PER_SENSOR = 200
COLUMNS_PER_ROUND = 40
#: route enumeration at the root: label cap per sensor, share of the remaining time and cap in s
#: (measured at K = 100: 400 000 labels take about 3.4 s)
ENUM_LABELS_PER_SENSOR = 20_000
ENUM_SHARE = 0.3
ENUM_MAX_S = 120.0
#: route enumeration at a tree node: tried when the node's gap is at most this share of the
#: smallest gap an enumeration failed at; its time cap and the cap of its set-partition MIP in s
NODE_ENUM_RETRY_SHARE = 0.5
NODE_ENUM_MAX_S = 30.0
NODE_ENUM_MIP_MAX_S = 120.0
#: an enumeration of more routes than this is not handed to the set-partition MIP
ENUM_MIP_MAX_ROUTES = 60_000
#: arcs evaluated by strong branching (two restricted LPs each)
STRONG_CANDIDATES = 8
#: share of the remaining time for the restricted master MIP at the root, and its cap
RMP_SHARE = 0.1
RMP_MAX_S = 30.0


@dataclass(order=True)
class Node:
    bound: float
    order: int
    arcs: dict[tuple[int, int], bool] = field(compare=False, default_factory=dict)
    trips: tuple[int, int] = field(compare=False, default=(0, 10**9))
    depth: int = field(compare=False, default=0)


class _Stopped(Exception):
    pass


class BranchPriceCut:
    def __init__(self, instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions) -> None:
        self.instance = instance
        self.weights = weights
        self.adapter = adapter
        self.options = options
        self.k = instance.num_sensors
        self.costs = TripCosts(instance, weights)
        self.ng = ng_neighbourhoods(self.costs)
        self.pricer = Pricer(self.costs, self.ng)
        self.start = time.perf_counter()
        limit = getattr(options, "time_limit_s", None)
        self.deadline = None if limit is None else self.start + float(limit)
        self.ub = np.inf
        self.best: Trips = []
        self.fixed: list[np.ndarray] = open_arcs(self.k)
        self.master: Master | None = None
        #: the smallest gap a route enumeration failed at (a node enumerates below a share of it)
        self.enum_failed_gap = 0.0
        self.verbose = bool(getattr(options, "verbose", False))
        self.stats: dict[str, object] = {
            "pricing_time_s": 0.0,
            "pricing_rounds": 0,
            "cuts": 0,
            "cut_rounds": 0,
            "ng_grown": 0,
            "nodes": 0,
        }

    # -- helpers --------------------------------------------------------------------------------
    def left(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.perf_counter()

    def bump(self, key: str) -> None:
        """Count one more of ``key`` in the stats."""
        self.stats[key] = int(self.stats.get(key, 0)) + 1  # type: ignore[call-overload]

    def check_time(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _Stopped

    def offer(self, trips: Trips) -> None:
        ev = evaluate(self.instance, trips)
        cost = self.weights.cost(ev.energy_j, ev.aoi_sum_s)
        if cost < self.ub - 1e-12 * abs(cost):
            self.ub, self.best = cost, [list(t) for t in trips]

    def tol(self) -> float:
        mip_abs = float(getattr(self.options, "mip_abs_gap", 0.0))
        mip_rel = float(getattr(self.options, "mip_rel_gap", 0.0))
        return max(mip_abs, mip_rel * abs(self.ub), REL_TOL * abs(self.ub))

    def branch_mask(self, node: Node) -> np.ndarray:
        mask = np.ones((self.k + 1, self.k + 1), dtype=bool)
        for (i, j), on in node.arcs.items():
            if not on:
                mask[i, j] = False
                continue
            if i != 0:
                keep = mask[i, j]
                mask[i, :] = False
                mask[i, j] = keep
            if j != 0:
                keep = mask[i, j]
                mask[:, j] = False
                mask[i, j] = keep
        return mask

    def allowed(self, node: Node) -> list[np.ndarray]:
        mask = self.branch_mask(node)
        return [f & mask for f in self.fixed]

    def ng_feasible(self, route: tuple[int, ...]) -> bool:
        mem = 0
        for s in route:
            if mem >> s & 1:
                return False
            mem = (mem & self.ng[s]) | (1 << s)
        return True

    def compatible(self, route: tuple[int, ...], allowed: list[np.ndarray]) -> bool:
        if len(route) >= len(allowed):
            return False
        stops = (0, *route, 0)
        for p in range(len(stops) - 1):
            if not allowed[p][stops[p], stops[p + 1]]:
                return False
        return len(set(route)) == len(route) or self.ng_feasible(route)

    def set_node_bounds(self, node: Node, allowed: list[np.ndarray]) -> None:
        assert self.master is not None
        ub = np.array([np.inf if self.compatible(r, allowed) else 0.0 for r in self.master.routes])
        self.master.set_upper_bounds(ub)
        self.master.set_trip_bounds(node.trips[0], min(node.trips[1], self.k))

    # -- column generation ------------------------------------------------------------------------
    def column_generation(self, node: Node, allowed: list[np.ndarray]) -> tuple[float, np.ndarray, Duals]:
        """Converged LP value of the node, route values and duals (raises _Stopped on time)."""
        assert self.master is not None
        master = self.master
        eps = 1e-9 * max(abs(self.ub), 1e-9) / self.k if np.isfinite(self.ub) else 1e-12
        while True:
            self.check_time()
            solved = master.solve(self.left())
            if solved is None:
                self.check_time()
                raise RuntimeError(f"the master LP failed ({master.last_status})")
            value, u, other, x = solved
            cuts = [(m, float(other[1 + r])) for r, m in enumerate(master.cuts) if other[1 + r] < -1e-12]
            duals = Duals(u, float(other[0]), cuts)
            t0 = time.perf_counter()
            res = self.pricer.price(
                duals,
                allowed,
                -eps,
                COLUMNS_PER_ROUND,
                label_limit=LABEL_LIMIT_PER_SENSOR * self.k,
                deadline=self.deadline,
            )
            if not res.columns:
                t1 = time.perf_counter()
                res = self.pricer.price(duals, allowed, -eps, COLUMNS_PER_ROUND, deadline=self.deadline)
                self.stats["exact_pricing_time_s"] = float(self.stats.get("exact_pricing_time_s", 0.0)) + (  # type: ignore[arg-type]
                    time.perf_counter() - t1
                )
                self.stats["exact_pricing_rounds"] = int(self.stats.get("exact_pricing_rounds", 0)) + 1  # type: ignore[call-overload]
            self.stats["pricing_time_s"] = float(self.stats["pricing_time_s"]) + time.perf_counter() - t0  # type: ignore[arg-type]
            self.stats["pricing_rounds"] = int(self.stats["pricing_rounds"]) + 1  # type: ignore[call-overload]
            added = 0
            for _rc, route in res.columns:
                if master.add(self.costs.cost(route), route):
                    added += 1
            if self.verbose:
                print(
                    f"bpc: depth {node.depth} lp {value:.10g} labels {res.labels} exact {res.exact} added {added} "
                    f"cols {master.num_columns} cuts {len(master.cuts)} t {time.perf_counter() - self.start:.1f}",
                    file=sys.stderr,
                    flush=True,
                )
            if added == 0:
                if not res.exact:
                    self.check_time()
                    raise _Stopped
                art = x[: master.num_artificial]
                routes_x = x[master.num_artificial :]
                if art.max(initial=0.0) > 1e-7 and value < self.ub - self.tol():
                    raises = int(self.stats.get("big_raises", 0))  # type: ignore[call-overload]
                    master.set_big(10 * max(abs(self.ub), 1.0) * 10 ** (raises + 1))
                    self.stats["big_raises"] = int(self.stats.get("big_raises", 0)) + 1  # type: ignore[call-overload]
                    continue
                return value - self.k * eps, routes_x, duals

    def qroute_phase(self) -> None:
        """Warm start at the root: column generation over 2-cycle-free q-routes (the fast
        vectorised pricing of :mod:`uavbench.formulations.walk_bound`); its walks stay in the pool
        (those that are no ng-routes get upper bound 0 afterwards)."""
        from uavbench.formulations.walk_bound import QRoutePricer

        assert self.master is not None
        qp = QRoutePricer(self.instance, self.weights)
        for _ in range(10 * self.k):
            self.check_time()
            solved = self.master.solve(self.left())
            if solved is None:
                return
            value, u, _other, _x = solved
            _best, walks = qp.price(u[1:], columns_per_length=2)
            added = sum(self.master.add(self.costs.cost(w), w) for rc, w in walks if rc < -1e-9 * abs(value))
            self.stats["qroute_rounds"] = int(self.stats.get("qroute_rounds", 0)) + 1  # type: ignore[call-overload]
            if not added:
                return

    def solve_node(self, node: Node, root: bool, cut_rounds: int | None = None) -> tuple[float, np.ndarray, Duals]:
        """The node's converged LP (value less K times the pricing tolerance), route values and
        duals; ``cut_rounds`` overrides the subset-row rounds (default: ROOT_CUT_ROUNDS at the
        root, 3 below)."""
        assert self.master is not None
        allowed = self.allowed(node)
        if root:
            t0 = time.perf_counter()
            self.qroute_phase()
            self.stats["qroute_time_s"] = time.perf_counter() - t0
        self.set_node_bounds(node, allowed)
        value, x, duals = self.column_generation(node, allowed)
        if root:
            self.stats["root_bound"] = value
            for _ in range(NG_ROUNDS):
                cyc = [
                    self.master.routes[c]
                    for c in np.nonzero(x > 1e-7)[0]
                    if len(set(self.master.routes[c])) < len(self.master.routes[c])
                ]
                if not cyc or not grow(self.ng, cyc):
                    break
                self.stats["ng_grown"] = int(self.stats["ng_grown"]) + 1  # type: ignore[call-overload]
                self.set_node_bounds(node, allowed)
                value, x, duals = self.column_generation(node, allowed)
                self.stats["root_bound"] = max(value, float(self.stats["root_bound"]))  # type: ignore[arg-type]
        if node.depth <= CUT_DEPTH:
            rounds = (ROOT_CUT_ROUNDS if root else 3) if cut_rounds is None else cut_rounds
            for _ in range(rounds):
                if value >= self.ub - self.tol():
                    break
                cap = min(MAX_CUTS, int(MAX_CUTS_PER_SENSOR * self.k)) - len(self.master.cuts)
                if cap <= 0:
                    break
                known = set(self.master.cuts)
                new = separate_subset_rows(self.master.routes, x, self.k, known, min(cap, CUTS_PER_ROUND))
                if not new:
                    break
                for mask in new:
                    self.master.add_cut(mask)
                self.stats["cuts"] = len(self.master.cuts)
                self.stats["cut_rounds"] = int(self.stats["cut_rounds"]) + 1  # type: ignore[call-overload]
                before = value
                value, x, duals = self.column_generation(node, allowed)
                if root:
                    self.stats["root_bound"] = max(value, float(self.stats["root_bound"]))  # type: ignore[arg-type]
                if value - before < 1e-3 * max(self.ub - before, 1e-12):
                    break
        return value, x, duals

    # -- root extras ----------------------------------------------------------------------------------
    def fix_arcs(self, value: float, duals: Duals) -> None:
        from uavbench.formulations.position_rcf import surviving_arcs

        gap = self.ub - value + duals.mu + self.tol()
        tails, heads, pos, last = surviving_arcs(self.instance, self.weights, duals.u[1:], gap)
        last = max(1, min(int(last), self.k))
        fixed = [np.zeros((self.k + 1, self.k + 1), dtype=bool) for _ in range(last + 1)]
        for i, j, p in zip(tails.tolist(), heads.tolist(), pos.tolist(), strict=True):
            if p <= last:
                fixed[p][i, j] = True
        self.fixed = fixed
        self.stats["fixed_arcs_left"] = int(len(tails))
        self.stats["longest_trip_left"] = last

    def restricted_master_mip(self) -> None:
        from dataclasses import replace

        assert self.master is not None
        pool = [(r, c) for r, c in zip(self.master.routes, self.master.costs, strict=True) if len(set(r)) == len(r)]
        if not pool:
            return
        model = restricted_mip([r for r, _ in pool], [c for _, c in pool], self.k)
        remaining = self.left()
        budget = RMP_MAX_S if remaining is None else min(RMP_MAX_S, RMP_SHARE * remaining)
        if budget <= 0.1 or getattr(self.adapter, "can_solve", None) is None:
            return
        if self.adapter.can_solve(model) is not None:
            return
        opts = replace(self.options, time_limit_s=budget, mip_start=None, verbose=False)
        res = self.adapter.solve(model, opts)
        if res.x is not None:
            chosen = [list(pool[c][0]) for c in np.nonzero(np.asarray(res.x) > 0.5)[0]]
            try:
                self.offer(chosen)
            except ValueError:
                pass

    def enumerate_and_solve(self, value: float, duals: Duals, allowed: list[np.ndarray] | None = None) -> bool:
        """Route enumeration at the root (``allowed`` None: the fixed arcs) or at a node (its arcs
        and duals): every elementary route whose reduced cost under the duals is at most UB - Z is
        listed, the cheapest order per visited set (a solution of the node's subtree cheaper than
        the incumbent uses no other route: its cost is at least Z plus its trips' reduced costs,
        each >= 0), then the set-partition MIP over them by the adapter (every solution of which
        is feasible). True if that MIP finished: the node's subtree holds nothing better."""
        from dataclasses import replace

        assert self.master is not None
        at_node = allowed is not None
        gap = self.ub - value + self.tol()
        remaining = self.left()
        cap_s = NODE_ENUM_MAX_S if at_node else ENUM_MAX_S
        budget = cap_s if remaining is None else min(cap_s, ENUM_SHARE * remaining)
        t0 = time.perf_counter()
        res = self.pricer.price(
            duals,
            self.fixed if allowed is None else allowed,
            threshold=gap,
            max_columns=10**9,
            label_limit=ENUM_LABELS_PER_SENSOR * self.k,
            deadline=t0 + budget,
            enumerate_sets=True,
        )
        key = "node_enumeration" if at_node else "enumeration"
        self.stats[f"{key}_time_s"] = float(self.stats.get(f"{key}_time_s", 0.0)) + time.perf_counter() - t0  # type: ignore[arg-type]
        self.stats[f"{key}_labels"] = res.labels
        if at_node:
            self.bump("node_enumerations")
        if not res.exact:
            self.stats[key] = "stopped (label or time cap)"
            return False
        routes = {frozenset(r): (self.costs.cost(r), tuple(r)) for _rc, r in res.columns}
        for trip in self.best:
            c = self.costs.cost(trip)
            if frozenset(trip) not in routes or routes[frozenset(trip)][0] > c:
                routes[frozenset(trip)] = (c, tuple(trip))
        pool = list(routes.values())
        self.stats["node_enumerated_routes" if at_node else "enumerated_routes"] = len(pool)
        if len(pool) > ENUM_MIP_MAX_ROUTES:
            # measured: a set partition over hundreds of thousands of routes can outlast its time
            # limit; the tree (and node enumeration at smaller gaps) goes on instead
            self.stats[key] = f"too many routes for the MIP ({len(pool)})"
            return False
        model = restricted_mip([r for _c, r in pool], [c for c, _r in pool], self.k, self.master.cuts)
        if self.adapter.can_solve(model) is not None:
            return False
        left = self.left()
        mip_s = None if left is None else 0.5 * left
        if at_node:
            mip_s = NODE_ENUM_MIP_MAX_S if mip_s is None else min(mip_s, NODE_ENUM_MIP_MAX_S)
        # the incumbent's visited sets (each in the pool, in its cheapest order) as the MIP start
        incumbent = {frozenset(t) for t in self.best}
        start = np.array([1.0 if frozenset(r) in incumbent else 0.0 for _c, r in pool])
        caps: frozenset[Capability] = getattr(self.adapter, "capabilities", frozenset())
        usable = Capability.MIP_START in caps and len(incumbent) == int(start.sum())
        opts = replace(self.options, time_limit_s=mip_s, mip_start=start if usable else None, verbose=False)
        sol = self.adapter.solve(model, opts)
        status = getattr(sol.status, "value", str(sol.status))
        self.stats[key] = f"MIP {status}"
        if self.verbose:
            print(
                f"bpc: {key} of {len(pool)} routes ({res.labels} labels): MIP {status} "
                f"t {time.perf_counter() - self.start:.1f}",
                file=sys.stderr,
                flush=True,
            )
        if sol.x is not None:
            self.offer([list(pool[c][1]) for c in np.nonzero(np.asarray(sol.x) > 0.5)[0]])
        return status in ("optimal", "infeasible")

    # -- the tree ---------------------------------------------------------------------------------------
    def branch(self, node: Node, x: np.ndarray, order: int) -> list[Node] | None:
        assert self.master is not None
        support = np.nonzero(x > 1e-9)[0]
        trips = float(x[support].sum())
        if abs(trips - round(trips)) > 1e-6:
            lo, hi = node.trips
            return [
                Node(0.0, order, dict(node.arcs), (lo, int(np.floor(trips))), node.depth + 1),
                Node(0.0, order + 1, dict(node.arcs), (int(np.ceil(trips)), hi), node.depth + 1),
            ]
        flow: dict[tuple[int, int], float] = {}
        for c in support:
            stops = (0, *self.master.routes[c], 0)
            for a, b in zip(stops[:-1], stops[1:], strict=True):
                flow[a, b] = flow.get((a, b), 0.0) + float(x[c])
        frac = sorted((abs(v - 0.5), arc) for arc, v in flow.items() if 1e-6 < v < 1 - 1e-6)
        if not frac:
            return None
        arc = self.strong_branching(node, [a for _d, a in frac[:STRONG_CANDIDATES]])
        children = []
        for on, off in ((False, 0), (True, 1)):
            arcs = dict(node.arcs)
            arcs[arc] = on
            children.append(Node(0.0, order + off, arcs, node.trips, node.depth + 1))
        return children

    def strong_branching(self, node: Node, candidates: list[tuple[int, int]]) -> tuple[int, int]:
        """The candidate arc whose two children raise the restricted master's LP value most
        (product rule), each child's LP re-solved over the current columns without pricing: a
        score only, never a bound."""
        assert self.master is not None
        if len(candidates) == 1 or self.left() is not None and self.left() < 1.0:  # type: ignore[operator]
            return candidates[0]
        allowed = self.allowed(node)
        base_ub = np.array([np.inf if self.compatible(r, allowed) else 0.0 for r in self.master.routes])
        solved = self.master.solve(self.left())
        if solved is None:
            return candidates[0]
        base = solved[0]
        arcs_of = [set(zip((0, *r), (*r, 0), strict=True)) for r in self.master.routes]
        best, best_score = candidates[0], -np.inf
        for i, j in candidates:
            left = self.left()
            if left is not None and left < 1.0:
                break
            gains = []
            for on in (False, True):
                if on:
                    bad = [
                        c
                        for c, arcs in enumerate(arcs_of)
                        if any((a == i and i != 0 and b != j) or (b == j and j != 0 and a != i) for a, b in arcs)
                    ]
                else:
                    bad = [c for c, arcs in enumerate(arcs_of) if (i, j) in arcs]
                ub = base_ub.copy()
                ub[bad] = 0.0
                self.master.set_upper_bounds(ub)
                res = self.master.solve(self.left())
                value = np.inf if res is None else res[0]
                gains.append(max(value - base, 1e-9 * abs(base)))
            score = gains[0] * gains[1]
            if score > best_score:
                best, best_score = (i, j), score
        self.master.set_upper_bounds(base_ub)
        self.stats["strong_branching_lps"] = int(self.stats.get("strong_branching_lps", 0)) + 2 * len(candidates)  # type: ignore[call-overload]
        return best

    def integral(self, x: np.ndarray) -> Trips | None:
        assert self.master is not None
        support = np.nonzero(x > 1e-6)[0]
        if np.any(np.abs(x[support] - 1) > 1e-6):
            return None
        trips = [list(self.master.routes[c]) for c in support]
        seen = [s for t in trips for s in t]
        if sorted(seen) != list(range(1, self.k + 1)):
            return None
        return trips

    def run(self, incumbent_pool: list[list[int]], trips: tuple[int, int] = (0, 10**9)) -> DirectResult:
        """The whole tree; ``trips`` bounds the number of trips at the root (a range another route
        proved every better solution to lie in)."""
        master = Master(self.k, 10 * max(abs(self.ub), 1.0))
        master.h.setOptionValue("threads", int(getattr(self.options, "threads", 1) or 1))
        self.master = master
        for j in range(1, self.k + 1):
            master.add(self.costs.cost([j]), [j])
        for route in incumbent_pool:
            master.add(self.costs.cost(route), route)
        root = Node(-np.inf, 0, trips=trips)
        heap: list[Node] = []
        bound = -np.inf
        root_done = False
        order = 1
        status = "time_limit"
        try:
            value, x, duals = self.solve_node(root, root=True)
            self.stats["nodes"] = 1
            bound = value
            self.stats["root_bound"] = value
            self.stats["root_time_s"] = time.perf_counter() - self.start
            root_done = True
            sol = self.integral(x)
            if sol is not None:
                self.offer(sol)
            if value < self.ub - self.tol():
                self.fix_arcs(value, duals)
                self.restricted_master_mip()
                if self.ub - value > self.tol():
                    if self.enumerate_and_solve(value, duals):
                        sol = []  # proved by the enumeration: no tree
                    else:
                        self.enum_failed_gap = self.ub - value
                if sol is None:
                    for child in self.branch(root, x, order) or []:
                        child.bound = value
                        heapq.heappush(heap, child)
                    order += 2
            while heap:
                node = heapq.heappop(heap)
                bound = node.bound
                if node.bound >= self.ub - self.tol():
                    heap.clear()
                    break
                try:
                    value, x, duals = self.solve_node(node, root=False)
                except _Stopped:
                    heapq.heappush(heap, node)
                    raise
                self.stats["nodes"] = int(self.stats["nodes"]) + 1  # type: ignore[call-overload]
                if value >= self.ub - self.tol():
                    continue
                sol = self.integral(x)
                if sol is not None:
                    self.offer(sol)
                    continue
                if self.ub - value <= NODE_ENUM_RETRY_SHARE * self.enum_failed_gap:
                    if self.enumerate_and_solve(value, duals, self.allowed(node)):
                        self.bump("nodes_closed_by_enumeration")
                        continue
                    self.enum_failed_gap = self.ub - value
                children = self.branch(node, x, order)
                order += 2
                if children is None:
                    raise RuntimeError("fractional LP with integral arc flows")
                for child in children:
                    child.bound = value
                    heapq.heappush(heap, child)
            status = "optimal"
        except _Stopped:
            status = "time_limit"
        except RuntimeError as exc:  # the LP failed: keep the incumbent and the open bounds
            status = "feasible"
            self.stats["failure"] = str(exc)
        if status == "optimal":
            bound = self.ub
        elif heap:
            bound = min(n.bound for n in heap)
        elif not root_done:
            bound = float(self.stats.get("root_bound", -np.inf))  # type: ignore[arg-type]
        final_bound = min(bound, self.ub) if np.isfinite(bound) else None
        if final_bound is not None and self.ub - final_bound <= self.tol():
            status = "optimal"
        self.stats["columns"] = master.num_columns
        self.stats["open_nodes"] = len(heap)
        elapsed = time.perf_counter() - self.start
        return DirectResult(
            status, self.best, self.ub, final_bound, elapsed, str(self.stats.get("failure", "")), dict(self.stats)
        )


def solve_bpc(
    instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions, seed: int = 0
) -> DirectResult:
    from uavbench.formulations.heuristic import default_iterations, solve_heuristic

    start = time.perf_counter()
    k = instance.num_sensors
    limit = getattr(options, "time_limit_s", None)
    heuristic_s = HEURISTIC_MAX_S if limit is None else min(HEURISTIC_MAX_S, HEURISTIC_SHARE * float(limit))
    trips, cost, stats = solve_heuristic(
        instance,
        weights,
        deadline=start + heuristic_s,
        seed=seed,
        iterations=min(default_iterations(k), HEURISTIC_ITERATIONS_PER_SENSOR * k),
    )
    bpc = BranchPriceCut(instance, weights, adapter, options)
    bpc.start = start
    bpc.deadline = None if limit is None else start + float(limit)
    bpc.offer(trips)
    bpc.stats["heuristic_cost"] = bpc.ub
    bpc.stats["heuristic_time_s"] = time.perf_counter() - start
    pool = [list(t) for t in sorted(stats.pool)] + [list(t) for t in trips]
    result = bpc.run(pool)
    result.solve_time_s = time.perf_counter() - start
    return result


class BpcFormulation(MipDecomposition):
    """Exact: branch-price-and-cut over trips (module docstring)."""

    info = FormulationInfo(
        "bpc",
        "decomposition",
        "multi",
        False,
        "branch-price-and-cut over trips: ng-route pricing, subset-row cuts, arc branching",
    )

    run = staticmethod(solve_bpc)
