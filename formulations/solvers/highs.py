"""HiGHS through highspy: the model is passed as one row-wise sparse matrix (no modelling layer)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Capability,
    LPResult,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    farkas_value,
    stopwatch,
)


def _to_highs_lp(highspy: Any, model: LinearModel) -> Any:
    hp = highspy
    lp = hp.HighsLp()
    lp.num_col_ = model.num_vars
    lp.num_row_ = model.num_rows
    inf = hp.kHighsInf
    lp.col_cost_ = model.objective
    lp.col_lower_ = np.where(np.isinf(model.lb), -inf, model.lb)
    lp.col_upper_ = np.where(np.isinf(model.ub), inf, model.ub)
    lp.row_lower_ = np.where(np.isinf(model.row_lower), -inf, model.row_lower)
    lp.row_upper_ = np.where(np.isinf(model.row_upper), inf, model.row_upper)
    lp.offset_ = model.objective_constant
    csr = model.matrix
    lp.a_matrix_.format_ = hp.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = csr.indptr
    lp.a_matrix_.index_ = csr.indices
    lp.a_matrix_.value_ = csr.data
    if model.is_integer.any():
        kinds = hp.HighsVarType
        lp.integrality_ = [kinds.kInteger if b else kinds.kContinuous for b in model.is_integer]
    lp.col_names_ = model.var_names
    lp.row_names_ = model.row_names
    return lp


class HighsAdapter(SolverAdapter):
    name = "highs"
    package = "highspy"
    description = "HiGHS MIP/LP (highspy, direct matrix build)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.LP_DUALS,
            Capability.FARKAS_RAYS,
            Capability.MIP_START,
            Capability.THREADS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )

    def _import(self) -> Any:
        import highspy

        return highspy

    def _configured(self, model: LinearModel, options: SolveOptions) -> tuple[Any, float]:
        hp = self._import()
        with stopwatch() as build:
            h = hp.Highs()  # prints its banner on the first construction: solve* run in solver_output()
            h.setOptionValue("output_flag", bool(options.verbose))
            h.setOptionValue("threads", int(options.threads))
            h.setOptionValue("mip_rel_gap", float(options.mip_rel_gap))
            h.setOptionValue("mip_abs_gap", float(options.mip_abs_gap))
            if options.time_limit_s is not None:
                h.setOptionValue("time_limit", float(options.time_limit_s))
            h.passModel(_to_highs_lp(hp, model))
            if options.mip_start is not None:
                sol = hp.HighsSolution()
                sol.col_value = list(np.asarray(options.mip_start, dtype=float))
                h.setSolution(sol)
        return h, build[0]

    def _run(self, h: Any) -> None:
        """Run, once more after resetting HiGHS' process-wide thread scheduler when another Highs
        object in this process (the user's own, say) created it with a different thread count: HiGHS
        then refuses to run and leaves the model status 'Not Set'."""
        hp = self._import()
        h.run()
        if h.getModelStatus() == hp.HighsModelStatus.kNotset:
            hp.Highs.resetGlobalScheduler(True)
            h.run()

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        hp = self._import()
        h, build_s = self._configured(model, options)
        with stopwatch() as run:
            self._run(h)
        ms = hp.HighsModelStatus
        model_status = h.getModelStatus()
        info = h.getInfo()
        has_primal = info.primal_solution_status == 2  # kSolutionStatusFeasible
        x = np.array(h.getSolution().col_value, dtype=float) if has_primal else None
        is_mip = bool(model.is_integer.any())
        objective = float(info.objective_function_value) if x is not None else None
        bound = float(info.mip_dual_bound) if is_mip else objective  # the base drops an infinite one
        status_map = {
            ms.kOptimal: Status.OPTIMAL,
            ms.kInfeasible: Status.INFEASIBLE,
            ms.kUnbounded: Status.UNBOUNDED,
            ms.kUnboundedOrInfeasible: Status.INFEASIBLE,
            ms.kTimeLimit: Status.TIME_LIMIT,
        }
        return SolverResult(
            status=status_map.get(model_status, Status.ERROR),
            x=x,
            objective=objective,
            bound=bound,
            nodes=int(info.mip_node_count) if is_mip else 0,
            solve_time_s=run[0],
            build_time_s=build_s,
            message=h.modelStatusToString(model_status),
            extra={"simplex_iterations": int(info.simplex_iteration_count)},
        )

    def write_mps(self, model: LinearModel, path: str | Path) -> None:
        """Write the model as (free) MPS through HiGHS' own writer."""
        h, _ = self._configured(model, SolveOptions())
        status = h.writeModel(str(path))
        if str(status).endswith("kError"):
            raise OSError(f"HiGHS could not write {path}")

    # -- LP with duals and Farkas rays (Benders subproblems) -------------------------------------

    def _solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        """Simplex solve of a continuous model; duals are HiGHS' own (its signs already match
        :class:`LPResult`); an infeasible model returns ``getDualRay`` as the Farkas rows, re-solved
        without presolve when presolve found the infeasibility and left no ray."""
        hp = self._import()
        total_build = 0.0
        total_run = 0.0
        for presolve in ("on", "off"):
            h, build_s = self._configured(model, options)
            h.setOptionValue("presolve", presolve)
            total_build += build_s
            with stopwatch() as run:
                self._run(h)
            total_run += run[0]
            ms = hp.HighsModelStatus
            model_status = h.getModelStatus()
            info = h.getInfo()
            message = h.modelStatusToString(model_status)
            iterations = int(info.simplex_iteration_count)
            if model_status == ms.kOptimal:
                sol = h.getSolution()
                return LPResult(
                    Status.OPTIMAL,
                    x=np.array(sol.col_value, dtype=float),
                    objective=float(info.objective_function_value),
                    row_duals=np.array(sol.row_dual, dtype=float),
                    col_duals=np.array(sol.col_dual, dtype=float),
                    solve_time_s=total_run,
                    build_time_s=total_build,
                    message=message,
                    iterations=iterations,
                )
            if model_status in (ms.kInfeasible, ms.kUnboundedOrInfeasible):
                _, has_ray, values = h.getDualRay()
                if has_ray:
                    ray = np.array(values, dtype=float)
                    if farkas_value(model, ray) < 0:  # HiGHS' sign differs from ours on some paths
                        ray = -ray
                    return LPResult(
                        Status.INFEASIBLE,
                        farkas_rows=ray,
                        solve_time_s=total_run,
                        build_time_s=total_build,
                        message=message,
                        iterations=iterations,
                    )
                continue  # presolve proved it without a ray: once more without presolve
            status = (
                Status.TIME_LIMIT
                if model_status == ms.kTimeLimit
                else (Status.UNBOUNDED if model_status == ms.kUnbounded else Status.ERROR)
            )
            return LPResult(
                status, solve_time_s=total_run, build_time_s=total_build, message=message, iterations=iterations
            )
        return LPResult(
            Status.ERROR,
            solve_time_s=total_run,
            build_time_s=total_build,
            message="infeasible, but HiGHS gave no dual ray",
        )
