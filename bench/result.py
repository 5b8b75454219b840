"""The one result of a route (instance x formulation x solver x objective), as every command reports it."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from uavbench.status import PROVEN, RUN_STATUSES, in_order

#: MIPLIB-style statuses of a run (:data:`~uavbench.status.RUN_STATUSES`, in order); "optimal"
#: only when the solver says so *and* the checker agrees.
STATUSES = in_order(RUN_STATUSES)


@dataclass
class RunResult:
    status: str
    formulation: str
    solver: str
    instance: str
    instance_hash: str
    num_sensors: int
    objective: float | None = None  # the requested objective, recomputed by the checker
    bound: float | None = None  # lower bound on it (None when the route optimises something else)
    gap: float | None = None  # relative gap of the weighted cost (without the normalisation constant)
    energy_j: float | None = None
    avg_aoi_s: float | None = None
    aoi_sum_s: float | None = None
    trips: list[list[int]] | None = None
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    nodes: int | None = None
    weights: dict[str, float] = field(default_factory=dict)
    optimised: dict[str, Any] = field(default_factory=dict)
    normalisation: dict[str, Any] | None = None
    checker: dict[str, Any] = field(default_factory=dict)
    solver_version: str | None = None
    threads: int = 1
    time_limit_s: float | None = None
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status in PROVEN

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def finite_json(value: Any) -> Any:
    """``value`` with every non-finite float (inf, nan) replaced by None, so that it is valid JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def json_text(data: Any) -> str:
    """Valid JSON (RFC 8259: no Infinity or NaN) of a command's output, indented by one."""
    return json.dumps(finite_json(data), indent=1, default=_plain, allow_nan=False)


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as plain numbers and lists (non-finite ones as null)."""
    if hasattr(value, "tolist"):
        return finite_json(value.tolist())
    return finite_json(float(value))
