"""Quality of an approximate energy-AoI front against the exact one, with moocore's indicators.

Normalisation and reference point (the rule)
--------------------------------------------
Both objectives are rescaled by the instance's *lexicographic extremes*, which are the two ends of
its exact front: (E_min, A_max) = minimum energy, then minimum average AoI among those, and
(E_max, A_min) = minimum average AoI, then minimum energy among those::

    e' = (E - E_min) / (E_max - E_min)        a' = (A - A_min) / (A_max - A_min)

so the exact front runs from (0, 1) to (1, 0). The hypervolume reference point is (1.1, 1.1) in
these units, i.e. (E_max + 0.1 (E_max - E_min), A_max + 0.1 (A_max - A_min)) in joules and
seconds: fixed per instance, independent of the method being judged, and strictly worse than every
front point so that the extremes count. IGD+ and the additive epsilon indicator are computed in the
same normalised units (so they are fractions of the front's range), against the exact front as
the reference set.

The indicators themselves come from moocore (``hypervolume``, ``igd_plus``,
``epsilon_additive``); only the bookkeeping (normalising, matching points) is done here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import moocore
import numpy as np

#: reference point in normalised units
REFERENCE_POINT = (1.1, 1.1)
#: two points are the same front point when both objectives agree to this relative tolerance
MATCH_RTOL = 1e-6


@dataclass(frozen=True)
class Extremes:
    """The lexicographic extremes of a front, in joules and seconds (average AoI)."""

    e_min: float
    a_max: float
    e_max: float
    a_min: float

    @classmethod
    def of_front(cls, exact: np.ndarray) -> Extremes:
        """Read from an exact front: its minimum-energy and minimum-AoI ends."""
        pts = _as_points(exact)
        if len(pts) == 0:
            raise ValueError("an empty front has no extremes")
        lo = pts[np.lexsort((pts[:, 1], pts[:, 0]))[0]]
        hi = pts[np.lexsort((pts[:, 0], pts[:, 1]))[0]]
        return cls(e_min=float(lo[0]), a_max=float(lo[1]), e_max=float(hi[0]), a_min=float(hi[1]))

    def normalise(self, points: np.ndarray) -> np.ndarray:
        pts = _as_points(points)
        de = (self.e_max - self.e_min) or 1.0
        da = (self.a_max - self.a_min) or 1.0
        return np.column_stack([(pts[:, 0] - self.e_min) / de, (pts[:, 1] - self.a_min) / da])

    def reference_point(self) -> tuple[float, float]:
        """The hypervolume reference point in joules and seconds."""
        de, da = self.e_max - self.e_min, self.a_max - self.a_min
        rx, ry = REFERENCE_POINT
        return (self.e_min + rx * de, self.a_min + ry * da)


@dataclass(frozen=True)
class FrontQuality:
    points: int  # non-dominated points of the approximation
    exact_points: int
    recovered: int  # exact points the approximation contains
    share_recovered: float
    hypervolume: float  # normalised units
    exact_hypervolume: float
    hypervolume_ratio: float  # hypervolume / exact hypervolume
    igd_plus: float
    epsilon_additive: float

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _as_points(points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"a front is an (n, 2) array of (energy, average AoI), got shape {arr.shape}")
    return arr


def nondominated(points: np.ndarray) -> np.ndarray:
    """The non-dominated points (duplicates kept once), by moocore."""
    pts = _as_points(points)
    if len(pts) == 0:
        return pts
    pts = np.unique(pts, axis=0)
    return np.asarray(moocore.filter_dominated(pts))


def count_matches(approx: np.ndarray, exact: np.ndarray, rtol: float = MATCH_RTOL) -> int:
    """How many exact points appear in the approximation (both objectives within rtol)."""
    a, x = _as_points(approx), _as_points(exact)
    if len(a) == 0 or len(x) == 0:
        return 0
    close = np.isclose(x[:, None, 0], a[None, :, 0], rtol=rtol, atol=0) & np.isclose(
        x[:, None, 1], a[None, :, 1], rtol=rtol, atol=0
    )
    return int(close.any(axis=1).sum())


def hypervolume(points: np.ndarray, extremes: Extremes) -> float:
    """Hypervolume in normalised units with the reference point (1.1, 1.1)."""
    norm = extremes.normalise(points)
    inside = norm[(norm[:, 0] < REFERENCE_POINT[0]) & (norm[:, 1] < REFERENCE_POINT[1])]
    if len(inside) == 0:
        return 0.0
    return float(moocore.hypervolume(inside, ref=np.array(REFERENCE_POINT)))


def front_quality(approx: np.ndarray, exact: np.ndarray, extremes: Extremes | None = None) -> FrontQuality:
    """Indicators of an approximate front (energy J, average AoI s) against the exact front."""
    x = nondominated(exact)
    if len(x) == 0:
        raise ValueError("the exact front is empty")
    ext = extremes or Extremes.of_front(x)
    a = nondominated(approx)
    hv_x = hypervolume(x, ext)
    if len(a) == 0:
        return FrontQuality(0, len(x), 0, 0.0, 0.0, hv_x, 0.0, float("inf"), float("inf"))
    hv_a = hypervolume(a, ext)
    na, nx = ext.normalise(a), ext.normalise(x)
    recovered = count_matches(a, x)
    return FrontQuality(
        points=len(a),
        exact_points=len(x),
        recovered=recovered,
        share_recovered=recovered / len(x),
        hypervolume=hv_a,
        exact_hypervolume=hv_x,
        hypervolume_ratio=hv_a / hv_x if hv_x > 0 else float("nan"),
        igd_plus=float(moocore.igd_plus(na, ref=nx)),
        epsilon_additive=float(moocore.epsilon_additive(na, ref=nx)),
    )
