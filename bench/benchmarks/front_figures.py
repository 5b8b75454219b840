"""Closing-note figures of the fronts issue: exact fronts past the DP, certified fronts for large K.

Instances: the ``paper`` preset (uniform sensors, 1000 m square, depot at a corner), seeds 0-4,
one thread, HiGHS. Parts (``--part``), each one line per (K, seed, method) to ``--jsonl`` as it
finishes, so an interrupted run keeps what finished:

* ``exact``: ``--method exact`` (the two-phase method above K = 15) with ``--limit`` seconds:
  complete or not, points, time, share of the DP front where K <= 15;
* ``small``: the two-phase method forced at small K against ``pareto-dp``, point for point;
* ``certified``: ``--method certified`` with ``--limit`` seconds: points, hv gap, weights tried,
  the hypervolumes, the gap after each weight, and the upper set's convexity floor (``hull_floor``);
* ``weighted-sum``: the paper's lambda sweep (step 0.01) over the dynamic program (K <= 15) or
  ``position-rcf``/HiGHS above, with the points found and the share of the reference front
  (the DP front where it fits, else the union of every front in the JSONL file for that instance).

Not a test. The issue's figures, one command each (quiet core: ``taskset -c 1``; JSONL appended
line by line, ``--table-only`` prints the table of a finished file):

* exact K = 20, 5 seeds, 10 min:  ``python bench/benchmarks/front_figures.py
   --part exact --sizes 20 --seeds 0-4 --limit 600 --jsonl exact20.jsonl``
* exact K = 25, 5 seeds, 30 min:  ``python bench/benchmarks/front_figures.py
   --part exact --sizes 25 --seeds 0-4 --limit 1800 --jsonl exact25.jsonl``
* K <= 15 against the DP:         ``python bench/benchmarks/front_figures.py
   --part small --sizes 10,12,15 --seeds 0-4 --limit 600 --jsonl small.jsonl``
* certified K = 50 and 100:       ``python bench/benchmarks/front_figures.py
   --part certified --sizes 50,100 --seeds 0-4 --limit 600 --jsonl cert.jsonl``
* weighted sum beside them:       ``python bench/benchmarks/front_figures.py
   --part weighted-sum --sizes 10,15,20 --seeds 0-4 --limit 600 --jsonl ws.jsonl``

Each line records wall and CPU seconds (``time_s``, ``cpu_s``) and the 1-minute load average; an
exact run's proof record (per pair: route, gaps, trips, CPU s) goes beside the file as
``<jsonl stem>-<part>-K<K>-s<seed>.proof.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def _same(a: np.ndarray, b: np.ndarray, rtol: float = 1e-6) -> bool:
    if a.shape != b.shape:
        return False
    return bool(np.allclose(a, b, rtol=rtol, atol=0))


def _dp_front(instance: Any) -> tuple[np.ndarray, float]:
    from uavbench.formulations.pareto import build_front

    t = time.perf_counter()
    f = build_front(instance, "pareto-dp", "dp")
    return f.objective_array(), time.perf_counter() - t


def run_one(part: str, k: int, seed: int, limit: float) -> dict[str, Any]:
    from uavbench.formulations.pareto import build_front
    from uavbench.formulations.pareto_methods import exact_front
    from uavbench.formulations.solvers import get_solver
    from uavbench.instances.generate import paper_instance
    from uavbench.reports.pareto_quality import front_quality

    inst = paper_instance(k, seed=seed)
    highs = get_solver("highs")
    rec: dict[str, Any] = {"part": part, "K": k, "seed": seed, "limit_s": limit, "started": time.strftime("%H:%M:%S")}
    if part in ("exact", "small"):
        front = exact_front(inst, highs, time_limit_s=limit, force_route="two-phase" if part == "small" else None)
        rec.update(
            method="exact",
            route=front.extra.get("exact_route"),
            complete=front.complete,
            points=len(front.points),
            time_s=front.time_s,
            solves=front.solves,
        )
        # exact where the proof closed, bounded where it is open (pareto_exact_bound)
        rec.update(
            hv_gap=front.hv_gap,
            open_stretches=front.extra.get("open_stretches"),
            lower_vertices=len(front.lower_bound_set or []),
        )
        rec["lower_bound_set"] = front.lower_bound_set
        proof = front.extra.get("proof")
        if proof:
            rec["pairs"] = len(proof["pairs"])
            rec["open_pairs"] = sum(1 for p in proof["pairs"] if p["outcome"] == "open")
            rec["proof"] = proof
        rec["front"] = front.objective_array().tolist()
        if k <= 15:
            dp, dp_s = _dp_front(inst)
            rec["dp_points"], rec["dp_time_s"] = len(dp), dp_s
            rec["same_as_dp"] = _same(front.objective_array(), dp)
    elif part in ("certified", "certified-heuristic"):
        from uavbench.formulations.pareto_methods import certified

        route = "heuristic" if part == "certified-heuristic" else "auto"
        front = certified(inst, limit, adapter=highs, route=route)
        rec.update(
            method="certified",
            route=front.formulation,
            proven_points=front.extra.get("proven_points"),
            points=len(front.points),
            time_s=front.time_s,
            hv_gap=front.hv_gap,
            weights=front.solves,
            lower_vertices=len(front.lower_bound_set or []),
        )
        rec["front"] = front.objective_array().tolist()
        rec["lower_bound_set"] = front.lower_bound_set
        for key in ("hv_upper", "hv_lower", "extremes", "history"):
            rec[key] = front.extra.get(key)
        rec["hull_floor"] = hull_floor(rec["front"])
    elif part == "weighted-sum":
        if k <= 15:
            ws = build_front(inst, "weighted-sum", "dp", None, time_limit_s=limit)
        else:
            from uavbench.formulations import get_formulation

            ws = build_front(inst, "weighted-sum", get_formulation("position-rcf"), highs, time_limit_s=limit)
        rec.update(method="weighted-sum", points=len(ws.points), time_s=ws.time_s, status=ws.status, solves=ws.solves)
        rec["front"] = ws.objective_array().tolist()
        if k <= 15:
            dp, dp_s = _dp_front(inst)
            q = front_quality(ws.objective_array(), dp)
            rec.update(
                reference="pareto-dp",
                reference_points=len(dp),
                share_of_exact=q.share_recovered,
                hypervolume_ratio=q.hypervolume_ratio,
            )
    rec["finished"] = time.strftime("%H:%M:%S")
    return rec


def hull_floor(front: list[list[float]]) -> float | None:
    """The convexity floor measured on an upper set: hv_gap of its own lower convex hull against it
    (in the certified front's units, normalised by the set's own extremes). No lower bound set made
    of half-planes can give a smaller gap against this set; it is the share of the gap that only
    non-convex (box) bounds or more points inside the hull's triangles can remove."""
    from uavbench.formulations.pareto_certified import hv_lower, hv_upper, lower_convex_hull

    pts = sorted((float(e), float(a)) for e, a in front)
    if len(pts) < 2:
        return None
    hull = lower_convex_hull(pts)
    ext = {"e_min": pts[0][0], "a_max": pts[0][1], "e_max": pts[-1][0], "a_min": pts[-1][1]}
    hu, hl = hv_upper(np.array(pts), ext), hv_lower(hull, ext)
    return (hl - hu) / hl if hl > 0 else None


def table(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    out = [
        "| part | K | seed | method | complete | points | time s | hv gap | hull floor | same as DP / share of exact |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["part"], r["K"], r["seed"])):
        extra = r.get("same_as_dp", r.get("share_of_exact", ""))
        gap = "" if r.get("hv_gap") is None else f"{100 * r['hv_gap']:.2f}%"
        floor = hull_floor(r["front"]) if r["part"].startswith("certified") and r.get("front") else None
        floor_s = "" if floor is None else f"{100 * floor:.2f}%"
        out.append(
            f"| {r['part']} | {r['K']} | {r['seed']} | {r.get('method')} | {r.get('complete', '')} | "
            f"{r.get('points')} | {r.get('time_s', 0):.1f} | {gap} | {floor_s} | {extra} |"
        )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parts = ["exact", "small", "certified", "certified-heuristic", "weighted-sum"]
    ap.add_argument("--part", choices=parts, default="exact")
    ap.add_argument("--sizes", default="20")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--limit", type=float, default=600.0)
    ap.add_argument("--jsonl", type=Path, default=Path("front_figures.jsonl"))
    ap.add_argument("--stop-at", default=None, help="HH:MM (UTC): start no new run after this")
    ap.add_argument("--table-only", action="store_true")
    args = ap.parse_args()
    if args.table_only:
        print(table(args.jsonl))
        return
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    for k in [int(s) for s in args.sizes.split(",")]:
        for seed in _seeds(args.seeds):
            if args.stop_at and time.strftime("%H:%M", time.gmtime()) >= args.stop_at:
                print(f"stop-at {args.stop_at} reached: K = {k} seed {seed} not run", flush=True)
                return
            cpu0 = time.process_time()
            rec = run_one(args.part, k, seed, args.limit)
            rec["cpu_s"] = time.process_time() - cpu0
            rec["machine"] = {
                "cpus": os.cpu_count(),
                "python": platform.python_version(),
                "load_1min": os.getloadavg()[0],
            }
            proof = rec.pop("proof", None)
            if proof is not None:  # the proof record (per pair: route, gaps, trips, CPU s) beside the JSONL
                name = f"{args.jsonl.stem}-{args.part}-K{k}-s{seed}.proof.json"
                (args.jsonl.parent / name).write_text(json.dumps(proof, default=float, indent=1))
            with args.jsonl.open("a") as fh:
                fh.write(json.dumps(rec, default=float) + "\n")
            print({k_: v for k_, v in rec.items() if k_ not in ("front", "lower_bound_set")}, flush=True)


if __name__ == "__main__":
    main()
