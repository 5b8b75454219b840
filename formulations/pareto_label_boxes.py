"""The two-phase method's energy-end pairs by the label program over routes
(:mod:`uavbench.formulations.pareto_labels`): which pairs go to it, which completion tables it
gets at which K, and its points checked before they join the front."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uavbench.formulations.pareto_errors import ExactSolveError
from uavbench.formulations.pareto_labels import MAX_SENSORS as LABELS_MAX_SENSORS
from uavbench.formulations.pareto_labels import WEIGHTED_MAX_SENSORS
from uavbench.formulations.pareto_region import SAME_RTOL, Clock, Point, checked_point, same_value
from uavbench.instances.evaluation import evaluate
from uavbench.instances.instance import Instance

#: the label program (:mod:`uavbench.formulations.pareto_labels`) takes a pair's box first where the
#: box's right end has at most this much more energy than the energy end, relative (K = 20, uniform,
#: the boxes the MILP routes left open: 3-42 %, each closed in 0.1-50 s after its 11 s table)
LABEL_BOX_SLACK = 0.5
#: up to this slack the first try bounds energy only (6.5 %: 0.3 s); past it, or where the first
#: try passes :data:`LABEL_FIRST_CAP` labels, the weighted table at the box's slope is built
LABEL_ENERGY_ONLY_SLACK = 0.08
#: seconds one box may take in the label program at most
LABEL_BOX_MAX_S = 150.0
#: the label program's first try (energy bound only) stops past this many labels; the second adds
#: the weighted completion table at the box's slope and the points of a local search
LABEL_FIRST_CAP = 3_000_000
#: seconds of Pareto local search for the second try's known points
LABEL_FILL_S = 5.0
#: past :data:`~uavbench.formulations.pareto_labels.WEIGHTED_MAX_SENSORS` the weighted table
#: leaves out the sensors nearest the depot (a lower bound), at most this many: the labels grow
#: with each one left out (K = 14, boxes 15-31 % above the energy end: 1.1-1.2 times the labels
#: of the whole table for one, 1.5-2 for two, 2.5-5 for three)
LABEL_WEIGHTED_MAX_DROP = 2
#: past that the energy bound alone is tried, on pairs up to this much above the energy end, with
#: the caps of :func:`~uavbench.formulations.pareto_labels.box_front_by_labels` (K = 25, uniform:
#: a box 7 % above the energy end closed with 31 M labels in 76 s, one 3 % above with 0.1 M in
#: 0.2 s; one 4-12 % above stopped at 300 s even with a table leaving out four sensors)
LABEL_ENERGY_ONLY_MAX_SLACK = 0.08


def _label_drop(num_sensors: int) -> int | None:
    """How many sensors the weighted table leaves out at this K, None if it is not built."""
    drop = max(num_sensors - WEIGHTED_MAX_SENSORS, 0)
    return drop if drop <= LABEL_WEIGHTED_MAX_DROP else None


def label_slack(num_sensors: int) -> float:
    """How far above the energy end (relative) a pair's right end may lie for the label program."""
    if num_sensors > LABELS_MAX_SENSORS:
        return -1.0
    return LABEL_BOX_SLACK if _label_drop(num_sensors) is not None else LABEL_ENERGY_ONLY_MAX_SLACK


def box_by_labels(
    instance: Instance,
    tables: dict[str, Any],
    z1: Point,
    z2: Point,
    found: list[Point],
    lowest: float,
    clock: Clock,
    rec: Any,
) -> list[Point] | None:
    """Every non-dominated point strictly inside the box z1, z2 by the label program over routes
    (:mod:`uavbench.formulations.pareto_labels`), the front's points so far pruning; None if it
    stopped at its caps or its share of the time (the pair then goes the other routes)."""
    from uavbench.formulations.pareto_fill import fill_front
    from uavbench.formulations.pareto_labels import (
        TOTAL_CAP,
        CompletionTables,
        LabelsStopped,
        WeightedCompletion,
        box_front_by_labels,
    )

    t0 = time.perf_counter()
    box = ((z1.energy, z1.aoi_sum), (z2.energy, z2.aoi_sum))
    known = [(p.energy, p.aoi_sum, p.trips) for p in found]
    tries: list[str] = []
    drop = _label_drop(instance.num_sensors)
    weighted_fits = drop is not None
    try:
        if "completion" not in tables:
            # built once per front (K = 25: about 100 s), outside the boxes' own time
            left = clock.left()
            tables["completion"] = CompletionTables(instance, deadline=None if left is None else t0 + left)
            tries.append(f"energy table built in {tables['completion'].build_s:.1f} s")
        t1 = time.perf_counter()
        left = clock.left()
        limit = LABEL_BOX_MAX_S if left is None else min(left, LABEL_BOX_MAX_S)
        try:
            if weighted_fits and z2.energy > lowest * (1 + LABEL_ENERGY_ONLY_SLACK):
                raise LabelsStopped(f"more than {LABEL_ENERGY_ONLY_SLACK:.0%} above the energy end")
            res = box_front_by_labels(
                instance,
                box,
                known,
                tables["completion"],
                deadline=t1 + limit,
                total_cap=LABEL_FIRST_CAP if weighted_fits else TOTAL_CAP,
            )
        except LabelsStopped as exc:
            tries.append(f"energy bound: skipped or stopped: {exc}")
            if not weighted_fits:
                raise LabelsStopped(
                    f"no weighted table past K = {WEIGHTED_MAX_SENSORS + LABEL_WEIGHTED_MAX_DROP}"
                ) from exc
            # the second try: the points of a local search prune, and the half-plane at the box's slope
            starts = [p.trips for p in found] + tables.get("fill", [])
            sols = fill_front(instance, starts, min(time.perf_counter() + LABEL_FILL_S, t1 + limit))
            tables["fill"] = sols
            known += [(ev.energy_j, ev.aoi_sum_s, ev.trips) for ev in (evaluate(instance, sol) for sol in sols)]
            mu = (z1.aoi_sum - z2.aoi_sum) / (z2.energy - z1.energy)
            held = tables.get("weighted")
            if held is None or not 0.5 < held.mu / mu < 2.0:
                tables.pop("weighted", None)  # one table at a time (about 1 GB at K = 20)
                # past WEIGHTED_MAX_SENSORS without the sensors nearest the depot (they lose least)
                nearest = [int(j) for j in np.argsort(tables["completion"].t_back, kind="stable")[: drop or 0]]
                held = tables["weighted"] = WeightedCompletion(instance, mu, deadline=t1 + limit, drop=nearest)
            res = box_front_by_labels(instance, box, known, tables["completion"], deadline=t1 + limit, weighted=held)
            tries.append(f"weighted at mu {held.mu:.6g}, {len(sols)} local-search points")
    except LabelsStopped as exc:
        clock.left()
        tries.append(f"stopped: {exc}")
        rec.region = {**rec.region, "labels": "; ".join(tries), "labels_s": round(time.perf_counter() - t0, 4)}
        return None
    points = []
    for _e, _a, trips in res.points:
        p = checked_point(instance, trips, clock.elapsed())
        if any(same_value(p.energy, q.energy) and same_value(p.aoi_sum, q.aoi_sum) for q in found):
            continue  # a known point (it pruned, and the program hands it back)
        for z in (z1, z2):
            if p.energy >= z.energy * (1 - SAME_RTOL) and p.aoi_sum >= z.aoi_sum * (1 - SAME_RTOL):
                raise ExactSolveError(
                    f"the label program returned a point dominated by ({z.energy:.12g}, {z.aoi_sum:.12g})"
                )
        points.append(p)
    rec.region = {
        **rec.region,
        "route": "labels",
        "labels": res.labels,
        "labels_tries": tries,
        "labels_peak_layer": res.peak_layer,
        "labels_s": round(time.perf_counter() - t0, 4),
    }
    return points
