"""Timing per route and class: shifted geometric means, scaled to the best route, with the
virtual best (the conventions are in :mod:`uavbench.reports.route_problems`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from uavbench.reports.route_problems import (
    SHIFT_S,
    is_answer_class,
    problem_limits,
    shifted_geometric_mean,
    time_matrix,
)

VIRTUAL_BEST = "virtual best"


def timing_table(rp: pd.DataFrame, shift: float = SHIFT_S, include_idle: bool = False) -> pd.DataFrame:
    """Per class and route: problems, attempted, solved, proven, shifted geometric mean of the solve time
    over all the class's problems (unsolved, not run or not applicable at the time limit) and scaled
    to the best route of the class, the same mean over the problems the route ran, and the shifted
    geometric mean of the model-build time; plus the virtual best route of each class. Routes that
    ran on no problem of a class (not applicable to any) are left out unless ``include_idle``. In a
    class of answers without proof, solved counts the problems answered, and there is no scaled time
    and no virtual best (the answers are not compared)."""
    rows = []
    for cls in sorted(rp["cls"].unique()) if not rp.empty else []:
        part = rp[rp["cls"] == cls]
        limits = problem_limits(rp, cls)
        times = time_matrix(rp, cls)
        counted = times.copy()
        for route in counted.columns:
            counted[route] = np.where(np.isfinite(times[route]), times[route], limits.reindex(times.index))
        block = []
        for route, g in part.groupby("route"):
            ran = g[g["attempted"]]
            if ran.empty and not include_idle:
                continue
            block.append(
                {
                    "class": cls,
                    "route": route,
                    "formulation": g["formulation"].iloc[0],
                    "solver": g["solver"].iloc[0],
                    "problems": len(limits),
                    "attempted": int(g["attempted"].sum()),
                    "solved": int(g["solved"].sum()),
                    "proven": int(g["proven"].sum()),
                    "sgm_solve_s": shifted_geometric_mean(counted[route], shift),
                    "sgm_solve_ran_s": shifted_geometric_mean(ran["counted_s"], shift) if len(ran) else float("nan"),
                    "sgm_build_s": shifted_geometric_mean(ran["build_s"], shift) if len(ran) else float("nan"),
                    "max_solve_ran_s": float(ran["counted_s"].max()) if len(ran) else float("nan"),
                }
            )
        if is_answer_class(cls):  # answers are not compared: no virtual best, no scaled time
            for r in block:
                r["scaled"] = float("nan")
            block.sort(key=lambda r: (r["sgm_solve_s"], r["route"]))
            rows.extend(block)
            continue
        best_time = times.min(axis=1)
        virtual = np.where(np.isfinite(best_time), best_time, limits.reindex(times.index))
        block.append(
            {
                "class": cls,
                "route": VIRTUAL_BEST,
                "formulation": "",
                "solver": "",
                "problems": len(limits),
                "attempted": len(limits),
                "solved": int(np.isfinite(best_time).sum()),
                "proven": int(np.isfinite(best_time).sum()),
                "sgm_solve_s": shifted_geometric_mean(virtual, shift),
                "sgm_solve_ran_s": float("nan"),
                "sgm_build_s": float("nan"),
                "max_solve_ran_s": float(np.max(virtual)) if len(virtual) else float("nan"),
            }
        )
        best = min((r["sgm_solve_s"] for r in block if r["route"] != VIRTUAL_BEST), default=float("nan"))
        for r in block:
            r["scaled"] = r["sgm_solve_s"] / best if best > 0 else float("nan")
        block.sort(key=lambda r: (r["route"] != VIRTUAL_BEST, r["scaled"], r["route"]))
        rows.extend(block)
    columns = [
        "class",
        "route",
        "formulation",
        "solver",
        "problems",
        "attempted",
        "solved",
        "proven",
        "sgm_solve_s",
        "scaled",
        "sgm_solve_ran_s",
        "sgm_build_s",
        "max_solve_ran_s",
    ]
    return pd.DataFrame(rows, columns=columns)


def idle_routes(rp: pd.DataFrame) -> dict[str, list[str]]:
    """Per class, the routes that ran on none of its problems (every cell not applicable)."""
    out: dict[str, list[str]] = {}
    if rp.empty:
        return out
    for (cls, route), g in rp.groupby(["cls", "route"]):
        if not g["attempted"].any():
            out.setdefault(str(cls), []).append(str(route))
    return out
