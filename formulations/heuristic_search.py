"""The multi-trip search state of the heuristic and its moves (:mod:`uavbench.formulations.heuristic`).

Every move is priced in O(1) from per-sensor prefix data (energy from the depot, age, cumulated
ages): relocation of a segment of 1-3 sensors, in either orientation, to any arc of another trip or
to a new trip; swap of two sensors of different trips; the tail exchange of two trips (2-opt*);
inside a trip, every relocation of a segment of 1-3 sensors (both orientations), every reversal
(2-opt) and every swap as one batch for trips of at most ``MAX_BATCH_TRIP`` sensors, and for longer
trips the granular 2-opt and Or-opt of :mod:`uavbench.formulations.heuristic_trip_moves`. Ruin and
recreate perturb the solution for the iterated local search.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uavbench.formulations.heuristic_split import Arcs
from uavbench.formulations.heuristic_trip_moves import best_trip_move
from uavbench.instances.evaluation import Trips

#: an improvement must exceed this fraction of the current cost (guards against float noise)
IMPROVE_RTOL = 1e-10
#: longest segment moved by relocation and or-opt
MAX_SEGMENT = 3
#: trips longer than this use the granular intra-trip neighbourhood (the batch grows as m^2)
MAX_BATCH_TRIP = 60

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
            if m < 2:
                return moved
            if m > MAX_BATCH_TRIP:
                return self._improve_long_trip(r) or moved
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

    def _improve_long_trip(self, r: int) -> bool:
        """Granular 2-opt / Or-opt descent inside a long trip (:mod:`heuristic_trip_moves`)."""
        moved = False
        while True:
            found = best_trip_move(self.arcs.ae, self.arcs.bt, self.trips[r], self.arcs.neighbours)
            if found is None or found[0] >= -self._threshold():
                return moved
            self.trips[r] = found[1]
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
