"""The result of a front method: its points and what the method proved (shared by every method)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from uavbench.instances.evaluation import Trips


@dataclass
class FrontPoint:
    energy_j: float
    avg_aoi_s: float
    aoi_sum_s: float
    trips: Trips
    #: for weighted-sum points: the grid lambdas whose solve returned this point
    lambdas: list[float] = field(default_factory=list)
    #: seconds from the method's start to this point (anytime curves); None where not tracked
    found_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Front:
    method: str
    formulation: str
    solver: str
    instance: str
    num_sensors: int
    mode: str
    #: true only when the method proved that the points are the whole front
    complete: bool
    #: "exact" (complete), "finished" (weighted sum: every lambda solved), "time_limit", "error"
    status: str
    time_s: float
    points: list[FrontPoint]
    solves: int = 0
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    #: certified fronts: vertices [energy J, average AoI s] of the lower bound set, and the
    #: relative hypervolume gap between it and the points (None where a method has none)
    lower_bound_set: list[list[float]] | None = None
    hv_gap: float | None = None

    def objective_array(self) -> np.ndarray:
        """(n, 2) array of (energy J, average AoI s), sorted by energy."""
        return np.array([(p.energy_j, p.avg_aoi_s) for p in self.points], dtype=float).reshape(-1, 2)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["points"] = [p.to_dict() for p in self.points]
        for key in ("lower_bound_set", "hv_gap"):
            if out[key] is None:
                del out[key]
        return out
