"""The lower bound set of an exact front cut short: exact where its proof closed, bounded where open.

Every point of the two-phase method (:mod:`uavbench.formulations.pareto_exact`) is a front point,
also on a time limit, and so are the ends of every pair it searched. Between two neighbouring
points a, b (by energy) the proof either closed the stretch (no other front point lies there:
every pair covering it was split or closed) or left it open (it overlaps a pair still open).

* A closed stretch adds the staircase a, (E_b, A_a), b: the region above it is exactly what a and b
  dominate there.
* An open stretch holds front points z with E_a < E_z < E_b and A_b < A_z < A_a only (a and b are
  front points), and every solution satisfies each recorded half-plane w.z >= value (the pairs'
  Lagrangian bounds and proven weighted optima, under "bounds" in the proof; with E >= E_min and
  A >= A_min they bound the convex hull from below, :func:`~uavbench.formulations.pareto_certified.lower_boundary`).
  The lower boundary there is max(A_b, env(E)), env that envelope.

The polyline is a lower bound set; with the points as upper set, ``hv_gap = (HV_L - HV_U) / HV_L``
in the units of the certified method (:mod:`uavbench.formulations.pareto_certified`: normalised by
the exact extremes, reference (1.1, 1.1)). A complete front has gap 0.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavbench.formulations.pareto_certified import hv_lower, hv_upper, lower_boundary

#: two energies within this (relative) are one (a pair's end and the same point in the front)
END_RTOL = 1e-9
#: a gap this close below zero is rounding
GAP_NOISE = 1e-9


@dataclass
class PartialFrontBound:
    """Vertices (E J, average AoI s) of the lower bound set, by energy, and the hypervolume gap."""

    vertices: list[tuple[float, float]]
    hv_gap: float
    hv_upper: float
    hv_lower: float
    open_stretches: int
    #: the normalisation (exact extremes: e_min, e_max, a_min, a_max in average AoI)
    norm: dict[str, float]


def _bounds(node: Any) -> Iterator[tuple[float, float, float]]:
    """Every [w_E, w_A, value] under a "bounds" key anywhere in a pair record."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "bounds" and isinstance(value, list):
                for b in value:
                    we, wa, v = (float(x) for x in b)
                    if we >= 0 and wa >= 0 and we + wa > 0 and np.isfinite(v):
                        yield we, wa, v
            else:
                yield from _bounds(value)
    elif isinstance(node, list):
        for item in node:
            yield from _bounds(item)


def proof_halfplanes(proof: dict[str, Any]) -> list[tuple[float, float, float]]:
    """The half-planes w.z >= value (z = (E, AoI sum)) the proof's pairs recorded."""
    return list(_bounds(proof.get("pairs", [])))


def open_ranges(proof: dict[str, Any]) -> list[tuple[float, float]]:
    """Energy ranges (E_left, E_right) of the pairs the proof left open."""
    return [(float(p["left"][0]), float(p["right"][0])) for p in proof.get("pairs", []) if p.get("outcome") == "open"]


def _envelope(halfplanes: Sequence[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    verts = lower_boundary(halfplanes)
    return np.array([v[0] for v in verts]), np.array([v[1] for v in verts])


def _open_stretch(
    a: tuple[float, float], b: tuple[float, float], env_e: np.ndarray, env_a: np.ndarray
) -> list[tuple[float, float]]:
    """Vertices of max(A_b, env(E)) over [E_a, E_b] (clipped at A_a), ending at b."""
    xs = {a[0], b[0], *(float(x) for x in env_e if a[0] < x < b[0])}
    # where the envelope (decreasing, piecewise linear) crosses A_b
    for i in range(len(env_e) - 1):
        (x0, y0), (x1, y1) = (env_e[i], env_a[i]), (env_e[i + 1], env_a[i + 1])
        if (y0 - b[1]) * (y1 - b[1]) < 0:
            x = float(x0 + (x1 - x0) * (y0 - b[1]) / (y0 - y1))
            if a[0] < x < b[0]:
                xs.add(x)
    out = []
    for x in sorted(xs):
        y = min(max(b[1], float(np.interp(x, env_e, env_a))), a[1])
        out.append((x, y))
    out[-1] = b
    return out


def partial_front_bound(
    points: Sequence[tuple[float, float]], proof: dict[str, Any], num_sensors: int
) -> PartialFrontBound | None:
    """The lower bound set and hypervolume gap of the points (E, AoI sum) of a two-phase front
    under its proof (module docstring); None unless both extremes were found."""
    ext = proof.get("extremes", {})
    if "energy" not in ext or "aoi" not in ext or not points:
        return None
    lo = tuple(float(x) for x in ext["energy"]["point"])
    hi = tuple(float(x) for x in ext["aoi"]["point"])
    pts = sorted((float(e), float(a)) for e, a in points)
    halfplanes = [(1.0, 0.0, lo[0]), (0.0, 1.0, hi[1]), *proof_halfplanes(proof)]
    env_e, env_a = _envelope(halfplanes)
    opens = open_ranges(proof)
    verts: list[tuple[float, float]] = [pts[0]]
    stretches = 0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        tol = END_RTOL * max(abs(b[0]), 1.0)
        if any(lo_e < b[0] - tol and a[0] + tol < hi_e for lo_e, hi_e in opens):
            verts += _open_stretch(a, b, env_e, env_a)
            stretches += 1
        else:
            verts += [(b[0], a[1]), b]
    k = float(num_sensors)
    norm = {"e_min": lo[0], "e_max": hi[0], "a_min": hi[1] / k, "a_max": lo[1] / k}
    avg = [(e, a / k) for e, a in verts]
    hv_u = hv_upper(np.array([(e, a / k) for e, a in pts]), norm)
    hv_l = hv_lower(avg, norm)
    return PartialFrontBound(avg, relative_gap(hv_l, hv_u), hv_u, hv_l, stretches, norm)


def relative_gap(hv_lower: float, hv_upper: float) -> float:
    """(HV_L - HV_U) / HV_L, 0 for an empty lower set; float noise just below 0 (a closed front,
    whose lower set is its own staircase) reads 0."""
    gap = (hv_lower - hv_upper) / hv_lower if hv_lower > 0 else 0.0
    return 0.0 if -GAP_NOISE < gap < 0 else gap
