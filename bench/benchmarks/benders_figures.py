"""Closing-note figures of the Benders issue: every Benders route x master solver beside the direct
``flow``, ``flow-strong`` and ``position`` models on the same solvers, 1 thread, and the choice of
subproblem solver (closed form, HiGHS, Clarabel, OSQP) on the strong branch-and-cut route.

Cases: the authors' reference instance (K = 8) with ``--weights 1,1`` and at lambda = 0.5, and
uniform instances (``generate(K, seed=1)``) K = 10, 12, 15 at lambda = 0.5. For lambda the exact
normalisation (lexicographic extremes by the dynamic program) is computed once per instance here and
every cell gets the same raw weights (``--weights A,B``), so all cells optimise one objective and no
cell spends its time on normalising; objectives are therefore the weighted cost without the P2
constant (it is in the JSON). The ``dp`` cell gives each case's exact optimum, against which every
"optimal" answer is checked (column "vs dp").

Each cell is one ``uavbench solve ... --json`` in a subprocess under ``timeout`` (the per-cell time
limit plus a grace), so a hang or a crash costs one cell. A route x solver that ran out of time is
not run again on a later case of the same or a larger K (marked "skipped"). Not a test: run

    nice python bench/benchmarks/benders_figures.py --out DIR [--time-limit 120] [--sizes 10,12,15]

and read DIR/benders_figures.md and DIR/benders_figures.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from uavbench.formulations.dp import solve_dp
from uavbench.formulations.solvers import Capability, get_solver
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.fileformat import import_coefficients, save
from uavbench.instances.generate import generate
from uavbench.instances.instance import Instance
from uavbench.normalisation import Normalisation

REFERENCE = Path(__file__).resolve().parents[2] / "tests" / "data" / "reference" / "BDforUavPath"
MASTERS = ["highs", "scip", "mathopt-scip", "gurobi"]
BENDERS = ["benders", "benders-strong", "benders-bc", "benders-bc-strong"]
DIRECT = ["flow", "flow-strong", "position"]
SUBPROBLEM_SOLVERS = ["closed-form", "highs", "clarabel", "osqp"]
SUBPROBLEM_MASTERS = ["scip", "gurobi"]
SUBPROBLEM_ROUTE = "benders-bc-strong"
GRACE_S = 60.0
RTOL = 1e-6


# -- cases -----------------------------------------------------------------------------------------


def exact_weights(instance: Instance, lam: float) -> tuple[Weights, dict[str, Any]]:
    """P2's weights at lambda from the exact lexicographic extremes (dynamic program, any K here)."""
    a_trips = solve_dp(instance, Weights(0.0, 1.0), Weights(1.0, 0.0), "multi")
    e_trips = solve_dp(instance, Weights(1.0, 0.0), Weights(0.0, 1.0), "multi")
    a_ev, e_ev = evaluate(instance, a_trips), evaluate(instance, e_trips)
    norm = Normalisation(
        e_min=e_ev.energy_j, e_max=a_ev.energy_j, a_min=a_ev.avg_aoi_s, a_max=e_ev.avg_aoi_s, method="dp"
    )
    weights = norm.weights(lam, instance.num_sensors)
    return weights, {**norm.to_dict(), "lambda": lam, "constant": weights.constant}


def build_cases(sizes: list[int], folder: Path) -> list[dict[str, Any]]:
    folder.mkdir(parents=True, exist_ok=True)
    ref = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    instances = [("reference K=8", ref)] + [(f"uniform K={k}", generate(k, seed=1)) for k in sizes]
    cases: list[dict[str, Any]] = []
    for label, inst in instances:
        path = folder / f"{inst.name}-K{inst.num_sensors}.json"
        save(inst, path)
        if label.startswith("reference"):
            cases.append(
                {
                    "case": f"{label}, w 1,1",
                    "k": inst.num_sensors,
                    "path": str(path),
                    "weights": (1.0, 1.0),
                    "normalisation": None,
                }
            )
        w, extremes = exact_weights(inst, 0.5)
        cases.append(
            {
                "case": f"{label}, lambda 0.5",
                "k": inst.num_sensors,
                "path": str(path),
                "weights": (w.energy, w.aoi_sum),
                "normalisation": extremes,
            }
        )
    return cases


def available_masters() -> list[str]:
    out = []
    for name in MASTERS:
        adapter = get_solver(name)
        if adapter.probe().available and Capability.MIP in adapter.capabilities:
            out.append(name)
    return out


def cell_list(masters: list[str]) -> list[tuple[str, str | None]]:
    cells: list[tuple[str, str | None]] = [("dp", None)]
    for formulation in BENDERS:
        cells += [(formulation, m) for m in masters]
    if "scip" in masters:
        cells.append(("benders-scip", "scip"))
    for formulation in DIRECT:
        cells += [(formulation, m) for m in masters]
    return cells


# -- one cell ----------------------------------------------------------------------------------------


def uavbench_command() -> list[str]:
    exe = shutil.which("uavbench")
    return [exe] if exe else [sys.executable, "-m", "uavbench"]


def run_cell(
    case: dict[str, Any], formulation: str, solver: str | None, limit: float, subproblem: str | None = None
) -> dict[str, Any]:
    a, b = case["weights"]
    cmd = [
        "timeout",
        "-k",
        "10",
        f"{limit + GRACE_S:g}",
        *uavbench_command(),
        "solve",
        case["path"],
        "-f",
        formulation,
        "--weights",
        f"{a!r},{b!r}",
        "--threads",
        "1",
        "--json",
    ]
    if solver is not None:
        cmd += ["-s", solver, "--time-limit", f"{limit:g}"]
    if subproblem is not None:
        cmd += ["--subproblem-solver", subproblem]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    row: dict[str, Any] = {
        "case": case["case"],
        "k": case["k"],
        "formulation": formulation,
        "solver": solver or "none",
        "subproblem": subproblem,
        "wall_s": wall,
        "returncode": proc.returncode,
    }
    try:
        result = json.loads(proc.stdout)
    except json.JSONDecodeError:
        killed = proc.returncode in (124, 137)
        last = (proc.stderr.strip().splitlines() or [f"exit code {proc.returncode}"])[-1]
        row.update(
            status="killed" if killed else "crashed",
            message=f"no answer within {limit + GRACE_S:g} s" if killed else last,
        )
        return row
    extra = result.get("extra", {})
    row.update(
        status=result["status"],
        message=result.get("message", ""),
        objective=result.get("objective"),
        cost=(result.get("optimised") or {}).get("cost"),
        bound=result.get("bound"),
        time_s=float(result.get("solve_time_s", 0.0)) + float(result.get("build_time_s", 0.0)),
        nodes=result.get("nodes"),
        iterations=extra.get("num_iterations", extra.get("separations", extra.get("benders_calls"))),
        optimality_cuts=extra.get("optimality_cuts", extra.get("benders_optimality_cuts")),
        feasibility_cuts=extra.get("feasibility_cuts", extra.get("benders_feas_cuts")),
        sec_cuts=extra.get("sec_cuts"),
        separations=extra.get("separations"),
        separation_time_s=extra.get("separation_time_s"),
        subproblem_lp_time_s=extra.get("subproblem_lp_time_s"),
        suspect_cuts=extra.get("suspect_cuts"),
        max_dual_infeasibility=extra.get("max_dual_infeasibility"),
        max_optimality_cut_error=extra.get("max_optimality_cut_error"),
        theta_minus_g=extra.get("theta_minus_g"),
        checker_agrees=bool((result.get("checker") or {}).get("agrees")),
        extra=extra,
    )
    return row


def judge(row: dict[str, Any], optimum: float | None) -> str:
    """'ok' when an optimal answer matches dp, 'WRONG' when it does not; '' otherwise."""
    if row.get("status") != "optimal" or optimum is None or row.get("cost") is None:
        return ""
    return "ok" if abs(row["cost"] - optimum) <= RTOL * max(1.0, abs(optimum)) else "WRONG"


# -- tables ----------------------------------------------------------------------------------------------


def fmt(value: Any, spec: str = "") -> str:
    if value is None or value == "":
        return ""
    if isinstance(value, float):
        return format(value, spec or ".4g")
    return str(value)


def time_cell(row: dict[str, Any]) -> str:
    status = row["status"]
    if status == "optimal":
        mark = "" if row.get("vs_dp") != "WRONG" else " WRONG"
        return f"{row['time_s']:.2f}{mark}"
    if status == "not_applicable":
        return "n/a"
    if status == "skipped":
        return "skipped"
    if status == "time_limit":
        cost, bound = row.get("objective"), row.get("bound")
        gap = "" if cost is None or bound is None else f" gap {max(0.0, cost - bound) / max(abs(cost), 1e-10):.1%}"
        return f"limit{gap}"
    return status


def markdown(
    rows: list[dict[str, Any]],
    sub_rows: list[dict[str, Any]],
    cases: list[dict[str, Any]],
    args: argparse.Namespace,
    started: float,
) -> str:
    names = [c["case"] for c in cases]
    lines = [
        f"# Benders routes vs the direct model ({time.strftime('%Y-%m-%d %H:%M')})",
        "",
        f"1 thread, per-cell time limit {args.time_limit:g} s (cell killed at +{GRACE_S:g} s), "
        f"{platform.processor() or platform.machine()}, {platform.python_version()}; total wall "
        f"{(time.perf_counter() - started) / 60:.1f} min. Times: build + solve of the route (s) to a proven "
        "optimum; 'limit' = time limit (with the gap when a solution and bound exist); 'skipped' = ran out of "
        "time on an earlier case of the same or a smaller K; "
        "'n/a' = not applicable (no lazy-constraint callback / no Benders framework). Every "
        "optimal answer is compared with dp (WRONG is printed if it differs by more than 1e-6).",
        "",
        "## Time to optimality (s)",
        "",
        "| formulation | solver | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    keys: list[tuple[str, str]] = []
    for r in rows:
        if (r["formulation"], r["solver"]) not in keys:
            keys.append((r["formulation"], r["solver"]))
    by = {(r["formulation"], r["solver"], r["case"]): r for r in rows}
    for f, s in keys:
        cells = [time_cell(by[(f, s, n)]) if (f, s, n) in by else "" for n in names]
        lines.append(f"| {f} | {s} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Details",
        "",
        "iterations: master solves (classic), separator calls (branch-and-cut), SCIP Benders calls (benders-scip); "
        "cuts: optimality / feasibility (Farkas or closed-form ray) / subtour elimination; nodes: branch-and-bound "
        "nodes (classic: summed over the masters).",
        "",
        "| case | formulation | solver | status | objective | vs dp | time s | iterations | opt cuts | feas cuts "
        "| SEC cuts | nodes |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["status"] in ("not_applicable", "skipped"):
            continue
        lines.append(
            f"| {r['case']} | {r['formulation']} | {r['solver']} | {r['status']} | {fmt(r.get('objective'), '.10g')} "
            f"| {r.get('vs_dp', '')} | {fmt(r.get('time_s'), '.2f')} | {fmt(r.get('iterations'))} "
            f"| {fmt(r.get('optimality_cuts'))} | {fmt(r.get('feasibility_cuts'))} | {fmt(r.get('sec_cuts'))} "
            f"| {fmt(r.get('nodes'))} |"
        )
    if sub_rows:
        lines += [
            "",
            f"## Subproblem solver on {SUBPROBLEM_ROUTE} (reference K = 8)",
            "",
            "time/separation: separation time (LP solves, or the closed form) per separator call; suspect cuts: cuts "
            "from duals infeasible by more than 1e-9 (relative); cut error: the largest error any optimality cut can "
            "have anywhere, from those duals (an optimal claim stands only if it is within 1e-6 of the objective).",
            "",
            "| case | master | subproblem | status | objective | vs dp | time s | separations | ms/separation "
            "| opt cuts | SEC cuts | nodes | suspect cuts | max dual infeas. | max cut error |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sub_rows:
            per = ""
            if r.get("separations") and r.get("separation_time_s") is not None:
                per = f"{1000.0 * r['separation_time_s'] / r['separations']:.3f}"
            lines.append(
                f"| {r['case']} | {r['solver']} | {r['subproblem']} | {r['status']} "
                f"| {fmt(r.get('objective'), '.10g')} | {r.get('vs_dp', '')} | {fmt(r.get('time_s'), '.2f')} "
                f"| {fmt(r.get('separations'))} | {per} | {fmt(r.get('optimality_cuts'))} | {fmt(r.get('sec_cuts'))} "
                f"| {fmt(r.get('nodes'))} | {fmt(r.get('suspect_cuts'))} "
                f"| {fmt(r.get('max_dual_infeasibility'), '.1e')} | {fmt(r.get('max_optimality_cut_error'), '.1e')} |"
            )
    odd = [
        r
        for r in rows + sub_rows
        if r["status"] in ("error", "mismatch", "crashed", "killed") or r.get("vs_dp") == "WRONG"
    ]
    if odd:
        lines += ["", "## Cells that failed or disagree", ""]
        for r in odd:
            sub = f" (subproblem {r['subproblem']})" if r.get("subproblem") else ""
            lines.append(
                f"- {r['case']} / {r['formulation']} / {r['solver']}{sub}: {r['status']} "
                f"{r.get('vs_dp', '')} - {r.get('message', '')}"
            )
    return "\n".join(lines) + "\n"


# -- main --------------------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder for the instances, the table and the JSON")
    ap.add_argument("--time-limit", type=float, default=120.0, help="per cell, seconds (default 120)")
    ap.add_argument("--sizes", default="10,12,15", help="K of the uniform instances (seed 1)")
    ap.add_argument("--no-subproblem", action="store_true", help="skip the subproblem-solver comparison")
    args = ap.parse_args()
    started = time.perf_counter()
    out = Path(args.out)
    cases = build_cases([int(s) for s in args.sizes.split(",") if s], out / "instances")
    masters = available_masters()
    rows: list[dict[str, Any]] = []
    ran_out: dict[tuple[str, str], int] = {}  # route x solver -> smallest K where it ran out of time
    optimum: dict[str, float | None] = {}

    def save_all(sub_rows: list[dict[str, Any]]) -> None:
        payload = {
            "time_limit_s": args.time_limit,
            "threads": 1,
            "cases": cases,
            "cells": rows,
            "subproblem_cells": sub_rows,
            "masters": masters,
        }
        (out / "benders_figures.json").write_text(json.dumps(payload, indent=1, default=str) + "\n")
        (out / "benders_figures.md").write_text(markdown(rows, sub_rows, cases, args, started))

    for case in cases:
        for formulation, solver in cell_list(masters):
            key = (formulation, solver or "none")
            if key in ran_out and ran_out[key] <= case["k"]:
                rows.append(
                    {
                        "case": case["case"],
                        "k": case["k"],
                        "formulation": formulation,
                        "solver": solver or "none",
                        "subproblem": None,
                        "status": "skipped",
                        "message": f"ran out of time at K = {ran_out[key]}",
                    }
                )
                continue
            row = run_cell(case, formulation, solver, args.time_limit)
            if formulation == "dp":
                optimum[case["case"]] = row.get("cost") if row["status"] == "optimal" else None
            row["vs_dp"] = judge(row, optimum.get(case["case"]))
            if row["status"] in ("time_limit", "killed"):
                ran_out.setdefault(key, case["k"])
            rows.append(row)
            print(
                f"{case['case']:28s} {formulation:18s} {solver or 'none':13s} {row['status']:14s} "
                f"{fmt(row.get('time_s'), '.2f'):>8s} {row.get('vs_dp', '')}",
                flush=True,
            )
            save_all([])
    sub_rows: list[dict[str, Any]] = []
    if not args.no_subproblem:
        for case in [c for c in cases if c["case"].startswith("reference")]:
            for master in [m for m in SUBPROBLEM_MASTERS if m in masters]:
                for sub in SUBPROBLEM_SOLVERS:
                    row = run_cell(case, SUBPROBLEM_ROUTE, master, args.time_limit, subproblem=sub)
                    row["vs_dp"] = judge(row, optimum.get(case["case"]))
                    sub_rows.append(row)
                    print(
                        f"{case['case']:28s} {SUBPROBLEM_ROUTE} {master:8s} sub={sub:12s} {row['status']:12s} "
                        f"{fmt(row.get('time_s'), '.2f'):>8s} {row.get('vs_dp', '')}",
                        flush=True,
                    )
                    save_all(sub_rows)
    save_all(sub_rows)
    print((out / "benders_figures.md").read_text())


if __name__ == "__main__":
    main()
