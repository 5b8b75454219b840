"""What the large-K benchmark scripts (``scale_figures.py``, ``bpc_figures.py``) share: the
normalisation they fix the weights with, one timed route run as a row, the JSONL file of rows (an
interrupted run resumes from it) and the medians of their tables.

Normalisation: exact (``compute_normalisation``, by dynamic programming) for K <= 14. Above, the
exact lexicographic extremes need MILPs that do not finish in minutes, so the weights come from an
approximate normalisation: the star for the AoI end (exact under the triangle inequality, which the
generated instances satisfy) and a heuristic minimum-energy tour (the heuristic on energy alone,
trips chained into one tour, the better direction) for the energy end.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from uavbench.formulations.heuristic import Arcs, chain_trips, solve_heuristic
from uavbench.formulations.solvers import SolveOptions
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.instance import Instance
from uavbench.normalisation import DP_NORMALISATION_MAX_K, Normalisation, compute_normalisation

LAMBDA = 0.5


def approximate_normalisation(instance: Instance) -> Normalisation:
    """Star (AoI end) and a heuristic minimum-energy single tour (energy end)."""
    start = time.perf_counter()
    star = evaluate(instance, [[s] for s in instance.sensors])
    energy_only = Weights(1.0, 0.0)
    trips, _, _ = solve_heuristic(instance, energy_only, seed=0, iterations=200)
    tour = chain_trips(Arcs(instance, energy_only), trips)
    ends = [evaluate(instance, [tour]), evaluate(instance, [tour[::-1]])]
    ends.append(evaluate(instance, trips))
    e_min = min(ev.energy_j for ev in ends)
    a_max = min(ev.avg_aoi_s for ev in ends if ev.energy_j <= e_min * (1 + 1e-9))
    return Normalisation(
        e_min=e_min,
        e_max=star.energy_j,
        a_min=star.avg_aoi_s,
        a_max=a_max,
        method="approximate: star + heuristic minimum-energy tour",
        time_s=time.perf_counter() - start,
    )


def normalisation(instance: Instance, exact_at_scale: bool = False) -> Normalisation:
    """Exact up to DP_NORMALISATION_MAX_K sensors; above, approximate, or with ``exact_at_scale``
    the exact lexicographic extremes by ``compute_normalisation`` on HiGHS (closed-form AoI end,
    energy end by DFJ branch-and-cut; 1 thread, 300 s), falling back to the approximate one when
    that hits its limit (the row's ``normalisation`` says which)."""
    if instance.num_sensors <= DP_NORMALISATION_MAX_K:
        return compute_normalisation(instance, None, None, SolveOptions())
    if exact_at_scale:
        from uavbench.errors import UserError
        from uavbench.formulations.solvers import get_solver

        try:
            return compute_normalisation(
                instance, None, get_solver("highs"), SolveOptions(threads=1, time_limit_s=300.0)
            )
        except UserError:
            pass
    return approximate_normalisation(instance)


def result_row(route: str, result: Any, wall_s: float, **measures: Any) -> dict[str, Any]:
    """One route's run as a row: status, the optimised cost and bound (without the normalisation
    constant), gap, solve + build time, wall time, the script's own ``measures``, and the scalar
    extras of the result."""
    optimised = result.optimised
    return {
        "route": route,
        "status": result.status,
        "cost": optimised["cost"] if optimised else None,
        "bound": optimised.get("bound") if optimised else None,
        "gap": result.gap,
        "time_s": result.solve_time_s + result.build_time_s,
        "wall_s": wall_s,
        **measures,
        "extra": {k: v for k, v in result.extra.items() if isinstance(v, (int, float, str, bool)) or v is None},
    }


def load_rows(store: Path, keep: bool) -> list[dict[str, Any]]:
    """The rows of an earlier run when ``keep`` (resume, or a table of a finished file); else a fresh
    start: the old file is removed."""
    if keep and store.exists():
        return [json.loads(line) for line in store.read_text().splitlines()]
    if store.exists():
        store.unlink()
    return []


def append_row(store: Path, row: dict[str, Any]) -> None:
    """Add one row to the file as soon as its run ends (a killed run keeps what finished)."""
    with store.open("a") as fh:
        fh.write(json.dumps(row) + "\n")


def best_cost(rows: Iterable[dict[str, Any]]) -> float:
    """The least cost any of the rows (the routes run on one instance) found; NaN if none."""
    costs = [r["cost"] for r in rows if r.get("cost") is not None]
    return min(costs) if costs else float("nan")


def med(values: list[float]) -> str:
    return f"{statistics.median(values):.3g}" if values else "-"


def publish(text: str, out: str | None) -> None:
    """Print the table text, and write it to ``out`` when given."""
    print(text)
    if out:
        Path(out).write_text(text + "\n")
