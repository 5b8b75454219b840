"""SCIP through OR-Tools MathOpt (solver type GSCIP): the model goes in as one ModelProto built from the
CSR matrix, and lazy rows come from a callback on the MIP_SOLUTION event.

MathOpt's GSCIP callback is a SCIP constraint handler (priority -9999998, after every model row) that
calls us on every candidate SCIP checks (LP, heuristic and sub-MIP solutions alike) and adds what we
return with ``add_lazy_constraint`` as global rows; it locks every variable both ways.

Quirks kept here (see also /work/shared/notes/solver-facts.md):

* Errors from ``mathopt.solve`` surface as ``AttributeError: 'StatusNotOk' ... canonical_code``; the
  real message is in ``exc.__context__``. :func:`_error_message` digs it out.
* A lazy constraint returned at a *check* is the only way to reject that candidate: a callback that
  returns nothing accepts it. So a rejected point must always come with at least one row.
* MathOpt's GSCIP handler does not run the callback on pseudo solutions (nodes without an LP); the
  returned solution is therefore re-checked against the separator, and a violation is an ERROR.
* ``threads`` is accepted and passed on (as SCIP's ``parallel/maxnthreads``) but SCIP's solve stays
  single-threaded, so the adapter does not claim :attr:`Capability.THREADS`.
* GAP_LIMIT is reported by MathOpt as OPTIMAL; that is the requested optimum.
"""

from __future__ import annotations

import datetime
import math
import time
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    stopwatch,
)
from uavbench.formulations.solvers.helpers import one_line
from uavbench.formulations.solvers.lazy_rows import LazyRowBook


def _error_message(exc: BaseException) -> str:
    """The most informative one-line message of a MathOpt failure (StatusNotOk hides in __context__)."""
    seen: list[BaseException] = []
    cur: BaseException | None = exc
    while cur is not None and len(seen) < 5:
        seen.append(cur)
        cur = cur.__cause__ or cur.__context__
    for e in reversed(seen):  # the innermost (StatusNotOk) carries the solver's words
        if "canonical_code" not in str(e):
            return one_line(e)
    return one_line(exc)


def _to_proto(model: LinearModel) -> Any:
    from ortools.math_opt import model_pb2

    proto = model_pb2.ModelProto(name=model.name or "uavbench")
    n, m = model.num_vars, model.num_rows
    var = proto.variables
    var.ids.extend(range(n))
    var.lower_bounds.extend(model.lb.astype(float).tolist())
    var.upper_bounds.extend(model.ub.astype(float).tolist())
    var.integers.extend(bool(b) for b in model.is_integer)
    obj = proto.objective
    obj.maximize = False
    obj.offset = float(model.objective_constant)
    nz = np.flatnonzero(model.objective)
    obj.linear_coefficients.ids.extend(nz.tolist())
    obj.linear_coefficients.values.extend(model.objective[nz].astype(float).tolist())
    cons = proto.linear_constraints
    cons.ids.extend(range(m))
    cons.lower_bounds.extend(model.row_lower.astype(float).tolist())
    cons.upper_bounds.extend(model.row_upper.astype(float).tolist())
    csr = model.matrix.tocsr(copy=True)
    csr.sum_duplicates()
    csr.eliminate_zeros()
    csr.sort_indices()
    rows = np.repeat(np.arange(m), np.diff(csr.indptr))
    mat = proto.linear_constraint_matrix
    mat.row_ids.extend(rows.tolist())
    mat.column_ids.extend(csr.indices.tolist())
    mat.coefficients.extend(csr.data.astype(float).tolist())
    return proto


class MathOptScipAdapter(SolverAdapter):
    name = "mathopt-scip"
    package = "ortools"
    description = "SCIP through OR-Tools MathOpt (GSCIP; lazy rows by a MIP_SOLUTION callback)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.LAZY_CONSTRAINTS,
            Capability.MIP_START,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )

    def _import(self) -> Any:
        from ortools.math_opt.python import mathopt

        return mathopt

    def _error_text(self, exc: BaseException) -> str:
        return f"mathopt: {_error_message(exc)}"

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        mo = self._import()
        with stopwatch() as build:
            mod = mo.Model.from_model_proto(_to_proto(model))
            variables = [mod.get_variable(j) for j in range(model.num_vars)]
            params = mo.SolveParameters(
                enable_output=bool(options.verbose),
                threads=max(1, int(options.threads)),
                relative_gap_tolerance=float(options.mip_rel_gap),
                absolute_gap_tolerance=float(options.mip_abs_gap),
            )
            if options.time_limit_s is not None:
                params.time_limit = datetime.timedelta(seconds=max(float(options.time_limit_s), 0.0))
            model_params = None
            if options.mip_start is not None:
                start = np.asarray(options.mip_start, dtype=float).ravel()
                hint = {v: float(val) for v, val in zip(variables, start, strict=True) if not math.isnan(val)}
                model_params = mo.ModelSolveParameters(solution_hints=[mo.SolutionHint(variable_values=hint)])
            book = None
            kwargs: dict[str, Any] = {}
            if separator is not None:
                book = LazyRowBook(model, separator)
                kwargs["callback_reg"] = mo.CallbackRegistration(
                    events={mo.Event.MIP_SOLUTION},
                    add_lazy_constraints=True,
                )
                kwargs["cb"] = self._callback(mo, book, variables, model.num_vars)
        wall_start = time.perf_counter()
        crash = None
        result = None
        try:
            result = mo.solve(
                mod,
                mo.SolverType.GSCIP,
                params=params,
                model_params=model_params,
                **kwargs,
            )
        except Exception as exc:
            crash = _error_message(exc)
        wall = time.perf_counter() - wall_start
        solve_s = wall
        if result is not None:
            solve_s = min(wall, result.solve_time().total_seconds())
        # MathOpt builds SCIP's own model inside solve(): that share counts as translation
        build_s = build[0] + (wall - solve_s)
        extra: dict[str, object] = {"threads_used": 1}
        lazy_rows = 0
        if book is not None:
            extra.update(separator_calls=book.calls, incumbents_rejected=book.rejected)
            lazy_rows = book.rows_given
        if book is not None and book.error is not None:
            return SolverResult(
                Status.ERROR,
                solve_time_s=solve_s,
                build_time_s=build_s,
                message=book.error,
                lazy_rows_added=lazy_rows,
                extra=extra,
            )
        if crash is not None or result is None:
            return SolverResult(
                Status.ERROR,
                solve_time_s=solve_s,
                build_time_s=build_s,
                message=f"mathopt: {crash}",
                lazy_rows_added=lazy_rows,
                extra=extra,
            )
        return self._translate(mo, model, result, variables, book, solve_s, build_s, lazy_rows, extra)

    @staticmethod
    def _callback(mo: Any, book: LazyRowBook, variables: list[Any], n: int) -> Any:
        def callback(data: Any) -> Any:
            res = mo.CallbackResult()
            try:
                if data.event != mo.Event.MIP_SOLUTION or data.solution is None:
                    return res
                x = np.zeros(n)
                for var, val in data.solution.items():
                    x[var.id] = val
                book.judge(x)  # rows it violates become pending; a fractional point adds none
                if book.error is not None:
                    res.terminate = True
                    return res
                cuts = book.take_pending()
                for cut in cuts:
                    terms: dict[Any, float] = {}
                    for i, c in zip(cut.index, cut.coefs, strict=True):
                        if c != 0.0:
                            v = variables[int(i)]
                            terms[v] = terms.get(v, 0.0) + float(c)
                    res.generated_constraints.append(
                        mo.GeneratedConstraint(
                            terms=terms, lower_bound=float(cut.lower), upper_bound=float(cut.upper), is_lazy=True
                        )
                    )
            except Exception as exc:  # an exception must not cross into SCIP
                book.error = book.error or f"lazy callback failed: {one_line(exc)}"
                res = mo.CallbackResult(terminate=True)
            return res

        return callback

    def _translate(
        self,
        mo: Any,
        model: LinearModel,
        result: Any,
        variables: list[Any],
        book: LazyRowBook | None,
        solve_s: float,
        build_s: float,
        lazy_rows: int,
        extra: dict[str, object],
    ) -> SolverResult:
        tr = mo.TerminationReason
        term = result.termination
        reason = term.reason
        has_x = bool(result.has_primal_feasible_solution())
        x: np.ndarray | None = None
        objective: float | None = None
        if has_x:
            values = result.variable_values()
            x = np.array([values[v] for v in variables], dtype=float) + 0.0  # no -0.0
            objective = float(result.objective_value())
        bound = term.objective_bounds.dual_bound
        bound = float(bound) if bound is not None and math.isfinite(bound) else None
        detail = (term.detail or "").replace("underlying gSCIP status: ", "gscip ")
        message = f"{reason.name.lower()}" + (f" ({term.limit.name.lower()})" if term.limit else "")
        if detail:
            message += f": {detail}"
        if reason == tr.OPTIMAL:
            status = Status.OPTIMAL  # the base errs on optimal without a point
        elif reason == tr.INFEASIBLE:
            status = Status.INFEASIBLE
        elif reason == tr.UNBOUNDED:
            status = Status.UNBOUNDED
        elif reason == tr.INFEASIBLE_OR_UNBOUNDED:
            status = Status.UNBOUNDED if has_x else Status.INFEASIBLE
        elif reason in (tr.FEASIBLE, tr.NO_SOLUTION_FOUND) and term.limit == mo.Limit.TIME:
            status = Status.TIME_LIMIT
        else:
            status = Status.ERROR
        if book is not None and x is not None and status in (Status.OPTIMAL, Status.TIME_LIMIT):
            # MathOpt never calls back on pseudo solutions: re-check the answer we return
            if not book.judge(x):
                status = Status.ERROR
                message = book.error or "the final solution violates a lazy row (accepted unchecked)"
            book.pending.clear()
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=int(result.solve_stats.node_count),
            solve_time_s=solve_s,
            build_time_s=build_s,
            message=message,
            lazy_rows_added=lazy_rows,
            extra=extra,
        )
