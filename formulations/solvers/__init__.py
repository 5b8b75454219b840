"""Solver adapters, one module per solver, looked up by name.

Modules are imported only when their solver is used, so a missing optional package (Gurobi) or a
clash between two solvers' shared libraries never breaks the others.
"""

from __future__ import annotations

import importlib

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Availability,
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    SolverUnavailable,
    Status,
)

#: name -> "module:class"
SOLVER_PATHS: dict[str, str] = {
    "highs": "uavbench.formulations.solvers.highs:HighsAdapter",
    "scip": "uavbench.formulations.solvers.scip:ScipAdapter",
    "mathopt-scip": "uavbench.formulations.solvers.mathopt:MathOptScipAdapter",
    "cbc": "uavbench.formulations.solvers.cbc:CbcAdapter",
    "cpsat": "uavbench.formulations.solvers.cpsat:CpSatAdapter",
    "gurobi": "uavbench.formulations.solvers.gurobi:GurobiAdapter",
    "pyomo-highs": "uavbench.formulations.solvers.pyomo_highs:PyomoHighsAdapter",
    "clarabel": "uavbench.formulations.solvers.clarabel:ClarabelAdapter",
    "osqp": "uavbench.formulations.solvers.osqp:OsqpAdapter",
}

#: solvers the default test run requires (all others are tested when available)
REQUIRED_SOLVERS = ("highs", "scip", "mathopt-scip", "cbc", "cpsat", "pyomo-highs", "clarabel", "osqp")


class UnknownSolver(KeyError):
    def __str__(self) -> str:
        return f"unknown solver {self.args[0]!r}: choose one of {', '.join(SOLVER_PATHS)}"


def solver_names() -> list[str]:
    return list(SOLVER_PATHS)


def get_solver(name: str) -> SolverAdapter:
    """An adapter instance by name; raises :class:`UnknownSolver` for a name not in the registry."""
    if name not in SOLVER_PATHS:
        raise UnknownSolver(name)
    module_name, class_name = SOLVER_PATHS[name].split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        return _Missing(name, f"adapter module missing: {exc}")
    adapter: SolverAdapter = getattr(module, class_name)()
    return adapter


class _Missing(SolverAdapter):
    """Stands for an adapter whose own module cannot be imported; never available."""

    def __init__(self, name: str, reason: str) -> None:
        self.name = name
        self._reason = reason

    def probe(self) -> Availability:
        return Availability(False, None, self._reason)

    def _import(self) -> object:
        raise SolverUnavailable(self._reason)

    def solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None = None) -> SolverResult:
        raise SolverUnavailable(self._reason)


__all__ = [
    "REQUIRED_SOLVERS",
    "SOLVER_PATHS",
    "Availability",
    "Capability",
    "SolveOptions",
    "SolverAdapter",
    "SolverResult",
    "SolverUnavailable",
    "Status",
    "UnknownSolver",
    "get_solver",
    "solver_names",
]
