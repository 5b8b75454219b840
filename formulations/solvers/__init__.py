"""Solver adapters, one module per solver, looked up by name.

Modules are imported only when their solver is used, so a missing optional package (Gurobi) or a
clash between two solvers' shared libraries never breaks the others. Other installed packages add
adapters through the ``uavbench.solvers`` entry-point group (:mod:`uavbench.formulations.plugins`).
"""

from __future__ import annotations

import importlib

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.plugins import SOLVER_GROUP, PluginError, load_plugin, plugin_paths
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
        return f"unknown solver {self.args[0]!r}: choose one of {', '.join(solver_names())}"


def _plugins() -> dict[str, str]:
    """The entry-point adapters whose names no built-in (or registered) adapter takes."""
    return {name: path for name, path in plugin_paths(SOLVER_GROUP).items() if name not in SOLVER_PATHS}


def solver_names() -> list[str]:
    """The built-in adapters, then those of installed plugins."""
    return [*SOLVER_PATHS, *_plugins()]


def get_solver(name: str) -> SolverAdapter:
    """An adapter instance by name; raises :class:`UnknownSolver` for a name not in the registry.

    An adapter whose module (or plugin) cannot be loaded is returned as never available, with the
    reason in one line (``probe()``), so a listing or a solve reports it instead of a traceback."""
    if name in SOLVER_PATHS:
        module_name, class_name = SOLVER_PATHS[name].split(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            return _Missing(name, f"adapter module missing: {exc}")
        adapter: SolverAdapter = getattr(module, class_name)()
        return adapter
    path = _plugins().get(name)
    if path is None:
        raise UnknownSolver(name)
    try:
        cls = load_plugin(SOLVER_GROUP, name, path)
        if not (isinstance(cls, type) and issubclass(cls, SolverAdapter)):
            raise PluginError(f"plugin {name!r} ({SOLVER_GROUP} = {path!r}) is not a SolverAdapter subclass")
        plugin: SolverAdapter = cls()
    except PluginError as exc:
        return _Missing(name, str(exc))
    except Exception as exc:  # the plugin's constructor
        text = f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
        return _Missing(name, f"plugin {name!r} ({SOLVER_GROUP} = {path!r}) failed to start: {text}")
    return plugin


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
