"""SCA refinement: per refinement cell, the route before and after, and every SCA iteration."""

from __future__ import annotations

import pandas as pd

from uavbench.reports.route_problems import cells_of_kind, first_line, route_label
from uavbench.status import Status


def refinement_cells(cells: pd.DataFrame) -> pd.DataFrame:
    """The annotated SCA refinement cells (not the routing ones)."""
    return cells_of_kind(cells, "refine")


def refinement_table(rc: pd.DataFrame) -> pd.DataFrame:
    """Per SCA refinement cell: the base route, the conic solver, energy and average AoI before and
    after, passes, SCA iterations and times."""
    rows = []
    for _, c in rc.iterrows():
        extra = c.get("extra") if isinstance(c.get("extra"), dict) else {}
        ref = extra.get("refinement") or {}
        spec = extra.get("refine") or {}
        before, after = ref.get("before") or {}, ref.get("after") or {}
        trace = c.get("trace") if isinstance(c.get("trace"), list) else []
        rows.append(
            {
                "problem": c["problem_label"],
                "K": c["num_sensors"],
                "base_route": route_label(spec.get("route", "?"), spec.get("route_solver")),
                "conic_solver": c["solver"],
                "status": c["status"],
                "energy_before_j": before.get("energy_j"),
                "energy_after_j": after.get("energy_j"),
                "energy_change": (ref.get("change") or {}).get("energy"),
                "avg_aoi_before_s": before.get("avg_aoi_s"),
                "avg_aoi_after_s": after.get("avg_aoi_s"),
                "avg_aoi_change": (ref.get("change") or {}).get("avg_aoi"),
                "objective_before": before.get("objective"),
                "objective_after": after.get("objective"),
                "passes": len(trace),
                "sca_iterations": int(sum(int(p.get("iterations") or 0) for p in trace)),
                "compile_s": c.get("build_time_s"),
                "solve_s": c.get("solve_time_s"),
                "message": first_line(c.get("message")) if c["status"] not in (Status.FEASIBLE, Status.OPTIMAL) else "",
            }
        )
    columns = [
        "problem",
        "K",
        "base_route",
        "conic_solver",
        "status",
        "energy_before_j",
        "energy_after_j",
        "energy_change",
        "avg_aoi_before_s",
        "avg_aoi_after_s",
        "avg_aoi_change",
        "objective_before",
        "objective_after",
        "passes",
        "sca_iterations",
        "compile_s",
        "solve_s",
        "message",
    ]
    return pd.DataFrame(rows, columns=columns)


def sca_history(rc: pd.DataFrame) -> pd.DataFrame:
    """Every SCA iteration of every stored pass: the true pass objective per iteration."""
    rows = []
    for _, c in rc.iterrows():
        for p in c.get("trace") if isinstance(c.get("trace"), list) else []:
            for h in p.get("history") or []:
                rows.append(
                    {
                        "cell_key": c["cell_key"],
                        "problem": c["problem_label"],
                        "conic_solver": c["solver"],
                        "sensor": p.get("sensor"),
                        "iteration": h.get("iteration"),
                        "stage": h.get("stage"),
                        "true_objective": h.get("true_objective"),
                        "relative_change": h.get("relative_change"),
                    }
                )
    columns = [
        "cell_key",
        "problem",
        "conic_solver",
        "sensor",
        "iteration",
        "stage",
        "true_objective",
        "relative_change",
    ]
    return pd.DataFrame(rows, columns=columns)
