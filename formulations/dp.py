"""Exact dynamic programming: Held-Karp over (visited set, last sensor), then a set partition.

A trip's cost depends on the order of its sensors only through the arcs, each weighted by its
position (the arc leaving the k-th sensor of a trip carries k times its time in the AoI sum). Built
forwards, the position of the sensor being left is the size of the set visited so far, so Held-Karp
applies unchanged: ``best[S, l] = min_j best[S - l, j] + a E_jl + b |S - l| T_jl``. Closing each set
at the depot gives the best single trip over every subset; the multi-return optimum is then the best
partition of all sensors into trips, ``opt[S] = min_{T in S, T holds S's lowest sensor} trip[T] +
opt[S - T]`` (O(3^K)). Costs are compared lexicographically when a secondary objective is given
(ties within 1e-9 relative), which yields the exact lexicographic extremes of the front.

Liu et al. solved their single-tour baseline by dynamic programming too; here it is also the exact
reference that every MILP route is checked against on small instances.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from uavbench.formulations.base import (
    ENERGY_ONLY,
    DirectFormulation,
    DirectResult,
    FormulationError,
    FormulationInfo,
)
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

#: Largest K each mode accepts by default (memory ~ 2^K K floats; partition time ~ 3^K / 2).
MAX_SENSORS = {"single": 18, "multi": 16}
TIE_RTOL = 1e-9


class DPTimeLimit(Exception):
    pass


@dataclass(frozen=True)
class LexCost:
    primary: float
    secondary: float


def _lex_argmin(p: np.ndarray, s: np.ndarray | None, axis: int) -> np.ndarray:
    """Index of the lexicographic minimum of (p, s) along an axis (ties in p within TIE_RTOL)."""
    if s is None:
        return np.argmin(p, axis=axis)
    pmin = p.min(axis=axis, keepdims=True)
    tied = p <= pmin + TIE_RTOL * np.maximum(1.0, np.abs(pmin))
    return np.argmin(np.where(tied, s, np.inf), axis=axis)


def _take(a: np.ndarray, idx: np.ndarray, axis: int) -> np.ndarray:
    return np.take_along_axis(a, np.expand_dims(idx, axis), axis=axis).squeeze(axis)


class _Solver:
    def __init__(self, instance: Instance, primary: Weights, secondary: Weights | None, deadline: float | None) -> None:
        self.k = instance.num_sensors
        self.deadline = deadline
        e, t = instance.energy_j, instance.time_s
        # position-indexed arc costs between sensors, from sensor j (0-based) to sensor l:
        # cost[pos][j, l] = a E + b * pos * T, pos = number of sensors visited including j
        self.weights = [primary] + ([secondary] if secondary is not None else [])
        self.e_ss, self.t_ss = e[1:, 1:], t[1:, 1:]
        self.e_out, self.e_back, self.t_back = e[0, 1:], e[1:, 0], t[1:, 0]

    def _check_time(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise DPTimeLimit

    def trips_for_all_subsets(self) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
        """Best trip cost over every non-empty subset (per objective level), its last sensor table."""
        k = self.k
        n_masks = 1 << k
        levels = len(self.weights)
        best = [np.full((n_masks, k), np.inf) for _ in range(levels)]
        parent = np.full((n_masks, k), -1, dtype=np.int8 if k < 127 else np.int16)
        for lvl, w in enumerate(self.weights):
            best[lvl][1 << np.arange(k), np.arange(k)] = w.energy * self.e_out
        arc_cost = [[w.energy * self.e_ss + w.aoi_sum * pos * self.t_ss for pos in range(k + 1)] for w in self.weights]
        popcount = np.array([bin(m).count("1") for m in range(n_masks)], dtype=np.int64)
        bits = 1 << np.arange(k)
        for mask in range(1, n_masks):
            if mask & 0xFFF == 0:
                self._check_time()
            pos = int(popcount[mask])
            if pos == k:
                continue
            outside = np.nonzero((mask & bits) == 0)[0]
            cand_p = best[0][mask][:, None] + arc_cost[0][pos][:, outside]
            cand_s = best[1][mask][:, None] + arc_cost[1][pos][:, outside] if levels > 1 else None
            j = _lex_argmin(cand_p, cand_s, axis=0)
            targets = mask | bits[outside]
            best[0][targets, outside] = _take(cand_p, j, 0)
            if cand_s is not None:
                best[1][targets, outside] = _take(cand_s, j, 0)
            parent[targets, outside] = j
        close = [
            best[lvl] + (w.energy * self.e_back)[None, :] + w.aoi_sum * popcount[:, None] * self.t_back[None, :]
            for lvl, w in enumerate(self.weights)
        ]
        last = _lex_argmin(close[0], close[1] if levels > 1 else None, axis=1)
        trip_cost = [_take(c, last, 1) for c in close]
        return trip_cost, last, parent

    @staticmethod
    def order(mask: int, last_sensor: int, parent: np.ndarray) -> list[int]:
        """Sensor ids (1-based) of the best trip over ``mask`` ending at ``last_sensor`` (0-based)."""
        seq = []
        node = last_sensor
        while mask:
            seq.append(node + 1)
            prev = int(parent[mask, node])
            mask ^= 1 << node
            node = prev
        return seq[::-1]

    def best_partition(self, trip_cost: list[np.ndarray]) -> np.ndarray:
        """choice[S] = the trip (a submask of S holding its lowest sensor) that starts S's best split."""
        k = self.k
        n_masks = 1 << k
        levels = len(trip_cost)
        opt = [np.full(n_masks, np.inf) for _ in range(levels)]
        for lvl in range(levels):
            opt[lvl][0] = 0.0
        choice = np.zeros(n_masks, dtype=np.int64)
        sub_tables = [((np.arange(1 << r)[:, None] >> np.arange(r)) & 1) for r in range(k + 1)]
        for mask in range(1, n_masks):
            if mask & 0x3FF == 0:
                self._check_time()
            low = mask & -mask
            rest = mask ^ low
            positions = [b for b in range(k) if rest >> b & 1]
            subs = (
                sub_tables[len(positions)] @ (1 << np.array(positions, dtype=np.int64))
                if positions
                else np.zeros(1, dtype=np.int64)
            )
            trips = low | subs
            others = mask ^ trips
            p = trip_cost[0][trips] + opt[0][others]
            s = trip_cost[1][trips] + opt[1][others] if levels > 1 else None
            i = int(_lex_argmin(p, s, axis=0))
            choice[mask] = trips[i]
            opt[0][mask] = p[i]
            if s is not None:
                opt[1][mask] = s[i]
        return choice


def solve_dp(
    instance: Instance,
    primary: Weights,
    secondary: Weights | None = None,
    mode: str = "multi",
    time_limit_s: float | None = None,
    max_sensors: int | None = None,
) -> Trips:
    """Exact (lexicographic) optimum over multi-return solutions or over single tours.

    Raises :class:`FormulationError` above the size limit and :class:`DPTimeLimit` on time out.
    """
    k = instance.num_sensors
    limit = max_sensors if max_sensors is not None else MAX_SENSORS[mode]
    if k > limit:
        raise FormulationError(
            f"dynamic programming in {mode} mode is limited to K <= {limit} (memory ~2^K*K, time ~"
            f"{'3^K' if mode == 'multi' else '2^K*K^2'}); this instance has K = {k}"
        )
    deadline = None if time_limit_s is None else time.perf_counter() + time_limit_s
    dp = _Solver(instance, primary, secondary, deadline)
    trip_cost, last, parent = dp.trips_for_all_subsets()
    full = (1 << k) - 1
    if mode == "single":
        return [dp.order(full, int(last[full]), parent)]
    choice = dp.best_partition(trip_cost)
    trips: Trips = []
    mask = full
    while mask:
        t = int(choice[mask])
        trips.append(dp.order(t, int(last[t]), parent))
        mask ^= t
    return trips


class _DPFormulation(DirectFormulation):
    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        from uavbench.instances.evaluation import evaluate

        start = time.perf_counter()
        if self.info.energy_only:
            primary, secondary = ENERGY_ONLY, Weights(0.0, 1.0)
        else:
            primary, secondary = Weights(weights.energy, weights.aoi_sum), None
        try:
            trips = solve_dp(instance, primary, secondary, self.info.mode, time_limit_s)
        except DPTimeLimit:
            return DirectResult("time_limit", None, None, None, time.perf_counter() - start, "time limit reached")
        ev = evaluate(instance, trips)
        cost = primary.cost(ev.energy_j, ev.aoi_sum_s)
        return DirectResult("optimal", trips, cost, cost, time.perf_counter() - start)


class DPFormulation(_DPFormulation):
    info = FormulationInfo("dp", "direct", "multi", False, "exact dynamic program, multi-return mode")


class DPHamiltonianFormulation(_DPFormulation):
    info = FormulationInfo("dp-hamiltonian", "direct", "single", False, "exact dynamic program, best single tour")


class DPTspFormulation(_DPFormulation):
    info = FormulationInfo(
        "dp-tsp", "direct", "single", True, "exact dynamic program, minimum-energy tour (AoI breaks ties)"
    )
