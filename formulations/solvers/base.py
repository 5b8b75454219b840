"""The interface every solver adapter implements, and the one result they all return.

An adapter turns a :class:`~uavbench.formulations.model.LinearModel` into one solver's own model,
runs it with that solver's own time limit, thread count and gap tolerance, and translates the answer
into a :class:`SolverResult` with one unified :class:`Status`. It knows nothing of formulations.
Every adapter method that runs native solver code (:data:`NATIVE_METHODS`) runs inside
:func:`~uavbench.formulations.solvers.native_output.solver_output`, so that what the solver prints
from C reaches the terminal only with ``--verbose`` (and a matrix cell's stored log always).
"""

from __future__ import annotations

import enum
import importlib.metadata
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import wraps
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.native_output import solver_output
from uavbench.status import Status as Status  # re-exported: the adapters' status


class Capability(str, enum.Enum):
    MIP = "mip"  # integer variables
    CONTINUOUS = "continuous"  # continuous variables (CP-SAT only takes implied-integer ones)
    FRACTIONAL_ROWS = "fractional_rows"  # non-integer row coefficients or bounds
    LP_DUALS = "lp_duals"
    FARKAS_RAYS = "farkas_rays"
    LAZY_CONSTRAINTS = "lazy_constraints"  # reject incumbents with rows from a callback
    MIP_START = "mip_start"
    THREADS = "threads"
    TIME_LIMIT = "time_limit"
    GAP_TOLERANCE = "gap_tolerance"
    BENDERS_FRAMEWORK = "benders_framework"  # the solver's own Benders decomposition (solve_benders)


class SolverUnavailable(RuntimeError):
    """The solver's package is missing, or its licence refuses the model."""


@dataclass(frozen=True)
class Availability:
    available: bool
    version: str | None
    reason: str = ""


@dataclass(frozen=True)
class SolveOptions:
    time_limit_s: float | None = None
    threads: int = 1
    #: relative and absolute MIP gap at which a solver may stop and call its answer optimal
    mip_rel_gap: float = 1e-9
    mip_abs_gap: float = 1e-9
    verbose: bool = False
    mip_start: np.ndarray | None = None
    #: decomposition methods only: the adapter (by name) that solves their LP subproblems through
    #: :meth:`SolverAdapter.solve_lp`; None lets the method choose (Benders: its closed form)
    subproblem_solver: str | None = None


@dataclass
class SolverResult:
    status: Status
    x: np.ndarray | None = None
    objective: float | None = None
    bound: float | None = None
    nodes: int | None = None
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    message: str = ""
    lazy_rows_added: int = 0
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def has_solution(self) -> bool:
        return self.x is not None

    @property
    def gap(self) -> float | None:
        """Relative gap |objective - bound| / max(|objective|, 1e-10), as most MIP solvers define it."""
        if self.objective is None or self.bound is None:
            return None
        return abs(self.objective - self.bound) / max(abs(self.objective), 1e-10)


@dataclass
class LPResult:
    """The answer of :meth:`SolverAdapter.solve_lp` for ``min c x  s.t.  L <= A x <= U,  l <= x <= u``.

    Sign conventions (the same for every adapter, whatever the solver's own):

    * Duals: ``row_duals`` y and ``col_duals`` z satisfy ``c = A^T y + z``; ``y_i > 0`` prices the
      lower side of row i, ``y_i < 0`` its upper side (likewise z for the column bounds). The dual
      objective is ``sum L y+ + U y- + l z+ + u z-`` (see :func:`dual_objective`).
    * Infeasibility: ``farkas_rows`` y and ``farkas_cols`` z with ``A^T y + z = 0`` and
      ``sum L y+ + U y- + l z+ + u z- > 0`` (see :func:`farkas_value`), which no feasible x allows.
      ``farkas_cols`` may be None; then it is ``-A^T y``.

    The values are the solver's, unpolished: an interior-point or first-order solver returns them only
    to its tolerances, and the caller decides what to do with inexact ones.
    """

    status: Status
    x: np.ndarray | None = None
    objective: float | None = None
    row_duals: np.ndarray | None = None
    col_duals: np.ndarray | None = None
    farkas_rows: np.ndarray | None = None
    farkas_cols: np.ndarray | None = None
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    message: str = ""
    iterations: int | None = None
    extra: dict[str, object] = field(default_factory=dict)


@dataclass
class BendersProblem:
    """A problem for a solver's own Benders framework (:meth:`SolverAdapter.solve_benders`).

    ``master`` holds the linking columns and the master's share of the objective; each subproblem
    is a continuous-plus-copies model that repeats those columns *under the same names* (the
    framework fixes them to the master's values) and adds its own columns, rows and objective. The
    answer's ``x`` is over the master's columns; its objective includes the subproblems' share.
    """

    master: LinearModel
    subproblems: list[LinearModel]


def _side_sum(lower: np.ndarray, upper: np.ndarray, mult: np.ndarray) -> float:
    """sum lower * mult+ + upper * mult- with 0 * inf = 0 and a price on an infinite side = -inf."""
    pos, neg = np.maximum(mult, 0.0), np.minimum(mult, 0.0)
    total = 0.0
    for side, m in ((lower, pos), (upper, neg)):
        used = m != 0.0
        if np.any(~np.isfinite(side[used])):
            return -math.inf
        total += float(np.dot(side[used], m[used]))
    return total


def dual_objective(model: LinearModel, row_duals: np.ndarray, col_duals: np.ndarray) -> float:
    """The dual objective of (y, z) in the conventions of :class:`LPResult` (plus the constant)."""
    return (
        _side_sum(model.row_lower, model.row_upper, np.asarray(row_duals, dtype=float))
        + _side_sum(model.lb, model.ub, np.asarray(col_duals, dtype=float))
        + model.objective_constant
    )


def farkas_value(model: LinearModel, rows: np.ndarray, cols: np.ndarray | None = None) -> float:
    """The certificate's value ``sum L y+ + U y- + l z+ + u z-`` (> 0 proves infeasibility); with
    ``cols`` None the column part is ``-A^T y``."""
    rows = np.asarray(rows, dtype=float)
    z = -(model.matrix.T @ rows) if cols is None else np.asarray(cols, dtype=float)
    return _side_sum(model.row_lower, model.row_upper, rows) + _side_sum(model.lb, model.ub, z)


#: adapter methods that may run native solver code: each runs inside ``solver_output()``
NATIVE_METHODS = ("probe", "solve", "solve_lp", "solve_benders", "write_mps", "licence_size_limited")


def _with_solver_output(method: Any) -> Any:
    @wraps(method)
    def run(*args: Any, **kwargs: Any) -> Any:
        with solver_output():
            return method(*args, **kwargs)

    run.__uavbench_solver_output__ = True  # type: ignore[attr-defined]
    return run


class SolverAdapter(ABC):
    """One solver. Subclasses set ``name``, ``package`` and ``capabilities``; their
    :data:`NATIVE_METHODS` are wrapped in ``solver_output()`` when the class is defined."""

    name: str = ""
    package: str = ""  # distribution whose version is reported
    description: str = ""
    capabilities: frozenset[Capability] = frozenset()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in NATIVE_METHODS:
            method = cls.__dict__.get(name)
            if callable(method) and not getattr(method, "__uavbench_solver_output__", False):
                setattr(cls, name, _with_solver_output(method))

    def probe(self) -> Availability:
        """Is the solver importable (and licensed)? Never raises."""
        try:
            self._import()
        except Exception as exc:  # any import failure means "not available", with its reason
            return Availability(False, None, f"{type(exc).__name__}: {exc}".splitlines()[0])
        return Availability(True, self.version())

    def version(self) -> str | None:
        try:
            return importlib.metadata.version(self.package)
        except importlib.metadata.PackageNotFoundError:
            return None

    def can_solve(self, model: LinearModel, lazy: bool = False) -> str | None:
        """Why this adapter cannot take the model, or None if it can."""
        caps = self.capabilities
        if model.is_integer.any() and Capability.MIP not in caps:
            return f"{self.name} solves no integer programs"
        if lazy and Capability.LAZY_CONSTRAINTS not in caps:
            return f"{self.name} has no working lazy-constraint callback"
        if Capability.CONTINUOUS not in caps:
            free = ~model.is_integer & ~model.implied_integer
            if free.any():
                return (
                    f"{self.name} takes only integer variables; '{model.var_names[int(np.argmax(free))]}' is continuous"
                )
        if Capability.FRACTIONAL_ROWS not in caps:
            data = model.matrix.data
            bounds = np.concatenate([model.row_lower, model.row_upper, model.lb, model.ub])
            bounds = bounds[np.isfinite(bounds)]
            if np.any(data != np.round(data)) or np.any(bounds != np.round(bounds)):
                return f"{self.name} takes only integer row coefficients and bounds"
        return None

    @abstractmethod
    def _import(self) -> object:
        """Import the solver's module (raises if missing)."""

    @abstractmethod
    def solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None = None) -> SolverResult:
        """Solve the model; with a separator, reject incumbents by its lazy rows."""

    def solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        """Solve a continuous model and return duals, or a Farkas certificate if it is infeasible
        (conventions in :class:`LPResult`). Adapters with :attr:`Capability.LP_DUALS` override it."""
        return LPResult(Status.NOT_APPLICABLE, message=f"{self.name} gives no LP duals through this suite")

    def solve_benders(self, problem: object, options: SolveOptions) -> SolverResult:
        """Solve a :class:`~uavbench.formulations.solvers.scip_benders.BendersProblem` with the solver's
        own Benders framework. Adapters with :attr:`Capability.BENDERS_FRAMEWORK` override it."""
        return SolverResult(Status.NOT_APPLICABLE, message=f"{self.name} has no Benders framework of its own")


@contextmanager
def stopwatch() -> Iterator[list[float]]:
    """``with stopwatch() as t: ...`` leaves the elapsed seconds in ``t[0]``."""
    box = [0.0]
    start = time.perf_counter()
    try:
        yield box
    finally:
        box[0] = time.perf_counter() - start


def round_integers(model: LinearModel, x: np.ndarray) -> np.ndarray:
    """Integer variables rounded to the nearest integer (callback values are not exactly 0/1)."""
    out = np.array(x, dtype=float)
    out[model.is_integer] = np.round(out[model.is_integer])
    return out


@contextmanager
def native_stdout_to_stderr() -> Iterator[None]:
    """Send what native solver code writes to file descriptor 1 to stderr instead.

    Some solvers print a banner straight to the C-level stdout (HiGHS does so once per process),
    which would corrupt machine-readable output such as ``--json``.
    """
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdio() -> None:
    """Flush the C library's stdout buffer (native printf output not yet written)."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
