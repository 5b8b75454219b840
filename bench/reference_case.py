"""The authors' one-pass SCA case (repository Yuanliaoo/AoIEnergyUAVTraOpt), read from its .mat files.

``comm_parameters.mat`` (P_t, B, sigma_2, H, rou_0, D), ``energy_parameters.mat`` (the rotary-wing
constants and V_max) and ``testdata_cvx.mat`` (the sensor, the entry and exit points on the
coverage disc, the radius and the two objective weights AoI_para and Energy_para). Their script used
delta_max = 1 m, M = 2 d_th / delta_max and an initial speed of 18 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavbench.errors import UserError
from uavbench.instances.physics import RotorcraftPower, UAVParams
from uavbench.instances.trajectory import PassSpec, TrajectoryError

FILES = ("comm_parameters.mat", "energy_parameters.mat", "testdata_cvx.mat")
#: the authors' script
DELTA_MAX_M = 1.0
INITIAL_SPEED_MPS = 18.0


@dataclass(frozen=True)
class ReferenceCase:
    spec: PassSpec
    delta_max_m: float
    initial_speed_mps: float
    source: str


def _scalar(data: dict[str, object], key: str, file: str) -> float:
    if key not in data:
        raise UserError(f"{file} has no variable {key!r}")
    value = data[key]
    if hasattr(value, "toarray"):  # AoI_para is stored as a 1x1 sparse matrix
        value = value.toarray()
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != 1 or not math.isfinite(float(arr[0])):
        raise UserError(f"{file}: {key!r} is not one finite number")
    return float(arr[0])


def _point(data: dict[str, object], key: str, file: str) -> tuple[float, float]:
    if key not in data:
        raise UserError(f"{file} has no variable {key!r}")
    arr = np.asarray(data[key], dtype=float).reshape(-1)
    if arr.size != 2 or not np.all(np.isfinite(arr)):
        raise UserError(f"{file}: {key!r} is not a point (two finite numbers)")
    return float(arr[0]), float(arr[1])


def load_reference_case(directory: str | Path) -> ReferenceCase:
    """Read the three .mat files of one reference pass into a :class:`PassSpec`."""
    from scipy.io import loadmat

    root = Path(directory)
    if not root.is_dir():
        raise UserError(f"reference case directory {str(root)!r} does not exist")
    raw: dict[str, dict[str, object]] = {}
    for name in FILES:
        path = root / name
        if not path.is_file():
            raise UserError(f"{path} is missing: a reference case needs {', '.join(FILES)}")
        try:
            raw[name] = loadmat(str(path))
        except Exception as exc:  # scipy raises several types for a bad file
            raise UserError(f"cannot read {path}: {exc}") from None
    comm, energy, test = (raw[n] for n in FILES)
    c, e, t = FILES
    drag_ratio = _scalar(energy, "d_0", e)
    air = _scalar(energy, "rou", e)
    solidity = _scalar(energy, "s", e)
    area = _scalar(energy, "A", e)
    if "d0rousA" in energy:
        stored = _scalar(energy, "d0rousA", e)
        if not math.isclose(stored, drag_ratio * air * solidity * area, rel_tol=1e-6):
            raise UserError(f"{e}: d0rousA = {stored} is not d_0 * rou * s * A")
    rotor = RotorcraftPower(
        blade_profile_w=_scalar(energy, "P_0", e),
        induced_w=_scalar(energy, "P_i", e),
        tip_speed_mps=_scalar(energy, "U_tip", e),
        mean_induced_velocity_mps=_scalar(energy, "v_0", e),
        fuselage_drag_ratio=drag_ratio,
        air_density=air,
        rotor_solidity=solidity,
        rotor_disc_area_m2=area,
    )
    sigma2 = _scalar(comm, "sigma_2", c)
    rho0 = _scalar(comm, "rou_0", c)
    if sigma2 <= 0 or rho0 <= 0:
        raise UserError(f"{c}: sigma_2 and rou_0 must be positive")
    params = UAVParams(
        bandwidth_hz=_scalar(comm, "B", c),
        altitude_m=_scalar(comm, "H", c),
        transmit_power_w=_scalar(comm, "P_t", c),
        noise_power_dbm=10.0 * math.log10(sigma2 * 1000.0),
        reference_gain_db=10.0 * math.log10(rho0),
        speed_mps=INITIAL_SPEED_MPS,
        hover_power_source="model",
        rotor=rotor,
    )
    try:
        spec = PassSpec(
            sensor_xy=_point(test, "user_location", t),
            entry_xy=_point(test, "tem_ini_point", t),
            exit_xy=_point(test, "tem_fin_point", t),
            data_bits=_scalar(comm, "D", c),
            params=params,
            radius_m=_scalar(test, "Connect_radius", t),
            v_max_mps=_scalar(energy, "V_max", e),
            time_weight=_scalar(test, "AoI_para", t),
            energy_weight=_scalar(test, "Energy_para", t),
        )
    except (TrajectoryError, ValueError) as exc:
        raise UserError(f"the reference case in {root} is not a valid pass: {exc}") from None
    return ReferenceCase(spec=spec, delta_max_m=DELTA_MAX_M, initial_speed_mps=INITIAL_SPEED_MPS, source=str(root))
