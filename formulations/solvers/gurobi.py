"""Gurobi through gurobipy's matrix API: one MVar over the columns, rows added from the CSR matrix.

Optional: the suite never needs Gurobi. The pip wheel carries a size-limited licence (2000
variables, 2000 linear rows); a model above it is refused up front by
:meth:`GurobiAdapter.can_solve` and by :meth:`GurobiAdapter.solve` with one clear message, never
with a crash. Lazy constraints run through a MIPSOL callback with ``cbLazy``; the incumbent's
integer variables are rounded before the separator sees them (Gurobi hands over values up to
~1e-6 away from 0/1).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavbench.formulations.model import Cut, LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Availability,
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    round_integers,
    stopwatch,
)
from uavbench.formulations.solvers.helpers import one_line

#: what the size-limited (pip) licence accepts; larger models raise error 10010 at optimize()
SIZE_LIMIT_VARS = 2000
SIZE_LIMIT_ROWS = 2000
_SIZE_LIMIT_ERRNO = 10010  # GRB.Error.SIZE_LIMIT_EXCEEDED

#: per process: is the licence size-limited? (None = not yet known)
_LICENCE_LIMITED: bool | None = None


def _row_split(model: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gurobi rows as (source row index, sense, rhs): equalities '=', one-sided rows '<' or '>', a
    ranged row as two rows, a free row dropped (addMConstr takes one sense per row)."""
    lo, up = model.row_lower, model.row_upper
    has_lo, has_up = np.isfinite(lo), np.isfinite(up)
    eq = has_lo & has_up & (lo == up)
    le = has_up & ~eq
    ge = has_lo & ~eq
    idx_eq, idx_le, idx_ge = np.flatnonzero(eq), np.flatnonzero(le), np.flatnonzero(ge)
    index = np.concatenate([idx_eq, idx_le, idx_ge])
    sense = np.array(["="] * len(idx_eq) + ["<"] * len(idx_le) + [">"] * len(idx_ge), dtype="<U1")
    rhs = np.concatenate([lo[idx_eq], up[idx_le], lo[idx_ge]])
    order = np.argsort(index, kind="stable")  # keep the model's row order (a ranged row's two halves adjacent)
    return index[order], sense[order], rhs[order]


def _num_gurobi_rows(model: LinearModel) -> int:
    return len(_row_split(model)[0])


def _licence_message(num_vars: int, num_rows: int) -> str:
    return (
        "gurobi: the size-limited licence refuses this model "
        f"({num_vars} variables, {num_rows} rows; "
        f"limit {SIZE_LIMIT_VARS} variables, {SIZE_LIMIT_ROWS} rows)"
    )


class GurobiAdapter(SolverAdapter):
    name = "gurobi"
    package = "gurobipy"
    description = "Gurobi MIP/LP (gurobipy matrix API; optional, pip licence size-limited)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.LAZY_CONSTRAINTS,
            Capability.MIP_START,
            Capability.THREADS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )

    def __init__(self) -> None:
        self._env: Any = None

    # ------------------------------------------------------------------ availability and licence
    def _import(self) -> Any:
        import gurobipy

        return gurobipy

    def _environment(self) -> Any:
        """One silent environment per adapter (starting it checks the licence)."""
        if self._env is None:
            gp = self._import()
            env = gp.Env(empty=True)
            env.setParam("OutputFlag", 0)  # silences the licence banner too
            env.start()
            self._env = env
        return self._env

    def probe(self) -> Availability:
        """Importable and licensed: a tiny model must optimise. Never raises."""
        try:
            gp = self._import()
            model = gp.Model(env=self._environment())
            model.addVar(lb=0.0, ub=1.0, obj=1.0)
            model.optimize()
            model.dispose()
        except Exception as exc:
            return Availability(False, self.version(), one_line(exc))
        return Availability(True, self.version())

    def licence_size_limited(self) -> bool:
        """Does the licence refuse a model of SIZE_LIMIT_VARS + 1 variables? (cached per process)"""
        global _LICENCE_LIMITED
        if _LICENCE_LIMITED is None:
            gp = self._import()
            model = gp.Model(env=self._environment())
            try:
                model.addMVar(SIZE_LIMIT_VARS + 1)
                model.optimize()
                _LICENCE_LIMITED = False
            except gp.GurobiError as exc:
                if exc.errno != _SIZE_LIMIT_ERRNO:
                    raise
                _LICENCE_LIMITED = True
            finally:
                model.dispose()
        return _LICENCE_LIMITED

    def can_solve(self, model: LinearModel, lazy: bool = False) -> str | None:
        reason = super().can_solve(model, lazy)
        if reason is not None:
            return reason
        if lazy and not model.is_integer.any():
            return "gurobi calls lazy-constraint callbacks only on MIPs; no variable is integer"
        rows = _num_gurobi_rows(model)
        if model.num_vars > SIZE_LIMIT_VARS or rows > SIZE_LIMIT_ROWS:
            try:
                limited = self.licence_size_limited()
            except Exception as exc:  # not importable or unlicensed: say so
                return f"gurobi unavailable: {one_line(exc)}"
            if limited:
                return _licence_message(model.num_vars, rows)
        return None

    # ------------------------------------------------------------------ build and solve
    def _build(self, model: LinearModel, options: SolveOptions) -> tuple[Any, Any]:
        gp = self._import()
        grb = gp.GRB
        m = gp.Model(model.name or "model", env=self._environment())
        m.Params.OutputFlag = 1 if options.verbose else 0
        m.Params.Threads = int(options.threads)
        if options.time_limit_s is not None:
            m.Params.TimeLimit = max(0.0, float(options.time_limit_s))
        m.Params.MIPGap = float(options.mip_rel_gap)
        m.Params.MIPGapAbs = float(options.mip_abs_gap)
        big = grb.INFINITY
        lb = np.where(np.isneginf(model.lb), -big, model.lb)
        ub = np.where(np.isposinf(model.ub), big, model.ub)
        vtype = np.where(model.is_integer, grb.INTEGER, grb.CONTINUOUS)
        x = m.addMVar(model.num_vars, lb=lb, ub=ub, obj=np.asarray(model.objective, dtype=float), vtype=vtype)
        m.ObjCon = float(model.objective_constant)
        m.ModelSense = grb.MINIMIZE
        index, sense, rhs = _row_split(model)
        if len(index):
            m.addMConstr(model.matrix[index], x, sense, rhs)
        if options.mip_start is not None:
            start = np.asarray(options.mip_start, dtype=float)
            x.Start = np.where(np.isnan(start), grb.UNDEFINED, start)
        m.update()  # gurobipy adds lazily: make the build time include the real model load
        return m, x

    def _failure(self, exc: BaseException, model: LinearModel) -> SolverResult:
        """The licence's size refusal at optimize() is not_applicable with its one message."""
        gp = _gurobipy_or_none()
        if gp is not None and isinstance(exc, gp.GurobiError) and exc.errno == _SIZE_LIMIT_ERRNO:
            return SolverResult(
                Status.NOT_APPLICABLE, message=_licence_message(model.num_vars, _num_gurobi_rows(model))
            )
        return super()._failure(exc, model)

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        gp = self._import()
        grb = gp.GRB
        with stopwatch() as build:
            m, x = self._build(model, options)
        try:
            state: dict[str, Any] = {"lazy": 0, "calls": 0, "error": None}
            callback = None
            if separator is not None:
                m.Params.LazyConstraints = 1
                callback = _lazy_callback(gp, model, x.tolist(), x, separator, state)
            with stopwatch() as run:
                m.optimize(callback)
                if m.Status == grb.INF_OR_UNBD and state["error"] is None:
                    m.Params.DualReductions = 0  # tell infeasible from unbounded
                    if options.time_limit_s is not None:  # within the one time limit
                        m.Params.TimeLimit = max(0.0, float(options.time_limit_s) - m.Runtime)
                    m.optimize(callback)
            return self._result(model, m, x, state, build[0], run[0])
        finally:
            m.dispose()

    def _result(
        self,
        model: LinearModel,
        m: Any,
        x: Any,
        state: dict[str, Any],
        build_s: float,
        run_s: float,
    ) -> SolverResult:
        gp = self._import()
        grb = gp.GRB
        code = int(m.Status)
        names = {getattr(grb.Status, k): k for k in dir(grb.Status) if k.isupper()}
        is_mip = bool(model.is_integer.any())
        status = {
            grb.OPTIMAL: Status.OPTIMAL,
            grb.INFEASIBLE: Status.INFEASIBLE,
            grb.UNBOUNDED: Status.UNBOUNDED,
            grb.INF_OR_UNBD: Status.INFEASIBLE,
            grb.TIME_LIMIT: Status.TIME_LIMIT,
        }.get(code, Status.ERROR)
        message = names.get(code, str(code)).lower()
        if state["error"] is not None:
            status, message = Status.ERROR, f"gurobi: the separator raised {state['error']}"
        sol_count = int(m.SolCount)
        xv = objective = None
        if sol_count > 0 and status not in (Status.INFEASIBLE, Status.UNBOUNDED):
            xv = np.array(x.X, dtype=float)
            objective = float(m.ObjVal)
        bound = None
        if is_mip:
            try:
                bound = float(m.ObjBound)  # includes ObjCon
            except Exception:  # not available (e.g. infeasible at presolve)
                bound = None
        elif status == Status.OPTIMAL:
            bound = objective
        if bound is not None and (not np.isfinite(bound) or abs(bound) >= grb.INFINITY):
            bound = None
        return SolverResult(
            status=status,
            x=xv,
            objective=objective,
            bound=bound,
            nodes=int(m.NodeCount) if is_mip else 0,
            solve_time_s=run_s,
            build_time_s=build_s,
            message=message,
            lazy_rows_added=int(state["lazy"]),
            extra={
                "gurobi_status": code,
                "gurobi_runtime_s": float(m.Runtime),
                "simplex_iterations": int(m.IterCount),
                "separator_calls": int(state["calls"]),
                "solutions": sol_count,
            },
        )


def _gurobipy_or_none() -> Any | None:
    try:
        import gurobipy

        return gurobipy
    except Exception:
        return None


def _lazy_callback(
    gp: Any,
    model: LinearModel,
    var_list: list[Any],
    x: Any,
    separator: Separator,
    state: dict[str, Any],
) -> Any:
    """A MIPSOL callback: round the incumbent's integers, ask the separator, add its rows with
    cbLazy. An exception in the separator stops the solve (an unchecked incumbent must never be
    accepted)."""
    grb = gp.GRB

    def add(m: Any, cut: Cut) -> int:
        expr = gp.LinExpr(list(map(float, cut.coefs)), [var_list[i] for i in cut.index])
        lo, up = cut.lower, cut.upper
        if np.isfinite(lo) and np.isfinite(up) and lo == up:
            m.cbLazy(expr == lo)
            return 1
        added = 0
        if np.isfinite(up):
            m.cbLazy(expr <= up)
            added += 1
        if np.isfinite(lo):
            m.cbLazy(expr >= lo)
            added += 1
        return added

    def callback(m: Any, where: int) -> None:
        if where != grb.Callback.MIPSOL or state["error"] is not None:
            return
        try:
            values = round_integers(model, np.asarray(m.cbGetSolution(x), dtype=float))
            state["calls"] = int(state["calls"]) + 1
            for cut in separator(values):
                add(m, cut)
                state["lazy"] = int(state["lazy"]) + 1
        except Exception as exc:
            state["error"] = one_line(exc)
            m.terminate()

    return callback
