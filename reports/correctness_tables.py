"""Correctness: how every cell ended, each mismatch, each cross-route disagreement and each failure."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from uavbench.reports.route_problems import annotate, first_line
from uavbench.status import Status


def status_table(cells: pd.DataFrame) -> pd.DataFrame:
    """How many cells ended in each status, per class (refinements as their own class)."""
    a = annotate(cells)
    if a.empty:
        return pd.DataFrame(columns=["class", "cells"])
    a["class"] = np.where(a["kind"].fillna("solve") == "refine", "SCA refinement", a["cls"])
    table = pd.crosstab(a["class"], a["status"]).reset_index()
    table.columns.name = None
    table.insert(1, "cells", table.drop(columns="class").sum(axis=1))
    return table


def mismatch_table(cells: pd.DataFrame) -> pd.DataFrame:
    """Every cell whose final status is ``mismatch``: the checker or another route contradicts its claim."""
    a = annotate(cells)
    columns = ["route", "problem", "K", "run_status", "checker", "cross_check", "message"]
    if a.empty:
        return pd.DataFrame(columns=columns)
    rows = []
    for _, c in a[a["status"] == Status.MISMATCH.value].iterrows():
        checker = c.get("checker") if isinstance(c.get("checker"), dict) else {}
        cross = c.get("cross_check") if isinstance(c.get("cross_check"), dict) else {}
        ck = (
            ""
            if not checker
            else (
                "agrees"
                if checker.get("agrees")
                else f"disagrees (relative difference {checker.get('relative_difference')})"
            )
        )
        rows.append(
            {
                "route": c["route"],
                "problem": c["problem_label"],
                "K": c["num_sensors"],
                "run_status": c["run_status"],
                "checker": ck,
                "cross_check": "; ".join(cross.get("disagreements", []) or []),
                "message": first_line(c.get("message")),
            }
        )
    return pd.DataFrame(rows, columns=columns)


def disagreement_table(disagreements: pd.DataFrame, cells: pd.DataFrame) -> pd.DataFrame:
    """Each cross-route contradiction of the reported revision, with both routes named."""
    columns = ["kind", "problem", "at_fault", "contradicted_by", "value", "other_value", "detail"]
    if disagreements.empty or cells.empty:
        return pd.DataFrame(columns=columns)
    a = annotate(cells).set_index("cell_key")
    revision = cells["code_revision"].iloc[0]
    part = disagreements
    if "code_revision" in part.columns:
        part = part[part["code_revision"] == revision]
    rows = []
    for _, d in part.iterrows():
        own = a.loc[d["cell_key"]] if d["cell_key"] in a.index else None
        other = a.loc[d["other_cell_key"]] if d["other_cell_key"] in a.index else None
        rows.append(
            {
                "kind": d.get("kind"),
                "problem": own["problem_label"] if own is not None else "",
                "at_fault": own["route"] if own is not None else d["cell_key"],
                "contradicted_by": other["route"] if other is not None else d["other_cell_key"],
                "value": d.get("value"),
                "other_value": d.get("other_value"),
                "detail": d.get("detail"),
            }
        )
    return pd.DataFrame(rows, columns=columns)


def failure_table(cells: pd.DataFrame, statuses: Iterable[str]) -> pd.DataFrame:
    """Cells that failed outright (error, crash, kill, memory, infeasible, ...), with their message."""
    a = annotate(cells)
    columns = ["status", "route", "problem", "K", "wall_time_s", "message"]
    if a.empty:
        return pd.DataFrame(columns=columns)
    part = a[a["status"].isin(list(statuses))]
    label = np.where(part["kind"].fillna("solve") == "refine", "sca/" + part["solver"].astype(str), part["route"])
    out = pd.DataFrame(
        {
            "status": part["status"],
            "route": label,
            "problem": part["problem_label"],
            "K": part["num_sensors"],
            "wall_time_s": part["wall_time_s"],
            "message": part["message"].map(first_line),
        }
    )
    return out.sort_values(["status", "route"]).reset_index(drop=True)
