"""Figures of the branch-price-and-cut issue: ``bpc`` beside ``position-rcf`` from K = 25 up.

Per K (``--sizes``, default 25, 50, 75, 100), layout (``--layouts``, default uniform and
clustered), seed 0 .. ``--seeds`` - 1 (``generate(K, seed=s, layout=...)``) and lambda
(``--lambdas``, default 0.5; other routes by ``--routes``, e.g. ``position-bc`` for the ``auto``
rule's measurements), one thread, HiGHS, each route with its time limit (``--limits``, per K,
default 600 s up to K = 75 and 1800 s at K = 100): status, time to optimum, objective, final
bound, nodes, the root bound (bpc: its converged root LP after ng growth and cuts; position-rcf:
its q-route bound) and the root gap to the best solution any route found for the instance.

Normalisation (``--normalisation``): ``exact`` (default) fixes the weights by the exact
lexicographic extremes (the closed-form AoI end and the energy end by DFJ branch-and-cut on HiGHS,
timed apart from the routes: ``norm_time_s``); ``approx`` by the star and a heuristic minimum-energy
tour (``large_k_runs.py``). Every route solves the same weighted problem (the equivalent of
``--weights``), and each row says which normalisation fixed it.

Not a test: ``nice python bench/benchmarks/bpc_figures.py --sizes 25,50 --jsonl bpc.jsonl``.
Rows go to ``--jsonl`` as each run ends (a killed run keeps what finished; ``--resume`` goes on);
``--table-only`` prints the table of a file.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from large_k_runs import LAMBDA, append_row, best_cost, load_rows, med, normalisation, publish, result_row  # noqa: E402

from uavbench.instances.generate import generate  # noqa: E402
from uavbench.solve import run_solve  # noqa: E402

SIZES = (25, 50, 75, 100)
ROUTES = ("bpc", "position-rcf")


def default_limit(k: int) -> float:
    return 1800.0 if k >= 100 else 600.0


def run_route(instance: Any, route: str, norm: Any, limit: float, lam: float = LAMBDA) -> dict[str, Any]:
    t0 = time.perf_counter()
    c0 = time.process_time()
    r = run_solve(instance, route, "highs", lam=lam, normalisation=norm, time_limit_s=limit, threads=1)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    root = r.extra.get("root_bound") if route == "bpc" else r.extra.get("qroute_bound")
    return result_row(route, r, wall, cpu_s=cpu, nodes=r.nodes, root_bound=root)


def table(rows: list[dict[str, Any]]) -> str:
    by: dict[tuple[int, str, float, int], dict[str, dict[str, Any]]] = {}
    for row in rows:
        by.setdefault((row["k"], row["layout"], row.get("lam", LAMBDA), row["seed"]), {})[row["route"]] = row
    lines = [
        "| K | layout | lambda | route | proven | median time to optimum s (max) | median CPU s | median root gap | "
        "max root gap | median nodes | median final gap |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = sorted({(k, lay, lam) for k, lay, lam, _s in by})
    routes = list(dict.fromkeys(row["route"] for row in rows))
    for k, lay, lam in groups:
        cells = [c for (kk, ll, la, _s), c in sorted(by.items()) if (kk, ll, la) == (k, lay, lam)]
        best = [best_cost(c.values()) for c in cells]
        for route in routes:
            runs = [(c[route], b) for c, b in zip(cells, best, strict=True) if route in c]
            if not runs:
                continue
            solved = [r for r, _b in runs if r["status"] == "optimal"]
            times = [r["time_s"] for r in solved]
            cpus = [r["cpu_s"] for r in solved if r.get("cpu_s") is not None]
            roots = [(b - r["root_bound"]) / b for r, b in runs if r.get("root_bound") is not None]
            nodes = [r["nodes"] for r, _b in runs if r.get("nodes") is not None]
            gaps = [r["gap"] for r, _b in runs if r.get("gap") is not None]
            worst = f"{max(times):.3g}" if times else "-"
            lines.append(
                f"| {k} | {lay} | {lam} | {route} | {len(solved)}/{len(runs)} | {med(times)} ({worst}) | {med(cpus)} | "
                f"{100 * statistics.median(roots):.3f}% | {100 * max(roots):.3f}% | {med(nodes)} | "
                f"{100 * statistics.median(gaps):.3f}% |"
                if roots and gaps
                else f"| {k} | {lay} | {lam} | {route} | {len(solved)}/{len(runs)} | {med(times)} ({worst}) | "
                f"{med(cpus)} | - | - | {med(nodes)} | - |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--layouts", default="uniform,clustered")
    ap.add_argument("--routes", default=",".join(ROUTES), help="any exact routes, e.g. bpc,position-bc")
    ap.add_argument("--lambdas", default=str(LAMBDA), help="P2 weights lambda, comma-separated")
    ap.add_argument("--limits", default="", help="per-K time limits, e.g. 25:300,100:1800")
    ap.add_argument("--jsonl", default="bpc_figures.jsonl")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--normalisation", choices=("exact", "approx"), default="exact")
    args = ap.parse_args()
    limits = {int(a): float(b) for a, b in (p.split(":") for p in args.limits.split(",") if p)}
    store = Path(args.jsonl)
    rows = load_rows(store, args.resume or args.table_only)
    done = {(row["k"], row["layout"], row.get("lam", LAMBDA), row["seed"], row["route"]) for row in rows}
    lambdas = [float(v) for v in args.lambdas.split(",")]
    sizes = [] if args.table_only else [int(s) for s in args.sizes.split(",")]
    for k in sizes:
        for layout in args.layouts.split(","):
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                instance = generate(k, seed=seed, layout=layout)
                norm = None
                for lam, route in ((la, ro) for la in lambdas for ro in args.routes.split(",")):
                    if (k, layout, lam, seed, route) in done:
                        continue
                    if norm is None:
                        norm = normalisation(instance, exact_at_scale=args.normalisation == "exact")
                    row = run_route(instance, route, norm, limits.get(k, default_limit(k)), lam)
                    row.update(
                        {
                            "k": k,
                            "layout": layout,
                            "seed": seed,
                            "lam": lam,
                            "normalisation": norm.method,
                            "norm_time_s": norm.time_s,
                        }
                    )
                    rows.append(row)
                    append_row(store, row)
                    print(
                        f"K={k} {layout} seed={seed} lambda={lam} {route}: {row['status']} cost {row['cost']} bound "
                        f"{row['bound']} root {row['root_bound']} nodes {row['nodes']} time {row['time_s']:.1f}",
                        flush=True,
                    )
    text = (
        f"P2 weights ({args.normalisation} normalisation: fixed weights), 1 thread, HiGHS, "
        f"{platform.machine()}; "
        "times are wall-clock (the time limits count them) and this process's CPU; "
        "root gap = (best - root bound) / best, best = the best solution any route found.\n\n" + table(rows)
    )
    publish(text, args.out)


if __name__ == "__main__":
    main()
