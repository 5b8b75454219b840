"""The instance: K sensors and a depot, as arc time and energy matrices (and, optionally, the map).

An instance is what every formulation reads: ``time_s[i, j]`` and ``energy_j[i, j]`` for the arc from
i to j, index 0 the depot. The physical description (positions, data sizes, UAV parameters) is kept
when the instance was generated from it, so that trajectory refinement and plots can use it; an
instance given only as matrices is just as valid for routing.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import dataclass, field

import numpy as np

from uavbench.instances.physics import UAVParams, arc_matrices

#: largest arc time (s) or energy (J) accepted: far above any real flight (a 1000 m square gives arcs
#: of tens of seconds and kilojoules), and small enough that every weighted cost of an instance stays
#: finite and below a MILP solver's "infinity" (README "Instance files")
MAX_ARC_VALUE = 1e9


class InstanceError(ValueError):
    """A malformed or inconsistent instance; the message names the problem in one line."""


class TriangleInequalityWarning(UserWarning):
    """T or E breaks the triangle inequality (the paper's extreme points assume it)."""


@dataclass(frozen=True)
class PhysicalLayout:
    """Where the depot and sensors are, how much each sensor uploads, and the UAV's parameters."""

    depot_xy: np.ndarray  # shape (2,)
    sensors_xy: np.ndarray  # shape (K, 2)
    data_bits: np.ndarray  # shape (K,)
    params: UAVParams = field(default_factory=UAVParams)

    def arc_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        return arc_matrices(self.depot_xy, self.sensors_xy, self.data_bits, self.params)


@dataclass(frozen=True)
class Instance:
    """Arc matrices of one routing instance; build with :func:`make_instance` to validate."""

    time_s: np.ndarray
    energy_j: np.ndarray
    name: str = "instance"
    layout: PhysicalLayout | None = None

    @property
    def num_sensors(self) -> int:
        return int(self.time_s.shape[0]) - 1

    @property
    def sensors(self) -> range:
        return range(1, self.num_sensors + 1)

    def content_hash(self) -> str:
        """SHA-256 of the arc matrices (what a solver sees), rounded to 12 significant digits."""
        payload = json.dumps(
            {
                "time_s": [[float(f"{v:.12g}") for v in row] for row in self.time_s.tolist()],
                "energy_j": [[float(f"{v:.12g}") for v in row] for row in self.energy_j.tolist()],
            },
            separators=(",", ":"),
        )
        return hashlib.sha256(payload.encode()).hexdigest()


def _as_matrix(name: str, value: object) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise InstanceError(f"'{name}' must be a square list of lists of numbers")
    rows = list(value)
    if not rows:
        raise InstanceError(f"'{name}' is empty: it needs (K+1)x(K+1) entries with K >= 1")
    width = None
    for r, row in enumerate(rows):
        if not isinstance(row, (list, tuple, np.ndarray)):
            raise InstanceError(f"'{name}' row {r} is not a list of numbers")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InstanceError(f"'{name}' row {r} has {len(row)} entries, row 0 has {width}")
        for c, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise InstanceError(f"'{name}'[{r}][{c}] is not a number: {v!r}")
    matrix = np.asarray(rows, dtype=float)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise InstanceError(f"'{name}' is not square: {matrix.shape[0]} rows of {matrix.shape[1]}")
    return matrix


def _check_arcs(name: str, matrix: np.ndarray) -> None:
    off = ~np.eye(matrix.shape[0], dtype=bool)
    bad = off & ~np.isfinite(matrix)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InstanceError(f"'{name}'[{r}][{c}] is {matrix[r, c]}: arc values must be finite")
    negative = off & (matrix < 0)
    if negative.any():
        r, c = np.argwhere(negative)[0]
        raise InstanceError(f"'{name}'[{r}][{c}] = {matrix[r, c]} is negative: arc values must be >= 0")
    large = off & (matrix > MAX_ARC_VALUE)
    if large.any():
        r, c = np.argwhere(large)[0]
        raise InstanceError(
            f"'{name}'[{r}][{c}] = {matrix[r, c]:g} is out of range: arc values must lie in [0, {MAX_ARC_VALUE:g}]"
        )


#: bytes of the (rows, K+1, K+1) scratch block of :func:`triangle_violation` (cache-sized: fastest)
_TRIANGLE_BLOCK_BYTES = 32 * 1024 * 1024


def triangle_violation(matrix: np.ndarray, rtol: float = 1e-9) -> tuple[int, int, int, float] | None:
    """The worst (i, k, j, excess) with m[i,j] > m[i,k] + m[k,j], or None if none.

    O(n^2) memory: a few rows i at a time, ``min over k of m[i,k] + m[k,j]`` (k not i or j) gives each
    pair's worst excess; the winning row is then replayed to name its k. Ties go to the smallest
    (i, k, j) in that order, as a full (n, n, n) search would."""
    n = matrix.shape[0]
    m = np.array(matrix, dtype=float)
    np.fill_diagonal(m, 0.0)
    if n < 3:
        return None
    idx = np.arange(n)
    rows = max(1, min(n, _TRIANGLE_BLOCK_BYTES // (8 * n * n)))
    scratch = np.empty((rows, n, n))
    best_value, best_row = -np.inf, -1
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        b = np.arange(stop - start)
        via = scratch[: stop - start]
        np.add(m[start:stop, :, None], m[None, :, :], out=via)  # via[b, k, j] = m[i,k] + m[k,j]
        via[b, idx[start:stop], :] = np.inf  # k == i
        via[:, idx, idx] = np.inf  # k == j
        excess = m[start:stop] - via.min(axis=1)
        excess[b, idx[start:stop]] = -np.inf  # j == i
        row = int(np.argmax(excess.max(axis=1)))
        if excess[row].max() > best_value:
            best_value, best_row = float(excess[row].max()), start + row
    if not best_value > rtol * max(1.0, float(np.abs(m).max())):
        return None
    i = best_row
    via = m[i, :, None] + m  # via[k, j] for this i
    via[i, :] = np.inf
    via[idx, idx] = np.inf
    row_excess = m[i][None, :] - via
    row_excess[:, i] = -np.inf
    k, j = np.unravel_index(int(np.argmax(row_excess)), row_excess.shape)
    return int(i), int(k), int(j), float(row_excess[k, j])


def make_instance(
    time_s: object,
    energy_j: object,
    name: str = "instance",
    layout: PhysicalLayout | None = None,
    warn_triangle: bool = True,
) -> Instance:
    """Validate arc matrices and return an :class:`Instance` (diagonals are set to 0 and ignored)."""
    t = _as_matrix("time_s", time_s)
    e = _as_matrix("energy_j", energy_j)
    if t.shape != e.shape:
        raise InstanceError(f"'time_s' is {t.shape[0]}x{t.shape[1]} but 'energy_j' is {e.shape[0]}x{e.shape[1]}")
    if t.shape[0] < 2:
        raise InstanceError("an instance needs K >= 1 sensors: matrices must be at least 2x2")
    _check_arcs("time_s", t)
    _check_arcs("energy_j", e)
    np.fill_diagonal(t, 0.0)
    np.fill_diagonal(e, 0.0)
    if layout is not None and len(layout.sensors_xy) != t.shape[0] - 1:
        raise InstanceError(
            f"the layout has {len(layout.sensors_xy)} sensors but the matrices are for {t.shape[0] - 1}"
        )
    if warn_triangle:
        for label, m in (("time_s", t), ("energy_j", e)):
            found = triangle_violation(m)
            if found is not None:
                i, k, j, excess = found
                warnings.warn(
                    f"'{label}' breaks the triangle inequality ({i}->{j} exceeds {i}->{k}->{j} by "
                    f"{excess:.6g}); the star and TSP extremes of the paper need not be the extremes here",
                    TriangleInequalityWarning,
                    stacklevel=2,
                )
    t.setflags(write=False)
    e.setflags(write=False)
    return Instance(time_s=t, energy_j=e, name=name, layout=layout)


def instance_from_layout(layout: PhysicalLayout, name: str = "instance") -> Instance:
    """Build the arc matrices of a physical layout by eqs. (3)-(4)."""
    k = len(layout.sensors_xy)
    if k < 1:
        raise InstanceError("an instance needs K >= 1 sensors")
    if np.asarray(layout.data_bits).shape != (k,):
        raise InstanceError(f"'data_bits' must have one entry per sensor ({k})")
    if not np.all(np.isfinite(layout.data_bits)) or np.any(np.asarray(layout.data_bits) < 0):
        raise InstanceError("'data_bits' must be finite and >= 0")
    if not np.all(np.isfinite(layout.sensors_xy)) or not np.all(np.isfinite(layout.depot_xy)):
        raise InstanceError("positions must be finite numbers")
    t, e = layout.arc_matrices()
    return make_instance(t, e, name=name, layout=layout, warn_triangle=False)
