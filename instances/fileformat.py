"""The instance file (versioned JSON) and the importer for the authors' coefficient files.

A file holds either the physical description::

    {"format": "uavbench-instance", "version": 1, "name": "...",
     "layout": {"depot_xy": [x, y], "sensors_xy": [[x, y], ...], "data_bits": [...],
                "params": {...UAVParams...}}}

or explicit arc matrices (``time_s`` and ``energy_j``, (K+1)x(K+1), index 0 the depot, diagonal
ignored); a file with only those two keys is valid. A file with both must have matching matrices.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from uavbench.instances.instance import (
    Instance,
    InstanceError,
    PhysicalLayout,
    instance_from_layout,
    make_instance,
)
from uavbench.instances.physics import UAVParams

FORMAT_NAME = "uavbench-instance"
FORMAT_VERSION = 1


def instance_to_dict(instance: Instance, include_matrices: bool = True) -> dict[str, Any]:
    data: dict[str, Any] = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "name": instance.name}
    if instance.layout is not None:
        lay = instance.layout
        data["layout"] = {
            "depot_xy": [float(v) for v in lay.depot_xy],
            "sensors_xy": [[float(x), float(y)] for x, y in lay.sensors_xy],
            "data_bits": [float(v) for v in lay.data_bits],
            "params": lay.params.to_dict(),
        }
    if include_matrices or instance.layout is None:
        data["time_s"] = instance.time_s.tolist()
        data["energy_j"] = instance.energy_j.tolist()
    return data


def dumps(instance: Instance) -> str:
    return json.dumps(instance_to_dict(instance), indent=1, sort_keys=True) + "\n"


def save(instance: Instance, path: str | Path) -> None:
    Path(path).write_text(dumps(instance))


def _reject_constant(token: str) -> float:
    raise InstanceError(f"the file holds {token}, which is not a finite number")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object whose keys are all distinct (a repeated key is ambiguous: reject, never take the last)."""
    data: dict[str, Any] = {}
    for key, value in pairs:
        if key in data:
            raise InstanceError(f"the key {key!r} appears twice in one object")
        data[key] = value
    return data


def _parse_json(text: str, what: str, invalid: str = "is not valid JSON") -> Any:
    """Strict JSON: finite numbers only, no repeated keys, no nesting deeper than Python can follow."""
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise InstanceError(f"{what} {invalid}: {exc.msg} at line {exc.lineno}") from None
    except RecursionError:
        raise InstanceError(f"{what} is nested too deeply to be an instance") from None
    except InstanceError as exc:
        raise InstanceError(f"{what}: {exc}") from None


def _layout_from_dict(raw: object) -> PhysicalLayout:
    if not isinstance(raw, dict):
        raise InstanceError("'layout' must be an object")
    for key in ("depot_xy", "sensors_xy", "data_bits"):
        if key not in raw:
            raise InstanceError(f"'layout' is missing the key '{key}'")
    try:
        depot = np.asarray(raw["depot_xy"], dtype=float)
        sensors = np.asarray(raw["sensors_xy"], dtype=float)
        bits = np.asarray(raw["data_bits"], dtype=float)
    except (TypeError, ValueError):
        raise InstanceError("'layout' positions and data sizes must be numbers") from None
    if depot.shape != (2,):
        raise InstanceError("'layout.depot_xy' must be [x, y]")
    if sensors.size == 0:
        raise InstanceError("an instance needs K >= 1 sensors")
    if sensors.ndim != 2 or sensors.shape[1] != 2:
        raise InstanceError("'layout.sensors_xy' must be a list of [x, y] pairs")
    if bits.shape != (len(sensors),):
        raise InstanceError(f"'layout.data_bits' must have one entry per sensor ({len(sensors)})")
    params_raw = raw.get("params", {})
    if not isinstance(params_raw, dict):
        raise InstanceError("'layout.params' must be an object")
    try:
        params = UAVParams.from_dict(params_raw)
    except (TypeError, ValueError) as exc:
        raise InstanceError(f"'layout.params' is invalid: {exc}") from None
    return PhysicalLayout(depot, sensors, bits, params)


def instance_from_dict(data: object, name: str = "instance") -> Instance:
    if not isinstance(data, dict):
        raise InstanceError("an instance file must hold a JSON object")
    fmt = data.get("format", FORMAT_NAME)
    if fmt != FORMAT_NAME:
        raise InstanceError(f"'format' is {fmt!r}, expected {FORMAT_NAME!r}")
    version = data.get("version", FORMAT_VERSION)
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise InstanceError(f"instance format version {version!r} is not supported (this is version {FORMAT_VERSION})")
    name = str(data.get("name", name))
    has_matrices = "time_s" in data or "energy_j" in data
    if has_matrices:
        for key in ("time_s", "energy_j"):
            if key not in data:
                raise InstanceError(f"the instance is missing the key '{key}'")
    if "layout" in data:
        instance = instance_from_layout(_layout_from_dict(data["layout"]), name=name)
        if has_matrices:
            given = make_instance(data["time_s"], data["energy_j"], warn_triangle=False)
            if given.time_s.shape != instance.time_s.shape or not (
                np.allclose(given.time_s, instance.time_s, rtol=1e-9, atol=1e-9)
                and np.allclose(given.energy_j, instance.energy_j, rtol=1e-9, atol=1e-9)
            ):
                raise InstanceError("the file's time_s/energy_j do not match its layout")
        return instance
    if not has_matrices:
        raise InstanceError("the instance is missing the keys 'time_s' and 'energy_j' (or a 'layout')")
    return make_instance(data["time_s"], data["energy_j"], name=name)


def load(path: str | Path) -> Instance:
    """Read an instance file; any problem is an :class:`InstanceError` naming it."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InstanceError(f"cannot read instance file {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InstanceError(f"instance file {str(p)!r} is not UTF-8 text") from None
    data = _parse_json(text, f"instance file {str(p)!r}")
    return instance_from_dict(data, name=p.stem)


def _read_coefficients(path: Path) -> list[Any]:
    """Parse one nested list of numbers as data (JSON), never as code."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InstanceError(f"cannot read coefficient file {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InstanceError(f"coefficient file {str(path)!r} is not UTF-8 text") from None
    value = _parse_json(text, f"coefficient file {str(path)!r}", "is not a nested list of numbers")
    if not isinstance(value, list):
        raise InstanceError(f"coefficient file {str(path)!r} must hold one nested list")
    return value


def import_coefficients(t_path: str | Path, e_path: str | Path, name: str = "reference-K8") -> Instance:
    """The authors' ``T_coef.dat`` / ``E_coef.dat`` (already-scaled C^T and C^E of P3) as an instance.

    The matrices become ``time_s`` = C^T and ``energy_j`` = C^E, so ``--weights 1,1`` is the
    authors' objective sum C^E x + sum C^T y. Their diagonal (a large filler) is ignored.
    """
    t = _read_coefficients(Path(t_path))
    e = _read_coefficients(Path(e_path))
    for label, m in (("T", t), ("E", e)):
        for row in m:
            if isinstance(row, list):
                for v in row:
                    if isinstance(v, float) and not math.isfinite(v):
                        raise InstanceError(f"{label} coefficients hold a non-finite value")
    return make_instance(t, e, name=name)
