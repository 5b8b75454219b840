"""Closing-note figures of the core issue: median solve time per formulation x solver, 1 thread.

Cases: the authors' reference instance (--weights 1,1, 3 repeats) and uniform instances K = 10 and
K = 15 at lambda = 0.5 (3 seeds, normalisation computed once per instance and shared). Not a test:
run ``python bench/benchmarks/core_figures.py [--time-limit 60] [--out table.md]``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
from pathlib import Path

from uavbench.formulations.solvers import SolveOptions, get_solver, solver_names
from uavbench.instances.fileformat import import_coefficients
from uavbench.instances.generate import generate
from uavbench.normalisation import compute_normalisation
from uavbench.solve import run_solve

REFERENCE = Path(__file__).resolve().parents[2] / "tests" / "data" / "reference" / "BDforUavPath"
MILP = ["flow", "flow-strong", "position", "hamiltonian", "tsp-mtz"]
DIRECT = ["dp", "dp-hamiltonian", "dp-tsp"]


def routes() -> list[tuple[str, str | None]]:
    out: list[tuple[str, str | None]] = [(f, None) for f in DIRECT]
    for name in solver_names():
        adapter = get_solver(name)
        if adapter.probe().available and "mip" in {c.value for c in adapter.capabilities}:
            out += [(f, name) for f in MILP]
    return out


def cell(times: list[float], statuses: list[str]) -> str:
    solved = sum(s == "optimal" for s in statuses)
    if solved == 0:
        return f"- ({statuses[0]})"
    text = f"{statistics.median(times):.3f}"
    return text if solved == len(statuses) else f"{text} ({solved}/{len(statuses)})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--sizes", default="10,15")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    ref = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    cases = {"reference K=8 (w 1,1)": [(ref, None)] * 3}
    for k in (int(s) for s in args.sizes.split(",")):
        insts = [generate(k, seed=s) for s in range(args.seeds)]
        cases[f"uniform K={k} (lambda 0.5)"] = [
            (i, compute_normalisation(i, None, get_solver("highs"), SolveOptions())) for i in insts
        ]
    table: dict[tuple[str, str], dict[str, str]] = {}
    for case, runs in cases.items():
        for formulation, solver in routes():
            times, statuses = [], []
            for inst, norm in runs:
                kw = {"weights": (1.0, 1.0)} if norm is None else {"lam": 0.5, "normalisation": norm}
                r = run_solve(inst, formulation, solver, time_limit_s=args.time_limit, threads=1, **kw)
                times.append(r.solve_time_s + r.build_time_s)
                statuses.append(r.status)
                if r.status in ("not_applicable", "mismatch", "error"):
                    break
            table.setdefault((formulation, solver or "none"), {})[case] = cell(times, statuses)
            print(case, formulation, solver, cell(times, statuses), flush=True)
    header = "| formulation | solver | " + " | ".join(cases) + " |"
    lines = [
        f"Median time to proven optimum (build + solve, s), 1 thread, time limit {args.time_limit:g} s; "
        f"{platform.processor() or platform.machine()}",
        "",
        header,
        "|" + "---|" * (len(cases) + 2),
    ]
    for (formulation, solver), row in table.items():
        lines.append(f"| {formulation} | {solver} | " + " | ".join(row.get(c, "") for c in cases) + " |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
