"""Closing-note figures of the scale issue: heuristic and exact routes from K = 10 to K = 200.

Per K (default 10, 15, 20, 25, 30, 40, 50, 100, 200) and uniform seeds 0-4 (``generate(K,
seed=s)``), lambda = 0.5, one thread, HiGHS:

* ``heuristic`` with its time budget (``--heuristic-limit``, default 10 s): value, time, gap to its
  own bound, and whether it is within 0.5% of the best solution any route found;
* ``position`` (the strong-LP arc model) with a time limit (``--position-limit``, 60 s; skipped
  above ``--position-max-k``, default 50, where the model's K^3 columns are too many to build);
* ``position-rcf`` (q-route bound + reduced-cost fixing + reduced position MILP) with a time limit
  (``--rcf-limit`` for K <= 30, default 60 s; ``--rcf-long-limit`` above, default 600 s; from
  ``--rcf-huge-k`` on, default 100, ``--rcf-huge-limit``, default 300 s; skipped above
  ``--rcf-max-k``, default 100);
* ``heuristic-long`` (K >= ``--long-min-k``, default 100): the heuristic with another seed, eight
  times the iteration cap and ``--long-limit`` (default 120 s), a reference for "the best solution
  any route finds" where no exact route finishes;
* root bounds: the q-route bound and, up to ``--position-max-k``, the position LP, each as a gap to
  the best solution found.

Normalisation: ``large_k_runs.normalisation`` (exact up to K = 14, approximate above: see there).
Every route solves the same weighted problem; only the scale of the reported objective differs from
the exact normalisation.

Not a test: ``nice python bench/benchmarks/scale_figures.py [--sizes 10,15] [--out table.md]``.
Results per run go to ``--jsonl`` (one line per route and instance) so that an interrupted run can
be resumed (``--resume``); ``--table-only`` prints the table of a finished file.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from large_k_runs import LAMBDA, append_row, best_cost, load_rows, med, normalisation, publish, result_row

from uavbench.formulations.heuristic import HeuristicFormulation, default_iterations
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.instances.evaluation import Weights
from uavbench.instances.generate import generate
from uavbench.instances.instance import Instance
from uavbench.normalisation import Normalisation
from uavbench.solve import run_solve, solve_with_weights

SIZES = (10, 15, 20, 25, 30, 40, 50, 100, 200)
WITHIN = 0.005


def position_lp_gap_base(instance: Instance, weights: Weights) -> float | None:
    """The LP relaxation value of ``position`` (weighted cost, no constant)."""
    from dataclasses import replace

    from uavbench.formulations.position import PositionFormulation

    model = PositionFormulation().build(instance, weights).model
    relaxed = replace(model, is_integer=np.zeros(model.num_vars, dtype=bool))
    res = get_solver("highs").solve_lp(relaxed, SolveOptions(threads=1, time_limit_s=300))
    return None if res.objective is None else float(res.objective)


def run_route(instance: Instance, route: str, norm: Normalisation, limit: float) -> dict[str, Any]:
    solver = None if route.startswith("heuristic") else "highs"
    t0 = time.perf_counter()
    if route == "heuristic-long":
        k = instance.num_sensors
        form = HeuristicFormulation(seed=1, iterations=8 * default_iterations(k))
        r = solve_with_weights(
            instance, form, None, norm.weights(LAMBDA, k), SolveOptions(time_limit_s=limit, threads=1)
        )
    else:
        r = run_solve(instance, route, solver, lam=LAMBDA, normalisation=norm, time_limit_s=limit, threads=1)
    row = result_row(route, r, time.perf_counter() - t0)
    if row["bound"] is None and r.bound is not None and r.weights:
        row["bound"] = r.bound - r.weights["constant"]
    return row


def pct(values: list[float]) -> str:
    return f"{100 * statistics.median(values):.2f}%" if values else "-"


EXACT_ROUTES = ("flow", "flow-strong", "position", "position-rcf")


def table(rows: list[dict[str, Any]], sizes: list[int], seeds: int) -> str:
    by: dict[tuple[int, int], dict[str, dict[str, Any]]] = {}
    for row in rows:
        by.setdefault((row["k"], row["seed"]), {})[row["route"]] = row
    exact_routes = [r for r in EXACT_ROUTES if any(row["route"] == r for row in rows)]
    lines = [
        "| K | heur. median time s | heur. median gap to own bound | heur. median gap to best bound | "
        "heur. within 0.5% of best | heur. median excess over best | "
        + " | ".join(f"{r} solved / median time s / median gap" for r in exact_routes)
        + " | q-route root gap | position LP root gap |",
        "|---|---|---|---|---|---|" + "---|" * len(exact_routes) + "---|---|",
    ]
    for k in sizes:
        cells = [by.get((k, s), {}) for s in range(seeds)]
        best: list[float] = []
        best_bound: list[float] = []
        for c in cells:
            bounds = [r["bound"] for r in c.values() if r.get("bound") is not None]
            best.append(best_cost(r for r in c.values() if r["route"] != "lp"))
            best_bound.append(max(bounds) if bounds else float("nan"))
        heur = [c.get("heuristic") for c in cells]
        h_time = [h["time_s"] for h in heur if h]
        h_gap = [h["gap"] for h in heur if h and h["gap"] is not None]
        h_best_gap = [
            (h["cost"] - bb) / h["cost"] for h, bb in zip(heur, best_bound, strict=True) if h and h["cost"] is not None
        ]
        h_excess = [(h["cost"] - b) / b for h, b in zip(heur, best, strict=True) if h and h["cost"] is not None]
        within = sum(e <= WITHIN for e in h_excess)

        def exact(route: str, cells: list[dict[str, dict[str, Any]]] = cells) -> str:
            runs: list[dict[str, Any]] = [c[route] for c in cells if c.get(route)]
            if not runs:
                return "-"
            solved = [r for r in runs if r["status"] == "optimal"]
            times = [r["time_s"] for r in solved]
            gaps = [r["gap"] if r["gap"] is not None else 1.0 for r in runs if r.get("cost") is not None]
            none = sum(r.get("cost") is None for r in runs)
            note = f" ({none} without a solution)" if none else ""
            return f"{len(solved)}/{len(runs)} / {med(times)} / {pct(gaps)}{note}"

        q_gap = []
        lp_gap = []
        for c, b in zip(cells, best, strict=True):
            h = c.get("heuristic")
            rcf = c.get("position-rcf")
            qb = None
            if rcf and rcf["extra"].get("qroute_bound") is not None:
                qb = float(rcf["extra"]["qroute_bound"])
            elif h and h.get("bound") is not None and h["extra"].get("bound_converged"):
                qb = float(h["bound"])
            if qb is not None:
                q_gap.append((b - qb) / b)
            lp = c.get("lp")
            if lp and lp.get("bound") is not None:
                lp_gap.append((b - lp["bound"]) / b)
        lines.append(
            f"| {k} | {med(h_time)} | {pct(h_gap)} | {pct(h_best_gap)} | {within}/{len(h_excess)} | {pct(h_excess)} | "
            + " | ".join(exact(r) for r in exact_routes)
            + f" | {pct(q_gap)} | {pct(lp_gap)} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--heuristic-limit", type=float, default=10.0)
    ap.add_argument("--position-limit", type=float, default=60.0)
    ap.add_argument("--position-max-k", type=int, default=50)
    ap.add_argument("--rcf-limit", type=float, default=60.0)
    ap.add_argument("--rcf-long-limit", type=float, default=600.0)
    ap.add_argument("--rcf-huge-k", type=int, default=100)
    ap.add_argument("--rcf-huge-limit", type=float, default=300.0)
    ap.add_argument("--rcf-max-k", type=int, default=100)
    ap.add_argument("--long-min-k", type=int, default=100)
    ap.add_argument("--long-limit", type=float, default=120.0)
    ap.add_argument("--routes", default="heuristic,position,position-rcf,lp,heuristic-long")
    ap.add_argument("--jsonl", default="scale_figures.jsonl")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--table-only", action="store_true", help="print the table of --jsonl, run nothing")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    routes = args.routes.split(",")
    store = Path(args.jsonl)
    rows = load_rows(store, args.resume or args.table_only)
    done = {(row["k"], row["seed"], row["route"]) for row in rows}
    for k in [] if args.table_only else sizes:
        for seed in range(args.seeds):
            instance = generate(k, seed=seed)
            norm: Normalisation | None = None
            for route in routes:
                if (k, seed, route) in done:
                    continue
                if route == "position" and k > args.position_max_k:
                    continue
                if route == "lp" and k > args.position_max_k:
                    continue
                if route == "position-rcf" and k > args.rcf_max_k:
                    continue
                if route == "heuristic-long" and k < args.long_min_k:
                    continue
                if norm is None:
                    norm = normalisation(instance)
                weights = norm.weights(LAMBDA, k)
                if route == "lp":
                    t0 = time.perf_counter()
                    value = position_lp_gap_base(instance, Weights(weights.energy, weights.aoi_sum))
                    row = {
                        "route": "lp",
                        "status": "lp",
                        "cost": None,
                        "bound": value,
                        "gap": None,
                        "time_s": time.perf_counter() - t0,
                        "wall_s": time.perf_counter() - t0,
                        "extra": {},
                    }
                else:
                    rcf = args.rcf_limit if k <= 30 else args.rcf_long_limit
                    limit = {
                        "heuristic": args.heuristic_limit,
                        "heuristic-long": args.long_limit,
                        "position": args.position_limit,
                        "position-rcf": args.rcf_huge_limit if k >= args.rcf_huge_k else rcf,
                    }.get(route, args.position_limit)
                    row = run_route(instance, route, norm, limit)
                row.update({"k": k, "seed": seed, "normalisation": norm.method})
                rows.append(row)
                append_row(store, row)
                print(
                    f"K={k} seed={seed} {route}: {row['status']} cost {row['cost']} bound {row['bound']} "
                    f"gap {row['gap']} time {row['time_s']:.2f}",
                    flush=True,
                )
    text = (
        f"lambda = {LAMBDA}, uniform instances, seeds 0-{args.seeds - 1}, 1 thread, HiGHS; heuristic budget "
        f"{args.heuristic_limit:g} s; position limit {args.position_limit:g} s; position-rcf limit "
        f"{args.rcf_limit:g} s (K <= 30) / {args.rcf_long_limit:g} s; {platform.machine()}\n"
        "Gaps are (value - bound) / value; 'best' is the best solution any route found for the instance; "
        "root gaps are to that best.\n\n" + table(rows, sizes, args.seeds)
    )
    publish(text, args.out)


if __name__ == "__main__":
    main()
