"""The one status vocabulary of the suite, and its groups, defined once.

It sits at the root of the package and imports nothing but the standard library, so that every room
(formulations, solver adapters, bench, matrix, reports) may import it, and importing it costs nothing
(``uavbench.formulations`` would pull in numpy and scipy: a second at every CLI start and worker).

Three layers report a status, each with a subset of one vocabulary:

* a solver adapter (:class:`~uavbench.formulations.solvers.base.SolverResult`): :data:`SOLVER_STATUSES`;
* a route run, after the independent checker (``RunResult``, ``DirectResult``): :data:`RUN_STATUSES`,
  which adds ``feasible`` (a checked answer not proven optimal) and ``mismatch`` (the checker or the
  cross-route check contradicts the solver's claim);
* a matrix cell, run in its own process: :data:`MATRIX_STATUSES`, which adds what can happen to the
  process (``crashed``, ``killed``, ``memory``).

The values are plain strings (``Status.OPTIMAL == "optimal"``), so stored rows and JSON stay exactly
as they were, and ``str()``/f-strings give the value.

Why ``infeasible`` and ``unbounded`` are failures: every instance of this problem is feasible (the
star route, one trip per sensor, always is) and every cost is bounded below, so a claim of either is
wrong. A ``mismatch`` is a failed claim too. :data:`FAILURES` is what ``--rerun failed`` runs again
and what reports count and list as failed cells.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable


class Status(str, enum.Enum):
    # what a solver adapter answers
    OPTIMAL = "optimal"
    TIME_LIMIT = "time_limit"  # with or without a solution (see SolverResult.has_solution)
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ERROR = "error"
    NOT_APPLICABLE = "not_applicable"
    # what a route run adds after the checker
    FEASIBLE = "feasible"
    MISMATCH = "mismatch"
    # what a matrix cell's process adds
    CRASHED = "crashed"
    KILLED = "killed"
    MEMORY = "memory"

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)


#: an adapter's answer (a SolverResult or LPResult)
SOLVER_STATUSES = frozenset(
    {Status.OPTIMAL, Status.TIME_LIMIT, Status.INFEASIBLE, Status.UNBOUNDED, Status.ERROR, Status.NOT_APPLICABLE}
)
#: a route run's answer after the checker (RunResult, DirectResult)
RUN_STATUSES = SOLVER_STATUSES | {Status.FEASIBLE, Status.MISMATCH}
#: the cell's process ended without an answer of its own
PROCESS_FAILURES = frozenset({Status.CRASHED, Status.KILLED, Status.MEMORY})
#: a stored matrix cell
MATRIX_STATUSES = RUN_STATUSES | PROCESS_FAILURES

#: the optimum is proven (by the solver, and the checker agrees)
PROVEN = frozenset({Status.OPTIMAL})
#: the result may carry an answer the checker accepted (``time_limit`` only when a point was found)
HAS_ANSWER = frozenset({Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT})
#: the run broke: no answer and no claim (an error, or the process died)
BROKEN = PROCESS_FAILURES | {Status.ERROR}
#: a claim that is wrong on this problem: every instance is feasible and bounded, and a mismatch
#: contradicts the checker or the other routes
WRONG_CLAIMS = frozenset({Status.INFEASIBLE, Status.UNBOUNDED, Status.MISMATCH})
#: failed cells: rerun by ``--rerun failed``, counted and listed as failures by the reports
FAILURES = BROKEN | WRONG_CLAIMS


def in_order(statuses: Iterable[str]) -> tuple[str, ...]:
    """The statuses as plain strings in the vocabulary's order (a stable order for text and tables)."""
    wanted = {str(s) for s in statuses}
    return tuple(s.value for s in Status if s.value in wanted)


def is_failure(status: object) -> bool:
    """Is this stored or reported status a failure (:data:`FAILURES`)?"""
    return status in FAILURES
