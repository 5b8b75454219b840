"""A closed-tour engine for symmetric costs: 2-opt and Or-opt on neighbour lists, iterated by kicks.

Used by the heuristic for its giant tours, and at the energy end (no AoI weight) as its main search:
there a route's cost is the energy of a closed walk, which on the suite's matrices is a symmetric
cost plus node potentials (:func:`symmetrise`), so a tour through the depot and the sensors on that
symmetric matrix is priced exactly.

* **Neighbourhoods** (each move priced in O(1) from the symmetric matrix): 2-opt for every node a
  and each of its ``NEIGHBOURS`` nearest c (both tour directions, pruned by the gain criterion
  d(a, succ a) > d(a, c)); Or-opt: a segment of 1-3 nodes that starts or ends at a, moved in
  either orientation next to a neighbour of one of its ends (both sides of that neighbour); and
  Or-3opt, a sequential 3-opt move (a depth-3 Lin-Kernighan step): remove (a, succ a), (c, e) and
  (f, g) with e a neighbour of a, and move the path succ a .. c, in either orientation, between f
  and g (f a neighbour of the path's end that it joins). Optionally (``USE_LK``; off by default,
  slower per second here) Lin-Kernighan chains of 2-opt flips of depth ``LK_DEPTH``. Don't-look
  bits: only nodes next to a changed arc are examined again.
* **Iteration**: a double bridge (A B C D -> A C B D; half the time its cut points are a random
  node and three of its nearest neighbours, otherwise two consecutive segments of at most
  ``KICK_SPAN`` nodes), then the local search from the touched nodes; the kicked tour replaces the
  current one when it is worse by at most ``ACCEPT_WORSE`` neighbour spreads times a uniform draw
  (the best tour is kept apart; the spread is blind to a constant added at a node, the hover). A run
  of ``iterations`` kicks from a seed is deterministic whatever the machine's load; a ``deadline``
  (``time.perf_counter()`` value) can stop it earlier.
"""

from __future__ import annotations

import random
import time
from collections.abc import Sequence

import numpy as np

#: nearest neighbours examined per node
NEIGHBOURS = 10
#: depth of a Lin-Kernighan chain, and the choices tried at its first level
LK_DEPTH = 6
LK_BREADTH = 3
#: whether the local search tries the Lin-Kernighan chains after 2-opt, Or-opt and Or-3opt. Off by
#: default: measured at K = 200 (6 instances, 1500 kicks) they cost 2.6x the time for no better tours
#: (0.28% vs 0.20% above LKH-3 on flight energy), and with the time given back as kicks (4000) the
#: search without them ends 0.10% above; the tentative flips of the array representation are the cost
USE_LK = False
#: longest segment moved by Or-opt
MAX_OR_SEGMENT = 3
#: most nodes in each of the two exchanged segments of a kick
KICK_SPAN = 30
#: a move must gain more than this fraction of the tour's cost
GAIN_RTOL = 1e-12
#: a kicked tour worse by up to this multiple of the neighbour spread (times a uniform draw) is
#: accepted as the current one (the best is kept apart); measured at K = 200 (uniform, clustered)
ACCEPT_WORSE = 1.0
#: share of kicks whose cut points are a node and three of its neighbours
GEOMETRIC_KICKS = 0.5


def symmetrise(cost: np.ndarray) -> tuple[np.ndarray, float]:
    """A symmetric matrix S and the largest |S - C'| where C' = C - g_i / 2 + g_j / 2 is the
    potential-shifted C (every closed tour costs the same under C and C', since each node is left
    and entered once). g is the least-squares potential of the antisymmetric part (its row means);
    S = (C' + C'^T) / 2. When C is a symmetric matrix plus node potentials (the suite's arc energy:
    a symmetric flight part plus the hover at the tail), the returned error is ~0 and tours cost
    exactly the same under S and C; otherwise S is a guide only."""
    c = np.asarray(cost, dtype=float)
    anti = c - c.T
    g = anti.mean(axis=1)
    shifted = c - g[:, None] / 2 + g[None, :] / 2
    sym = (shifted + shifted.T) / 2
    np.fill_diagonal(sym, 0.0)
    off = ~np.eye(len(c), dtype=bool)
    err = float(np.abs(sym - shifted)[off].max()) if len(c) > 1 else 0.0
    return sym, err


def tour_cost(d: Sequence[Sequence[float]] | np.ndarray, tour: Sequence[int]) -> float:
    """Cost of the closed tour (last node back to the first)."""
    return float(sum(d[tour[i - 1]][tour[i]] for i in range(len(tour))))


class TourSearch:
    """A closed tour with positions, neighbour lists and don't-look bits (module docstring)."""

    def __init__(
        self, dist: np.ndarray, tour: Sequence[int], neighbours: int = NEIGHBOURS, lin_kernighan: bool = USE_LK
    ) -> None:
        self.lin_kernighan = lin_kernighan
        d = np.asarray(dist, dtype=float)
        self.n = len(tour)
        self.d: list[list[float]] = d.tolist()
        masked = d.copy()
        np.fill_diagonal(masked, np.inf)
        k = max(0, min(neighbours, self.n - 1))
        order = np.argsort(masked, axis=1, kind="stable")[:, :k]
        self.neigh: list[list[int]] = order.tolist()
        self.tour: list[int] = list(tour)
        self.pos: list[int] = [0] * len(d)
        for i, v in enumerate(self.tour):
            self.pos[v] = i
        self.cost = tour_cost(self.d, self.tour)
        self.queue: list[int] = []
        self.queued = [False] * len(d)

    # -- tour primitives --------------------------------------------------------------------------

    def succ(self, v: int) -> int:
        return self.tour[(self.pos[v] + 1) % self.n]

    def pred(self, v: int) -> int:
        return self.tour[self.pos[v] - 1]

    def push(self, *nodes: int) -> None:
        for v in nodes:
            if not self.queued[v]:
                self.queued[v] = True
                self.queue.append(v)

    def _reverse(self, i: int, j: int) -> None:
        """Reverse the path from position i to position j (cyclic, inclusive); the shorter of the
        path and its complement is reversed (the same cycle)."""
        n, t, pos = self.n, self.tour, self.pos
        length = (j - i) % n + 1
        if 2 * length > n:
            i, j = (j + 1) % n, (i - 1) % n
            length = n - length
        if length < 2:
            return
        if i <= j:
            t[i : j + 1] = t[i : j + 1][::-1]
            for k in range(i, j + 1):
                pos[t[k]] = k
            return
        # the path wraps around the end of the array
        piece = (t[i:] + t[: j + 1])[::-1]
        head = n - i
        t[i:] = piece[:head]
        t[: j + 1] = piece[head:]
        for k in range(i, n):
            pos[t[k]] = k
        for k in range(j + 1):
            pos[t[k]] = k

    def _move_segment(self, seg: list[int], after: int, reverse: bool) -> None:
        """Take the tour-consecutive nodes ``seg`` out and put them (reversed if asked) right after
        node ``after``; only the positions between the old and the new place change."""
        n, t, pos = self.n, self.tour, self.pos
        s, length = pos[seg[0]], len(seg)
        piece = seg[::-1] if reverse else seg
        ja = pos[after]
        if s + length > n:  # the segment wraps around the end: rotate the tour first
            self.tour = t = t[s:] + t[:s]
            for i, v in enumerate(t):
                pos[v] = i
            s, ja = 0, pos[after]
        if ja >= s + length:
            lo, hi = s, ja + 1
            t[lo:hi] = t[s + length : ja + 1] + piece
        else:
            lo, hi = ja + 1, s + length
            t[lo:hi] = piece + t[ja + 1 : s]
        for i in range(lo, hi):
            pos[t[i]] = i

    # -- moves ------------------------------------------------------------------------------------

    def _try_two_opt(self, a: int) -> bool:
        d, t, pos, n = self.d, self.tour, self.pos, self.n
        da = d[a]
        i = pos[a]
        eps = GAIN_RTOL * self.cost
        for forward in (True, False):
            b = t[(i + 1) % n] if forward else t[i - 1]
            d_ab = da[b]
            for c in self.neigh[a]:
                g1 = d_ab - da[c]
                if g1 <= eps:
                    break
                j = pos[c]
                e = t[(j + 1) % n] if forward else t[j - 1]
                if c == b or e == a:
                    continue
                gain = g1 + d[c][e] - d[b][e]
                if gain > eps:
                    if forward:  # a b ... c e  ->  a c ... b e
                        self._reverse((i + 1) % n, j)
                    else:  # e c ... b a  ->  e b ... c a
                        self._reverse(j, (i - 1) % n)
                    self.cost -= gain
                    self.push(a, b, c, e)
                    return True
        return False

    def _try_or_opt(self, a: int) -> bool:
        d, t, pos, n, neigh = self.d, self.tour, self.pos, self.n, self.neigh
        if n < 5:
            return False
        eps = GAIN_RTOL * self.cost
        i = pos[a]
        for length in range(1, min(MAX_OR_SEGMENT, n - 3) + 1):
            starts = (i,) if length == 1 else (i, (i - length + 1) % n)  # segments beginning or ending at a
            for start in starts:
                first, last = t[start], t[(start + length - 1) % n]
                p, q = t[start - 1], t[(start + length) % n]
                removal = d[p][first] + d[last][q] - d[p][q]
                if removal <= eps:
                    continue
                best_gain, best = eps, None
                for end, other in ((first, last), (last, first)):
                    de, do = d[end], d[other]
                    for c in neigh[end]:
                        add1 = de[c]
                        if add1 >= removal - eps:
                            break
                        jc = pos[c]
                        if (jc - start) % n < length:
                            continue
                        dc = d[c]
                        nb = t[(jc + 1) % n]
                        if (pos[nb] - start) % n >= length:
                            gain = removal - add1 - do[nb] + dc[nb]
                            if gain > best_gain:
                                best_gain, best = gain, (c, nb, end, True)
                        nb = t[jc - 1]
                        if (pos[nb] - start) % n >= length:
                            gain = removal - add1 - do[nb] + dc[nb]
                            if gain > best_gain:
                                best_gain, best = gain, (c, nb, end, False)
                if best is not None:
                    c, nb, end, after_c = best
                    seg = [t[(start + k) % n] for k in range(length)]
                    # the piece goes between c and nb with `end` next to c
                    if after_c:
                        self._move_segment(seg, c, reverse=end != first)
                    else:
                        self._move_segment(seg, nb, reverse=end == first)
                    self.cost -= best_gain
                    self.push(p, q, c, nb, first, last)
                    return True
        return False

    def _try_or3(self, a: int) -> bool:
        """Sequential 3-opt segment insertion (depth-3 Lin-Kernighan step): remove (a, b), (c, e)
        and (f, g), with b = succ a, e = succ c, g = succ f and e a neighbour of a, and put the
        path b..c between f and g, as it was (a e..f b..c g; f a neighbour of b) or reversed
        (a e..f c..b g; f a neighbour of c)."""
        d, t, pos, n = self.d, self.tour, self.pos, self.n
        if n < 6:
            return False
        eps = GAIN_RTOL * self.cost
        i = pos[a]
        b = t[(i + 1) % n]
        d_ab = d[a][b]
        for e in self.neigh[a]:
            g1 = d_ab - d[a][e]
            if g1 <= eps:
                break
            c = t[pos[e] - 1]
            if e == b or c == a:
                continue
            span = (pos[c] - (i + 1)) % n + 1  # nodes on the path b..c
            if span >= n - 2:
                continue
            g2 = g1 + d[c][e]
            for join, far in ((b, c), (c, b)):
                dj = d[join]
                for f in self.neigh[join]:
                    g3 = g2 - dj[f]
                    if g3 <= eps:
                        break
                    jf = pos[f]
                    if (jf - (i + 1)) % n < span or f == a:
                        continue  # f on the moved path, or the gap the path leaves
                    g = t[(jf + 1) % n]
                    gain = g3 + d[f][g] - d[far][g]
                    if gain > eps:
                        seg = [t[(i + 1 + k) % n] for k in range(span)]
                        self._move_segment(seg, f, reverse=join == c)
                        self.cost -= gain
                        self.push(a, b, c, e, f, g)
                        return True
        return False

    def _try_lk(self, t1: int) -> bool:
        """A Lin-Kernighan step from t1, both tour directions (see :meth:`_lk_from`)."""
        return self._lk_from(t1, True) or self._lk_from(t1, False)

    def _lk_from(self, t1: int, forward: bool) -> bool:
        """Lin-Kernighan as a chain of 2-opt flips (depth ``LK_DEPTH``, the first level tries
        ``LK_BREADTH`` choices, deeper levels the best one): remove (t1, t2), t2 next to t1; add
        (t2, t3), t3 a neighbour of t2; remove (t4, t3), t4 the node before t3 seen from t2, by
        reversing the path t2..t4, which leaves (t1, t4) as the closing edge; continue from t4.
        The chain keeps its best closing level (gain d(t1,t2) - d(t2,t3) + d(t4,t3) - ... -
        d(t_last, t1)) and undoes the flips after it. Edges added are never removed again."""
        d, pos, n, neigh = self.d, self.pos, self.n, self.neigh
        t = self.tour
        eps = GAIN_RTOL * self.cost
        t2 = t[(pos[t1] + 1) % n] if forward else t[pos[t1] - 1]
        g0 = d[t1][t2]
        first: list[tuple[float, int, int]] = []
        for t3 in neigh[t2]:
            g1 = g0 - d[t2][t3]
            if g1 <= eps:
                break
            after = t[(pos[t2] + 1) % n] if forward else t[pos[t2] - 1]
            if t3 == t1 or t3 == after:
                continue
            t4 = t[pos[t3] - 1] if forward else t[(pos[t3] + 1) % n]
            first.append((g1 + d[t4][t3], t3, t4))
        first.sort(reverse=True)
        for value, t3, t4 in first[:LK_BREADTH]:
            flips: list[tuple[int, int]] = []
            added = {(t2, t3), (t3, t2)}
            fwd, a2, b3, b4, g = forward, t2, t3, t4, value
            best_gain, best_len, touched = eps, 0, [t1, t2]
            for _ in range(LK_DEPTH):
                i2, i4 = pos[a2], pos[b4]
                span = (i4, i2) if not fwd else (i2, i4)
                self._reverse(*span)
                flips.append(span)
                touched += [b3, b4]
                close = g - d[b4][t1]
                if close > best_gain:
                    best_gain, best_len = close, len(flips)
                fwd = t[(pos[t1] + 1) % n] == b4
                a2 = b4
                # next: the best t3 for the new t2 = b4
                da = d[a2]
                after = t[(pos[a2] + 1) % n] if fwd else t[pos[a2] - 1]
                nxt = None
                best_val = eps
                for c in neigh[a2]:
                    g1 = g - da[c]
                    if g1 <= eps:
                        break
                    if c == t1 or c == after:
                        continue
                    e = t[pos[c] - 1] if fwd else t[(pos[c] + 1) % n]
                    if (e, c) in added:
                        continue
                    val = g1 + d[e][c]
                    if val > best_val:
                        best_val, nxt = val, (c, e)
                if nxt is None:
                    break
                b3, b4 = nxt
                added.add((a2, b3))
                added.add((b3, a2))
                g = best_val
            for span in reversed(flips[best_len:]):
                self._reverse(*span)
            if best_len:
                self.cost -= best_gain
                self.push(*touched[: 2 + 2 * best_len])
                return True
        return False

    def local_search(self, deadline: float | None = None) -> None:
        """Apply improving moves until no queued node has one (don't-look bits)."""
        queue, queued = self.queue, self.queued
        steps = 0
        while queue:
            a = queue.pop()
            queued[a] = False
            if (
                self._try_two_opt(a)
                or self._try_or_opt(a)
                or self._try_or3(a)
                or (self.lin_kernighan and self._try_lk(a))
            ):
                self.push(a)
            steps += 1
            if deadline is not None and steps & 255 == 0 and time.perf_counter() > deadline:
                break

    def neighbour_spread(self) -> float:
        """The median over nodes of d(a, its 5th nearest neighbour) - d(a, its nearest): the scale
        of a local detour, blind to a constant added to every arc at a node (the hover energy)."""
        d = self.d
        rows = [d[a][nb[min(4, len(nb) - 1)]] - d[a][nb[0]] for a, nb in enumerate(self.neigh) if nb]
        return float(np.median(rows)) if rows else 0.0

    def optimise(self, deadline: float | None = None) -> None:
        self.push(*self.tour)
        self.local_search(deadline)

    # -- iterated local search ----------------------------------------------------------------------

    def kick(self, rng: random.Random) -> None:
        """A double bridge A B C D -> A C B D. Half the time its four cut points follow a random node
        and three of its nearest neighbours (the bridge then joins parts of the tour that are near
        in space, whatever their distance along the tour); otherwise the segments B and C follow a
        random position, each at most ``KICK_SPAN`` nodes."""
        n, t, pos = self.n, self.tour, self.pos
        cuts: list[int] = []
        if rng.random() < GEOMETRIC_KICKS and n >= 8:
            v = rng.randrange(n)
            near = self.neigh[v]
            cuts = sorted({pos[v], *(pos[c] for c in rng.sample(near, min(3, len(near))))})
        if len(cuts) < 4:
            span = max(1, min(KICK_SPAN, (n - 2) // 3))
            p = rng.randrange(n)
            l1, l2 = rng.randint(1, span), rng.randint(1, span)
            cuts = [p, (p + l1) % n, (p + l1 + l2) % n, (p + l1 + l2) % n]
            first = p
        else:
            first = cuts[0]
        # rotate so that B starts at index 0: u = B C D A, the last node of A being t[first]
        u = t[first + 1 :] + t[: first + 1]
        o1, o2, o3 = ((c - first) % n for c in cuts[1:])
        b_seg, c_seg, rest = u[:o1], u[o1:o2], u[o2:]
        d = self.d
        x, y = u[-1], rest[0]
        delta = (
            d[x][c_seg[0]]
            + d[c_seg[-1]][b_seg[0]]
            + d[b_seg[-1]][y]
            - d[x][b_seg[0]]
            - d[b_seg[-1]][c_seg[0]]
            - d[c_seg[-1]][y]
        )
        self.tour = c_seg + b_seg + rest
        for i, v in enumerate(self.tour):
            pos[v] = i
        self.cost += delta
        self.push(x, y, b_seg[0], b_seg[-1], c_seg[0], c_seg[-1])
        del o3


def improve_tour(
    dist: np.ndarray,
    tour: Sequence[int],
    iterations: int,
    seed: int = 0,
    deadline: float | None = None,
) -> tuple[list[int], float, int]:
    """Local search, then ``iterations`` kicks (fewer if the deadline comes first): the best
    closed tour, its cost under ``dist`` (recomputed) and the kicks done."""
    search = TourSearch(dist, tour)
    if search.n < 4:
        return list(tour), tour_cost(search.d, tour), 0
    search.optimise(deadline)
    rng = random.Random(seed)
    done = 0
    n = search.n
    best_tour, best_cost = list(search.tour), search.cost
    slack = ACCEPT_WORSE * search.neighbour_spread()
    for _ in range(iterations):
        if deadline is not None and time.perf_counter() > deadline:
            break
        saved_tour, saved_pos, saved_cost = search.tour, list(search.pos), search.cost
        search.tour = list(saved_tour)
        search.kick(rng)
        search.local_search()
        done += 1
        if search.cost < best_cost - GAIN_RTOL * abs(best_cost):
            best_tour, best_cost = list(search.tour), search.cost
        elif search.cost > saved_cost + slack * rng.random():
            search.tour, search.pos, search.cost = saved_tour, saved_pos, saved_cost
        if done % (50 * n) == 0:
            search.cost = tour_cost(search.d, search.tour)  # drop accumulated rounding
    return best_tour, tour_cost(search.d, best_tour), done
