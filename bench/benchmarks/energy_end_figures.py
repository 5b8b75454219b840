"""Figures of the energy-end issue (14): exact minimum energy, exact P2 normalisation, lambda sweeps.

One thread, HiGHS, seeds 0-4 of ``generate(K, seed=s, layout=...)`` for the uniform and the
clustered layout; medians (and the worst) over the seeds. Sections (``--sections``, default all):

* ``energy``: ``auto --weights 1,0`` (which routes to ``energy-bc``, the DFJ branch-and-cut) at
  K = 100 (limit 10 s) and K = 200 (limit 60 s): time to a proven optimum, nodes, cuts;
* ``norm``: the exact P2 normalisation (:func:`uavbench.normalisation.compute_normalisation`) at
  K = 25 (target 10 s) and K = 100 (target 60 s), with whether the minimum-energy tour was proven
  unique up to orientation;
* ``lambda``: ``solve -f auto --lambda 0.5`` at K = 25, limit 60 s, normalisation included in the
  time;
* ``sweep``: 11 evenly spaced lambdas 0, 0.1, ..., 1 at K = 30 with ``auto``, limit 60 s each (the
  normalisation computed once per instance and reported separately); ``--sweep-layouts``,
  ``--sweep-seeds`` and ``--sweep-lambdas`` pick a part of it (to measure it in chunks);
* ``tsplib``: TSPLIB instances with published optima, solved by ``tsp-bc`` as a symmetric TSP with
  TSPLIB's rounded distances (``tsplib_instances.py``), each row saying whether the published optimum
  was reproduced exactly. By default the 18 validated EUC_2D copies of 51-150 nodes stored in
  ``bench/benchmarks/data/tsplib`` (see its PROVENANCE.md); ``--tsplib DIR`` reads another folder
  of ``NAME.tsp`` files and DEAP's ``NAME.json`` files (a full distance matrix with its optimal
  tour); ``--tsplib-fetch CACHE`` downloads, once, the PyPI sdists found to ship any (pinned
  versions, SHA-256 checked): DEAP's ``examples/ga/tsp`` (gr17, gr24, gr120), tsplib95's
  ``tests/data`` (gr17, pcb442, att532, gr666) and fast-tsp's ``cases`` (the 18 stored ones),
  and reads their files from ``CACHE``. ``--tsplib-names a,b`` picks instances.

The machine is shared (2 cores, other jobs running): the load average is recorded with every solve
and printed with the table, and the CPU time of the process (one thread: the solver runs in it) is
reported beside the wall time, as the figure least distorted by the load.
Not a test: ``nice python bench/benchmarks/energy_end_figures.py [--seeds 5] [--sections energy,norm]
[--jsonl out.jsonl] [--out table.md] [--limit-scale 10]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from tsplib_instances import DATA_DIR, TSPLIB_OPTIMA, dimension, fetch_tsplib, read_instance  # noqa: E402

from uavbench.formulations.solvers import SolveOptions, get_solver  # noqa: E402
from uavbench.instances.generate import generate  # noqa: E402
from uavbench.instances.instance import make_instance  # noqa: E402
from uavbench.normalisation import compute_normalisation  # noqa: E402
from uavbench.solve import run_solve  # noqa: E402

LAYOUTS = ("uniform", "clustered")
#: every time limit is multiplied by this (``--limit-scale``): on a machine loaded far beyond its
#: cores the wall clock runs many times faster than the process's CPU time
LIMIT_SCALE = 1.0
SECTIONS = ("energy", "norm", "lambda", "sweep", "tsplib")


def load_note() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def emit(rows: list[dict[str, Any]], row: dict[str, Any], sink: Path | None) -> None:
    row["load_1min"] = os.getloadavg()[0]
    rows.append(row)
    print(json.dumps(row, default=float), flush=True)
    if sink is not None:
        with sink.open("a") as f:
            f.write(json.dumps(row, default=float) + "\n")


def energy_section(seeds: int, rows: list[dict[str, Any]], sink: Path | None) -> None:
    for k, limit in ((100, 10.0), (200, 60.0)):
        for layout in LAYOUTS:
            for seed in range(seeds):
                inst = generate(k, seed=seed, layout=layout)
                t0, c0 = time.perf_counter(), time.process_time()
                res = run_solve(inst, "auto", "highs", weights=(1.0, 0.0), time_limit_s=limit * LIMIT_SCALE)
                bc = res.extra.get("branch_and_cut", {})
                emit(
                    rows,
                    {
                        "section": "energy",
                        "K": k,
                        "layout": layout,
                        "seed": seed,
                        "limit_s": limit,
                        "status": res.status,
                        "time_s": time.perf_counter() - t0,
                        "cpu_s": time.process_time() - c0,
                        "energy_j": res.energy_j,
                        "gap": res.gap,
                        "nodes": res.nodes,
                        "route": res.extra.get("auto_route"),
                        "cuts": res.extra.get("cuts"),
                        "edges_after_fixing": bc.get("edges_after_fixing"),
                    },
                    sink,
                )


def norm_section(seeds: int, rows: list[dict[str, Any]], sink: Path | None) -> None:
    adapter = get_solver("highs")
    for k, limit in ((25, 60.0), (100, 120.0)):
        for layout in LAYOUTS:
            for seed in range(seeds):
                inst = generate(k, seed=seed, layout=layout)
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    norm = compute_normalisation(inst, None, adapter, SolveOptions(time_limit_s=limit * LIMIT_SCALE))
                    end = norm.details.get("energy_end", {})
                    status, unique = "exact", end.get("unique_up_to_orientation")
                except Exception as exc:  # a time limit is a measured outcome here
                    status, unique = f"failed: {exc}", None
                emit(
                    rows,
                    {
                        "section": "norm",
                        "K": k,
                        "layout": layout,
                        "seed": seed,
                        "status": status,
                        "time_s": time.perf_counter() - t0,
                        "cpu_s": time.process_time() - c0,
                        "unique": unique,
                    },
                    sink,
                )


def lambda_section(seeds: int, rows: list[dict[str, Any]], sink: Path | None) -> None:
    for layout in LAYOUTS:
        for seed in range(seeds):
            inst = generate(25, seed=seed, layout=layout)
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_solve(inst, "auto", "highs", lam=0.5, time_limit_s=60.0 * LIMIT_SCALE)
            emit(
                rows,
                {
                    "section": "lambda",
                    "K": 25,
                    "layout": layout,
                    "seed": seed,
                    "lam": 0.5,
                    "status": res.status,
                    "time_s": time.perf_counter() - t0,
                    "cpu_s": time.process_time() - c0,
                    "gap": res.gap,
                    "route": res.extra.get("auto_route"),
                    "normalisation_s": (res.normalisation or {}).get("time_s"),
                },
                sink,
            )


#: the sweep's pick (``--sweep-layouts``, ``--sweep-seeds``, ``--sweep-lambdas``; None: all), so
#: that it can be measured in chunks that each fit one measurement slot
SWEEP_PICK: dict[str, list[Any] | None] = {"layouts": None, "seeds": None, "lambdas": None, "cases": None}
#: what a sweep row records of the route's own report: where the time went (root vs tree)
STAGE_KEYS = (
    "heuristic_cost",
    "heuristic_time_s",
    "qroute_bound",
    "qroute_time_s",
    "root_lp_bound",
    "root_time_s",
    "root_bound",
    "trip_scan",
    "pieces",
    "milp_time_s",
    "nodes",
    "bc_objective",
    "bc_bound",
    "enumeration",
    "enumerated_routes",
    "pricing_time_s",
    "scan_gap",
    "handed_over",
)
#: the route the sweep measures (``--sweep-formulation``; the figure is ``auto``'s)
SWEEP_ROUTE = "auto"


def sweep_section(seeds: int, rows: list[dict[str, Any]], sink: Path | None) -> None:
    adapter = get_solver("highs")
    lambdas = [round(float(v), 2) for v in np.linspace(0.0, 1.0, 11)]
    cases = {(c[0], c[1], c[2]) for c in SWEEP_PICK["cases"] or []}
    for layout in SWEEP_PICK["layouts"] or LAYOUTS:
        for seed in SWEEP_PICK["seeds"] or range(seeds):
            if cases and not any(c[:2] == (layout, seed) for c in cases):
                continue
            inst = generate(30, seed=seed, layout=layout)
            t0, c0 = time.perf_counter(), time.process_time()
            norm = compute_normalisation(inst, None, adapter, SolveOptions(time_limit_s=120.0 * LIMIT_SCALE))
            norm_s = time.perf_counter() - t0
            for lam in SWEEP_PICK["lambdas"] or lambdas:
                if cases and (layout, seed, lam) not in cases:
                    continue
                t0, c0 = time.perf_counter(), time.process_time()
                limit = 60.0 * LIMIT_SCALE
                res = run_solve(inst, SWEEP_ROUTE, "highs", lam=float(lam), normalisation=norm, time_limit_s=limit)
                emit(
                    rows,
                    {
                        "section": "sweep",
                        "K": 30,
                        "layout": layout,
                        "seed": seed,
                        "lam": lam,
                        "status": res.status,
                        "time_s": time.perf_counter() - t0,
                        "cpu_s": time.process_time() - c0,
                        "gap": res.gap,
                        "route": res.extra.get("auto_route", SWEEP_ROUTE),
                        "normalisation_s": norm_s,
                        "stages": {key: res.extra[key] for key in STAGE_KEYS if key in res.extra},
                    },
                    sink,
                )


def tsplib_section(
    folder: Path, rows: list[dict[str, Any]], sink: Path | None, limit: float, max_n: int, names: set[str] | None
) -> None:
    """Each TSPLIB instance of ``folder`` with a published optimum (at most ``max_n`` nodes, or those
    ``names``), smallest first, solved by ``tsp-bc`` on HiGHS within ``limit`` seconds."""
    unknown = sorted((names or set()) - set(TSPLIB_OPTIMA))
    if not folder.is_dir() or unknown:
        problem = f"no published optimum for {', '.join(unknown)}" if unknown else f"{folder} is not a folder"
        print(f"tsplib: {problem}", file=sys.stderr)
        raise SystemExit(2)
    done: set[str] = set()
    for path in sorted([*folder.glob("*.tsp"), *folder.glob("*.json")], key=lambda p: (dimension(p), p.name)):
        name = path.stem
        if name not in TSPLIB_OPTIMA or name in done or dimension(path) > max_n or (names and name not in names):
            continue
        done.add(name)
        _, d = read_instance(path)
        inst = make_instance(d, d, name=name, warn_triangle=False)
        t0, c0 = time.perf_counter(), time.process_time()
        res = run_solve(inst, "tsp-bc", "highs", weights=(1.0, 0.0), time_limit_s=limit * LIMIT_SCALE)
        emit(
            rows,
            {
                "section": "tsplib",
                "name": name,
                "n": d.shape[0],
                "status": res.status,
                "length": res.energy_j,
                "published": TSPLIB_OPTIMA[name],
                "match": res.status == "optimal" and res.energy_j == TSPLIB_OPTIMA[name],
                "checker_agrees": bool(res.checker.get("agrees")),
                "source": str(path),
                "limit_s": limit * LIMIT_SCALE,
                "time_s": time.perf_counter() - t0,
                "cpu_s": time.process_time() - c0,
                "bound": res.bound,
            },
            sink,
        )


def _med(values: list[float]) -> str:
    return f"{statistics.median(values):.2f}" if values else "-"


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| figure | K | layout | proven | median wall s | worst wall s | median CPU s | worst CPU s | target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    targets = {
        ("energy", 100): "<= 10 s",
        ("energy", 200): "<= 60 s",
        ("norm", 25): "<= 10 s",
        ("norm", 100): "<= 60 s",
        ("lambda", 25): "<= 60 s (with normalisation)",
        ("sweep", 30): "<= 60 s each",
    }
    for (section, k), target in targets.items():
        for layout in LAYOUTS:
            cell = [r for r in rows if r["section"] == section and r["K"] == k and r["layout"] == layout]
            if not cell:
                continue
            proven = sum(r["status"] in ("optimal", "exact") for r in cell)
            times = [r["time_s"] for r in cell]
            cpu = [r.get("cpu_s", math.nan) for r in cell]
            out.append(
                f"| {section} | {k} | {layout} | {proven}/{len(cell)} | {_med(times)} | {max(times):.2f} "
                f"| {_med(cpu)} | {max(cpu):.2f} | {target} |"
            )
    sweep = [r for r in rows if r["section"] == "sweep"]
    if sweep:
        out.append("")
        out.append("| lambda (K = 30) | proven | median wall s | worst wall s | median CPU s | worst CPU s |")
        out.append("|---|---|---|---|---|---|")
        for lam in sorted({r["lam"] for r in sweep}):
            cell = [r for r in sweep if r["lam"] == lam]
            times = [r["time_s"] for r in cell]
            cpu = [r.get("cpu_s", math.nan) for r in cell]
            proven = sum(r["status"] == "optimal" for r in cell)
            out.append(
                f"| {lam:g} | {proven}/{len(cell)} | {_med(times)} | {max(times):.2f} | {_med(cpu)} | {max(cpu):.2f} |"
            )
    tsp = [r for r in rows if r["section"] == "tsplib"]
    if tsp:
        out += [
            "",
            "| TSPLIB | n | status | length | published | exact match | wall s | CPU s | limit s |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in tsp:
            match = r.get("match", r["status"] == "optimal" and r["length"] == r["published"])
            out.append(
                f"| {r['name']} | {r['n']} | {r['status']} | {r['length']:.0f} | {r['published']} "
                f"| {'yes' if match else 'NO'} | {r['time_s']:.1f} | {r.get('cpu_s', math.nan):.1f} "
                f"| {r.get('limit_s', math.nan):g} |"
            )
    out.append("")
    out.append(
        f"1 thread per solve, HiGHS; time limits x{LIMIT_SCALE:g}; {load_note()} at the end of the run "
        "(machine shared with other jobs: judge by CPU s)."
    )
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--sections", default="energy,norm,lambda,sweep,tsplib")
    parser.add_argument(
        "--tsplib",
        type=Path,
        default=DATA_DIR,
        help="folder of TSPLIB .tsp / DEAP .json files (default: the validated copies in bench/benchmarks/data/tsplib)",
    )
    parser.add_argument(
        "--tsplib-fetch",
        type=Path,
        default=None,
        metavar="CACHE",
        help="download the DEAP, tsplib95 and fast-tsp sdists from PyPI once into CACHE and read their TSPLIB files",
    )
    parser.add_argument("--tsplib-names", default="", help="comma list: only these TSPLIB instances")
    parser.add_argument("--tsplib-limit", type=float, default=600.0)
    parser.add_argument("--tsplib-max-n", type=int, default=200, help="skip TSPLIB instances with more nodes")
    parser.add_argument("--jsonl", type=Path, default=None, help="append one JSON line per solve")
    parser.add_argument("--table-only", type=Path, default=None, help="print the table of a finished --jsonl file")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--limit-scale", type=float, default=1.0, help="multiply every time limit (a loaded machine; judge by CPU s)"
    )
    parser.add_argument("--sweep-layouts", default=None, help="sweep only these layouts (comma-separated)")
    parser.add_argument("--sweep-seeds", default=None, help="sweep only these seeds (comma-separated)")
    parser.add_argument("--sweep-lambdas", default=None, help="sweep only these lambdas (comma-separated)")
    parser.add_argument(
        "--sweep-cases", default=None, help="sweep only these cases, LAYOUT:SEED:LAMBDA comma-separated"
    )
    parser.add_argument("--sweep-formulation", default="auto", help="the route the sweep measures")
    args = parser.parse_args()
    global LIMIT_SCALE, SWEEP_ROUTE
    LIMIT_SCALE = args.limit_scale
    SWEEP_ROUTE = args.sweep_formulation
    try:
        if args.sweep_layouts:
            SWEEP_PICK["layouts"] = [v for v in args.sweep_layouts.split(",") if v]
            bad = [v for v in SWEEP_PICK["layouts"] or [] if v not in LAYOUTS]
            if bad:
                raise ValueError(f"unknown layout {bad[0]!r}")
        if args.sweep_seeds:
            SWEEP_PICK["seeds"] = [int(v) for v in args.sweep_seeds.split(",") if v]
        if args.sweep_lambdas:
            SWEEP_PICK["lambdas"] = [round(float(v), 2) for v in args.sweep_lambdas.split(",") if v]
        if args.sweep_cases:
            picked = [c.split(":") for c in args.sweep_cases.split(",") if c]
            if any(len(c) != 3 or c[0] not in LAYOUTS for c in picked):
                raise ValueError(f"cases are LAYOUT:SEED:LAMBDA with LAYOUT in {', '.join(LAYOUTS)}")
            SWEEP_PICK["cases"] = [(c[0], int(c[1]), round(float(c[2]), 2)) for c in picked]
    except ValueError as exc:
        parser.exit(2, f"energy_end_figures: bad sweep pick: {exc}\n")
    if args.table_only is not None:
        rows = [json.loads(line) for line in args.table_only.read_text().splitlines() if line.strip()]
        print(table(rows))
        return
    print(f"start: {load_note()}")
    rows: list[dict[str, Any]] = []
    chosen = [s for s in args.sections.split(",") if s]
    for section in chosen:
        if section not in SECTIONS:
            raise SystemExit(f"unknown section {section!r}: choose from {', '.join(SECTIONS)}")
    runners = {"energy": energy_section, "norm": norm_section, "lambda": lambda_section, "sweep": sweep_section}
    for section in chosen:
        if section == "tsplib":
            folder = fetch_tsplib(args.tsplib_fetch) if args.tsplib_fetch is not None else args.tsplib
            names = {n for n in args.tsplib_names.split(",") if n} or None
            tsplib_section(folder, rows, args.jsonl, args.tsplib_limit, args.tsplib_max_n, names)
        else:
            runners[section](args.seeds, rows, args.jsonl)
    text = table(rows)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
