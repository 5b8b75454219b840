"""What a formulation is: a name, the problem it solves, and either a model or a direct algorithm.

Three kinds exist. A *MILP formulation* builds a solver-neutral :class:`LinearModel` (and knows how to
read trips back from a solution vector); any adapter that has the capabilities can solve it. A
*direct* formulation (dynamic programming, the closed-form star) solves the problem itself. A
*decomposition* drives the user's adapter repeatedly (Benders, branch-price-and-cut, ...). Whatever
its kind, each is a :class:`Route`: ``solve_route(instance, weights, adapter, options)`` answers with
a :class:`DirectResult`, which the solve pipeline checks independently.

Every formulation states its ``mode``: ``multi`` (the paper's multi-return mode) or ``single`` (one
trip through all sensors), and what it optimises: the requested weights, or energy alone (the TSP
baseline). Results of routes with the same mode, optimised objective and instance must agree.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

if TYPE_CHECKING:  # the adapter interface only; a formulation never imports a particular solver
    from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter, SolverResult

MODES = ("multi", "single")

#: The weights of the energy-only TSP baseline (its own objective, whatever the user asked for).
ENERGY_ONLY = Weights(energy=1.0, aoi_sum=0.0)


class FormulationError(ValueError):
    """The formulation cannot take this instance (too large for its memory or time model, ...)."""


@dataclass(frozen=True)
class FormulationInfo:
    name: str
    kind: str  # "milp" or "direct"
    mode: str  # "multi" or "single"
    energy_only: bool  # True: optimises energy alone, whatever weights are asked for
    description: str
    uses_lazy_constraints: bool = False
    #: False for routes that answer without proving optimality (the closed-form star, the heuristic,
    #: whose bound closes only sometimes): reports time them apart from the exact routes
    exact: bool = True


@dataclass
class BuiltModel:
    """A model plus how to read it: trips from a solution, and the two objective parts as vectors."""

    model: LinearModel
    trips_from_solution: Callable[[np.ndarray], Trips]
    #: per-variable coefficients of energy (J) and of the AoI sum (s), so that the model's cost is
    #: weights.energy * energy_coefs + weights.aoi_sum * aoi_coefs; None when not expressible
    energy_coefs: np.ndarray
    aoi_coefs: np.ndarray | None
    separator: Separator | None = None

    def decode(self, x: np.ndarray) -> Trips:
        return self.trips_from_solution(x)


@dataclass
class DirectResult:
    """A route's answer before the checker: its trips and what it claims about them."""

    status: str  # "optimal", "feasible", "time_limit", "error", "not_applicable", "infeasible", "unbounded"
    trips: Trips | None
    objective: float | None  # of the optimised weights, without their constant
    bound: float | None
    solve_time_s: float
    message: str = ""
    extra: dict[str, object] = field(default_factory=dict)
    build_time_s: float = 0.0
    nodes: int | None = None
    #: the bound stands without trips too (a MILP's bound when its solver found no solution)
    bound_without_trips: bool = False


class Route(Protocol):
    """What the solve pipeline asks of every formulation, whatever its kind (a structural type, as
    PyVRP's protocols): its description, whether it needs a solver, and one way to run it."""

    info: FormulationInfo
    #: "milp", "direct" or "decomposition"
    route_kind: ClassVar[str]
    #: the solver it needs, as messages name it ("a MILP solver"); None if it needs none
    required_solver: ClassVar[str | None]

    def solve_route(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter | None, options: SolveOptions
    ) -> DirectResult:
        """Answer for the weights the route optimises; FormulationError if it cannot take the instance."""
        ...


class MilpFormulation(ABC):
    info: FormulationInfo
    route_kind: ClassVar[str] = "milp"
    required_solver: ClassVar[str | None] = "a MILP solver"

    @abstractmethod
    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        """The model whose objective (without constant) is the weighted cost to minimise."""

    def solve_route(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter | None, options: SolveOptions
    ) -> DirectResult:
        """Build the model, let the adapter solve it (if it can), read the trips back."""
        if adapter is None:
            raise FormulationError(f"formulation {self.info.name!r} needs {self.required_solver}")
        t0 = time.perf_counter()
        built = self.build(instance, weights)
        build_s = time.perf_counter() - t0
        model = built.model
        extra: dict[str, object] = {
            "formulation_build_s": build_s,
            "model_size": {
                "variables": model.num_vars,
                "integer": model.num_integer,
                "rows": model.num_rows,
                "nonzeros": int(model.matrix.nnz),
            },
        }
        reason = adapter.can_solve(model, lazy=built.separator is not None)
        if reason is not None:
            return DirectResult("not_applicable", None, None, None, 0.0, reason, extra)
        return _milp_answer(built, adapter.solve(model, options, built.separator), build_s, extra)


def _milp_answer(built: BuiltModel, sres: SolverResult, build_s: float, extra: dict[str, object]) -> DirectResult:
    """A MILP solver's answer in the terms of the route (objective and bound without the constant)."""
    from uavbench.formulations.solvers.base import Status

    extra["solver_build_s"] = sres.build_time_s
    if sres.lazy_rows_added:
        extra["lazy_rows_added"] = sres.lazy_rows_added
    extra.update(sres.extra)
    constant = built.model.objective_constant

    def answer(status: str, trips: Trips | None, objective: float | None, bound: float | None) -> DirectResult:
        return DirectResult(
            status,
            trips,
            objective,
            bound,
            sres.solve_time_s,
            sres.message,
            extra,
            build_time_s=build_s + sres.build_time_s,
            nodes=sres.nodes,
            bound_without_trips=trips is None and bound is not None,
        )

    if sres.status in (Status.NOT_APPLICABLE, Status.ERROR, Status.INFEASIBLE, Status.UNBOUNDED):
        return answer(sres.status.value, None, None, None)
    bound = None if sres.bound is None else sres.bound - constant
    time_limit = sres.status == Status.TIME_LIMIT
    if sres.x is None:
        return answer("time_limit" if time_limit else "error", None, None, bound)
    claimed = None if sres.objective is None else sres.objective - constant
    status = "optimal" if sres.status == Status.OPTIMAL else "time_limit" if time_limit else "feasible"
    return answer(status, built.decode(np.asarray(sres.x)), claimed, bound)


class DirectFormulation(ABC):
    info: FormulationInfo
    route_kind: ClassVar[str] = "direct"
    required_solver: ClassVar[str | None] = None

    @abstractmethod
    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        """Solve exactly (or by closed form) without a solver."""

    def solve_route(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter | None, options: SolveOptions
    ) -> DirectResult:
        """Solve by itself, within the time limit (no adapter is used)."""
        return self.solve(instance, weights, options.time_limit_s)


def optimised_weights(info: FormulationInfo, requested: Weights) -> Weights:
    """The weights a formulation actually minimises for a request."""
    return ENERGY_ONLY if info.energy_only else Weights(requested.energy, requested.aoi_sum)


def trips_from_successors(num_sensors: int, successor: dict[int, list[int]]) -> Trips:
    """Follow arcs from the depot; a sensor on a cycle that misses the depot is left out (the
    checker then reports it as never visited)."""
    trips: Trips = []
    for first in successor.get(0, []):
        trip: list[int] = []
        node = first
        guard = 0
        while node != 0 and guard <= num_sensors:
            trip.append(node)
            nxt = successor.get(node, [])
            node = nxt[0] if nxt else 0
            guard += 1
        trips.append(trip)
    return trips


class DecompositionFormulation(ABC):
    """A method that drives solver adapters repeatedly (classic Benders, ...). It is handed the
    adapter chosen by the user and never imports a particular solver."""

    info: FormulationInfo
    route_kind: ClassVar[str] = "decomposition"
    required_solver: ClassVar[str | None] = "a solver"

    @abstractmethod
    def solve(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions
    ) -> DirectResult:
        """Run the method; put per-iteration traces in ``DirectResult.extra['iterations']``."""

    def solve_route(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter | None, options: SolveOptions
    ) -> DirectResult:
        """Ask the method's own ``can_use`` first (as the matrix asks it, before any work), then run it."""
        if adapter is None:
            raise FormulationError(f"formulation {self.info.name!r} needs {self.required_solver}")
        own_check = getattr(self, "can_use", None)
        reason = own_check(adapter) if callable(own_check) else None
        if reason is not None:
            raise FormulationError(reason)
        return self.solve(instance, weights, adapter, options)


class MipDecomposition(DecompositionFormulation):
    """A decomposition route that solves integer programs on the user's adapter and is one function
    (``run``): ``can_use`` asks for the MIP capability, ``solve`` calls ``run``."""

    @staticmethod
    @abstractmethod
    def run(instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions) -> DirectResult:
        """The route itself (a module-level function, assigned as ``run = staticmethod(f)``)."""

    def can_use(self, adapter: object) -> str | None:
        return needs_mip(adapter)

    def solve(
        self, instance: Instance, weights: Weights, adapter: SolverAdapter, options: SolveOptions
    ) -> DirectResult:
        return self.run(instance, weights, adapter, options)


def needs_mip(adapter: object) -> str | None:
    """``can_use`` of a method that solves integer programs on the user's adapter: None if the
    adapter states the MIP capability, else the one-line reason."""
    from uavbench.formulations.solvers import Capability

    if Capability.MIP not in getattr(adapter, "capabilities", frozenset()):
        return f"{getattr(adapter, 'name', adapter)} solves no integer programs"
    return None
