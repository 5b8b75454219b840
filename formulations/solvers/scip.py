"""SCIP through PySCIPOpt: variables and rows are passed one by one (no modelling layer above it).

Lazy constraints use a constraint handler of our own, which is how SCIP rejects candidate solutions:
``conscheck`` judges every candidate (LP, pseudo and heuristic solutions, sub-MIP solutions copied
back, the user's start) and only *records* the rows of a rejected one (adding constraints is not
allowed in every stage a check runs in); ``consenfolp``/``consenfops`` judge the node's point and,
like ``conssepalp``, hand the recorded rows to SCIP as global linear constraints; ``conslock`` locks
every variable both ways so that presolve makes no dual reduction a later row could invalidate. The
handler runs after all model constraints (priority below the linear handler's -1e6), so the separator
sees integral points that satisfy every model row; a point another handler already declared
infeasible (``solinfeasible``) is not shown to it.

Quirks kept here (see also /work/shared/notes/solver-facts.md):

* A Python exception inside a PySCIPOpt callback does not reach ``optimize()``; the handler catches it,
  records it and interrupts the solve, and the result becomes ``Status.ERROR``.
* Adding rows to a solved model needs ``freeTransform()``; every solve here builds a fresh model.
* SCIP's ordinary solve is single-threaded whatever ``parallel/maxnthreads`` says, so the adapter does
  not claim :attr:`Capability.THREADS`; it always runs one thread.
* ``limits/gap`` stopping is reported by SCIP as status ``gaplimit``; it is the requested optimum.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavbench.formulations.model import Cut, LinearModel, Separator
from uavbench.formulations.solvers.base import (
    BendersProblem,
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    stopwatch,
)
from uavbench.formulations.solvers.helpers import one_line
from uavbench.formulations.solvers.lazy_rows import LazyRowBook
from uavbench.formulations.solvers.lazy_rows import cut_key as cut_key  # re-exported (moved to lazy_rows)
from uavbench.formulations.solvers.lazy_rows import cut_violation as cut_violation  # re-exported
from uavbench.formulations.solvers.lazy_rows import validate_cut as validate_cut  # re-exported

#: constraint-handler priorities: after every model constraint (linear is -1e6), before SCIP's
#: solution-counting handler (-9999999)
_HANDLER_PRIORITY = -9_999_000


def _make_handler_class(pyscipopt: Any) -> type:
    """The constraint handler class (built lazily so that importing this module needs no SCIP)."""
    scip_result = pyscipopt.SCIP_RESULT

    class LazyHandler(pyscipopt.Conshdlr):
        def setup(self, book: LazyRowBook, variables: list[Any], adapter: ScipAdapter) -> None:
            self.book = book
            self.variables = variables
            self.adapter = adapter
            self.rows_added = 0

        def _values(self, solution: Any) -> np.ndarray:
            get = self.model.getSolVal
            return np.fromiter((get(solution, v) for v in self.variables), dtype=float, count=len(self.variables))

        def _fail(self) -> None:
            try:
                self.model.interruptSolve()
            except Exception:  # noqa: BLE001 - interrupting is best effort; the error is already stored
                pass

        def _flush(self) -> bool:
            """Give SCIP the pending rows as global linear constraints; True if any was added."""
            cuts = self.book.take_pending()
            for cut in cuts:
                self.adapter.add_row(self.model, self.variables, cut, name=f"lazy_{self.rows_added}")
                self.rows_added += 1
            return bool(cuts)

        def _separate(self) -> dict[str, object]:
            # rows found at checks of heuristic solutions wait here until SCIP lets us add them
            if self.book is None or self.book.error is not None or not self.book.pending:
                return {"result": scip_result.DIDNOTRUN}
            try:
                return {"result": scip_result.CONSADDED if self._flush() else scip_result.DIDNOTFIND}
            except Exception as exc:
                self.book.error = f"could not add a lazy row: {one_line(exc)}"
                self._fail()
                return {"result": scip_result.DIDNOTRUN}

        def conssepalp(self, constraints, nusefulconss):
            return self._separate()

        def conssepasol(self, constraints, nusefulconss, solution):
            return self._separate()

        def _enforce(self, solution: Any, infeasible: bool) -> dict[str, object]:
            book = self.book
            if infeasible and book.error is None:
                # another handler already rejected this point (it may violate model rows, which the
                # separator may assume); SCIP branches on it, and we judge the points that follow
                try:
                    return {"result": scip_result.CONSADDED if self._flush() else scip_result.FEASIBLE}
                except Exception as exc:
                    book.error = f"could not add a lazy row: {one_line(exc)}"
            if book.error is None:
                try:
                    accepted = book.judge(self._values(solution))
                except Exception as exc:  # reading the solution failed
                    book.error = f"lazy-constraint handler failed: {one_line(exc)}"
                    accepted = False
            else:
                accepted = False
            if book.error is not None:
                self._fail()
                return {"result": scip_result.CUTOFF}
            try:
                if self._flush():
                    return {"result": scip_result.CONSADDED}
            except Exception as exc:
                book.error = f"could not add a lazy row: {one_line(exc)}"
                self._fail()
                return {"result": scip_result.CUTOFF}
            if not accepted:  # cannot happen (rejection always leaves a pending row); be safe
                return {"result": scip_result.CUTOFF if book.error else scip_result.INFEASIBLE}
            return {"result": scip_result.FEASIBLE}

        def conscheck(self, constraints, solution, checkintegrality, checklprows, printreason, completely):
            book = self.book
            if book.error is None:
                try:
                    accepted = book.judge(self._values(solution))
                except Exception as exc:
                    book.error = f"lazy-constraint handler failed: {one_line(exc)}"
                    accepted = False
            else:
                accepted = False
            if book.error is not None:
                self._fail()
            return {"result": scip_result.FEASIBLE if accepted else scip_result.INFEASIBLE}

        def consenfolp(self, constraints, nusefulconss, solinfeasible):
            return self._enforce(None, bool(solinfeasible))

        def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):
            return self._enforce(None, bool(solinfeasible))

        def consenforelax(self, solution, constraints, nusefulconss, solinfeasible):
            return self._enforce(solution, bool(solinfeasible))

        def conslock(self, constraint, locktype, nlockspos, nlocksneg):
            # any variable may appear in a future row, with either sign
            both = nlockspos + nlocksneg
            for var in self.variables:
                self.model.addVarLocksType(var, locktype, both, both)

    return LazyHandler


class ScipAdapter(SolverAdapter):
    name = "scip"
    package = "pyscipopt"
    description = "SCIP MIP (PySCIPOpt, direct build; lazy rows by a constraint handler)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.LAZY_CONSTRAINTS,
            Capability.MIP_START,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
            Capability.BENDERS_FRAMEWORK,
        }
    )

    _handler_class: type | None = None

    # -- SCIP's own Benders framework (the code lives in scip_benders.py) --------------------------

    def _solve_benders(self, problem: BendersProblem, options: SolveOptions) -> SolverResult:
        """Solve a BendersProblem with SCIP's default Benders plugin (``initBendersDefault``)."""
        from uavbench.formulations.solvers.scip_benders import solve_benders_default

        return solve_benders_default(self, problem, options)

    def _import(self) -> Any:
        import pyscipopt

        return pyscipopt

    # -- model translation -------------------------------------------------------------------------

    @staticmethod
    def add_row(scip: Any, variables: list[Any], cut: Cut, name: str = "") -> Any:
        """Add one row ``lower <= sum coefs x[index] <= upper`` as a global linear constraint."""
        from pyscipopt import scip as core  # Term lives in the compiled module only

        terms: dict[Any, float] = {}
        for i, c in zip(cut.index, cut.coefs, strict=True):
            if c != 0.0:
                key = core.Term(variables[int(i)])
                terms[key] = terms.get(key, 0.0) + float(c)
        expr = core.Expr(terms)
        lhs = None if math.isinf(cut.lower) else float(cut.lower)
        rhs = None if math.isinf(cut.upper) else float(cut.upper)
        return scip.addCons(core.ExprCons(expr, lhs=lhs, rhs=rhs), name=name)

    def _build(self, model: LinearModel, options: SolveOptions) -> tuple[Any, list[Any], str | None]:
        """A SCIP model of the LinearModel; the third item names a trivially infeasible empty row."""
        ps = self._import()
        scip = ps.Model(model.name or "uavbench")
        scip.hideOutput(not options.verbose)
        scip.setParam("display/verblevel", 4 if options.verbose else 0)
        scip.setParam("limits/gap", float(options.mip_rel_gap))
        scip.setParam("limits/absgap", float(options.mip_abs_gap))
        if options.time_limit_s is not None:
            scip.setParam("limits/time", max(float(options.time_limit_s), 0.0))
        scip.setParam("parallel/maxnthreads", 1)
        variables = []
        for j in range(model.num_vars):
            lb, ub = float(model.lb[j]), float(model.ub[j])
            variables.append(
                scip.addVar(
                    name=model.var_names[j],
                    vtype="I" if model.is_integer[j] else "C",
                    lb=None if math.isinf(lb) and lb < 0 else lb,
                    ub=None if math.isinf(ub) and ub > 0 else ub,
                    obj=float(model.objective[j]),
                )
            )
        if model.objective_constant:
            scip.addObjoffset(float(model.objective_constant))
        csr = model.matrix.tocsr()
        indptr, indices, data = csr.indptr, csr.indices, csr.data
        empty_infeasible = None
        for r in range(model.num_rows):
            start, end = indptr[r], indptr[r + 1]
            lo, up = float(model.row_lower[r]), float(model.row_upper[r])
            nz = [(int(indices[k]), float(data[k])) for k in range(start, end) if data[k] != 0.0]
            if not nz:
                if lo > 1e-9 or up < -1e-9:
                    empty_infeasible = model.row_names[r]
                continue
            cut = Cut(tuple(i for i, _ in nz), tuple(c for _, c in nz), lo, up)
            self.add_row(scip, variables, cut, name=model.row_names[r])
        return scip, variables, empty_infeasible

    def _add_start(self, scip: Any, variables: list[Any], start: np.ndarray) -> bool:
        start = np.asarray(start, dtype=float).ravel()
        if start.shape[0] != len(variables):
            raise ValueError(f"mip_start has {start.shape[0]} values for {len(variables)} variables")
        partial = bool(np.isnan(start).any())
        sol = scip.createPartialSol() if partial else scip.createSol()
        for var, val in zip(variables, start, strict=True):
            if not math.isnan(val):
                scip.setSolVal(sol, var, float(val))
        return bool(scip.addSol(sol, free=True))

    # -- solve -------------------------------------------------------------------------------------

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        ps = self._import()
        with stopwatch() as build:
            scip, variables, empty_infeasible = self._build(model, options)
            handler = None
            book = None
            if separator is not None:
                if ScipAdapter._handler_class is None:
                    ScipAdapter._handler_class = _make_handler_class(ps)
                book = LazyRowBook(model, separator)
                handler = ScipAdapter._handler_class()
                handler.setup(book, variables, self)
                scip.includeConshdlr(
                    handler,
                    "uavbench_lazy",
                    "rejects incumbents by the separator's rows",
                    sepapriority=0,
                    enfopriority=_HANDLER_PRIORITY,
                    chckpriority=_HANDLER_PRIORITY,
                    sepafreq=1,
                    propfreq=-1,
                    eagerfreq=-1,
                    maxprerounds=0,
                    needscons=True,
                )
                # added after all model rows (SCIP may otherwise check it before some of them)
                cons = scip.createCons(
                    handler,
                    "uavbench_lazy",
                    initial=False,
                    separate=True,
                    enforce=True,
                    check=True,
                    propagate=False,
                    local=False,
                    modifiable=False,
                    dynamic=False,
                    removable=False,
                )
                scip.addPyCons(cons)
            start_note = ""
            if options.mip_start is not None:
                stored = self._add_start(scip, variables, options.mip_start)
                start_note = "" if stored else "; mip start rejected"
        if empty_infeasible is not None:
            return SolverResult(
                Status.INFEASIBLE,
                build_time_s=build[0],
                message=f"row {empty_infeasible!r} has no terms and excludes 0",
            )
        with stopwatch() as run:
            try:
                scip.optimize()
                crash = None
            except Exception as exc:
                crash = one_line(exc)
        try:
            return self._result(model, scip, variables, book, handler, crash, run[0], build[0], start_note)
        finally:
            # free SCIP now, while the handler is alive (PySCIPOpt >= 6 breaks the model <-> plugin
            # cycle there); otherwise the garbage collector decides when
            free = getattr(scip, "free", None)
            if free is not None:
                try:
                    free()
                except Exception:  # noqa: BLE001 - cleanup must not turn a result into a failure
                    pass

    def _result(
        self,
        model: LinearModel,
        scip: Any,
        variables: list[Any],
        book: LazyRowBook | None,
        handler: Any,
        crash: str | None,
        solve_s: float,
        build_s: float,
        note: str,
    ) -> SolverResult:
        rows_added = int(getattr(handler, "rows_added", 0)) if handler is not None else 0
        extra: dict[str, object] = {"threads_used": 1}
        if book is not None:
            extra.update(separator_calls=book.calls, incumbents_rejected=book.rejected)
        if book is not None and book.error is not None:
            return SolverResult(
                Status.ERROR,
                solve_time_s=solve_s,
                build_time_s=build_s,
                message=book.error,
                lazy_rows_added=rows_added,
                extra=extra,
            )
        if crash is not None:
            return SolverResult(
                Status.ERROR,
                solve_time_s=solve_s,
                build_time_s=build_s,
                message=f"scip: {crash}",
                lazy_rows_added=rows_added,
                extra=extra,
            )
        scip_status = str(scip.getStatus())
        x: np.ndarray | None = None
        objective: float | None = None
        if scip.getNSols() > 0:
            sol = scip.getBestSol()
            x = np.array([scip.getSolVal(sol, v) for v in variables], dtype=float)
            objective = float(scip.getSolObjVal(sol))
        dual = float(scip.getDualbound())
        # SCIP's infinity is 1e20, not inf
        bound = dual if math.isfinite(dual) and not scip.isInfinity(abs(dual)) else None
        status_map = {
            "optimal": Status.OPTIMAL,
            "gaplimit": Status.OPTIMAL,
            "infeasible": Status.INFEASIBLE,
            "unbounded": Status.UNBOUNDED,
            "timelimit": Status.TIME_LIMIT,
        }
        status = status_map.get(scip_status, Status.ERROR)
        message = scip_status
        if scip_status == "inforunbd":
            # SCIP's presolve proved "infeasible or unbounded"; with a point in hand it is unbounded
            status = Status.UNBOUNDED if x is not None else Status.INFEASIBLE
            message = "inforunbd (infeasible or unbounded)"
        # the base drops the point of an infeasible or unbounded answer (an unbounded model's stored
        # point is only a witness of feasibility far along a ray) and errs on optimal without a point
        if status == Status.ERROR:
            message = f"scip stopped with status {scip_status}"
        if book is not None and x is not None and status in (Status.OPTIMAL, Status.TIME_LIMIT):
            # every stored solution passed the handler; re-check the one we return all the same
            if not book.judge(x):
                status = Status.ERROR
                message = book.error or "the final solution violates a lazy row (solver accepted it unchecked)"
            book.pending.clear()
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=int(scip.getNTotalNodes()),
            solve_time_s=solve_s,
            build_time_s=build_s,
            message=message + note,
            lazy_rows_added=rows_added,
            extra=extra,
        )
