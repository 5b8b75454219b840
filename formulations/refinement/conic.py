"""The conic solvers SCA can use, through cvxpy: which are installed, take second-order cones and
(where that matters) are licensed, and the accuracy each is run at."""

from __future__ import annotations

import contextlib
import sys
import warnings
from dataclasses import dataclass
from functools import cache
from typing import Any

import cvxpy as cp

#: user-facing name -> cvxpy solver name
CONIC_SOLVERS: dict[str, str] = {
    "clarabel": "CLARABEL",
    "ecos": "ECOS",
    "scs": "SCS",
    "mosek": "MOSEK",
    "gurobi": "GUROBI",
    "osqp": "OSQP",
}

#: accuracy settings per solver (SCS's defaults of 1e-4 are far too loose for a 1e-6 stopping rule)
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {},
    "ECOS": {"max_iters": 500},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
    "MOSEK": {},
    "GUROBI": {"BarConvTol": 1e-10, "BarQCPConvTol": 1e-10},
}


@dataclass(frozen=True)
class ConicSolverInfo:
    name: str
    cvxpy_name: str
    installed: bool
    applicable: bool  # takes second-order cones
    available: bool  # installed, applicable and (where that matters) licensed
    reason: str = ""

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def _takes_soc(cvxpy_name: str) -> tuple[bool, str]:
    """From cvxpy's own solver interfaces: does this solver accept SOC constraints?"""
    from cvxpy.constraints import SOC
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC, SOLVER_MAP_QP

    if cvxpy_name in SOLVER_MAP_CONIC:
        if SOC in SOLVER_MAP_CONIC[cvxpy_name].SUPPORTED_CONSTRAINTS:
            return True, ""
        return False, f"{cvxpy_name} takes no second-order cones"
    if cvxpy_name in SOLVER_MAP_QP:
        return False, f"{cvxpy_name} is an LP/QP solver: it takes no second-order cones, which every SCA subproblem has"
    return False, f"{cvxpy_name} is not a cvxpy solver"


@cache
def _licence_probe(cvxpy_name: str) -> str:
    """Solve an SOC problem of the size of an SCA subproblem (3000 variables, beyond size-limited
    licences); '' if it works, else why not."""
    x = cp.Variable(3000)
    prob = cp.Problem(cp.Minimize(cp.sum(x)), [cp.SOC(cp.Constant(1.0), x)])
    try:
        # licence banners go to stderr, never into a --json stdout
        with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
            warnings.simplefilter("ignore")
            prob.solve(solver=cvxpy_name)
    except Exception as exc:  # licence and import failures surface here
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return (
            f"{cvxpy_name} is installed but cannot solve a 3000-variable cone problem "
            f"({first}; a size-limited licence?)"
        )
    if prob.status not in ("optimal", "optimal_inaccurate"):
        return f"{cvxpy_name} probe ended {prob.status}"
    return ""


def conic_solver_info(name: str) -> ConicSolverInfo:
    key = name.strip().lower()
    if key not in CONIC_SOLVERS:
        raise KeyError(f"unknown conic solver {name!r}: choose one of {', '.join(CONIC_SOLVERS)}")
    cv = CONIC_SOLVERS[key]
    installed = cv in cp.installed_solvers()
    applicable, reason = _takes_soc(cv)
    if not applicable:
        return ConicSolverInfo(key, cv, installed, False, False, f"not applicable: {reason}")
    if not installed:
        return ConicSolverInfo(key, cv, False, True, False, f"{cv} is not installed")
    if cv in ("MOSEK", "GUROBI"):
        why = _licence_probe(cv)
        if why:
            return ConicSolverInfo(key, cv, True, True, False, why)
    return ConicSolverInfo(key, cv, True, True, True, "")


def conic_solver_table() -> list[ConicSolverInfo]:
    return [conic_solver_info(n) for n in CONIC_SOLVERS]
