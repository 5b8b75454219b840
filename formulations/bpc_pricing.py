"""Pricing for branch-price-and-cut over trips: ng-route labelling for the position-weighted cost.

A trip ``0 -> s_1 -> ... -> s_m -> 0`` costs ``sum_p (a E(s_p, s_{p+1}) + b p T(s_p, s_{p+1}))``
(s_0 = s_{m+1} = 0): the arc leaving the p-th sensor carries p times its time, because the checker's
age of a sensor is the time from leaving it to the depot (``instances/evaluation.py``). Counted
FORWARD from the depot, the weight of the next arc is the number of sensors visited so far, which a
forward label knows: the labels carry (node, p = visits so far, reduced cost, ng memory, subset-row
parities), and extending a label at p over i -> j costs ``a E_ij + b p T_ij - u_j`` (plus the
subset-row penalties), exact without knowing how the trip continues. Labels are created level by
level (p = 1, 2, ...; a label at level p is extended before any of level p + 1 exists).

**ng-routes** (Baldacci, Mingozzi & Roberti 2011). Each sensor j has a neighbourhood N(j) (itself and
its nearest sensors). A label's memory is the set of sensors it may not revisit: extending to j gives
``(memory & N(j)) | {j}``. Every elementary trip is an ng-route, so the master over ng-routes is a
relaxation whose integer solutions are elementary (a repeated sensor has coefficient 2 in its
set-partition row). The neighbourhoods are enlarged step by step where the LP uses cycling
columns (``grow``), which tightens elementarity as needed (dynamic ng-routes, Roberti & Mingozzi 2014).

**Dominance** (proved here). Label A dominates B at the same node if

    p_A <= p_B,   memory_A subset of memory_B,
    c_A + sum_{cuts r: A odd, B even} (-sigma_r)  <=  c_B + (p_B - p_A) rho(node),

rho(i) the least b-weighted time of any path from i to the depot (a shortest path on b T, so it is
valid whatever the triangle inequality). Proof: let B finish by arcs e_1..e_r (back to the depot).
A can take the same arcs: each next sensor is outside memory_B, hence outside memory_A, and memories
stay nested ((M & N) | {j} is monotone in M); A has p_A + r <= p_B + r <= K visits. Arc e_t costs A
``a E + b (p_A + t - 1) T`` and B ``a E + b (p_B + t - 1) T``, so B pays (p_B - p_A) * (b-weighted time
of e_1..e_r) >= (p_B - p_A) rho more on the arcs; the duals collected are the same; and per subset-row
cut A pays at most one penalty more than B (after the next visit to the cut's set the parities can
only re-synchronise), and only on cuts where A's parity is odd and B's even. Summing, A's completed
trip costs no more than B's. Two unsafe variants are easy to write and are caught by the tests: the
bonus with p_A > p_B (there B pays less on every later arc, not more), and rho taken as the direct
return time b T_i0, which overstates the least remaining time when the matrices break the triangle
inequality (``tests/formulations/test_bpc.py``).

**Completion bounds.** Before labelling, a backward dynamic program over (sensor, visit count) gives
the least reduced cost of finishing from sensor i as the p-th visit over q-routes (walks; no
elementarity, no cut penalties, which are >= 0): a label whose cost plus this bound is not below the
pricing threshold cannot end in a column of negative reduced cost and is dropped. Arcs can also be
forbidden per position (branching, reduced-cost fixing).
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.csgraph import shortest_path

from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

#: sensors in each initial ng neighbourhood (the sensor itself included)
NG_SIZE = 8
#: the largest neighbourhood ``grow`` builds
NG_MAX = 16


@dataclass
class Duals:
    """Master duals: per sensor (index 0 unused), the trip-count row, and the subset-row cuts."""

    u: np.ndarray  # length K + 1
    mu: float = 0.0
    #: (bitmask of the cut's sensors, dual sigma <= 0) for cuts with a nonzero dual
    cuts: list[tuple[int, float]] = field(default_factory=list)


@dataclass
class PricingResult:
    columns: list[tuple[float, list[int]]]  # (reduced cost, route of sensor ids)
    labels: int
    exact: bool  # no label was dropped by a cap: no column below the threshold was missed


class TripCosts:
    """Position-weighted arc costs of one instance under one pair of weights (node 0 the depot)."""

    def __init__(self, instance: Instance, weights: Weights) -> None:
        self.k = instance.num_sensors
        self.ae = weights.energy * np.asarray(instance.energy_j, dtype=float)
        self.bt = weights.aoi_sum * np.asarray(instance.time_s, dtype=float)
        graph = self.bt.copy()
        # csgraph treats 0 as "no arc": replace zero-time arcs by a tiny positive value
        off = ~np.eye(self.k + 1, dtype=bool)
        graph[off & (graph <= 0)] = 1e-300
        np.fill_diagonal(graph, 0.0)
        self.rho = shortest_path(graph, directed=True, indices=None)[:, 0].copy()
        self.rho[0] = 0.0

    def cost(self, route: Sequence[int]) -> float:
        c, prev = 0.0, 0
        for p, s in enumerate(route):
            c += self.ae[prev, s] + p * self.bt[prev, s]
            prev = s
        return float(c + self.ae[prev, 0] + len(route) * self.bt[prev, 0])

    def arc_cost(self, p: int) -> np.ndarray:
        return self.ae + p * self.bt


def ng_neighbourhoods(costs: TripCosts, size: int = NG_SIZE) -> list[int]:
    """Bitmask per node (index 0 unused) of the sensor and its ``size - 1`` nearest sensors (by
    energy plus time weight, both directions)."""
    k = costs.k
    d = costs.ae[1:, 1:] + costs.bt[1:, 1:]
    d = d + d.T
    np.fill_diagonal(d, -1.0)
    masks = [0]
    for i in range(k):
        near = np.argsort(d[i], kind="stable")[: min(size, k)]
        m = 0
        for j in near:
            m |= 1 << int(j + 1)
        masks.append(m | 1 << (i + 1))
    return masks


def grow(ng: list[int], routes: Sequence[Sequence[int]], limit: int = NG_MAX) -> int:
    """Forbid the cycles of the given routes: for each repeated sensor s, add s to the neighbourhood
    of every sensor between its two visits. Returns how many memberships were added."""
    added = 0
    for route in routes:
        last: dict[int, int] = {}
        for pos, s in enumerate(route):
            if s in last:
                for t in route[last[s] + 1 : pos]:
                    if not ng[t] >> s & 1 and bin(ng[t]).count("1") < limit:
                        ng[t] |= 1 << s
                        added += 1
            last[s] = pos
    return added


def open_arcs(k: int, last: int | None = None) -> list[np.ndarray]:
    """Arc masks per position p = 0..last (default K) with every arc allowed: from the depot at
    p = 0, between distinct sensors and back to the depot at p >= 1."""
    last = k if last is None else last
    masks = [np.ones((k + 1, k + 1), dtype=bool) for _ in range(last + 1)]
    for m in masks:
        np.fill_diagonal(m, False)
    masks[0][:, :] = False
    masks[0][0, 1:] = True
    return masks


class Pricer:
    """Forward ng-route labelling by visit count with completion bounds (module docstring)."""

    def __init__(self, costs: TripCosts, ng: list[int], rho: np.ndarray | None = None) -> None:
        self.costs = costs
        self.k = costs.k
        self.ng = ng
        #: the dominance bonus per node; tests replace it to show that an unsafe rho loses optima
        self.rho = costs.rho if rho is None else rho
        #: bonus for p_A > p_B too (an unsafe rule, for the tests only)
        self.unsafe_symmetric = False

    def completion(
        self, duals: Duals, allowed: list[np.ndarray], last: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """2-cycle-free completion bounds: g1[p, i] the least reduced cost (no cuts, no other
        elementarity) of finishing from sensor i as the p-th visit, its own dual counted; s1 the
        successor that attains it (0: the depot); g2 the least over other successors. Trips of at
        most ``last`` visits. From sensor i reached from h, ``g1`` is a bound unless s1 = h, then g2."""
        k = self.k
        u = duals.u
        g1 = np.full((last + 2, k + 1), np.inf)
        g2 = np.full((last + 2, k + 1), np.inf)
        s1 = np.full((last + 2, k + 1), -1, dtype=np.int64)
        idx = np.arange(k)
        for p in range(last, 0, -1):
            c = np.where(allowed[p], self.costs.arc_cost(p), np.inf)
            m = np.full((k, k + 1), np.inf)
            m[:, 0] = c[1:, 0] - duals.mu
            if p < last:
                # from i via j: j's best unless j's best goes back to i
                nxt = np.broadcast_to(g1[p + 1, 1:], (k, k)).copy()
                back = s1[p + 1, 1:]  # back[j-1] = successor of j
                rows = np.nonzero(back >= 1)[0]
                nxt[back[rows] - 1, rows] = g2[p + 1, 1:][rows]
                m[:, 1:] = c[1:, 1:] + nxt - u[None, 1:]
            j1 = np.argmin(m, axis=1)
            v1 = m[idx, j1]
            m[idx, j1] = np.inf
            g1[p, 1:] = v1
            g2[p, 1:] = m.min(axis=1)
            s1[p, 1:] = j1
        return g1, s1, g2

    def price(
        self,
        duals: Duals,
        allowed: list[np.ndarray],
        threshold: float = -1e-9,
        max_columns: int = 30,
        bucket_cap: int | None = None,
        label_limit: int | None = None,
        deadline: float | None = None,
        enumerate_sets: bool = False,
    ) -> PricingResult:
        """Columns of reduced cost below ``threshold`` (the most negative, at most ``max_columns``).

        ``allowed[p]`` ((K+1) x (K+1) booleans, p = 0..last) says which arcs may leave the p-th visit
        (p = 0: from the depot); trips have at most ``last = len(allowed) - 1`` visits.
        ``bucket_cap`` keeps at most that many labels per node and level (a heuristic pricing);
        ``label_limit`` stops after that many labels (also heuristic); so does the ``deadline``
        (``time.perf_counter()`` seconds).

        ``enumerate_sets``: route enumeration instead of pricing -- every elementary route below the
        threshold, the cheapest order per visited set only (labels with the same node and the same
        visited set: the cheaper one is kept, the only dominance; ng memories are ignored)."""
        k = self.k
        last = min(len(allowed) - 1, k)
        u = duals.u
        g1, s1, g2 = self.completion(duals, allowed, last)
        if len(duals.cuts) > 63:
            raise ValueError("at most 63 active subset-row cuts")
        cuts_of: list[list[int]] = [[] for _ in range(k + 1)]
        pen = np.array([-s for _m, s in duals.cuts], dtype=float)
        for r, (mask, _s) in enumerate(duals.cuts):
            for j in range(1, k + 1):
                if mask >> j & 1:
                    cuts_of[j].append(r)
        pen_list = pen.tolist()
        rho = self.rho
        node: list[int] = []
        level: list[int] = []
        cost: list[float] = []
        memory: list[int] = []
        state: list[int] = []
        parent: list[int] = []
        alive = bytearray()
        #: per node: (cost, label id, memory, level, cut parities), sorted by cost (the dominance
        #: scan reads the tuple, not the label lists); ``fresh`` holds the labels of the level being
        #: built only, the ones a new label can dominate (labels are created level by level)
        buckets: list[list[tuple[float, int, int, int, int]]] = [[] for _ in range(k + 1)]
        fresh: list[list[tuple[float, int, int, int, int]]] = [[] for _ in range(k + 1)]
        exact = True
        use_dominance = bucket_cap is None and not enumerate_sets
        best_of: dict[tuple[int, int], int] = {}
        unsafe = self.unsafe_symmetric

        def penalty_over(diff: int, slack: float) -> bool:
            """Whether the penalties of the cuts in ``diff`` (a parity bitmask) sum above
            ``slack``; set bits only, stopping once above (every penalty is >= 0)."""
            total = 0.0
            while diff:
                low = diff & -diff
                total += pen_list[low.bit_length() - 1]
                if total > slack:
                    return True
                diff ^= low
            return False

        def dominated(j: int, p: int, c: float, mem: int, st: int) -> bool:
            rj = rho[j]
            reach = c + (k if unsafe else p - 1) * rj + 1e-12 * abs(c)
            for ca, _a, ma, pa, sa in buckets[j]:
                if ca > reach:
                    return False
                if ma & ~mem:
                    continue
                if pa > p and not unsafe:
                    continue
                slack = c + abs(p - pa) * rj + 1e-12 * abs(c) - ca
                if slack < 0.0:
                    continue
                if sa & ~st and penalty_over(sa & ~st, slack):
                    continue
                return True
            return False

        def remove_dominated_by(j: int, p: int, c: float, mem: int, st: int) -> None:
            bucket = fresh[j]
            for idx in range(bisect.bisect_left(bucket, (c, -1)), len(bucket)):
                cb, b, mb, pb, sb = bucket[idx]
                if pb == p and alive[b] and not (mem & ~mb):
                    if not (st & ~sb and penalty_over(st & ~sb, cb - c)):
                        alive[b] = 0

        def push(j: int, p: int, c: float, mem: int, st: int, par: int) -> int:
            node.append(j)
            level.append(p)
            cost.append(c)
            memory.append(mem)
            state.append(st)
            parent.append(par)
            alive.append(1)
            lid = len(node) - 1
            if use_dominance:
                entry = (c, lid, mem, p, st)
                bisect.insort(buckets[j], entry)
                bisect.insort(fresh[j], entry)
            return lid

        found: list[tuple[float, int]] = []
        current: list[int] = []
        a0 = np.where(allowed[0][0], self.costs.arc_cost(0)[0], np.inf)
        for j in range(1, k + 1):
            c = float(a0[j] - u[j])
            if c + g1[1, j] < threshold:
                st = 0
                for r in cuts_of[j]:
                    st |= 1 << r
                current.append(push(j, 1, c, 1 << j, st, -1))
        stopped = False
        for p in range(1, last + 1):
            arc = np.where(allowed[p], self.costs.arc_cost(p), np.inf)
            step = arc[:, 1:] - u[None, 1:]  # [i, j-1]
            nxt: list[int] = []
            if use_dominance:
                fresh = [[] for _ in range(k + 1)]
            if bucket_cap is not None:
                current = sorted((a for a in current if alive[a]), key=lambda a: cost[a])
                per: dict[int, int] = {}
                kept = []
                for a in current:
                    if per.get(node[a], 0) < bucket_cap:
                        per[node[a]] = per.get(node[a], 0) + 1
                        kept.append(a)
                    else:
                        exact = False
                current = kept
            if p < last:
                gnext1, gnext2, snext = g1[p + 1, 1:], g2[p + 1, 1:], s1[p + 1, 1:]
            for a in current:
                if not alive[a]:
                    continue
                i, c, mem, st = node[a], cost[a], memory[a], state[a]
                rc = c + arc[i, 0] - duals.mu
                if rc < threshold:
                    found.append((float(rc), a))
                if p == last:
                    continue
                row = step[i]
                lb = c + row + np.where(snext == i, gnext2, gnext1)
                cand = np.nonzero(lb < threshold)[0]
                for j0 in cand.tolist():
                    j = j0 + 1
                    if mem >> j & 1:
                        continue
                    nc = c + float(row[j0])
                    nst = st
                    for r in cuts_of[j]:
                        if nst >> r & 1:
                            nc += pen_list[r]
                            nst &= ~(1 << r)
                        else:
                            nst |= 1 << r
                    if nc + (gnext2[j0] if snext[j0] == i else gnext1[j0]) >= threshold:
                        continue
                    if enumerate_sets:
                        nmem = mem | (1 << j)
                        other = best_of.get((j, nmem))
                        if other is not None:
                            if cost[other] <= nc:
                                continue
                            alive[other] = 0
                        best_of[j, nmem] = len(node)
                    else:
                        nmem = (mem & self.ng[j]) | (1 << j)
                    if use_dominance:
                        if dominated(j, p + 1, nc, nmem, nst):
                            continue
                        remove_dominated_by(j, p + 1, nc, nmem, nst)
                    nxt.append(push(j, p + 1, nc, nmem, nst, a))
                if (label_limit is not None and len(node) > label_limit) or (
                    deadline is not None and time.perf_counter() > deadline
                ):
                    stopped = True
                    break
            if stopped:
                exact = False
                break
            current = nxt
            if not current:
                break
        found.sort()
        columns: list[tuple[float, list[int]]] = []
        seen: set[tuple[int, ...]] = set()
        seen_sets: set[frozenset[int]] = set()
        for rc, a in found:
            route: list[int] = []
            while a >= 0:
                route.append(node[a])
                a = parent[a]
            key = tuple(reversed(route))
            if key in seen or (enumerate_sets and frozenset(key) in seen_sets):
                continue
            seen.add(key)
            seen_sets.add(frozenset(key))
            columns.append((rc, list(key)))
            if len(columns) >= max_columns:
                break
        return PricingResult(columns, len(node), exact)


def reduced_cost(costs: TripCosts, route: Sequence[int], duals: Duals) -> float:
    """The reduced cost of a route under the duals (the same penalties as the labelling)."""
    rc = costs.cost(route) - float(sum(duals.u[s] for s in route)) - duals.mu
    for mask, sigma in duals.cuts:
        hits = sum(1 for s in route if mask >> s & 1)
        rc -= sigma * (hits // 2)
    return rc
