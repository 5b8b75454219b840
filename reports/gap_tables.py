"""Gaps and bounds: final and root gaps per cell and route, best bound against best known value per
problem, and the Benders bounds per iteration."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from uavbench.reports.route_problems import CHECKED

#: a relative gap at most this counts as closed
GAP_CLOSED = 1e-6


def _root_gap(row: pd.Series) -> float:
    extra = row.get("extra")
    if not isinstance(extra, dict):
        return float("nan")
    for key in ("root_gap", "root_relative_gap"):
        if isinstance(extra.get(key), (int, float)):
            return float(extra[key])
    bound = extra.get("root_bound", extra.get("root_dual_bound"))
    value = row.get("optimised_cost")
    if isinstance(bound, (int, float)) and value is not None and not pd.isna(value):
        return float(abs(value - bound) / max(abs(value), 1e-12))
    return float("nan")


def gap_cells(sc: pd.DataFrame) -> pd.DataFrame:
    """Every routing cell with an answer: objective, bound, final gap, and root gap where stored."""
    columns = [
        "class",
        "problem",
        "route",
        "status",
        "objective",
        "bound",
        "gap",
        "root_gap",
        "optimised_cost",
        "optimised_bound",
        "nodes",
        "solve_time_s",
    ]
    if sc.empty:
        return pd.DataFrame(columns=columns)
    part = sc[sc["attempted"]].copy()
    part["root_gap"] = part.apply(_root_gap, axis=1) if len(part) else []
    # the problem's name replaces its key
    part = part.drop(columns="problem").rename(columns={"cls": "class", "problem_label": "problem"})
    return part.sort_values(["class", "problem", "route"])[columns].reset_index(drop=True)


def gap_summary(sc: pd.DataFrame) -> pd.DataFrame:
    """Per class and route: cells that ran, cells with a final gap, how many left it open, its
    median and maximum; the same for the root gap where any cell stores one."""
    gc = gap_cells(sc)
    rows = []
    for (cls, route), g in gc.groupby(["class", "route"]):
        gaps = pd.to_numeric(g["gap"], errors="coerce").dropna()
        roots = pd.to_numeric(g["root_gap"], errors="coerce").dropna()
        rows.append(
            {
                "class": cls,
                "route": route,
                "cells": len(g),
                "with_gap": len(gaps),
                "open": int((gaps > GAP_CLOSED).sum()),
                "median_gap": float(gaps.median()) if len(gaps) else float("nan"),
                "max_gap": float(gaps.max()) if len(gaps) else float("nan"),
                "with_root_gap": len(roots),
                "median_root_gap": float(roots.median()) if len(roots) else float("nan"),
            }
        )
    return pd.DataFrame(
        rows,
        columns=[
            "class",
            "route",
            "cells",
            "with_gap",
            "open",
            "median_gap",
            "max_gap",
            "with_root_gap",
            "median_root_gap",
        ],
    )


def _routes_at(rows: pd.DataFrame, values: pd.Series, target: float, rtol: float) -> str:
    """The routes (at most three named) whose value equals ``target`` to ``rtol``."""
    if math.isnan(target):
        return ""
    near = values.notna() & np.isclose(values.fillna(np.inf), target, rtol=rtol, atol=1e-12)
    names = sorted(set(rows.loc[near, "route"]))
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def best_bound_table(sc: pd.DataFrame, rtol: float = GAP_CLOSED) -> pd.DataFrame:
    """Per problem: the best known value (least checked cost of any route) and the best bound
    (greatest proven bound of any route), which routes gave them, and the gap between the two. Costs
    are those the routes minimise, without the normalisation constant (as the cross-check compares)."""
    columns = [
        "class",
        "problem",
        "K",
        "best_known",
        "best_known_by",
        "best_bound",
        "best_bound_by",
        "gap",
        "closed",
        "routes_ran",
        "routes_solved",
    ]
    rows = []
    for (cls, _problem), g in sc.groupby(["cls", "problem"]) if not sc.empty else []:
        checked = g[g["status"].isin(CHECKED)]
        costs = pd.to_numeric(checked["optimised_cost"], errors="coerce")
        bounds = pd.to_numeric(checked["optimised_bound"], errors="coerce")
        known = float(costs.min()) if costs.notna().any() else float("nan")
        bound = float(bounds.max()) if bounds.notna().any() else float("nan")

        gap = (known - bound) / max(abs(known), 1e-12) if not (math.isnan(known) or math.isnan(bound)) else math.nan
        rows.append(
            {
                "class": cls,
                "problem": g["problem_label"].iloc[0],
                "K": int(g["num_sensors"].iloc[0]),
                "best_known": known,
                "best_known_by": _routes_at(checked, costs, known, rtol),
                "best_bound": bound,
                "best_bound_by": _routes_at(checked, bounds, bound, rtol),
                "gap": gap,
                "closed": bool(gap <= rtol) if not math.isnan(gap) else False,
                "routes_ran": int(g.loc[g["attempted"], "route"].nunique()),
                "routes_solved": int(g.loc[g["solved"], "route"].nunique()),
            }
        )
    return pd.DataFrame(rows, columns=columns).sort_values(["class", "K", "problem"]).reset_index(drop=True)


def benders_iterations(sc: pd.DataFrame) -> pd.DataFrame:
    """The per-iteration bounds that Benders routes store in their trace, one row per iteration."""
    rows = []
    for _, cell in sc.iterrows() if not sc.empty else []:
        trace = cell.get("trace")
        if not (isinstance(trace, list) and trace and isinstance(trace[0], dict) and "lower_bound" in trace[0]):
            continue
        for it in trace:
            rows.append(
                {
                    "cell_key": cell["cell_key"],
                    "class": cell["cls"],
                    "problem": cell["problem_label"],
                    "route": cell["route"],
                    "iteration": it.get("iteration"),
                    "lower_bound": it.get("lower_bound"),
                    "upper_bound": it.get("upper_bound"),
                    "best_upper_bound": it.get("best_upper_bound"),
                    "cut_type": it.get("cut_type"),
                    "master_time_s": it.get("master_time_s"),
                }
            )
    columns = [
        "cell_key",
        "class",
        "problem",
        "route",
        "iteration",
        "lower_bound",
        "upper_bound",
        "best_upper_bound",
        "cut_type",
        "master_time_s",
    ]
    return pd.DataFrame(rows, columns=columns)


def benders_table(iterations: pd.DataFrame, sc: pd.DataFrame) -> pd.DataFrame:
    """Per Benders cell with a stored trace: iterations, first and last lower bound, last best upper
    bound, the gap between them, and the cell's status."""
    rows = []
    status = dict(zip(sc["cell_key"], sc["status"], strict=True)) if not sc.empty else {}
    for key, g in iterations.groupby("cell_key", sort=False):
        g = g.sort_values("iteration")
        lb = pd.to_numeric(g["lower_bound"], errors="coerce")
        ub = pd.to_numeric(g["best_upper_bound"], errors="coerce")
        last_lb = float(lb.dropna().iloc[-1]) if lb.notna().any() else math.nan
        last_ub = float(ub.dropna().iloc[-1]) if ub.notna().any() else math.nan
        gap = (
            (last_ub - last_lb) / max(abs(last_ub), 1e-12)
            if not (math.isnan(last_lb) or math.isnan(last_ub))
            else math.nan
        )
        rows.append(
            {
                "class": g["class"].iloc[0],
                "problem": g["problem"].iloc[0],
                "route": g["route"].iloc[0],
                "status": status.get(key, ""),
                "iterations": len(g),
                "first_lower_bound": float(lb.dropna().iloc[0]) if lb.notna().any() else math.nan,
                "last_lower_bound": last_lb,
                "last_best_upper_bound": last_ub,
                "gap": gap,
            }
        )
    columns = [
        "class",
        "problem",
        "route",
        "status",
        "iterations",
        "first_lower_bound",
        "last_lower_bound",
        "last_best_upper_bound",
        "gap",
    ]
    out = pd.DataFrame(rows, columns=columns)
    return out.sort_values(["class", "problem", "route"]).reset_index(drop=True) if len(out) else out
