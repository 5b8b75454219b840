"""Benders decomposition of the paper's P3 (section III-B) as three routes.

* ``benders`` - Algorithm 1 as written: solve the relaxed master MILP (P8 with the cuts so far) to
  optimality with the user's MILP adapter, separate at its x, add the cut, repeat until the lower
  bound (the master's) and the upper bound (best ``C^E x + g(x)``) meet, or an iteration or time
  limit. Every iteration is recorded (bounds, cut type, times) in ``extra['iterations']``.
* ``benders-bc`` - one branch-and-bound tree; every integral incumbent is rounded and separated, and
  its violated cuts go back as lazy rows through the adapter's callback. Adapters without
  :attr:`Capability.LAZY_CONSTRAINTS` make the route not applicable, with their reason.
* ``benders-scip`` - the master and the subproblem handed to a solver's own Benders framework
  (SCIP's default Benders plugin) through :meth:`SolverAdapter.solve_benders`.

The subproblem and its cuts live in :mod:`uavbench.formulations.benders_cuts`. Separation runs in
closed form (Lemma 2) unless ``SolveOptions.subproblem_solver`` names an LP adapter (``highs``,
``clarabel``, ``osqp``, ...), whose duals and Farkas rays are then used as they come; each such cut's
worst possible error (from the duals' infeasibility, :meth:`Subproblem.cut_error_bound`) is tracked,
and an "optimal" answer whose cuts may be wrong by more than the suite's 1e-6 is reported "feasible",
with the reason, and its bound shifted by that error. The ``-strong``
variants add the three strengthenings: the tightened subproblem P5+, Pareto-optimal
(Magnanti-Wong) optimality cuts and subtour-elimination feasibility cuts.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import DecompositionFormulation, DirectResult, FormulationInfo
from uavbench.formulations.benders_cuts import (
    DUAL_FEAS_TOL,
    BendersData,
    Separation,
    SeparationResult,
    build_master,
)
from uavbench.formulations.model import Cut, LinearModel, Separator
from uavbench.formulations.solvers.base import BendersProblem, Capability, SolveOptions, Status
from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

#: names of ``SolveOptions.subproblem_solver`` that select the closed-form separation
CLOSED_FORM_NAMES = (None, "", "closed-form", "closed", "none")
#: a cut is added when the incumbent's theta falls short of g by more than this (relative to max(1, g))
OPTIMALITY_TOL = 1e-9
#: an "optimal" claim stands only while every optimality cut's worst error (from inexact LP duals,
#: :meth:`Subproblem.cut_error_bound`) is within this relative to max(1, |objective|), and every
#: feasibility cut's (scaled to a largest coefficient of 1) within FEASIBILITY_CUT_ERROR_TOL;
#: past that the answer is reported "feasible" with the reason: optimality was not proven
CUT_ERROR_RTOL = 1e-6
FEASIBILITY_CUT_ERROR_TOL = 1e-6


# -- options shared by the routes ------------------------------------------------------------------


def lp_adapter_for(options: SolveOptions) -> tuple[object | None, str | None]:
    """The subproblem LP adapter named by ``options.subproblem_solver`` (None: closed form), or why
    it cannot serve."""
    name = options.subproblem_solver
    if name in CLOSED_FORM_NAMES:
        return None, None
    from uavbench.formulations.solvers import UnknownSolver, get_solver

    try:
        adapter = get_solver(str(name))
    except UnknownSolver as exc:
        return None, str(exc)
    caps = adapter.capabilities
    missing = [c.value for c in (Capability.LP_DUALS, Capability.FARKAS_RAYS) if c not in caps]
    if missing:
        return None, f"subproblem solver {name} lacks {', '.join(missing)}"
    probe = adapter.probe()
    if not probe.available:
        return None, f"subproblem solver {name} is not available: {probe.reason}"
    return adapter, None


@dataclass
class CutStats:
    optimality: int = 0
    feasibility: int = 0
    sec: int = 0
    separations: int = 0
    separation_time_s: float = 0.0
    lp_time_s: float = 0.0
    max_dual_infeasibility: float = 0.0
    suspect_cuts: int = 0
    inexact_lp: int = 0
    max_optimality_cut_error: float = 0.0
    max_feasibility_cut_error: float = 0.0

    def record(self, res: SeparationResult, added: Sequence[Cut]) -> None:
        self.separations += 1
        self.separation_time_s += res.time_s
        self.lp_time_s += res.lp_time_s
        self.max_dual_infeasibility = max(self.max_dual_infeasibility, res.dual_infeasibility)
        if res.dual_infeasibility > DUAL_FEAS_TOL:
            self.suspect_cuts += len(added)
        if added and res.kind == "optimality":
            self.max_optimality_cut_error = max(self.max_optimality_cut_error, res.cut_error)
        elif added and res.kind == "feasibility":
            self.max_feasibility_cut_error = max(self.max_feasibility_cut_error, res.cut_error)
        if res.extra.get("inexact"):
            self.inexact_lp += 1
        for cut in added:
            if cut.kind == "optimality":
                self.optimality += 1
            elif cut.kind == "sec":
                self.sec += 1
            else:
                self.feasibility += 1

    def to_dict(self) -> dict[str, object]:
        return {
            "optimality_cuts": self.optimality,
            "feasibility_cuts": self.feasibility,
            "sec_cuts": self.sec,
            "separations": self.separations,
            "separation_time_s": self.separation_time_s,
            "subproblem_lp_time_s": self.lp_time_s,
            "max_dual_infeasibility": self.max_dual_infeasibility,
            "suspect_cuts": self.suspect_cuts,
            "inexact_lp_answers": self.inexact_lp,
            "max_optimality_cut_error": self.max_optimality_cut_error,
            "max_feasibility_cut_error": self.max_feasibility_cut_error,
        }

    def unproven(self, objective: float) -> str | None:
        """Why an "optimal" answer is not proven by these cuts (inexact duals), or None."""
        reasons = []
        if self.max_optimality_cut_error > CUT_ERROR_RTOL * max(1.0, abs(objective)):
            reasons.append(f"optimality cuts may overstate g by up to {self.max_optimality_cut_error:.2e}")
        if self.max_feasibility_cut_error > FEASIBILITY_CUT_ERROR_TOL:
            reasons.append(f"feasibility cuts may remove feasible x by up to {self.max_feasibility_cut_error:.2e}")
        if not reasons:
            return None
        return (
            f"optimality not proven: {self.suspect_cuts} cut(s) from inexact LP duals "
            f"(dual infeasibility up to {self.max_dual_infeasibility:.2e}): " + "; ".join(reasons)
        )

    def safe_bound(self, bound: float | None) -> float | None:
        """A lower bound that still holds with the cuts' errors: shifted by the optimality cuts' worst
        error, none at all when a feasibility cut may have removed a feasible x."""
        if bound is None or self.max_feasibility_cut_error > FEASIBILITY_CUT_ERROR_TOL:
            return None
        return bound - self.max_optimality_cut_error


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(deadline - time.perf_counter(), 1e-3)


class _BendersOptions:
    """The cut choices every route shares; the registered variants differ only in them."""

    tight = False
    pareto = False
    sec = False

    def _configure(self, tight: bool | None, pareto: bool | None, sec: bool | None, repair: bool) -> None:
        if tight is not None:
            self.tight = tight
        if pareto is not None:
            self.pareto = pareto
        if sec is not None:
            self.sec = sec
        self.repair = repair

    def _separation(
        self, data: BendersData, lp: object | None, options: SolveOptions, round_values: bool = True
    ) -> Separation:
        lp_options = dataclasses.replace(options, mip_start=None, time_limit_s=None)
        return Separation(
            data,
            lp,
            lp_options,
            tight=self.tight,
            pareto=self.pareto,
            sec=self.sec,
            repair=self.repair,
            round_values=round_values,
        )

    def _describe(self, sep: Separation) -> dict[str, object]:
        return {
            "separation": sep.route,
            "tight": self.tight,
            "pareto": self.pareto,
            "sec": self.sec,
            "repair": self.repair,
        }


# -- Algorithm 1 -----------------------------------------------------------------------------------


class BendersFormulation(_BendersOptions, DecompositionFormulation):
    """Algorithm 1: solve the relaxed master MILP to optimality, separate at its x, add the cut(s),
    repeat until LB and UB meet (the options' gap tolerances), an iteration limit or the time limit.

    LB is the master's proven bound, UB the best ``C^E x + g(x)`` found. When the master returns an
    x already separated, its cut is in the master, so LB has reached that x's value up to the
    master's feasibility tolerance; the loop stops there and reports the gap it has (optimal if
    within 1e-6 relative, otherwise "feasible" with the reason). The best x so far is passed to the
    next master as a start when the adapter takes one (it changes no bound, only the master's work).
    """

    info = FormulationInfo(
        "benders", "decomposition", "multi", False, "classic Benders (Algorithm 1): master MILP + dual subproblem"
    )

    def __init__(
        self,
        *,
        tight: bool | None = None,
        pareto: bool | None = None,
        sec: bool | None = None,
        repair: bool = False,
        warm_start: bool = True,
        max_iterations: int = 100_000,
    ) -> None:
        self._configure(tight, pareto, sec, repair)
        self.warm_start = warm_start
        self.max_iterations = max_iterations

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        assert isinstance(options, SolveOptions)
        start = time.perf_counter()
        deadline = None if options.time_limit_s is None else start + options.time_limit_s
        data = BendersData.of(instance, weights)
        master = build_master(data, self.info.name + "-master")
        reason = adapter.can_solve(master)  # type: ignore[attr-defined]
        if reason is not None:
            return DirectResult("not_applicable", None, None, None, 0.0, f"master: {reason}")
        lp, why = lp_adapter_for(options)
        if why is not None:
            return DirectResult("not_applicable", None, None, None, 0.0, why)
        sep = self._separation(data, lp, options)
        stats = CutStats()
        cuts: list[Cut] = []
        seen: set[bytes] = set()
        iterations: list[dict[str, object]] = []
        best_ub, best_x = math.inf, None
        lb = -math.inf
        status, message = "error", ""
        use_start = self.warm_start and Capability.MIP_START in adapter.capabilities  # type: ignore[attr-defined]
        master_time = 0.0
        nodes = 0
        for k in range(1, self.max_iterations + 1):
            if deadline is not None and time.perf_counter() >= deadline:
                status, message = "time_limit", f"time limit after {k - 1} iterations"
                break
            start_vec = None
            if use_start and best_x is not None:
                theta0 = _theta_for(best_x, best_ub - float(data.cost_x @ best_x), cuts, data.theta)
                start_vec = np.concatenate([best_x, [theta0]])
            mopts = dataclasses.replace(options, time_limit_s=_remaining(deadline), mip_start=start_vec)
            t0 = time.perf_counter()
            res = adapter.solve(master.with_rows(cuts), mopts)  # type: ignore[attr-defined]
            t_master = time.perf_counter() - t0
            master_time += t_master
            nodes += int(res.nodes or 0)
            if res.status == Status.TIME_LIMIT:
                status, message = "time_limit", f"time limit in the master of iteration {k}"
                if res.bound is not None:
                    lb = max(lb, float(res.bound))
                break
            if res.status != Status.OPTIMAL or res.x is None:
                status, message = "error", f"master of iteration {k} ended '{res.status.value}': {res.message}"
                break
            xbar = np.round(np.asarray(res.x, dtype=float)[: data.num_arcs])
            lb = max(lb, float(res.bound) if res.bound is not None else float(res.objective))
            sres = sep.separate(xbar)
            if sres.error is not None:
                status, message = "error", f"iteration {k}: {sres.error}"
                break
            ub_k = math.inf
            if sres.feasible:
                assert sres.value is not None
                ub_k = float(data.cost_x @ xbar) + sres.value
                if ub_k < best_ub:
                    best_ub, best_x = ub_k, xbar.copy()
            key = np.packbits(xbar.astype(bool)).tobytes()
            repeated = key in seen
            seen.add(key)
            new_cuts = [] if repeated else list(sres.cuts)
            cuts.extend(new_cuts)
            stats.record(sres, new_cuts)
            iterations.append(
                {
                    "iteration": k,
                    "lower_bound": lb,
                    "master_objective": None if res.objective is None else float(res.objective),
                    "upper_bound": ub_k if math.isfinite(ub_k) else None,
                    "best_upper_bound": best_ub if math.isfinite(best_ub) else None,
                    "cut_type": sres.kind if new_cuts else "none",
                    "cuts_added": len(new_cuts),
                    "subtours": len(sres.cycles),
                    "master_time_s": t_master,
                    "master_nodes": res.nodes,
                    "subproblem_time_s": sres.time_s,
                    "subproblem_lp_time_s": sres.lp_time_s,
                    "dual_infeasibility": sres.dual_infeasibility,
                }
            )
            gap = best_ub - lb
            tol = max(options.mip_rel_gap * abs(best_ub), options.mip_abs_gap) if math.isfinite(best_ub) else 0.0
            if math.isfinite(best_ub) and gap <= tol:
                status, message = "optimal", f"bounds met after {k} iterations"
                break
            if repeated:
                rel = gap / max(abs(best_ub), 1e-10) if math.isfinite(best_ub) else math.inf
                if rel <= 1e-6:
                    status, message = "optimal", f"master repeated an x after {k} iterations (gap {rel:.1e})"
                else:
                    status, message = "feasible", f"stalled: master repeated an x with gap {rel:.2e}"
                break
        else:
            status = "feasible" if best_x is not None else "error"
            message = f"iteration limit {self.max_iterations} reached"
        elapsed = time.perf_counter() - start
        extra: dict[str, object] = {
            "iterations": iterations,
            "num_iterations": len(iterations),
            **self._describe(sep),
            "master_time_s": master_time,
            "master_nodes": nodes,
            "nodes": nodes,
            "master_solver": getattr(adapter, "name", "?"),
            **stats.to_dict(),
        }
        safe_lb = stats.safe_bound(lb if math.isfinite(lb) else None)
        if best_x is None:
            return DirectResult(
                "time_limit" if status == "time_limit" else "error", None, None, safe_lb, elapsed, message, extra
            )
        why = stats.unproven(best_ub)
        if status == "optimal" and why is not None:
            status, message = "feasible", f"{message}; {why}"
        bound = None if safe_lb is None else min(safe_lb, best_ub)
        return DirectResult(status, data.trips(best_x), best_ub, bound, elapsed, message, extra)


def _theta_for(x: np.ndarray, g: float, cuts: Sequence[Cut], theta_col: int) -> float:
    """A theta that makes (x, theta) satisfy every cut so far (g itself when the cuts are valid)."""
    theta = g
    full = np.concatenate([x, [0.0]])
    for cut in cuts:
        if theta_col in cut.index:
            theta = max(theta, cut.lower - cut.activity(full))
    return theta


class StrongBendersFormulation(BendersFormulation):
    info = FormulationInfo(
        "benders-strong",
        "decomposition",
        "multi",
        False,
        "classic Benders with the tightened subproblem, Pareto-optimal and subtour-elimination cuts",
    )
    tight = True
    pareto = True
    sec = True


# -- branch-and-cut Benders --------------------------------------------------------------------------


class BendersSeparator:
    """The lazy-row callback: integral incumbent (x, theta) in, violated Benders rows out."""

    def __init__(self, separation: Separation, stats: CutStats) -> None:
        self.separation = separation
        self.stats = stats
        self.data = separation.data

    def __call__(self, values: np.ndarray) -> list[Cut]:
        res = self.separation.separate(values)
        if res.error is not None:
            raise RuntimeError(res.error)
        if not res.feasible:
            self.stats.record(res, res.cuts)
            return list(res.cuts)
        assert res.value is not None
        theta = float(values[self.data.theta])
        if theta < res.value - OPTIMALITY_TOL * max(1.0, abs(res.value)):
            self.stats.record(res, res.cuts)
            return list(res.cuts)
        self.stats.record(res, [])
        return []


class BendersBranchAndCutFormulation(_BendersOptions, DecompositionFormulation):
    """One branch-and-bound tree on P8 without cuts; every integral incumbent goes (rounded) to the
    separation, whose violated rows the adapter adds as lazy constraints.

    The claimed objective is the solver's own ``C^E x + theta``; it is replaced by ``C^E x + g(x)``
    only when theta does not fall short of g (1e-6 relative), so a solver that accepted an incumbent
    without its cut shows up as a checker mismatch, never as a silent wrong optimum. A theta above g
    (a heuristic incumbent at a time limit) is the incumbent's true cost C^E x + g; the solver's bound
    is then passed on uncapped, so that an "optimal" one above that cost is a mismatch too.
    """

    info = FormulationInfo(
        "benders-bc",
        "decomposition",
        "multi",
        False,
        "branch-and-cut Benders: Benders cuts as lazy rows on every incumbent",
        uses_lazy_constraints=True,
    )

    def __init__(
        self,
        *,
        tight: bool | None = None,
        pareto: bool | None = None,
        sec: bool | None = None,
        repair: bool = False,
        round_values: bool = True,
    ) -> None:
        self._configure(tight, pareto, sec, repair)
        self.round_values = round_values

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        assert isinstance(options, SolveOptions)
        start = time.perf_counter()
        data = BendersData.of(instance, weights)
        master = build_master(data, self.info.name + "-master")
        reason = adapter.can_solve(master, lazy=True)  # type: ignore[attr-defined]
        if reason is not None:
            return DirectResult("not_applicable", None, None, None, 0.0, reason)
        lp, why = lp_adapter_for(options)
        if why is not None:
            return DirectResult("not_applicable", None, None, None, 0.0, why)
        sep = self._separation(data, lp, options, self.round_values)
        stats = CutStats()
        separator: Separator = BendersSeparator(sep, stats)
        res = adapter.solve(master, dataclasses.replace(options, mip_start=None), separator)  # type: ignore[attr-defined]
        elapsed = time.perf_counter() - start
        extra: dict[str, object] = {
            **self._describe(sep),
            "nodes": res.nodes,
            "lazy_rows_added": res.lazy_rows_added,
            "solver_message": res.message,
            "master_solver": getattr(adapter, "name", "?"),
            **{k: v for k, v in res.extra.items() if k in ("separator_calls", "incumbents_rejected")},
            **stats.to_dict(),
        }
        if res.status == Status.NOT_APPLICABLE:
            return DirectResult("not_applicable", None, None, None, elapsed, res.message, extra)
        if res.x is None or res.status in (Status.ERROR, Status.INFEASIBLE, Status.UNBOUNDED):
            st = "time_limit" if res.status == Status.TIME_LIMIT else "error"
            return DirectResult(
                st, None, None, stats.safe_bound(res.bound), elapsed, f"{res.status.value}: {res.message}", extra
            )
        xv = np.asarray(res.x, dtype=float)
        xbar = np.round(xv[: data.num_arcs])
        theta = float(xv[data.theta])
        claimed = float(res.objective) if res.objective is not None else float(data.cost_x @ xbar) + theta
        agrees = False
        if not data.cycles_missing_depot(xbar):
            g = data.value(data.trips(xbar))  # the answer's exact g, used for the claim only
            extra["theta_minus_g"] = theta - g
            tol = 1e-6 * max(1.0, abs(g))
            agrees = abs(theta - g) <= tol
            if theta - g >= -tol:
                # theta does not understate g, so x really costs C^E x + g (a heuristic incumbent at a time
                # limit can carry a theta above g); a theta below g keeps the solver's claim: a mismatch
                claimed = float(data.cost_x @ xbar) + g
        status = "optimal" if res.status == Status.OPTIMAL else "time_limit"
        message = res.message
        why = stats.unproven(claimed)
        if status == "optimal" and why is not None:
            status, message = "feasible", f"{message}; {why}"
        safe = stats.safe_bound(None if res.bound is None else float(res.bound))
        # the solver's bound is capped at the answer only where theta = g (tolerance noise); otherwise it is
        # passed on as it is, so that a bound above a checked cost shows as a mismatch
        bound = None if safe is None else (min(safe, claimed) if agrees else safe)
        return DirectResult(status, data.trips(xbar), claimed, bound, elapsed, message, extra)


class StrongBendersBranchAndCutFormulation(BendersBranchAndCutFormulation):
    info = FormulationInfo(
        "benders-bc-strong",
        "decomposition",
        "multi",
        False,
        "branch-and-cut Benders with the tightened subproblem, Pareto-optimal and subtour-elimination lazy rows",
        uses_lazy_constraints=True,
    )
    tight = True
    pareto = True
    sec = True


# -- SCIP's Benders framework -----------------------------------------------------------------------


def build_framework_subproblem(data: BendersData, tight: bool = False) -> LinearModel:
    """The subproblem with x as columns (copies of the master's, under the same names): y first, then
    x; rows ``A y - R x (sense) r0`` of :class:`~uavbench.formulations.benders_cuts.Subproblem`."""
    from uavbench.formulations.benders_cuts import Subproblem

    sub = Subproblem(data, tight)
    n = data.num_arcs
    lower, upper = sub._sides(sub.r0)
    matrix = sp.hstack([sub.A, -sub.R], format="csr")
    return LinearModel(
        name="benders-subproblem-framework",
        var_names=[*(f"y_{i}_{j}" for i, j in data.arcs), *(f"x_{i}_{j}" for i, j in data.arcs)],
        lb=np.zeros(2 * n),
        ub=np.concatenate([np.full(n, float(data.num_sensors)), np.ones(n)]),
        is_integer=np.concatenate([np.zeros(n, dtype=bool), np.ones(n, dtype=bool)]),
        implied_integer=np.zeros(2 * n, dtype=bool),
        objective=np.concatenate([data.cost_y, np.zeros(n)]),
        objective_constant=0.0,
        matrix=matrix,
        row_lower=lower,
        row_upper=upper,
        row_names=list(sub.row_names),
        metadata={"linking_columns": n},
    )


class FrameworkBendersFormulation(DecompositionFormulation):
    """The master (x, degree rows) and P5 with x-copies handed to a solver's own Benders framework
    (SCIP's default Benders plugin: it adds the epigraph variable and generates the cuts itself)."""

    info = FormulationInfo(
        "benders-scip",
        "decomposition",
        "multi",
        False,
        "the solver's own Benders framework (SCIP default Benders plugin)",
    )

    def __init__(self, *, tight: bool = False) -> None:
        self.tight = tight

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        assert isinstance(options, SolveOptions)
        start = time.perf_counter()
        if Capability.BENDERS_FRAMEWORK not in adapter.capabilities:  # type: ignore[attr-defined]
            return DirectResult(
                "not_applicable",
                None,
                None,
                None,
                0.0,
                f"{getattr(adapter, 'name', '?')} has no Benders framework of its own (SCIP has)",
            )
        data = BendersData.of(instance, weights)
        full_master = build_master(data, "benders-scip-master")
        n = data.num_arcs
        keep = np.arange(n)
        master = LinearModel(
            name=full_master.name,
            var_names=full_master.var_names[:n],
            lb=full_master.lb[keep],
            ub=full_master.ub[keep],
            is_integer=full_master.is_integer[keep],
            implied_integer=full_master.implied_integer[keep],
            objective=full_master.objective[keep],
            objective_constant=0.0,
            matrix=full_master.matrix[:, keep].tocsr(),
            row_lower=full_master.row_lower,
            row_upper=full_master.row_upper,
            row_names=full_master.row_names,
            metadata=dict(full_master.metadata),
        )
        problem = BendersProblem(master=master, subproblems=[build_framework_subproblem(data, self.tight)])
        res = adapter.solve_benders(problem, options)  # type: ignore[attr-defined]
        elapsed = time.perf_counter() - start
        extra: dict[str, object] = {"nodes": res.nodes, "solver_message": res.message, **res.extra}
        if res.status == Status.NOT_APPLICABLE:
            return DirectResult("not_applicable", None, None, None, elapsed, res.message, extra)
        if res.x is None or res.status in (Status.ERROR, Status.INFEASIBLE, Status.UNBOUNDED):
            st = "time_limit" if res.status == Status.TIME_LIMIT else "error"
            return DirectResult(st, None, None, res.bound, elapsed, f"{res.status.value}: {res.message}", extra)
        xbar = np.round(np.asarray(res.x, dtype=float)[:n])
        status = "optimal" if res.status == Status.OPTIMAL else "time_limit"
        return DirectResult(status, data.trips(xbar), res.objective, res.bound, elapsed, res.message, extra)
