"""The cells of a results store annotated for the report's tables (route, class, problem, counted
time), and pooled into one row per route and problem; every table module builds on these.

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


def first_line(text: Any, limit: int = 240) -> str:
    """The first line of a message, cut to ``limit`` characters (a table cell holds one line)."""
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


def cells_of_kind(cells: pd.DataFrame, kind: str) -> pd.DataFrame:
    """The annotated cells of one kind: ``solve`` (routing; cells of older stores have no kind) or
    ``refine`` (SCA refinement)."""
    a = annotate(cells)
    if a.empty:
        return a
    return a[a["kind"].fillna("solve") == kind].reset_index(drop=True)


def solve_cells(cells: pd.DataFrame) -> pd.DataFrame:
    """The annotated routing cells (not the SCA refinements)."""
    return cells_of_kind(cells, "solve")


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


def solved_matrix(part: pd.DataFrame, value: str) -> pd.DataFrame:
    """problems x routes of the route-problem rows ``part`` (sorted both ways): ``value`` where the
    route solved the problem, else inf (not solved, not run, or not applicable). The cost matrix of
    a performance profile."""
    solved = part[part["solved"]]
    table = solved.pivot_table(index="problem", columns="route", values=value, aggfunc="first")
    problems = sorted(part["problem"].unique())
    routes = sorted(part["route"].unique())
    table = table.reindex(index=problems, columns=routes)
    return table.astype(float).fillna(np.inf)


def time_matrix(rp: pd.DataFrame, cls: str, value: str = "counted_s") -> pd.DataFrame:
    """problems x routes of one class: the value where the route solved the problem, else inf."""
    return solved_matrix(rp[rp["cls"] == cls], value)


def problem_limits(rp: pd.DataFrame, cls: str) -> pd.Series:
    """Each problem of the class with its time limit (the largest of its cells')."""
    part = rp[rp["cls"] == cls]
    return part.groupby("problem")["time_limit_s"].max()
