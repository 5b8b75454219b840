"""The pass physics the SCA linearises: segment energy at constant speed (exact power (2) times T_m),
the induced-power factor u(V) and phi(V) = 1/u(V), the rate as a function of squared distance."""

from __future__ import annotations

import math

import numpy as np

from uavbench.instances.physics import RotorcraftPower
from uavbench.instances.trajectory import (
    PassSpec,
    snr_constant,
)

MBIT = 1e6  # internal unit of data (rates in Mbit/s keep the cones well scaled)


def induced_factor(speed: np.ndarray, v0: float) -> np.ndarray:
    """u(V) = (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^{1/2}, in a cancellation-free form."""
    r = speed**2 / (2 * v0**2)
    return np.sqrt(1.0 / (np.sqrt(1.0 + r * r) + r))


def phi_of_speed(speed: np.ndarray, v0: float) -> tuple[np.ndarray, np.ndarray]:
    """phi(V) = 1 / u(V) = (sqrt(1 + r^2) + r)^{1/2}, r = V^2 / (2 v0^2), and its derivative.

    phi is convex (its inverse V = v0 (phi^2 - phi^-2)^{1/2} is concave for phi >= 1)."""
    r = speed**2 / (2 * v0**2)
    root = np.sqrt(1.0 + r * r)
    phi = np.sqrt(root + r)
    dphi = (r / root + 1.0) / (2 * phi) * (speed / v0**2)
    return phi, dphi


def segment_energy(rotor: RotorcraftPower, lengths: np.ndarray, durations: np.ndarray) -> np.ndarray:
    t = np.maximum(durations, 1e-300)
    v = lengths / t
    c = 0.5 * rotor.fuselage_drag_ratio * rotor.air_density * rotor.rotor_solidity * rotor.rotor_disc_area_m2
    return t * (
        rotor.blade_profile_w * (1 + 3 * v**2 / rotor.tip_speed_mps**2)
        + rotor.induced_w * induced_factor(v, rotor.mean_induced_velocity_mps)
        + c * v**3
    )


class Rate:
    """R(x) in Mbit/s of the squared horizontal distance x, and its derivative."""

    def __init__(self, spec: PassSpec) -> None:
        p = spec.params
        self.b = p.bandwidth_hz / MBIT
        self.h2 = p.altitude_m**2
        self.gamma = snr_constant(p)

    def value(self, x: np.ndarray) -> np.ndarray:
        return self.b * np.log2(1.0 + self.gamma / (self.h2 + x))

    def slope(self, x: np.ndarray) -> np.ndarray:  # dR/dx < 0
        return -self.b / math.log(2.0) * self.gamma / ((self.h2 + x) * (self.h2 + x + self.gamma))


def true_objective(spec: PassSpec, full: np.ndarray, durations: np.ndarray) -> float:
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    energy = float(np.sum(segment_energy(spec.params.rotor, lengths, durations)))
    return spec.objective(float(np.sum(durations)), energy)
