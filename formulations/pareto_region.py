"""The building blocks of the two-phase front (:mod:`uavbench.formulations.pareto_exact`): checked
points, the clock, the reduced position model of a region (every solution with w.z <= U, by
q-route reduced-cost fixing) and the exact extremes."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from uavbench.formulations.model import Cut, LinearModel
from uavbench.formulations.pareto_columns import objective_cap, region_answer
from uavbench.formulations.pareto_errors import ExactSolveError, ExactTimeLimit
from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter
from uavbench.instances.evaluation import SolutionError, Trips, Weights, evaluate
from uavbench.instances.instance import Instance

#: the AoI cap of the next epsilon step, relative, below the last point's AoI sum (as the epsilon method)
EPS_STEP_RTOL = 1e-6
#: the energy cap of the second lexicographic stage, relative to the first stage's optimum
LEX_CAP_RTOL = 1e-9
#: two objective values within this (relative) are one value
SAME_RTOL = 1e-9
#: extra reduced-cost slack in the fixing (relative to U), against float noise in the bound
FIX_SLACK_RTOL = 1e-7
#: heuristic iterations for an extreme's incumbent
EXTREME_HEURISTIC_ITERATIONS = 300


@dataclass
class Point:
    energy: float
    aoi_sum: float
    trips: Trips
    found_s: float = 0.0  # seconds since the start of the method


def checked_point(instance: Instance, trips: Trips, found_s: float) -> Point:
    try:
        ev = evaluate(instance, trips)
    except SolutionError as exc:
        raise ExactSolveError(f"a MILP answer is not a valid route: {exc}") from None
    return Point(ev.energy_j, ev.aoi_sum_s, ev.trips, found_s)


def same_value(a: float, b: float) -> bool:
    return abs(a - b) <= SAME_RTOL * max(abs(a), abs(b), 1.0)


class Clock:
    """Deadline and elapsed time of one front computation."""

    def __init__(self, time_limit_s: float | None) -> None:
        self.start = time.perf_counter()
        self.deadline = None if time_limit_s is None else self.start + time_limit_s

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def left(self) -> float | None:
        if self.deadline is None:
            return None
        left = self.deadline - time.perf_counter()
        if left <= 0:
            raise ExactTimeLimit
        return left


class Region:
    """Every solution with w.z <= upper, as a position MILP reduced by q-route reduced-cost fixing.

    ``minimise`` solves it exactly under extra caps on energy and AoI sum."""

    def __init__(
        self,
        instance: Instance,
        weights: Weights,
        upper: float,
        pool: Sequence[Sequence[int]],
        adapter: SolverAdapter,
        threads: int,
        clock: Clock,
    ) -> None:
        from uavbench.formulations.position_rcf import reduced_position_model
        from uavbench.formulations.walk_bound import lower_bound

        self.instance, self.weights, self.upper = instance, weights, upper
        self.adapter, self.threads, self.clock = adapter, threads, clock
        t0 = time.perf_counter()
        lb = lower_bound(instance, weights, time_limit_s=clock.left(), incumbent=[list(t) for t in pool])
        clock.left()
        if lb.value is None or lb.duals is None:
            raise ExactTimeLimit
        self.bound = float(lb.value)
        self.bound_converged = lb.converged
        self.bound_s = time.perf_counter() - t0
        gap = max(upper - self.bound, 0.0) + FIX_SLACK_RTOL * max(abs(upper), 1.0)
        self.tails, self.heads, self.pos, self.rc = surviving_arcs_rc(instance, weights, lb.duals, gap)
        self.model: LinearModel = reduced_position_model(instance, weights, self.tails, self.heads, self.pos)
        e = np.asarray(instance.energy_j, dtype=float)
        t = np.asarray(instance.time_s, dtype=float)
        self.coefs = {
            "energy": e[self.tails, self.heads],
            "aoi": self.pos * t[self.tails, self.heads],
        }
        self.coefs["weighted"] = weights.energy * self.coefs["energy"] + weights.aoi_sum * self.coefs["aoi"]
        self.index = {
            (int(i), int(j), int(p)): c
            for c, (i, j, p) in enumerate(zip(self.tails, self.heads, self.pos, strict=True))
        }
        self.solves = 0
        self.milp_s = 0.0

    @property
    def arcs(self) -> int:
        return len(self.tails)

    def vector(self, trips: Trips) -> np.ndarray | None:
        x = np.zeros(len(self.tails))
        for trip in trips:
            stops = [0, *trip, 0]
            for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True)):
                c = self.index.get((a, b, p))
                if c is None:
                    return None
                x[c] = 1.0
        return x

    def _cap(self, which: str, upper: float) -> Cut:
        return objective_cap(self.coefs[which], which, upper)

    def _decode(self, x: np.ndarray) -> Trips:
        from uavbench.formulations.position_rcf import decode

        return decode(self.tails, self.heads, x, self.instance.num_sensors)

    def minimise(self, objective: str, caps: dict[str, float], starts: Sequence[Trips] = ()) -> Trips | None:
        """Exact minimum of 'energy', 'aoi' or 'weighted' under caps {kind: upper}; None if infeasible.

        A cap on 'weighted' also fixes the arcs whose reduced cost exceeds it (less the bound)."""
        from uavbench.formulations.solvers import Capability

        if self.arcs == 0:
            return None
        model = self.model
        if "weighted" in caps:
            slack = FIX_SLACK_RTOL * max(abs(self.upper), 1.0)
            ub = np.where(self.rc > caps["weighted"] - self.bound + slack, 0.0, 1.0)
            model = LinearModel(**{**model.__dict__, "ub": ub})
        model = model.with_rows([self._cap(k, v) for k, v in caps.items()]).with_objective(self.coefs[objective])
        start = None
        if Capability.MIP_START in self.adapter.capabilities:
            for trips in starts:
                x0 = self.vector(trips)
                if x0 is not None and all(float(self.coefs[k] @ x0) <= v for k, v in caps.items()):
                    start = x0
                    break
        opts = SolveOptions(time_limit_s=self.clock.left(), threads=self.threads, mip_start=start)
        res = self.adapter.solve(model, opts)
        self.solves += 1
        self.milp_s += res.solve_time_s
        x = region_answer(res, self.adapter.name, "a reduced front MILP")
        return None if x is None else self._decode(x)

    def lexicographic(self, first: str, caps: dict[str, float], starts: Sequence[Trips] = ()) -> Point | None:
        """min first, then min the other objective at that value, under caps; checked."""
        second = "aoi" if first == "energy" else "energy"
        trips = self.minimise(first, caps, starts)
        if trips is None:
            return None
        p1 = checked_point(self.instance, trips, self.clock.elapsed())
        best = p1.energy if first == "energy" else p1.aoi_sum
        cap2 = dict(caps)
        cap2[first] = min(caps.get(first, math.inf), best * (1 + LEX_CAP_RTOL) + LEX_CAP_RTOL)
        trips2 = self.minimise(second, cap2, [trips])
        # an 'infeasible' second stage is a numerical failure: the first stage's answer stands
        return p1 if trips2 is None else checked_point(self.instance, trips2, self.clock.elapsed())

    def record(self) -> dict[str, Any]:
        return {
            "weights": [self.weights.energy, self.weights.aoi_sum],
            "lower_bound": self.bound,
            "bound_converged": self.bound_converged,
            "upper": self.upper,
            "arcs_left": self.arcs,
            "bound_s": round(self.bound_s, 4),
            "milp_solves": self.solves,
            "milp_s": round(self.milp_s, 4),
        }


class ExtremeSolver(Protocol):
    """Finds a lexicographic extreme exactly: 'energy' (min E, then min A) or 'aoi' (min A, then min E)."""

    name: str

    def __call__(self, instance: Instance, which: str, clock: Clock) -> tuple[Trips, dict[str, Any]]: ...


class RegionExtremes:
    """The default extremes: a heuristic incumbent at weights (1, 0) or (0, 1), then a reduced model
    holding every solution no worse than it in that objective, solved lexicographically."""

    name = "q-route reduced position MILP"

    def __init__(self, adapter: SolverAdapter, threads: int = 1) -> None:
        self.adapter, self.threads = adapter, threads

    def __call__(self, instance: Instance, which: str, clock: Clock) -> tuple[Trips, dict[str, Any]]:
        from uavbench.formulations.heuristic import solve_heuristic

        w = Weights(1.0, 0.0) if which == "energy" else Weights(0.0, 1.0)
        left = clock.left()
        trips, cost, stats = solve_heuristic(
            instance,
            w,
            deadline=None if left is None else time.perf_counter() + left,
            iterations=EXTREME_HEURISTIC_ITERATIONS,
        )
        candidates = [trips]
        if which == "aoi":
            candidates.append([[s] for s in instance.sensors])
        best = min(
            (checked_point(instance, t, 0.0) for t in candidates),
            key=lambda p: p.energy if which == "energy" else p.aoi_sum,
        )
        value = best.energy if which == "energy" else best.aoi_sum
        upper = value * (1 + LEX_CAP_RTOL) + LEX_CAP_RTOL
        pool: list[Sequence[int]] = [*sorted(stats.pool), *best.trips]
        region = Region(instance, w, upper, pool, self.adapter, self.threads, clock)
        point = region.lexicographic(which, {}, [best.trips])
        if point is None:
            raise ExactSolveError(f"the reduced model of the {which} extreme lost the heuristic's solution")
        return point.trips, {"route": self.name, **region.record()}


class BranchAndCutEnergyExtreme:
    """The energy end (min E, then min A) by the DFJ branch-and-cut of
    :func:`uavbench.formulations.extremes.energy_extreme`: a TSP, exact in seconds at K = 100, where
    the q-route reduced position MILP of :class:`RegionExtremes` stalls from K of about 20."""

    name = "DFJ branch-and-cut (energy-bc) with a no-good uniqueness re-solve"

    def __init__(self, adapter: SolverAdapter, threads: int = 1) -> None:
        self.adapter, self.threads = adapter, threads

    def __call__(self, instance: Instance, which: str, clock: Clock) -> tuple[Trips, dict[str, Any]]:
        from uavbench.formulations.extremes import ExtremeTimeLimit, energy_extreme

        if which != "energy":
            raise ValueError("BranchAndCutEnergyExtreme finds the energy end only")
        try:
            trips, stats = energy_extreme(
                instance, self.adapter, SolveOptions(time_limit_s=clock.left(), threads=self.threads)
            )
        except ExtremeTimeLimit as exc:
            raise ExactTimeLimit from exc
        return trips, {"route": self.name, **stats}


def surviving_arcs_rc(
    instance: Instance, weights: Weights, duals: np.ndarray, gap: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(tails, heads, positions, reduced costs) of the arcs whose least walk reduced cost is <= gap
    (as :func:`uavbench.formulations.position_rcf.surviving_arcs`, with the reduced costs kept)."""
    from uavbench.formulations.walk_bound import QRoutePricer

    last, sensor_arcs, closing, departing = QRoutePricer(instance, weights).arc_reduced_costs(duals, gap)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    j = np.nonzero(departing <= gap)[0]
    parts.append((np.zeros(len(j), dtype=np.int64), j + 1, np.zeros(len(j), dtype=np.int64), departing[j]))
    for p, rc in enumerate(sensor_arcs, start=1):
        i, j = np.nonzero(rc <= gap)
        parts.append((i + 1, j + 1, np.full(len(i), p, dtype=np.int64), rc[i, j]))
    for p in range(1, last + 1):
        i = np.nonzero(closing[p - 1] <= gap)[0]
        parts.append((i + 1, np.zeros(len(i), dtype=np.int64), np.full(len(i), p, dtype=np.int64), closing[p - 1][i]))
    return tuple(np.concatenate([q[n] for q in parts]) for n in range(4))  # type: ignore[return-value]
