"""What a formulation is: a name, the problem it solves, and either a model or a direct algorithm.

Two kinds exist. A *MILP formulation* builds a solver-neutral :class:`LinearModel` (and knows how to
read trips back from a solution vector); any adapter that has the capabilities can solve it. A
*direct* formulation (dynamic programming, the closed-form star) solves the problem itself.

Every formulation states its ``mode``: ``multi`` (the paper's multi-return mode) or ``single`` (one
trip through all sensors), and what it optimises: the requested weights, or energy alone (the TSP
baseline). Results of routes with the same mode, optimised objective and instance must agree.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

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
    status: str  # "optimal", "feasible", "error"
    trips: Trips | None
    objective: float | None  # of the optimised weights, without their constant
    bound: float | None
    solve_time_s: float
    message: str = ""
    extra: dict[str, object] = field(default_factory=dict)


class MilpFormulation(ABC):
    info: FormulationInfo

    @abstractmethod
    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        """The model whose objective (without constant) is the weighted cost to minimise."""


class DirectFormulation(ABC):
    info: FormulationInfo

    @abstractmethod
    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        """Solve exactly (or by closed form) without a solver."""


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

    @abstractmethod
    def solve(
        self,
        instance: Instance,
        weights: Weights,
        adapter: object,  # a SolverAdapter; typed loosely to keep this module free of solver imports
        options: object,  # SolveOptions
    ) -> DirectResult:
        """Run the method; put per-iteration traces in ``DirectResult.extra['iterations']``."""


def needs_mip(adapter: object) -> str | None:
    """``can_use`` of a method that solves integer programs on the user's adapter: None if the
    adapter states the MIP capability, else the one-line reason."""
    from uavbench.formulations.solvers import Capability

    if Capability.MIP not in getattr(adapter, "capabilities", frozenset()):
        return f"{getattr(adapter, 'name', adapter)} solves no integer programs"
    return None
