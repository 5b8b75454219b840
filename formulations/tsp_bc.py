"""Exact minimum-energy tours by branch-and-cut on subtour-elimination (DFJ) rows, solver-neutral.

The model is the classic one of Dantzig, Fulkerson & Johnson (1954): edge variables with degree 2
when the tour costs are symmetric up to node potentials (the hover energy; see
:mod:`uavbench.formulations.tour_cuts`), arc variables with in- and out-degree 1 otherwise. The
subtour rows are generated, never enumerated, and everything goes through the adapter's public
calls, so it runs on any MILP adapter:

1. **Incumbent.** The heuristic's trips at weights (1, 0), chained into a tour, or a nearest
   neighbour tour, improved by 2-opt on the tour costs (symmetric case).
2. **Root.** LP over a sparse candidate set (each node's nearest neighbours plus the incumbent),
   separating violated DFJ rows on the fractional point by minimum cuts (maximum flow from the
   depot), and pricing in edges of negative reduced cost from the LP duals (adapters with
   ``LP_DUALS``; others solve the root over all edges). At the end the LP value is the subtour
   (Held-Karp) bound over all edges.
3. **Reduced-cost fixing.** With the LP duals, an edge whose reduced cost exceeds UB - LB is in no
   tour better than the incumbent and is dropped; one whose negative reduced cost does is fixed to 1.
4. **MIP.** The integer model with the rows found so far, started from the incumbent. Adapters with
   a lazy-constraint callback (SCIP, Gurobi) reject subtours in the callback; others (HiGHS, CBC,
   CP-SAT: HiGHS' lazy callback never fires) re-solve in a loop, adding the components of each
   integral answer as rows, until the answer is one tour. Every MIP's dual bound is a valid bound
   (its model is a relaxation of the TSP).

:func:`solve_tour` returns the tour (sensor order from the depot) and the certificate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import Cut, LinearModel
from uavbench.formulations.tour_cuts import (
    CUT_TOL,
    TourProblem,
    component_sets,
    crossing,
    violated_blossoms,
    violated_subtours,
)

if TYPE_CHECKING:
    from uavbench.formulations.solvers.base import LPResult, SolveOptions, SolverAdapter

#: nearest neighbours per node in the starting candidate set
NEIGHBOURS = 10
#: at most this many priced-in edges per LP round (per node)
PRICE_PER_NODE = 3
#: root LP rounds at most
MAX_LP_ROUNDS = 200
#: edges per node of the first, sparse MIP (its tour is the upper bound of the fixing)
SPARSE_PER_NODE = 3
#: separate 2-matching (blossom) rows at the root of the edge formulation
BLOSSOMS = True
#: MIP re-solves at most (integral separation loop)
MAX_MIP_ROUNDS = 100
#: between two MIP rounds, LP cut rounds over the active edges at most (0: none): the subtours of
#: an integral answer make new fractional DFJ and blossom rows violated, and a MIP that starts
#: from them needs fewer rounds and nodes (each round restarts the solver's tree)
TIGHTEN_ROUNDS = 20


class TourTimeLimit(Exception):
    pass


#: what :meth:`TourBranchAndCut.root` returns when the LP (with extra rows) has no solution
INFEASIBLE = -np.inf


@dataclass
class TourResult:
    status: str  # "optimal" or "time_limit"
    order: list[int]  # sensors in tour order from the depot (the arcs' orientation if directed)
    cost: float  # tour cost in the problem's (shifted) costs
    bound: float | None
    stats: dict[str, Any] = field(default_factory=dict)


def two_opt(cost: np.ndarray, order: list[int], max_moves: int = 5000) -> list[int]:
    """Best-improvement 2-opt on a symmetric matrix over the closed tour 0, order..., 0."""
    tour = np.array([0, *order], dtype=np.int64)
    m = len(tour)
    if m < 4:
        return list(order)
    for _ in range(max_moves):
        nxt = np.roll(tour, -1)
        d_cur = cost[tour, nxt]
        delta = cost[tour[:, None], tour[None, :]] + cost[nxt[:, None], nxt[None, :]] - d_cur[:, None] - d_cur[None, :]
        delta = np.triu(delta, 2)
        delta[0, m - 1] = 0.0
        i, j = np.unravel_index(int(np.argmin(delta)), delta.shape)
        if delta[i, j] >= -1e-12 * max(1.0, float(d_cur.sum())):
            break
        tour[i + 1 : j + 1] = tour[i + 1 : j + 1][::-1].copy()
    k = int(np.nonzero(tour == 0)[0][0])
    tour = np.roll(tour, -k)
    return [int(v) for v in tour[1:]]


def or_opt(cost: np.ndarray, order: list[int], max_moves: int = 5000) -> list[int]:
    """Best-improvement Or-opt (move a segment of 1-3 nodes, either way round) on a symmetric matrix."""
    tour = [0, *order]
    for _ in range(max_moves):
        m = len(tour)
        if m < 5:
            break
        t = np.array(tour)
        best: tuple[float, tuple[int, int, int, bool] | None] = (
            -1e-12 * max(1.0, float(cost[t, np.roll(t, -1)].sum())),
            None,
        )
        for length in (1, 2, 3):
            for i in range(1, m - length + 1):
                seg = t[i : i + length]
                prev, nxt = t[i - 1], t[(i + length) % m]
                gain = cost[prev, seg[0]] + cost[seg[-1], nxt] - cost[prev, nxt]
                rest = np.concatenate([t[:i], t[i + length :]])
                a, b = rest, np.roll(rest, -1)
                base = cost[a, b]
                fwd = cost[a, seg[0]] + cost[seg[-1], b] - base
                bwd = cost[a, seg[-1]] + cost[seg[0], b] - base
                j = int(np.argmin(np.minimum(fwd, bwd)))
                delta = min(fwd[j], bwd[j]) - gain
                if delta < best[0]:
                    best = (float(delta), (i, length, j, bool(bwd[j] < fwd[j])))
        if best[1] is None:
            break
        i, length, j, rev = best[1]
        moved = tour[i : i + length]
        others = tour[:i] + tour[i + length :]
        others[j + 1 : j + 1] = moved[::-1] if rev else moved
        k = others.index(0)
        tour = others[k:] + others[:k]
    return tour[1:]


def improve_tour(cost: np.ndarray, order: list[int], rounds: int = 20) -> list[int]:
    """2-opt and Or-opt in turn until neither improves."""

    def length(o: list[int]) -> float:
        stops = [0, *o, 0]
        return float(cost[stops[:-1], stops[1:]].sum())

    current = list(order)
    for _ in range(rounds):
        before = length(current)
        current = or_opt(cost, two_opt(cost, current))
        if length(current) >= before - 1e-12 * max(1.0, before):
            break
    return current


def nearest_neighbour(cost: np.ndarray) -> list[int]:
    n = cost.shape[0]
    left = np.ones(n, dtype=bool)
    left[0] = False
    here, order = 0, []
    for _ in range(n - 1):
        row = np.where(left, cost[here], np.inf)
        here = int(np.argmin(row))
        order.append(here)
        left[here] = False
    return order


class TourBranchAndCut:
    """One branch-and-cut run over a :class:`TourProblem` with one adapter (module docstring)."""

    def __init__(
        self, problem: TourProblem, adapter: SolverAdapter, options: SolveOptions, deadline: float | None
    ) -> None:
        self.p = problem
        self.adapter = adapter
        self.options = options
        self.deadline = deadline
        self.directed = not problem.symmetric
        n = problem.n
        self.n = n
        if self.directed:
            tails, heads = np.nonzero(~np.eye(n, dtype=bool))
        else:
            tails, heads = np.triu_indices(n, 1)
        self.all_tails, self.all_heads = tails.astype(np.int64), heads.astype(np.int64)
        self.all_cost = problem.cost[self.all_tails, self.all_heads]
        self.active = np.zeros(len(tails), dtype=bool)
        self.fixed_one = np.zeros(len(tails), dtype=bool)
        self.dropped = np.zeros(len(tails), dtype=bool)  # proven out of every tour better than the bound
        self.root_rc: np.ndarray | None = None  # reduced costs at the root optimum (all edges)
        self.root_lb: float | None = None
        self.lp_support: np.ndarray | None = None  # the candidate edges the priced root LP used
        self.cut_sets: list[np.ndarray] = []
        self._seen: set[bytes] = set()
        self.extra_rows: list[Cut] = []  # rows over the full edge index (no-goods, cutoffs)
        self.comb_rows: list[Cut] = []  # blossom rows over the full edge index
        self.stats: dict[str, Any] = {
            "lp_rounds": 0,
            "fractional_cuts": 0,
            "integral_cuts": 0,
            "priced_edges": 0,
            "blossom_cuts": 0,
            "mip_rounds": 0,
            "nodes": 0,
            "formulation": "arc" if self.directed else "edge",
        }
        from uavbench.formulations.solvers import Capability

        caps: frozenset[Capability] = getattr(adapter, "capabilities", frozenset())
        self.has_duals = Capability.LP_DUALS in caps
        self.has_lp = Capability.CONTINUOUS in caps
        self.has_lazy = Capability.LAZY_CONSTRAINTS in caps
        self.has_start = Capability.MIP_START in caps
        self.index = {(int(a), int(b)): c for c, (a, b) in enumerate(zip(tails, heads, strict=True))}

    # -- bookkeeping -----------------------------------------------------------------------------------

    def left(self) -> float | None:
        if self.deadline is None:
            return None
        remaining = self.deadline - time.perf_counter()
        if remaining <= 0:
            raise TourTimeLimit
        return remaining

    def edge_vector(self, order: list[int]) -> np.ndarray:
        x = np.zeros(len(self.all_tails))
        stops = [0, *order, 0]
        for a, b in zip(stops[:-1], stops[1:], strict=True):
            key = (a, b) if self.directed else (min(a, b), max(a, b))
            x[self.index[key]] = 1.0
        return x

    def add_sets(self, sets: list[np.ndarray], kind: str) -> int:
        added = 0
        for s in sets:
            side = s if not s[0] else ~s  # keep the depot outside: arcs *entering* S for the directed rows
            key = side.tobytes()
            if key in self._seen:
                continue
            self._seen.add(key)
            self.cut_sets.append(side)
            added += 1
        self.stats[kind] = int(self.stats[kind]) + added
        return added

    def add_blossoms(self, cols: np.ndarray, x: np.ndarray) -> int:
        found = violated_blossoms(self.n, self.all_tails[cols], self.all_heads[cols], x)
        for handle, teeth in found:
            cross = np.nonzero(crossing(handle[None, :], self.all_tails, self.all_heads, False)[0])[0]
            coefs = np.ones(len(cross))
            coefs[np.isin(cross, cols[teeth])] = -1.0
            self.comb_rows.append(
                Cut(tuple(cross.tolist()), tuple(coefs.tolist()), lower=1.0 - len(teeth), kind="blossom")
            )
        self.stats["blossom_cuts"] = int(self.stats["blossom_cuts"]) + len(found)
        return len(found)

    def model(self, integer: bool) -> tuple[LinearModel, np.ndarray]:
        """The model over the active edges (and its column -> edge index)."""
        cols = np.nonzero(self.active)[0]
        tails, heads = self.all_tails[cols], self.all_heads[cols]
        n, m = self.n, len(cols)
        j = np.arange(m)
        if self.directed:
            rows = np.concatenate([tails, n + heads])
            cidx = np.concatenate([j, j])
            deg_rows, rhs = 2 * n, np.ones(2 * n)
        else:
            rows = np.concatenate([tails, heads])
            cidx = np.concatenate([j, j])
            deg_rows, rhs = n, np.full(n, 2.0)
        vals = np.ones(len(rows))
        lower, upper = [float(v) for v in rhs], [float(v) for v in rhs]
        names = [f"deg_{r}" for r in range(deg_rows)]
        blocks = [sp.csr_matrix((vals, (rows, cidx)), shape=(deg_rows, m))]
        if self.cut_sets:
            cross = crossing(np.array(self.cut_sets), tails, heads, self.directed)
            blocks.append(sp.csr_matrix(cross.astype(float)))
            lower += [1.0 if self.directed else 2.0] * len(self.cut_sets)
            upper += [np.inf] * len(self.cut_sets)
            names += [f"dfj_{r}" for r in range(len(self.cut_sets))]
        position = np.full(len(self.all_tails), -1)
        position[cols] = j
        for r, row in enumerate([*self.comb_rows, *self.extra_rows]):
            idx = position[list(row.index)]
            keep = idx >= 0
            coefs = np.asarray(row.coefs)[keep]
            blocks.append(sp.csr_matrix((coefs, (np.zeros(keep.sum()), idx[keep])), shape=(1, m)))
            lower.append(row.lower)
            upper.append(row.upper)
            names.append(f"{row.kind}_{r}")
        lb = self.fixed_one[cols].astype(float)
        model = LinearModel(
            name="tsp-bc",
            var_names=[f"x_{a}_{b}" for a, b in zip(tails.tolist(), heads.tolist(), strict=True)],
            lb=lb,
            ub=np.ones(m),
            is_integer=np.full(m, integer),
            implied_integer=np.zeros(m, dtype=bool),
            objective=self.all_cost[cols],
            objective_constant=0.0,
            matrix=sp.vstack(blocks, format="csr"),
            row_lower=np.array(lower, dtype=float),
            row_upper=np.array(upper, dtype=float),
            row_names=names,
            metadata={"formulation": "tsp-bc"},
        )
        return model, cols

    # -- the root ----------------------------------------------------------------------------------------

    def seed_candidates(self, incumbent: np.ndarray) -> None:
        if not self.has_duals:
            self.active[:] = True
            return
        n = self.n
        c = self.p.cost.copy()
        np.fill_diagonal(c, np.inf)
        near = np.argsort(c, axis=1)[:, : min(NEIGHBOURS, n - 1)]
        for a in range(n):
            for b in near[a]:
                b = int(b)
                key = (a, b) if self.directed else (min(a, b), max(a, b))
                self.active[self.index[key]] = True
                if self.directed:
                    self.active[self.index[b, a]] = True
        self.active |= incumbent > 0.5

    def reduced_costs(self, lp: LPResult, cols: np.ndarray) -> np.ndarray:
        """Reduced cost of every edge (active or not) from the LP duals."""
        y = np.asarray(lp.row_duals, dtype=float)
        n = self.n
        t, h = self.all_tails, self.all_heads
        if self.directed:
            rc = self.all_cost - y[:n][t] - y[n : 2 * n][h]
            base = 2 * n
        else:
            rc = self.all_cost - y[:n][t] - y[:n][h]
            base = n
        if self.cut_sets:
            mu = y[base : base + len(self.cut_sets)]
            sets = np.array(self.cut_sets, dtype=float)
            on = sets.T @ mu  # per node: sum of the duals of the sets holding it
            pair = (sets * mu[:, None]).T @ sets  # pair[i, j]: sum over sets holding both
            if self.directed:
                rc -= on[h] - pair[t, h]
            else:
                rc -= on[t] + on[h] - 2.0 * pair[t, h]
        first = base + len(self.cut_sets)
        for r, row in enumerate([*self.comb_rows, *self.extra_rows]):
            rc[list(row.index)] -= y[first + r] * np.asarray(row.coefs)
        return rc

    def root(self, ub: float) -> float | None:
        """Cutting-plane LP with pricing; fixes edges by reduced cost; returns the root bound."""
        if not self.has_lp:
            return None
        lb = None
        for _ in range(MAX_LP_ROUNDS):
            left = self.left()
            model, cols = self.model(integer=False)
            opts = replace(self.options, time_limit_s=left, mip_start=None)
            if self.has_duals:
                lp = self.adapter.solve_lp(model, opts)
            else:
                lp = self.adapter.solve(model, opts)
            self.stats["lp_rounds"] = int(self.stats["lp_rounds"]) + 1
            if lp.x is None:
                from uavbench.formulations.solvers import Status

                if lp.status == Status.INFEASIBLE:
                    unpriced = ~self.active & ~self.dropped
                    if not unpriced.any():
                        return INFEASIBLE
                    self.active |= unpriced  # infeasible over the candidates: take every edge
                    continue
                self.left()
                return lb
            x = np.asarray(lp.x, dtype=float)
            sets = violated_subtours(self.n, self.all_tails[cols], self.all_heads[cols], x, self.directed)
            if sets and self.add_sets(sets, "fractional_cuts"):
                continue
            if not self.directed and BLOSSOMS and self.add_blossoms(cols, x):
                continue
            if not self.has_duals:
                return float(lp.objective)
            rc = self.reduced_costs(lp, cols)
            tol = CUT_TOL * max(1.0, abs(float(lp.objective)))
            negative = np.nonzero(~self.active & (rc < -tol))[0]
            if len(negative):
                take = negative[np.argsort(rc[negative])[: PRICE_PER_NODE * self.n]]
                self.active[take] = True
                self.stats["priced_edges"] = int(self.stats["priced_edges"]) + len(take)
                continue
            lb = float(lp.objective)
            self.root_rc = rc
            self.lp_support = self.active.copy()
            self.fix_by_reduced_cost(lp, cols, rc, lb, ub)
            return lb
        return lb

    def fix_by_reduced_cost(self, lp: object, cols: np.ndarray, rc: np.ndarray, lb: float, ub: float) -> None:
        self.root_lb = lb
        self.refix(ub)

    def refix(self, ub: float) -> None:
        """Drop (fix to 0) or fix to 1 the edges the root reduced costs rule out under ``ub``."""
        if self.root_rc is None or self.root_lb is None or not np.isfinite(ub):
            self.active = ~self.dropped
            return
        lb, rc = self.root_lb, self.root_rc
        slack = ub - lb + CUT_TOL * max(1.0, abs(ub))
        self.dropped |= rc > slack
        self.active = ~self.dropped  # every edge that may still be in a better tour
        self.fixed_one |= self.active & (rc < -slack)
        self.stats["edges_after_fixing"] = int(self.active.sum())
        self.stats["fixed_to_one"] = int(self.fixed_one.sum())

    def sparse_edges(self) -> np.ndarray | None:
        """The SPARSE_PER_NODE * n kept edges of least root reduced cost (None: few edges kept)."""
        if self.root_rc is None:
            return None
        kept = np.nonzero(self.active)[0]
        size = SPARSE_PER_NODE * self.n
        if len(kept) <= size:
            return None
        threshold = np.partition(self.root_rc[kept], size)[size]
        return self.active & (self.root_rc <= threshold)

    def tighten(self) -> None:
        """LP cut rounds over the active edges (no pricing, no fixing): fractional DFJ and blossom
        rows, all valid for every tour, until none is violated or TIGHTEN_ROUNDS."""
        if not self.has_lp:
            return
        for _ in range(TIGHTEN_ROUNDS):
            model, cols = self.model(integer=False)
            opts = replace(self.options, time_limit_s=self.left(), mip_start=None)
            lp = self.adapter.solve_lp(model, opts) if self.has_duals else self.adapter.solve(model, opts)
            self.stats["tighten_lps"] = int(self.stats.get("tighten_lps", 0)) + 1
            if lp.x is None:
                return
            x = np.asarray(lp.x, dtype=float)
            sets = violated_subtours(self.n, self.all_tails[cols], self.all_heads[cols], x, self.directed)
            if sets and self.add_sets(sets, "fractional_cuts"):
                continue
            if not self.directed and BLOSSOMS and self.add_blossoms(cols, x):
                continue
            return

    # -- the MIP ---------------------------------------------------------------------------------------

    def order_from(self, x_full: np.ndarray) -> list[int] | None:
        """The sensor order of an integral point that is one tour, else None."""
        chosen = np.nonzero(x_full > 0.5)[0]
        succ: dict[int, list[int]] = {}
        for c in chosen:
            a, b = int(self.all_tails[c]), int(self.all_heads[c])
            succ.setdefault(a, []).append(b)
            if not self.directed:
                succ.setdefault(b, []).append(a)
        order, prev, node = [], -1, 0
        for _ in range(self.n):
            nxt = [v for v in succ.get(node, []) if v != prev or self.directed]
            if not nxt:
                return None
            prev, node = node, nxt[0]
            if node == 0:
                break
            order.append(node)
        return order if len(order) == self.n - 1 and node == 0 else None

    def mip(self, incumbent: np.ndarray, ub: float) -> tuple[np.ndarray, float, float | None, bool]:
        """Integer solves until the answer is one tour; (x over all edges, cost, bound, proven)."""
        from uavbench.formulations.solvers import Status

        best_x, best_cost, bound = incumbent, ub, None
        for _ in range(MAX_MIP_ROUNDS):
            left = self.left()
            model, cols = self.model(integer=True)
            start = incumbent[cols] if self.has_start and np.all(incumbent[~self.active] < 0.5) else None
            opts = replace(self.options, time_limit_s=left, mip_start=start)
            separator = None
            if self.has_lazy:
                tails, heads = self.all_tails[cols], self.all_heads[cols]

                def separator(x: np.ndarray, tails: np.ndarray = tails, heads: np.ndarray = heads) -> list[Cut]:
                    sets = component_sets(self.n, tails, heads, np.round(x))
                    rows = []
                    for s in sets:
                        side = s if not s[0] else ~s
                        idx = np.nonzero(crossing(side[None, :], tails, heads, self.directed)[0])[0]
                        rows.append(
                            Cut(tuple(int(i) for i in idx), (1.0,) * len(idx), lower=1.0 if self.directed else 2.0)
                        )
                    self.stats["integral_cuts"] = int(self.stats["integral_cuts"]) + len(rows)
                    return rows

            res = self.adapter.solve(model, opts, separator)
            self.stats["mip_rounds"] = int(self.stats["mip_rounds"]) + 1
            self.stats["mip_time_s"] = float(self.stats.get("mip_time_s", 0.0)) + res.solve_time_s
            self.stats.setdefault("mip_log", []).append(
                (model.num_vars, model.num_rows, round(res.solve_time_s, 3), res.nodes, res.status.value)
            )
            self.stats["nodes"] = int(self.stats["nodes"]) + int(res.nodes or 0)
            if res.bound is not None:
                bound = float(res.bound) if bound is None else max(bound, float(res.bound))
            if res.status == Status.INFEASIBLE:
                # no tour over the kept edges beats the incumbent's cutoff rows: the incumbent stands
                return best_x, best_cost, best_cost, True
            if res.x is None:
                return best_x, best_cost, bound, False
            x_full = np.zeros(len(self.all_tails))
            x_full[cols] = np.round(np.asarray(res.x, dtype=float))
            sets = component_sets(self.n, self.all_tails[cols], self.all_heads[cols], x_full[cols])
            if sets:
                self.add_sets(sets, "integral_cuts")
                if TIGHTEN_ROUNDS:
                    self.tighten()
                continue
            cost = float(self.all_cost @ x_full)
            if cost < best_cost:
                best_x, best_cost = x_full, cost
            return best_x, best_cost, bound, res.status == Status.OPTIMAL
        return best_x, best_cost, bound, False


def solve_tour(
    problem: TourProblem,
    adapter: SolverAdapter,
    options: SolveOptions,
    incumbent: list[int] | None = None,
    extra_rows: list[Cut] | None = None,
    run: TourBranchAndCut | None = None,
    cutoff: float | None = None,
) -> TourResult:
    """Minimum-cost tour of ``problem``.

    ``extra_rows`` are rows over :attr:`TourBranchAndCut.index` edges (no-goods, an objective
    cutoff); an ``incumbent`` that violates them is ignored. ``cutoff`` is a known upper bound used
    for reduced-cost fixing when there is no incumbent. ``run`` carries the rows and the candidate
    edges of an earlier run over the same problem (all stay valid). Status ``infeasible``: no tour
    satisfies ``extra_rows``."""
    start = time.perf_counter()
    limit = getattr(options, "time_limit_s", None)
    deadline = None if limit is None else start + limit
    n = problem.n
    if n <= 3 and not extra_rows:  # one tour (K = 1) or one tour and its reverse (K = 2)
        orders = [[1]] if n == 2 else [[1, 2], [2, 1]]
        best = min(orders, key=problem.tour_cost)
        cost = problem.tour_cost(best)
        return TourResult("optimal", best, cost, cost, {"nodes": 0})
    bc = run or TourBranchAndCut(problem, adapter, options, deadline)
    bc.deadline = deadline
    bc.options = options
    bc.extra_rows = list(extra_rows or [])
    x_inc = np.zeros(len(bc.all_tails))
    ub = np.inf
    if incumbent is not None:
        start_order = improve_tour(problem.cost, incumbent) if problem.symmetric else list(incumbent)
        x = bc.edge_vector(start_order)
        if not any(r.violation(x) > 1e-9 for r in bc.extra_rows):
            x_inc, ub = x, problem.tour_cost(start_order)
    fix_ub = ub if cutoff is None else min(ub, cutoff)
    try:
        if not bc.active.any():
            bc.seed_candidates(x_inc)
        bc.active |= x_inc > 0.5
        root = bc.root(fix_ub)
        if root == INFEASIBLE:
            return TourResult("infeasible", [], np.inf, None, bc.stats)
        bc.stats["root_bound"] = root
        sparse = bc.sparse_edges()
        if sparse is not None:
            # the optimum over the edges of least reduced cost first: a strong upper bound for fixing
            every = bc.active.copy()
            bc.active &= sparse
            x_a, cost_a, _, proven_a = bc.mip(x_inc, ub)
            bc.stats["sparse_tour_cost"] = cost_a
            if cost_a < ub:
                x_inc, ub = x_a, cost_a
            bc.active = every
            bc.refix(ub)
            if not (bc.active & ~sparse).any() and proven_a:
                bc.stats["time_s"] = time.perf_counter() - start
                return TourResult("optimal", bc.order_from(x_inc) or [], ub, ub, bc.stats)
        x, cost, bound, proven = bc.mip(x_inc, ub)
    except TourTimeLimit:
        order = bc.order_from(x_inc) if ub < np.inf else None
        bound = bc.stats.get("root_bound")
        return TourResult("time_limit", order or [], ub, bound if isinstance(bound, float) else None, bc.stats)
    bc.stats["time_s"] = time.perf_counter() - start
    if root is not None:
        bound = root if bound is None else max(bound, root)
    order = bc.order_from(x) if cost < np.inf else None
    if order is None:
        return TourResult("infeasible" if proven else "time_limit", [], np.inf, bound, bc.stats)
    if proven:
        bound = cost
    elif bound is not None:
        bound = min(bound, cost)
    return TourResult("optimal" if proven else "time_limit", order, cost, bound, bc.stats)
