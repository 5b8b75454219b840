"""Issue-14 figures for the heuristic: the energy end against LKH-3 (elkai) and PyVRP, and its gap to
its own lower bound across the trade-off.

Not a test; needs the optional peers (``pip install uavbench[peers]``, i.e. ``elkai`` and ``pyvrp``):

    nice python bench/benchmarks/heuristic_peers.py --sizes 50,100,200 --seeds 5 --budget 10 \\
        --sweep-sizes 200 --out peers.jsonl

* **Energy end** (``--weights 1,0``), per generated instance (uniform and clustered, seeds 0..N-1):
  ``uavbench``'s heuristic through the whole pipeline (``run_solve``: checker, bound) with the time
  budget; LKH-3 through ``elkai`` (``runs=10``, its own clock, no budget); PyVRP's ILS with
  ``MaxRuntime(budget)`` and one vehicle. All routes are priced by the suite's checker. The peers get
  the symmetric matrix ``S = symmetrise(E)`` (exact: every closed tour costs the same under E and S
  on these instances, whose arc energy is a symmetric flight part plus the hover at the tail),
  scaled to integers (1e-3 J). *Flight energy* is the total minus the hover energy, which is the same
  for every route: ``sum_i (E_i0 - E_0i)`` (hover at the tail, none at the depot, symmetric flight).
  Under the triangle inequality the multi-return optimum at the energy end is a single tour, so the
  peers solve the TSP through the depot and the sensors.
* **Sweep** (``--sweep-sizes``): the heuristic's gap to its own bound at lambda = 0, 0.1, 0.5, 0.9, 1
  of the paper's P2 with an *approximate* normalisation (the exact lexicographic extremes are not
  available at K = 200): E_min and A_max from the best tour found at the energy end (LKH-3's when
  available, else the heuristic's), A_min and E_max from the star (the exact AoI minimum when T obeys
  the triangle inequality). The weights are then those of P2; the gap is the suite's reported gap
  (total, weighted cost without P2's constant), and "flight" the same gap after removing the
  constant hover part ``w_E * hover`` from cost and bound.
* ``--lambdas 0.1`` measures part of the sweep; ``--peers lkh3`` runs only LKH-3 at the energy end
  (it gives the sweep's E_min; PyVRP is only compared there).
* ``--iterations N``: the heuristic's reproducible variant (its iteration budget, not the clock,
  decides its routes; the bound still has the time budget). Every record holds the load (1, 5,
  15 min) and the heuristic's CPU seconds (``cpu_s``) beside its wall time.

One thread per solve (the suite's heuristic is single-threaded; elkai and PyVRP run one thread). The
machine is shared: state its load next to any figure. Every record is one JSON line (``--out``), so
an interrupted run keeps what it measured; ``--table-only`` prints the tables of a finished run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from uavbench.formulations.heuristic_tour import symmetrise
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate
from uavbench.instances.instance import Instance
from uavbench.normalisation import Normalisation
from uavbench.solve import run_solve

LAMBDAS = (0.0, 0.1, 0.5, 0.9, 1.0)
SCALE = 1000.0  # peers take integers: 1e-3 J


def hover_energy(instance: Instance) -> float:
    e = np.asarray(instance.energy_j, dtype=float)
    return float(sum(e[i, 0] - e[0, i] for i in range(1, instance.num_sensors + 1)))


def as_trips(tour: list[int]) -> list[list[int]]:
    """A closed tour through the depot (0) as one trip starting after the depot."""
    at = tour.index(0)
    order = tour[at + 1 :] + tour[:at]
    return [order]


def best_direction(instance: Instance, trips: list[list[int]]) -> list[list[int]]:
    """Of a tour and its reverse (the same energy), the one with the smaller AoI."""
    back = [t[::-1] for t in trips]
    return min((trips, back), key=lambda tr: evaluate(instance, tr).aoi_sum_s)


def run_elkai(instance: Instance) -> dict[str, object]:
    import elkai

    sym, _ = symmetrise(np.asarray(instance.energy_j, dtype=float))
    matrix = np.rint(sym * SCALE).astype(np.int64).tolist()
    start = time.perf_counter()
    tour = elkai.DistanceMatrix(matrix).solve_tsp(runs=10)
    took = time.perf_counter() - start
    if len(tour) > 1 and tour[0] == tour[-1]:
        tour = tour[:-1]
    trips = best_direction(instance, as_trips([int(v) for v in tour]))
    return {"trips": trips, "time_s": took}


def run_pyvrp(instance: Instance, budget: float, seed: int) -> dict[str, object]:
    from pyvrp import Model
    from pyvrp.stop import MaxRuntime

    sym, _ = symmetrise(np.asarray(instance.energy_j, dtype=float))
    n = instance.num_sensors
    model = Model()
    model.add_vehicle_type(num_available=1)
    locations = [model.add_location(0.0, 0.0) for _ in range(n + 1)]
    model.add_depot(locations[0])
    for loc in locations[1:]:
        model.add_client(loc)
    for i, a in enumerate(locations):
        for j, b in enumerate(locations):
            if i != j:
                model.add_edge(a, b, distance=int(round(sym[i, j] * SCALE)))
    start = time.perf_counter()
    result = model.solve(stop=MaxRuntime(budget), seed=seed, display=False)
    took = time.perf_counter() - start
    route = result.best.routes()[0]
    visits = [int(act.idx) + 1 for act in route.schedule() if act.is_client()]  # client index, 0-based
    trips = best_direction(instance, [visits])
    return {"trips": trips, "time_s": took, "feasible": bool(result.best.is_feasible())}


#: the heuristic's iteration budget (None: the clock decides; set by --iterations for reproducibility)
ITERATIONS: int | None = None
#: the peers run at the energy end (--peers)
PEERS: tuple[str, ...] = ("lkh3", "pyvrp")


def ours_solve(instance: Instance, weights: tuple[float, float], budget: float) -> tuple[object, float]:
    """The suite's heuristic through the pipeline, and the CPU seconds it took (core shared)."""
    cpu = time.process_time()
    kw = {} if ITERATIONS is None else {"iterations": ITERATIONS, "seed": 0}
    res = run_solve(instance, "heuristic", None, weights=weights, time_limit_s=budget, **kw)
    return res, time.process_time() - cpu


def energy_record(instance: Instance, k: int, layout: str, seed: int, budget: float) -> dict[str, object]:
    hover = hover_energy(instance)
    rec: dict[str, object] = {"kind": "energy", "k": k, "layout": layout, "seed": seed, "hover_j": hover}
    ours, cpu = ours_solve(instance, (1.0, 0.0), budget)
    assert ours.checker.get("agrees"), ours.message
    rec["ours"] = {
        "energy_j": ours.energy_j,
        "aoi_sum_s": ours.aoi_sum_s,
        "bound": ours.bound,
        "gap": ours.gap,
        "time_s": ours.solve_time_s,
        "cpu_s": cpu,
        "iterations": ITERATIONS,
        "tour_kicks": ours.extra.get("tour_kicks"),
        "stopped_by": ours.extra.get("stopped_by"),
    }
    for name, runner in (("lkh3", lambda: run_elkai(instance)), ("pyvrp", lambda: run_pyvrp(instance, budget, seed))):
        if name not in PEERS:
            continue
        try:
            got = runner()
        except ImportError as exc:
            rec[name] = {"error": f"not installed: {exc}"}
            continue
        ev = evaluate(instance, got["trips"])  # type: ignore[arg-type]
        rec[name] = {"energy_j": ev.energy_j, "aoi_sum_s": ev.aoi_sum_s, "time_s": got["time_s"]}
    lk = rec.get("lkh3", {})
    if "energy_j" in lk:  # type: ignore[operator]
        flight_lk = float(lk["energy_j"]) - hover  # type: ignore[index]
        rec["flight_gap_vs_lkh3"] = (ours.energy_j - float(lk["energy_j"])) / flight_lk  # type: ignore[index]
    return rec


def star_point(instance: Instance) -> tuple[float, float]:
    ev = evaluate(instance, [[s] for s in range(1, instance.num_sensors + 1)])
    return ev.energy_j, ev.aoi_sum_s / instance.num_sensors


def sweep_records(instance: Instance, energy: dict[str, object], budget: float) -> list[dict[str, object]]:
    k = instance.num_sensors
    hover = float(energy["hover_j"])  # type: ignore[arg-type]
    tours = [energy[n] for n in ("lkh3", "ours") if isinstance(energy.get(n), dict) and "energy_j" in energy[n]]
    best = min(tours, key=lambda r: r["energy_j"])  # type: ignore[index]
    e_max, a_min = star_point(instance)
    norm = Normalisation(
        e_min=float(best["energy_j"]),  # type: ignore[arg-type]
        e_max=e_max,
        a_min=a_min,
        a_max=float(best["aoi_sum_s"]) / k,  # type: ignore[arg-type]
        method="approximate: best energy-end tour (LKH-3 or heuristic) + star",
    )
    out = []
    for lam in LAMBDAS:
        w = norm.weights(lam, k)
        res, cpu = ours_solve(instance, (w.energy, w.aoi_sum), budget)
        assert res.checker.get("agrees"), res.message
        cost = Weights(w.energy, w.aoi_sum).cost(res.energy_j, res.aoi_sum_s)
        bound = None if res.bound is None else float(res.bound)
        flight_gap = None
        if bound is not None:
            flight_gap = (cost - bound) / max(cost - w.energy * hover, 1e-300)
        out.append(
            {
                "kind": "sweep",
                "k": k,
                "lambda": lam,
                "weights": [w.energy, w.aoi_sum],
                "cost": cost,
                "bound": bound,
                "gap": res.gap,
                "flight_gap": flight_gap,
                "bound_from": res.extra.get("bound_from"),
                "bound_converged": res.extra.get("bound_converged"),
                "bound_qroute_time_s": res.extra.get("bound_qroute_time_s"),
                "stopped_by": res.extra.get("stopped_by"),
                "time_s": res.solve_time_s,
                "cpu_s": cpu,
                "iterations": ITERATIONS,
                "trips": len(res.trips or []),
            }
        )
    return out


def tables(records: list[dict[str, object]]) -> str:
    lines = [
        "| K | layout | ours vs LKH-3 flight % (median, max) | PyVRP vs LKH-3 flight % "
        "| ours gap total / flight % | LKH-3 s |",
        "|---|---|---|---|---|---|",
    ]
    energy = [r for r in records if r["kind"] == "energy"]
    for k in sorted({r["k"] for r in energy}):  # type: ignore[type-var]
        for layout in ("uniform", "clustered", "all"):
            rows = [r for r in energy if r["k"] == k and (layout == "all" or r["layout"] == layout)]
            if not rows:
                continue
            ours, peer, gaps, fgaps, lt = [], [], [], [], []
            for r in rows:
                hover = float(r["hover_j"])  # type: ignore[arg-type]
                lk = r.get("lkh3", {})
                o = r["ours"]
                if "energy_j" in lk:  # type: ignore[operator]
                    flight_lk = lk["energy_j"] - hover  # type: ignore[index]
                    ours.append(100 * (o["energy_j"] - lk["energy_j"]) / flight_lk)  # type: ignore[index]
                    lt.append(lk["time_s"])  # type: ignore[index]
                    pv = r.get("pyvrp", {})
                    if "energy_j" in pv:  # type: ignore[operator]
                        peer.append(100 * (pv["energy_j"] - lk["energy_j"]) / flight_lk)  # type: ignore[index]
                if o["bound"] is not None:  # type: ignore[index]
                    gaps.append(100 * o["gap"])  # type: ignore[index]
                    fgaps.append(100 * (o["energy_j"] - o["bound"]) / (o["energy_j"] - hover))  # type: ignore[index]

            def mm(v: list[float]) -> str:
                return f"{statistics.median(v):.3f}, {max(v):.3f}" if v else "-"

            lines.append(
                f"| {k} | {layout} ({len(rows)}) | {mm(ours)} | {mm(peer)} | "
                f"{statistics.median(gaps):.3f} / {statistics.median(fgaps):.3f} | "
                f"{statistics.median(lt) if lt else float('nan'):.1f} |"
            )
    sweep = [r for r in records if r["kind"] == "sweep"]
    if sweep:
        lines += [
            "",
            "| K | lambda | gap total % (median, max) | gap flight % (median, max) | bound from |",
            "|---|---|---|---|---|",
        ]
        for k in sorted({r["k"] for r in sweep}):  # type: ignore[type-var]
            for lam in LAMBDAS:
                rows = [r for r in sweep if r["k"] == k and r["lambda"] == lam and r["gap"] is not None]
                if not rows:
                    continue
                g = [100 * float(r["gap"]) for r in rows]  # type: ignore[arg-type]
                f = [100 * float(r["flight_gap"]) for r in rows]  # type: ignore[arg-type]
                src = sorted({str(r["bound_from"]) for r in rows})
                lines.append(
                    f"| {k} | {lam} | {statistics.median(g):.3f}, {max(g):.3f} | "
                    f"{statistics.median(f):.3f}, {max(f):.3f} | {', '.join(src)} |"
                )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50,100,200")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--layouts", default="uniform,clustered")
    ap.add_argument("--budget", type=float, default=10.0, help="seconds for the heuristic and PyVRP")
    ap.add_argument("--sweep-sizes", default="200", help="K values of the lambda sweep ('' for none)")
    ap.add_argument("--out", default="heuristic_peers.jsonl")
    ap.add_argument(
        "--iterations",
        type=int,
        default=None,
        help="the heuristic's iteration budget (reproducible: the same routes whatever the load)",
    )
    ap.add_argument("--lambdas", default="0,0.1,0.5,0.9,1", help="the sweep's lambdas")
    ap.add_argument(
        "--peers", default="lkh3,pyvrp", help="peers run at the energy end (lkh3 gives the sweep's E_min; '' for none)"
    )
    ap.add_argument("--table-only", action="store_true", help="only print the tables of the records in --out")
    args = ap.parse_args()
    global ITERATIONS, LAMBDAS, PEERS
    ITERATIONS = args.iterations
    LAMBDAS = tuple(float(x) for x in args.lambdas.split(",") if x)
    PEERS = tuple(x for x in args.peers.split(",") if x)
    path = Path(args.out)
    if not args.table_only:
        sweep_sizes = {int(s) for s in args.sweep_sizes.split(",") if s}
        with path.open("a") as fh:
            meta = {"kind": "meta", "machine": platform.platform(), "load": os.getloadavg()}
            meta.update(budget_s=args.budget, iterations=args.iterations, lambdas=LAMBDAS, peers=PEERS)
            fh.write(json.dumps(meta) + "\n")
            for k in (int(s) for s in args.sizes.split(",")):
                for layout in args.layouts.split(","):
                    for seed in range(args.seeds):
                        inst = generate(k, seed=seed, layout=layout)
                        rec = energy_record(inst, k, layout, seed, args.budget)
                        rec["load"] = os.getloadavg()
                        fh.write(json.dumps(rec) + "\n")
                        fh.flush()
                        if k in sweep_sizes:
                            for srec in sweep_records(inst, rec, args.budget):
                                srec.update(layout=layout, seed=seed, load=os.getloadavg())
                                fh.write(json.dumps(srec) + "\n")
                                fh.flush()
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print(tables([r for r in records if r.get("kind") != "meta"]))


if __name__ == "__main__":
    main()
