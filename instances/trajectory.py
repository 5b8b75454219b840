"""Trajectories that communicate while flying (section IV of the paper): the pass, its checker, routes.

A *pass* is the UAV's flight across the coverage disc of one sensor (radius d_th, 50 m): it starts at
an entry point, ends at an exit point, stays inside the disc, never exceeds V_max, and must upload
the sensor's D bits at the rate R(q) of eq. (8) while it flies. A trajectory is given as waypoints
q_0..q_N (metres) and the durations T_0..T_{N-1} of the straight segments between them, each flown at
constant speed ``|q_{m+1} - q_m| / T_m`` (a segment of length 0 is a hover).

Everything here is recomputed from the waypoints and durations alone; it knows nothing of how they
were found (the successive convex approximation lives in ``uavbench.formulations.refinement``):

* :func:`verify_pass` recomputes data collected (the exact integral of R along each straight segment
  by Gauss-Legendre quadrature, and the one-point midpoint rule for comparison), maximum speed,
  maximum distance from the sensor, the endpoint errors, the propulsion energy with the exact power
  formula (2) at each segment's speed, the flight time, and the pass objective.
* :func:`pass_endpoints` places the entry and exit points of every pass of a trip where the route's
  straight segments cross the discs (the paper's q^I and q^F), including overlapping discs and discs
  that contain the depot.
* :func:`evaluate_refined_route` recomputes a whole route's energy and Age of Information when its
  passes are replaced by trajectories and the rest is flown straight at the instance's speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from uavbench.instances.instance import PhysicalLayout
from uavbench.instances.physics import RotorcraftPower, UAVParams

#: Table I: coverage radius d_th and maximum speed V_max
COVERAGE_RADIUS_M = 50.0
MAX_SPEED_MPS = 30.0

#: quadrature nodes per segment for the exact data integral (degree 2n-1 exactness)
_GAUSS_NODES = 6


class TrajectoryError(ValueError):
    """Waypoints and durations that are not a trajectory (wrong shapes, NaN, negative durations)."""


@dataclass(frozen=True)
class PassSpec:
    """One pass over one sensor: geometry, physics, limits and the pass objective's two weights.

    The pass objective is ``time_weight * (flight time) + energy_weight * (propulsion energy)``.
    """

    sensor_xy: tuple[float, float]
    entry_xy: tuple[float, float]
    exit_xy: tuple[float, float]
    data_bits: float
    params: UAVParams = field(default_factory=UAVParams)
    radius_m: float = COVERAGE_RADIUS_M
    v_max_mps: float = MAX_SPEED_MPS
    time_weight: float = 0.0
    energy_weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("sensor_xy", "entry_xy", "exit_xy"):
            value = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).reshape(-1))
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                raise TrajectoryError(f"{name} must be two finite numbers")
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.data_bits) and self.data_bits >= 0):
            raise TrajectoryError(f"data_bits must be finite and >= 0, got {self.data_bits}")
        if not (self.radius_m > 0 and self.v_max_mps > 0):
            raise TrajectoryError("radius_m and v_max_mps must be positive")
        if not (self.time_weight >= 0 and self.energy_weight >= 0) or not (
            math.isfinite(self.time_weight) and math.isfinite(self.energy_weight)
        ):
            raise TrajectoryError("the pass objective's weights must be finite and >= 0")
        for name in ("entry_xy", "exit_xy"):
            gap = math.dist(getattr(self, name), self.sensor_xy)
            if gap > self.radius_m * (1 + 1e-9) + 1e-9:
                raise TrajectoryError(f"{name} lies {gap:.6g} m from the sensor, outside the {self.radius_m:g} m disc")

    def objective(self, time_s: float, energy_j: float) -> float:
        return self.time_weight * time_s + self.energy_weight * energy_j


def snr_constant(params: UAVParams) -> float:
    """gamma = P_t rho_0 / sigma^2 (so that SNR = gamma / (H^2 + d^2))."""
    noise_w = 10.0 ** (params.noise_power_dbm / 10.0) / 1000.0
    gain = 10.0 ** (params.reference_gain_db / 10.0)
    return params.transmit_power_w * gain / noise_w


def rate_bps(params: UAVParams, horizontal_distance_sq: np.ndarray | float) -> np.ndarray:
    """R(q) of eq. (8) in bit/s, as a function of the squared horizontal distance to the sensor."""
    d2 = np.asarray(horizontal_distance_sq, dtype=float)
    return params.bandwidth_hz * np.log2(1.0 + snr_constant(params) / (params.altitude_m**2 + d2))


def _as_trajectory(waypoints: object, durations: object) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(waypoints, dtype=float)
    t = np.asarray(durations, dtype=float).reshape(-1)
    if q.ndim != 2 or q.shape[1] != 2 or q.shape[0] < 2:
        raise TrajectoryError(f"waypoints must be an (N+1) x 2 array with N >= 1, got shape {q.shape}")
    if t.shape[0] != q.shape[0] - 1:
        raise TrajectoryError(f"{q.shape[0]} waypoints need {q.shape[0] - 1} durations, got {t.shape[0]}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise TrajectoryError("waypoints and durations must be finite")
    return q, t


def segment_lengths(waypoints: object) -> np.ndarray:
    q = np.asarray(waypoints, dtype=float)
    return np.linalg.norm(np.diff(q, axis=0), axis=1)


def propulsion_energy_j(rotor: RotorcraftPower, waypoints: object, durations: object) -> np.ndarray:
    """Energy of each segment, T_m * P(|dq_m| / T_m) with the exact power formula (2)."""
    q, t = _as_trajectory(waypoints, durations)
    lengths = segment_lengths(q)
    out = np.zeros(len(t))
    for m, (length, dur) in enumerate(zip(lengths, t, strict=True)):
        if dur > 0:
            out[m] = dur * rotor.power_w(length / dur)
        elif length > 0:
            out[m] = math.inf
    return out


def data_bits_exact(params: UAVParams, sensor_xy: object, waypoints: object, durations: object) -> float:
    """The data uploaded along the trajectory: sum over segments of T_m * mean of R on the segment
    (constant speed on a straight segment), by Gauss-Legendre quadrature."""
    q, t = _as_trajectory(waypoints, durations)
    w = np.asarray(sensor_xy, dtype=float)
    nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    frac = 0.5 * (nodes + 1.0)  # in (0, 1)
    a, b = q[:-1] - w, q[1:] - w
    points = a[:, None, :] + frac[None, :, None] * (b - a)[:, None, :]  # (N, nodes, 2)
    rates = rate_bps(params, np.sum(points**2, axis=2))
    mean_rate = 0.5 * rates @ weights
    return float(np.sum(t * mean_rate))


def data_bits_midpoint(params: UAVParams, sensor_xy: object, waypoints: object, durations: object) -> float:
    """The midpoint rule: each segment at the rate of its midpoint (the SCA's discretisation)."""
    q, t = _as_trajectory(waypoints, durations)
    mid = 0.5 * (q[:-1] + q[1:]) - np.asarray(sensor_xy, dtype=float)
    return float(np.sum(t * rate_bps(params, np.sum(mid**2, axis=1))))


@dataclass
class PassCheck:
    """What the checker recomputed for one pass, and which requirements failed."""

    ok: bool
    failures: list[str]
    segments: int
    time_s: float
    energy_j: float
    objective: float
    data_bits: float  # exact integral
    data_bits_midpoint: float
    data_required_bits: float
    max_speed_mps: float
    max_distance_m: float
    entry_error_m: float
    exit_error_m: float
    length_m: float
    max_segment_m: float

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def verify_pass(
    spec: PassSpec,
    waypoints: object,
    durations: object,
    *,
    data_rtol: float = 1e-5,
    speed_rtol: float = 1e-6,
    distance_tol_m: float = 1e-6,
    endpoint_tol_m: float = 1e-6,
    max_segment_m: float | None = None,
) -> PassCheck:
    """Recompute a pass from its waypoints and durations and check every requirement of (P9).

    ``data_rtol`` is the relative shortfall of the exact data integral that is tolerated: a
    trajectory optimised with the midpoint rule on 1 m segments is within about 1e-6 of it.
    ``max_segment_m`` (optional) also checks the discretisation's segment-length cap.
    """
    q, t = _as_trajectory(waypoints, durations)
    failures: list[str] = []
    if np.any(t < 0):
        failures.append(f"negative duration {float(t.min()):.3g} s")
    lengths = segment_lengths(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        speeds = np.where(t > 0, lengths / np.where(t > 0, t, 1.0), np.where(lengths > 0, np.inf, 0.0))
    max_speed = float(speeds.max())
    if max_speed > spec.v_max_mps * (1 + speed_rtol):
        failures.append(f"speed {max_speed:.9g} m/s exceeds V_max = {spec.v_max_mps:g} m/s")
    sensor = np.asarray(spec.sensor_xy)
    max_dist = float(np.max(np.linalg.norm(q - sensor, axis=1)))  # segments are straight, the disc convex
    if max_dist > spec.radius_m + distance_tol_m:
        failures.append(f"waypoint {max_dist:.9g} m from the sensor, outside the {spec.radius_m:g} m disc")
    entry_err = float(np.linalg.norm(q[0] - np.asarray(spec.entry_xy)))
    exit_err = float(np.linalg.norm(q[-1] - np.asarray(spec.exit_xy)))
    if entry_err > endpoint_tol_m:
        failures.append(f"first waypoint is {entry_err:.3g} m from the entry point")
    if exit_err > endpoint_tol_m:
        failures.append(f"last waypoint is {exit_err:.3g} m from the exit point")
    data = data_bits_exact(spec.params, sensor, q, np.maximum(t, 0.0))
    data_mid = data_bits_midpoint(spec.params, sensor, q, np.maximum(t, 0.0))
    if data < spec.data_bits * (1 - data_rtol):
        failures.append(f"collects {data:.9g} bits of the required {spec.data_bits:.9g}")
    if max_segment_m is not None and float(lengths.max()) > max_segment_m * (1 + 1e-6) + 1e-9:
        failures.append(f"segment of {float(lengths.max()):.6g} m exceeds the {max_segment_m:g} m cap")
    energy = float(np.sum(propulsion_energy_j(spec.params.rotor, q, np.maximum(t, 0.0))))
    time_s = float(np.sum(t))
    return PassCheck(
        ok=not failures,
        failures=failures,
        segments=len(t),
        time_s=time_s,
        energy_j=energy,
        objective=spec.objective(time_s, energy),
        data_bits=data,
        data_bits_midpoint=data_mid,
        data_required_bits=float(spec.data_bits),
        max_speed_mps=max_speed,
        max_distance_m=max_dist,
        entry_error_m=entry_err,
        exit_error_m=exit_err,
        length_m=float(lengths.sum()),
        max_segment_m=float(lengths.max()),
    )


def fly_hover_pass(spec: PassSpec, speed_mps: float, hover_power_w: float | None = None) -> tuple[float, float]:
    """(time, energy) of the fly-hover protocol over this pass: straight to the sensor at ``speed``,
    hover D / R(0) (collecting only then), straight to the exit. ``hover_power_w`` defaults to the
    power model's own P(0)."""
    rotor = spec.params.rotor
    hover_w = rotor.hover_power_w if hover_power_w is None else hover_power_w
    dist = math.dist(spec.entry_xy, spec.sensor_xy) + math.dist(spec.sensor_xy, spec.exit_xy)
    hover_s = spec.data_bits / float(rate_bps(spec.params, 0.0))
    fly_s = dist / speed_mps
    return fly_s + hover_s, rotor.power_w(speed_mps) * fly_s + hover_w * hover_s


# --------------------------------------------------------------------------- routes


def pass_endpoints(
    depot_xy: object, sensors_xy: object, trip: Sequence[int], radius_m: float = COVERAGE_RADIUS_M
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Entry and exit points of each pass of one trip 0 -> trip[0] -> ... -> trip[-1] -> 0.

    On each straight leg a -> b of length L (a disc of radius r around each sensor, none around the
    depot): if the discs do not overlap on the leg (r_a + r_b <= L), a's pass ends at distance r_a
    from a and b's pass starts at distance r_b from b, exactly where the leg crosses the circles, as
    in the paper. If they overlap (two sensors closer than 2 d_th, or the depot inside b's disc), the
    two passes hand over at the single point of the leg that splits it in the ratio r_a : r_b (the
    midpoint of two sensors; the depot itself when the depot lies inside the disc), which lies in
    both discs; the straight connection between them then has length zero.
    Sensors are 1-based indices into ``sensors_xy``.
    """
    depot = np.asarray(depot_xy, dtype=float).reshape(2)
    sensors = np.asarray(sensors_xy, dtype=float)
    stops = [depot, *(sensors[s - 1] for s in trip), depot]
    radii = [0.0, *([float(radius_m)] * len(trip)), 0.0]
    starts: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    for leg in range(len(stops) - 1):
        a, b = stops[leg], stops[leg + 1]
        ra, rb = radii[leg], radii[leg + 1]
        length = float(np.linalg.norm(b - a))
        if length > 0 and ra + rb <= length:
            u = (b - a) / length
            end_a, start_b = a + ra * u, b - rb * u
        else:
            share = ra / (ra + rb) if ra + rb > 0 else 0.5
            end_a = start_b = a + share * (b - a)
        if leg > 0:
            ends.append(end_a)
        if leg < len(stops) - 2:
            starts.append(start_b)
    return list(zip(starts, ends, strict=True))


def trip_position_weights(trip: Sequence[int]) -> list[int]:
    """How many sensors' AoI each pass of a trip delays: the k-th pass (1-based) delays k sensors.

    By definition (5)-(6) the AoI of a sensor runs from the moment the UAV starts collecting from it
    to the return to the depot. Collecting while flying starts at the pass's entry point, so the pass
    over the k-th sensor lies inside the AoI of that sensor and of the k - 1 sensors visited before it
    on the trip: k = f_{i_{k-1} i_k} + 1 (the paper's P9 writes f_{i_{k-1} i_k} / K, which leaves out
    the sensor itself, and would give the first pass of every trip no time weight at all).
    """
    return list(range(1, len(trip) + 1))


@dataclass
class RefinedRouteEvaluation:
    trips: list[list[int]]
    energy_j: float
    aoi_sum_s: float
    sensor_aoi_s: tuple[float, ...]
    pass_energy_j: float
    leg_energy_j: float
    pass_time_s: float
    leg_time_s: float
    checks: dict[int, PassCheck]
    failures: list[str]

    @property
    def avg_aoi_s(self) -> float:
        return self.aoi_sum_s / len(self.sensor_aoi_s)

    @property
    def ok(self) -> bool:
        return not self.failures


def evaluate_refined_route(
    layout: PhysicalLayout,
    trips: Sequence[Sequence[int]],
    passes: Mapping[int, tuple[object, object]],
    *,
    radius_m: float = COVERAGE_RADIUS_M,
    v_max_mps: float = MAX_SPEED_MPS,
    data_rtol: float = 1e-5,
) -> RefinedRouteEvaluation:
    """Energy and AoI of a route whose pass over each sensor s is ``passes[s] = (waypoints,
    durations)`` and whose legs between passes are flown straight at ``layout.params.speed_mps``.

    Every pass is checked by :func:`verify_pass` against the entry and exit points of
    :func:`pass_endpoints`; AoI follows (5)-(6) with collection starting at each pass's entry.
    """
    params = layout.params
    speed = params.speed_mps
    leg_power = params.rotor.power_w(speed)
    k = len(layout.sensors_xy)
    aoi = np.full(k, np.nan)
    failures: list[str] = []
    checks: dict[int, PassCheck] = {}
    pass_energy = leg_energy = pass_time = leg_time = 0.0
    for trip in trips:
        trip = [int(s) for s in trip]
        ends = pass_endpoints(layout.depot_xy, layout.sensors_xy, trip, radius_m)
        times: list[float] = []  # pass time of each sensor
        legs: list[float] = []  # leg before each pass, then the final leg
        previous = np.asarray(layout.depot_xy, dtype=float)
        for s, (entry, exit_) in zip(trip, ends, strict=True):
            if s not in passes:
                failures.append(f"no trajectory for the pass over sensor {s}")
                continue
            spec = PassSpec(
                sensor_xy=tuple(layout.sensors_xy[s - 1]),
                entry_xy=tuple(entry),
                exit_xy=tuple(exit_),
                data_bits=float(layout.data_bits[s - 1]),
                params=params,
                radius_m=radius_m,
                v_max_mps=v_max_mps,
            )
            wp, dur = passes[s]
            check = verify_pass(spec, wp, dur, data_rtol=data_rtol)
            checks[s] = check
            if not check.ok:
                failures.append(f"sensor {s}: " + "; ".join(check.failures))
            legs.append(float(np.linalg.norm(entry - previous)) / speed)
            times.append(check.time_s)
            pass_energy += check.energy_j
            pass_time += check.time_s
            previous = exit_
        legs.append(float(np.linalg.norm(np.asarray(layout.depot_xy, dtype=float) - previous)) / speed)
        leg_time += sum(legs)
        leg_energy += leg_power * sum(legs)
        if len(times) != len(trip):
            continue
        age = legs[-1]
        for pos in range(len(trip) - 1, -1, -1):
            age += times[pos]
            aoi[trip[pos] - 1] = age
            age += legs[pos]
    if np.any(np.isnan(aoi)):
        missing = [i + 1 for i in np.nonzero(np.isnan(aoi))[0]]
        failures.append(f"sensors {missing} are not on the route")
    return RefinedRouteEvaluation(
        trips=[list(map(int, t)) for t in trips],
        energy_j=pass_energy + leg_energy,
        aoi_sum_s=float(np.nansum(aoi)),
        sensor_aoi_s=tuple(aoi.tolist()),
        pass_energy_j=pass_energy,
        leg_energy_j=leg_energy,
        pass_time_s=pass_time,
        leg_time_s=leg_time,
        checks=checks,
        failures=failures,
    )
