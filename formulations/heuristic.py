"""A fast heuristic for large K: giant tour, optimal split, then iterated local search.

The cost of one trip ``0 -> s_1 -> ... -> s_m -> 0`` under weights (a, b) is
``a * E(trip) + b * sum_p p * T(s_p, s_{p+1})``: the arc leaving the p-th sensor is paid once for
each of the p sensors visited before it (the checker's recursive AoI, ``instances/evaluation.py``).
Equivalently, ``b`` times the sum of the sensors' ages, the age of a sensor being the time from
leaving it to the depot. Both views give O(1) move evaluations:

* **Split.** A giant tour (an order of all sensors) is cut into consecutive trips optimally by
  dynamic programming over cut points (Beasley 1983, Prins 2004). The cost of every segment is
  exact for the cumulative objective (prefix sums of ``t * T_t`` and ``T_t`` along the tour), so
  the split is O(K^2) vectorised. Start tours: a nearest-neighbour tour improved by 2-opt on
  energy, in both directions, and (when the instance has a layout) the angular sweep around the
  depot; the best split is the start.
* **Local search** on the trips, each move priced in O(1) from per-sensor prefix data (energy
  from the depot, age, cumulated ages): relocation of a segment of 1-3 sensors, in either
  orientation, to any arc of another trip or to a new trip (or-opt / relocate on the giant tour
  across a trip boundary); swap of two sensors of different trips; the tail exchange of two trips
  (2-opt*, which moves trip boundaries and merges trips); inside a trip, every relocation of a
  segment of 1-3 sensors (both orientations), every reversal (2-opt) and every swap, evaluated as
  a batch. Moves are evaluated vectorised against all arcs, best move per sensor, applied while
  they improve.
* **Iterated local search.** Ruin (a random sensor and its nearest neighbours, or strings of
  trips near it) and recreate (cheapest insertion, sensors in a random one of four orders, with
  rare "blinks"), local search on the touched trips, then simulated-annealing acceptance on an
  iteration-count schedule; the best solution is re-split along its giant tour (trips chained by
  nearest ends) whenever it improves, and polished by a full local search at the end.

Determinism: every choice comes from ``numpy.random.default_rng(seed)`` and the schedule counts
iterations (cap :func:`default_iterations`), never seconds, so a run that stops at its iteration cap
returns the same answer on any machine. A run stopped by the time budget (``--time-limit``, default
10 s) returns the best answer of the iterations it completed, which varies with the machine's speed
and load; on one unloaded core of the measuring machine the cap, not the default budget, ends the
search up to K = 200.

Lower bound (reported in ``bound``): the LP relaxation over *q-routes* -- walks from the depot with
a visit count, whose arc costs a E + b p T are exactly those of the position-indexed model
(``position``), so that without further restriction this LP *is* the ``position`` LP -- with
2-cycles (i -> j -> i) forbidden in the walks (Christofides, Mingozzi & Toth 1981), which makes it at
least as strong and on the suite's instances much stronger (it closes most of the position LP's gap).
It is computed by column generation (:mod:`uavbench.formulations.walk_bound`): the master LP by
HiGHS (``highspy``, a dependency of the suite, called directly so that each round re-solves from the
previous basis), the pricing by an exact O(K^3) dynamic program. Every pricing round yields a valid
Lagrangian bound, so a run stopped by the budget still reports a valid (weaker) bound;
``extra['bound_converged']`` says whether the column generation finished. Without ``highspy`` the
bound comes from subgradient ascent on the same Lagrangian. The search gets ``1 - BOUND_SHARE`` of
the budget, the bound the rest (the trips met during the search seed its master problem).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavbench.formulations.base import DirectFormulation, DirectResult, FormulationInfo
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

DEFAULT_TIME_LIMIT_S = 10.0
#: share of the time budget given to the lower bound (the rest to the search)
BOUND_SHARE = 0.4
#: an improvement must exceed this fraction of the current cost (guards against float noise)
IMPROVE_RTOL = 1e-10
#: longest segment moved by relocation and or-opt
MAX_SEGMENT = 3
#: start and end temperature of the annealing, relative to the best cost
TEMPERATURES = (1e-3, 1e-5)
#: most sensors removed by one ruin step
MAX_RUIN = 25
#: trips longer than this skip the batch intra-trip neighbourhood (its size grows as m^2)
MAX_BATCH_TRIP = 60


# -- arc data ---------------------------------------------------------------------------------------


class Arcs:
    """The weighted arc matrices ``ae = a E`` and ``bt = b T`` (index 0 the depot)."""

    def __init__(self, instance: Instance, weights: Weights) -> None:
        self.n = instance.num_sensors
        self.ae = weights.energy * np.asarray(instance.energy_j, dtype=float)
        self.bt = weights.aoi_sum * np.asarray(instance.time_s, dtype=float)
        self.ae_col = np.ascontiguousarray(self.ae.T)  # ae_col[f] = ae[:, f]
        self.bt_col = np.ascontiguousarray(self.bt.T)
        self.ael: list[list[float]] = self.ae.tolist()
        self.btl: list[list[float]] = self.bt.tolist()
        # a symmetric dissimilarity for neighbour lists and tours
        dist = self.ae + self.ae.T + self.bt + self.bt.T
        self.dist = dist
        between = dist[1:, 1:].copy()
        np.fill_diagonal(between, np.inf)
        order = (np.argsort(between, axis=1, kind="stable") + 1)[:, : max(0, self.n - 1)]
        # row u: the other sensors, nearest first (row 0 unused)
        self.neighbours = np.vstack([np.zeros((1, max(0, self.n - 1)), dtype=np.int64), order])

    def trip_cost(self, trip: Sequence[int]) -> float:
        ael, btl = self.ael, self.btl
        prev, cost = 0, 0.0
        for p, s in enumerate(trip):
            cost += ael[prev][s] + p * btl[prev][s]
            prev = s
        return cost + ael[prev][0] + len(trip) * btl[prev][0]

    def solution_cost(self, trips: Sequence[Sequence[int]]) -> float:
        return float(sum(self.trip_cost(t) for t in trips if t))


# -- the optimal split of a giant tour --------------------------------------------------------------


def split_tour(arcs: Arcs, order: Sequence[int]) -> tuple[float, Trips]:
    """Cut a giant tour into consecutive trips at minimum total cost (exact for the cumulative
    objective): O(n^2) segment costs from prefix sums, then a shortest path over cut points."""
    pi = np.asarray(order, dtype=np.int64)
    n = len(pi)
    if n == 0:
        return 0.0, []
    ae, bt = arcs.ae, arcs.bt
    arc_e = ae[pi[:-1], pi[1:]]
    arc_t = bt[pi[:-1], pi[1:]]
    c_e = np.concatenate([[0.0], np.cumsum(arc_e)])
    c_t = np.concatenate([[0.0], np.cumsum(arc_t)])
    c_q = np.concatenate([[0.0], np.cumsum(np.arange(n - 1) * arc_t)])
    first = np.arange(n)[:, None]  # i: first sensor of the trip (tour index)
    last = np.arange(n)[None, :]  # l: last sensor of the trip
    with np.errstate(invalid="ignore"):
        seg = (
            ae[0, pi][:, None]
            + (c_e[last] - c_e[first])
            + ae[pi, 0][None, :]
            + (c_q[last] - c_q[first])
            - (first - 1) * (c_t[last] - c_t[first])
            + (last - first + 1) * bt[pi, 0][None, :]
        )
    seg = np.where(last >= first, seg, np.inf)
    value = np.full(n + 1, np.inf)
    value[0] = 0.0
    cut = np.zeros(n + 1, dtype=np.int64)
    for lst in range(n):
        cand = value[: lst + 1] + seg[: lst + 1, lst]
        i = int(np.argmin(cand))
        value[lst + 1] = cand[i]
        cut[lst + 1] = i
    trips: Trips = []
    end = n
    while end > 0:
        start = int(cut[end])
        trips.append([int(s) for s in pi[start:end]])
        end = start
    trips.reverse()
    return float(value[n]), trips


# -- start tours ------------------------------------------------------------------------------------


def _two_opt(dist: np.ndarray, tour: list[int], max_passes: int = 50) -> list[int]:
    """2-opt on a closed tour (tour[0] = depot) for a symmetric matrix, best move per position."""
    t = np.asarray(tour, dtype=np.int64)
    n = len(t)
    for _ in range(max_passes):
        improved = False
        for i in range(n - 2):
            a, b = t[i], t[i + 1]
            c = t[i + 2 :]
            d = np.append(t[i + 3 :], t[0])
            gain = dist[a, b] + dist[c, d] - dist[a, c] - dist[b, d]
            if i == 0:
                gain = gain[:-1]  # the last arc of the tour closes at t[0]: reversing it changes nothing
            if gain.size == 0:
                continue
            k = int(np.argmax(gain))
            if gain[k] > 1e-12 * max(1.0, float(dist[a, b])):
                j = i + 2 + k
                t[i + 1 : j + 1] = t[i + 1 : j + 1][::-1].copy()
                improved = True
        if not improved:
            break
    return [int(s) for s in t]


def nearest_neighbour_tour(arcs: Arcs) -> list[int]:
    """A nearest-neighbour closed tour from the depot on the symmetric dissimilarity, then 2-opt;
    returned without the depot."""
    n = arcs.n
    dist = arcs.dist
    left = np.ones(n + 1, dtype=bool)
    left[0] = False
    tour = [0]
    here = 0
    for _ in range(n):
        row = np.where(left, dist[here], np.inf)
        here = int(np.argmin(row))
        left[here] = False
        tour.append(here)
    return _two_opt(dist, tour)[1:]


def sweep_tour(instance: Instance) -> list[int] | None:
    """Sensors by polar angle around the depot (None without a physical layout)."""
    layout = instance.layout
    if layout is None:
        return None
    rel = np.asarray(layout.sensors_xy, dtype=float) - np.asarray(layout.depot_xy, dtype=float)
    angle = np.arctan2(rel[:, 1], rel[:, 0])
    return [int(i) + 1 for i in np.lexsort((np.hypot(rel[:, 0], rel[:, 1]), angle))]


# -- intra-trip neighbourhood -----------------------------------------------------------------------


@functools.lru_cache(maxsize=128)
def _intra_templates(m: int) -> np.ndarray:
    """Index permutations of a trip of m sensors: every relocation of a segment of 1-3 (both
    orientations), every reversal and every swap; identity excluded, duplicates removed."""
    base = list(range(m))
    out: set[tuple[int, ...]] = set()
    for length in range(1, min(MAX_SEGMENT, m - 1) + 1):
        for i in range(m - length + 1):
            seg = base[i : i + length]
            rest = base[:i] + base[i + length :]
            for k in range(len(rest) + 1):
                for s in (seg, seg[::-1]) if length > 1 else (seg,):
                    out.add(tuple(rest[:k] + s + rest[k:]))
    for i in range(m):
        for j in range(i + 1, m):
            out.add(tuple(base[:i] + base[i : j + 1][::-1] + base[j + 1 :]))
            swapped = list(base)
            swapped[i], swapped[j] = swapped[j], swapped[i]
            out.add(tuple(swapped))
    out.discard(tuple(base))
    if not out:
        return np.zeros((0, m), dtype=np.int64)
    return np.array(sorted(out), dtype=np.int64)


@functools.lru_cache(maxsize=128)
def _intra_arcs(m: int) -> np.ndarray:
    """For each template of :func:`_intra_templates`, its m + 1 arcs as flat indices into the
    (m + 1) x (m + 1) matrix of the trip's stops (local index 0 the depot, i + 1 the i-th sensor)."""
    perms = _intra_templates(m) + 1
    pad = np.zeros((perms.shape[0], 1), dtype=np.int64)
    stops = np.hstack([pad, perms, pad])
    return np.ascontiguousarray(stops[:, :-1] * (m + 1) + stops[:, 1:])


# -- the search state -------------------------------------------------------------------------------


@dataclass
class _Snapshot:
    trips: list[list[int]]
    costs: tuple[list[float], list[float], list[float]]
    arrays: tuple[np.ndarray, ...]


class Search:
    """A multi-trip solution with per-sensor prefix data, and the local search moves on it.

    Per sensor u: ``trip_of``, ``pos`` (1-based), ``pred``/``succ`` (0 = depot), ``age`` (b-weighted
    time from leaving u to the depot), ``cume`` (a-weighted energy from the depot up to u) and
    ``sa`` (sum of the ages of the sensors of u's trip up to u). Index 0 (the depot) keeps zeros.
    Empty trips are kept as empty slots and reused.
    """

    def __init__(self, arcs: Arcs, trips: Sequence[Sequence[int]]) -> None:
        n = arcs.n
        self.arcs = arcs
        self.trips: list[list[int]] = [list(t) for t in trips if t]
        self.cost: list[float] = [0.0] * len(self.trips)
        self.trip_e: list[float] = [0.0] * len(self.trips)  # weighted energy of each trip
        self.trip_sa: list[float] = [0.0] * len(self.trips)  # weighted sum of its sensors' ages
        self.trip_of = np.full(n + 1, -1, dtype=np.int64)
        self.pos = np.zeros(n + 1, dtype=np.int64)
        self.pred = np.zeros(n + 1, dtype=np.int64)
        self.succ = np.zeros(n + 1, dtype=np.int64)
        self.age = np.zeros(n + 1)
        self.cume = np.zeros(n + 1)
        self.sa = np.zeros(n + 1)
        self._edges: tuple[np.ndarray, ...] | None = None
        self._v = np.arange(1, n + 1, dtype=np.int64)
        self._tail_cache: dict[int, tuple[np.ndarray, ...]] = {}
        for r in range(len(self.trips)):
            self.refresh(r)

    # -- bookkeeping ------------------------------------------------------------------------------

    @property
    def total(self) -> float:
        return float(sum(self.cost))

    def solution(self) -> Trips:
        return [list(t) for t in self.trips if t]

    def refresh(self, r: int) -> None:
        """Recompute the prefix data and cost of trip r."""
        trip = self.trips[r]
        ael, btl = self.arcs.ael, self.arcs.btl
        m = len(trip)
        self._edges = None
        self._tail_cache.pop(r, None)
        if m == 0:
            self.cost[r] = self.trip_e[r] = self.trip_sa[r] = 0.0
            return
        ages = [0.0] * m
        g, nxt = 0.0, 0
        for k in range(m - 1, -1, -1):
            u = trip[k]
            g += btl[u][nxt]
            ages[k] = g
            nxt = u
        cume, sa, prev = 0.0, 0.0, 0
        trip_of, pos, pred, succ, age, ce, sarr = (
            self.trip_of,
            self.pos,
            self.pred,
            self.succ,
            self.age,
            self.cume,
            self.sa,
        )
        for k, u in enumerate(trip):
            cume += ael[prev][u]
            sa += ages[k]
            trip_of[u] = r
            pos[u] = k + 1
            pred[u] = prev
            succ[u] = trip[k + 1] if k + 1 < m else 0
            age[u] = ages[k]
            ce[u] = cume
            sarr[u] = sa
            prev = u
        self.trip_e[r] = cume + ael[prev][0]
        self.trip_sa[r] = sa
        self.cost[r] = self.trip_e[r] + sa

    def snapshot(self) -> _Snapshot:
        arrays = (self.trip_of, self.pos, self.pred, self.succ, self.age, self.cume, self.sa)
        costs = (list(self.cost), list(self.trip_e), list(self.trip_sa))
        return _Snapshot([list(t) for t in self.trips], costs, tuple(a.copy() for a in arrays))

    def restore(self, snap: _Snapshot) -> None:
        self.trips = [list(t) for t in snap.trips]
        self.cost, self.trip_e, self.trip_sa = (list(c) for c in snap.costs)
        self.trip_of, self.pos, self.pred, self.succ, self.age, self.cume, self.sa = (a.copy() for a in snap.arrays)
        self._edges = None
        self._tail_cache = {}

    def _slot(self) -> int:
        for r, t in enumerate(self.trips):
            if not t:
                return r
        self.trips.append([])
        self.cost.append(0.0)
        self.trip_e.append(0.0)
        self.trip_sa.append(0.0)
        return len(self.trips) - 1

    def edges(self) -> tuple[np.ndarray, ...]:
        """Every arc of the solution: tail, head, position of the tail, age of the head, trip,
        and the arc's own weighted energy and time. The first K arcs are those into sensors 1..K."""
        if self._edges is None:
            n = self.arcs.n
            lasts = [t[-1] for t in self.trips if t]
            sizes = [len(t) for t in self.trips if t]
            ids = [r for r, t in enumerate(self.trips) if t]
            ex = np.concatenate([self.pred[1:], np.asarray(lasts, dtype=np.int64)])
            ey = np.concatenate([np.arange(1, n + 1, dtype=np.int64), np.zeros(len(lasts), dtype=np.int64)])
            eq = np.concatenate([self.pos[1:] - 1, np.asarray(sizes, dtype=np.int64)]).astype(float)
            eg = np.concatenate([self.age[1:], np.zeros(len(lasts))])
            er = np.concatenate([self.trip_of[1:], np.asarray(ids, dtype=np.int64)])
            self._edges = (ex, ey, eq, eg, er, self.arcs.ae[ex, ey], self.arcs.bt[ex, ey])
        return self._edges

    # -- pricing helpers ----------------------------------------------------------------------------

    def _seq_data(self, seq: Sequence[int]) -> tuple[float, float, float]:
        """Internal weighted energy, time, and the sum over its sensors of the time to its last."""
        ael, btl = self.arcs.ael, self.arcs.btl
        se = st = w = 0.0
        for k in range(len(seq) - 1):
            a, b = seq[k], seq[k + 1]
            se += ael[a][b]
            t = btl[a][b]
            st += t
            w += (k + 1) * t
        return se, st, w

    def insertion_costs(self, seq: Sequence[int], se: float, st: float, w: float) -> np.ndarray:
        """Cost increase of inserting the oriented segment ``seq`` into every arc of the solution."""
        ex, ey, eq, eg, _er, base_e, base_t = self.edges()
        f, last, length = seq[0], seq[-1], len(seq)
        bt_out = self.arcs.bt[last][ey]
        detour_t = self.arcs.bt_col[f][ex] + st + bt_out - base_t
        result: np.ndarray = (
            self.arcs.ae_col[f][ex] + se + self.arcs.ae[last][ey] - base_e + eq * detour_t + w + length * (bt_out + eg)
        )
        return result

    def new_trip_cost(self, seq: Sequence[int], se: float, st: float, w: float) -> float:
        ael, btl = self.arcs.ael, self.arcs.btl
        f, last = seq[0], seq[-1]
        return ael[0][f] + se + ael[last][0] + w + len(seq) * btl[last][0]

    def removal_delta(self, r: int, i: int, length: int) -> float:
        """Cost change of removing positions i..i+length-1 (1-based) from trip r."""
        trip = self.trips[r]
        f, last = trip[i - 1], trip[i + length - 2]
        x = trip[i - 2] if i > 1 else 0
        y = trip[i + length - 1] if i + length - 1 < len(trip) else 0
        ael, btl = self.arcs.ael, self.arcs.btl
        se = float(self.cume[last] - self.cume[f])
        st = float(self.age[f] - self.age[last])
        ages = float(self.sa[last] - (self.sa[x] if x else 0.0))
        detour_t = btl[x][f] + st + btl[last][y] - btl[x][y]
        return -(ael[x][f] + se + ael[last][y] - ael[x][y]) - ((i - 1) * detour_t + ages)

    # -- moves --------------------------------------------------------------------------------------

    def _threshold(self) -> float:
        return IMPROVE_RTOL * max(abs(self.total), 1e-300)

    def improve_node(self, u: int) -> tuple[set[int], list[int]]:
        """Apply the best improving move that starts at sensor u (relocation of the segment of 1-3
        sensors starting at u, either way round, to another trip or a new trip; or a swap with a
        sensor of another trip). Return the touched trips and the moved sensors."""
        r = int(self.trip_of[u])
        trip = self.trips[r]
        i = int(self.pos[u])
        m = len(trip)
        variants: list[tuple[int, list[int], float]] = []  # (length, oriented segment, removal delta)
        for length in range(1, min(MAX_SEGMENT, m - i + 1) + 1):
            rem = self.removal_delta(r, i, length)
            fwd = trip[i - 1 : i - 1 + length]
            variants.append((length, fwd, rem))
            if length > 1:
                variants.append((length, fwd[::-1], rem))
        data = [self._seq_data(seq) for _, seq, _ in variants]
        ex, ey, eq, eg, er, base_e, base_t = self.edges()
        first = np.asarray([seq[0] for _, seq, _ in variants])[:, None]
        last = np.asarray([seq[-1] for _, seq, _ in variants])[:, None]
        lengths = np.asarray([v[0] for v in variants], dtype=float)[:, None]
        se = np.asarray([d[0] for d in data])[:, None]
        st = np.asarray([d[1] for d in data])[:, None]
        w = np.asarray([d[2] for d in data])[:, None]
        removal = np.asarray([v[2] for v in variants])[:, None]
        ae, bt = self.arcs.ae, self.arcs.bt
        bt_out = bt[last, ey[None, :]]
        detour_t = bt[ex[None, :], first] + st + bt_out - base_t
        total = removal + ae[ex[None, :], first] + se + ae[last, ey[None, :]] - base_e + eq * detour_t
        total += w + lengths * (bt_out + eg)
        total[:, er == r] = np.inf
        k = int(np.argmin(total))
        best_v, best_e = divmod(k, total.shape[1])
        best = float(total[best_v, best_e])
        move: tuple[int, int] | None = (best_v, best_e) if best < -self._threshold() else None
        bar = min(best, -self._threshold())
        for idx, (length, seq, rv) in enumerate(variants):
            if length < m:
                new = rv + self.new_trip_cost(seq, *data[idx])
                if new < bar:
                    bar, move = new, (idx, -1)
        swap = self._best_swap(u, r)
        if swap is not None and swap[0] < bar:
            return self._apply_swap(u, swap[1]), [u, swap[1]]
        if move is None:
            return set(), []
        length, seq, _ = variants[move[0]]
        return self._apply_relocate(r, i, length, list(seq), move[1]), list(seq)

    def _best_swap(self, u: int, r: int) -> tuple[float, int] | None:
        n = self.arcs.n
        if n < 2:
            return None
        ex, _ey, eq, _eg, er, in_e, in_t = self.edges()
        pred, q = ex[:n], eq[:n]
        succ = self.succ[1:]
        ae, bt = self.arcs.ae, self.arcs.bt
        out_e, out_t = ae[self._v, succ], bt[self._v, succ]
        xu, yu = int(self.pred[u]), int(self.succ[u])
        qu = float(self.pos[u] - 1)
        # u's trip with v in u's place
        t_out = self.arcs.bt_col[yu][1:]
        d_a = (
            ae[xu][1:]
            + self.arcs.ae_col[yu][1:]
            - (ae[xu, u] + ae[u, yu])
            + qu * (bt[xu][1:] + t_out - bt[xu, u] - bt[u, yu])
            + t_out
            - bt[u, yu]
        )
        # v's trip with u in v's place
        u_out_t = bt[u][succ]
        d_b = (
            self.arcs.ae_col[u][pred]
            + ae[u][succ]
            - in_e[:n]
            - out_e
            + q * (self.arcs.bt_col[u][pred] + u_out_t - in_t[:n] - out_t)
            + u_out_t
            - out_t
        )
        delta = d_a + d_b
        delta[er[:n] == r] = np.inf
        k = int(np.argmin(delta))
        if not np.isfinite(delta[k]):
            return None
        return float(delta[k]), k + 1

    def _apply_relocate(self, r: int, i: int, length: int, seq: list[int], k: int) -> set[int]:
        trip = self.trips[r]
        if k >= 0:
            ex, ey, _eq, _eg, er = self.edges()[:5]
            target, head = int(er[k]), int(ey[k])
        else:
            target, head = -1, 0
        del trip[i - 1 : i - 1 + length]
        if target < 0:
            target = self._slot()
            self.trips[target] = list(seq)
        else:
            t2 = self.trips[target]
            at = len(t2) if head == 0 else t2.index(head)
            t2[at:at] = seq
        self.refresh(r)
        self.refresh(target)
        return {r, target}

    def _apply_swap(self, u: int, v: int) -> set[int]:
        ru, rv = int(self.trip_of[u]), int(self.trip_of[v])
        tu, tv = self.trips[ru], self.trips[rv]
        iu, iv = int(self.pos[u]) - 1, int(self.pos[v]) - 1
        tu[iu], tv[iv] = v, u
        self.refresh(ru)
        self.refresh(rv)
        return {ru, rv}

    def _tail_data(self, r: int) -> tuple[np.ndarray, ...]:
        """Per cut point of trip r (0..m): node before the cut, prefix cost part, node after the cut,
        age after the cut, suffix cost part."""
        cached = self._tail_cache.get(r)
        if cached is not None:
            return cached
        t = np.asarray(self.trips[r], dtype=np.int64)
        last = int(t[-1])
        e_tot = float(self.cume[last]) + self.arcs.ael[last][0]
        sa_tot = float(self.sa[last])
        node_at = np.concatenate([[0], t])
        pref_sa = np.concatenate([[0.0], self.sa[t]])
        age_at = np.concatenate([[0.0], self.age[t]])
        pref = np.concatenate([[0.0], self.cume[t]]) + pref_sa - np.arange(len(t) + 1) * age_at
        node_after = np.concatenate([t, [0]])
        age_after = np.concatenate([self.age[t], [0.0]])
        suf = np.concatenate([e_tot - self.cume[t], [0.0]]) + (sa_tot - pref_sa)
        data = (node_at, pref, node_after, age_after, suf)
        self._tail_cache[r] = data
        return data

    def improve_pair(self, ra: int) -> set[int]:
        """Apply the best improving tail exchange (2-opt*) of trip ra with any other trip:
        A[:i] + B[j:] and B[:j] + A[i:] over all cut points i of A and j of every B, priced in one
        batch (the cut points of the other trips are the arcs of the solution)."""
        ex, ey, eq, eg, er, _be, _bt = self.edges()
        others = er != ra
        if not others.any():
            return set()
        ex, ey, eq, eg, er = ex[others], ey[others], eq[others], eg[others], er[others]
        trip_e, trip_sa = np.asarray(self.trip_e), np.asarray(self.trip_sa)
        cost = np.asarray(self.cost)
        cume, sa, age = self.cume, self.sa, self.age
        pref_b = cume[ex] + sa[ex] - eq * age[ex]  # cost part of B[:j] (node 0 keeps zeros)
        suf_b = np.where(ey > 0, trip_e[er] - cume[ey], 0.0) + (trip_sa[er] - sa[ex])  # of B[j:]
        node_at, pref_a, node_after, age_after, suf_a = self._tail_data(ra)
        ae, bt = self.arcs.ae, self.arcs.bt
        cuts = np.arange(len(node_at), dtype=float)[:, None]
        grid_ab = np.ix_(node_at, ey)
        c_ab = pref_a[:, None] + suf_b[None, :] + ae[grid_ab] + cuts * (bt[grid_ab] + eg[None, :])
        # rows are A's cut points here too: cost(B[:j] + A[i:])
        tails, heads = ex[None, :], node_after[:, None]
        c_ba = (
            pref_b[None, :] + suf_a[:, None] + ae[tails, heads] + eq[None, :] * (bt[tails, heads] + age_after[:, None])
        )
        delta = c_ab + c_ba - (cost[ra] + cost[er])[None, :]
        k = int(np.argmin(delta))
        if delta.flat[k] >= -self._threshold():
            return set()
        i, e = divmod(k, delta.shape[1])
        rb, j = int(er[e]), int(eq[e])
        ta, tb = self.trips[ra], self.trips[rb]
        self.trips[ra], self.trips[rb] = ta[:i] + tb[j:], tb[:j] + ta[i:]
        self.refresh(ra)
        self.refresh(rb)
        return {ra, rb}

    def improve_trip(self, r: int) -> bool:
        """Best-improvement descent inside trip r over the batch neighbourhood; True if it moved."""
        moved = False
        while True:
            trip = self.trips[r]
            m = len(trip)
            if m < 2 or m > MAX_BATCH_TRIP:
                return moved
            stops = np.asarray([0, *trip], dtype=np.int64)
            grid = np.ix_(stops, stops)
            arcs = _intra_arcs(m)
            costs = self.arcs.ae[grid].ravel()[arcs].sum(axis=1) + self.arcs.bt[grid].ravel()[arcs] @ self._weights(m)
            k = int(np.argmin(costs))
            if costs[k] >= self.cost[r] - self._threshold():
                return moved
            self.trips[r] = [trip[i] for i in _intra_templates(m)[k].tolist()]
            self.refresh(r)
            moved = True

    @staticmethod
    @functools.lru_cache(maxsize=128)
    def _weights(m: int) -> np.ndarray:
        return np.arange(m + 1, dtype=float)

    def local_search(
        self, rng: np.random.Generator, trips: set[int] | None = None, nodes: Sequence[int] | None = None
    ) -> None:
        """Descend until no move improves. With ``trips`` None every trip and sensor is examined,
        and every sensor of a trip that a move touches is examined again. Otherwise only the given
        trips (intra-trip moves, tail exchanges with every other trip) and sensors (node moves)
        are examined, then the trips touched and the sensors moved by the moves applied."""
        full = trips is None
        trip_queue = {r for r, t in enumerate(self.trips) if t} if trips is None else set(trips)
        node_queue = list(range(1, self.arcs.n + 1)) if nodes is None and full else list(nodes or [])
        while trip_queue or node_queue:
            touched: set[int] = set()
            moved: list[int] = []
            for r in sorted(trip_queue):
                if self.improve_trip(r):
                    touched.add(r)
            for u in rng.permutation(np.asarray(sorted(set(node_queue)), dtype=np.int64)).tolist():
                got, who = self.improve_node(int(u))
                touched |= got
                moved += who
            pending = sorted(trip_queue | touched)
            while pending:
                r = pending.pop(0)
                if not self.trips[r]:
                    continue
                got = self.improve_pair(r)
                if got:
                    touched |= got
                    pending = sorted(set(pending) | got)
            touched = {t for t in touched if self.trips[t]}
            trip_queue = touched
            node_queue = [u for t in sorted(touched) for u in self.trips[t]] if full else moved

    # -- ruin and recreate ----------------------------------------------------------------------------

    def ruin(self, rng: np.random.Generator, count: int) -> tuple[list[int], set[int]]:
        """Remove about ``count`` sensors near a random one: its nearest neighbours, or strings of
        the trips that hold them."""
        n = self.arcs.n
        centre = int(rng.integers(1, n + 1))
        near = [centre, *self.arcs.neighbours[centre].tolist()]
        removed: list[int] = []
        taken: set[int] = set()
        if rng.random() < 0.5:
            removed = near[:count]
        else:
            for v in near:
                if len(removed) >= count:
                    break
                r = int(self.trip_of[v])
                if v in removed or r in taken:
                    continue
                taken.add(r)
                trip = self.trips[r]
                length = int(rng.integers(1, min(len(trip), max(1, count - len(removed))) + 1))
                at = trip.index(v)
                start = int(rng.integers(max(0, at - length + 1), min(at, len(trip) - length) + 1))
                removed.extend(trip[start : start + length])
        touched = {int(self.trip_of[v]) for v in removed}
        gone = set(removed)
        for r in touched:
            self.trips[r] = [s for s in self.trips[r] if s not in gone]
        for v in removed:
            self.trip_of[v] = -1
        for r in touched:
            self.refresh(r)
        return removed, touched

    def recreate(self, removed: list[int], rng: np.random.Generator, blink: float = 0.01) -> set[int]:
        """Cheapest insertion of each removed sensor (arcs skipped with probability ``blink``)."""
        touched: set[int] = set()
        how = int(rng.integers(0, 4))
        if how == 0:
            order = rng.permutation(removed).tolist()
        else:
            depot = self.arcs.dist[0]
            key = np.asarray([depot[v] for v in removed])
            if how == 1:
                order = [removed[i] for i in np.argsort(-key, kind="stable")]
            elif how == 2:
                order = [removed[i] for i in np.argsort(key, kind="stable")]
            else:
                order = sorted(removed)
        for v in order:
            seq = [int(v)]
            ins = self.insertion_costs(seq, 0.0, 0.0, 0.0)
            # arcs into sensors not yet placed are stale: their heads are out of every trip
            ins[self.edges()[4] < 0] = np.inf
            if blink > 0 and ins.size:
                ins[rng.random(ins.size) < blink] = np.inf
            k = int(np.argmin(ins)) if ins.size else -1
            new = self.new_trip_cost(seq, 0.0, 0.0, 0.0)
            if k < 0 or not np.isfinite(ins[k]) or new < ins[k]:
                r = self._slot()
                self.trips[r] = seq
                self.refresh(r)
            else:
                ey, er = self.edges()[1], self.edges()[4]
                r, head = int(er[k]), int(ey[k])
                t = self.trips[r]
                at = len(t) if head == 0 else t.index(head)
                t.insert(at, int(v))
                self.refresh(r)
            touched.add(r)
        return touched


# -- giant tour of a solution ----------------------------------------------------------------------


def chain_trips(arcs: Arcs, trips: Sequence[Sequence[int]]) -> list[int]:
    """The giant tour of a solution: its trips chained greedily, each next trip the one whose first
    sensor is nearest to the last sensor of the previous (the first trip: nearest to the depot)."""
    left = [list(t) for t in trips if t]
    order: list[int] = []
    here = 0
    while left:
        k = min(range(len(left)), key=lambda i: (arcs.dist[here, left[i][0]], i))
        trip = left.pop(k)
        order.extend(trip)
        here = trip[-1]
    return order


# -- the driver --------------------------------------------------------------------------------------


@dataclass
class HeuristicStats:
    iterations: int = 0
    improvements: int = 0
    start_cost: float = 0.0
    start_method: str = ""
    search_time_s: float = 0.0
    stopped_by: str = "iterations"
    #: distinct trips of accepted solutions (columns for the bound's master problem)
    pool: set[tuple[int, ...]] = field(default_factory=set)


def _pool(pool: set[tuple[int, ...]], trips: Sequence[Sequence[int]], cap: int) -> None:
    for t in trips:
        if t and len(pool) < cap:
            pool.add(tuple(t))


def default_iterations(k: int) -> int:
    """The iteration cap of the iterated local search: 40 K up to K = 63, then 160000 / K (an
    iteration costs about K), so that on one core of the measuring machine the cap, not the default
    budget, ends the search at every K (about 5 s at K = 100 and 200; 1-2 s at K <= 30)."""
    return int(max(300, min(40 * k, 160000 // max(k, 1))))


def solve_heuristic(
    instance: Instance,
    weights: Weights,
    deadline: float | None = None,
    seed: int = 0,
    iterations: int | None = None,
) -> tuple[Trips, float, HeuristicStats]:
    """Best trips found, their cost (weighted, without constant), and search statistics."""
    start_clock = time.perf_counter()
    arcs = Arcs(instance, weights)
    n = arcs.n
    stats = HeuristicStats()
    rng = np.random.default_rng(seed)
    starts: list[tuple[str, list[int]]] = []
    nn = nearest_neighbour_tour(arcs)
    starts += [("nearest-neighbour", nn), ("nearest-neighbour reversed", nn[::-1])]
    sweep = sweep_tour(instance)
    if sweep is not None:
        starts += [("sweep", sweep), ("sweep reversed", sweep[::-1])]
    best_cost, best_trips, stats.start_method = math.inf, [], ""
    for name, order in starts:
        c, trips = split_tour(arcs, order)
        if c < best_cost - 1e-15:
            best_cost, best_trips, stats.start_method = c, trips, name
    stats.start_cost = best_cost
    search = Search(arcs, best_trips)
    search.local_search(rng)
    best = search.snapshot()
    best_cost = search.total
    current_cost = best_cost
    cap = default_iterations(n) if iterations is None else iterations
    pool_cap = 30 * n
    _pool(stats.pool, search.trips, pool_cap)
    t0, t1 = TEMPERATURES  # simulated-annealing temperatures, relative to the best cost
    for it in range(cap):
        if deadline is not None and time.perf_counter() > deadline:
            stats.stopped_by = "time"
            break
        stats.iterations = it + 1
        before = search.snapshot()
        count = int(rng.integers(2, max(3, min(n // 4, MAX_RUIN)) + 1))
        removed, touched = search.ruin(rng, min(count, n))
        touched |= search.recreate(removed, rng)
        search.local_search(rng, {r for r in touched if search.trips[r]}, removed)
        new_cost = search.total
        temp = best_cost * t0 * (t1 / t0) ** (it / max(1, cap - 1))
        if new_cost < best_cost - IMPROVE_RTOL * best_cost:
            # re-split the new best along its giant tour; keep whichever is cheaper
            split_cost, split_trips = split_tour(arcs, chain_trips(arcs, search.solution()))
            if split_cost < new_cost - IMPROVE_RTOL * new_cost:
                search = Search(arcs, split_trips)
                search.local_search(rng)
                new_cost = search.total
            best_cost, best = new_cost, search.snapshot()
            current_cost = new_cost
            stats.improvements += 1
            _pool(stats.pool, search.trips, pool_cap)
        elif new_cost < current_cost or rng.random() < math.exp(-(new_cost - current_cost) / max(temp, 1e-300)):
            current_cost = new_cost
            _pool(stats.pool, search.trips, pool_cap)
        else:
            search.restore(before)
    search.restore(best)
    search.local_search(rng)
    trips = search.solution()
    cost = arcs.solution_cost(trips)
    stats.search_time_s = time.perf_counter() - start_clock
    return trips, cost, stats


class HeuristicFormulation(DirectFormulation):
    """Giant tour + optimal split + iterated local search, with a lower bound (see the module
    docstring). ``seed`` fixes the search; ``iterations`` caps it (None: :func:`default_iterations`)."""

    info = FormulationInfo(
        "heuristic",
        "direct",
        "multi",
        False,
        "giant-tour split + iterated local search; bound by q-route column generation (>= position LP)",
        exact=False,
    )

    def __init__(self, seed: int = 0, iterations: int | None = None, with_bound: bool = True) -> None:
        self.seed = seed
        self.iterations = iterations
        self.with_bound = with_bound

    def solve(self, instance: Instance, weights: Weights, time_limit_s: float | None = None) -> DirectResult:
        from uavbench.formulations.walk_bound import lower_bound

        start = time.perf_counter()
        budget = DEFAULT_TIME_LIMIT_S if time_limit_s is None else float(time_limit_s)
        search_budget = budget * (1.0 - BOUND_SHARE) if self.with_bound else budget
        trips, cost, stats = solve_heuristic(
            instance, weights, deadline=start + search_budget, seed=self.seed, iterations=self.iterations
        )
        extra: dict[str, object] = {
            "iterations": stats.iterations,
            "improvements": stats.improvements,
            "start_cost": stats.start_cost,
            "start_method": stats.start_method,
            "search_time_s": stats.search_time_s,
            "stopped_by": stats.stopped_by,
            "seed": self.seed,
        }
        bound: float | None = None
        if self.with_bound:
            remaining = max(0.0, budget - (time.perf_counter() - start))
            columns = [list(t) for t in sorted(stats.pool)] + trips
            lb = lower_bound(instance, weights, time_limit_s=remaining, incumbent=columns)
            bound = min(lb.value, cost) if lb.value is not None else None
            extra["bound_method"] = lb.method
            extra["bound_time_s"] = lb.time_s
            extra["bound_rounds"] = lb.iterations
            extra["bound_converged"] = lb.converged
            extra["bound_columns"] = lb.columns
        proven = bound is not None and cost - bound <= 1e-9 * max(abs(cost), 1e-10)
        return DirectResult(
            status="optimal" if proven else "feasible",
            trips=trips,
            objective=cost,
            bound=bound,
            solve_time_s=time.perf_counter() - start,
            message="" if proven else "heuristic answer; gap to the lower bound reported",
            extra=extra,
        )
