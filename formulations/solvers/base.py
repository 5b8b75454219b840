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
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import wraps
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.helpers import finite_or_none, one_line
from uavbench.formulations.solvers.helpers import round_integers as round_integers  # re-exported
from uavbench.formulations.solvers.helpers import stopwatch as stopwatch  # re-exported
from uavbench.formulations.solvers.native_output import solver_output
from uavbench.status import SOLVER_STATUSES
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
    """One solver. Subclasses set ``name``, ``package`` and ``capabilities`` and write only their
    solver's part, the hooks :meth:`_solve` (and :meth:`_solve_lp`, :meth:`_solve_benders` if they
    claim :attr:`Capability.LP_DUALS` or :attr:`Capability.BENDERS_FRAMEWORK`).

    The public :meth:`solve`, :meth:`solve_lp` and :meth:`solve_benders` are template methods that
    hold the adapter contract once (cvxpy's ``Solver.solve`` style): they check the options and the
    capabilities before the hook runs, turn an exception into one-line ``error``, and enforce the
    result invariants of :meth:`checked_result` and :meth:`checked_lp_result`. Every method in
    :data:`NATIVE_METHODS` runs inside ``solver_output()`` (the base's own, and a subclass's when the
    class is defined). A test stand-in may override :meth:`solve` itself; it then bypasses the contract.
    """

    name: str = ""
    package: str = ""  # distribution whose version is reported
    description: str = ""
    capabilities: frozenset[Capability] = frozenset()
    #: why the solver cannot reject incumbents, appended to the refusal of a separator
    lazy_refusal: str = ""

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
            return Availability(False, None, one_line(exc))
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
            why = f" ({self.lazy_refusal})" if self.lazy_refusal else ""
            return f"{self.name} has no working lazy-constraint callback{why}"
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

    # -- the template methods: the contract, once ------------------------------------------------

    @_with_solver_output
    def solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None = None) -> SolverResult:
        """Solve the model; with a separator, reject incumbents by its lazy rows. Never raises (but
        :class:`SolverUnavailable`); the answer satisfies :meth:`checked_result`."""
        reason = self.can_solve(model, lazy=separator is not None)
        if reason is not None:
            return SolverResult(Status.NOT_APPLICABLE, message=reason)
        bad = self.check_options(options, model.num_vars)
        if bad is not None:
            return SolverResult(Status.ERROR, message=bad)
        try:
            result = self._solve(model, options, separator)
        except SolverUnavailable:
            raise
        except Exception as exc:  # a solver failure is a result, never a traceback
            return self._failure(exc, model)
        return self.checked_result(result, model.num_vars)

    @_with_solver_output
    def solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        """Solve a continuous model and return duals, or a Farkas certificate if it is infeasible
        (conventions in :class:`LPResult`); adapters with :attr:`Capability.LP_DUALS` only."""
        if Capability.LP_DUALS not in self.capabilities:
            return LPResult(Status.NOT_APPLICABLE, message=f"{self.name} gives no LP duals through this suite")
        if model.is_integer.any():
            return LPResult(Status.NOT_APPLICABLE, message=f"{self.name} solves no integer programs (solve_lp)")
        reason = self.check_options(options, model.num_vars)
        if reason is not None:
            return LPResult(Status.ERROR, message=reason)
        try:
            result = self._solve_lp(model, options)
        except SolverUnavailable:
            raise
        except Exception as exc:
            return LPResult(Status.ERROR, message=self._error_text(exc))
        return self.checked_lp_result(result, model)

    @_with_solver_output
    def solve_benders(self, problem: object, options: SolveOptions) -> SolverResult:
        """Solve a :class:`BendersProblem` with the solver's own Benders framework; adapters with
        :attr:`Capability.BENDERS_FRAMEWORK` only. The answer's x is over the master's columns."""
        if Capability.BENDERS_FRAMEWORK not in self.capabilities:
            return SolverResult(Status.NOT_APPLICABLE, message=f"{self.name} has no Benders framework of its own")
        if not isinstance(problem, BendersProblem):
            return SolverResult(Status.ERROR, message=f"{self.name}: solve_benders takes a BendersProblem")
        num_vars = problem.master.num_vars
        reason = self.check_options(options, num_vars)
        if reason is not None:
            return SolverResult(Status.ERROR, message=reason)
        try:
            result = self._solve_benders(problem, options)
        except SolverUnavailable:
            raise
        except Exception as exc:
            return SolverResult(Status.ERROR, message=self._error_text(exc))
        return self.checked_result(result, num_vars)

    # -- the hooks: each adapter's own solver part -----------------------------------------------

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        """Run the solver on a model the adapter takes, with valid options; ``separator`` is None
        unless the adapter claims :attr:`Capability.LAZY_CONSTRAINTS`. May raise."""
        raise NotImplementedError(f"{type(self).__name__} does not implement _solve")

    def _solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        """Solve a continuous model with duals or a Farkas certificate. May raise."""
        raise NotImplementedError(f"{type(self).__name__} does not implement _solve_lp")

    def _solve_benders(self, problem: BendersProblem, options: SolveOptions) -> SolverResult:
        """Solve with the solver's own Benders framework. May raise."""
        raise NotImplementedError(f"{type(self).__name__} does not implement _solve_benders")

    def _error_text(self, exc: BaseException) -> str:
        """The one line an exception in a hook becomes."""
        return f"{self.name}: {one_line(exc)}"

    def _failure(self, exc: BaseException, model: LinearModel) -> SolverResult:
        """The result of an exception in :meth:`_solve` (an adapter may recognise its solver's refusals)."""
        return SolverResult(Status.ERROR, message=self._error_text(exc))

    # -- the contract ----------------------------------------------------------------------------

    def check_options(self, options: SolveOptions, num_vars: int) -> str | None:
        """Why the options are invalid for a model of ``num_vars`` columns, or None."""
        if not isinstance(options.threads, (int, np.integer)) or options.threads < 1:
            return f"{self.name}: threads must be a positive integer, not {options.threads!r}"
        if options.time_limit_s is not None and math.isnan(options.time_limit_s):
            return f"{self.name}: the time limit is NaN"
        for gap in ("mip_rel_gap", "mip_abs_gap"):
            value = getattr(options, gap)
            if not (math.isfinite(value) and value >= 0.0):
                return f"{self.name}: {gap} must be finite and >= 0, not {value!r}"
        if options.mip_start is not None:
            size = np.asarray(options.mip_start, dtype=float).size
            if np.ndim(options.mip_start) != 1 or size != num_vars:
                return f"{self.name}: mip_start has {size} values for {num_vars} variables"
        return None

    def checked_result(self, result: SolverResult, num_vars: int) -> SolverResult:
        """The hook's answer with the invariants every caller relies on enforced:

        * its status is a solver status (:data:`SOLVER_STATUSES`), else ``error``;
        * ``infeasible``, ``unbounded`` and ``not_applicable`` carry no point, objective or bound;
        * a point has one finite value per column, else ``error``;
        * ``optimal`` has a point, else ``error``;
        * a bound or objective that is not finite is None (a solver's "none").
        """
        if not isinstance(result, SolverResult):
            what = type(result).__name__
            return SolverResult(Status.ERROR, message=f"{self.name}: returned {what}, not a SolverResult")
        broken = _broken_status(result.status)
        if broken is not None:
            return _as_error(result, f"{self.name}: {broken}")
        result.status = Status(result.status)
        result.bound = finite_or_none(result.bound)
        result.objective = finite_or_none(result.objective)
        if result.status in (Status.INFEASIBLE, Status.UNBOUNDED, Status.NOT_APPLICABLE):
            result.x, result.objective, result.bound = None, None, None
        if result.x is not None:
            why = _vector_trouble(result.x, num_vars, "the solution")
            if why is not None:
                return _as_error(result, f"{self.name}: {why}")
            result.x = np.asarray(result.x, dtype=float)
        if result.status == Status.OPTIMAL and result.x is None:
            return _as_error(result, f"{self.name}: the solver reported optimal without a solution")
        return result

    def checked_lp_result(self, result: LPResult, model: LinearModel) -> LPResult:
        """The LP hook's answer with its invariants enforced: a solver status; ``optimal`` with a
        point, row duals and column duals of the model's sizes; ``infeasible`` with Farkas rows (and
        columns, if any) of those sizes and no point; anything wrong is ``error``."""
        if not isinstance(result, LPResult):
            return LPResult(Status.ERROR, message=f"{self.name}: returned {type(result).__name__}, not an LPResult")
        broken = _broken_status(result.status)
        if broken is not None:
            return LPResult(Status.ERROR, message=f"{self.name}: {broken}", solve_time_s=result.solve_time_s)
        result.status = Status(result.status)
        n, m = model.num_vars, model.num_rows
        wanted: list[tuple[str, int]] = []
        if result.status == Status.OPTIMAL:
            wanted = [("x", n), ("row_duals", m), ("col_duals", n)]
        elif result.status == Status.INFEASIBLE:
            result.x, result.objective = None, None
            wanted = [("farkas_rows", m)] + ([("farkas_cols", n)] if result.farkas_cols is not None else [])
        for attr, size in wanted:
            value = getattr(result, attr)
            why = f"{attr} is missing" if value is None else _vector_trouble(value, size, attr)
            if why is not None:
                message = f"{self.name}: {result.status.value} LP answer: {why}"
                return LPResult(
                    Status.ERROR, message=message, solve_time_s=result.solve_time_s, build_time_s=result.build_time_s
                )
        return result


def _broken_status(status: object) -> str | None:
    """Why ``status`` is not a solver status, or None if it is one."""
    try:
        value = Status(status)
    except ValueError:
        return f"unknown status {status!r}"
    if value not in SOLVER_STATUSES:
        return f"{value.value!r} is not a solver status"
    return None


def _vector_trouble(values: object, size: int, what: str) -> str | None:
    """Why ``values`` is not ``size`` finite numbers, or None."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return f"{what} is not numeric"
    if arr.shape != (size,):
        return f"{what} has shape {arr.shape}, the model has {size}"
    if not np.all(np.isfinite(arr)):
        return f"{what} has values that are not finite"
    return None


def _as_error(result: SolverResult, why: str) -> SolverResult:
    """``result`` turned into an error that names what broke the contract (and the solver's words)."""
    message = f"{why} ({result.message})" if result.message else why
    return SolverResult(
        Status.ERROR,
        nodes=result.nodes,
        solve_time_s=result.solve_time_s,
        build_time_s=result.build_time_s,
        message=message,
        lazy_rows_added=result.lazy_rows_added,
        extra=result.extra,
    )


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
