"""The exact energy-AoI front past the dynamic program: a two-phase method over reduced position MILPs.

Phase 1 (supported points, dichotomic search). From the two lexicographic extremes, for each pair of
neighbouring supported points z1 = (E1, A1), z2 = (E2, A2) (E1 < E2, A1 > A2; A the AoI sum) solve
min w.z with w normal to the segment, w = (A1 - A2, E2 - E1) scaled: a point below the segment is a
new supported point and splits the pair; none proves the segment an edge of the convex hull.

Phase 2 (the triangle between them). Every non-dominated point between z1 and z2 lies in the
triangle z1, z2, (E2, A1), so it has w.z <= U = w.(E2, A1). The q-route bound at w
(:mod:`uavbench.formulations.walk_bound`) gives duals under which every trip's reduced cost is
>= 0, and a solution whose arcs cost more than U - LB in reduced cost cannot be in the triangle:
reduced-cost fixing (as in :mod:`uavbench.formulations.position_rcf`) leaves a small position MILP
that holds *every* solution of the triangle. The same model answers phase 1 for this pair. Inside
it, the epsilon-constraint method walks the triangle from z1 to z2: min E s.t. A <= eps, then min A
s.t. that energy (lexicographic, so no weakly dominated point slips in), eps just below the last
point's A, until the walk reaches z2; the triangle is then *closed*. MIP starts come from the
pair's own points, the bound's master LP starts from every trip met so far (columns carried from
triangle to triangle).

Boxes over enumerated trips (the default, ``columns=True``; :mod:`uavbench.formulations.pareto_columns`).
For each pair the trips that any solution of its box can fly are enumerated under the q-route
duals; a box of at most :data:`DP_TRIPS_MAX` trips is then closed in one pass by a bi-objective
dynamic program over them (every non-dominated point inside, no MILP). A wider box is split at its
weighted optimum (position-rcf above :data:`SPLIT_OVER_TRIPS_MAX` trips, else the set partition
over its trips), its parts reusing its trips; a hull edge still too wide falls back to the epsilon
walk over its trips; a box whose enumeration exceeds its cap to the reduced position model below.
Boxes are taken widest first (normalised area), so the front is usable anytime.

Energy-end boxes by labels (``labels=True``; :mod:`uavbench.formulations.pareto_label_boxes`).
Next to the energy end (one to three long trips) every bound above is weak and the trips below a
corner number in the millions; a pair whose right end lies close enough to the energy end (50 %
up to K = 23, 8 % up to K = 25: ``label_slack``) goes first to the label program over routes of
:mod:`uavbench.formulations.pareto_labels`, which prunes by the exact least energy of a
completion (and the least weighted cost, where its table fits) and returns every point of the box
at once.

Proof record (``Front.extra['proof']``): the extremes (how they were obtained), and per pair its
weights, bound, U, the size of its reduced model, the points it produced, and whether it was closed.
A front is ``complete`` only when every pair is closed.

The extremes are pluggable (:class:`ExtremeSolver`): the default finds both by the same reduced
models at weights (1, 0) and (0, 1), from a heuristic incumbent; at the energy end (a TSP, weak
q-route bound) a dedicated exact route can be handed in instead.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from uavbench.formulations.base import FormulationError
from uavbench.formulations.pareto_columns import ColumnRegion, EnumerationStopped
from uavbench.formulations.pareto_errors import ExactSolveError, ExactTimeLimit
from uavbench.formulations.pareto_label_boxes import box_by_labels, label_slack
from uavbench.formulations.pareto_pair import _staircase_pair, _weighted_below
from uavbench.formulations.pareto_region import (  # noqa: F401 (Clock, Region, the extremes: this module's API)
    EPS_STEP_RTOL,
    LEX_CAP_RTOL,
    SAME_RTOL,
    BranchAndCutEnergyExtreme,
    Clock,
    ExtremeSolver,
    Point,
    Region,
    RegionExtremes,
    checked_point,
    same_value,
    surviving_arcs_rc,
)
from uavbench.formulations.solvers.base import SolverAdapter
from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

#: most trips carried as starting columns of the q-route master LP
POOL_CAP = 4000
#: a box of more trips than this is split first, not given to the box dynamic program (measured:
#: 12 000 trips at K = 12 took about 4 CPU s, 130 000 at K = 15 exceeded its label cap)
DP_TRIPS_MAX = 25_000
#: a box of more trips than this is split by a position-rcf weighted solve, not over its trips
SPLIT_OVER_TRIPS_MAX = 20_000


def _unit(w_e: float, w_a: float) -> Weights:
    top = max(w_e, w_a)
    return Weights(w_e / top, w_a / top)


@dataclass
class PairRecord:
    """One pair of neighbouring supported points and the work on its triangle."""

    left: tuple[float, float]
    right: tuple[float, float]
    outcome: str = "open"  # "split" (a new supported point), "closed" (triangle searched), "open"
    points: int = 0
    boxes: int = 0  # box MILPs solved
    open_boxes: int = 0
    region: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "left": list(self.left),
            "right": list(self.right),
            "outcome": self.outcome,
            "points": self.points,
            "boxes": self.boxes,
            "open_boxes": self.open_boxes,
            **self.region,
        }


@dataclass
class ExactFrontResult:
    points: list[Point]
    complete: bool
    proof: dict[str, Any]
    solves: int


def two_phase_front(
    instance: Instance,
    adapter: SolverAdapter,
    *,
    time_limit_s: float | None = None,
    threads: int = 1,
    extremes: ExtremeSolver | None = None,
    energy_extreme: ExtremeSolver | None = None,
    on_point: Callable[[Point], None] | None = None,
    walk: bool = True,
    columns: bool = True,
    staircase: bool = True,
    box_bound: str = "auto",
    defer: bool = True,
    box_weights: bool = True,
    labels: bool = True,
) -> ExactFrontResult:
    """The whole front by the two-phase method (module docstring). On a time limit the points found
    so far (every one non-dominated) come back with ``complete=False``; the proof says what is open.
    ``energy_extreme`` overrides ``extremes`` for the energy end only. ``columns``: search each
    pair's box over its enumerated trips (:mod:`uavbench.formulations.pareto_columns`) where they
    fit, else (or with ``columns=False``) by the reduced position model. ``staircase``: each pair
    first by :func:`_staircase_pair` (phase 1 over the trips below its segment, then the box closed
    at a gap its own points certify), the routes above only where that stops at its caps.
    ``box_bound``: "auto": where a staircase enumeration stops under the q-route duals, try once
    more under the (tighter) converged root duals of branch-price-and-cut
    (:mod:`uavbench.formulations.pareto_bpc_bound`); "bpc": those from the start; "qroute": never.
    ``defer``: a pair whose staircase stops
    even so waits until every other pair is done (its fallback routes are slow), and so does the
    weighted solve of a hull pair whose phase 1 is too wide to enumerate (at K = 25 one such
    solve next to the energy end had held up the whole front), so that the front is usable
    anytime and the proof says which boxes are hard. ``box_weights``: close each
    staircase box at its own best weights, pairs off the hull without phase 1
    (:func:`uavbench.formulations.pareto_pair._box_weights`). ``labels``: a pair at the energy end
    (:func:`~uavbench.formulations.pareto_label_boxes.label_slack`) is closed first by the label
    program over routes (:mod:`uavbench.formulations.pareto_labels`), every point of its box
    at once; the routes above only where it stops at its caps."""
    if instance.num_sensors < 1:
        raise FormulationError("an instance without sensors has no front")
    clock = Clock(time_limit_s)
    default = extremes or RegionExtremes(adapter, threads)
    e_solver = energy_extreme or default
    found: list[Point] = []
    pool: set[tuple[int, ...]] = set()
    solves = 0
    proof: dict[str, Any] = {
        "method": "two-phase (dichotomic supported points, then epsilon walk per triangle)",
        "extremes": {},
        "pairs": [],
    }

    def drop(p: Point) -> None:
        found.remove(p)
        if on_point is not None:
            on_point(Point(p.energy, p.aoi_sum, [], -1.0))  # a withdrawn point (weakly dominated)

    def keep(p: Point) -> None:
        found.append(p)
        for t in p.trips:
            if len(pool) < POOL_CAP:
                pool.add(tuple(t))
        if on_point is not None:
            on_point(p)

    complete = False
    records: list[PairRecord] = []
    #: boxes to search, widest (normalised area) first so that the front is usable anytime:
    #: (-area, order, left, right, region, parent); region None for a pair of supported neighbours
    #: not yet given a subproblem (parent: the region whose trips hold its box), else a box inside
    #: that region's box
    heap: list[tuple[float, int, Point, Point, Any, Any]] = []
    owner: dict[int, PairRecord] = {}
    scale = [1.0, 1.0]
    order = itertools.count()
    tables: dict[str, Any] = {}  # the label program's completion tables, built at its first box

    #: pairs of neighbouring front points not known to be neighbouring supported points (parts of a
    #: staircase phase 1): a weighted solve over all solutions says nothing of their box
    loose: set[tuple[int, int]] = set()
    #: pairs whose staircase stopped, put back behind every other pair: their first record
    deferred: dict[tuple[int, int], dict[str, Any]] = {}

    def push(z1: Point, z2: Point, region: Any, parent: ColumnRegion | None = None, supported: bool = True) -> None:
        area = (z2.energy - z1.energy) / scale[0] * (z1.aoi_sum - z2.aoi_sum) / scale[1]
        if not supported:
            loose.add((id(z1), id(z2)))
        heapq.heappush(heap, (-area, next(order), z1, z2, region, parent))

    try:
        lo_trips, lo_info = e_solver(instance, "energy", clock)
        lo = checked_point(instance, lo_trips, clock.elapsed())
        proof["extremes"]["energy"] = {"point": [lo.energy, lo.aoi_sum], **lo_info}
        keep(lo)
        hi_trips, hi_info = default(instance, "aoi", clock)
        hi = checked_point(instance, hi_trips, clock.elapsed())
        proof["extremes"]["aoi"] = {"point": [hi.energy, hi.aoi_sum], **hi_info}
        scale[:] = [max(hi.energy - lo.energy, 1e-12), max(lo.aoi_sum - hi.aoi_sum, 1e-12)]
        if not (same_value(lo.energy, hi.energy) or same_value(lo.aoi_sum, hi.aoi_sum)):
            keep(hi)  # else one point is the whole front
            push(lo, hi, None)
        while heap:
            _, _, z1, z2, region, parent = heapq.heappop(heap)
            top = region is None
            is_loose = (id(z1), id(z2)) in loose
            if region is None:
                rec = PairRecord((z1.energy, z1.aoi_sum), (z2.energy, z2.aoi_sum), open_boxes=1)
                records.append(rec)
                w = _unit(z1.aoi_sum - z2.aoi_sum, z2.energy - z1.energy)
                upper = w.energy * z2.energy + w.aoi_sum * z1.aoi_sum
                first = deferred.pop((id(z1), id(z2)), None)
                if first is not None:
                    rec.region = {"deferred": first}
                if (
                    labels
                    and parent is None
                    and first is None
                    and z2.energy <= lo.energy * (1 + label_slack(instance.num_sensors))
                ):
                    got = box_by_labels(instance, tables, z1, z2, found, lo.energy, clock, rec)
                    if got is not None:
                        for found_point in got:
                            keep(found_point)
                        rec.points, rec.outcome, rec.open_boxes = len(got), "closed", 0
                        continue
                if columns and staircase and parent is None and first is None:
                    kind, got = _staircase_pair(
                        instance,
                        w,
                        z1,
                        z2,
                        pool,
                        adapter,
                        threads,
                        clock,
                        rec,
                        supported=not is_loose,
                        box_bound=box_bound,
                        incumbents=[z1.trips, z2.trips],
                        scale=(scale[0], scale[1]) if box_weights else None,
                        weighted_fallback=not defer,
                    )
                    solves += 1 if "status" in rec.region.get("phase1", {}) else 0
                    if kind == "split":
                        for found_point in got:
                            keep(found_point)
                        rec.points, rec.outcome, rec.open_boxes = len(got), "split", 0
                        level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
                        hull = _hull_ids([z1, *got, z2])
                        for left_end, right_end in itertools.pairwise([z1, *got, z2]):
                            # a part whose corner is on or below the segment holds only solutions
                            # over phase 1's trips, all found: empty
                            corner = w.energy * right_end.energy + w.aoi_sum * left_end.aoi_sum
                            if "status" in rec.region["phase1"] or corner > level * (1 + SAME_RTOL):
                                push(left_end, right_end, None, supported=hull >= {id(left_end), id(right_end)})
                            else:
                                rec.region["parts_closed"] = rec.region.get("parts_closed", 0) + 1
                        continue
                    if kind == "closed":
                        for found_point in got:
                            keep(found_point)
                        rec.points, rec.outcome, rec.open_boxes = len(got), "closed", 0
                        continue
                    if defer:
                        # behind every other pair (keys of the others are <= 0)
                        records.remove(rec)
                        deferred[id(z1), id(z2)] = rec.region
                        # the energy end's last: its solves are the slowest (K = 25: one held up
                        # all pairs deferred after it), so the pairs nearest the AoI end come first
                        far = (hi.energy - z2.energy) / scale[0]
                        heapq.heappush(heap, (1.0 + far, next(order), z1, z2, None, None))
                        continue
                # a pair deferred before its weighted solve: its triangle holds more trips still
                weighted_next = first is not None and "deferred" in first.get("phase1", {})
                if columns and not is_loose and not weighted_next:
                    region = _column_region(instance, w, upper, pool, adapter, threads, clock, rec, parent)
                    if region is not None:
                        owner[id(region)] = rec
                        found_here = None
                        if region.arcs <= DP_TRIPS_MAX:
                            found_here = _box_by_dp(region, z1, z2, clock, rec)
                        else:
                            rec.region = {**rec.region, **region.record(), "box_dp": "skipped: too many trips"}
                        if found_here is not None:
                            for found_point in found_here:
                                keep(found_point)
                            rec.points, rec.outcome, rec.open_boxes = len(found_here), "closed", 0
                            continue
                        # too wide for the dynamic program: split it at the weighted optimum over
                        # its trips (phase 1); the parts reuse the trips
                        if region.arcs > SPLIT_OVER_TRIPS_MAX:
                            # many trips: the weighted solve by position-rcf is the faster split
                            p, info = _weighted_below(instance, w, z1, z2, adapter, threads, clock)
                            solves += 1
                            rec.region = {**rec.region, **region.record(), "phase1": info}
                        else:
                            before = region.solves
                            try:
                                p = _first_below(region, z1, z2)
                            finally:
                                solves += region.solves - before
                                rec.region = {**rec.region, **region.record()}
                        if p is not None:
                            keep(p)
                            rec.points, rec.outcome, rec.open_boxes = 1, "split", 0
                            push(z1, p, None, region)
                            push(p, z2, None, region)
                            continue
                        if walk:  # a hull edge still too wide: the epsilon walk over its trips
                            before = region.solves
                            try:
                                rec.points = _walk_triangle(region, z1, z2, keep, drop)
                                rec.outcome, rec.open_boxes = "closed", 0
                            finally:
                                solves += region.solves - before
                                rec.region = {**rec.region, **region.record()}
                            continue
                        push(z1, z2, region)
                        continue
                if walk and not is_loose:
                    # phase 1 by an exact weighted solve whose fixing keeps only solutions below the
                    # segment (position-rcf from the pair's own points as incumbent)
                    p, info = _weighted_below(instance, w, z1, z2, adapter, threads, clock)
                    solves += 1
                    rec.region = {**rec.region, "phase1": info}
                    if p is not None:
                        keep(p)
                        rec.points, rec.outcome, rec.open_boxes = 1, "split", 0
                        push(z1, p, None)
                        push(p, z2, None)
                        continue
                region = Region(instance, w, upper, sorted(pool), adapter, threads, clock)
                owner[id(region)] = rec
                rec.region = {**rec.region, **region.record()}
            rec = owner[id(region)]
            if top and walk:
                before = region.solves
                try:
                    rec.points = _walk_triangle(region, z1, z2, keep, drop)
                    rec.outcome, rec.open_boxes = "closed", 0
                    continue
                finally:
                    solves += region.solves - before
                    rec.region = {**rec.region, **region.record()}
            box_region = region
            if isinstance(region, ColumnRegion) and not top:
                # a sub-box: its own diagonal weights, bound and reduced-cost filter of the columns
                box_region = _sub_region(region, z1, z2, pool, clock)
            before = box_region.solves
            try:
                p = _box(box_region, z1, z2)
            finally:
                solves += box_region.solves - before
                if box_region is region:
                    rec.region = {**rec.region, **region.record()}
                else:
                    rec.region["box_milp_s"] = round(rec.region.get("box_milp_s", 0.0) + box_region.milp_s, 4)
            rec.boxes += 1
            rec.open_boxes -= 1
            if p is None:
                if rec.open_boxes == 0 and rec.outcome == "open":
                    rec.outcome = "closed"
                continue
            keep(p)
            rec.points += 1
            w = region.weights
            level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
            if (
                top
                and not isinstance(region, ColumnRegion)
                and w.energy * p.energy + w.aoi_sum * p.aoi_sum < level - SAME_RTOL * max(abs(level), 1.0)
            ):
                rec.outcome = "split"  # a new supported point: two new pairs, each with its own region
                push(z1, p, None, supported=not is_loose)
                push(p, z2, None, supported=not is_loose)
            else:
                rec.open_boxes += 2  # the box's columns hold every solution of its two sub-boxes
                push(z1, p, region)
                push(p, z2, region)
        complete = True
    except ExactTimeLimit:
        complete = False
    for _, _, z1, z2, region, _parent in heap:
        if region is None:
            first = deferred.get((id(z1), id(z2)))
            records.append(
                PairRecord(
                    (z1.energy, z1.aoi_sum),
                    (z2.energy, z2.aoi_sum),
                    open_boxes=1,
                    region={} if first is None else {"deferred": first},
                )
            )
    proof["pairs"] = [r.to_dict() for r in records]
    proof["all_closed"] = complete and all(r.outcome in ("closed", "split") for r in records)
    proof["time_s"] = clock.elapsed()
    return ExactFrontResult(found, proof["all_closed"], proof, solves)


def _column_region(
    instance: Instance,
    w: Weights,
    upper: float,
    pool: set[tuple[int, ...]],
    adapter: SolverAdapter,
    threads: int,
    clock: Clock,
    rec: PairRecord,
    parent: ColumnRegion | None = None,
) -> ColumnRegion | None:
    """The pair's box as a set partition over its trips (the parent box's, filtered, or enumerated),
    or None if they do not fit."""
    from uavbench.formulations.walk_bound import lower_bound

    t0 = time.perf_counter()
    lb = lower_bound(instance, w, time_limit_s=clock.left(), incumbent=[list(t) for t in sorted(pool)])
    clock.left()
    if lb.value is None or lb.duals is None:
        raise ExactTimeLimit
    bound_s = time.perf_counter() - t0
    if parent is not None:
        rec.region = {"bound_s": round(bound_s, 4), "trips_from": "parent box"}
        return parent.sub(w, upper, lb)
    try:
        region = ColumnRegion(instance, w, upper, lb, adapter, threads, clock)
    except EnumerationStopped as exc:
        if clock.deadline is not None and time.perf_counter() >= clock.deadline:
            raise ExactTimeLimit from exc
        rec.region = {"enumeration": f"stopped: {exc}", "bound_s": round(bound_s, 4)}
        return None
    rec.region = {"bound_s": round(bound_s, 4)}
    return region


def _hull_ids(points: list[Point]) -> set[int]:
    """Ids of the points (by energy, AoI decreasing) on the lower-left convex hull, collinear ones
    included."""
    hull: list[Point] = []
    for p in points:
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            # b is off the hull if it lies strictly above the segment a-p
            cross = (b.energy - a.energy) * (p.aoi_sum - a.aoi_sum) - (b.aoi_sum - a.aoi_sum) * (p.energy - a.energy)
            scale = max(abs(p.energy - a.energy) * abs(a.aoi_sum - p.aoi_sum), 1e-300)
            if cross < -SAME_RTOL * scale:
                hull.pop()
            else:
                break
        hull.append(p)
    return {id(p) for p in hull}


def _sub_region(region: ColumnRegion, z1: Point, z2: Point, pool: set[tuple[int, ...]], clock: Clock) -> ColumnRegion:
    from uavbench.formulations.walk_bound import lower_bound

    w = _unit(z1.aoi_sum - z2.aoi_sum, z2.energy - z1.energy)
    lb = lower_bound(region.instance, w, time_limit_s=clock.left(), incumbent=[list(t) for t in sorted(pool)])
    clock.left()
    if lb.value is None or lb.duals is None:
        raise ExactTimeLimit
    return region.sub(w, w.energy * z2.energy + w.aoi_sum * z1.aoi_sum, lb)


def _box_by_dp(region: ColumnRegion, z1: Point, z2: Point, clock: Clock, rec: PairRecord) -> list[Point] | None:
    """Every non-dominated point strictly inside the box z1, z2 by the dynamic program over the
    box's trips (:func:`uavbench.formulations.pareto_columns.box_front`); None if it stopped at its
    label cap (the box then falls back to MILPs over the same trips)."""
    from uavbench.formulations.pareto_columns import box_front

    t0 = time.perf_counter()
    e_cap = z2.energy - SAME_RTOL * max(abs(z2.energy), 1.0)
    a_cap = z1.aoi_sum - SAME_RTOL * max(abs(z1.aoi_sum), 1.0)
    left = clock.left()
    try:
        raw = box_front(region, e_cap, a_cap, deadline=None if left is None else time.perf_counter() + left)
    except EnumerationStopped as exc:
        clock.left()
        rec.region = {**rec.region, **region.record(), "box_dp": f"stopped: {exc}"}
        return None
    points = [checked_point(region.instance, trips, clock.elapsed()) for _e, _a, trips in raw]
    for p in points:
        for z in (z1, z2):
            if p.energy >= z.energy * (1 - SAME_RTOL) and p.aoi_sum >= z.aoi_sum * (1 - SAME_RTOL):
                raise ExactSolveError(
                    f"the box dynamic program returned a point dominated by ({z.energy:.12g}, {z.aoi_sum:.12g})"
                )
    rec.region = {**rec.region, **region.record(), "box_dp_s": round(time.perf_counter() - t0, 4)}
    return points


def _box(region: Any, z1: Point, z2: Point) -> Point | None:
    """The w-minimal point strictly inside the box between z1 (left) and z2 (right), None if the box
    is empty. Only upper caps are needed: a point left of z1 below it, or below z2 left of it,
    would dominate that point. With w > 0 the answer is non-dominated."""
    w = region.weights
    caps = {
        "energy": z2.energy * (1 - EPS_STEP_RTOL),
        "aoi": z1.aoi_sum * (1 - EPS_STEP_RTOL),
        "weighted": w.energy * z2.energy + w.aoi_sum * z1.aoi_sum,
    }
    trips = region.minimise("weighted", caps)
    if trips is None:
        return None
    p = checked_point(region.instance, trips, region.clock.elapsed())
    for z in (z1, z2):
        if same_value(p.energy, z.energy) and same_value(p.aoi_sum, z.aoi_sum):
            return None  # the solver met a strict cap only within its tolerance
        if p.energy >= z.energy * (1 - SAME_RTOL) and p.aoi_sum >= z.aoi_sum * (1 - SAME_RTOL):
            raise ExactSolveError(f"a box MILP returned a point dominated by ({z.energy:.12g}, {z.aoi_sum:.12g})")
    return p


def _first_below(region: Region | ColumnRegion, z1: Point, z2: Point) -> Point | None:
    """Phase 1 for a pair: the w-minimal point of its box if it lies below the segment z1-z2 (a new
    supported point), else None (the segment is a hull edge)."""
    w = region.weights
    level = w.energy * z1.energy + w.aoi_sum * z1.aoi_sum
    caps = {"energy": z2.energy * (1 + LEX_CAP_RTOL), "aoi": z1.aoi_sum * (1 + LEX_CAP_RTOL), "weighted": level}
    trips = region.minimise("weighted", caps, [z1.trips, z2.trips])
    if trips is None:
        raise ExactSolveError("the reduced model of a pair lost its own end points")
    p = checked_point(region.instance, trips, region.clock.elapsed())
    if w.energy * p.energy + w.aoi_sum * p.aoi_sum < level - SAME_RTOL * max(abs(level), 1.0):
        return p
    return None


def _walk_triangle(
    region: Region | ColumnRegion, z1: Point, z2: Point, keep: Callable[[Point], None], drop: Callable[[Point], None]
) -> int:
    """Epsilon walk from z1 to z2 inside the pair's region: min E s.t. A <= eps (and the triangle's
    caps), eps just below the last point's AoI sum, until the walk reaches z2. A point whose energy
    equals the last one's supersedes it (the last one was weakly dominated), which spares the
    second lexicographic stage. Returns how many points were kept."""
    w = region.weights
    count = 0
    last = z1
    while True:
        eps = last.aoi_sum * (1 - EPS_STEP_RTOL)
        if eps < z2.aoi_sum * (1 - SAME_RTOL):
            return count
        caps = {
            "aoi": eps,
            "energy": z2.energy * (1 + LEX_CAP_RTOL) + LEX_CAP_RTOL,
            "weighted": w.energy * z2.energy + w.aoi_sum * eps,
        }
        trips = region.minimise("energy", caps, [z2.trips])
        if trips is None:
            raise ExactSolveError("the reduced model of a triangle lost the triangle's end point")
        p = checked_point(region.instance, trips, region.clock.elapsed())
        if p.aoi_sum >= last.aoi_sum * (1 - EPS_STEP_RTOL / 10):
            raise ExactSolveError(f"the epsilon walk made no progress below AoI sum {last.aoi_sum:.12g} s")
        if p.energy >= z2.energy * (1 - SAME_RTOL) or p.aoi_sum <= z2.aoi_sum * (1 + SAME_RTOL):
            if last is not z1 and p.energy <= last.energy * (1 + SAME_RTOL):
                drop(last)  # z2 itself has the last point's energy: the last point was weakly dominated
                count -= 1
            return count  # the walk reached z2: nothing else in the triangle
        if last is not z1 and p.energy <= last.energy * (1 + SAME_RTOL):
            drop(last)
            count -= 1
        keep(p)
        count += 1
        last = p
