"""A lower bound for the multi-return problem by column generation over q-routes.

A *q-route* (Christofides, Mingozzi & Toth 1981) is a walk from the depot back to it through p sensor
visits, not necessarily distinct, in which the arc leaving the p-th visit costs ``a E + b p T`` --
exactly the arc costs of the position-indexed model (``position``). Every trip is a q-route, so

    min  sum_w c_w x_w   s.t.  sum_w (visits of j in w) x_w = 1  for every sensor j,  x >= 0

over all q-routes is a relaxation of the problem; its value equals the LP relaxation of ``position``
(that model's flow on the layered graph of (sensor, position) decomposes into exactly these walks).
Forbidding 2-cycles (``i -> j -> i``) in the walks, which no trip contains, keeps the relaxation
valid and makes it at least as strong.

The LP is solved by column generation: the master over the walks found so far is one HiGHS
instance (``highspy``, a dependency of the suite) to which columns are appended, so that each round
re-solves from the previous basis -- the suite's adapter interface (:meth:`SolverAdapter.solve_lp`)
rebuilds the model on every call, which made the rounds about ten times slower. The pricing problem
-- the walk of least reduced cost ``c_w - sum u_j`` for the master's duals u -- is a shortest path
over (sensor, number of visits) states, solved exactly by dynamic programming over the layers with
the best and second-best predecessor kept per state (2-cycle elimination), O(K^3) per round,
vectorised; layers stop where no longer walk can matter (arc costs grow with the visit count: a
walk's completion costs at least, per later visit, the least of its sensors' cheapest leaving arc at
that count minus their dual; at lambda 0.1, K = 200 this halved the layers of the earlier rule, which
charged every visit the overall cheapest arc and the largest dual). The pricing is done at
Wentges-smoothed duals.

Every pricing round gives a valid bound, converged or not: since every solution makes exactly K
visits, ``L(u) = sum_j u_j + K * min_w (reduced cost of w) / (visits of w)`` is a Lagrangian bound
for *any* u. The reported value is the best such L(u) met (equal to the master's value once no walk
of negative reduced cost remains). Without ``highspy`` the duals come from subgradient ascent on
L(u) instead (a weaker bound in the same time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

#: a walk of reduced cost below -PRICE_RTOL * |master value| is a new column
PRICE_RTOL = 1e-9
#: the column generation stops when the bound is this close to the master's value, and reports
#: itself converged when it ends (no more columns, or the stop) within CONVERGED_RTOL
STOP_RTOL = 1e-7
CONVERGED_RTOL = 1e-5
#: columns added per pricing round, at most this many per sensor count
COLUMNS_PER_ROUND = 1
#: a cap on the columns of a round (those of the least reduced cost per visit) that the heuristic
#: uses: long walks of a slightly negative reduced cost only slow the master (K = 200)
MAX_COLUMNS_PER_ROUND = 20


@dataclass
class BoundResult:
    value: float | None  # weighted cost without constant; None if nothing was computed
    method: str
    time_s: float
    iterations: int
    converged: bool
    master_value: float | None = None
    columns: int = 0
    #: duals u' with sum(u') = value under which no walk has a negative reduced cost
    duals: np.ndarray | None = None


class QRoutePricer:
    """Least reduced-cost q-routes without 2-cycles, by dynamic programming over visit counts."""

    def __init__(self, instance: Instance, weights: Weights, two_cycle_free: bool = True) -> None:
        self.two_cycle_free = two_cycle_free
        ae = weights.energy * np.asarray(instance.energy_j, dtype=float)
        bt = weights.aoi_sum * np.asarray(instance.time_s, dtype=float)
        self.k = instance.num_sensors
        self.ae, self.bt = ae, bt
        self.ae_ss = ae[1:, 1:].copy()
        self.bt_ss = bt[1:, 1:].copy()
        np.fill_diagonal(self.ae_ss, np.inf)
        np.fill_diagonal(self.bt_ss, 0.0)
        self.ae_out = ae[0, 1:].copy()
        self.ae_back = ae[1:, 0].copy()
        self.bt_back = bt[1:, 0].copy()
        # least weighted energy and time of an arc leaving a sensor (to stop the layers early)
        off = ~np.eye(self.k + 1, dtype=bool)[1:]
        self.ae_min = float(ae[1:][off].min()) if self.k > 1 else float(self.ae_back.min())
        self.bt_min = float(bt[1:][off].min()) if self.k > 1 else float(self.bt_back.min())
        self.layers_used = 0
        self._leave: np.ndarray | None = None

    def leave_min(self) -> np.ndarray:
        """``[q - 1, i]``: the least cost ``ae + q bt`` of an arc leaving sensor i as its q-th
        visit (to another sensor or the depot), q = 1..K (computed once, K x K)."""
        if self._leave is None:
            k = self.k
            ae = np.column_stack([self.ae_ss, self.ae_back])
            bt = np.column_stack([self.bt_ss, self.bt_back])
            out = np.empty((k, k))
            for q in range(1, k + 1):
                out[q - 1] = (ae + q * bt).min(axis=1)
            self._leave = out
        return self._leave

    def walk_cost(self, walk: Sequence[int]) -> float:
        """Cost of a walk of sensor ids (1-based) under the position-weighted arc costs."""
        stops = np.asarray([0, *walk, 0], dtype=np.int64)
        tails, heads = stops[:-1], stops[1:]
        return float(self.ae[tails, heads].sum() + np.arange(len(tails)) @ self.bt[tails, heads])

    def _forward(
        self, u: np.ndarray, stop: Callable[[int, np.ndarray, np.ndarray], bool]
    ) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], list[np.ndarray], np.ndarray]:
        """Forward labels per visit count p = 1, 2, ...: best and second-best (distinct
        predecessor) reduced cost of a walk from the depot whose p-th visit is each sensor, the
        reduced costs of closing each at the depot, and the best closed walk per p. ``stop(p,
        best labels of layer p, best)`` ends the layers after p."""
        k = self.k
        idx = np.arange(k)
        f1 = self.ae_out - u
        p1 = np.full(k, -1, dtype=np.int64)
        f2 = np.full(k, np.inf)
        p2 = np.full(k, -1, dtype=np.int64)
        layers: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        best = np.full(k, np.inf)
        closes: list[np.ndarray] = []
        # arc costs leaving the p-th visit, ae + p bt, stored target-major: base[k, j] for j -> k
        base = np.ascontiguousarray(self.ae_ss.T)
        bt_t = np.ascontiguousarray(self.bt_ss.T)
        for p in range(1, k + 1):
            layers.append((f1, p1, f2, p2))
            close = f1 + self.ae_back + p * self.bt_back
            closes.append(close)
            best[p - 1] = close.min()
            self.layers_used = p
            if p == k or stop(p, f1, best):
                break
            base += bt_t
            m = f1[None, :] + base
            if self.two_cycle_free:
                # the best label of j came from p1[j]: going back there must use the second best
                back = np.nonzero(p1 >= 0)[0]
                m[p1[back], back] = f2[back] + base[p1[back], back]
            j1 = np.argmin(m, axis=1)
            v1 = m[idx, j1]
            m[idx, j1] = np.inf
            j2 = np.argmin(m, axis=1)
            v2 = m[idx, j2]
            f1, p1, f2, p2 = v1 - u, j1, v2 - u, j2
        return layers, closes, best

    def price(
        self,
        u: np.ndarray,
        columns_per_length: int = COLUMNS_PER_ROUND,
        only_negative: bool = True,
        max_columns: int | None = None,
    ) -> tuple[np.ndarray, list[tuple[float, list[int]]]]:
        """Per visit count p = 1..K the least reduced cost of a closed walk, and the walks of the
        least reduced costs, ``columns_per_length`` per p at most (only negative ones if asked).

        The layers stop at the first p past which no walk can have a reduced cost per visit below
        min(0, the best so far) (:meth:`_longer_walks_useless`); those counts get that lower bound,
        p * min(0, r*), instead of their exact value."""
        leave = self.leave_min()
        # g[q - 1]: the least a (q)-th visit adds to a walk's reduced cost (its dual earned, the arc
        # leaving it paid); gains[n] = g_1 + ... + g_n
        gains = np.concatenate([[0.0], np.cumsum((leave - u[None, :]).min(axis=1))])
        counts = np.arange(1, self.k + 1, dtype=float)
        least = [0.0]  # min(0, least reduced cost per visit so far), kept from layer to layer

        def stop(p: int, f1: np.ndarray, b: np.ndarray) -> bool:
            least[0] = min(least[0], float(b[p - 1]) / p)
            return self._longer_walks_useless(p, f1, least[0], gains, counts)

        layers, closes, best = self._forward(u, stop)
        done = len(closes)
        if done < self.k:
            # the walks of more visits, not enumerated, have a reduced cost per visit of at least
            # min(0, r*): record that lower bound so that L(u) stays valid
            ratio = min(0.0, float((best[:done] / np.arange(1, done + 1)).min()))
            best[done:] = ratio * np.arange(done + 1, self.k + 1)
        chosen: list[tuple[float, int, int]] = []  # (reduced cost per visit, p, last sensor)
        for p in range(1, len(closes) + 1):
            close = closes[p - 1]
            if columns_per_length == 1:
                order = np.array([np.argmin(close)])
            else:
                order = np.argsort(close, kind="stable")[:columns_per_length]
            for j in order:
                if only_negative and close[j] >= 0:
                    break
                chosen.append((float(close[j]) / p, p, int(j)))
        if max_columns is not None and len(chosen) > max_columns:
            chosen = sorted(chosen)[:max_columns]
        walks = [(float(closes[p - 1][j]), self._walk(layers, p, j)) for _, p, j in chosen]
        return best, walks

    def _min_longer(self, p: int, f_min: float, u_max: float) -> float:
        """A lower bound on the reduced cost of any walk of more than p visits whose first p
        visits have reduced cost at least ``f_min`` (inf if p = K)."""
        if p >= self.k:
            return math.inf
        big = np.arange(p + 1, self.k + 1, dtype=float)
        arcs = self.bt_min * (big * (big + 1) / 2 - (p - 1) * p / 2) + self.ae_min * (big - p + 1)
        return float((f_min + arcs - (big - p) * u_max).min())

    def _backward(self, u: np.ndarray, last: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Backward labels for p = 1..last (index p - 1): best and second-best (distinct
        successor, -1 the depot) reduced cost of finishing at the depot from each sensor as the
        p-th visit, walks of more than ``last`` visits excluded."""
        k = self.k
        idx = np.arange(k)
        out: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        b1 = self.ae_back + last * self.bt_back - u
        s1 = np.full(k, -1, dtype=np.int64)
        b2 = np.full(k, np.inf)
        s2 = np.full(k, -2, dtype=np.int64)
        out.append((b1, s1, b2, s2))
        for p in range(last - 1, 0, -1):
            arcs = self.ae_ss + p * self.bt_ss  # [j, k]: j is the p-th visit, k the next
            m = np.empty((k, k + 1))
            m[:, :k] = arcs + b1[None, :]
            if self.two_cycle_free:
                ahead = np.nonzero(s1 >= 0)[0]  # k whose best continuation returns to s1[k]
                m[s1[ahead], ahead] = arcs[s1[ahead], ahead] + b2[ahead]
            m[:, k] = self.ae_back + p * self.bt_back
            j1 = np.argmin(m, axis=1)
            v1 = m[idx, j1]
            m[idx, j1] = np.inf
            j2 = np.argmin(m, axis=1)
            v2 = m[idx, j2]
            b1, s1 = v1 - u, np.where(j1 == k, -1, j1)
            b2, s2 = v2 - u, np.where(j2 == k, -1, j2)
            out.append((b1, s1, b2, s2))
        out.reverse()
        return out

    def arc_reduced_costs(self, u: np.ndarray, gap: float) -> tuple[int, list[np.ndarray], np.ndarray, np.ndarray]:
        """Least reduced cost of a walk (2-cycle-free if so built) through each arc at each
        position, for duals u under which no walk has a negative reduced cost: then a solution
        using the arc costs at least sum(u) plus that. Returns the largest visit count P a walk of
        reduced cost <= ``gap`` can have; per position p = 1..P-1 the K x K matrix of sensor arcs
        i -> j (i the p-th visit); per p = 1..P the closing arcs i -> depot (a P x K array); and the
        departing arcs depot -> j (length K)."""
        u_max = float(u.max())
        layers, closes, _best = self._forward(u, lambda p, f1, b: self._min_longer(p, float(f1.min()), u_max) > gap)
        last = len(layers)
        back = self._backward(u, last)
        k = self.k
        sensor_arcs: list[np.ndarray] = []
        for p in range(1, last):
            f1, p1, f2, _p2 = layers[p - 1]
            b1, s1, b2, _s2 = back[p]  # the head is the (p + 1)-th visit
            prefix = np.broadcast_to(f1[:, None], (k, k)).copy()
            suffix = np.broadcast_to(b1[None, :], (k, k)).copy()
            if self.two_cycle_free:
                # i -> p1[i] would close a 2-cycle behind: the second-best prefix; s1[j] -> j would
                # close one ahead: the second-best suffix (the two choices are independent)
                rows = np.nonzero(p1 >= 0)[0]
                prefix[rows, p1[rows]] = f2[rows]
                cols = np.nonzero(s1 >= 0)[0]
                suffix[s1[cols], cols] = b2[cols]
            rc = prefix + self.ae_ss + p * self.bt_ss + suffix
            sensor_arcs.append(rc)
        closing = np.vstack(closes) if closes else np.zeros((0, k))
        departing = self.ae_out + back[0][0] if back else np.full(k, np.inf)
        return last, sensor_arcs, closing, departing

    def _longer_walks_useless(
        self, p: int, f1: np.ndarray, ratio: float, gains: np.ndarray, counts: np.ndarray
    ) -> bool:
        """True if no walk of n > p visits can have reduced cost below n * ratio, ``ratio`` = min(0,
        r*), r* the least reduced cost per visit among walks of at most p visits. Such a walk's first p
        visits end at some j with reduced cost >= f1[j] (the best label); the arc leaving that
        p-th visit costs at least ``leave_min()[p - 1, j]``, and each later (q-th) visit adds at
        least g_q (its dual earned, the least arc leaving it paid; ``gains`` holds the prefix sums
        of g): so the walk costs at least ``min_j (f1 + leave) + gains[n] - gains[p]``."""
        head = float((f1 + self.leave_min()[p - 1]).min()) - gains[p]
        return bool(head + float((gains[p + 1 :] - counts[p:] * ratio).min()) >= 0)

    def _walk(self, layers: Sequence[tuple[np.ndarray, ...]], p: int, last: int) -> list[int]:
        """Backtrack the walk ending at sensor ``last`` (0-based) after p visits (best label)."""
        seq = [last]
        two_cycle_free = self.two_cycle_free
        which = 1
        node = last
        for layer in range(p - 1, 0, -1):
            _f1, p1, _f2, p2 = layers[layer]
            prev = int(p1[node] if which == 1 else p2[node])
            p1_prev = layers[layer - 1][1]
            which = 2 if two_cycle_free and int(p1_prev[prev]) == node else 1
            seq.append(prev)
            node = prev
        return [s + 1 for s in reversed(seq)]


def lagrangian_value(u: np.ndarray, best: np.ndarray) -> float:
    """L(u) = sum u + K * min_p best[p] / p (valid for any u; see the module docstring)."""
    k = len(u)
    ratios = best / np.arange(1, k + 1)
    return float(u.sum() + k * ratios.min())


class _HighsMaster:
    """The restricted master in one HiGHS instance: columns are appended and each re-solve starts
    from the previous basis (the suite's stateless ``solve_lp`` would rebuild it every round)."""

    def __init__(self, k: int) -> None:
        import highspy

        from uavbench.formulations.solvers.native_output import solver_output

        self.k = k
        with solver_output():  # HiGHS prints a banner on its first construction
            self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("threads", 1)
        ones = np.ones(k)
        self.h.addRows(k, ones, ones, 0, np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))
        self.pending: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.seen: set[tuple[int, ...]] = set()
        self.num_columns = 0

    def add(self, cost: float, walk: Sequence[int]) -> bool:
        key = tuple(walk)
        if key in self.seen:
            return False
        self.seen.add(key)
        rows, counts = np.unique(np.asarray(walk, dtype=np.int64) - 1, return_counts=True)
        self.pending.append((cost, rows, counts.astype(float)))
        return True

    def solve(self, time_limit_s: float | None) -> tuple[float, np.ndarray] | None:
        if self.pending:
            n = len(self.pending)
            costs = np.asarray([c for c, _, _ in self.pending])
            sizes = np.asarray([len(r) for _, r, _ in self.pending], dtype=np.int32)
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32)
            index = np.concatenate([r for _, r, _ in self.pending]).astype(np.int32)
            value = np.concatenate([v for _, _, v in self.pending])
            self.h.addCols(n, costs, np.zeros(n), np.full(n, np.inf), len(index), starts, index, value)
            self.num_columns += n
            self.pending = []
        # HiGHS' time limit counts the instance's whole run time, not this run's
        limit = np.inf if time_limit_s is None else self.h.getRunTime() + float(time_limit_s)
        self.h.setOptionValue("time_limit", float(limit))
        from uavbench.formulations.solvers.native_output import solver_output

        with solver_output():
            self.h.run()
        import highspy

        if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        sol = self.h.getSolution()
        return float(self.h.getInfo().objective_function_value), np.asarray(sol.row_dual, dtype=float)


def _highs_available() -> bool:
    try:
        import highspy  # noqa: F401
    except ImportError:
        return False
    return True


def lower_bound(
    instance: Instance,
    weights: Weights,
    time_limit_s: float | None = None,
    incumbent: Sequence[Sequence[int]] | None = None,
    use_lp: bool = True,
    max_rounds: int = 100000,
    two_cycle_free: bool = True,
    smoothing: float = 0.7,
    columns_per_length: int = COLUMNS_PER_ROUND,
    initial_duals: np.ndarray | None = None,
    max_columns: int | None = None,
) -> BoundResult:
    """The q-route bound within a time budget: the best valid Lagrangian value reached.

    Column generation with Wentges smoothing: the pricing runs at ``alpha * centre + (1 - alpha) *
    master duals`` (the centre being the duals of the best bound so far); when that finds no
    column of negative reduced cost for the master's own duals, the round is repeated at the
    master's duals. ``initial_duals``: a first centre (any duals give a valid bound; good ones
    shorten the start); ``max_columns``: most columns added per round (None: every length's best).
    Incumbent trips as first columns make the master degenerate at their value: measured at K =
    200, lambda 0.5, they slowed the convergence (6 s instead of 5 s from good initial duals)."""
    start = time.perf_counter()
    deadline = None if time_limit_s is None else start + time_limit_s
    pricer = QRoutePricer(instance, weights, two_cycle_free)
    k = pricer.k
    if not (use_lp and _highs_available()):
        return _subgradient(pricer, incumbent, start, deadline, max_rounds)
    master = _HighsMaster(k)
    for j in range(1, k + 1):
        master.add(pricer.walk_cost([j]), [j])
    for trip in incumbent or []:
        if trip:
            master.add(pricer.walk_cost(trip), list(trip))
    best_lb = -math.inf
    best_duals: np.ndarray | None = None
    centre: np.ndarray | None = None
    master_value: float | None = None
    rounds = 0
    converged = False
    if initial_duals is not None:
        u0 = np.asarray(initial_duals, dtype=float)
        best, walks = pricer.price(u0, columns_per_length, max_columns=max_columns)
        rounds += 1
        best_lb, centre = lagrangian_value(u0, best), u0
        best_duals = u0 + (best_lb - float(u0.sum())) / k
        for _, walk in walks:
            master.add(pricer.walk_cost(walk), walk)
    while rounds < max_rounds:
        now = time.perf_counter()
        if deadline is not None and now > deadline:
            break
        solved = master.solve(None if deadline is None else max(0.05, deadline - now))
        if solved is None:
            break
        master_value, duals = solved
        tol = PRICE_RTOL * max(abs(master_value), 1e-12)
        if best_lb >= master_value - STOP_RTOL * abs(master_value):
            converged = True
            break
        alpha = smoothing if centre is not None else 0.0
        added = 0
        while True:
            u = duals if alpha == 0.0 else alpha * centre + (1 - alpha) * duals  # type: ignore[operator]
            rounds += 1
            best, walks = pricer.price(u, columns_per_length, max_columns=max_columns)
            value = lagrangian_value(u, best)
            if value > best_lb:
                best_lb, centre = value, u
                best_duals = u + (value - float(u.sum())) / k
            for _, walk in walks:
                cost = pricer.walk_cost(walk)
                reduced = cost - float(duals[np.asarray(walk) - 1].sum())
                if reduced < -tol and master.add(cost, walk):
                    added += 1
            if added or alpha == 0.0:
                break
            alpha = 0.0  # mispricing: price at the master's duals
        if added == 0:
            converged = best_lb >= master_value - CONVERGED_RTOL * abs(master_value)
            break
    return BoundResult(
        value=None if not math.isfinite(best_lb) else best_lb,
        method="q-route column generation (2-cycle-free walks; at least the position LP), master LP by HiGHS",
        time_s=time.perf_counter() - start,
        iterations=rounds,
        converged=converged,
        master_value=master_value,
        columns=master.num_columns,
        duals=best_duals,
    )


def _subgradient(
    pricer: QRoutePricer,
    incumbent: Sequence[Sequence[int]] | None,
    start: float,
    deadline: float | None,
    max_rounds: int,
) -> BoundResult:
    """Subgradient ascent on L(u) from the star duals (each sensor priced at its own star trip)."""
    k = pricer.k
    u = np.array([pricer.walk_cost([j]) for j in range(1, k + 1)])
    upper = sum(pricer.walk_cost(t) for t in incumbent or [] if t) if incumbent else float(u.sum())
    best_lb = -math.inf
    best_duals: np.ndarray | None = None
    step = 1.0
    rounds = 0
    since = 0
    while rounds < max_rounds:
        if deadline is not None and time.perf_counter() > deadline:
            break
        best, walks = pricer.price(u, columns_per_length=1, only_negative=False)
        rounds += 1
        value = lagrangian_value(u, best)
        if value > best_lb + 1e-12 * abs(value):
            best_lb, since = value, 0
            best_duals = u + (value - float(u.sum())) / k
        else:
            since += 1
            if since >= 10:
                step, since = step / 2, 0
        ratios = best[: pricer.layers_used] / np.arange(1, pricer.layers_used + 1)
        p = int(np.argmin(ratios)) + 1
        walk = next((w for c, w in walks if len(w) == p), None)
        if walk is None:
            break
        grad = np.ones(k)
        for s in walk:
            grad[s - 1] -= k / p
        norm = float(grad @ grad)
        if norm == 0 or step < 1e-6:
            break
        u = u + step * max(upper - value, 1e-12) / norm * grad
    return BoundResult(
        value=None if not math.isfinite(best_lb) else best_lb,
        method="q-route Lagrangian bound by subgradient ascent (no LP adapter)",
        time_s=time.perf_counter() - start,
        iterations=rounds,
        converged=False,
        duals=best_duals,
    )
