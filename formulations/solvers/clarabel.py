"""Clarabel (interior-point conic solver) through its own Python API, for LPs only.

The model goes in as ``min c x  s.t.  G x + s = h,  s in {0}^p x R+^q`` (see
:class:`~uavbench.formulations.solvers.lponly.ConicRows`); Clarabel's multipliers z of those rows
become the row and column duals, and on primal infeasibility its certificate (``G^T z = 0``,
``h^T z < 0``) becomes the Farkas rows and columns, in the conventions of :class:`LPResult`.

Quirks kept here:

* An interior-point method ends in the interior of the optimal face: on a degenerate LP the duals
  are a strictly complementary point (an average of optimal vertices), not a vertex, and they satisfy
  the constraints only to the tolerances (1e-8 by default).
* ``AlmostSolved`` / ``AlmostPrimalInfeasible`` mean "to the reduced tolerances"; they are reported as
  optimal / infeasible with that word in the message and ``extra['inexact'] = True``.
* The pip wheel runs a single thread with the default direct KKT solver; no THREADS capability.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import LinearModel
from uavbench.formulations.solvers.base import Capability, LPResult, SolveOptions, Status, stopwatch
from uavbench.formulations.solvers.lponly import ConicRows, LpOnlyAdapter

#: feasibility and gap tolerances passed to Clarabel (its defaults are 1e-8)
TOLERANCE = 1e-9


class ClarabelAdapter(LpOnlyAdapter):
    name = "clarabel"
    package = "clarabel"
    description = "Clarabel interior-point conic solver (own API); LPs only here, duals and certificates"
    capabilities = frozenset(
        {
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.LP_DUALS,
            Capability.FARKAS_RAYS,
            Capability.TIME_LIMIT,
        }
    )

    def _import(self) -> Any:
        import clarabel

        return clarabel

    def _solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        cl = self._import()
        with stopwatch() as build:
            rows = ConicRows(model)
            settings = cl.DefaultSettings()
            settings.verbose = bool(options.verbose)
            for name in ("tol_feas", "tol_gap_abs", "tol_gap_rel", "tol_infeas_abs", "tol_infeas_rel"):
                setattr(settings, name, TOLERANCE)
            if options.time_limit_s is not None:
                settings.time_limit = float(options.time_limit_s)
            cones = []
            if rows.num_eq:
                cones.append(cl.ZeroConeT(rows.num_eq))
            if rows.num_le:
                cones.append(cl.NonnegativeConeT(rows.num_le))
            n = model.num_vars
            solver = cl.DefaultSolver(
                sp.csc_matrix((n, n)), np.asarray(model.objective, dtype=float), rows.G, rows.h, cones, settings
            )
        with stopwatch() as run:
            sol = solver.solve()
        status_name = str(sol.status).split(".")[-1]
        common: dict[str, Any] = {
            "solve_time_s": run[0],
            "build_time_s": build[0],
            "message": status_name,
            "iterations": int(sol.iterations),
        }
        inexact = status_name.startswith("Almost")
        extra: dict[str, object] = {"inexact": inexact, "r_prim": float(sol.r_prim), "r_dual": float(sol.r_dual)}
        if status_name in ("Solved", "AlmostSolved"):
            x = np.array(sol.x, dtype=float)
            y, z = rows.split(np.array(sol.z, dtype=float))
            return LPResult(
                Status.OPTIMAL,
                x=x,
                objective=float(model.objective @ x) + model.objective_constant,
                row_duals=y,
                col_duals=z,
                extra=extra,
                **common,
            )
        if status_name in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            y, z = rows.split(np.array(sol.z, dtype=float))
            return LPResult(Status.INFEASIBLE, farkas_rows=y, farkas_cols=z, extra=extra, **common)
        if status_name in ("DualInfeasible", "AlmostDualInfeasible"):
            return LPResult(Status.UNBOUNDED, extra=extra, **common)
        if status_name == "MaxTime":
            return LPResult(Status.TIME_LIMIT, extra=extra, **common)
        return LPResult(Status.ERROR, extra=extra, **common)
