"""SCIP through PySCIPOpt: variables and rows are passed one by one (no modelling layer above it).

Lazy constraints use a constraint handler of our own, which is how SCIP rejects candidate solutions:
``conscheck`` judges every candidate (LP, pseudo and heuristic solutions, sub-MIP solutions copied
back, the user's start), ``consenfolp``/``consenfops`` add the separator's rows as global linear
constraints, and ``conslock`` locks every variable both ways so that presolve makes no dual reduction
a later row could invalidate. The handler runs after all model constraints (priority below the linear
handler's -1e6), so the separator only sees integral points that satisfy every model row.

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
from collections.abc import Sequence

import numpy as np

from uavbench.formulations.model import Cut, LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    round_integers,
    stopwatch,
)

#: constraint-handler priorities: after every model constraint (linear is -1e6), before SCIP's
#: solution-counting handler (-9999999)
_HANDLER_PRIORITY = -9_999_000
#: a candidate whose integer variables are further than this from integral is not shown to the separator
_INTEGRALITY_TOL = 1e-5
#: a separator row counts as violated when it is violated by more than this, relative to max(1, |side|)
_VIOLATION_TOL = 1e-6
#: how often one row may be re-added while SCIP keeps presenting points that violate it
_MAX_REPEATS = 20


def _one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".strip()
    return text.splitlines()[0] if text else type(exc).__name__


def cut_key(cut: Cut) -> tuple[object, ...]:
    """A hashable identity of a row (so a re-returned row is recognised)."""
    return (tuple(int(i) for i in cut.index), tuple(float(c) for c in cut.coefs), float(cut.lower), float(cut.upper))


def cut_violation(cut: Cut, x: np.ndarray) -> float:
    """Violation of a row at x, relative to max(1, |violated side|)."""
    act = cut.activity(x)
    if act < cut.lower:
        return (cut.lower - act) / max(1.0, abs(cut.lower))
    if act > cut.upper:
        return (act - cut.upper) / max(1.0, abs(cut.upper))
    return 0.0


def validate_cut(cut: object, num_vars: int) -> Cut:
    if not isinstance(cut, Cut):
        raise TypeError(f"separator returned {type(cut).__name__}, not a Cut")
    if len(cut.index) != len(cut.coefs):
        raise ValueError("separator returned a Cut whose index and coefs differ in length")
    if any(not 0 <= int(i) < num_vars for i in cut.index):
        raise ValueError("separator returned a Cut with a variable index out of range")
    if math.isnan(cut.lower) or math.isnan(cut.upper) or cut.lower > cut.upper:
        raise ValueError(f"separator returned a Cut with bounds [{cut.lower}, {cut.upper}]")
    return cut


class LazyRowBook:
    """Solver-independent bookkeeping of the lazy path: which rows were given to the solver, which
    ones the solver still has to receive, how often each came back, and the first error."""

    def __init__(self, model: LinearModel, separator: Separator) -> None:
        self.model = model
        self.separator = separator
        self.added: dict[tuple[object, ...], Cut] = {}
        self.pending: dict[tuple[object, ...], Cut] = {}
        self.repeats: dict[tuple[object, ...], int] = {}
        self.calls = 0
        self.rejected = 0
        self.error: str | None = None

    def judge(self, x: np.ndarray) -> bool:
        """True if the candidate is accepted. Rows it violates become pending. Raises nothing: an
        exception (in the separator or here) is stored in ``self.error`` and rejects the point."""
        if self.error is not None:
            return False
        try:
            model = self.model
            xr = round_integers(model, x)
            ints = model.is_integer
            if ints.any() and float(np.max(np.abs(x[ints] - xr[ints]))) > _INTEGRALITY_TOL:
                return False  # fractional: not an incumbent, the integrality handler rejects it too
            for cut in self.pending.values():
                if cut_violation(cut, xr) > _VIOLATION_TOL:
                    self.rejected += 1
                    return False
            self.calls += 1
            cuts: Sequence[Cut] = self.separator(xr)
            violated = False
            for raw in cuts or ():
                cut = validate_cut(raw, model.num_vars)
                key = cut_key(cut)
                rounded_bad = cut_violation(cut, xr) > _VIOLATION_TOL
                if key in self.added:
                    # already a solver row: the point satisfies it up to the solver's tolerance unless
                    # the raw values violate it too
                    if rounded_bad and cut_violation(cut, x) > _VIOLATION_TOL:
                        violated = True
                        self.repeats[key] = self.repeats.get(key, 0) + 1
                        if self.repeats[key] > _MAX_REPEATS:
                            raise RuntimeError(
                                f"a lazy row was violated again after being added {_MAX_REPEATS} times"
                            )
                        self.pending[key] = cut
                    continue
                self.pending.setdefault(key, cut)
                violated = violated or rounded_bad
            if violated:
                self.rejected += 1
            return not violated
        except Exception as exc:  # the separator is user code: any failure ends the solve as ERROR
            self.error = f"separator failed: {_one_line(exc)}"
            return False

    def take_pending(self) -> list[Cut]:
        cuts = list(self.pending.values())
        self.added.update(self.pending)
        self.pending.clear()
        return cuts


def _make_handler_class(pyscipopt: object) -> type:
    """The constraint handler class (built lazily so that importing this module needs no SCIP)."""
    scip_result = pyscipopt.SCIP_RESULT  # type: ignore[attr-defined]

    class LazyHandler(pyscipopt.Conshdlr):  # type: ignore[attr-defined, misc, name-defined]
        def setup(self, book: LazyRowBook, variables: list[object], adapter: ScipAdapter) -> None:
            self.book = book
            self.variables = variables
            self.adapter = adapter
            self.rows_added = 0

        def _values(self, solution: object) -> np.ndarray:
            get = self.model.getSolVal
            return np.fromiter((get(solution, v) for v in self.variables), dtype=float, count=len(self.variables))

        def _fail(self) -> None:
            try:
                self.model.interruptSolve()
            except Exception:  # noqa: BLE001 - interrupting is best effort; the error is already stored
                pass

        def _enforce(self, solution: object) -> dict[str, object]:
            book = self.book
            if book.error is None:
                try:
                    accepted = book.judge(self._values(solution))
                except Exception as exc:  # reading the solution failed
                    book.error = f"lazy-constraint handler failed: {_one_line(exc)}"
                    accepted = False
            else:
                accepted = False
            if book.error is not None:
                self._fail()
                return {"result": scip_result.CUTOFF}
            cuts = book.take_pending()
            if cuts:
                try:
                    for cut in cuts:
                        self.adapter.add_row(self.model, self.variables, cut, name=f"lazy_{self.rows_added}")
                        self.rows_added += 1
                except Exception as exc:
                    book.error = f"could not add a lazy row: {_one_line(exc)}"
                    self._fail()
                    return {"result": scip_result.CUTOFF}
                return {"result": scip_result.CONSADDED}
            if not accepted:  # cannot happen (rejection always leaves a pending row); be safe
                return {"result": scip_result.CUTOFF if book.error else scip_result.INFEASIBLE}
            return {"result": scip_result.FEASIBLE}

        def conscheck(self, constraints, solution, checkintegrality, checklprows, printreason, completely):  # type: ignore[no-untyped-def]
            book = self.book
            if book.error is None:
                try:
                    accepted = book.judge(self._values(solution))
                except Exception as exc:
                    book.error = f"lazy-constraint handler failed: {_one_line(exc)}"
                    accepted = False
            else:
                accepted = False
            if book.error is not None:
                self._fail()
            return {"result": scip_result.FEASIBLE if accepted else scip_result.INFEASIBLE}

        def consenfolp(self, constraints, nusefulconss, solinfeasible):  # type: ignore[no-untyped-def]
            return self._enforce(None)

        def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):  # type: ignore[no-untyped-def]
            return self._enforce(None)

        def consenforelax(self, solution, constraints, nusefulconss, solinfeasible):  # type: ignore[no-untyped-def]
            return self._enforce(solution)

        def conslock(self, constraint, locktype, nlockspos, nlocksneg):  # type: ignore[no-untyped-def]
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
        }
    )

    _handler_class: type | None = None

    def _import(self) -> object:
        import pyscipopt

        return pyscipopt

    # -- model translation -------------------------------------------------------------------------

    @staticmethod
    def add_row(scip: object, variables: list[object], cut: Cut, name: str = "") -> object:
        """Add one row ``lower <= sum coefs x[index] <= upper`` as a global linear constraint."""
        import pyscipopt

        terms: dict[object, float] = {}
        for i, c in zip(cut.index, cut.coefs):
            if c != 0.0:
                key = pyscipopt.Term(variables[int(i)])
                terms[key] = terms.get(key, 0.0) + float(c)
        expr = pyscipopt.Expr(terms)
        lhs = None if math.isinf(cut.lower) else float(cut.lower)
        rhs = None if math.isinf(cut.upper) else float(cut.upper)
        return scip.addCons(pyscipopt.ExprCons(expr, lhs=lhs, rhs=rhs), name=name)  # type: ignore[attr-defined]

    def _build(self, model: LinearModel, options: SolveOptions) -> tuple[object, list[object], str | None]:
        """A SCIP model of the LinearModel; the third item names a trivially infeasible empty row."""
        ps = self._import()
        scip = ps.Model(model.name or "uavbench")  # type: ignore[attr-defined]
        scip.hideOutput(not options.verbose)
        scip.setParam("display/verblevel", 4 if options.verbose else 0)
        scip.setParam("limits/gap", float(options.mip_rel_gap))
        scip.setParam("limits/absgap", float(options.mip_abs_gap))
        if options.time_limit_s is not None:
            scip.setParam("limits/time", max(float(options.time_limit_s), 0.0))
        scip.setParam("parallel/maxnthreads", 1)
        scip.setParam("misc/catchctrlc", False)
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

    def _add_start(self, scip: object, variables: list[object], start: np.ndarray) -> bool:
        start = np.asarray(start, dtype=float).ravel()
        if start.shape[0] != len(variables):
            raise ValueError(f"mip_start has {start.shape[0]} values for {len(variables)} variables")
        partial = bool(np.isnan(start).any())
        sol = scip.createPartialSol() if partial else scip.createSol()  # type: ignore[attr-defined]
        for var, val in zip(variables, start):
            if not math.isnan(val):
                scip.setSolVal(sol, var, float(val))  # type: ignore[attr-defined]
        return bool(scip.addSol(sol, free=True))  # type: ignore[attr-defined]

    # -- solve -------------------------------------------------------------------------------------

    def solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None = None) -> SolverResult:
        try:
            return self._solve(model, options, separator)
        except Exception as exc:  # never let a solver failure escape as a traceback
            return SolverResult(Status.ERROR, message=f"scip: {_one_line(exc)}")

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
                scip.includeConshdlr(  # type: ignore[attr-defined]
                    handler,
                    "uavbench_lazy",
                    "rejects incumbents by the separator's rows",
                    sepapriority=0,
                    enfopriority=_HANDLER_PRIORITY,
                    chckpriority=_HANDLER_PRIORITY,
                    sepafreq=-1,
                    propfreq=-1,
                    eagerfreq=-1,
                    maxprerounds=0,
                    needscons=True,
                )
                # added after all model rows (SCIP may otherwise check it before some of them)
                cons = scip.createCons(  # type: ignore[attr-defined]
                    handler, "uavbench_lazy", initial=False, separate=False, enforce=True, check=True,
                    propagate=False, local=False, modifiable=False, dynamic=False, removable=False,
                )
                scip.addPyCons(cons)  # type: ignore[attr-defined]
            start_note = ""
            if options.mip_start is not None:
                stored = self._add_start(scip, variables, options.mip_start)
                start_note = "" if stored else "; mip start rejected"
        if empty_infeasible is not None:
            return SolverResult(
                Status.INFEASIBLE, build_time_s=build[0], message=f"row {empty_infeasible!r} has no terms and excludes 0"
            )
        with stopwatch() as run:
            try:
                scip.optimize()  # type: ignore[attr-defined]
                crash = None
            except Exception as exc:
                crash = _one_line(exc)
        try:
            return self._result(model, scip, variables, book, handler, crash, run[0], build[0], start_note)
        finally:
            if handler is not None:
                handler.book = None  # break the handler <-> model cycle
                handler.variables = []

    def _result(
        self,
        model: LinearModel,
        scip: object,
        variables: list[object],
        book: LazyRowBook | None,
        handler: object,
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
                Status.ERROR, solve_time_s=solve_s, build_time_s=build_s, message=book.error,
                lazy_rows_added=rows_added, extra=extra,
            )
        if crash is not None:
            return SolverResult(
                Status.ERROR, solve_time_s=solve_s, build_time_s=build_s, message=f"scip: {crash}",
                lazy_rows_added=rows_added, extra=extra,
            )
        scip_status = str(scip.getStatus())  # type: ignore[attr-defined]
        x = None
        objective = None
        if scip.getNSols() > 0:  # type: ignore[attr-defined]
            sol = scip.getBestSol()  # type: ignore[attr-defined]
            x = np.array([scip.getSolVal(sol, v) for v in variables], dtype=float)  # type: ignore[attr-defined]
            objective = float(scip.getSolObjVal(sol))  # type: ignore[attr-defined]
        bound = float(scip.getDualbound())  # type: ignore[attr-defined]
        if not math.isfinite(bound):
            bound = None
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
        if status == Status.OPTIMAL and x is None:
            status, message = Status.ERROR, f"{scip_status} without a solution"
        if status in (Status.INFEASIBLE,):
            x, objective = None, None
        if status == Status.UNBOUNDED:
            bound = None
        if status == Status.ERROR:
            message = f"scip stopped with status {scip_status}"
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=int(scip.getNTotalNodes()),  # type: ignore[attr-defined]
            solve_time_s=solve_s,
            build_time_s=build_s,
            message=message + note,
            lazy_rows_added=rows_added,
            extra=extra,
        )
