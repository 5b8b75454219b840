"""The Benders subproblem of P3 and its cuts: the LP route (any adapter with duals and rays) and the
closed form (Lemma 2), both producing a dual vector over the same rows, so that one derivation turns
either into a cut.

The subproblem, for an x-bar of the master (paper's P5, ``tight=False``)::

    min  sum C^T_a y_a
    s.t. flow_i:   sum_j y_ij - sum_j y_ji = 1            i = 1..K       (alpha_i, free)
         depot_i:  y_0i = 0                               i = 1..K       (beta_i,  free)
         cap_a:    y_a <= u_a x-bar_a                     every arc a    (-gamma_a <= 0)
         y >= 0

with u_a = K. The tightened subproblem P5+ (``tight=True``) keeps every integral point's value
(Lemma 2: y is the count of sensors since the last departure) and adds, for arcs a = (i, j) out of a
sensor i, the floors

         floor1_a: y_a >= x-bar_a                                         (mu_a >= 0)
         floor2_a: y_a >= 2 x-bar_a - x-bar_0i                            (nu_a >= 0)

with caps u_a = K - 1 into sensors and K into the depot. Every right side is affine in x, so a dual
vector pi over these rows gives the cut ``theta >= sum_r pi_r rhs_r(x)`` (or ``sum_r pi_r rhs_r(x) <= 0``
for a ray), valid for every x whenever pi is dual feasible: ``c - A^T pi >= 0`` (``-A^T pi >= 0`` for a
ray) with the sign of each one-sided row's multiplier right.

The dual P6 is highly degenerate: at an integral x-bar the primal y is unique, while every arc with
x-bar = 0 leaves gamma (and mu) free, beta absorbs the depot arcs, and on P5+ each trip's first two
arcs have tight floors, so the potentials alpha themselves can move. Which optimal dual is chosen
decides the cut's strength elsewhere; ``pareto`` picks one that is (close to) best at the core point
x0 = 1/K (Magnanti-Wong): exactly by one more LP on the LP route (Papadakos' primal form), by
coordinate ascent on the free parameters in closed form.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.base import trips_from_successors
from uavbench.formulations.model import INF, Cut, LinearModel, ModelBuilder
from uavbench.formulations.solvers.base import LPResult, SolveOptions, Status
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

#: dual infeasibility above this (relative to max(1, max C^T)) makes an LP cut "suspect"
DUAL_FEAS_TOL = 1e-9

_EQ, _LE, _GE = 0, 1, 2


# -- arcs and costs ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class BendersData:
    """Arcs, costs and master column positions (x of arc a at a, theta last)."""

    num_sensors: int
    arcs: tuple[tuple[int, int], ...]
    tail: np.ndarray
    head: np.ndarray
    cost_x: np.ndarray  # C^E per arc (weights.energy * E)
    cost_y: np.ndarray  # C^T per arc (weights.aoi_sum * T)
    position: dict[tuple[int, int], int]

    @staticmethod
    def of(instance: Instance, weights: Weights) -> BendersData:
        k = instance.num_sensors
        arcs = tuple((i, j) for i in range(k + 1) for j in range(k + 1) if i != j)
        tail = np.array([a[0] for a in arcs], dtype=int)
        head = np.array([a[1] for a in arcs], dtype=int)
        return BendersData(
            num_sensors=k,
            arcs=arcs,
            tail=tail,
            head=head,
            cost_x=weights.energy * np.asarray(instance.energy_j, dtype=float)[tail, head],
            cost_y=weights.aoi_sum * np.asarray(instance.time_s, dtype=float)[tail, head],
            position={a: n for n, a in enumerate(arcs)},
        )

    @property
    def num_arcs(self) -> int:
        return len(self.arcs)

    @property
    def theta(self) -> int:
        return self.num_arcs

    def successors(self, xbar: np.ndarray) -> dict[int, list[int]]:
        succ: dict[int, list[int]] = {}
        for a in np.flatnonzero(np.asarray(xbar)[: self.num_arcs] > 0.5):
            succ.setdefault(int(self.tail[a]), []).append(int(self.head[a]))
        return succ

    def trips(self, xbar: np.ndarray) -> Trips:
        return trips_from_successors(self.num_sensors, self.successors(xbar))

    def cycles_missing_depot(self, xbar: np.ndarray) -> list[list[int]]:
        """The sensors that no trip from the depot reaches, as the cycles of x-bar they lie on."""
        succ = self.successors(xbar)
        reached = {s for trip in trips_from_successors(self.num_sensors, succ) for s in trip}
        cycles: list[list[int]] = []
        seen: set[int] = set()
        for start in range(1, self.num_sensors + 1):
            if start in reached or start in seen:
                continue
            cycle = [start]
            seen.add(start)
            node = succ.get(start, [0])[0]
            while node not in (0, start) and node not in seen:
                cycle.append(node)
                seen.add(node)
                node = succ.get(node, [0])[0]
            cycles.append(cycle)
        return cycles

    def out_arcs(self, members: Sequence[int]) -> np.ndarray:
        inside = np.zeros(self.num_sensors + 1, dtype=bool)
        inside[list(members)] = True
        return np.flatnonzero(inside[self.tail] & ~inside[self.head])

    def value(self, trips: Trips) -> float:
        """g(x-bar) by Lemma 2: the arc out of a trip's k-th sensor carries y = k."""
        total = 0.0
        for trip in trips:
            for k, s in enumerate(trip):
                nxt = trip[k + 1] if k + 1 < len(trip) else 0
                total += (k + 1) * float(self.cost_y[self.position[s, nxt]])
        return total


def build_master(data: BendersData, name: str = "benders-master") -> LinearModel:
    """P8 without cuts: x binary with the degree rows (P1.1-P1.3), theta >= 0 with cost 1."""
    k = data.num_sensors
    b = ModelBuilder(name)
    for a, (i, j) in enumerate(data.arcs):
        b.add_var(f"x_{i}_{j}", 0.0, 1.0, integer=True, cost=float(data.cost_x[a]))
    b.add_var("theta", 0.0, INF, cost=1.0)
    pos = data.position
    b.add_row(
        [(pos[0, j], 1.0) for j in range(1, k + 1)] + [(pos[i, 0], -1.0) for i in range(1, k + 1)],
        0.0,
        0.0,
        "depot_balance",
    )
    for j in range(1, k + 1):
        b.add_row([(pos[i, j], 1.0) for i in range(k + 1) if i != j], 1.0, 1.0, f"in_{j}")
        b.add_row([(pos[j, i], 1.0) for i in range(k + 1) if i != j], 1.0, 1.0, f"out_{j}")
    return b.build(formulation=name, num_sensors=k)


# -- the subproblem's rows -----------------------------------------------------------------------------


class Subproblem:
    """P5 (or P5+) as rows ``A y (sense) r0 + R x``, y >= 0; the LP route and the closed form both
    express their dual solutions over these rows."""

    def __init__(self, data: BendersData, tight: bool) -> None:
        self.data = data
        self.tight = tight
        k, n = data.num_sensors, data.num_arcs
        tail, head = data.tail, data.head
        self.cap = np.where(head == 0, float(k), float(k - 1) if tight else float(k))
        self.cap[tail == 0] = float(k)
        a_rows: list[int] = []
        a_cols: list[int] = []
        a_vals: list[float] = []
        r_rows: list[int] = []
        r_cols: list[int] = []
        r_vals: list[float] = []
        sense: list[int] = []
        r0: list[float] = []
        names: list[str] = []

        def row(
            cols_vals: list[tuple[int, float]], s: int, const: float, x_terms: list[tuple[int, float]], name: str
        ) -> int:
            r = len(sense)
            for c, v in cols_vals:
                a_rows.append(r)
                a_cols.append(c)
                a_vals.append(v)
            for c, v in x_terms:
                r_rows.append(r)
                r_cols.append(c)
                r_vals.append(v)
            sense.append(s)
            r0.append(const)
            names.append(name)
            return r

        pos = data.position
        for i in range(1, k + 1):
            terms = [(pos[i, j], 1.0) for j in range(k + 1) if j != i] + [
                (pos[j, i], -1.0) for j in range(k + 1) if j != i
            ]
            row(terms, _EQ, 1.0, [], f"flow_{i}")
        for i in range(1, k + 1):
            row([(pos[0, i], 1.0)], _EQ, 0.0, [], f"no_flow_from_depot_{i}")
        self.cap_row = np.array(
            [row([(a, 1.0)], _LE, 0.0, [(a, float(self.cap[a]))], f"cap_{i}_{j}") for a, (i, j) in enumerate(data.arcs)]
        )
        self.floor1_row = np.full(n, -1)
        self.floor2_row = np.full(n, -1)
        if tight:
            for a, (i, j) in enumerate(data.arcs):
                if i == 0:
                    continue
                self.floor1_row[a] = row([(a, 1.0)], _GE, 0.0, [(a, 1.0)], f"floor1_{i}_{j}")
                self.floor2_row[a] = row([(a, 1.0)], _GE, 0.0, [(a, 2.0), (pos[0, i], -1.0)], f"floor2_{i}_{j}")
        m = len(sense)
        self.num_rows = m
        self.A = sp.csr_matrix((a_vals, (a_rows, a_cols)), shape=(m, n))
        self.AT = self.A.T.tocsr()
        self.R = sp.csr_matrix((r_vals, (r_rows, r_cols)), shape=(m, n))
        self.RT = self.R.T.tocsr()
        self.sense = np.array(sense)
        self.r0 = np.array(r0)
        self.row_names = names
        self.flow_rows = np.arange(k)
        self.depot_rows = np.arange(k, 2 * k)

    # building LPs

    def rhs(self, x: np.ndarray) -> np.ndarray:
        return self.r0 + self.R @ np.asarray(x, dtype=float)[: self.data.num_arcs]

    def _sides(self, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lower = np.where(self.sense == _LE, -INF, rhs)
        upper = np.where(self.sense == _GE, INF, rhs)
        return lower, upper

    def model(self, x: np.ndarray) -> LinearModel:
        """The LP at x (any x, integral or not)."""
        n = self.data.num_arcs
        lower, upper = self._sides(self.rhs(x))
        return LinearModel(
            name="benders-subproblem-P5+" if self.tight else "benders-subproblem-P5",
            var_names=[f"y_{i}_{j}" for i, j in self.data.arcs],
            lb=np.zeros(n),
            ub=np.full(n, INF),
            is_integer=np.zeros(n, dtype=bool),
            implied_integer=np.zeros(n, dtype=bool),
            objective=self.data.cost_y.copy(),
            objective_constant=0.0,
            matrix=self.A,
            row_lower=lower,
            row_upper=upper,
            row_names=list(self.row_names),
        )

    def pareto_model(self, xbar: np.ndarray, core: np.ndarray, value: float) -> LinearModel:
        """Magnanti-Wong in Papadakos' primal form: min C y - g eta  s.t.  A y (sense) rhs(x0) + eta rhs(x-bar),
        y >= 0, eta free; its row duals are the optimal dual at x-bar that is best at x0."""
        n = self.data.num_arcs
        at_core = self.r0 + self.R @ core
        at_xbar = self.rhs(xbar)
        matrix = sp.hstack([self.A, sp.csr_matrix(-at_xbar.reshape(-1, 1))], format="csr")
        lower, upper = self._sides(at_core)
        return LinearModel(
            name="benders-subproblem-magnanti-wong",
            var_names=[*(f"y_{i}_{j}" for i, j in self.data.arcs), "eta"],
            lb=np.concatenate([np.zeros(n), [-INF]]),
            ub=np.full(n + 1, INF),
            is_integer=np.zeros(n + 1, dtype=bool),
            implied_integer=np.zeros(n + 1, dtype=bool),
            objective=np.concatenate([self.data.cost_y, [-value]]),
            objective_constant=0.0,
            matrix=matrix,
            row_lower=lower,
            row_upper=upper,
            row_names=list(self.row_names),
        )

    # from duals to cuts

    def cut_terms(self, pi: np.ndarray) -> tuple[float, np.ndarray]:
        """(const, coef) with ``sum_r pi_r rhs_r(x) = const + coef . x``."""
        pi = np.asarray(pi, dtype=float)
        return float(self.r0 @ pi), np.asarray(self.RT @ pi).ravel()

    def reduced_costs(self, pi: np.ndarray, homogeneous: bool) -> np.ndarray:
        base = np.zeros(self.data.num_arcs) if homogeneous else self.data.cost_y
        return base - np.asarray(self.AT @ pi).ravel()

    def infeasibility(self, pi: np.ndarray, homogeneous: bool) -> float:
        """Largest violation of dual feasibility: negative reduced costs and wrong-signed multipliers."""
        pi = np.asarray(pi, dtype=float)
        z = self.reduced_costs(pi, homogeneous)
        sign = np.concatenate([pi[self.sense == _LE].clip(min=0.0), (-pi[self.sense == _GE]).clip(min=0.0)])
        return float(max((-z).max(initial=0.0), sign.max(initial=0.0)))

    def slack_bound(self) -> np.ndarray:
        """Per row, the most its slack can be at any x in [0, 1]^n with y feasible: y_a <= cap_a, so
        a cap row's ``u_a x_a - y_a`` is at most cap_a, a floor's ``y_a - rhs`` at most cap_a + 1
        (floor2's right side is at least -1); equality rows have none."""
        bound = np.zeros(self.num_rows)
        bound[self.cap_row] = self.cap
        for rows in (self.floor1_row, self.floor2_row):
            has = rows >= 0
            bound[rows[has]] = self.cap[has] + 1.0
        return bound

    def cut_error_bound(self, pi: np.ndarray, homogeneous: bool) -> float:
        """How far the cut of an inexact pi can be wrong, at worst, anywhere in [0, 1]^n.

        For y feasible at x, ``C y = z y + pi A y`` with z the reduced costs; ``z y >= -sum_a z_a^- cap_a``
        and each wrong-signed multiplier loses at most ``|pi_r|`` times its row's largest slack. So
        ``g(x) >= pi rhs(x) - E`` (an optimality cut) and ``pi rhs(x) <= E`` at every feasible x (a ray),
        with E this bound: 0 for an exactly dual feasible pi. In the units of ``pi`` (a ray's cut is
        scaled afterwards by :meth:`feasibility_cut`; see :meth:`ray_scale`)."""
        pi = np.asarray(pi, dtype=float)
        z = self.reduced_costs(pi, homogeneous)
        wrong = np.where(self.sense == _LE, pi.clip(min=0.0), np.where(self.sense == _GE, (-pi).clip(min=0.0), 0.0))
        return float((-z).clip(min=0.0) @ self.cap + wrong @ self.slack_bound())

    def ray_scale(self, pi: np.ndarray) -> float:
        """The factor :meth:`feasibility_cut` divides a ray's cut by (its largest coefficient)."""
        _, coef = self.cut_terms(pi)
        nz = coef[coef != 0.0]
        return float(np.abs(nz).max()) if nz.size else 1.0

    def repair(self, pi: np.ndarray, homogeneous: bool) -> np.ndarray:
        """Dual feasible again: wrong signs clipped, then each negative reduced cost absorbed by its
        arc's cap multiplier (gamma grows by exactly the deficit; beta absorbs the depot arcs)."""
        pi = np.array(pi, dtype=float)
        pi[self.sense == _LE] = np.minimum(pi[self.sense == _LE], 0.0)
        pi[self.sense == _GE] = np.maximum(pi[self.sense == _GE], 0.0)
        z = self.reduced_costs(pi, homogeneous)
        short = z < 0
        pi[self.cap_row[short]] += z[short]
        return pi

    def optimality_cut(self, pi: np.ndarray, kind: str = "optimality") -> Cut:
        """theta - coef . x >= const."""
        const, coef = self.cut_terms(pi)
        nz = np.flatnonzero(coef != 0.0)
        return Cut(
            (self.data.theta, *(int(a) for a in nz)), (1.0, *(float(-coef[a]) for a in nz)), lower=const, kind=kind
        )

    def feasibility_cut(self, pi: np.ndarray, kind: str = "feasibility") -> Cut:
        """-coef . x >= const (a ray), scaled so that its largest coefficient is 1."""
        const, coef = self.cut_terms(pi)
        nz = np.flatnonzero(coef != 0.0)
        scale = float(np.abs(coef[nz]).max()) if nz.size else 1.0
        return Cut(
            tuple(int(a) for a in nz), tuple(float(-coef[a] / scale) for a in nz), lower=const / scale, kind=kind
        )


def cut_value(cut: Cut, x: np.ndarray) -> float:
    """For an optimality cut the theta it demands at x; for a feasibility cut how far x falls short
    of it (> 0: the cut removes x, <= 0: x satisfies it)."""
    full = np.concatenate([np.asarray(x, dtype=float), [0.0]])
    return cut.lower - cut.activity(full)


# -- the closed form (Lemma 2) ---------------------------------------------------------------------------


class ClosedForm:
    """The optimal dual at an integral x-bar built directly, and the ray of a depot-missing cycle.

    alpha_i is the C^T-cost from sensor i down to the depot along its trip (complementary slackness on
    the trip's arcs, all of which carry y > 0 except the one out of the depot); beta_i = C^T_0i + alpha_i
    prices the depot arcs to zero; on every other arc the least gamma with a non-negative reduced cost.
    That is the unstrengthened cut. With ``pareto``, the free parts of the optimal face are used at the
    core point x0 = 1/K: mu = the positive reduced cost on each arc with x-bar = 0 (P5+ only), and the
    potentials are moved by the trip-arc knobs that complementary slackness leaves free - lowering
    alpha upstream of a trip's first arc (its floors are tight) and second arc (floor2 tight), raising
    it upstream of an arc at its cap (a trip through all K sensors) - by coordinate ascent.
    """

    PASSES = 4

    def __init__(self, sub: Subproblem, pareto: bool) -> None:
        self.sub = sub
        self.data = sub.data
        self.pareto = pareto
        k = self.data.num_sensors
        self.core = np.full(self.data.num_arcs, 1.0 / max(k, 1))
        # the weight at the core of one unit of each arc's multipliers
        self.w_mu = self.core.copy()
        self.w_gamma = self.sub.cap * self.core

    def ray(self, members: Sequence[int]) -> np.ndarray:
        """alpha = 1 on S, gamma = 1 on the arcs leaving S (beta = alpha): a ray of P6."""
        sub, data = self.sub, self.data
        pi = np.zeros(sub.num_rows)
        members = list(members)
        pi[sub.flow_rows[np.asarray(members) - 1]] = 1.0
        pi[sub.depot_rows[np.asarray(members) - 1]] = 1.0
        pi[sub.cap_row[data.out_arcs(members)]] = -1.0
        return pi

    def dual(self, trips: Trips) -> tuple[np.ndarray, dict[str, object]]:
        """The optimal dual vector at the x-bar whose trips are given (pi over the subproblem's rows)."""
        data, sub = self.data, self.sub
        k = data.num_sensors
        on_trip = np.zeros(data.num_arcs, dtype=bool)
        knobs: list[tuple[int, str, np.ndarray, float]] = []  # (row, kind, shift of alpha, weight)
        for trip in trips:
            prev = 0
            for s in trip:
                on_trip[data.position[prev, s]] = True
                prev = s
            on_trip[data.position[prev, 0]] = True
            if not self.pareto:
                continue
            for m, s in enumerate(trip):
                nxt = trip[m + 1] if m + 1 < len(trip) else 0
                a = data.position[s, nxt]
                f = m + 1
                upstream = np.zeros(k + 1)
                upstream[trip[: m + 1]] = 1.0
                if sub.tight and f == 1:
                    knobs.append((int(sub.floor1_row[a]), "lower", -upstream, float(self.w_mu[a])))
                if sub.tight and f == 2:
                    w = 2.0 * self.core[a] - self.core[data.position[0, s]]
                    knobs.append((int(sub.floor2_row[a]), "lower", -upstream, float(w)))
                if f == sub.cap[a]:
                    knobs.append((int(sub.cap_row[a]), "raise", upstream, -float(self.w_gamma[a])))
        alpha = self._potentials(trips, np.zeros(len(knobs)), knobs)
        values = np.zeros(len(knobs))
        off = ~on_trip & (data.tail != 0)
        if self.pareto and knobs:
            values = self._ascent(trips, knobs, off)
            alpha = self._potentials(trips, values, knobs)
        pi = self._assemble(alpha, off, knobs, values)
        return pi, {"knobs": len(knobs), "knob_total": float(values.sum())}

    def _potentials(
        self, trips: Trips, values: np.ndarray, knobs: list[tuple[int, str, np.ndarray, float]]
    ) -> np.ndarray:
        alpha = np.zeros(self.data.num_sensors + 1)
        c = self.data.cost_y
        pos = self.data.position
        for trip in trips:
            rest = 0.0
            nxt = 0
            for s in reversed(trip):
                rest += c[pos[s, nxt]]
                alpha[s] = rest
                nxt = s
        for v, (_, _, shift, _) in zip(values, knobs, strict=True):
            alpha += v * shift
        return alpha

    def _off_value(self, sigma: np.ndarray, off: np.ndarray) -> np.ndarray:
        """Core-point value of the arcs with x-bar = 0 for slack matrices sigma (rows: candidates)."""
        w_pos = self.w_mu[off] if (self.pareto and self.sub.tight) else 0.0
        return np.where(sigma >= 0, sigma * w_pos, sigma * self.w_gamma[off]).sum(axis=-1)

    def _ascent(self, trips: Trips, knobs: list[tuple[int, str, np.ndarray, float]], off: np.ndarray) -> np.ndarray:
        data = self.data
        tail, head = data.tail[off], data.head[off]
        c = data.cost_y[off]
        values = np.zeros(len(knobs))
        for _ in range(self.PASSES):
            changed = False
            for q, (_, _, shift, weight) in enumerate(knobs):
                alpha = self._potentials(trips, values, knobs)
                sigma = c - alpha[tail] + alpha[head]
                slope = -(shift[tail] - shift[head])
                cur = values[q]
                moving = slope != 0
                cands = np.unique(np.concatenate([[0.0, cur], (cur - sigma[moving] / slope[moving])]))
                cands = cands[cands >= 0]
                sig = sigma[None, :] + (cands - cur)[:, None] * slope[None, :]
                total = (cands - cur) * (shift[1:].sum() + weight) + self._off_value(sig, off)
                best = int(np.argmax(total))
                here = int(np.argmin(np.abs(cands - cur)))
                if total[best] > total[here] + 1e-12 * max(1.0, abs(total[here])):
                    values[q] = float(cands[best])
                    changed = True
            if not changed:
                break
        return values

    def _assemble(
        self, alpha: np.ndarray, off: np.ndarray, knobs: list[tuple[int, str, np.ndarray, float]], values: np.ndarray
    ) -> np.ndarray:
        sub, data = self.sub, self.data
        pi = np.zeros(sub.num_rows)
        pi[sub.flow_rows] = alpha[1:]
        for v, (row, kind, _, _) in zip(values, knobs, strict=True):
            pi[row] += v if kind == "lower" else -v
        # beta prices y_0i to a zero reduced cost; remaining deficits go to gamma, surpluses to mu
        depot_arcs = np.array([data.position[0, i] for i in range(1, data.num_sensors + 1)], dtype=int)
        pi[sub.depot_rows] = data.cost_y[depot_arcs] + alpha[1:]
        z = sub.reduced_costs(pi, homogeneous=False)
        short = z < 0
        pi[sub.cap_row[short]] += z[short]
        if self.pareto and sub.tight:
            surplus = off & (z > 0)
            pi[sub.floor1_row[surplus]] += z[surplus]
        return pi


# -- separation ------------------------------------------------------------------------------------------


@dataclass
class SeparationResult:
    feasible: bool
    value: float | None  # g(x-bar) when feasible
    cuts: list[Cut]
    kind: str  # "optimality", "feasibility", "sec" or "error"
    cycles: list[list[int]]
    time_s: float = 0.0
    lp_time_s: float = 0.0
    lp_status: str = ""
    dual_infeasibility: float = 0.0
    #: the cut's worst error anywhere (Subproblem.cut_error_bound, in the cut's own units): 0 in closed form
    cut_error: float = 0.0
    error: str | None = None
    extra: dict[str, object] = field(default_factory=dict)


class Separation:
    """g(x-bar) and the Benders cut at x-bar, in closed form or through an LP adapter's ``solve_lp``.

    ``round_values`` (default) rounds x-bar first: solvers hand callbacks values up to ~1e-6 away
    from 0/1, and the LP at such a point is a different LP (a full trip's last arc loses capacity
    K * 6e-7 and the point turns "infeasible"). ``repair`` makes inexact LP duals feasible before use.
    """

    def __init__(
        self,
        data: BendersData,
        lp_adapter: object | None = None,
        lp_options: SolveOptions | None = None,
        *,
        tight: bool = False,
        pareto: bool = False,
        sec: bool = False,
        repair: bool = False,
        round_values: bool = True,
    ) -> None:
        self.data = data
        self.lp = lp_adapter
        self.lp_options = lp_options or SolveOptions()
        self.tight = tight
        self.pareto = pareto
        self.sec = sec
        self.repair = repair
        self.round_values = round_values
        self.sub = Subproblem(data, tight)
        self.closed = ClosedForm(self.sub, pareto)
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

    def _infeasible_closed(self, cycles: list[list[int]]) -> SeparationResult:
        data = self.data
        if self.sec:
            cuts = [
                Cut(tuple(int(a) for a in data.out_arcs(c)), (1.0,) * len(data.out_arcs(c)), lower=1.0, kind="sec")
                for c in cycles
            ]
            return SeparationResult(False, None, cuts, "sec", cycles)
        union = sorted(s for c in cycles for s in c)
        cut = self.sub.feasibility_cut(self.closed.ray(union))
        return SeparationResult(False, None, [cut], "feasibility", cycles)

    def _closed(self, x: np.ndarray) -> SeparationResult:
        data = self.data
        cycles = data.cycles_missing_depot(x)
        if cycles:
            return self._infeasible_closed(cycles)
        trips = data.trips(x)
        pi, info = self.closed.dual(trips)
        cut = self.sub.optimality_cut(pi)
        return SeparationResult(True, data.value(trips), [cut], "optimality", [], extra=info)

    def _lp(self, x: np.ndarray) -> SeparationResult:
        data = self.data
        integral = bool(np.all((x == 0.0) | (x == 1.0)))
        cycles = data.cycles_missing_depot(x) if integral else []
        if cycles and self.sec:
            return self._infeasible_closed(cycles)
        model = self.sub.model(x)
        lp: LPResult = self.lp.solve_lp(model, self.lp_options)  # type: ignore[union-attr]
        lp_time = lp.solve_time_s + lp.build_time_s
        extra: dict[str, object] = {"lp_iterations": lp.iterations, "lp_message": lp.message}
        extra.update({k: v for k, v in lp.extra.items() if k in ("inexact", "polished")})
        if lp.status == Status.OPTIMAL and lp.row_duals is not None and lp.objective is not None:
            value = float(lp.objective)
            pi = np.asarray(lp.row_duals, dtype=float)
            if self.pareto:
                mw: LPResult = self.lp.solve_lp(self.sub.pareto_model(x, self.closed.core, value), self.lp_options)  # type: ignore[union-attr]
                lp_time += mw.solve_time_s + mw.build_time_s
                if mw.status != Status.OPTIMAL or mw.row_duals is None:
                    why = f"{self.route} Magnanti-Wong LP ended '{mw.status.value}': {mw.message}"
                    return SeparationResult(
                        False, None, [], "error", cycles, 0.0, lp_time, mw.status.value, error=why, extra=extra
                    )
                pi = np.asarray(mw.row_duals, dtype=float)
            infeas = self.sub.infeasibility(pi, homogeneous=False) / self.scale
            if self.repair:
                pi = self.sub.repair(pi, homogeneous=False)
            cut = self.sub.optimality_cut(pi)
            return SeparationResult(
                True,
                value,
                [cut],
                "optimality",
                cycles,
                0.0,
                lp_time,
                lp.status.value,
                infeas,
                cut_error=self.sub.cut_error_bound(pi, homogeneous=False),
                extra=extra,
            )
        if lp.status == Status.INFEASIBLE and lp.farkas_rows is not None:
            pi = np.asarray(lp.farkas_rows, dtype=float)
            pi = pi / max(float(np.abs(pi).max(initial=0.0)), 1e-300)
            infeas = self.sub.infeasibility(pi, homogeneous=True)
            if self.repair:
                pi = self.sub.repair(pi, homogeneous=True)
            cut = self.sub.feasibility_cut(pi)
            if cut_value(cut, x) <= 1e-9 * max(1.0, abs(cut.lower)):
                extra["ray_keeps_x"] = True  # the certificate does not cut off the point it was asked about
            error = self.sub.cut_error_bound(pi, homogeneous=True) / self.sub.ray_scale(pi)
            return SeparationResult(
                False,
                None,
                [cut],
                "feasibility",
                cycles,
                0.0,
                lp_time,
                lp.status.value,
                infeas,
                cut_error=error,
                extra=extra,
            )
        return SeparationResult(
            False,
            None,
            [],
            "error",
            cycles,
            0.0,
            lp_time,
            lp.status.value,
            error=f"{self.route} subproblem ended '{lp.status.value}': {lp.message}",
            extra=extra,
        )
