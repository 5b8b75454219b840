"""The report's tables, computed with pandas from the cells of a results store.

Conventions (as in Mittelmann's benchmarks and MIPLIB's):

* A *route* is a formulation with a solver (``flow-strong/highs``), or a formulation alone when it
  needs no solver (``dp``).
* A *problem* is what the cross-route check compares: one instance, one mode and the weights a route
  actually minimises (the store's ``group_key``); so the three lambdas of an energy-only route are one
  problem, solved three times. Problems are compared within one *class*: multi-return, single tour,
  or energy only.
* A cell is *solved* when its final status is ``optimal`` (the solver said so, the checker agreed and
  no other route contradicted it). A route that did not solve a problem, did not run on it, or could
  not (``not_applicable``) is counted at the problem's time limit.
* Routes that answer without proving optimality (the closed-form star, the heuristic: formulations
  whose ``FormulationInfo.exact`` is False) are timed as a class of their own, "CLASS, answers
  without proof": there a problem counts as done when the route answered it (a checked answer,
  ``optimal`` or ``feasible``), at its own time, and ``proven`` says how many answers were proven
  optimal. They are neither failures nor part of the exact routes' comparison (no scaled time, no
  virtual best).
* Time is the solver's solve time; model-build time is reported apart. Means are shifted geometric
  means with a shift of 10 s: ``exp(mean(log(t + 10))) - 10``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from functools import cache
from typing import Any

import numpy as np
import pandas as pd

from uavbench.status import HAS_ANSWER, Status, in_order

SHIFT_S = 10.0
CHECKED = in_order(HAS_ANSWER)
SOLVED = "optimal"
ANSWERED = ("optimal", "feasible")
#: the suffix of the class of routes that answer without proof
ANSWERS_WITHOUT_PROOF = "answers without proof"
GAP_CLOSED = 1e-6
VIRTUAL_BEST = "virtual best"


# --------------------------------------------------------------------------- basic helpers


def shifted_geometric_mean(values: Iterable[float], shift: float = SHIFT_S) -> float:
    """``exp(mean(log(v + shift))) - shift``; NaN for no values."""
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return float("nan")
    if not np.all(np.isfinite(v)):
        raise ValueError("shifted geometric mean of non-finite values")
    if np.any(v + shift <= 0):
        raise ValueError(f"every value must exceed -shift = {-shift:g}")
    # shift * (exp(mean(log(1 + v / shift))) - 1): the same value, exact for all-zero inputs
    return float(shift * np.expm1(np.mean(np.log1p(v / shift))))


def route_label(formulation: Any, solver: Any) -> str:
    if solver in (None, "", "none") or (isinstance(solver, float) and math.isnan(solver)):
        return str(formulation)
    return f"{formulation}/{solver}"


def problem_class(mode: Any, energy_only: Any) -> str:
    if bool(energy_only) and not (isinstance(energy_only, float) and math.isnan(energy_only)):
        return f"energy only ({mode})"
    return {"multi": "multi-return", "single": "single tour"}.get(str(mode), str(mode))


@cache
def is_exact(formulation: Any) -> bool:
    """Whether the formulation proves what it answers (unknown names count as exact)."""
    from uavbench.formulations import UnknownFormulation, get_formulation

    try:
        return bool(get_formulation(str(formulation)).info.exact)
    except (UnknownFormulation, ImportError):
        return True


def answer_class(cls: str) -> str:
    """The class a non-exact route of class ``cls`` is timed in."""
    return f"{cls}, {ANSWERS_WITHOUT_PROOF}"


def is_answer_class(cls: Any) -> bool:
    return str(cls).endswith(ANSWERS_WITHOUT_PROOF)


def approximate_normalisation(row: pd.Series | dict[str, Any]) -> bool:
    """True when the cell's lambda was scaled by ``--normalisation approx`` extremes (not proven)."""
    norm = row.get("normalisation")
    if isinstance(norm, str) and norm:
        try:
            norm = json.loads(norm)
        except ValueError:
            return False
    return isinstance(norm, dict) and norm.get("exact") is False


def objective_label(row: pd.Series | dict[str, Any]) -> str:
    lam = row.get("lam")
    if lam is not None and not pd.isna(lam):
        return f"λ={float(lam):g}" + (" (approx. normalisation)" if approximate_normalisation(row) else "")
    a, b = row.get("weight_a"), row.get("weight_b")
    if a is not None and not pd.isna(a):
        return f"w=({float(a):g}, {float(b or 0.0):g})"
    return "?"


def _problem_key(row: pd.Series) -> str:
    key = row.get("group_key")
    if isinstance(key, str) and key:
        return key
    return "|".join(str(row.get(c)) for c in ("instance_hash", "mode", "energy_only", "lam", "weight_a", "weight_b"))


def _problem_label(row: pd.Series) -> str:
    if bool(row.get("energy_only")):
        return f"{row['instance_name']} (energy)"
    return f"{row['instance_name']} {objective_label(row)}"


def _first_line(text: Any, limit: int = 240) -> str:
    if not isinstance(text, str):
        return ""
    line = text.strip().splitlines()[0] if text.strip() else ""
    return line if len(line) <= limit else line[: limit - 1] + "…"


# --------------------------------------------------------------------------- the cells, annotated


def annotate(cells: pd.DataFrame) -> pd.DataFrame:
    """Every cell with its route, class, problem, objective label, solved flag and counted time."""
    out = cells.copy()
    if out.empty:
        for column in (
            "route",
            "cls",
            "problem",
            "problem_label",
            "objective_label",
            "solved",
            "attempted",
            "exact",
            "done",
            "counted_s",
        ):
            out[column] = pd.Series(dtype=object)
        return out
    out["route"] = [route_label(f, s) for f, s in zip(out["formulation"], out["solver"], strict=True)]
    out["cls"] = [problem_class(m, e) for m, e in zip(out["mode"], out["energy_only"], strict=True)]
    out["problem"] = out.apply(_problem_key, axis=1)
    out["problem_label"] = out.apply(_problem_label, axis=1)
    out["objective_label"] = out.apply(objective_label, axis=1)
    out["solved"] = out["status"] == SOLVED
    out["attempted"] = out["status"] != Status.NOT_APPLICABLE.value
    out["exact"] = [is_exact(f) for f in out["formulation"]]
    # done: what the route's time counts for -- a proof for exact routes, a checked answer for the others
    out["done"] = np.where(out["exact"], out["solved"], out["status"].isin(ANSWERED))
    solve = pd.to_numeric(out["solve_time_s"], errors="coerce").fillna(0.0)
    limit = pd.to_numeric(out["time_limit_s"], errors="coerce")
    out["counted_s"] = np.where(out["done"], solve, limit)
    return out


def solve_cells(cells: pd.DataFrame) -> pd.DataFrame:
    """The annotated routing cells (not the SCA refinements)."""
    a = annotate(cells)
    if a.empty:
        return a
    return a[a["kind"].fillna("solve") == "solve"].reset_index(drop=True)


def route_problem(sc: pd.DataFrame) -> pd.DataFrame:
    """One row per (class, route, problem): repeats and same-problem cells pooled. A problem counts
    as solved by a route when every cell of it that ran is done (proven; answered, for a route that
    answers without proof, whose rows go to its class's "answers without proof"); its time is their
    mean counted time; ``proven`` when every cell that ran is optimal."""
    if sc.empty:
        return pd.DataFrame(
            columns=[
                "cls",
                "route",
                "problem",
                "attempted",
                "solved",
                "proven",
                "counted_s",
                "build_s",
                "time_limit_s",
                "nodes",
                "num_sensors",
                "problem_label",
                "formulation",
                "solver",
                "formulation_kind",
                "cells",
            ]
        )
    rows = []
    for (cls, route, problem), g in sc.groupby(["cls", "route", "problem"], sort=True):
        ran = g[g["attempted"]]
        attempted = not ran.empty
        solved = attempted and bool(ran["done"].all())
        nodes = pd.to_numeric(ran["nodes"], errors="coerce")
        rows.append(
            {
                "cls": cls if bool(g["exact"].iloc[0]) else answer_class(cls),
                "route": route,
                "problem": problem,
                "attempted": attempted,
                "solved": solved,
                "proven": attempted and bool(ran["solved"].all()),
                "counted_s": float(ran["counted_s"].mean()) if attempted else float(g["time_limit_s"].max()),
                "build_s": float(pd.to_numeric(ran["build_time_s"], errors="coerce").fillna(0).mean())
                if attempted
                else float("nan"),
                "time_limit_s": float(g["time_limit_s"].max()),
                "nodes": float(nodes.mean()) if attempted and nodes.notna().all() else float("nan"),
                "num_sensors": int(g["num_sensors"].iloc[0]),
                "problem_label": g["problem_label"].iloc[0],
                "formulation": g["formulation"].iloc[0],
                "solver": g["solver"].iloc[0],
                "formulation_kind": g["formulation_kind"].iloc[0],
                "cells": len(g),
            }
        )
    return pd.DataFrame(rows)


def time_matrix(rp: pd.DataFrame, cls: str, value: str = "counted_s") -> pd.DataFrame:
    """problems x routes of one class: the value where the route solved the problem, else inf
    (not solved, not run, or not applicable)."""
    part = rp[rp["cls"] == cls]
    solved = part[part["solved"]]
    table = solved.pivot_table(index="problem", columns="route", values=value, aggfunc="first")
    problems = sorted(part["problem"].unique())
    routes = sorted(part["route"].unique())
    table = table.reindex(index=problems, columns=routes)
    return table.astype(float).fillna(np.inf)


def _problem_limits(rp: pd.DataFrame, cls: str) -> pd.Series:
    part = rp[rp["cls"] == cls]
    return part.groupby("problem")["time_limit_s"].max()


# --------------------------------------------------------------------------- timing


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
        limits = _problem_limits(rp, cls)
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


# --------------------------------------------------------------------------- gaps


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
    part = part.rename(columns={"cls": "class", "problem_label": "problem_name"})
    part = part.sort_values(["class", "problem_name", "route"])
    out = part[
        [
            "class",
            "problem_name",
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
    ]
    return out.rename(columns={"problem_name": "problem"}).reset_index(drop=True)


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


# --------------------------------------------------------------------------- correctness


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
                "message": _first_line(c.get("message")),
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
            "message": part["message"].map(_first_line),
        }
    )
    return out.sort_values(["status", "route"]).reset_index(drop=True)


# --------------------------------------------------------------------------- SCA refinement


def refinement_cells(cells: pd.DataFrame) -> pd.DataFrame:
    a = annotate(cells)
    if a.empty:
        return a
    return a[a["kind"] == "refine"].reset_index(drop=True)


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
                "message": _first_line(c.get("message"))
                if c["status"] not in (Status.FEASIBLE, Status.OPTIMAL)
                else "",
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


# --------------------------------------------------------------------------- the runs


def runs_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Each run of the runner: what ran, where, and how it ended."""
    rows = []
    for _, r in runs.sort_values("started_at").iterrows() if not runs.empty else []:
        machine = r.get("machine") if isinstance(r.get("machine"), dict) else {}
        rows.append(
            {
                "run_id": r.get("run_id"),
                "config": r.get("config_name"),
                "source": r.get("config_source"),
                "state": r.get("state"),
                "started_at": r.get("started_at"),
                "finished_at": r.get("finished_at"),
                "cells_planned": r.get("cells_planned"),
                "cells_run": r.get("cells_run"),
                "wall_time_s": r.get("wall_time_s"),
                "executor": r.get("executor"),
                "code_revision": r.get("code_revision"),
                "git_revision": r.get("git_revision"),
                "hostname": machine.get("hostname"),
                "cpu_model": machine.get("cpu_model"),
                "cpu_count": machine.get("cpu_count"),
                "usable_cores": machine.get("usable_cores"),
                "python": machine.get("python"),
                "platform": machine.get("platform"),
            }
        )
    columns = [
        "run_id",
        "config",
        "source",
        "state",
        "started_at",
        "finished_at",
        "cells_planned",
        "cells_run",
        "wall_time_s",
        "executor",
        "code_revision",
        "git_revision",
        "hostname",
        "cpu_model",
        "cpu_count",
        "usable_cores",
        "python",
        "platform",
    ]
    return pd.DataFrame(rows, columns=columns)


def packages_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Package versions, one column per run (the runner's own environment)."""
    table: dict[str, dict[str, Any]] = {}
    for _, r in runs.sort_values("started_at").iterrows() if not runs.empty else []:
        packages = r.get("packages") if isinstance(r.get("packages"), dict) else {}
        table[str(r.get("run_id"))] = {k: (v if v is not None else "not installed") for k, v in packages.items()}
    if not table:
        return pd.DataFrame(columns=["package"])
    out = pd.DataFrame(table)
    out.index.name = "package"
    return out.reset_index()


def machines_table(cells: pd.DataFrame) -> pd.DataFrame:
    """The machines the cells ran on (each worker reports its own), with the number of cells."""
    keys = ["hostname", "cpu_model", "cpu_count", "usable_cores", "python", "platform", "executor"]
    if cells.empty:
        return pd.DataFrame(columns=[*keys, "cells"])
    part = cells[keys].astype(str)
    return part.value_counts().rename("cells").reset_index()
