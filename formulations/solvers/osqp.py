"""OSQP (first-order ADMM solver for QPs) through its own Python API, for LPs only.

The model goes in as ``min c x  s.t.  l <= [A; I] x <= u`` (OSQP has no separate column bounds); its
multipliers y satisfy ``c + [A; I]^T y = 0`` with y > 0 on active upper sides, so the row and column
duals of :class:`LPResult` are ``-y`` split in two. On primal infeasibility OSQP's certificate
(``[A; I]^T d = 0``, ``u d+ + l d- < 0``) gives the Farkas rows and columns as ``-d``.

Quirks kept here:

* ADMM converges slowly to high accuracy, and an LP (P = 0) is its hardest case; the adapter asks for
  1e-7 and relies on *solution polishing* (a KKT solve on the guessed active set) for exact values.
  When polishing fails the answer is only ADMM-accurate; ``extra['polished']`` says which.
* ``solved inaccurate`` / ``primal infeasible inaccurate`` are reported as optimal / infeasible with
  the word in the message and ``extra['inexact'] = True``.
* Infeasibility is detected from the ADMM iterates; its certificate is approximate.
* ADMM's multipliers can price an infinite side by rounding noise (a 1e-15 on ``y_i <= inf``), which
  no dual allows and which makes the dual objective -inf; such multipliers are set to 0 (see
  :func:`_sign_clean`), in the duals and in the certificate alike. Nothing else is polished here.
* The extension is imported with ``RTLD_DEEPBIND`` (see :func:`_import_osqp`): otherwise it crashes
  once PuLP has preloaded highspy's library globally (a clash on the symbol ``csc_copy``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import LinearModel
from uavbench.formulations.solvers.base import Capability, LPResult, SolveOptions, Status, stopwatch
from uavbench.formulations.solvers.lponly import LpOnlyAdapter

#: absolute and relative ADMM tolerances (OSQP's defaults are 1e-3), and infeasibility tolerances
TOLERANCE = 1e-7
INFEASIBILITY_TOLERANCE = 1e-9
MAX_ITER = 200_000


def _import_osqp() -> Any:
    """Import osqp with its extension bound to its own symbols first (``RTLD_DEEPBIND``).

    PuLP preloads highspy's extension with ``RTLD_GLOBAL``, and HiGHS exports ``csc_copy``, a name
    OSQP's extension also defines; an OSQP extension loaded after that binds to HiGHS' function and
    crashes in ``setup`` (a segmentation fault, measured with highspy 1.16 / osqp 1.1.3). Deep binding
    makes the extension resolve its own names before the global ones.
    """
    import os
    import sys

    if "osqp" in sys.modules or not hasattr(os, "RTLD_DEEPBIND"):
        import osqp

        return osqp
    old = sys.getdlopenflags()
    sys.setdlopenflags(os.RTLD_NOW | os.RTLD_LOCAL | os.RTLD_DEEPBIND)
    try:
        import osqp
    finally:
        sys.setdlopenflags(old)
    return osqp


def _sign_clean(mult: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Multipliers with no price on an infinite side: ``m > 0`` prices the lower side, ``m < 0`` the
    upper (the conventions of :class:`LPResult`), so a positive one on ``-inf`` and a negative one on
    ``+inf`` become 0."""
    out = np.array(mult, dtype=float)
    out[(out > 0) & np.isneginf(lower)] = 0.0
    out[(out < 0) & np.isposinf(upper)] = 0.0
    return out


class OsqpAdapter(LpOnlyAdapter):
    name = "osqp"
    package = "osqp"
    description = "OSQP first-order QP solver (own API); LPs only here, duals and certificates"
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
        return _import_osqp()

    def _solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        osqp = self._import()
        n, m = model.num_vars, model.num_rows
        with stopwatch() as build:
            a = sp.vstack([model.matrix, sp.identity(n)], format="csc")
            lower = np.concatenate([model.row_lower, model.lb])
            upper = np.concatenate([model.row_upper, model.ub])
            settings: dict[str, Any] = {
                "verbose": bool(options.verbose),
                "eps_abs": TOLERANCE,
                "eps_rel": TOLERANCE,
                "eps_prim_inf": INFEASIBILITY_TOLERANCE,
                "eps_dual_inf": INFEASIBILITY_TOLERANCE,
                "polishing": True,
                "max_iter": MAX_ITER,
            }
            if options.time_limit_s is not None:
                settings["time_limit"] = float(options.time_limit_s)
            solver = osqp.OSQP()
            solver.setup(sp.csc_matrix((n, n)), np.asarray(model.objective, dtype=float), a, lower, upper, **settings)
        with stopwatch() as run:
            res = solver.solve(raise_error=False)  # statuses are translated below
        info = res.info
        status_name = str(info.status)
        polished = int(getattr(info, "status_polish", 0)) == 1
        extra: dict[str, object] = {
            "inexact": "inaccurate" in status_name,
            "polished": polished,
            "prim_res": float(info.prim_res),
            "dual_res": float(info.dual_res),
        }
        common: dict[str, Any] = {
            "solve_time_s": run[0],
            "build_time_s": build[0],
            "message": status_name,
            "iterations": int(info.iter),
            "extra": extra,
        }
        st = osqp.SolverStatus
        code = info.status_val
        if code in (st.OSQP_SOLVED, st.OSQP_SOLVED_INACCURATE):
            x = np.array(res.x, dtype=float)
            dual = _sign_clean(-np.array(res.y, dtype=float), lower, upper)
            return LPResult(
                Status.OPTIMAL,
                x=x,
                objective=float(model.objective @ x) + model.objective_constant,
                row_duals=dual[:m],
                col_duals=dual[m:],
                **common,
            )
        if code in (st.OSQP_PRIMAL_INFEASIBLE, st.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            cert = _sign_clean(-np.array(res.prim_inf_cert, dtype=float), lower, upper)
            return LPResult(Status.INFEASIBLE, farkas_rows=cert[:m], farkas_cols=cert[m:], **common)
        if code in (st.OSQP_DUAL_INFEASIBLE, st.OSQP_DUAL_INFEASIBLE_INACCURATE):
            return LPResult(Status.UNBOUNDED, **common)
        if code == st.OSQP_TIME_LIMIT_REACHED:
            return LPResult(Status.TIME_LIMIT, **common)
        return LPResult(Status.ERROR, **common)
