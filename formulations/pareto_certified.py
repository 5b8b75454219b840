"""A certified energy-AoI front for large K: an upper set, a lower bound set, and the gap between them.

*Upper set.* Heuristic solutions (:mod:`uavbench.formulations.heuristic`) at many weights, every one
recomputed by the checker; their non-dominated part is the reported front. Weights come from a
dichotomic search on the upper set itself (the normal of each segment between neighbouring points),
the widest gap first.

*Lower bound set.* For each weight w the larger of the q-route bound (:mod:`uavbench.formulations.walk_bound`,
a valid Lagrangian bound whether or not its column generation converged) and the Held-Karp tour bound
(:mod:`uavbench.formulations.tour_bound`, strong where energy dominates), b(w), says that every solution
satisfies w_E E + w_A A >= b(w) (A the AoI sum). The intersection of these half-planes, clipped by
the ideal point (E >= b(1, 0), A >= b(0, 1)), contains the whole front; its boundary (a convex
polyline, ``lower_bound_set`` as [energy J, average AoI s] vertices) lies below every feasible point.

*Gap.* In the units of the quality report (:mod:`uavbench.reports.pareto_quality`: objectives
normalised by the extremes, reference point (1.1, 1.1)), with HV_U the hypervolume of the upper set
and HV_L that of the region above the lower boundary, ``hv_gap = (HV_L - HV_U) / HV_L``: the exact
front's hypervolume lies in [HV_U, HV_L], so the upper set is within that share of it. The
extremes are the exact ones when given, else the upper set's own ("certified extremes").

The bound is pluggable (``bound(instance, weights, time_limit_s, columns) -> float | None``).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from uavbench.formulations.pareto_dp import nondominated_indices
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

if TYPE_CHECKING:  # the adapter interface only: the caller picks the solver
    from uavbench.formulations.solvers.base import SolverAdapter

Bound = Callable[[Instance, Weights, "float | None", Sequence[Sequence[int]]], "float | None"]
#: share of the time spent on each weight's bound (the rest goes to its heuristic search)
BOUND_SHARE = 0.4
#: share of the whole budget for the bound at weights (1, 0)
ENERGY_END_BOUND_SHARE = 0.2
#: share of the whole budget kept for the Pareto local search that fills the upper set in
FILL_SHARE = 0.15
#: a weight's heuristic stops at this many iterations (the budget may stop it sooner)
MAX_ITERATIONS = 600
#: the dichotomic search stops splitting segments shorter than this (normalised units)
MIN_SEGMENT = 1e-4
REFERENCE = (1.1, 1.1)


def qroute_bound(
    instance: Instance, weights: Weights, time_limit_s: float | None, columns: Sequence[Sequence[int]]
) -> float | None:
    from uavbench.formulations.walk_bound import lower_bound

    return lower_bound(instance, weights, time_limit_s=time_limit_s, incumbent=[list(c) for c in columns]).value


#: share of a weight's bound time given to the Held-Karp tour bound when the AoI weight is positive
TOUR_BOUND_SHARE = 0.25


def best_bound(
    instance: Instance, weights: Weights, time_limit_s: float | None, columns: Sequence[Sequence[int]]
) -> float | None:
    """max(q-route bound, Held-Karp tour bound): both valid, so their maximum is. At the energy end
    (no AoI weight) the q-route bound is weak (a TSP) and the tour bound gets all the time."""
    from uavbench.formulations.tour_bound import tour_lower_bound

    if weights.aoi_sum == 0:
        return tour_lower_bound(instance, weights, time_limit_s=time_limit_s).value
    tour_s = None if time_limit_s is None else TOUR_BOUND_SHARE * time_limit_s
    rest = None if time_limit_s is None else time_limit_s - tour_s  # type: ignore[operator]
    tour = tour_lower_bound(instance, weights, time_limit_s=tour_s).value
    walk = qroute_bound(instance, weights, rest, columns)
    values = [v for v in (tour, walk) if v is not None and math.isfinite(v)]
    return max(values) if values else None


EnergyEnd = Callable[[Instance, float, "SolverAdapter"], "tuple[float, Trips | None] | None"]


def branch_and_cut_energy_end(
    instance: Instance, time_limit_s: float, adapter: SolverAdapter
) -> tuple[float, Trips | None] | None:
    """(lower bound on every route's energy, the minimum-energy route or None) from the DFJ
    branch-and-cut over the multi-return tour costs ``min(E_ij, E_i0 + E_0j)``
    (:mod:`uavbench.formulations.tsp_bc`, the energy end of :mod:`uavbench.formulations.extremes`).

    Valid: every route (any number of trips) flies one closed walk 0 -> ... -> 0 through all
    sensors whose depot visits can be short-cut into the tour costs above, so its energy is at
    least the least tour cost; the MIP's dual bound is below that (the proven optimum when it
    finishes, the root or best node bound at the time limit). The MILP runs on the caller's
    ``adapter`` (the front command's ``--solver``); None when no bound came out in time. The
    bound is lowered by 1e-9 relative for the MIP's own tolerances."""
    from uavbench.formulations.energy_route import incumbent_order, route_of_tour
    from uavbench.formulations.solvers.base import SolveOptions
    from uavbench.formulations.tour_cuts import tour_problem
    from uavbench.formulations.tsp_bc import solve_tour

    start = time.perf_counter()
    problem = tour_problem(instance, "multi")
    order = incumbent_order(instance, problem, min(2.0, 0.1 * time_limit_s))
    left = max(time_limit_s - (time.perf_counter() - start), 0.1)
    res = solve_tour(problem, adapter, SolveOptions(time_limit_s=left, threads=1), incumbent=order)
    if res.bound is None or not math.isfinite(res.bound):
        return None
    bound = res.bound + problem.offset
    bound -= 1e-9 * abs(bound)
    trips = route_of_tour(instance, problem, res.order) if res.order else None
    return bound, trips


Exact = Callable[[Instance, Weights, float, "SolverAdapter"], "tuple[Trips, float] | None"]


def bpc_weighted(
    instance: Instance, weights: Weights, time_limit_s: float, adapter: SolverAdapter
) -> tuple[Trips, float] | None:
    """(best trips, lower bound on w_E E + w_A A_sum over every route) from a time-limited
    branch-price-and-cut (:mod:`uavbench.formulations.bpc`) on the caller's ``adapter``, or
    None when its root did not finish (no bound).

    Valid: bpc's bound is a node LP bound less K times its pricing tolerance (its docstring),
    proven optimal when it finishes; its objective leaves out a weighted constant, recovered here
    as the checker's weighted value of its trips minus its objective (the same for every route) and
    added back. Where it finishes (the middle and the flat end of the front, at K = 50 within a few
    CPU seconds) the half-plane touches the front and the point is exact; near the energy end its
    root is slow and the caller falls back to the q-route bound."""
    from uavbench.formulations.bpc import solve_bpc
    from uavbench.formulations.solvers.base import SolveOptions

    res = solve_bpc(instance, weights, adapter, SolveOptions(time_limit_s=time_limit_s, threads=1))
    if res.bound is None or res.trips is None or res.objective is None or not math.isfinite(res.bound):
        return None
    ev = evaluate(instance, res.trips)
    constant = weights.energy * ev.energy_j + weights.aoi_sum * ev.aoi_sum_s - res.objective
    return res.trips, float(res.bound + constant)


@dataclass
class UpperPoint:
    energy: float
    aoi_sum: float
    trips: Trips
    found_s: float


@dataclass
class CertifiedFront:
    points: list[UpperPoint]  # non-dominated, by energy
    #: (w_E, w_A, b): every solution has w_E E + w_A A_sum >= b
    halfplanes: list[tuple[float, float, float]]
    lower_bound_set: list[tuple[float, float]]  # vertices (E J, average AoI s), by energy
    hv_gap: float | None
    hv_upper: float | None
    hv_lower: float | None
    extremes: dict[str, float]
    weights_tried: int
    time_s: float
    #: (seconds, hv_gap) after each weight
    history: list[tuple[float, float | None]] = field(default_factory=list)


def lower_convex_hull(points: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """Vertices (by energy) of the lower-left convex hull of the points (E, A): the best lower
    boundary any set of half-planes can give against them (collinear points dropped)."""
    hull: list[tuple[float, float]] = []
    for p in sorted((float(e), float(a)) for e, a in points):
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) > 0:
                break
            hull.pop()
        hull.append(p)
    return hull


def lower_boundary(halfplanes: Sequence[tuple[float, float, float]]) -> list[tuple[float, float]]:
    """Vertices (E, A_sum) of the boundary of {w_E E + w_A A >= b for all} clipped by the ideal point
    (the half-planes of weights (1, 0) and (0, 1) must be among them), by energy."""
    e_lo = max(b / we for we, wa, b in halfplanes if wa == 0 and we > 0)
    a_lo = max(b / wa for we, wa, b in halfplanes if we == 0 and wa > 0)
    lines = [(we / wa, b / wa) for we, wa, b in halfplanes if we > 0 and wa > 0]  # A >= c - s E

    def env(e: float) -> float:
        return max([a_lo, *(c - s * e for s, c in lines)])

    # candidate vertices: pairwise line intersections, and each line with the clips
    xs = {e_lo}
    for i, (s1, c1) in enumerate(lines):
        xs.add((c1 - a_lo) / s1)
        for s2, c2 in lines[i + 1 :]:
            if abs(s1 - s2) > 1e-15 * max(s1, s2):
                xs.add((c1 - c2) / (s1 - s2))
    corners = sorted(x for x in xs if x >= e_lo and math.isfinite(x))
    pts = [(x, env(x)) for x in corners]
    # keep the corners only, and stop once A reaches its floor
    out: list[tuple[float, float]] = []
    for x, a in pts:
        if out and a >= out[-1][1] - 1e-12 * max(abs(a), 1.0) and a > a_lo:
            continue
        out.append((x, a))
        if a <= a_lo * (1 + 1e-15):
            break
    reduced = [out[0]]
    for i in range(1, len(out) - 1):
        (x0, y0), (x1, y1), (x2, y2) = reduced[-1], out[i], out[i + 1]
        if abs((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)) > 1e-12 * max(abs(x2 - x0) * abs(y0 - y2), 1e-300):
            reduced.append(out[i])
    if len(out) > 1:
        reduced.append(out[-1])
    return reduced


def _normaliser(ext: dict[str, float]) -> Callable[[np.ndarray], np.ndarray]:
    de = (ext["e_max"] - ext["e_min"]) or 1.0
    da = (ext["a_max"] - ext["a_min"]) or 1.0
    return lambda p: np.column_stack([(p[:, 0] - ext["e_min"]) / de, (p[:, 1] - ext["a_min"]) / da])


def hv_upper(points: np.ndarray, ext: dict[str, float]) -> float:
    """Hypervolume of the points (E, average AoI) in normalised units, reference (1.1, 1.1)."""
    import moocore

    n = _normaliser(ext)(np.asarray(points, dtype=float).reshape(-1, 2))
    n = n[(n[:, 0] < REFERENCE[0]) & (n[:, 1] < REFERENCE[1])]
    return 0.0 if len(n) == 0 else float(moocore.hypervolume(n, ref=np.array(REFERENCE)))


def _positive_area(x0: float, x1: float, f0: float, f1: float) -> float:
    """Integral over [x0, x1] of max(0, f), f linear from f0 to f1."""
    if x1 <= x0 or (f0 <= 0 and f1 <= 0):
        return 0.0
    if f0 >= 0 and f1 >= 0:
        return (x1 - x0) * (f0 + f1) / 2
    cross = x0 + (x1 - x0) * f0 / (f0 - f1)
    return (cross - x0) * f0 / 2 if f0 > 0 else (x1 - cross) * f1 / 2


def hv_lower(vertices: Sequence[tuple[float, float]], ext: dict[str, float]) -> float:
    """Area between the reference point and the region above the lower boundary (vertices
    (E, average AoI) by energy; vertical above the first vertex, horizontal right of the last), in
    normalised units."""
    v = _normaliser(ext)(np.asarray(vertices, dtype=float).reshape(-1, 2))
    rx, ry = REFERENCE
    xs = [*v[:, 0].tolist(), max(rx, float(v[-1, 0]))]
    ys = [*v[:, 1].tolist(), float(v[-1, 1])]
    area = 0.0
    for x0, x1, y0, y1 in zip(xs[:-1], xs[1:], ys[:-1], ys[1:], strict=True):
        if x0 >= rx:
            break
        if x1 > rx:  # clip the segment at the reference energy
            y1 = y0 + (y1 - y0) * (rx - x0) / (x1 - x0)
            x1 = rx
        area += _positive_area(x0, x1, ry - y0, ry - y1)
    return float(area)


def certified_front(
    instance: Instance,
    time_limit_s: float,
    *,
    seed: int = 0,
    bound: Bound | None = None,
    extremes: dict[str, float] | None = None,
    extra_points: Sequence[Trips] = (),
    max_iterations: int = MAX_ITERATIONS,
    on_point: Callable[[UpperPoint], None] | None = None,
    energy_end: EnergyEnd | None = branch_and_cut_energy_end,
    exact: Exact | None = bpc_weighted,
    fill_share: float = FILL_SHARE,
    adapter: SolverAdapter | None = None,
) -> CertifiedFront:
    """Upper set, lower bound set and hypervolume gap within ``time_limit_s`` (module docstring).
        ``extremes`` (e_min, a_max, e_max, a_min in J and average s) are the exact ones if known;
        ``extra_points`` (e.g. exact solutions) join the upper set. ``energy_end`` gives the energy
        end's bound and route and ``exact`` a weighted solve with its dual bound, both on ``adapter`` (a
    MILP solver; without one neither runs: the Held-Karp and q-route bounds of ``bound`` alone); the last ``fill_share``
        of the budget goes to the Pareto local search of :mod:`uavbench.formulations.pareto_fill`."""
    from uavbench.formulations.heuristic import solve_heuristic
    from uavbench.formulations.pareto_fill import fill_front

    bound_fn = bound or best_bound
    start = time.perf_counter()
    deadline = start + time_limit_s
    k = instance.num_sensors
    upper: list[UpperPoint] = []
    halfplanes: list[tuple[float, float, float]] = []
    columns: set[tuple[int, ...]] = set()
    history: list[tuple[float, float | None]] = []
    tried = 0
    fill_at = deadline - fill_share * time_limit_s  # the dichotomic search ends here, the fill search starts
    exact_fails_at = 0.0  # bpc is tried only at weights flatter than the steepest one where it failed

    def add(trips: Trips) -> UpperPoint:
        ev = evaluate(instance, oriented(instance, trips))  # the checker's values, always
        p = UpperPoint(ev.energy_j, ev.aoi_sum_s, ev.trips, time.perf_counter() - start)
        upper.append(p)
        for t in ev.trips:
            if len(columns) < 50 * k:
                columns.add(tuple(t))
        if on_point is not None:
            on_point(p)
        return p

    def solve_at(w: Weights, share: float, bound_s: float | None = None) -> UpperPoint:
        nonlocal tried, exact_fails_at
        tried += 1
        ratio = w.aoi_sum / w.energy if w.energy > 0 else math.inf
        if exact is not None and adapter is not None and w.energy > 0 and w.aoi_sum > 0 and ratio > exact_fails_at:
            got = exact(instance, w, max(0.5, min(share, fill_at - time.perf_counter())), adapter)
            if got is not None:
                p = add(got[0])
                halfplanes.append((w.energy, w.aoi_sum, got[1]))
                history.append((time.perf_counter() - start, None))
                return p
            exact_fails_at = max(exact_fails_at, ratio)  # steeper weights (smaller ratios) go to the q-route bound
        left = max(deadline - time.perf_counter(), 0.0)
        budget = min(left, share)
        trips, _, stats = solve_heuristic(
            instance,
            w,
            deadline=time.perf_counter() + budget * (1 - BOUND_SHARE),
            seed=seed + tried,
            iterations=max_iterations,
        )
        p = add(trips)
        columns.update(stats.pool if len(columns) < 50 * k else ())
        wanted = budget * BOUND_SHARE if bound_s is None else bound_s
        if wanted <= 0:
            history.append((time.perf_counter() - start, None))
            return p
        known: list[Sequence[int]] = [*sorted(columns), *trips]
        b = bound_fn(instance, w, max(0.05, min(wanted, deadline - time.perf_counter())), known)
        if b is not None and math.isfinite(b):
            halfplanes.append((w.energy, w.aoi_sum, float(b)))
        history.append((time.perf_counter() - start, None))
        return p

    # per-weight budget: enough weights for a dense front within the limit
    share = max(1.0, time_limit_s / 40)
    for trips in extra_points:
        add(trips)
    # the energy end (a TSP) has the weakest q-route bound and bounds the whole lower set's left
    # side: its column generation gets a larger share of the budget
    end = (
        energy_end(instance, ENERGY_END_BOUND_SHARE * time_limit_s, adapter)
        if energy_end is not None and adapter is not None
        else None
    )
    if end is not None:
        halfplanes.append((1.0, 0.0, float(end[0])))
        if end[1] is not None:
            add(end[1])
    lo = solve_at(Weights(1.0, 0.0), 2 * share, 0.0 if end is not None else ENERGY_END_BOUND_SHARE * time_limit_s)
    add([[s] for s in instance.sensors])  # the star: the AoI end under the triangle inequality
    hi = solve_at(Weights(0.0, 1.0), share)
    ext = dict(extremes) if extremes else None

    def current_ext() -> dict[str, float]:
        if ext is not None:
            return ext
        pts = _front(upper)
        return {
            "e_min": pts[0].energy,
            "a_max": pts[0].aoi_sum / k,
            "e_max": pts[-1].energy,
            "a_min": pts[-1].aoi_sum / k,
        }

    del lo, hi
    # dichotomic search, widest normalised segment first
    seen: set[tuple[float, float]] = set()
    while time.perf_counter() < fill_at - 0.5:
        pts = _front(upper)
        e = current_ext()
        norm = _normaliser({**e, "a_max": e["a_max"] * k, "a_min": e["a_min"] * k})
        xy = norm(np.array([(p.energy, p.aoi_sum) for p in pts]))
        heap: list[tuple[float, int]] = []
        for i in range(len(pts) - 1):
            key = (round(pts[i].energy, 6), round(pts[i + 1].energy, 6))
            if key in seen:
                continue
            size = float(np.hypot(*(xy[i + 1] - xy[i])))
            if size > MIN_SEGMENT:
                heapq.heappush(heap, (-size, i))
        if not heap:
            break
        _, i = heapq.heappop(heap)
        z1, z2 = pts[i], pts[i + 1]
        seen.add((round(z1.energy, 6), round(z2.energy, 6)))
        we, wa = z1.aoi_sum - z2.aoi_sum, z2.energy - z1.energy
        top = max(we, wa)
        solve_at(Weights(we / top, wa / top), share)
        history[-1] = (history[-1][0], _gap(upper, halfplanes, current_ext(), k)[0])
    if fill_share > 0:
        known_sols = {_key(p.trips) for p in upper}
        for trips in fill_front(instance, [p.trips for p in _front(upper)], deadline):
            if _key(trips) not in known_sols:
                add(trips)
        history.append((time.perf_counter() - start, _gap(upper, halfplanes, current_ext(), k)[0]))
    e = current_ext()
    gap, hv_u, hv_l, verts = _gap(upper, halfplanes, e, k)
    return CertifiedFront(
        points=_front(upper),
        halfplanes=halfplanes,
        lower_bound_set=verts,
        hv_gap=gap,
        hv_upper=hv_u,
        hv_lower=hv_l,
        extremes=e,
        weights_tried=tried,
        time_s=time.perf_counter() - start,
        history=history,
    )


def oriented(instance: Instance, trips: Trips) -> Trips:
    """Each trip flown in the direction of the lower AoI sum when that costs no energy (a heuristic
    at weights (1, 0) leaves the direction to chance)."""
    e = np.asarray(instance.energy_j, dtype=float)
    t = np.asarray(instance.time_s, dtype=float)

    def parts(trip: Sequence[int]) -> tuple[float, float]:
        stops = [0, *trip, 0]
        return (
            sum(e[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True)),
            sum(p * t[a, b] for p, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True))),
        )

    out: Trips = []
    for trip in trips:
        fwd, back = parts(trip), parts(trip[::-1])
        out.append(list(trip[::-1]) if back[0] <= fwd[0] and back[1] < fwd[1] else list(trip))
    return out


def _key(trips: Trips) -> tuple[tuple[int, ...], ...]:
    return tuple(sorted(tuple(t) for t in trips))


def _front(upper: Sequence[UpperPoint]) -> list[UpperPoint]:
    e = np.array([p.energy for p in upper])
    a = np.array([p.aoi_sum for p in upper])
    scale_e, scale_a = 1e-9 * max(float(np.abs(e).max()), 1.0), 1e-9 * max(float(np.abs(a).max()), 1.0)
    return [upper[i] for i in nondominated_indices(e, a, scale_e, scale_a)]


def _gap(
    upper: Sequence[UpperPoint], halfplanes: Sequence[tuple[float, float, float]], ext: dict[str, float], k: int
) -> tuple[float | None, float | None, float | None, list[tuple[float, float]]]:
    if not any(wa == 0 for _, wa, _ in halfplanes) or not any(we == 0 for we, _, _ in halfplanes):
        return None, None, None, []
    verts = [(e, a / k) for e, a in lower_boundary(halfplanes)]
    pts = np.array([(p.energy, p.aoi_sum / k) for p in _front(upper)])
    hv_u = hv_upper(pts, ext)
    hv_l = hv_lower(verts, ext)
    gap = (hv_l - hv_u) / hv_l if hv_l > 0 else None
    return gap, hv_u, hv_l, verts


def to_dict(front: CertifiedFront) -> dict[str, Any]:
    return {
        "lower_bound_set": [[e, a] for e, a in front.lower_bound_set],
        "hv_gap": front.hv_gap,
        "hv_upper": front.hv_upper,
        "hv_lower": front.hv_lower,
        "extremes": front.extremes,
        "halfplanes": [list(h) for h in front.halfplanes],
        "weights_tried": front.weights_tried,
        "history": [list(h) for h in front.history],
    }
