"""Starting trajectories of the SCA: the authors' chord, fly-hover as a discretised trajectory, and
the tuned fly-hover path (with or without a loop at the sensor) at its best leg speed."""

from __future__ import annotations

import math

import numpy as np

from uavbench.formulations.refinement.discretisation import Discretisation, polyline_resample
from uavbench.formulations.refinement.physics import MBIT, Rate, true_objective
from uavbench.instances.trajectory import (
    MAX_SPEED_MPS,
    PassSpec,
)

INITIALS = ("fly-hover-tuned", "fly-hover", "straight")


def initial_straight(spec: PassSpec, disc: Discretisation, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The authors' start: the chord entry -> exit, equally spaced, flown at ``speed``."""
    e, x = np.asarray(spec.entry_xy), np.asarray(spec.exit_xy)
    full = e + np.linspace(0.0, 1.0, disc.segments + 1)[:, None] * (x - e)
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = np.maximum(lengths / speed, 1e-3)
    return full, durations


def initial_fly_hover(spec: PassSpec, disc: Discretisation, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Fly-hover as a discretised trajectory: entry -> sensor at ``speed`` on segments of at most
    delta_max, zero-length hover segments at the sensor for whatever data is still missing, then
    sensor -> exit. It is feasible whenever both legs fit (at most d_th each)."""
    e, w, x = (np.asarray(p, dtype=float) for p in (spec.entry_xy, spec.sensor_xy, spec.exit_xy))
    d_in, d_out = float(np.linalg.norm(w - e)), float(np.linalg.norm(x - w))
    n_in = max(1, math.ceil(d_in / disc.delta_max_m - 1e-9))
    n_out = max(1, math.ceil(d_out / disc.delta_max_m - 1e-9))
    n_hover = disc.segments - n_in - n_out
    if n_hover < 1:  # legs too long for the grid: fall back to the chord
        return initial_straight(spec, disc, speed)
    leg_in = e + np.linspace(0.0, 1.0, n_in + 1)[:, None] * (w - e)
    leg_out = w + np.linspace(0.0, 1.0, n_out + 1)[:, None] * (x - w)
    full = np.vstack([leg_in, np.repeat(w[None, :], n_hover, axis=0), leg_out[1:]])
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = lengths / speed
    rate = Rate(spec)
    mid = 0.5 * (full[1:] + full[:-1]) - w
    flown = float(np.sum(durations * rate.value(np.sum(mid**2, axis=1)))) * MBIT
    hover_s = max(spec.data_bits - flown, 0.0) / (float(rate.value(np.array(0.0))) * MBIT)
    hover = lengths == 0
    durations[hover] = max(hover_s, 1e-3) / int(hover.sum())
    return full, durations


def _v_polyline(spec: PassSpec, disc: Discretisation, loop: bool) -> np.ndarray | None:
    """entry -> sensor -> exit; with ``loop``, laps of a small regular hexagon through the sensor
    (side between delta_max / 2 and delta_max) are inserted at the sensor so that the path uses the whole length cap
    N delta_max: a longer path lets the UAV fly nearer its most economical speed, and staying next
    to the sensor keeps the rate at its maximum. None when the path would not fit the cap."""
    e, w, x = (np.asarray(p, dtype=float) for p in (spec.entry_xy, spec.sensor_xy, spec.exit_xy))
    length = float(np.linalg.norm(w - e) + np.linalg.norm(x - w))
    cap = disc.max_length_m * (1 - 1e-6)
    if length > cap:
        return None
    if not loop:
        return np.vstack([e, w, x])
    extra = cap - length
    if extra < 6 * disc.delta_max_m:  # not one lap of sides >= delta_max / 2: the SCA grows the rest
        return None
    edges = 6 * math.ceil(extra / (6 * disc.delta_max_m))
    side = extra / edges  # in [delta_max / 2, delta_max]
    if side > spec.radius_m / 2:
        return None
    heading = w - e if np.linalg.norm(w - e) > 0 else x - w
    if np.linalg.norm(heading) == 0:
        heading = np.array([1.0, 0.0])
    heading = heading / np.linalg.norm(heading)
    angles = np.arange(1, edges + 1) * (math.pi / 3)
    # a hexagon of side `side` starting and ending at w, first edge along the heading
    steps = side * np.column_stack([np.cos(angles - math.pi / 3), np.sin(angles - math.pi / 3)])
    rot = np.array([[heading[0], -heading[1]], [heading[1], heading[0]]])
    ring = w + np.cumsum(steps @ rot.T, axis=0)
    return np.vstack([e, w, ring, x])


def initial_v_path(
    spec: PassSpec, disc: Discretisation, speed: float, loop: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The fly-hover path entry -> sensor -> exit (optionally with a loop at the sensor, see
    :func:`_v_polyline`) resampled onto N equal segments, so that no segment has zero length (the
    linearisations could not grow it: P'(0) = 0), flown at ``speed``, with the time still needed for
    the data spent on the segment nearest the sensor."""
    poly = _v_polyline(spec, disc, loop)
    if poly is None:
        return initial_straight(spec, disc, speed)
    w = np.asarray(spec.sensor_xy, dtype=float)
    full = polyline_resample(poly, disc.segments)
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = np.maximum(lengths / speed, 1e-6)
    rate = Rate(spec)
    x2 = np.sum((0.5 * (full[1:] + full[:-1]) - w) ** 2, axis=1)
    r = rate.value(x2) * MBIT
    missing = spec.data_bits - float(np.sum(durations * r))
    near = int(np.argmin(x2))
    if missing > 0:
        durations[near] += missing / r[near]
    return full, durations


def initial_tuned(spec: PassSpec, disc: Discretisation) -> tuple[np.ndarray, np.ndarray, dict[str, object]]:
    """The better of the V path and the V path with a loop, each at the leg speed that minimises
    the true pass objective (a scalar search over the speed)."""
    from scipy.optimize import minimize_scalar

    best: tuple[float, np.ndarray, np.ndarray, dict[str, object]] | None = None
    for loop in (False, True):
        if _v_polyline(spec, disc, loop) is None:
            continue

        def cost(v: float, loop: bool = loop) -> float:
            full, durations = initial_v_path(spec, disc, v, loop)
            return true_objective(spec, full, durations)

        found = minimize_scalar(cost, bounds=(0.5, spec.v_max_mps), method="bounded", options={"xatol": 1e-3})
        if best is None or found.fun < best[0]:
            full, durations = initial_v_path(spec, disc, float(found.x), loop)
            best = (float(found.fun), full, durations, {"loop": loop, "leg_speed_mps": float(found.x)})
    if best is None:
        full, durations = initial_straight(spec, disc, MAX_SPEED_MPS / 2)
        return full, durations, {"loop": False, "leg_speed_mps": None, "fallback": "straight"}
    return best[1], best[2], best[3]
