"""The independent trajectory checker, against hand-computable trajectories (no SCA involved)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from uavbench.instances.evaluation import evaluate
from uavbench.instances.instance import PhysicalLayout, instance_from_layout
from uavbench.instances.physics import UAVParams
from uavbench.instances.trajectory import (
    PassSpec,
    TrajectoryError,
    evaluate_refined_route,
    fly_hover_pass,
    pass_endpoints,
    trip_position_weights,
    verify_pass,
)

PARAMS = UAVParams()
ROTOR = PARAMS.rotor
R = 50.0


def rate_closed_form(d2: float) -> float:
    """R(q) written out from Table I: B log2(1 + P_t rho0 / (sigma^2 (H^2 + d^2)))."""
    sigma2 = 1e-14  # -110 dBm in W
    return 2e6 * math.log2(1 + 0.1 * 1e-6 / (sigma2 * (100.0**2 + d2)))


def straight_pass(speed: float, segments: int = 100) -> tuple[PassSpec, np.ndarray, np.ndarray]:
    """Along the x axis through a sensor at the origin, from (-50, 0) to (50, 0) at constant speed."""
    xs = np.linspace(-R, R, segments + 1)
    wp = np.column_stack([xs, np.zeros_like(xs)])
    dur = np.full(segments, (2 * R / segments) / speed)
    spec = PassSpec((0.0, 0.0), (-R, 0.0), (R, 0.0), data_bits=1e6, params=PARAMS, time_weight=2.0, energy_weight=3.0)
    return spec, wp, dur


def test_straight_pass_at_constant_speed() -> None:
    v = 12.0
    spec, wp, dur = straight_pass(v)
    check = verify_pass(spec, wp, dur)
    assert check.ok, check.failures
    length = 2 * R
    assert check.time_s == pytest.approx(length / v, rel=1e-12)
    assert check.energy_j == pytest.approx(ROTOR.power_w(v) * length / v, rel=1e-12)
    assert check.objective == pytest.approx(2.0 * length / v + 3.0 * ROTOR.power_w(v) * length / v, rel=1e-12)
    assert check.max_speed_mps == pytest.approx(v, rel=1e-12)
    assert check.max_distance_m == pytest.approx(R)
    assert check.length_m == pytest.approx(length)
    # data = (1/v) * integral of R along the line, by adaptive quadrature of the closed form
    exact = quad(lambda s: rate_closed_form(s * s), -R, R, epsabs=0, epsrel=1e-12)[0] / v
    assert check.data_bits == pytest.approx(exact, rel=1e-10)
    assert check.data_bits_midpoint == pytest.approx(exact, rel=1e-5)


def test_hover_segment_costs_the_hover_power() -> None:
    wp = np.array([[-R, 0.0], [0.0, 0.0], [0.0, 0.0], [R, 0.0]])
    dur = np.array([5.0, 20.0, 5.0])
    spec = PassSpec((0.0, 0.0), (-R, 0.0), (R, 0.0), data_bits=1e6, params=PARAMS)
    check = verify_pass(spec, wp, dur)
    expected = 2 * 5.0 * ROTOR.power_w(10.0) + 20.0 * (ROTOR.blade_profile_w + ROTOR.induced_w)
    assert check.energy_j == pytest.approx(expected, rel=1e-12)
    hover_data = 20.0 * rate_closed_form(0.0)
    assert check.data_bits > hover_data


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ("fast", "exceeds V_max"),
        ("outside", "outside"),
        ("entry", "entry point"),
        ("exit", "exit point"),
        ("data", "collects"),
        ("negative", "negative duration"),
    ],
)
def test_checker_reports_each_violation(change: str, expected: str) -> None:
    spec, wp, dur = straight_pass(10.0)
    spec = PassSpec(spec.sensor_xy, spec.entry_xy, spec.exit_xy, data_bits=1e6, params=PARAMS)
    wp, dur = wp.copy(), dur.copy()
    if change == "fast":
        dur[3] = 1.0 / 31.0
    elif change == "outside":
        wp[50, 1] = 50.5
    elif change == "entry":
        wp[0, 0] += 1e-3
    elif change == "exit":
        wp[-1, 1] += 1e-3
    elif change == "data":
        spec = PassSpec(spec.sensor_xy, spec.entry_xy, spec.exit_xy, data_bits=1e9, params=PARAMS)
    elif change == "negative":
        dur[7] = -0.1
    check = verify_pass(spec, wp, dur)
    assert not check.ok
    assert any(expected in f for f in check.failures), check.failures


def test_malformed_trajectories_are_rejected() -> None:
    spec, wp, dur = straight_pass(10.0)
    with pytest.raises(TrajectoryError):
        verify_pass(spec, wp, dur[:-1])
    with pytest.raises(TrajectoryError):
        verify_pass(spec, wp[:, :1], dur)
    with pytest.raises(TrajectoryError):
        PassSpec((0.0, 0.0), (60.0, 0.0), (0.0, 50.0), data_bits=1.0)


def test_fly_hover_pass_by_hand() -> None:
    spec = PassSpec((0.0, 0.0), (-R, 0.0), (0.0, R), data_bits=5e8, params=PARAMS)
    time_s, energy = fly_hover_pass(spec, 18.3, hover_power_w=165.0)
    hover = 5e8 / rate_closed_form(0.0)
    assert time_s == pytest.approx(100 / 18.3 + hover, rel=1e-12)
    assert energy == pytest.approx(ROTOR.power_w(18.3) * 100 / 18.3 + 165.0 * hover, rel=1e-12)


def test_pass_endpoints_where_legs_cross_the_discs() -> None:
    depot = [0.0, 0.0]
    sensors = [[300.0, 0.0], [300.0, 400.0]]
    (e1, x1), (e2, x2) = pass_endpoints(depot, sensors, [1, 2], R)
    np.testing.assert_allclose(e1, [250.0, 0.0])
    np.testing.assert_allclose(x1, [300.0, 50.0])
    np.testing.assert_allclose(e2, [300.0, 350.0])
    np.testing.assert_allclose(x2, [300.0 - 0.6 * 50, 400.0 - 0.8 * 50])  # towards the depot, 3-4-5


def test_pass_endpoints_overlapping_discs_and_depot_inside() -> None:
    depot = [0.0, 0.0]
    sensors = [[30.0, 0.0], [90.0, 0.0]]  # the depot lies in disc 1; discs 1 and 2 overlap
    (e1, x1), (e2, x2) = pass_endpoints(depot, sensors, [1, 2], R)
    np.testing.assert_allclose(e1, [0.0, 0.0])  # the pass starts at the depot
    np.testing.assert_allclose(x1, [60.0, 0.0])  # hand-over at the midpoint of 1 and 2
    np.testing.assert_allclose(e2, x1)
    np.testing.assert_allclose(x2, [40.0, 0.0])  # 50 m from sensor 2 towards the depot
    # a single-sensor trip enters and leaves at the same point
    ((e, x),) = pass_endpoints(depot, [[0.0, 200.0]], [1], R)
    np.testing.assert_allclose(e, [0.0, 150.0])
    np.testing.assert_allclose(x, e)


def test_trip_position_weights() -> None:
    assert trip_position_weights([7, 3, 9]) == [1, 2, 3]
    assert trip_position_weights([4]) == [1]


def _fly_hover_trajectory(entry: np.ndarray, sensor: np.ndarray, exit_: np.ndarray, hover_s: float, v: float):
    wp = np.array([entry, sensor, sensor, exit_])
    dur = np.array([np.linalg.norm(sensor - entry) / v, hover_s, np.linalg.norm(exit_ - sensor) / v])
    return wp, dur


def test_refined_route_of_fly_hover_passes_reproduces_the_arc_model() -> None:
    """Passes flown fly-hover style must give the arc model's energy (with the model's hover power),
    and each sensor's AoI grows by exactly the flight from its entry point to the sensor, which the
    fly-hover AoI leaves out (collection starts at the entry when flying)."""
    params = UAVParams(hover_power_source="model")
    sensors = np.array([[300.0, 0.0], [300.0, 400.0], [-200.0, -100.0], [-230.0, -110.0]])
    layout = PhysicalLayout(np.array([0.0, 0.0]), sensors, np.full(4, 5e8), params)
    instance = instance_from_layout(layout)
    trips = [[1, 2], [3, 4]]
    hover = 5e8 / params.rate_bps
    passes = {}
    d_in = {}
    for trip in trips:
        for s, (entry, exit_) in zip(trip, pass_endpoints(layout.depot_xy, sensors, trip, R), strict=True):
            passes[s] = _fly_hover_trajectory(entry, sensors[s - 1], exit_, hover, params.speed_mps)
            d_in[s] = float(np.linalg.norm(sensors[s - 1] - entry))
    refined = evaluate_refined_route(layout, trips, passes)
    base = evaluate(instance, trips)
    # the checker collects in flight too, so the passes over-collect: still valid
    assert refined.ok, refined.failures
    assert refined.energy_j == pytest.approx(base.energy_j, rel=1e-9)
    for s in range(1, 5):
        assert refined.sensor_aoi_s[s - 1] == pytest.approx(
            base.sensor_aoi_s[s - 1] + d_in[s] / params.speed_mps, rel=1e-9
        )


def test_refined_route_reports_missing_and_bad_passes() -> None:
    layout = PhysicalLayout(np.array([0.0, 0.0]), np.array([[300.0, 0.0]]), np.array([5e8]), PARAMS)
    ((entry, exit_),) = pass_endpoints(layout.depot_xy, layout.sensors_xy, [1], R)
    short = _fly_hover_trajectory(entry, layout.sensors_xy[0], exit_, 1.0, PARAMS.speed_mps)
    refined = evaluate_refined_route(layout, [[1]], {1: short})
    assert not refined.ok and "collects" in refined.failures[0]
    assert not evaluate_refined_route(layout, [[1]], {}).ok
