"""The path discretisation of a pass: N segments of at most delta_max metres, and resampling a
trajectory onto another number of segments (by arc length)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavbench.instances.trajectory import (
    COVERAGE_RADIUS_M,
)


@dataclass(frozen=True)
class Discretisation:
    """N segments of at most delta_max metres (the path is at most N * delta_max long)."""

    segments: int
    delta_max_m: float

    def __post_init__(self) -> None:
        if self.segments < 2:
            raise ValueError(f"a pass needs at least 2 segments, got {self.segments}")
        if not self.delta_max_m > 0:
            raise ValueError(f"delta_max must be positive, got {self.delta_max_m}")

    @classmethod
    def paper(cls, radius_m: float = COVERAGE_RADIUS_M, delta_max_m: float = 1.0) -> Discretisation:
        """M = 2 d_th / delta_max interior waypoints, N = M + 1 segments."""
        return cls(int(round(2 * radius_m / delta_max_m)) + 1, delta_max_m)

    @property
    def max_length_m(self) -> float:
        return self.segments * self.delta_max_m

    def to_dict(self) -> dict[str, object]:
        return {
            "segments": self.segments,
            "interior_waypoints": self.segments - 1,
            "delta_max_m": self.delta_max_m,
            "max_path_length_m": self.max_length_m,
            "rate_rule": "midpoint",
        }


def polyline_resample(points: np.ndarray, segments: int) -> np.ndarray:
    """segments + 1 points equally spaced by arc length along a polyline."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] == 0:
        return np.repeat(points[:1], segments + 1, axis=0)
    target = np.linspace(0.0, cum[-1], segments + 1)
    keep = np.concatenate([[True], seg > 0])
    xs, pts = cum[keep], points[keep]
    return np.column_stack([np.interp(target, xs, pts[:, 0]), np.interp(target, xs, pts[:, 1])])


def resample_trajectory(full: np.ndarray, durations: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """The same motion on ``segments`` segments of equal length: positions by arc length, durations
    from the time at which the original trajectory reaches each arc length (hover time on a
    zero-length segment is given to the new segment that contains its position)."""
    seg = np.linalg.norm(np.diff(full, axis=0), axis=1)
    cum_s = np.concatenate([[0.0], np.cumsum(seg)])
    new_full = polyline_resample(full, segments)
    if cum_s[-1] == 0:
        return new_full, np.full(segments, float(np.sum(durations)) / segments)
    target = np.linspace(0.0, cum_s[-1], segments + 1)
    t_cum = np.zeros(segments + 1)
    # time at which arc length s is reached, counting the hovers before s
    start_t = np.concatenate([[0.0], np.cumsum(durations)])
    for j, s in enumerate(target):
        if j == 0:
            continue
        if j == segments:
            t_cum[j] = start_t[-1]
            continue
        m = int(np.searchsorted(cum_s, s, side="right") - 1)
        m = min(max(m, 0), len(seg) - 1)
        while m < len(seg) - 1 and seg[m] == 0:
            m += 1
        frac = 0.0 if seg[m] == 0 else (s - cum_s[m]) / seg[m]
        t_cum[j] = start_t[m] + min(max(frac, 0.0), 1.0) * durations[m]
    return new_full, np.maximum(np.diff(t_cum), 1e-6)
