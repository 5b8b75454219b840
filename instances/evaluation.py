"""The independent solution checker: trips -> feasibility, energy, Age of Information, objective.

It knows nothing of any formulation or solver. AoI follows the paper's recursive definition (5)-(6)
(the age of the last sensor of a trip is the time of its arc to the depot; each earlier sensor adds
the time of its own outgoing arc), not the arc-weight identity (7) that the MILPs use, so that the
two are checked against each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uavbench.instances.instance import Instance

Trips = list[list[int]]


class SolutionError(ValueError):
    """The trips do not form a solution of the instance (a sensor missed, repeated, or unknown)."""


@dataclass(frozen=True)
class Weights:
    """Objective a * energy + b * (sum of sensor AoIs) + constant.

    The paper's P3 coefficients are C^E = a E and C^T = b T on the flow y (whose arc weights sum to
    the AoI total by eq. (7)); the lambda scalarisation P2 also has a constant.
    """

    energy: float
    aoi_sum: float
    constant: float = 0.0

    def __post_init__(self) -> None:
        for name in ("energy", "aoi_sum", "constant"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"objective weight {name} must be finite, got {value}")
        if self.energy < 0 or self.aoi_sum < 0:
            raise ValueError("objective weights must be >= 0")
        if self.energy == 0 and self.aoi_sum == 0:
            raise ValueError("at least one objective weight must be positive")

    def cost(self, energy_j: float, aoi_sum_s: float) -> float:
        """The weighted part without the constant (always >= 0): what solvers compare."""
        return self.energy * energy_j + self.aoi_sum * aoi_sum_s

    def value(self, energy_j: float, aoi_sum_s: float) -> float:
        return self.constant + self.cost(energy_j, aoi_sum_s)


@dataclass(frozen=True)
class Evaluation:
    trips: Trips
    energy_j: float
    aoi_sum_s: float
    sensor_aoi_s: tuple[float, ...]  # index s-1 holds sensor s

    @property
    def avg_aoi_s(self) -> float:
        return self.aoi_sum_s / len(self.sensor_aoi_s)


def normalise_trips(instance: Instance, trips: Sequence[Sequence[int]]) -> Trips:
    """Check that every sensor is visited exactly once; return the trips as plain int lists."""
    k = instance.num_sensors
    seen: dict[int, int] = {}
    out: Trips = []
    for t, trip in enumerate(trips):
        if len(trip) == 0:
            raise SolutionError(f"trip {t} is empty")
        clean: list[int] = []
        for s in trip:
            if isinstance(s, bool) or int(s) != s:
                raise SolutionError(f"trip {t} holds {s!r}, not a sensor id")
            sid = int(s)
            if not 1 <= sid <= k:
                raise SolutionError(f"trip {t} visits {sid}, but sensors are 1..{k}")
            if sid in seen:
                raise SolutionError(f"sensor {sid} is visited twice (trips {seen[sid]} and {t})")
            seen[sid] = t
            clean.append(sid)
        out.append(clean)
    missing = sorted(set(range(1, k + 1)) - set(seen))
    if missing:
        raise SolutionError(f"sensors {missing} are never visited")
    return out


def evaluate(instance: Instance, trips: Sequence[Sequence[int]]) -> Evaluation:
    """Recompute energy and AoI of a set of trips from the arc matrices alone."""
    clean = normalise_trips(instance, trips)
    t_mat, e_mat = instance.time_s, instance.energy_j
    energy = 0.0
    aoi = np.zeros(instance.num_sensors)
    for trip in clean:
        stops = [0, *trip, 0]
        for a, b in zip(stops[:-1], stops[1:], strict=True):
            energy += float(e_mat[a, b])
        age = 0.0
        for pos in range(len(trip) - 1, -1, -1):
            here, after = trip[pos], stops[pos + 2]
            age += float(t_mat[here, after])
            aoi[here - 1] = age
    return Evaluation(trips=clean, energy_j=energy, aoi_sum_s=float(aoi.sum()), sensor_aoi_s=tuple(aoi.tolist()))


def relative_difference(a: float, b: float) -> float:
    """|a - b| relative to the larger magnitude (0 when both are 0)."""
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0 else abs(a - b) / scale
