"""Physics of the paper's system model: channel rate, hover time, rotary-wing power, arc costs.

Everything here is a pure function of parameters and positions (no I/O). Equation numbers refer to
Liao & Friderikos, "Energy and Age Pareto Optimal Trajectories in UAV-assisted Wireless Data
Collection": (1) free-space rate, (2) Zeng et al.'s rotary-wing propulsion power, (3)-(4) the time
and energy of an arc (hover at its tail sensor, then fly to its head at constant speed).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

#: Zeng, Xu & Zhang (2019) optimum speeds of the power model below, in m/s. The paper's Table I
#: rounds them to 10/18/30 m/s; the model gives 126.0 W, 161.6 W and 356.3 W at these speeds,
#: i.e. Table I's 126/162/356 W. (At exactly 18 m/s the model gives 159.0 W, not 162 W.)
NAMED_SPEEDS_MPS: dict[str, float] = {"ME": 10.2, "MR": 18.3, "MAX": 30.0}

#: Table I's hover power. The power model's own P(0) = P0 + Pi = 168.49 W; choose with
#: ``UAVParams.hover_power_source``.
TABLE_HOVER_POWER_W = 165.0


@dataclass(frozen=True)
class RotorcraftPower:
    """Constants of Zeng et al.'s rotary-wing propulsion model, eq. (2) of the paper."""

    blade_profile_w: float = 79.86  # P0
    induced_w: float = 88.63  # Pi
    tip_speed_mps: float = 120.0  # U_tip
    mean_induced_velocity_mps: float = 4.03  # v0
    fuselage_drag_ratio: float = 0.6  # d0
    air_density: float = 1.225  # rho
    rotor_solidity: float = 0.05  # s
    rotor_disc_area_m2: float = 0.503  # A

    def power_w(self, speed_mps: float) -> float:
        """Propulsion power P(V) in watts at constant horizontal speed V, eq. (2)."""
        v = speed_mps
        v0 = self.mean_induced_velocity_mps
        blade = self.blade_profile_w * (1.0 + 3.0 * v * v / self.tip_speed_mps**2)
        induced = self.induced_w * math.sqrt(math.sqrt(1.0 + v**4 / (4.0 * v0**4)) - v * v / (2.0 * v0 * v0))
        parasite = 0.5 * self.fuselage_drag_ratio * self.air_density * self.rotor_solidity
        parasite *= self.rotor_disc_area_m2 * v**3
        return blade + induced + parasite

    @property
    def hover_power_w(self) -> float:
        """The model's own hover power P(0) = P0 + Pi."""
        return self.blade_profile_w + self.induced_w


@dataclass(frozen=True)
class UAVParams:
    """Table I of the paper, plus the choices the paper leaves implicit."""

    bandwidth_hz: float = 2e6  # B
    altitude_m: float = 100.0  # H
    transmit_power_w: float = 0.1  # P_t
    noise_power_dbm: float = -110.0  # sigma^2
    reference_gain_db: float = -60.0  # rho0
    speed_mps: float = NAMED_SPEEDS_MPS["MR"]  # V
    hover_power_source: str = "table"  # "table": 165 W (Table I); "model": P(0) = 168.49 W
    rotor: RotorcraftPower = field(default_factory=RotorcraftPower)

    def __post_init__(self) -> None:
        if self.hover_power_source not in ("table", "model"):
            raise ValueError(f"hover_power_source must be 'table' or 'model', not {self.hover_power_source!r}")
        positive = {
            "bandwidth_hz": self.bandwidth_hz,
            "altitude_m": self.altitude_m,
            "transmit_power_w": self.transmit_power_w,
            "speed_mps": self.speed_mps,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @property
    def rate_bps(self) -> float:
        """Free-space achievable rate R directly above a sensor, eq. (1)."""
        noise_w = 10.0 ** (self.noise_power_dbm / 10.0) / 1000.0
        gain = 10.0 ** (self.reference_gain_db / 10.0)
        snr = self.transmit_power_w * gain / (noise_w * self.altitude_m**2)
        return self.bandwidth_hz * math.log2(1.0 + snr)

    @property
    def flight_power_w(self) -> float:
        return self.rotor.power_w(self.speed_mps)

    @property
    def hover_power_w(self) -> float:
        if self.hover_power_source == "model":
            return self.rotor.hover_power_w
        return TABLE_HOVER_POWER_W

    def to_dict(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> UAVParams:
        values = dict(data)
        rotor = values.pop("rotor", None)
        params = cls(**values)  # type: ignore[arg-type]
        if rotor is not None:
            params = replace(params, rotor=RotorcraftPower(**rotor))  # type: ignore[arg-type]
        return params


def speed_from_name(speed: str | float) -> float:
    """'ME', 'MR', 'MAX' (any case) or a number of m/s."""
    if isinstance(speed, (int, float)):
        return float(speed)
    key = speed.strip().upper()
    if key in NAMED_SPEEDS_MPS:
        return NAMED_SPEEDS_MPS[key]
    try:
        return float(speed)
    except ValueError:
        names = "/".join(NAMED_SPEEDS_MPS)
        raise ValueError(f"unknown speed {speed!r}: give {names} or a number of m/s") from None


def arc_matrices(
    depot_xy: np.ndarray, sensors_xy: np.ndarray, data_bits: np.ndarray, params: UAVParams
) -> tuple[np.ndarray, np.ndarray]:
    """Arc time T_ij and energy E_ij, eqs. (3)-(4): hover at i (none at the depot), then fly to j.

    Index 0 is the depot, 1..K the sensors. Diagonal entries are 0 and mean nothing.
    """
    points = np.vstack([np.asarray(depot_xy, dtype=float).reshape(1, 2), np.asarray(sensors_xy, dtype=float)])
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    hover_s = np.concatenate([[0.0], np.asarray(data_bits, dtype=float) / params.rate_bps])
    flight_s = distance / params.speed_mps
    time_s = hover_s[:, None] + flight_s
    energy_j = params.hover_power_w * hover_s[:, None] + params.flight_power_w * flight_s
    np.fill_diagonal(time_s, 0.0)
    np.fill_diagonal(energy_j, 0.0)
    return time_s, energy_j
