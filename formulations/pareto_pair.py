"""One pair of neighbouring front points of the two-phase method (:mod:`uavbench.formulations.pareto_exact`)
by the staircase route: phase 1 over the trips below its segment, then its box closed by
:func:`~uavbench.formulations.pareto_staircase.close_box`; the q-route duals first, the bpc root
duals (:mod:`uavbench.formulations.pareto_bpc_bound`) where an enumeration stops under them; and
the checks every point of a box passes."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from uavbench.formulations.pareto_columns import ColumnRegion, EnumerationStopped
from uavbench.formulations.pareto_errors import ExactSolveError, ExactTimeLimit
from uavbench.formulations.pareto_region import SAME_RTOL, Clock, Point, checked_point
from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance


def _staircase_pair(
    instance: Instance,
    w: Weights,
    z1: Point,
    z2: Point,
    pool: set[tuple[int, ...]],
    adapter: SolverAdapter,
    threads: int,
    clock: Clock,
    rec: Any,
    supported: bool = True,
    box_bound: str = "qroute",
    incumbents: Sequence[Trips] = (),
    scale: tuple[float, float] | None = None,
    weighted_fallback: bool = True,
) -> tuple[str | None, list[Point]]:
    """A pair of neighbouring front points by enumerated trips at small gaps
    (:mod:`uavbench.formulations.pareto_staircase`).

    Phase 1: the trips a solution on or below the segment can fly (gap: the duality gap at the
    segment) and the front of the box over them: every point found is a front point (a point
    dominating it would be below the segment too, hence over the same trips). Points: ("split",
    them), the caller pushes the pairs between them (but those whose corner is on or below the
    segment: every solution there flies phase 1's trips, so the parts are empty). None (a hull
    edge): the box closed by :func:`~uavbench.formulations.pareto_staircase.close_box`,
    ("closed", every point strictly inside). An enumeration that stops at its cap under the
    q-route duals is tried once more under the bpc root duals (``box_bound`` "auto";
    :func:`_bpc_bound`; "bpc": those duals from the start, "qroute": never).
    Phase 1 too wide to enumerate even so: the weighted position-rcf solve instead, if the pair
    is one of neighbouring supported points (``supported``; else its box is left to the caller),
    unless ``weighted_fallback`` is False: then (None, []) with ``phase1["deferred"]`` set, so
    that the caller can put that (slow) solve behind the other pairs.
    (None, []) when the box stops at a cap (the caller falls back to the wide-box routes).

    ``scale`` (the front's extents in E and A) turns on the box's own weights
    (:func:`_box_weights`): the box is closed at the direction that brings its corner closest
    to the bound, and a pair that is not one of neighbouring supported points (no phase 1 is
    needed to split the hull there) is closed directly, without phase 1."""
    from uavbench.formulations.pareto_staircase import close_box
    from uavbench.formulations.walk_bound import lower_bound

    t0 = time.process_time()
    lb = lower_bound(instance, w, time_limit_s=clock.left(), incumbent=[list(t) for t in sorted(pool)])
    clock.left()
    if lb.value is None or lb.duals is None:
        raise ExactTimeLimit
    lb_value: float = lb.value
    ends = [(z1.energy, z1.aoi_sum), (z2.energy, z2.aoi_sum)]
    info: dict[str, Any] = {"route": "staircase", "bound_cpu_s": round(time.process_time() - t0, 4)}
    add_bound(info, w, lb_value)
    info.update((key, v) for key, v in rec.region.items() if key.startswith("labels"))  # a stopped label program
    rec.region = info
    tight: list[Any] = []  # the bpc bound, once computed
    wb = w  # the weights the box is closed at

    def tighter() -> Any:
        if not tight:
            got = _bpc_bound(instance, w, incumbents, pool, clock, info) if box_bound != "qroute" else None
            tight.append(got)
        got = tight[0]
        if got is not None and box_bound == "auto":
            # a retry under a bound that hardly narrows the gap at the segment would stop again
            wt = wb if wb is not w else w
            level = wt.energy * z1.energy + wt.aoi_sum * z1.aoi_sum
            if got.value < lb_value + BPC_MIN_GAIN * max(level - lb_value, 0.0):
                info["bpc_bound"]["used"] = "no: hardly above the q-route bound"
                return None
        return got if got is not lb else None

    if box_bound == "bpc" and tighter() is not None:
        lb = tight[0]
        info["bound"] = "bpc"

    t0 = time.process_time()
    try:
        if scale is not None and not supported:
            found = []
            info["phase1"] = {"skipped": "not a hull pair: the box is closed directly"}
        else:
            found = _phase1(instance, w, z1, z2, lb, adapter, threads, clock, info, t0)
            if supported:
                _weighted_optimum(info, w, z1, found)
    except EnumerationStopped as exc:
        clock.left()
        stopped = f"stopped: {exc}"
        found = None
        if tighter() is not None:
            t0 = time.process_time()
            try:
                found = _phase1(instance, w, z1, z2, tight[0], adapter, threads, clock, info, t0)
                if supported:
                    _weighted_optimum(info, w, z1, found)
                info["phase1"]["bound"] = "bpc"
                info["phase1"]["qroute_enumeration"] = stopped
            except EnumerationStopped as exc2:
                clock.left()
                stopped = f"stopped: {exc}; under bpc duals: {exc2}"
        if found is None:
            if not supported or not weighted_fallback:
                info["phase1"] = {"enumeration": stopped, "cpu_s": round(time.process_time() - t0, 4)}
                if supported:
                    info["phase1"]["deferred"] = "the weighted solve waits behind the other pairs"
                return None, []
            p, info["phase1"] = _weighted_below(instance, w, z1, z2, adapter, threads, clock)
            if info["phase1"].get("bound") is not None:
                add_bound(info, w, float(info["phase1"]["bound"]))
            info["phase1"]["enumeration"] = stopped
            found = [] if p is None else _inside(instance, [p.trips], z1, z2, clock)
    if found:
        return "split", found
    t0 = time.process_time()
    wb, lbb = w, lb
    if scale is not None:
        wb, lbb = _box_weights(instance, w, lb, z1, z2, pool, clock, scale, info)
    try:
        closing = close_box(instance, ends[0], ends[1], wb, lbb, adapter, threads, clock)
    except EnumerationStopped as exc:
        clock.left()
        info["stopped"] = str(exc)
        if wb is not w:
            tight[:] = [_bpc_bound(instance, wb, incumbents, pool, clock, info) if box_bound != "qroute" else None]
            lb = lbb
        if tighter() is None:
            return None, []
        try:
            closing = close_box(instance, ends[0], ends[1], wb, tight[0], adapter, threads, clock)
        except EnumerationStopped as exc2:
            clock.left()
            info["stopped"] = f"{exc}; under bpc duals: {exc2}"
            return None, []
        info["box_bound"] = "bpc"
    info.update(closing.record, box_cpu_s=round(time.process_time() - t0, 4))
    return "closed", _inside(instance, [trips for _e, _a, trips in closing.points], z1, z2, clock)


def _phase1(
    instance: Instance,
    w: Weights,
    z1: Point,
    z2: Point,
    lb: Any,
    adapter: SolverAdapter,
    threads: int,
    clock: Clock,
    info: dict[str, Any],
    t0: float,
) -> list[Point]:
    """The front points strictly inside the box among the solutions on or below the segment (the
    trips of reduced cost <= level - LB); raises :class:`EnumerationStopped` at the caps."""
    from uavbench.formulations.pareto_staircase import PHASE1_LABEL_CAP, Staircase, least_leaving, staircase_front

    level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
    ends = [(z1.energy, z1.aoi_sum), (z2.energy, z2.aoi_sum)]
    below = ColumnRegion(instance, w, level, lb, adapter, threads, clock, label_cap=PHASE1_LABEL_CAP)
    left = clock.left()
    raw = staircase_front(
        below,
        Staircase(ends, w, float(lb.value)),
        least_leaving(instance),
        deadline=None if left is None else time.perf_counter() + left,
    )
    info["phase1"] = {"trips": below.arcs, "points": len(raw), "cpu_s": round(time.process_time() - t0, 4)}
    return _inside(instance, [trips for _e, _a, trips in raw], z1, z2, clock)


#: the box's own weights: slopes w_E / w_A tried, as factors of the segment's
BOX_SLOPE_FACTORS = (1.0, 0.5, 0.25, 0.125, 0.0625, 2.0, 4.0)
#: ... tried only when the bound's gap at the segment exceeds this share of the box's height
BOX_WEIGHTS_MIN_GAP_SHARE = 0.25


def _box_weights(
    instance: Instance,
    w: Weights,
    lb: Any,
    z1: Point,
    z2: Point,
    pool: set[tuple[int, ...]],
    clock: Clock,
    scale: tuple[float, float],
    info: dict[str, Any],
) -> tuple[Weights, Any]:
    """The weights to close the box z1, z2 at, and their q-route bound. Every w >= 0 is valid (a
    point of the box has w.z <= w.(E2, A1), the staircase argument holds at any w); the
    enumeration is smallest where the corner lies closest above the bound's line. The segment's
    normal w is a poor choice when the weighted optimum lies far outside the box (a pair inside a
    non-convex stretch of the front): then slopes around it are tried and the one whose corner
    is nearest its bound's line (distance in the front's normalised units) is taken."""
    from uavbench.formulations.walk_bound import lower_bound

    level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
    corner = w.energy * z2.energy + w.aoi_sum * z1.aoi_sum
    if level - float(lb.value) <= BOX_WEIGHTS_MIN_GAP_SHARE * max(corner - level, 0.0) or w.aoi_sum <= 0:
        return w, lb
    t0 = time.process_time()
    slope = w.energy / w.aoi_sum

    def dist(wt: Weights, value: float) -> float:
        c = wt.energy * z2.energy + wt.aoi_sum * z1.aoi_sum
        return (c - value) / float(np.hypot(wt.energy * scale[0], wt.aoi_sum * scale[1]))

    best = (dist(w, float(lb.value)), 1.0, w, lb)
    incumbent = [list(t) for t in sorted(pool)]
    for f in BOX_SLOPE_FACTORS[1:]:
        a = slope * f
        wt = Weights(a / max(a, 1.0), 1.0 / max(a, 1.0))
        got = lower_bound(instance, wt, time_limit_s=clock.left(), incumbent=incumbent)
        clock.left()
        if got.value is None or got.duals is None:
            continue
        add_bound(info, wt, float(got.value))
        d = dist(wt, float(got.value))
        if d < best[0]:
            best = (d, f, wt, got)
    info["box_weights"] = {
        "slope_factor": best[1],
        "weights": [best[2].energy, best[2].aoi_sum],
        "distance": best[0],
        "distance_at_segment": dist(w, float(lb.value)),
        "cpu_s": round(time.process_time() - t0, 4),
    }
    return best[2], best[3]


#: a bpc bound is tried ("auto") only if it closes this share of the q-route gap at the segment
BPC_MIN_GAIN = 0.1
#: the bpc root of one pair: at most this share of the time left, and this many seconds
BPC_BOUND_SHARE = 0.2
BPC_BOUND_MAX_S = 60.0


def _bpc_bound(
    instance: Instance,
    w: Weights,
    incumbents: Sequence[Trips],
    pool: set[tuple[int, ...]],
    clock: Clock,
    info: dict[str, Any],
) -> Any:
    """The converged bpc root at w as a box bound, or None if it does not converge in its share
    of the time (:func:`uavbench.formulations.pareto_bpc_bound.bpc_box_bound`)."""
    from uavbench.formulations.pareto_bpc_bound import bpc_box_bound

    left = clock.left()
    budget = BPC_BOUND_MAX_S if left is None else min(BPC_BOUND_MAX_S, BPC_BOUND_SHARE * left)
    t0 = time.process_time()
    got = bpc_box_bound(instance, w, list(incumbents), sorted(pool), time_limit_s=budget)
    clock.left()
    if got is not None and got.value is not None:
        add_bound(info, w, float(got.value))
    info["bpc_bound"] = {
        "value": None if got is None else got.value,
        "cpu_s": round(time.process_time() - t0, 4),
        **({} if got is None else got.stats),
    }
    return got


def add_bound(info: dict[str, Any], w: Weights, value: float) -> None:
    """Record ``w.z >= value`` for every solution z (z = (E, AoI sum)) in the pair's record, under
    "bounds": the half-planes of the lower bound set of a front cut short
    (:mod:`uavbench.formulations.pareto_exact_bound`)."""
    if np.isfinite(value):
        info.setdefault("bounds", []).append([float(w.energy), float(w.aoi_sum), float(value)])


def _weighted_optimum(info: dict[str, Any], w: Weights, z1: Point, found: Sequence[Point]) -> None:
    """A completed phase 1 of neighbouring supported points holds every solution below their
    segment (all lie inside the box, by the dichotomic argument): the least w.z among its points
    and the segment's level is the weighted optimum, a bound for every solution."""
    level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
    best = min([level, *(w.energy * p.energy + w.aoi_sum * p.aoi_sum for p in found)])
    add_bound(info, w, best - SAME_RTOL * max(abs(best), 1.0))


def _inside(instance: Instance, solutions: list[Trips], z1: Point, z2: Point, clock: Clock) -> list[Point]:
    """The solutions as checked points, by energy; each must lie strictly inside the box z1, z2."""
    points = sorted((checked_point(instance, trips, clock.elapsed()) for trips in solutions), key=lambda q: q.energy)
    for q in points:
        for z in (z1, z2):
            if q.energy >= z.energy * (1 - SAME_RTOL) and q.aoi_sum >= z.aoi_sum * (1 - SAME_RTOL):
                raise ExactSolveError(
                    f"a staircase box returned a point dominated by ({z.energy:.12g}, {z.aoi_sum:.12g})"
                )
    return points


#: from this K phase 1's weighted solves go to branch-price-and-cut, not position-rcf (K = 25,
#: seed 0, 1 thread: bpc 0.6, 0.6, 0.8 and 46 s at w_E = 0.0023, 0.011, 0.031 and 0.097, against
#: 1.6, 2.1, 2.2 s and more than 90 s)
WEIGHTED_BY_BPC_MIN_K = 22


def _weighted_below(
    instance: Instance, w: Weights, z1: Point, z2: Point, adapter: SolverAdapter, threads: int, clock: Clock
) -> tuple[Point | None, dict[str, Any]]:
    """Phase 1 for a pair: the exact minimum of w.z (w normal to the segment z1-z2; by the
    dichotomic argument it lies between them) by ``position-rcf`` (its heuristic incumbent, or
    the pair's end if better), from :data:`WEIGHTED_BY_BPC_MIN_K` by ``bpc``. The new supported
    point, or None when the segment is a hull edge."""
    from uavbench.formulations.bpc import solve_bpc
    from uavbench.formulations.position_rcf import solve_exact

    level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
    options = SolveOptions(time_limit_s=clock.left(), threads=threads)
    if instance.num_sensors >= WEIGHTED_BY_BPC_MIN_K:
        res, route = solve_bpc(instance, w, adapter, options), "bpc"
    else:
        # the heuristic's incumbent at w (the pair's end is a poor one: fixing needs a tight UB)
        res, route = solve_exact(instance, w, adapter, options, incumbent=z1.trips), "position-rcf"
    info = {
        "route": route,
        "status": res.status,
        "time_s": round(res.solve_time_s, 4),
        "arcs_left": res.extra.get("fixed_arcs_left"),
        "bound": res.bound,
    }
    if res.status == "time_limit":
        raise ExactTimeLimit
    if res.status != "optimal" or res.trips is None:
        raise ExactSolveError(f"the weighted solve of a pair ended '{res.status}': {res.message}")
    p = checked_point(instance, res.trips, clock.elapsed())
    if w.energy * p.energy + w.aoi_sum * p.aoi_sum < level - SAME_RTOL * max(abs(level), 1.0):
        return p, info
    return None, info
