"""Benders decomposition of the paper's P3 (section III-B): master P8 in (x, theta), subproblem P5 in y.

The master keeps the routing binaries x (degree rows P1.1-P1.3) and one epigraph variable theta >= 0
(valid: every C^T and y is non-negative). For an integral x-bar the subproblem

    P5:  g(x-bar) = min sum C^T_ij y_ij   s.t.  flow_i: sum_j y_ij - sum_j y_ji = 1   (alpha_i, free)
                                               y_0i = 0                          (beta_i, free)
                                               0 <= y_ij <= K x-bar_ij           (gamma_ij >= 0)

has the dual P6, max sum alpha_i - K sum x-bar_ij gamma_ij. An optimal dual point gives the optimality
cut ``theta >= sum alpha - K sum gamma_ij x_ij``; a ray of P6 (a Farkas certificate of P5) gives the
feasibility cut ``sum alpha - K sum gamma_ij x_ij <= 0``.

Two ways to separate:

* **LP**: build P5 and hand it to any adapter with :meth:`solve_lp` (HiGHS, Clarabel, OSQP); read
  alpha from the flow rows' duals and gamma from the bound duals of y (or, on infeasibility, from the
  Farkas certificate). Inexact duals are used as they come unless ``repair`` is set.
* **Closed form** (Lemma 2): x-bar fixes y. A trip 0 -> i1 -> ... -> ir -> 0 carries y = k on the arc
  out of its k-th sensor, so ``g = sum C^T f``; complementary slackness on those arcs fixes
  ``alpha_i = C^T-cost of the rest of i's trip down to the depot``, and the least gamma that makes
  (alpha, gamma) dual feasible is ``gamma_ij = max(0, alpha_i - alpha_j - C^T_ij)`` (alpha_0 = 0,
  gamma_0j = 0 since beta is free). A cycle S that misses the depot makes P5 infeasible; the ray
  alpha = 1 on S, gamma = 1 on the arcs leaving S gives ``K x(delta+(S)) >= |S|``.

Strengthening, beyond the paper:

* ``pareto`` (Magnanti-Wong): among the optimal duals at x-bar take one that is best at a core point
  x0 (here x0_ij = 1/K, inside the master's LP hull). On the LP route this is one more LP (in the
  primal form of Papadakos, with a free variable eta); in closed form the only freedom left after the
  minimal gamma is a common shift t of alpha on a single trip through all K sensors (whose last arc
  carries y = K), chosen by a one-dimensional concave maximisation.
* ``sec``: replace each feasibility cut by the subtour-elimination row ``x(delta+(S)) >= 1`` for every
  cycle S of x-bar that misses the depot (the Benders row is the same with right side |S|/K).

Three routes use this module: ``benders`` (Algorithm 1, a master MILP re-solved per iteration),
``benders-bc`` (one branch-and-bound tree; the cuts are lazy rows from the adapter's incumbent
callback; incumbents are rounded first) and ``benders-scip`` (SCIP's own Benders framework, driven
through the adapter's :meth:`solve_benders`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import (
    DecompositionFormulation,
    DirectResult,
    FormulationInfo,
    trips_from_successors,
)
from uavbench.formulations.model import INF, Cut, LinearModel, ModelBuilder, Separator
from uavbench.formulations.solvers.base import (
    BendersProblem,
    Capability,
    LPResult,
    SolveOptions,
    Status,
)
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

#: names of ``SolveOptions.subproblem_solver`` that select the closed-form separation
CLOSED_FORM_NAMES = (None, "", "closed-form", "closed", "none")
#: a cut is added when the incumbent's theta falls short of g by more than this (relative to max(1, g))
OPTIMALITY_TOL = 1e-9
#: dual infeasibility above this (relative to max(1, max C^T)) makes an LP cut "suspect"
DUAL_FEAS_TOL = 1e-9


# -- the data both problems share ------------------------------------------------------------------


@dataclass(frozen=True)
class BendersData:
    """Arcs, costs and column positions. Master columns: x of arc a at a, theta last."""

    num_sensors: int
    arcs: tuple[tuple[int, int], ...]
    tail: np.ndarray
    head: np.ndarray
    cost_x: np.ndarray  # C^E of every arc (weights.energy * E)
    cost_y: np.ndarray  # C^T of every arc (weights.aoi_sum * T)
    cost_matrix_y: np.ndarray  # C^T as a (K+1) x (K+1) matrix
    position: dict[tuple[int, int], int]

    @staticmethod
    def of(instance: Instance, weights: Weights) -> BendersData:
        k = instance.num_sensors
        arcs = tuple((i, j) for i in range(k + 1) for j in range(k + 1) if i != j)
        tail = np.array([a[0] for a in arcs], dtype=int)
        head = np.array([a[1] for a in arcs], dtype=int)
        cmat = weights.aoi_sum * np.asarray(instance.time_s, dtype=float)
        return BendersData(
            num_sensors=k,
            arcs=arcs,
            tail=tail,
            head=head,
            cost_x=weights.energy * np.asarray(instance.energy_j, dtype=float)[tail, head],
            cost_y=cmat[tail, head],
            cost_matrix_y=cmat,
            position={a: n for n, a in enumerate(arcs)},
        )

    @property
    def num_arcs(self) -> int:
        return len(self.arcs)

    @property
    def theta(self) -> int:
        return self.num_arcs

    @property
    def from_depot(self) -> np.ndarray:
        return self.tail == 0

    def successors(self, xbar: np.ndarray) -> dict[int, list[int]]:
        succ: dict[int, list[int]] = {}
        for a in np.flatnonzero(xbar[: self.num_arcs] > 0.5):
            succ.setdefault(int(self.tail[a]), []).append(int(self.head[a]))
        return succ

    def trips(self, xbar: np.ndarray) -> Trips:
        return trips_from_successors(self.num_sensors, self.successors(xbar))


def build_master(data: BendersData, name: str = "benders-master") -> LinearModel:
    """P8 without cuts: x binary with the degree rows, theta >= 0 with cost 1."""
    k = data.num_sensors
    b = ModelBuilder(name)
    for a, (i, j) in enumerate(data.arcs):
        b.add_var(f"x_{i}_{j}", 0.0, 1.0, integer=True, cost=float(data.cost_x[a]))
    b.add_var("theta", 0.0, INF, cost=1.0)
    pos = data.position
    b.add_row(
        [(pos[0, j], 1.0) for j in range(1, k + 1)] + [(pos[i, 0], -1.0) for i in range(1, k + 1)],
        0.0, 0.0, "depot_balance",
    )
    for j in range(1, k + 1):
        b.add_row([(pos[i, j], 1.0) for i in range(k + 1) if i != j], 1.0, 1.0, f"in_{j}")
        b.add_row([(pos[j, i], 1.0) for i in range(k + 1) if i != j], 1.0, 1.0, f"out_{j}")
    return b.build(formulation=name, num_sensors=k)


# -- closed-form subproblem (Lemma 2) --------------------------------------------------------------


def cycles_missing_depot(data: BendersData, xbar: np.ndarray) -> list[list[int]]:
    """Sensors not reached from the depot, grouped into the cycles of x-bar (in arc order)."""
    succ = data.successors(xbar)
    reached = {s for trip in trips_from_successors(data.num_sensors, succ) for s in trip}
    left = [s for s in range(1, data.num_sensors + 1) if s not in reached]
    cycles: list[list[int]] = []
    seen: set[int] = set()
    for start in left:
        if start in seen:
            continue
        cycle = [start]
        seen.add(start)
        node = succ.get(start, [start])[0]
        while node != start and node not in seen and node != 0:
            cycle.append(node)
            seen.add(node)
            node = succ.get(node, [start])[0]
        cycles.append(cycle)
    return cycles


def closed_form_alpha(data: BendersData, trips: Trips) -> np.ndarray:
    """alpha_i (index 0 the depot, always 0): C^T-cost from sensor i down to the depot along its trip."""
    c = data.cost_matrix_y
    alpha = np.zeros(data.num_sensors + 1)
    for trip in trips:
        rest = 0.0
        nxt = 0
        for s in reversed(trip):
            rest += c[s, nxt]
            alpha[s] = rest
            nxt = s
    return alpha


def closed_form_value(data: BendersData, trips: Trips) -> float:
    """g(x-bar) = sum over trips of sum_k k * C^T(arc out of the k-th sensor) = sum of alpha."""
    return float(closed_form_alpha(data, trips).sum())


def minimal_gamma(data: BendersData, alpha: np.ndarray) -> np.ndarray:
    """The least gamma >= 0 with (alpha, gamma) feasible for P6, per arc (0 on arcs out of the depot)."""
    gamma = np.maximum(0.0, alpha[data.tail] - alpha[data.head] - data.cost_y)
    gamma[data.from_depot] = 0.0
    return gamma


def pareto_shift(data: BendersData, trips: Trips, alpha: np.ndarray, core: np.ndarray) -> float:
    """The Magnanti-Wong shift t >= 0 of alpha on a single full trip (its last arc has y = K, so
    gamma there may be t > 0): the smallest t maximising the cut value at the core point."""
    k = data.num_sensors
    if len(trips) != 1 or len(trips[0]) != k or k < 1:
        return 0.0
    last = trips[0][-1]
    pos = data.position

    def value(t: float) -> float:
        shifted = alpha.copy()
        shifted[1:] += t
        gamma = minimal_gamma(data, shifted)
        gamma[pos[last, 0]] = max(gamma[pos[last, 0]], t)
        return float(shifted[1:].sum() - k * np.dot(gamma, core))

    # breakpoints: where alpha_i + t crosses C^T_i0 on the other arcs into the depot
    c = data.cost_matrix_y
    points = sorted({0.0, *(float(c[i, 0] - alpha[i]) for i in range(1, k + 1) if c[i, 0] - alpha[i] > 0)})
    best_t, best_v = 0.0, value(0.0)
    for t in points:
        v = value(t)
        if v > best_v + 1e-12 * max(1.0, abs(best_v)):
            best_t, best_v = t, v
    return best_t


# -- cuts ------------------------------------------------------------------------------------------


def optimality_cut(data: BendersData, alpha_sum: float, gamma: np.ndarray, kind: str = "optimality") -> Cut:
    """theta + K sum gamma_a x_a >= sum alpha."""
    k = data.num_sensors
    nz = np.flatnonzero(gamma > 0)
    return Cut(
        (data.theta, *(int(a) for a in nz)),
        (1.0, *(float(k * gamma[a]) for a in nz)),
        lower=float(alpha_sum),
        kind=kind,
    )


def feasibility_cut(data: BendersData, alpha_sum: float, gamma: np.ndarray, kind: str = "feasibility") -> Cut:
    """K sum gamma_a x_a >= sum alpha (a ray of P6), scaled so that its largest coefficient is 1."""
    k = data.num_sensors
    nz = np.flatnonzero(gamma > 0)
    coefs = k * gamma[nz]
    scale = float(coefs.max()) if nz.size else 1.0
    return Cut(
        tuple(int(a) for a in nz), tuple(float(c / scale) for c in coefs), lower=float(alpha_sum) / scale, kind=kind
    )


def out_arcs(data: BendersData, members: Sequence[int]) -> np.ndarray:
    inside = np.zeros(data.num_sensors + 1, dtype=bool)
    inside[list(members)] = True
    return np.flatnonzero(inside[data.tail] & ~inside[data.head])


def ray_cut(data: BendersData, members: Sequence[int]) -> Cut:
    """The closed-form ray for a depot-missing set S: K x(delta+(S)) >= |S| (as x(delta+(S)) >= |S|/K)."""
    arcs = out_arcs(data, members)
    return Cut(tuple(int(a) for a in arcs), (1.0,) * len(arcs), lower=len(members) / data.num_sensors,
               kind="feasibility")


def subtour_cut(data: BendersData, members: Sequence[int]) -> Cut:
    """Subtour elimination: x(delta+(S)) >= 1 for a set S of sensors."""
    arcs = out_arcs(data, members)
    return Cut(tuple(int(a) for a in arcs), (1.0,) * len(arcs), lower=1.0, kind="sec")


def dual_infeasibility(data: BendersData, alpha: np.ndarray, gamma: np.ndarray, homogeneous: bool) -> float:
    """Largest violation of P6's rows (P6.2, P6.3) by (alpha, gamma); rows of a ray have right side 0."""
    rhs = 0.0 if homogeneous else data.cost_y
    viol = alpha[data.tail] - alpha[data.head] - gamma - rhs
    viol = viol[~data.from_depot]
    neg = np.maximum(-gamma, 0.0)
    return float(max(viol.max(initial=0.0), neg.max(initial=0.0)))


# -- separation ------------------------------------------------------------------------------------


@dataclass
class SeparationResult:
    feasible: bool
    value: float | None  # g(x-bar) when feasible
    cuts: list[Cut]
    kind: str  # "optimality", "feasibility" or "sec"
    cycles: list[list[int]]
    time_s: float
    lp_time_s: float = 0.0
    lp_status: str = ""
    dual_infeasibility: float = 0.0
    error: str | None = None
    extra: dict[str, object] = field(default_factory=dict)


class Separation:
    """Computes g(x-bar) and the Benders cut at x-bar, in closed form or through an LP adapter."""

    def __init__(
        self,
        data: BendersData,
        lp_adapter: object | None = None,
        lp_options: SolveOptions | None = None,
        *,
        pareto: bool = False,
        sec: bool = False,
        repair: bool = False,
        round_values: bool = True,
    ) -> None:
        self.data = data
        self.lp = lp_adapter
        self.lp_options = lp_options or SolveOptions()
        self.pareto = pareto
        self.sec = sec
        self.repair = repair
        self.round_values = round_values
        k = data.num_sensors
        self.core = np.full(data.num_arcs, 1.0 / max(k, 1))
        self._p5 = build_subproblem(data, np.zeros(data.num_arcs)) if lp_adapter is not None else None
        self.scale = max(1.0, float(np.abs(data.cost_y).max(initial=0.0)))

    @property
    def route(self) -> str:
        return "closed-form" if self.lp is None else f"lp:{getattr(self.lp, 'name', '?')}"

    def separate(self, values: np.ndarray) -> SeparationResult:
        start = time.perf_counter()
        x = np.asarray(values, dtype=float)[: self.data.num_arcs]
        if self.round_values:
            x = np.round(x)
        res = self._closed(x) if self.lp is None else self._lp(x)
        res.time_s = time.perf_counter() - start
        return res

    # closed form

    def _closed(self, x: np.ndarray) -> SeparationResult:
        data = self.data
        cycles = cycles_missing_depot(data, x)
        if cycles:
            return self._infeasible_closed(cycles)
        trips = data.trips(x)
        alpha = closed_form_alpha(data, trips)
        if self.pareto:
            t = pareto_shift(data, trips, alpha, self.core)
        else:
            t = 0.0
        value = float(alpha.sum())
        if t > 0:
            alpha = alpha.copy()
            alpha[1:] += t
        gamma = minimal_gamma(data, alpha)
        if t > 0:
            a = data.position[trips[0][-1], 0]
            gamma[a] = max(gamma[a], t)
        cut = optimality_cut(data, float(alpha[1:].sum()), gamma)
        return SeparationResult(True, value, [cut], "optimality", [], 0.0, extra={"pareto_shift": t})

    def _infeasible_closed(self, cycles: list[list[int]]) -> SeparationResult:
        if self.sec:
            return SeparationResult(False, None, [subtour_cut(self.data, c) for c in cycles], "sec", cycles, 0.0)
        union = sorted(s for c in cycles for s in c)
        return SeparationResult(False, None, [ray_cut(self.data, union)], "feasibility", cycles, 0.0)

    # LP

    def _lp(self, x: np.ndarray) -> SeparationResult:
        data = self.data
        cycles = cycles_missing_depot(data, x) if self.round_values or np.all((x == 0) | (x == 1)) else []
        if cycles and self.sec:
            return self._infeasible_closed(cycles)
        assert self._p5 is not None
        model = dataclasses.replace(self._p5, ub=data.num_sensors * np.maximum(x, 0.0))
        lp: LPResult = self.lp.solve_lp(model, self.lp_options)  # type: ignore[union-attr]
        lp_time = lp.solve_time_s + lp.build_time_s
        extra: dict[str, object] = {"lp_iterations": lp.iterations, "lp_message": lp.message}
        extra.update({k: v for k, v in lp.extra.items() if k in ("inexact", "polished")})
        k = data.num_sensors
        if lp.status == Status.OPTIMAL:
            assert lp.row_duals is not None and lp.col_duals is not None and lp.objective is not None
            value = float(lp.objective)
            if self.pareto:
                mw = self._pareto_lp(x, value)
                if mw.error is not None:
                    return mw
                alpha, gamma = mw.extra.pop("alpha"), mw.extra.pop("gamma")  # type: ignore[assignment]
                lp_time += mw.lp_time_s
            else:
                alpha = np.concatenate([[0.0], lp.row_duals[:k]])
                gamma = np.maximum(0.0, -lp.col_duals)
            if self.repair:
                gamma = minimal_gamma(data, alpha)
            infeas = dual_infeasibility(data, alpha, gamma, homogeneous=False) / self.scale
            cut = optimality_cut(data, float(alpha[1:].sum()), gamma)
            return SeparationResult(
                True, value, [cut], "optimality", [], 0.0, lp_time, lp.status.value, infeas, extra=extra
            )
        if lp.status == Status.INFEASIBLE:
            assert lp.farkas_rows is not None
            rows = lp.farkas_rows
            cols = lp.farkas_cols if lp.farkas_cols is not None else -(model.matrix.T @ rows)
            alpha = np.concatenate([[0.0], rows[:k]])
            gamma = np.maximum(0.0, -cols)
            if self.repair:
                gamma = np.maximum(0.0, alpha[data.tail] - alpha[data.head])
                gamma[data.from_depot] = 0.0
            scale = max(float(np.abs(alpha).max(initial=0.0)), 1e-300)
            infeas = dual_infeasibility(data, alpha / scale, gamma / scale, homogeneous=True)
            cut = feasibility_cut(data, float(alpha[1:].sum()), gamma)
            if cycles and not _cuts_off(cut, x):
                extra["ray_misses_x"] = True
            return SeparationResult(
                False, None, [cut], "feasibility", cycles, 0.0, lp_time, lp.status.value, infeas, extra=extra
            )
        return SeparationResult(
            False, None, [], "error", cycles, 0.0, lp_time, lp.status.value,
            error=f"{self.route} subproblem ended '{lp.status.value}': {lp.message}", extra=extra,
        )

    def _pareto_lp(self, x: np.ndarray, value: float) -> SeparationResult:
        """Magnanti-Wong in Papadakos' primal form: min C y - g eta  s.t.  flow rows = 1 + eta,
        y_0i = 0, y_a - K x-bar_a eta <= K x0_a; the duals of flow and capacity rows are the cut's."""
        model = build_pareto_subproblem(self.data, x, self.core, value)
        lp: LPResult = self.lp.solve_lp(model, self.lp_options)  # type: ignore[union-attr]
        t = lp.solve_time_s + lp.build_time_s
        if lp.status != Status.OPTIMAL or lp.row_duals is None:
            return SeparationResult(False, None, [], "error", [], 0.0, t, lp.status.value,
                                    error=f"{self.route} Magnanti-Wong LP ended '{lp.status.value}': {lp.message}")
        k = self.data.num_sensors
        alpha = np.concatenate([[0.0], lp.row_duals[:k]])
        gamma = np.maximum(0.0, -lp.row_duals[2 * k:])
        return SeparationResult(True, value, [], "optimality", [], 0.0, t, extra={"alpha": alpha, "gamma": gamma})


def _cuts_off(cut: Cut, x: np.ndarray) -> bool:
    return cut.violation(np.concatenate([x, [0.0]])) > 1e-9 * max(1.0, abs(cut.lower))


def build_subproblem(data: BendersData, xbar: np.ndarray) -> LinearModel:
    """P5 exactly as the paper writes it: flow rows, the rows y_0i = 0, and 0 <= y <= K x-bar as bounds."""
    k = data.num_sensors
    b = ModelBuilder("benders-subproblem-P5")
    for a, (i, j) in enumerate(data.arcs):
        b.add_var(f"y_{i}_{j}", 0.0, float(k * xbar[a]), cost=float(data.cost_y[a]))
    pos = data.position
    for i in range(1, k + 1):
        terms = [(pos[i, j], 1.0) for j in range(k + 1) if j != i] + [(pos[j, i], -1.0) for j in range(k + 1) if j != i]
        b.add_row(terms, 1.0, 1.0, f"flow_{i}")
    for i in range(1, k + 1):
        b.add_row([(pos[0, i], 1.0)], 0.0, 0.0, f"no_flow_from_depot_{i}")
    return b.build(formulation="benders-subproblem", num_sensors=k)


def build_pareto_subproblem(data: BendersData, xbar: np.ndarray, core: np.ndarray, value: float) -> LinearModel:
    """Rows: K flow rows (with -eta), K rows y_0i = 0, one capacity row per arc (with -K x-bar eta)."""
    k = data.num_sensors
    base = build_subproblem(data, np.zeros(data.num_arcs))
    n = data.num_arcs
    eta_col = np.concatenate([-np.ones(k), np.zeros(k)])
    top = sp.hstack([base.matrix, sp.csr_matrix(eta_col.reshape(-1, 1))], format="csr")
    cap = sp.hstack([sp.identity(n, format="csr"), sp.csr_matrix((-k * xbar).reshape(-1, 1))], format="csr")
    return LinearModel(
        name="benders-subproblem-magnanti-wong",
        var_names=[*base.var_names, "eta"],
        lb=np.concatenate([np.zeros(n), [-INF]]),
        ub=np.full(n + 1, INF),
        is_integer=np.zeros(n + 1, dtype=bool),
        implied_integer=np.zeros(n + 1, dtype=bool),
        objective=np.concatenate([data.cost_y, [-value]]),
        objective_constant=0.0,
        matrix=sp.vstack([top, cap], format="csr"),
        row_lower=np.concatenate([base.row_lower, np.full(n, -INF)]),
        row_upper=np.concatenate([base.row_upper, k * core]),
        row_names=[*base.row_names, *(f"cap_{i}_{j}" for i, j in data.arcs)],
    )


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

    def record(self, res: SeparationResult, added: Sequence[Cut]) -> None:
        self.separations += 1
        self.separation_time_s += res.time_s
        self.lp_time_s += res.lp_time_s
        self.max_dual_infeasibility = max(self.max_dual_infeasibility, res.dual_infeasibility)
        if res.dual_infeasibility > DUAL_FEAS_TOL:
            self.suspect_cuts += len(added)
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
        }


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(deadline - time.perf_counter(), 1e-3)


# -- Algorithm 1 -----------------------------------------------------------------------------------


class BendersFormulation(DecompositionFormulation):
    """Algorithm 1: solve the relaxed master MILP to optimality, separate at its x, add the cut(s),
    repeat until LB and UB meet (gap tolerance of the options), an iteration limit or the time limit.

    LB is the master's proven bound (plus nothing: theta is in the master), UB the best
    ``C^E x + g(x)`` found. A master answer that repeats an x already separated cannot improve LB
    further by that cut; the loop then stops and reports the gap it has (optimal if within 1e-6).
    """

    info = FormulationInfo(
        "benders", "decomposition", "multi", False, "classic Benders (Algorithm 1): master MILP + dual subproblem"
    )
    pareto = False
    sec = False

    def __init__(self, *, pareto: bool | None = None, sec: bool | None = None, repair: bool = False,
                 warm_start: bool = True, max_iterations: int = 100_000) -> None:
        if pareto is not None:
            self.pareto = pareto
        if sec is not None:
            self.sec = sec
        self.repair = repair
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
        sep = Separation(data, lp, dataclasses.replace(options, mip_start=None), pareto=self.pareto, sec=self.sec,
                         repair=self.repair)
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
        tol_rel = max(options.mip_rel_gap, 0.0)
        tol_abs = max(options.mip_abs_gap, 0.0)
        for k in range(1, self.max_iterations + 1):
            remaining = _remaining(deadline)
            if remaining is not None and deadline is not None and time.perf_counter() >= deadline:
                status, message = "time_limit", f"time limit after {k - 1} iterations"
                break
            start_vec = None
            if use_start and best_x is not None:
                start_vec = np.concatenate([best_x, [_theta_for(best_x, best_ub - float(data.cost_x @ best_x), cuts,
                                                                data.theta)]])
            mopts = dataclasses.replace(options, time_limit_s=remaining, mip_start=start_vec)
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
            xv = np.asarray(res.x, dtype=float)
            xbar = np.round(xv[: data.num_arcs])
            lb_k = float(res.bound) if res.bound is not None else float(res.objective)
            lb = max(lb, lb_k)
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
            iterations.append({
                "iteration": k,
                "lower_bound": lb,
                "master_objective": float(res.objective) if res.objective is not None else None,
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
            })
            gap = best_ub - lb
            if math.isfinite(best_ub) and gap <= max(tol_rel * abs(best_ub), tol_abs):
                status, message = "optimal", f"bounds met after {k} iterations"
                break
            if repeated:
                rel = gap / max(abs(best_ub), 1e-10) if math.isfinite(best_ub) else math.inf
                if rel <= 1e-6:
                    status, message = "optimal", f"master repeated an x after {k} iterations; gap {rel:.1e}"
                else:
                    status, message = "feasible", f"stalled: master repeated an x with gap {rel:.2e} (inexact cuts?)"
                break
        else:
            status, message = ("feasible" if best_x is not None else "error"), (
                f"iteration limit {self.max_iterations} reached")
        elapsed = time.perf_counter() - start
        extra: dict[str, object] = {
            "iterations": iterations,
            "num_iterations": len(iterations),
            "separation": sep.route,
            "pareto": self.pareto,
            "sec": self.sec,
            "repair": self.repair,
            "master_time_s": master_time,
            "master_nodes": nodes,
            "master_solver": getattr(adapter, "name", "?"),
            **stats.to_dict(),
        }
        if best_x is None:
            return DirectResult(status if status != "optimal" else "error", None, None,
                                lb if math.isfinite(lb) else None, elapsed, message, extra)
        bound = min(lb, best_ub) if math.isfinite(lb) else None
        return DirectResult(status, data.trips(best_x), best_ub, bound, elapsed, message, extra)


def _theta_for(x: np.ndarray, g: float, cuts: Sequence[Cut], theta_col: int) -> float:
    """A theta that makes (x, theta) satisfy every cut so far (g itself when the cuts are valid)."""
    theta = g
    full = np.concatenate([x, [0.0]])
    for cut in cuts:
        if theta_col in cut.index:
            rest = cut.activity(full)
            theta = max(theta, cut.lower - rest)
    return theta


class StrongBendersFormulation(BendersFormulation):
    info = FormulationInfo(
        "benders-strong", "decomposition", "multi", False,
        "classic Benders with Pareto-optimal (Magnanti-Wong) and subtour-elimination cuts",
    )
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


class BendersBranchAndCutFormulation(DecompositionFormulation):
    """One branch-and-bound tree on P8 without cuts; every integral incumbent goes (rounded) to the
    separation, whose violated rows the adapter adds as lazy constraints. Adapters without
    :attr:`Capability.LAZY_CONSTRAINTS` make the route not applicable (their capability set says why).

    The claimed objective is the solver's own ``C^E x + theta``; it is replaced by ``C^E x + g(x)``
    only when theta agrees with g to the lazy-row tolerance (1e-6), so a solver that accepted an
    incumbent without its cut shows up as a checker mismatch, never as a silent wrong optimum.
    """

    info = FormulationInfo(
        "benders-bc", "decomposition", "multi", False,
        "branch-and-cut Benders: Benders cuts as lazy rows on every incumbent", uses_lazy_constraints=True,
    )
    pareto = False
    sec = False

    def __init__(self, *, pareto: bool | None = None, sec: bool | None = None, repair: bool = False,
                 round_values: bool = True) -> None:
        if pareto is not None:
            self.pareto = pareto
        if sec is not None:
            self.sec = sec
        self.repair = repair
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
        sep = Separation(data, lp, dataclasses.replace(options, mip_start=None, time_limit_s=None),
                         pareto=self.pareto, sec=self.sec, repair=self.repair, round_values=self.round_values)
        stats = CutStats()
        separator: Separator = BendersSeparator(sep, stats)
        res = adapter.solve(master, dataclasses.replace(options, mip_start=None), separator)  # type: ignore[attr-defined]
        elapsed = time.perf_counter() - start
        extra: dict[str, object] = {
            "separation": sep.route,
            "pareto": self.pareto,
            "sec": self.sec,
            "repair": self.repair,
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
            return DirectResult(st, None, None, res.bound, elapsed, f"{res.status.value}: {res.message}", extra)
        xv = np.asarray(res.x, dtype=float)
        xbar = np.round(xv[: data.num_arcs])
        theta = float(xv[data.theta])
        claimed = float(res.objective) if res.objective is not None else float(data.cost_x @ xbar) + theta
        check = Separation(data).separate(xbar)  # the exact g of the answer, for the claim only
        if check.feasible and check.value is not None:
            extra["theta_minus_g"] = theta - check.value
            if abs(theta - check.value) <= 1e-6 * max(1.0, abs(check.value)):
                claimed = float(data.cost_x @ xbar) + check.value
        status = "optimal" if res.status == Status.OPTIMAL else "time_limit"
        bound = None if res.bound is None else min(float(res.bound), claimed)
        return DirectResult(status, data.trips(xbar), claimed, bound, elapsed, res.message, extra)


class StrongBendersBranchAndCutFormulation(BendersBranchAndCutFormulation):
    info = FormulationInfo(
        "benders-bc-strong", "decomposition", "multi", False,
        "branch-and-cut Benders with Pareto-optimal and subtour-elimination lazy rows", uses_lazy_constraints=True,
    )
    pareto = True
    sec = True


# -- SCIP's Benders framework -----------------------------------------------------------------------


def build_framework_subproblem(data: BendersData) -> LinearModel:
    """P5 with x as (master-copy) columns: y first, then x under the master's names; rows: flow,
    y_0i = 0, and the linking rows y_ij - K x_ij <= 0."""
    k = data.num_sensors
    n = data.num_arcs
    b = ModelBuilder("benders-subproblem-framework")
    for a, (i, j) in enumerate(data.arcs):
        b.add_var(f"y_{i}_{j}", 0.0, float(k), cost=float(data.cost_y[a]))
    for i, j in data.arcs:
        b.add_var(f"x_{i}_{j}", 0.0, 1.0, integer=True)
    pos = data.position
    for i in range(1, k + 1):
        terms = [(pos[i, j], 1.0) for j in range(k + 1) if j != i] + [(pos[j, i], -1.0) for j in range(k + 1) if j != i]
        b.add_row(terms, 1.0, 1.0, f"flow_{i}")
    for i in range(1, k + 1):
        b.add_row([(pos[0, i], 1.0)], 0.0, 0.0, f"no_flow_from_depot_{i}")
    for a, (i, j) in enumerate(data.arcs):
        b.add_row([(a, 1.0), (n + a, -float(k))], upper=0.0, name=f"cap_{i}_{j}")
    return b.build(formulation="benders-subproblem", num_sensors=k)


class FrameworkBendersFormulation(DecompositionFormulation):
    """The master (x, degree rows) and P5 with x-copies handed to a solver's own Benders framework
    (SCIP's default Benders plugin: it adds the epigraph variable and generates the cuts itself)."""

    info = FormulationInfo(
        "benders-scip", "decomposition", "multi", False,
        "the solver's own Benders framework (SCIP default Benders plugin)",
    )

    def solve(self, instance: Instance, weights: Weights, adapter: object, options: object) -> DirectResult:
        assert isinstance(options, SolveOptions)
        start = time.perf_counter()
        if Capability.BENDERS_FRAMEWORK not in adapter.capabilities:  # type: ignore[attr-defined]
            return DirectResult("not_applicable", None, None, None, 0.0,
                                f"{getattr(adapter, 'name', '?')} has no Benders framework of its own (SCIP has)")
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
        problem = BendersProblem(master=master, subproblems=[build_framework_subproblem(data)])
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
