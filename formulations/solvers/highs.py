"""HiGHS through highspy: the model is passed as one row-wise sparse matrix (no modelling layer)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    native_stdout_to_stderr,
    stopwatch,
)


def _to_highs_lp(highspy: object, model: LinearModel) -> object:
    hp = highspy
    lp = hp.HighsLp()  # type: ignore[attr-defined]
    lp.num_col_ = model.num_vars
    lp.num_row_ = model.num_rows
    inf = hp.kHighsInf  # type: ignore[attr-defined]
    lp.col_cost_ = model.objective
    lp.col_lower_ = np.where(np.isinf(model.lb), -inf, model.lb)
    lp.col_upper_ = np.where(np.isinf(model.ub), inf, model.ub)
    lp.row_lower_ = np.where(np.isinf(model.row_lower), -inf, model.row_lower)
    lp.row_upper_ = np.where(np.isinf(model.row_upper), inf, model.row_upper)
    lp.offset_ = model.objective_constant
    csr = model.matrix
    lp.a_matrix_.format_ = hp.MatrixFormat.kRowwise  # type: ignore[attr-defined]
    lp.a_matrix_.start_ = csr.indptr
    lp.a_matrix_.index_ = csr.indices
    lp.a_matrix_.value_ = csr.data
    if model.is_integer.any():
        kinds = hp.HighsVarType  # type: ignore[attr-defined]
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

    def _import(self) -> object:
        import highspy

        return highspy

    def _configured(self, model: LinearModel, options: SolveOptions) -> tuple[object, float]:
        hp = self._import()
        with stopwatch() as build:
            with native_stdout_to_stderr():  # HiGHS prints its banner on the first construction
                h = hp.Highs()  # type: ignore[attr-defined]
            h.setOptionValue("output_flag", bool(options.verbose))
            h.setOptionValue("threads", int(options.threads))
            h.setOptionValue("mip_rel_gap", float(options.mip_rel_gap))
            h.setOptionValue("mip_abs_gap", float(options.mip_abs_gap))
            if options.time_limit_s is not None:
                h.setOptionValue("time_limit", float(options.time_limit_s))
            h.passModel(_to_highs_lp(hp, model))
            if options.mip_start is not None:
                sol = hp.HighsSolution()  # type: ignore[attr-defined]
                sol.col_value = list(np.asarray(options.mip_start, dtype=float))
                h.setSolution(sol)
        return h, build[0]

    def solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None = None) -> SolverResult:
        if separator is not None:
            return SolverResult(Status.NOT_APPLICABLE, message="highs has no working lazy-constraint callback")
        hp = self._import()
        h, build_s = self._configured(model, options)
        with stopwatch() as run:
            h.run()  # type: ignore[attr-defined]
        ms = hp.HighsModelStatus  # type: ignore[attr-defined]
        model_status = h.getModelStatus()  # type: ignore[attr-defined]
        info = h.getInfo()  # type: ignore[attr-defined]
        has_primal = info.primal_solution_status == 2  # kSolutionStatusFeasible
        x = np.array(h.getSolution().col_value, dtype=float) if has_primal else None  # type: ignore[attr-defined]
        is_mip = bool(model.is_integer.any())
        objective = float(info.objective_function_value) if x is not None else None
        bound = float(info.mip_dual_bound) if is_mip else objective
        if bound is not None and not np.isfinite(bound):
            bound = None
        status_map = {
            ms.kOptimal: Status.OPTIMAL,
            ms.kInfeasible: Status.INFEASIBLE,
            ms.kUnbounded: Status.UNBOUNDED,
            ms.kUnboundedOrInfeasible: Status.INFEASIBLE,
            ms.kTimeLimit: Status.TIME_LIMIT,
        }
        status = status_map.get(model_status, Status.ERROR)
        if status == Status.OPTIMAL and x is None:
            status = Status.ERROR
        return SolverResult(
            status=status,
            x=x,
            objective=objective,
            bound=bound,
            nodes=int(info.mip_node_count) if is_mip else 0,
            solve_time_s=run[0],
            build_time_s=build_s,
            message=h.modelStatusToString(model_status),  # type: ignore[attr-defined]
            extra={"simplex_iterations": int(info.simplex_iteration_count)},
        )

    def write_mps(self, model: LinearModel, path: str | Path) -> None:
        """Write the model as (free) MPS through HiGHS' own writer."""
        h, _ = self._configured(model, SolveOptions())
        status = h.writeModel(str(path))  # type: ignore[attr-defined]
        if str(status).endswith("kError"):
            raise OSError(f"HiGHS could not write {path}")
