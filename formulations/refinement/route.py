"""Refining a whole route: one pass per sensor (its time weight from its position in the trip), each
refined by SCA, then the route's energy and AoI recomputed independently."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavbench.formulations.refinement.discretisation import Discretisation
from uavbench.formulations.refinement.errors import RefinementError
from uavbench.formulations.refinement.loop import PassResult, SCAOptions, refine_pass
from uavbench.instances.instance import PhysicalLayout
from uavbench.instances.trajectory import (
    COVERAGE_RADIUS_M,
    MAX_SPEED_MPS,
    PassSpec,
    evaluate_refined_route,
    pass_endpoints,
    trip_position_weights,
)


@dataclass
class RouteRefinement:
    trips: list[list[int]]
    passes: list[PassResult]
    energy_before_j: float
    avg_aoi_before_s: float
    energy_after_j: float
    avg_aoi_after_s: float
    objective_before: float | None
    objective_after: float | None
    wall_time_s: float
    compile_time_s: float
    solve_time_s: float
    radius_m: float
    v_max_mps: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, include_history: bool = False) -> dict[str, object]:
        return {
            "trips": self.trips,
            "passes": [p.to_dict(include_history) for p in self.passes],
            "before": {
                "energy_j": self.energy_before_j,
                "avg_aoi_s": self.avg_aoi_before_s,
                "objective": self.objective_before,
            },
            "after": {
                "energy_j": self.energy_after_j,
                "avg_aoi_s": self.avg_aoi_after_s,
                "objective": self.objective_after,
            },
            "change": {
                "energy": self.energy_after_j / self.energy_before_j - 1 if self.energy_before_j else None,
                "avg_aoi": self.avg_aoi_after_s / self.avg_aoi_before_s - 1 if self.avg_aoi_before_s else None,
            },
            "wall_time_s": self.wall_time_s,
            "compile_time_s": self.compile_time_s,
            "solve_time_s": self.solve_time_s,
            "radius_m": self.radius_m,
            "v_max_mps": self.v_max_mps,
            **self.extra,
        }


def pass_specs(
    layout: PhysicalLayout,
    trips: Sequence[Sequence[int]],
    energy_weight: float,
    aoi_sum_weight: float,
    radius_m: float = COVERAGE_RADIUS_M,
    v_max_mps: float = MAX_SPEED_MPS,
) -> list[tuple[int, PassSpec]]:
    """One PassSpec per sensor of the route. The route objective is energy_weight * E + aoi_sum_weight
    * (sum of AoIs); the pass over the k-th sensor of a trip lies in the AoI of k sensors
    (:func:`trip_position_weights`), so its time weight is k * aoi_sum_weight."""
    out: list[tuple[int, PassSpec]] = []
    for trip in trips:
        ends = pass_endpoints(layout.depot_xy, layout.sensors_xy, trip, radius_m)
        for s, k, (entry, exit_) in zip(trip, trip_position_weights(trip), ends, strict=True):
            out.append(
                (
                    int(s),
                    PassSpec(
                        sensor_xy=tuple(layout.sensors_xy[s - 1]),
                        entry_xy=tuple(entry),
                        exit_xy=tuple(exit_),
                        data_bits=float(layout.data_bits[s - 1]),
                        params=layout.params,
                        radius_m=radius_m,
                        v_max_mps=v_max_mps,
                        time_weight=k * aoi_sum_weight,
                        energy_weight=energy_weight,
                    ),
                )
            )
    return out


def refine_route(
    layout: PhysicalLayout,
    trips: Sequence[Sequence[int]],
    energy_weight: float,
    aoi_sum_weight: float,
    *,
    energy_before_j: float,
    avg_aoi_before_s: float,
    objective_constant: float = 0.0,
    solver: str = "clarabel",
    disc: Discretisation | None = None,
    options: SCAOptions | None = None,
    radius_m: float = COVERAGE_RADIUS_M,
    v_max_mps: float = MAX_SPEED_MPS,
) -> RouteRefinement:
    """Refine every pass of a route and recompute the route's energy and AoI independently."""
    start = time.perf_counter()
    opts = options or SCAOptions()
    results: list[PassResult] = []
    trajectories: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for sensor, spec in pass_specs(layout, trips, energy_weight, aoi_sum_weight, radius_m, v_max_mps):
        res = refine_pass(
            spec,
            solver,
            disc,
            opts,
            fly_hover_speed_mps=layout.params.speed_mps,
            fly_hover_power_w=layout.params.hover_power_w,
        )
        res.sensor = sensor
        results.append(res)
        trajectories[sensor] = (res.waypoints, res.durations_s)
    ev = evaluate_refined_route(
        layout, trips, trajectories, radius_m=radius_m, v_max_mps=v_max_mps, data_rtol=opts.data_rtol
    )
    if not ev.ok:
        raise RefinementError("the refined route fails the checker: " + "; ".join(ev.failures))
    k = len(layout.sensors_xy)
    before = objective_constant + energy_weight * energy_before_j + aoi_sum_weight * avg_aoi_before_s * k
    after = objective_constant + energy_weight * ev.energy_j + aoi_sum_weight * ev.aoi_sum_s
    return RouteRefinement(
        trips=[list(map(int, t)) for t in trips],
        passes=results,
        energy_before_j=energy_before_j,
        avg_aoi_before_s=avg_aoi_before_s,
        energy_after_j=ev.energy_j,
        avg_aoi_after_s=ev.avg_aoi_s,
        objective_before=before,
        objective_after=after,
        wall_time_s=time.perf_counter() - start,
        compile_time_s=sum(p.compile_time_s for p in results),
        solve_time_s=sum(p.solve_time_s for p in results),
        radius_m=radius_m,
        v_max_mps=v_max_mps,
        extra={
            "sensor_aoi_after_s": list(ev.sensor_aoi_s),
            "pass_energy_j": ev.pass_energy_j,
            "leg_energy_j": ev.leg_energy_j,
            "pass_time_s": ev.pass_time_s,
            "leg_time_s": ev.leg_time_s,
        },
    )
