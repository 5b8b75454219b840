"""The restricted master LP of branch-price-and-cut, its subset-row cuts and its restricted MIP.

Master: ``min sum_w c_w x_w`` over the trips (ng-routes) found so far, with

* one set-partition row per sensor: ``sum_w a_jw x_w = 1`` (a_jw visits of j in w);
* one trip-count row ``lo <= sum_w x_w <= hi`` (branching on the number of trips);
* subset-row cuts (Jepsen et al. 2008, rank-1 with multipliers 1/2 on three rows):
  ``sum_w floor(|w & S| / 2) x_w <= 1`` for a set S of three sensors, valid for every integer
  solution (a Chvatal-Gomory rounding of the three partition rows);
* one artificial column per sensor row of cost ``big`` so that every node's LP is feasible (a node
  whose converged LP still uses them is infeasible or costs at least ``big``).

The LP is one HiGHS instance (``highspy``, a dependency of the suite), as in
:mod:`uavbench.formulations.walk_bound`: columns and cut rows are appended and each re-solve starts
from the previous basis; branching sets column upper bounds. (The adapters' stateless
``solve_lp`` rebuilds the model on each call.) The restricted MIP over the pool, a primal heuristic,
is a solver-neutral :class:`LinearModel` for the adapter the user chose.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import LinearModel


class Master:
    def __init__(self, k: int, big: float) -> None:
        import highspy

        from uavbench.formulations.solvers.base import native_stdout_to_stderr

        self.k = k
        with native_stdout_to_stderr():
            self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("threads", 1)
        ones = np.ones(k)
        empty_i = np.zeros(0, dtype=np.int32)
        self.h.addRows(k, ones, ones, 0, empty_i, empty_i, np.zeros(0))
        self.h.addRows(1, np.zeros(1), np.full(1, np.inf), 0, empty_i, empty_i, np.zeros(0))
        self.trip_row = k
        self.cuts: list[int] = []  # bitmask of each cut's three sensors (row k + 1 + index)
        self.routes: list[tuple[int, ...]] = []
        self.costs: list[float] = []
        self.seen: dict[tuple[int, ...], int] = {}
        # artificial columns (indices 0..k-1)
        for j in range(k):
            self.h.addCol(big, 0.0, np.inf, 1, np.array([j], dtype=np.int32), np.ones(1))
        self.num_artificial = k
        self.last_status = ""

    @property
    def num_columns(self) -> int:
        return len(self.routes)

    def _entries(self, route: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        rows, counts = np.unique(np.asarray(route, dtype=np.int64) - 1, return_counts=True)
        idx = [*rows.tolist(), self.trip_row]
        val = [*counts.astype(float).tolist(), 1.0]
        for r, mask in enumerate(self.cuts):
            hits = sum(1 for s in route if mask >> s & 1)
            if hits >= 2:
                idx.append(self.k + 1 + r)
                val.append(float(hits // 2))
        return np.asarray(idx, dtype=np.int32), np.asarray(val)

    def add(self, cost: float, route: Sequence[int], upper: float = np.inf) -> bool:
        key = tuple(route)
        if key in self.seen:
            return False
        idx, val = self._entries(route)
        self.h.addCol(float(cost), 0.0, upper, len(idx), idx, val)
        self.seen[key] = len(self.routes)
        self.routes.append(key)
        self.costs.append(float(cost))
        return True

    def add_cut(self, mask: int) -> None:
        cols, vals = [], []
        for c, route in enumerate(self.routes):
            hits = sum(1 for s in route if mask >> s & 1)
            if hits >= 2:
                cols.append(self.num_artificial + c)
                vals.append(float(hits // 2))
        self.h.addRow(-np.inf, 1.0, len(cols), np.asarray(cols, dtype=np.int32), np.asarray(vals))
        self.cuts.append(mask)

    def set_trip_bounds(self, lo: float, hi: float) -> None:
        self.h.changeRowBounds(self.trip_row, float(lo), float(hi))

    def set_upper_bounds(self, upper: np.ndarray) -> None:
        n = len(upper)
        if n == 0:
            return
        cols = np.arange(self.num_artificial, self.num_artificial + n, dtype=np.int32)
        self.h.changeColsBounds(n, cols, np.zeros(n), np.asarray(upper, dtype=float))

    def set_big(self, big: float) -> None:
        for j in range(self.k):
            self.h.changeColCost(j, big)

    def solve(self, time_limit_s: float | None) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
        """(value, sensor-row duals (index 0 unused), other row duals, route values) or None."""
        import highspy

        limit = np.inf if time_limit_s is None else self.h.getRunTime() + max(0.05, float(time_limit_s))
        self.h.setOptionValue("time_limit", float(limit))
        self.h.run()
        if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            # a numerical failure from a warm basis: once more from scratch
            self.last_status = str(self.h.getModelStatus())
            if self.h.getModelStatus() == highspy.HighsModelStatus.kTimeLimit:
                return None
            self.h.clearSolver()
            self.h.run()
            if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
                self.last_status = str(self.h.getModelStatus())
                return None
        sol = self.h.getSolution()
        duals = np.asarray(sol.row_dual, dtype=float)
        x = np.asarray(sol.col_value, dtype=float)
        u = np.concatenate([[0.0], duals[: self.k]])
        value = float(self.h.getInfo().objective_function_value)
        return value, u, duals[self.k :], x


def separate_subset_rows(
    routes: Sequence[Sequence[int]], x: np.ndarray, k: int, known: set[int], max_cuts: int, min_violation: float = 0.05
) -> list[int]:
    """The most violated three-sensor subset-row cuts at the LP point (route values x), by
    enumerating the triples over the sensors of the fractional routes."""
    support = [int(c) for c in np.nonzero((x > 1e-6) & (x < 1 - 1e-6))[0]]
    if not support:
        return []
    sensors = sorted({s for c in support for s in routes[c]})
    index = {s: r for r, s in enumerate(sensors)}
    counts = np.zeros((len(sensors), len(support)))
    for col, c in enumerate(support):
        for s in routes[c]:
            counts[index[s], col] += 1
    val = x[support]
    found: list[tuple[float, int]] = []
    m = len(sensors)
    for a in range(m):
        for b in range(a + 1, m - 1):
            hits = counts[a] + counts[b] + counts[b + 1 :]
            lhs = np.floor(hits / 2) @ val
            for off in np.nonzero(lhs > 1 + min_violation)[0]:
                mask = (1 << sensors[a]) | (1 << sensors[b]) | (1 << sensors[b + 1 + int(off)])
                if mask not in known:
                    found.append((float(lhs[off]), mask))
    found.sort(reverse=True)
    return [mask for _v, mask in found[:max_cuts]]


def restricted_mip(
    routes: Sequence[Sequence[int]], costs: Sequence[float], k: int, cuts: Sequence[int] = ()
) -> LinearModel:
    """The set-partition MIP over the given elementary routes, with the subset-row cuts ``cuts``
    (sensor bitmasks) as rows ``sum floor(|w & S| / 2) x_w <= 1``: valid for every integer
    solution, they give the MIP's LP the strength of the master's."""
    n = len(routes)
    rows, cols, vals = [], [], []
    for c, route in enumerate(routes):
        for s in route:
            rows.append(s - 1)
            cols.append(c)
            vals.append(1.0)
    kept = 0
    for mask in cuts:
        entries = [(c, sum(1 for s in route if mask >> s & 1) // 2) for c, route in enumerate(routes)]
        entries = [(c, h) for c, h in entries if h > 0]
        if not entries:
            continue
        for c, h in entries:
            rows.append(k + kept)
            cols.append(c)
            vals.append(float(h))
        kept += 1
    matrix = sp.csr_matrix((np.asarray(vals), (rows, cols)), shape=(k + kept, n))
    return LinearModel(
        name="bpc-restricted-master",
        var_names=[f"w{c}" for c in range(n)],
        lb=np.zeros(n),
        ub=np.ones(n),
        is_integer=np.ones(n, dtype=bool),
        implied_integer=np.zeros(n, dtype=bool),
        objective=np.asarray(costs, dtype=float),
        objective_constant=0.0,
        matrix=matrix,
        row_lower=np.concatenate([np.ones(k), np.full(kept, -np.inf)]),
        row_upper=np.ones(k + kept),
        row_names=[f"cover_{j}" for j in range(1, k + 1)] + [f"subset_row_{r}" for r in range(kept)],
        metadata={"formulation": "bpc", "num_sensors": k},
    )
