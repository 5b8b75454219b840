"""OR-Tools CP-SAT through ``ortools.sat.python.cp_model``: an all-integer solver.

CP-SAT takes only integer variables with finite bounds and integer row coefficients. Continuous
variables are accepted only when the model marks them ``implied_integer`` (the flow y of the routing
models): they become integer variables with the same bounds, which keeps every feasible point.

Objective scaling (why the adapter does it itself): CP-SAT scales a floating-point objective to
integers with the smallest power of two whose worst-case *absolute* error is at most
max(``mip_wanted_precision`` = 1e-6, ``absolute_gap_limit`` = 1e-4 by default). On the K = 7 routing
model with weights (0.01234, 0.0567) that is a factor 2^19: 4e-7 relative error per coefficient and a
worst-case absolute error of 9e-5 on an optimum of 648.7, about 1.4e-7 relative -- inside 1e-6 but
far from 1e-9, and tours closer than that in cost cannot be told apart. Here each coefficient c_j is
instead multiplied by the smallest power of two s for which every ``round(c_j s)`` is within
``_REL_PRECISION`` (1e-12) relative of ``c_j s``, so that for every point x

    |sum_j round(c_j s) x_j / s  -  sum_j c_j x_j|  <=  rel * sum_j |c_j x_j|,   rel <= 1e-12,

i.e. 1e-12 relative for objectives whose terms have one sign, as the routing costs do. The scaled
objective's largest possible activity is kept at or below 2**53 (CP-SAT's own cap,
``mip_max_activity_exponent`` = 53, where its LP's doubles are still exact); if the cap does not
allow 1e-12, the most precise power of two under the cap is used. The precision reached is in
``extra["objective_rel_precision"]`` (about 1e-12 on the routing models: factors 2^29 to 2^40). Powers
of two make ``c_j * s`` exact in floating point; measured speed and node counts equal CP-SAT's own
scaling on the K = 8 reference case.

The reported objective is recomputed from the solution with the original float coefficients (and
``objective_constant``), so it is exact for the point returned. The reported bound is CP-SAT's integer
bound divided by s minus the worst-case scaling error over the variable bounds, hence a valid bound
on the true objective.
"""

from __future__ import annotations

import math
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

#: wanted relative precision of each scaled objective coefficient
_REL_PRECISION = 1e-12
#: largest allowed sum_j |round(c_j s)| * max(|lb_j|, |ub_j|)
_MAX_ACTIVITY = float(2**53)


def scale_objective(coefs: np.ndarray, magnitude: np.ndarray) -> tuple[float, np.ndarray, float, float]:
    """Integer objective coefficients for float ones.

    ``coefs`` are the nonzero objective coefficients of non-fixed variables and ``magnitude`` the
    largest |value| each variable can take. Returns (s, q, rel, abs_err): the power-of-two factor,
    the integers q_j = round(c_j s), the largest relative rounding error |q_j - c_j s| / |c_j s|, and
    the worst-case absolute objective error sum_j |c_j - q_j / s| * magnitude_j.
    """
    if coefs.size == 0:
        return 1.0, np.zeros(0, dtype=np.int64), 0.0, 0.0
    l1 = float(np.sum(np.abs(coefs) * magnitude))
    slack = 0.5 * float(np.sum(magnitude))  # what rounding can add to the activity
    if not np.isfinite(l1) or l1 == 0.0 or _MAX_ACTIVITY <= slack:
        raise ValueError("objective coefficients or variable bounds too large to scale to integers")
    p_max = math.floor(math.log2((_MAX_ACTIVITY - slack) / l1))  # largest s under the activity cap
    p_min = min(p_max, math.floor(math.log2(0.5 / float(np.max(np.abs(coefs))))))  # below: all round to 0
    best: tuple[float, np.ndarray, float] | None = None
    for p in range(p_min, p_max + 1):
        s = math.ldexp(1.0, p)  # a power of two: coefs * s is exact
        scaled = coefs * s
        q = np.round(scaled)
        rel = float(np.max(np.abs(q - scaled) / np.abs(scaled)))
        if best is None or rel < best[2]:
            best = (s, q, rel)
        if rel <= _REL_PRECISION:
            break
    assert best is not None
    s, q, rel = best
    abs_err = float(np.sum(np.abs(coefs - q / s) * magnitude))
    return s, q.astype(np.int64), rel, abs_err


class CpSatAdapter(SolverAdapter):
    name = "cpsat"
    package = "ortools"
    description = "OR-Tools CP-SAT (integer variables and rows only; objective scaled exactly)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.MIP_START,
            Capability.THREADS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )
    lazy_refusal = "its solution callback only observes incumbents"

    def _import(self) -> object:
        from ortools.sat.python import cp_model

        return cp_model

    def can_solve(self, model: LinearModel, lazy: bool = False) -> str | None:
        reason = super().can_solve(model, lazy)
        if reason is not None:
            return reason
        unbounded = ~(np.isfinite(model.lb) & np.isfinite(model.ub))
        if unbounded.any():
            j = int(np.argmax(unbounded))
            return (
                f"{self.name} needs finite bounds on every variable; "
                f"'{model.var_names[j]}' has [{model.lb[j]}, {model.ub[j]}]"
            )
        if not np.all(np.isfinite(model.objective)):
            return f"{self.name} needs finite objective coefficients"
        return None

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        cp_model = self._import()
        with stopwatch() as build:
            cp = cp_model.CpModel()  # type: ignore[attr-defined]
            cp.name = model.name
            lb = np.round(model.lb).astype(np.int64)
            ub = np.round(model.ub).astype(np.int64)
            xs = [cp.new_int_var(int(lb[j]), int(ub[j]), model.var_names[j]) for j in range(model.num_vars)]
            weighted_sum = cp_model.LinearExpr.weighted_sum  # type: ignore[attr-defined]
            int_min, int_max = cp_model.INT_MIN, cp_model.INT_MAX  # type: ignore[attr-defined]
            csr = model.matrix
            for i in range(model.num_rows):
                lo, up = model.row_lower[i], model.row_upper[i]
                if not (np.isfinite(lo) or np.isfinite(up)):
                    continue
                start, end = csr.indptr[i], csr.indptr[i + 1]
                expr = weighted_sum(
                    [xs[c] for c in csr.indices[start:end]], [int(v) for v in np.round(csr.data[start:end])]
                )
                cp.add_linear_constraint(
                    expr,
                    int(round(lo)) if np.isfinite(lo) else int_min,
                    int(round(up)) if np.isfinite(up) else int_max,
                )

            # objective: fixed variables go to the constant, the rest is scaled to integers
            fixed = lb == ub
            offset = float(model.objective_constant) + float(model.objective[fixed] @ lb[fixed].astype(float))
            terms = np.flatnonzero((model.objective != 0) & ~fixed)
            magnitude = np.maximum(np.abs(model.lb[terms]), np.abs(model.ub[terms]))
            scale, q, rel, abs_err = scale_objective(model.objective[terms], magnitude)
            if terms.size:
                cp.minimize(weighted_sum([xs[j] for j in terms], [int(v) for v in q]))

            if options.mip_start is not None:
                start_x = np.asarray(options.mip_start, dtype=float)
                if start_x.shape != (model.num_vars,):
                    raise ValueError(f"mip_start has shape {start_x.shape}, the model has {model.num_vars} variables")
                hint = np.clip(np.round(start_x), lb, ub).astype(np.int64)
                for j in range(model.num_vars):
                    cp.add_hint(xs[j], int(hint[j]))

            solver = cp_model.CpSolver()  # type: ignore[attr-defined]
            prm = solver.parameters
            prm.num_workers = max(1, int(options.threads))
            if options.time_limit_s is not None:
                prm.max_time_in_seconds = max(float(options.time_limit_s), 0.0)
            prm.relative_gap_limit = float(options.mip_rel_gap)
            prm.absolute_gap_limit = float(options.mip_abs_gap) * scale  # in scaled-objective units
            prm.log_search_progress = bool(options.verbose)

            bounds_seen: list[float] = []
            solver.best_bound_callback = bounds_seen.append  # fires whenever CP-SAT proves a new bound

        with stopwatch() as run:
            code = solver.solve(cp)
        has_bound = bool(bounds_seen)
        return self._result(model, options, cp, solver, code, offset, scale, rel, abs_err, has_bound, build[0], run[0])

    def _result(
        self,
        model: LinearModel,
        options: SolveOptions,
        cp: object,
        solver: object,
        code: object,
        offset: float,
        scale: float,
        rel: float,
        abs_err: float,
        has_bound: bool,
        build_s: float,
        run_s: float,
    ) -> SolverResult:
        cp_model = self._import()
        response = solver.response_proto  # type: ignore[attr-defined]
        extra: dict[str, object] = {
            "num_conflicts": int(solver.num_conflicts),  # type: ignore[attr-defined]
            "wall_time_s": float(solver.wall_time),  # type: ignore[attr-defined]
            "objective_scale": scale,
            "objective_rel_precision": rel,
            "objective_abs_error_bound": abs_err,
        }
        base: dict[str, Any] = {"solve_time_s": run_s, "build_time_s": build_s, "extra": extra}
        name = solver.status_name(code)  # type: ignore[attr-defined]
        nodes = int(solver.num_branches)  # type: ignore[attr-defined]
        limited = options.time_limit_s is not None

        if code == cp_model.MODEL_INVALID:  # type: ignore[attr-defined]
            why = cp.validate() or str(response.solution_info) or name  # type: ignore[attr-defined]
            return SolverResult(Status.ERROR, message=f"CP-SAT MODEL_INVALID: {why}".splitlines()[0], **base)
        if code == cp_model.INFEASIBLE:  # type: ignore[attr-defined]
            return SolverResult(Status.INFEASIBLE, nodes=nodes, message=name, **base)

        x: np.ndarray | None = None
        if code in (cp_model.OPTIMAL, cp_model.FEASIBLE):  # type: ignore[attr-defined]
            values = np.asarray(list(response.solution), dtype=float)
            x = values[: model.num_vars] if values.size >= model.num_vars else None

        objective = model.objective_value(x) if x is not None else None
        bound: float | None = None
        if not model.objective[model.lb != model.ub].any():
            bound = objective  # constant objective: a feasible point is optimal, else no bound
        elif code == cp_model.OPTIMAL or (  # type: ignore[attr-defined]
            has_bound and code in (cp_model.FEASIBLE, cp_model.UNKNOWN)  # type: ignore[attr-defined]
        ):
            raw = float(solver.best_objective_bound)  # type: ignore[attr-defined]
            if np.isfinite(raw):
                # a valid bound on the true objective: the scaled one can be off by abs_err
                bound = raw / scale - abs_err + offset
        if bound is not None and objective is not None:
            bound = min(bound, objective)

        if x is not None:
            violation = model.max_violation(x)
            extra["max_violation"] = violation
            if violation > 1e-9:  # all data are integers: CP-SAT's points satisfy the model exactly
                return SolverResult(
                    Status.ERROR, message=f"CP-SAT returned a point violating the model by {violation:g}", **base
                )

        if code == cp_model.OPTIMAL:  # type: ignore[attr-defined]
            status = Status.OPTIMAL  # the base errs on optimal without a point
        elif code == cp_model.FEASIBLE:  # type: ignore[attr-defined]
            status = Status.TIME_LIMIT if limited else Status.ERROR
        elif code == cp_model.UNKNOWN:  # type: ignore[attr-defined]
            status = Status.TIME_LIMIT if limited else Status.ERROR
            x = objective = None
        else:
            status = Status.ERROR
        if status != Status.ERROR:
            message = name
        else:
            message = f"CP-SAT stopped with {name} although no time limit was set"
        return SolverResult(status=status, x=x, objective=objective, bound=bound, nodes=nodes, message=message, **base)
