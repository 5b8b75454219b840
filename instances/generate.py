"""Seeded instance generators: same arguments and seed, same instance, byte for byte."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from uavbench.instances.instance import Instance, InstanceError, PhysicalLayout, instance_from_layout
from uavbench.instances.physics import UAVParams, speed_from_name

LAYOUTS = ("uniform", "clustered")
DEPOT_POSITIONS = ("centre", "corner")
DEFAULT_DATA_BITS = 500e6  # Table I: D_i = 500 Mbit


def sensor_positions(
    num_sensors: int, layout: str, side_m: float, rng: np.random.Generator, clusters: int = 3
) -> np.ndarray:
    """K positions in the square [0, side]^2."""
    if layout == "uniform":
        return rng.uniform(0.0, side_m, size=(num_sensors, 2))
    if layout == "clustered":
        centres = rng.uniform(0.15 * side_m, 0.85 * side_m, size=(clusters, 2))
        which = rng.integers(0, clusters, size=num_sensors)
        spread = 0.06 * side_m
        points = centres[which] + rng.normal(0.0, spread, size=(num_sensors, 2))
        return np.clip(points, 0.0, side_m)
    raise InstanceError(f"unknown layout {layout!r}: choose one of {', '.join(LAYOUTS)}")


def data_sizes(num_sensors: int, data_mbit: float | tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """Per-sensor data sizes in bits: one value for all, or uniform in a (low, high) Mbit range."""
    if isinstance(data_mbit, tuple):
        low, high = data_mbit
        if not 0 <= low <= high:
            raise InstanceError(f"data size range must satisfy 0 <= low <= high, got {low}:{high}")
        return rng.uniform(low, high, size=num_sensors) * 1e6
    if data_mbit < 0:
        raise InstanceError(f"data size must be >= 0 Mbit, got {data_mbit}")
    return np.full(num_sensors, float(data_mbit) * 1e6)


def generate(
    num_sensors: int,
    seed: int = 0,
    layout: str = "uniform",
    side_m: float = 1000.0,
    depot: str = "centre",
    speed: str | float = "MR",
    data_mbit: float | tuple[float, float] = DEFAULT_DATA_BITS / 1e6,
    hover_power_source: str = "table",
    clusters: int = 3,
    params: UAVParams | None = None,
) -> Instance:
    """A random instance of the paper's kind (Table I defaults, MR speed, 1000 m square)."""
    if num_sensors < 1:
        raise InstanceError(f"an instance needs K >= 1 sensors, got {num_sensors}")
    if not side_m > 0:
        raise InstanceError(f"the square's side must be positive, got {side_m}")
    if depot not in DEPOT_POSITIONS:
        raise InstanceError(f"unknown depot position {depot!r}: choose one of {', '.join(DEPOT_POSITIONS)}")
    try:
        speed_mps = speed_from_name(speed)
        base = params or UAVParams()
        params = replace(base, speed_mps=speed_mps, hover_power_source=hover_power_source)
    except ValueError as exc:
        raise InstanceError(str(exc)) from None
    rng = np.random.default_rng(seed)
    sensors = sensor_positions(num_sensors, layout, side_m, rng, clusters)
    depot_xy = np.array([side_m / 2, side_m / 2]) if depot == "centre" else np.zeros(2)
    bits = data_sizes(num_sensors, data_mbit, rng)
    name = f"{layout}-K{num_sensors}-s{seed}"
    return instance_from_layout(PhysicalLayout(depot_xy, sensors, bits, params), name=name)


# -- presets ---------------------------------------------------------------------------------------

PRESETS = ("paper",)


def paper_instance(
    num_sensors: int, seed: int = 0, speed: str | float = "MR", hover_power_source: str = "table"
) -> Instance:
    """The ``paper`` preset: uniform sensors in a 1000 m square with the depot at a corner (0, 0).

    The paper states neither its area nor its depot position. Measured exactly at K = 10 (MR speed,
    medians over seeds; ``python -m uavbench.paper_figures``), a corner depot reproduces its
    serving-mode figures (multi-return vs. single tour: about -52% average AoI at +29% energy),
    while the centre depot does not (about -61% at +9%). Table I's other values are the defaults.
    """
    inst = generate(
        num_sensors,
        seed=seed,
        layout="uniform",
        side_m=1000.0,
        depot="corner",
        speed=speed,
        data_mbit=DEFAULT_DATA_BITS / 1e6,
        hover_power_source=hover_power_source,
    )
    return replace(inst, name=f"paper-K{num_sensors}-s{seed}")
