"""A uavbench solver adapter for ``scipy.optimize.milp`` (HiGHS's branch-and-bound through SciPy).

It is what a third party writes to add a solver: subclass :class:`SolverAdapter`, declare the
capabilities, and write only the ``_solve`` hook (translate the solver-neutral :class:`LinearModel`,
map the solver's answer to a :class:`SolverResult`); the base class's ``solve`` enforces the contract
(capabilities, options, the answer's invariants, one-line errors). The ``uavbench.solvers`` entry point
in ``pyproject.toml`` registers it.
"""

from __future__ import annotations

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers import Capability, SolveOptions, SolverAdapter, SolverResult, Status

#: scipy's milp status codes -> the suite's statuses (1: iteration or time limit)
_STATUS = {0: Status.OPTIMAL, 1: Status.TIME_LIMIT, 2: Status.INFEASIBLE, 3: Status.UNBOUNDED}


class ScipyMilpAdapter(SolverAdapter):
    name = "scipy-milp"
    package = "scipy"
    description = "scipy.optimize.milp (HiGHS through SciPy); example plugin, no callbacks or duals"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )

    def _import(self) -> object:
        from scipy.optimize import milp

        return milp

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        # the base class's solve() has already refused what the capabilities exclude, checked the
        # options, and will check this answer (an exception here becomes one error line)
        from scipy.optimize import Bounds, LinearConstraint, milp

        solver_options: dict[str, object] = {"disp": options.verbose, "mip_rel_gap": options.mip_rel_gap}
        if options.time_limit_s is not None:
            solver_options["time_limit"] = float(options.time_limit_s)
        constraints = []
        if model.num_rows:
            constraints.append(LinearConstraint(model.matrix, model.row_lower, model.row_upper))
        res = milp(
            model.objective,
            integrality=model.is_integer.astype(int),
            bounds=Bounds(model.lb, model.ub),
            constraints=constraints,
            options=solver_options,
        )
        status = _STATUS.get(int(res.status), Status.ERROR)
        x = None if res.x is None else np.asarray(res.x, dtype=float)
        objective = None if x is None else model.objective_value(x)
        dual_bound = getattr(res, "mip_dual_bound", None)
        if dual_bound is not None and np.isfinite(dual_bound):
            bound: float | None = float(dual_bound) + model.objective_constant
        else:
            bound = objective if status is Status.OPTIMAL else None
        if status is Status.OPTIMAL and bound is not None and objective is not None:
            bound = min(bound, objective)
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=getattr(res, "mip_node_count", None),
            message=str(res.message),
        )
