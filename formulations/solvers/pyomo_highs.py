"""HiGHS through Pyomo's modelling layer: the solver of ``highs.py``, reached the long way round.

The model is rebuilt as a Pyomo ``ConcreteModel`` (an indexed ``Var`` over the columns, one
``Constraint`` per CSR row written as a Pyomo linear expression, an ``Objective``) and handed to
HiGHS by Pyomo's persistent HiGHS interface (``pyomo.contrib.solver.solvers.highs.Highs``, what
``SolverFactory('highs')`` resolves to in Pyomo 6.10; it drives highspy in process, no files).

The point of this route is the modelling layer's cost against the direct matrix build, so the
timings are split:

* ``build_time_s``: the ConcreteModel construction plus the translation through the persistent
  interface (Pyomo walks the expressions and loads them into a ``highspy.Highs`` object);
* ``solve_time_s``: HiGHS' ``run()`` alone, read from Pyomo's own timer (as ``highs.py`` times
  ``h.run()``);
* ``extra['pyomo_solve_overhead_s']``: the rest of Pyomo's ``solve()`` call (config, update check,
  output capture, status translation) and ``extra['pyomo_load_s']`` the primal read-back.

No lazy constraints (HiGHS has no working incumbent callback), no MIP start (Pyomo's HiGHS
interface offers no warm start in 6.10).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Availability,
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    stopwatch,
)
from uavbench.formulations.solvers.helpers import finite_or_none, one_line


def _pyomo_model(pyo: Any, expr_mod: Any, model: LinearModel) -> tuple[Any, list[int]]:
    """The LinearModel as a Pyomo ConcreteModel; also the rows that are empty (no nonzeros)."""
    LinearExpression = expr_mod.LinearExpression
    n = model.num_vars
    lb = [finite_or_none(v) for v in model.lb]
    ub = [finite_or_none(v) for v in model.ub]
    integer = model.is_integer.tolist()
    m = pyo.ConcreteModel(name=model.name or "model")
    m.J = pyo.RangeSet(0, n - 1) if n else pyo.Set(initialize=[])
    m.x = pyo.Var(
        m.J,
        domain=lambda _m, j: pyo.Integers if integer[j] else pyo.Reals,
        bounds=lambda _m, j: (lb[j], ub[j]),
    )
    xs = [m.x[j] for j in range(n)]
    csr = model.matrix
    indptr, indices, data = csr.indptr, csr.indices.tolist(), csr.data.tolist()
    lo, up = model.row_lower, model.row_upper
    empty: list[int] = []

    def row_rule(_m: Any, r: int) -> Any:
        a, b = int(indptr[r]), int(indptr[r + 1])
        if a == b:  # Pyomo rejects a constant constraint: handled by the caller
            empty.append(r)
            return pyo.Constraint.Skip
        expr = LinearExpression(constant=0.0, linear_coefs=data[a:b], linear_vars=[xs[j] for j in indices[a:b]])
        low, high = float(lo[r]), float(up[r])
        if not (math.isfinite(low) or math.isfinite(high)):  # a free row constrains nothing
            return pyo.Constraint.Skip
        if low == high:
            return expr == low
        return (finite_or_none(low), expr, finite_or_none(high))

    m.R = pyo.RangeSet(0, model.num_rows - 1) if model.num_rows else pyo.Set(initialize=[])
    m.rows = pyo.Constraint(m.R, rule=row_rule)
    nz = np.flatnonzero(model.objective)
    m.obj = pyo.Objective(
        expr=LinearExpression(
            constant=float(model.objective_constant),
            linear_coefs=model.objective[nz].tolist(),
            linear_vars=[xs[j] for j in nz],
        ),
        sense=pyo.minimize,
    )
    return m, empty


class PyomoHighsAdapter(SolverAdapter):
    name = "pyomo-highs"
    package = "pyomo"
    description = "HiGHS MIP/LP through Pyomo's modelling layer (pyomo.contrib.solver HiGHS interface)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.THREADS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )
    lazy_refusal = "HiGHS cannot reject incumbents"

    def _import(self) -> Any:
        import pyomo.environ as pyo
        from pyomo.contrib.solver.solvers.highs import Highs

        if not Highs().available():
            raise RuntimeError(f"Pyomo's HiGHS interface is not available ({Highs().available()})")
        return pyo

    def probe(self) -> Availability:
        avail = super().probe()
        if not avail.available:
            return avail
        try:
            import highspy  # noqa: F401  (the solver Pyomo drives)
        except Exception as exc:
            return Availability(False, avail.version, one_line(exc))
        return avail

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        pyo = self._import()
        import pyomo.core.expr as expr_mod
        from pyomo.common.timing import HierarchicalTimer
        from pyomo.contrib.solver.common.results import SolutionStatus, TerminationCondition
        from pyomo.contrib.solver.solvers.highs import Highs

        with stopwatch() as build:
            pm, empty = _pyomo_model(pyo, expr_mod, model)
            opt = Highs()
            cfg = opt.config
            cfg.tee = bool(options.verbose)
            cfg.load_solutions = False
            cfg.raise_exception_on_nonoptimal_result = False
            cfg.threads = int(options.threads)
            cfg.time_limit = None if options.time_limit_s is None else max(0.0, float(options.time_limit_s))
            cfg.rel_gap = float(options.mip_rel_gap)
            cfg.abs_gap = float(options.mip_abs_gap)
            # the model does not change between set_instance and solve: skip Pyomo's change scan
            for flag in (
                "check_for_new_or_removed_constraints",
                "check_for_new_or_removed_vars",
                "check_for_new_or_removed_params",
                "check_for_new_objective",
                "update_constraints",
                "update_vars",
                "update_parameters",
                "update_named_expressions",
                "update_objective",
            ):
                setattr(cfg.auto_updates, flag, False)
            _translate(opt, pm)
        for r in empty:  # an empty row is 0 in [lo, up] or an infeasible model
            if not (model.row_lower[r] <= 0.0 <= model.row_upper[r]):
                return SolverResult(
                    Status.INFEASIBLE,
                    build_time_s=build[0],
                    message=f"row {model.row_names[r]} has no terms and excludes 0",
                )

        import highspy

        # HiGHS keeps one thread scheduler per process and refuses a run whose thread count differs
        # from the one that created it; Pyomo's interface cannot reset it, so do it here (microseconds).
        highspy.Highs.resetGlobalScheduler(True)
        timer = HierarchicalTimer()
        with stopwatch() as call:
            results = opt.solve(pm, timer=timer)
        run_s = _timer_total(timer, "optimize")

        tc, ss = results.termination_condition, results.solution_status
        status = {
            TerminationCondition.convergenceCriteriaSatisfied: Status.OPTIMAL,
            TerminationCondition.provenInfeasible: Status.INFEASIBLE,
            TerminationCondition.infeasibleOrUnbounded: Status.INFEASIBLE,  # as highs.py reports it
            TerminationCondition.unbounded: Status.UNBOUNDED,
            TerminationCondition.maxTimeLimit: Status.TIME_LIMIT,
        }.get(tc, Status.ERROR)
        message = tc.name
        x = objective = None
        with stopwatch() as load:
            if ss in (SolutionStatus.optimal, SolutionStatus.feasible) and status not in (
                Status.INFEASIBLE,
                Status.UNBOUNDED,
            ):
                variables = [pm.x[j] for j in range(model.num_vars)]
                loader = results.solution_loader
                # Pyomo 6.10 names it get_vars (earlier contrib.solver releases: get_primals)
                getter = getattr(loader, "get_vars", None) or loader.get_primals
                values = getter(vars_to_load=variables)
                x = np.array([values[v] for v in variables], dtype=float)
                objective = results.incumbent_objective
                objective = None if objective is None else float(objective)  # includes the constant (HiGHS offset)
        is_mip = bool(model.is_integer.any())
        bound = results.objective_bound  # mip_dual_bound for a MIP, the objective for a solved LP
        bound = finite_or_none(bound)
        node_count = getattr(results.extra_info, "mip_node_count", None)  # exposed by Pyomo's extra_info
        nodes = (int(node_count) if node_count is not None and node_count >= 0 else None) if is_mip else 0
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=nodes,
            solve_time_s=run_s,
            build_time_s=build[0],
            message=message,
            extra={
                "pyomo_solve_call_s": call[0],
                "pyomo_solve_overhead_s": max(0.0, call[0] - run_s),
                "pyomo_load_s": load[0],
                "highs_run_time_s": float(results.timing_info.highs_time),
                "simplex_iterations": getattr(results.extra_info, "simplex_iteration_count", None),
                "pyomo_termination": tc.name,
            },
        )


def _translate(opt: Any, pm: Any) -> None:
    """Load the ConcreteModel into the persistent solver with the columns in the model's own order.

    ``set_instance`` alone adds a variable when a constraint first mentions it, which permutes the
    columns against ``highs.py`` (on the authors' K = 8 flow model HiGHS then searched 43 nodes
    instead of 289: a search-path difference, not a modelling-layer cost) and leaves out a column no
    row or objective mentions. So: start an empty instance, add all variables in index order, then
    the rows and the objective, all through the persistent interface's public methods.
    """
    pm.rows.deactivate()
    pm.obj.deactivate()
    try:
        opt.set_instance(pm)  # a fresh highspy.Highs, nothing active yet
    finally:
        pm.rows.activate()
        pm.obj.activate()
    opt.add_variables(list(pm.x.values()))
    opt.add_constraints(list(pm.rows.values()))
    opt.set_objective(pm.obj)


def _timer_total(timer: Any, name: str) -> float:
    """Seconds a HierarchicalTimer spent in the (possibly nested) timer called ``name``."""
    total = 0.0
    stack = [timer]
    while stack:
        node = stack.pop()
        timers = getattr(node, "timers", {})
        for key, child in timers.items():
            if key == name:
                total += float(child.total_time)
            stack.append(child)
    return total
