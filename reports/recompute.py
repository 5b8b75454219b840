"""What a report computes itself, only when asked: Pareto fronts and refined trajectories.

The matrix stores single solves, not fronts, and of an SCA refinement it stores the per-pass
iteration history but not the waypoints. When asked, the report rebuilds each instance from how
the store says it was made (its generator spec or file; the content hash must match the stored
one), and then

* computes the exact energy-AoI front with the bi-objective dynamic program, and the weighted-sum
  and epsilon-constraint fronts over the dynamic program, and judges these and each route's own
  points from the matrix (its solves at the matrix's lambdas) against the exact front
  (:func:`uavbench.reports.pareto_quality.front_quality`);
* re-runs the refinement of each stored SCA cell with the same base trips, weights and conic solver,
  and keeps the waypoints, with the recomputed objective next to the stored one.

One solver thread throughout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from uavbench.reports.pareto_quality import Extremes, front_quality
from uavbench.status import HAS_ANSWER, Status, in_order

#: the front methods, and the formulation each mode's exact front is computed over
FRONT_FORMULATIONS = {"multi": "dp", "single": "dp-hamiltonian"}
FRONT_TIME_LIMIT_S = 120.0
CHECKED = in_order(HAS_ANSWER)


@dataclass
class FrontPanel:
    instance: str
    mode: str
    exact: np.ndarray
    weighted: np.ndarray | None
    matrix_points: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class FrontsResult:
    quality: pd.DataFrame
    panels: list[FrontPanel]
    notes: list[str]


@dataclass
class Trajectory:
    problem: str
    conic_solver: str
    depot_xy: np.ndarray
    sensors_xy: np.ndarray
    trips: list[list[int]]
    passes: dict[int, np.ndarray]
    radius_m: float
    stored_objective: float | None
    recomputed_objective: float
    energy_before_j: float
    energy_after_j: float
    avg_aoi_before_s: float
    avg_aoi_after_s: float


def rebuild_instance(spec: Any, expected_hash: str, name: str) -> tuple[Any | None, str]:
    """The instance a cell ran on, from its stored spec; (None, why) when it cannot be rebuilt."""
    from uavbench.instances.fileformat import load
    from uavbench.instances.instance import InstanceError
    from uavbench.matrix.config_model import GeneratorSpec

    if not isinstance(spec, dict):
        return None, f"instance {name}: the store keeps no description of how it was made"
    try:
        if "generator" in spec:
            gen = dict(spec["generator"])
            if isinstance(gen.get("data_mbit"), list):
                gen["data_mbit"] = tuple(gen["data_mbit"])
            instance = GeneratorSpec(**gen).build()
        elif "file" in spec:
            if not Path(spec["file"]).is_file():
                return None, f"instance {name}: its file {spec['file']} is no longer there"
            instance = load(spec["file"])
        else:
            return None, f"instance {name}: unknown description {sorted(spec)}"
    except (InstanceError, TypeError, ValueError, OSError) as exc:
        return None, f"instance {name} cannot be rebuilt: {exc}"
    if instance.content_hash() != expected_hash:
        return None, (
            f"instance {name}: the rebuilt instance differs from the stored one (hash "
            f"{instance.content_hash()[:12]} against {expected_hash[:12]}), so it is left out"
        )
    return instance, ""


def _instances(cells: pd.DataFrame) -> tuple[list[tuple[str, str, Any]], list[str]]:
    out, notes = [], []
    for (name, digest), g in cells.groupby(["instance_name", "instance_hash"], sort=True):
        instance, why = rebuild_instance(g["instance_spec"].iloc[0], str(digest), str(name))
        if instance is None:
            notes.append(why)
        else:
            out.append((str(name), str(digest), instance))
    return out, notes


def compute_fronts(
    sc: pd.DataFrame, time_limit_s: float = FRONT_TIME_LIMIT_S, progress: Callable[[str], None] | None = None
) -> FrontsResult:
    """Exact and approximate fronts of every instance of the annotated routing cells ``sc``."""
    from uavbench.formulations.dp import MAX_SENSORS
    from uavbench.formulations.pareto import build_front

    rows: list[dict[str, Any]] = []
    panels: list[FrontPanel] = []
    instances, notes = _instances(sc)
    for name, digest, instance in instances:
        for mode, formulation in FRONT_FORMULATIONS.items():
            mine = sc[(sc["instance_hash"] == digest) & (sc["mode"] == mode)]
            if mine.empty:
                continue
            if instance.num_sensors > MAX_SENSORS[mode]:
                notes.append(
                    f"{name}, {mode} mode: K = {instance.num_sensors} is beyond the exact dynamic "
                    f"program (K <= {MAX_SENSORS[mode]}), so no exact front"
                )
                continue
            if progress:
                progress(f"fronts of {name} ({mode} mode)")
            exact = build_front(instance, "pareto-dp", formulation, time_limit_s=time_limit_s)
            if not exact.complete:
                notes.append(f"{name}, {mode} mode: the exact front did not finish in {time_limit_s:g} s")
                continue
            x = exact.objective_array()
            extremes = Extremes.of_front(x)
            methods: list[tuple[str, np.ndarray, float, str]] = [
                (f"pareto-dp/{formulation} (exact)", x, exact.time_s, "computed")
            ]
            weighted_points = None
            for method in ("epsilon", "weighted-sum"):
                front = build_front(instance, method, formulation, time_limit_s=time_limit_s)
                label = f"{method}/{formulation}" + (" (step 0.01)" if method == "weighted-sum" else "")
                if front.status == Status.TIME_LIMIT:
                    label += " (time limit: partial)"
                methods.append((label, front.objective_array(), front.time_s, "computed"))
                if method == "weighted-sum":
                    weighted_points = front.objective_array()
            panel = FrontPanel(name, mode, x, weighted_points)
            ran = mine[~mine["energy_only"].astype(bool) & (mine["status"] != Status.NOT_APPLICABLE.value)]
            for route, g in ran.groupby("route"):
                ok = g[g["status"].isin(CHECKED) & g["energy_j"].notna() & g["avg_aoi_s"].notna()]
                pts = ok[["energy_j", "avg_aoi_s"]].to_numpy(dtype=float)
                lambdas = ", ".join(sorted(ok["objective_label"].unique()))
                methods.append(
                    (
                        f"matrix: {route}",
                        pts,
                        float(pd.to_numeric(ok["solve_time_s"]).sum()),
                        f"stored ({lambdas})" if lambdas else "stored (no checked answer)",
                    )
                )
                if len(pts):
                    panel.matrix_points[route] = pts
            panels.append(panel)
            for label, pts, seconds, origin in methods:
                q = front_quality(pts, x, extremes)
                rows.append(
                    {
                        "instance": name,
                        "K": instance.num_sensors,
                        "mode": mode,
                        "method": label,
                        "origin": origin,
                        "points": q.points,
                        "exact_points": q.exact_points,
                        "share_of_exact": q.share_recovered,
                        "hypervolume_ratio": q.hypervolume_ratio,
                        "igd_plus": q.igd_plus,
                        "epsilon_additive": q.epsilon_additive,
                        "time_s": seconds,
                    }
                )
    columns = [
        "instance",
        "K",
        "mode",
        "method",
        "origin",
        "points",
        "exact_points",
        "share_of_exact",
        "hypervolume_ratio",
        "igd_plus",
        "epsilon_additive",
        "time_s",
    ]
    return FrontsResult(pd.DataFrame(rows, columns=columns), panels, notes)


def compute_trajectories(
    rc: pd.DataFrame, progress: Callable[[str], None] | None = None
) -> tuple[list[Trajectory], list[str]]:
    """Re-run each stored SCA refinement (annotated refine cells ``rc``) to get its waypoints."""
    from uavbench.formulations.refinement.conic import conic_solver_info
    from uavbench.formulations.refinement.errors import RefinementError
    from uavbench.formulations.refinement.route import refine_route

    out: list[Trajectory] = []
    notes: list[str] = []
    cache: dict[str, Any] = {}
    for _, c in rc.iterrows():
        label = f"{c['problem_label']} sca/{c['solver']}"
        extra = c.get("extra") if isinstance(c.get("extra"), dict) else {}
        base = extra.get("base_route") or {}
        weights = c.get("weights") if isinstance(c.get("weights"), dict) else None
        if c["status"] not in CHECKED or not base.get("trips") or weights is None:
            notes.append(f"{label}: the stored cell ended {c['status']}, so there is no trajectory to recompute")
            continue
        if c["instance_hash"] not in cache:
            cache[c["instance_hash"]] = rebuild_instance(c["instance_spec"], c["instance_hash"], c["instance_name"])
        instance, why = cache[c["instance_hash"]]
        if instance is None or instance.layout is None:
            notes.append(f"{label}: {why or 'the instance has no physical layout'}")
            continue
        info = conic_solver_info(str(c["solver"]))
        if not info.available:
            notes.append(f"{label}: conic solver {c['solver']} is not available here ({info.reason})")
            continue
        if progress:
            progress(f"refining {label}")
        try:
            ref = refine_route(
                instance.layout,
                base["trips"],
                float(weights["energy"]),
                float(weights["aoi_sum"]),
                energy_before_j=float(base["energy_j"]),
                avg_aoi_before_s=float(base["avg_aoi_s"]),
                objective_constant=float(weights.get("constant", 0.0)),
                solver=str(c["solver"]),
            )
        except RefinementError as exc:
            notes.append(f"{label}: the recomputed refinement failed its check: {exc}")
            continue
        stored = c.get("objective")
        out.append(
            Trajectory(
                problem=str(c["problem_label"]),
                conic_solver=str(c["solver"]),
                depot_xy=np.asarray(instance.layout.depot_xy, dtype=float),
                sensors_xy=np.asarray(instance.layout.sensors_xy, dtype=float),
                trips=[list(t) for t in ref.trips],
                passes={int(p.sensor): p.waypoints for p in ref.passes if p.sensor is not None},
                radius_m=float(ref.radius_m),
                stored_objective=None if stored is None or pd.isna(stored) else float(stored),
                recomputed_objective=float(ref.objective_after) if ref.objective_after is not None else float("nan"),
                energy_before_j=ref.energy_before_j,
                energy_after_j=ref.energy_after_j,
                avg_aoi_before_s=ref.avg_aoi_before_s,
                avg_aoi_after_s=ref.avg_aoi_after_s,
            )
        )
    return out, notes
