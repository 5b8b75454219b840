"""Cross-route checks: routes that solve the same problem must not contradict each other.

Two cells solve the same problem when they share the instance (content hash), the mode
(``multi`` or ``single``) and the weights they actually minimise (an energy-only formulation
minimises energy whatever was asked); the store keys this as the cell's *group*. Only cells of one
code revision are compared.

Every checked answer (trips the independent checker evaluated) is a feasible solution, so its cost
is a valid upper bound on the group's optimum; every bound a route proved is a lower bound. Two rules
follow, and a cell that breaks one is a ``mismatch``:

* ``worse_than_other``: a cell claims optimality, yet another route found a checked solution
  cheaper than its own (beyond the tolerance): the claim is false;
* ``bound_above_solution``: a cell's proven bound exceeds a checked solution of some route: the
  bound is invalid.

So a cell counts as solved only if its solver says optimal, the checker reproduces its objective, and
its value agrees with the best bound and the best solution that any other route found for the same
problem. Costs compared are those of the optimised weights without the normalisation constant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uavbench.status import HAS_ANSWER, PROVEN, Status, in_order

#: statuses whose answer the checker accepted (a mismatch's trips may be valid, its claim is not)
CHECKED = in_order(HAS_ANSWER)


def group_key(instance_hash: str, mode: str, weight_energy: float, weight_aoi: float) -> str:
    return f"{instance_hash}|{mode}|{weight_energy:.12g}|{weight_aoi:.12g}"


def close(a: float, b: float, rtol: float) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-12) + 1e-12


@dataclass(frozen=True)
class Disagreement:
    cell_key: str  # the cell found at fault
    other_cell_key: str  # the cell whose answer contradicts it
    kind: str
    value: float
    other_value: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _label(row: dict[str, Any]) -> str:
    rep = f" #{row['repeat']}" if row.get("repeat") else ""
    return f"{row['formulation']}/{row['solver']}{rep}"


def check_group(rows: list[dict[str, Any]], rtol: float = 1e-6) -> tuple[dict[str, dict[str, Any]], list[Disagreement]]:
    """For each row (dicts with cell_key, run_status, optimised_cost, optimised_bound, formulation,
    solver, repeat): its final status and a summary of what it was checked against; plus every
    disagreement found."""
    solutions = [
        (r, float(r["optimised_cost"]))
        for r in rows
        if r.get("run_status") in CHECKED and r.get("optimised_cost") is not None
    ]
    bounds = [
        (r, float(r["optimised_bound"]))
        for r in rows
        if r.get("run_status") in CHECKED and r.get("optimised_bound") is not None
    ]
    found: list[Disagreement] = []
    for r in rows:
        if r.get("run_status") not in PROVEN or r.get("optimised_cost") is None:
            continue
        cost = float(r["optimised_cost"])
        for other, value in solutions:
            if other["cell_key"] != r["cell_key"] and value < cost and not close(value, cost, rtol):
                found.append(
                    Disagreement(
                        r["cell_key"],
                        other["cell_key"],
                        "worse_than_other",
                        cost,
                        value,
                        f"{_label(r)} claims optimal {cost:.12g}, but {_label(other)} found {value:.12g}",
                    )
                )
    for r, bound in bounds:
        for other, value in solutions:
            if bound > value and not close(bound, value, rtol):
                found.append(
                    Disagreement(
                        r["cell_key"],
                        other["cell_key"],
                        "bound_above_solution",
                        bound,
                        value,
                        f"{_label(r)} proves bound {bound:.12g}, above the checked solution {value:.12g} "
                        f"of {_label(other)}",
                    )
                )
    at_fault: dict[str, list[Disagreement]] = {}
    for d in found:
        at_fault.setdefault(d.cell_key, []).append(d)
    best_solution = min((v for _, v in solutions), default=None)
    best_bound = max((v for _, v in bounds), default=None)
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        own = at_fault.get(r["cell_key"], [])
        others = [o for o in rows if o["cell_key"] != r["cell_key"]]
        summary = {
            "compared_with": len(others),
            "best_solution": best_solution,
            "best_bound": best_bound,
            "agrees": not own,
            "disagreements": [d.detail for d in own],
        }
        status = Status.MISMATCH.value if own else r.get("run_status")
        out[r["cell_key"]] = {"status": status, "cross_check": summary}
    return out, found
