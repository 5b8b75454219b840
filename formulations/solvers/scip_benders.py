"""SCIP's own Benders decomposition (the default Benders plugin, ``initBendersDefault``) for a
:class:`~uavbench.formulations.solvers.base.BendersProblem`.

SCIP builds the epigraph (auxiliary) variable itself, solves the subproblems as LPs at candidate
master solutions (LP, pseudo and heuristic ones) and adds its own optimality and feasibility cuts
(``benderscut_opt``, ``benderscut_feas``) from the subproblem LP's duals and Farkas proof.

Quirks kept here:

* The default plugin maps master columns to subproblem columns **by name**; names must be unique.
* Master presolve is turned off and strong dual reductions disallowed (presolve would fix master
  columns by dual arguments that ignore the subproblems' cost), and ``benders/copybenders`` off
  (sub-SCIPs of heuristics would otherwise copy the decomposition); this is how PySCIPOpt's own
  Benders test runs it.
* The subproblem's copies of the master's columns are declared with the master's type; SCIP fixes
  them, and treats the subproblem as convex (an LP) since its own columns are all continuous.
* The answer's objective includes the auxiliary variable; cut counts come from SCIP's statistics.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
import warnings
from typing import Any

import numpy as np

from uavbench.formulations.model import Cut, LinearModel
from uavbench.formulations.solvers.base import BendersProblem, SolveOptions, SolverResult, Status, stopwatch


def _scip_model(ps: Any, model: LinearModel, options: SolveOptions, add_row: Any) -> tuple[Any, list[Any]]:
    scip = ps.Model(model.name or "uavbench")
    scip.hideOutput(not options.verbose)
    scip.setParam("display/verblevel", 4 if options.verbose else 0)
    scip.setParam("misc/catchctrlc", False)
    variables = []
    for j in range(model.num_vars):
        lb, ub = float(model.lb[j]), float(model.ub[j])
        binary = bool(model.is_integer[j]) and lb == 0.0 and ub == 1.0
        variables.append(
            scip.addVar(
                name=model.var_names[j],
                vtype="B" if binary else ("I" if model.is_integer[j] else "C"),
                lb=None if math.isinf(lb) else lb,
                ub=None if math.isinf(ub) else ub,
                obj=float(model.objective[j]),
            )
        )
    csr = model.matrix.tocsr()
    for r in range(model.num_rows):
        start, end = csr.indptr[r], csr.indptr[r + 1]
        nz = [(int(csr.indices[k]), float(csr.data[k])) for k in range(start, end) if csr.data[k] != 0.0]
        if not nz:
            continue
        lo, up = float(model.row_lower[r]), float(model.row_upper[r])
        cut = Cut(tuple(i for i, _ in nz), tuple(c for _, c in nz), lo, up)
        add_row(scip, variables, cut, name=model.row_names[r])
    return scip, variables


def _benders_statistics(scip: Any) -> dict[str, object]:
    """Cut and call counts from SCIP's statistics text (the only place PySCIPOpt exposes them)."""
    fd, path = tempfile.mkstemp(suffix=".stats")
    os.close(fd)
    try:
        scip.writeStatistics(path)
        with open(path, encoding="utf-8", errors="replace") as fh:
            text = fh.read()
    except Exception:  # noqa: BLE001 - statistics are a nicety
        return {}
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
    out: dict[str, object] = {}
    block = text.split("Benders Decomp     :", 1)
    if len(block) == 2:
        # rows: "  default : ExecTime SetupTime Calls Found ..." then one indented row per cut kind
        for line in block[1].splitlines()[1:]:
            m = re.match(r"(\s+)(\S+)\s*:\s*(.*)", line)
            if not m:
                break
            nums = m.group(3).split()
            if len(nums) < 4:
                continue
            if m.group(2) == "default":
                out["benders_calls"] = int(float(nums[2]))
                out["benders_cuts_found"] = int(float(nums[3]))
            else:
                out[f"benders_{m.group(2)}_cuts"] = int(float(nums[3]))
    return out


def solve_benders_default(adapter: Any, problem: BendersProblem, options: SolveOptions) -> SolverResult:
    """Solve with SCIP's default Benders plugin; ``adapter`` is the ScipAdapter (for its row builder).
    May raise: the adapter's :meth:`~SolverAdapter.solve_benders` turns that into an error result."""
    ps = adapter._import()
    master_model = problem.master
    names = set(master_model.var_names)
    if len(names) != master_model.num_vars:
        return SolverResult(Status.ERROR, message="scip-benders: master column names are not unique")
    for sub in problem.subproblems:
        if sub.is_integer[[n not in names for n in sub.var_names]].any():
            return SolverResult(
                Status.NOT_APPLICABLE, message="scip-benders: a subproblem has integer columns of its own"
            )
    with stopwatch() as build:
        master, variables = _scip_model(ps, master_model, options, adapter.add_row)
        master.setParam("limits/gap", float(options.mip_rel_gap))
        master.setParam("limits/absgap", float(options.mip_abs_gap))
        master.setParam("parallel/maxnthreads", 1)
        if options.time_limit_s is not None:
            master.setParam("limits/time", max(float(options.time_limit_s), 0.0))
        master.setPresolve(ps.SCIP_PARAMSETTING.OFF)
        master.setBoolParam("misc/allowstrongdualreds", False)
        master.setBoolParam("benders/copybenders", False)
        subs = [_scip_model(ps, sub, options, adapter.add_row)[0] for sub in problem.subproblems]
        master.initBendersDefault(subs[0] if len(subs) == 1 else dict(enumerate(subs)))
    with stopwatch() as run:
        master.optimize()
    scip_status = str(master.getStatus())
    extra: dict[str, object] = {"threads_used": 1, **_benders_statistics(master)}
    x = None
    objective = None
    if master.getNSols() > 0:
        sol = master.getBestSol()
        x = np.array([master.getSolVal(sol, v) for v in variables], dtype=float)
        objective = float(master.getSolObjVal(sol))
    dual_bound = float(master.getDualbound())
    bound = None if (not math.isfinite(dual_bound) or master.isInfinity(abs(dual_bound))) else dual_bound
    status_map = {
        "optimal": Status.OPTIMAL,
        "gaplimit": Status.OPTIMAL,
        "infeasible": Status.INFEASIBLE,
        "timelimit": Status.TIME_LIMIT,
    }
    status = status_map.get(scip_status, Status.ERROR)  # the base errs on optimal without a point
    nodes = int(master.getNTotalNodes())
    try:
        with warnings.catch_warnings():  # deprecated (freed with the master) in PySCIPOpt 6, needed before
            warnings.simplefilter("ignore", DeprecationWarning)
            master.freeBendersSubproblems()
    except Exception:  # noqa: BLE001 - freeing is best effort
        pass
    return SolverResult(
        status=status,
        x=x,
        objective=objective,
        bound=bound,
        nodes=nodes,
        solve_time_s=run[0],
        build_time_s=build[0],
        message=scip_status,
        extra=extra,
    )
