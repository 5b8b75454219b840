"""The exact front inside one box of the energy end, by a bounded label-setting program.

At the energy end of the front (one to three long trips, the first fifth of the energy range at
K = 20) every bound the two-phase method has is weak: the set-partition LP mixes long trips, the
position LP mixes a tour with a few short trips, and the trips below a box's corner number in the
millions. What is strong there is the energy itself: a box ``(E1, A1)``-``(E2, A2)`` admits only
solutions with energy below ``E2``, a few per cent above the travelling-salesman tour, and the least
energy that completes a partial route is an exact table.

The program walks the solutions sensor by sensor, as the checker flies them. A label is a partial
route: the set ``V`` of sensors collected, the last sensor ``l`` (or the depot), the number ``p`` of
sensors collected on the current trip, and the energy and AoI sum so far. An arc ``l -> j`` adds
``E_lj`` and ``p * T_lj`` (eq. (7): the arc leaving the p-th sensor of a trip carries p times its
time), and what can follow depends only on ``(V, l, p)``, so a label dominated in both objectives
within its state is never needed. Labels are dropped when their *ideal completion* ``(E + hE, A + hA)``
leaves the box or is weakly dominated by a known solution ``u`` (every completion is then no better
than ``u``, which is known):

* ``hE(R, l)``: the least energy of a path from ``l`` over the unvisited sensors ``R`` to the depot,
  each step ``min(E_ab, E_a0 + E_0b)`` (returns to the depot in between), by a backward Held-Karp
  table over all ``2^K`` sets;
* ``hA(R, l, p) = p * tback(l) + sum_{j in R} tback(j)``: a sensor's age is the flight time from
  it back to the depot, so the p sensors of the current trip each age by at least the shortest time
  ``tback(l)`` from ``l`` back, and every sensor still to come by at least its own.

With a :class:`WeightedCompletion` at weights ``(mu, 1)`` a third bound joins them: the least
``mu * E + A`` of any completion, ``G(R, l, p)``, by the exact scalar program over (R, l, p) (the
weights of the current trip's arcs grow with p, so p is part of its state: about 1 GB and 11 s at
K = 20). A label survives only if some *local upper bound* of the known points (the corners of
their staircase inside the box) lies right of and above its ideal point and above its half-plane
``mu * E + A >= mu * E_label + A_label + G``. The ideal point alone barely feels a known point
inside the box; the half-plane does: with every third front point known, 10-30 times fewer labels
at K = 10-12, and at K = 20 every box next to the energy end the MILP routes had left open (3-42 %
above the TSP's energy) closed in 0.1-50 s once the table was built.

The result is the whole front inside the box, every point with its trips (known points strictly
inside it included). The known solutions only prune; the better they are, the fewer labels. Where
the labels would pass a cap the program stops and says so (no claim). The tables (``2^K`` sets)
limit it to ``K <= MAX_SENSORS``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavbench.formulations.pareto_dp import nondominated_indices
from uavbench.instances.evaluation import Trips
from uavbench.instances.instance import Instance

#: the largest K whose energy table is built (2^K x K float32: K = 21 0.2 GB, K = 25 3.4 GB and
#: about 100 s)
MAX_SENSORS = 25
#: the largest K whose weighted table is built (about 2^(K-1) x K x K float32: K = 20 about 1 GB,
#: K = 21 about 2.1 GB; K = 25 would need about 40 GB)
WEIGHTED_MAX_SENSORS = 21
#: labels per layer, and in all layers, at most (memory: about 40 bytes a label)
LABEL_CAP = 4_000_000
TOTAL_CAP = 40_000_000
#: two objective values within this (relative to the box's extent) are one value
REL_TOL = 1e-9
_CHUNK = 1 << 16


class LabelsStopped(Exception):
    """The program passed its label cap or its deadline: no claim about the box."""


@dataclass
class LabelledBox:
    """The front strictly inside a box: (energy, AoI sum, trips), by energy."""

    points: list[tuple[float, float, Trips]]
    labels: int
    table_s: float
    search_s: float
    peak_layer: int
    stats: dict[str, object] = field(default_factory=dict)


def _bit_positions(masks: np.ndarray, k: int) -> np.ndarray:
    bits = (masks[:, None] >> np.arange(k)) & 1
    p = int(bits[0].sum())
    return np.nonzero(bits)[1].reshape(len(masks), p)


def _refuse_past(k: int, limit: int) -> None:
    if k > limit:
        raise ValueError(f"the box program's completion table is limited to K <= {limit}; K = {k}")


def _arc_matrices(instance: Instance) -> tuple[int, np.ndarray, np.ndarray]:
    """K and the energy and time matrices; ValueError past :data:`MAX_SENSORS` (the table's size)."""
    k = instance.num_sensors
    _refuse_past(k, MAX_SENSORS)
    return k, np.asarray(instance.energy_j, dtype=float), np.asarray(instance.time_s, dtype=float)


def _available_bytes() -> int | None:
    """The memory the system can still give (MemAvailable), None where it does not say."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _popcounts(k: int) -> np.ndarray:
    """The number of set bits of every mask below 2^k."""
    counts = np.zeros(1, dtype=np.int64)
    for _ in range(k):
        counts = np.concatenate([counts, counts + 1])
    return counts


class CompletionTables:
    """The completion bounds of one instance (module docstring), built once per instance. The
    energy table is float32, scaled down by ``SLACK`` (relative; far above float32's rounding
    over K steps) so that it stays a lower bound."""

    SLACK = 1e-5

    def __init__(self, instance: Instance, deadline: float | None = None) -> None:
        t0 = time.perf_counter()
        k, e, t = _arc_matrices(instance)
        # the table, the sets' popcounts, sums and depot bounds, and room for the labels
        need = (1 << k) * (4 * k + 40) + 2 * 10**9
        have = _available_bytes()
        if have is not None and need > have:
            raise LabelsStopped(f"the completion table needs about {need / 1e9:.1f} GB, {have / 1e9:.1f} GB free")
        self.k, self.full = k, (1 << k) - 1
        self.e, self.t = e, t
        # l -> j, directly or through the depot; float32 (half the memory), read with SLACK
        step = np.minimum(e[1:, 1:], e[1:, :1] + e[:1, 1:]).astype(np.float32)
        h = np.full((1 << k, k), np.inf, dtype=np.float32)
        h[0] = e[1:, 0]
        popcount = _popcounts(k)
        for n in range(1, k + 1):
            if deadline is not None and time.perf_counter() > deadline:
                raise LabelsStopped("time limit while building the completion table")
            masks = np.nonzero(popcount == n)[0]
            pos = _bit_positions(masks, k)
            for lo in range(0, len(masks), _CHUNK):
                m, ps = masks[lo : lo + _CHUNK], pos[lo : lo + _CHUNK]
                best = np.full((len(m), k), np.inf, dtype=np.float32)
                for c in range(n):
                    j = ps[:, c]
                    best = np.minimum(best, step[:, j].T + h[m ^ (1 << j), j][:, None])
                h[m] = best
        h *= np.float32(1 - self.SLACK)  # below the exact values despite float32 rounding
        self.h_energy = h
        # from the depot over R: the first trip leaves for some j in R
        h0 = np.full(1 << k, np.inf)
        h0[0] = 0.0
        every = np.arange(1 << k)
        for first in range(k):
            has = every[(every >> first) & 1 == 1]
            h0[has] = np.minimum(h0[has], e[0, first + 1] + h[has ^ (1 << first), first])
        self.h_depot = h0
        # shortest times back to the depot, and their sums over sets
        self.t_back = _shortest_times(t)[1:, 0]
        s = np.zeros(1 << k)
        for sensor in range(k):
            s[(every >> sensor) & 1 == 1] += self.t_back[sensor]
        self.t_back_sum = s
        self.build_s = time.perf_counter() - t0


class WeightedCompletion:
    """``G[n][rank(R), l, p]``: the least ``mu * E + A`` over every completion of a route at sensor
    ``l`` with ``p`` sensors on its current trip and the set ``R`` (``|R| = n``) still to collect, and
    ``H[R]`` the same from the depot: the scalar program over (R, l, p), exact (float32, read with a
    relative slack). With the energy table it turns a label's completions into the ideal point cut
    by one half-plane, which prunes the long-trip prefixes whose every completion ages too much.

    Past :data:`WEIGHTED_MAX_SENSORS` the table does not fit; ``drop`` (0-based sensors) then
    leaves sensors out of it, and it is read as a lower bound (:meth:`route_bound`): a completion
    with the dropped sensors cut out (each arc ``a -> d -> b`` replaced by ``a -> b``) is a
    completion over the kept ones, no dearer in time wherever the times obey the triangle
    inequality (checked), and cutting out ``d`` saves at least its insertion energy
    ``min_ab E_ad + E_db - E_ab`` (cut one at a time, each saving is such a difference) and its
    own age, at least its shortest time back."""

    SLACK = 1e-5

    def __init__(self, instance: Instance, mu: float, deadline: float | None = None, drop: Sequence[int] = ()) -> None:
        t0 = time.perf_counter()
        kf, e_all, t_all = _arc_matrices(instance)
        self.mu, self.k_full = mu, kf
        self.dropped = sorted(set(int(d) for d in drop))
        kept = [j for j in range(kf) if j not in self.dropped]
        nodes = [0, *(j + 1 for j in kept)]
        if self.dropped:
            _check_time_triangle(t_all)
        _refuse_past(len(kept), WEIGHTED_MAX_SENSORS)
        e, t = e_all[np.ix_(nodes, nodes)], t_all[np.ix_(nodes, nodes)]
        k = len(kept)
        self.k = k
        self.kept_index = np.full(kf, -1, dtype=np.int64)  # full sensor -> its index among the kept
        self.kept_index[kept] = np.arange(k)
        self._kept = np.array(kept, dtype=np.int64)
        # the full set's mask -> the kept sensors' mask, by 9-bit chunks
        self._luts = []
        for lo in range(0, max(kf, 1), 9):
            chunk = np.arange(1 << min(9, kf - lo))
            lut = np.zeros(len(chunk), dtype=np.int64)
            for b in range(min(9, kf - lo)):
                if self.kept_index[lo + b] >= 0:
                    lut |= ((chunk >> b) & 1) << self.kept_index[lo + b]
            self._luts.append(lut)
        # what each dropped sensor saves at least, cut out of any route: mu * insertion energy + age
        dist = _shortest_times(t_all)
        self._saving = np.zeros(kf)
        for d in self.dropped:
            others = [a for a in range(kf + 1) if a != d + 1]
            ins = e_all[others, d + 1][:, None] + e_all[d + 1, others][None, :] - e_all[np.ix_(others, others)]
            self._saving[d] = mu * float(ins.min()) + float(dist[d + 1, 0])
        popcount = _popcounts(k)
        by_size = [np.nonzero(popcount == n)[0] for n in range(k + 1)]
        rank = np.zeros(1 << k, dtype=np.int64)
        for masks in by_size:
            rank[masks] = np.arange(len(masks))
        self.rank, self._popcount = rank, popcount
        back_e, back_t = e[1:, 0].astype(np.float32), t[1:, 0].astype(np.float32)
        es, ts = (mu * e[1:, 1:]).astype(np.float32), t[1:, 1:].astype(np.float32)
        self._back = (mu * e_all[1:, 0], t_all[1:, 0])
        self._arc = (mu * e_all[1:, :][:, nodes[1:]], t_all[1:, :][:, nodes[1:]])  # full sensor -> kept
        out_e = mu * e[0, 1:]
        h = np.zeros(1 << k)
        table: list[np.ndarray] = []
        ps = np.arange(kf + 1, dtype=np.float32)  # p counts every sensor of the trip, kept or not
        mu32 = np.float32(mu)
        table.append(mu32 * back_e[None, :, None] + ps[None, None, :] * back_t[None, :, None])
        for n in range(1, k + 1):
            if deadline is not None and time.perf_counter() > deadline:
                raise LabelsStopped("time limit while building the weighted completion table")
            masks = by_size[n]
            pos = _bit_positions(masks, k)
            prev = table[n - 1]
            width = kf - n + 1  # p = 0 .. kf - n
            layer = np.empty((len(masks), k, width), dtype=np.float32)
            step = max(1, (1 << 22) // (k * width))
            pw = ps[:width]
            for lo in range(0, len(masks), step):
                m, bits = masks[lo : lo + step], pos[lo : lo + step]
                hm = np.full(len(m), np.inf)
                for c in range(n):
                    j = bits[:, c]
                    hm = np.minimum(hm, out_e[j] + prev[rank[m ^ (1 << j)], j, 1])
                h[m] = hm
                best = (mu32 * back_e[None, :, None] + pw[None, None, :] * back_t[None, :, None]) + hm.astype(
                    np.float32
                )[:, None, None]
                for c in range(n):
                    j = bits[:, c]
                    nxt = prev[rank[m ^ (1 << j)], j, 1 : width + 1]  # (m, width): p + 1
                    cand = es[:, j].T[:, :, None] + pw[None, None, :] * ts[:, j].T[:, :, None]
                    cand += nxt[:, None, :]
                    np.minimum(best, cand, out=best)
                layer[lo : lo + step] = best
            table.append(layer)
        self.table, self.h_depot = table, h  # H over the kept sensors' masks
        self.build_s = time.perf_counter() - t0

    def _kept_mask(self, rest: np.ndarray) -> np.ndarray:
        if not self.dropped:
            return rest
        out = np.zeros(len(rest), dtype=np.int64)
        for c, lut in enumerate(self._luts):
            out |= lut[(rest >> (9 * c)) & (len(lut) - 1)]
        return out

    def _savings(self, rest: np.ndarray) -> np.ndarray | float:
        total: np.ndarray | float = 0.0
        for d in self.dropped:
            total = total + ((rest >> d) & 1) * self._saving[d]
        return total

    def route_bound(self, rest: np.ndarray, j: int, p: np.ndarray) -> np.ndarray:
        """A lower bound on ``G(R, j, p)`` for the full sets ``rest`` (exact without ``drop``). At a
        dropped ``j`` the route's next kept sensor ``i`` (or the depot) is looked ahead to: the cut
        route flies ``j -> i`` with ``p + 1`` or more on board after ``i``, and G grows with p."""
        kept = self._kept_mask(rest)
        n = self._popcount[kept]
        ji = int(self.kept_index[j])
        if ji >= 0:
            return self._gather(n, kept, ji, p) + self._savings(rest)
        me, te = self._arc
        best = self._back[0][j] + p * self._back[1][j] + self.h_depot[kept]
        for i in range(self.k):
            has = ((kept >> i) & 1) == 1
            if not has.any():
                continue
            idx = np.nonzero(has)[0]
            sub = kept[idx] ^ (1 << i)
            val = me[j, i] + p[idx] * te[j, i] + self._gather(n[idx] - 1, sub, i, p[idx] + 1)
            best[idx] = np.minimum(best[idx], val)
        return best + self._savings(rest)

    def _gather(self, n: np.ndarray, kept: np.ndarray, ji: int, p: np.ndarray) -> np.ndarray:
        out = np.empty(len(kept))
        for size in np.unique(n):
            at = n == size
            out[at] = self.table[int(size)][self.rank[kept[at]], ji, p[at]]
        return out

    def depot_bound(self, rest: np.ndarray) -> np.ndarray:
        """A lower bound on ``H(R)`` for the full sets ``rest`` (exact without ``drop``)."""
        return self.h_depot[self._kept_mask(rest)] + self._savings(rest)


def _shortest_times(t: np.ndarray) -> np.ndarray:
    """The shortest flight times between all nodes (Floyd-Warshall over the arcs)."""
    dist = t.copy()
    for via in range(t.shape[0]):
        dist = np.minimum(dist, dist[:, via : via + 1] + dist[via : via + 1, :])
    return dist


def _check_time_triangle(t: np.ndarray) -> None:
    """Cutting a sensor out of a route must not lengthen it: T_ab <= T_ad + T_db (relative 1e-9)."""
    worst = 0.0
    for d in range(t.shape[0]):
        excess = t - (t[:, d : d + 1] + t[d : d + 1, :])
        worst = max(worst, float(excess.max()) / max(float(t.max()), 1e-12))
    if worst > 1e-9:
        raise ValueError("the flight times break the triangle inequality: no reduced weighted table")


class _Staircase:
    """The non-dominated points of a set, by energy (the local upper bounds are their corners)."""

    def __init__(self, points: Sequence[tuple[float, float]]) -> None:
        pts = sorted(points)
        es: list[float] = []
        as_: list[float] = []
        for e, a in pts:
            if not as_ or a < as_[-1]:
                es.append(e)
                as_.append(a)
        self.e, self.a = np.array(es), np.array(as_)


def box_front_by_labels(
    instance: Instance,
    box: tuple[tuple[float, float], tuple[float, float]],
    known: Sequence[tuple[float, float, Trips]],
    tables: CompletionTables | None = None,
    label_cap: int = LABEL_CAP,
    deadline: float | None = None,
    total_cap: int = TOTAL_CAP,
    weighted: WeightedCompletion | None = None,
) -> LabelledBox:
    """Every non-dominated solution strictly inside ``box`` ((E1, A1), (E2, A2)), E1 < E2, A1 > A2.

    ``known``: feasible solutions (energy, AoI sum, trips), at least the box's corners; they prune,
    and those strictly inside the box are part of the answer (the caller may know them already).
    Raises :class:`LabelsStopped` past ``label_cap`` labels in one layer (four times that many
    candidates), ``total_cap`` in all, or past ``deadline``. ``weighted``: its half-plane prunes too."""
    (e1, a1), (e2, a2) = box
    t0 = time.perf_counter()
    tables = tables or CompletionTables(instance, deadline)
    table_s = time.perf_counter() - t0
    k, full = tables.k, tables.full
    e, t = tables.e, tables.t
    tol_e = REL_TOL * max(abs(e2), 1.0)
    tol_a = REL_TOL * max(abs(a1), 1.0)
    # layer arrays: sensor labels (mask, last 0-based, p, E, A, parent) and depot labels (mask, E, A, parent)
    layers_s: list[tuple[np.ndarray, ...]] = []
    layers_d: list[tuple[np.ndarray, ...]] = []
    empty_i = np.zeros(0, dtype=np.int64)
    empty_f = np.zeros(0)
    d_mask, d_e, d_a, d_par = np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros(1), np.full(1, -1)
    s_mask, s_last, s_p, s_e, s_a = empty_i, empty_i, empty_i, empty_f, empty_f
    layers_s.append((s_mask, s_last, s_p, s_e, s_a, empty_i))
    layers_d.append((d_mask, d_e, d_a, d_par))
    total = 1
    peak = 0
    layer_log: list[tuple[int, int]] = []  # (route labels, depot labels) per layer

    # the local upper bounds of the box: corners (E of a known point, A of its left neighbour) of
    # the staircase of the known points inside it, between the box's own corners
    inner = [(ke, ka) for ke, ka, _ in known if e1 + tol_e < ke < e2 - tol_e and a2 + tol_a < ka < a1 - tol_a]
    steps = _Staircase([(e1, a1), *inner, (e2, a2)])
    nadir_e, nadir_a = steps.e[1:], steps.a[:-1]
    mu = weighted.mu if weighted is not None else 0.0
    # range maxima of mu * E + A over the corners (a sparse table: level q holds windows of 2^q)
    sparse = [mu * nadir_e + nadir_a]
    while 2 ** len(sparse) <= len(nadir_e):
        half = 2 ** (len(sparse) - 1)
        sparse.append(np.maximum(sparse[-1][:-half], sparse[-1][half:]))

    def alive(ie: np.ndarray, ia: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
        """Some completion may lie below a local upper bound (and above the half-plane w.z >= b):
        the corners right of the ideal point in E and above it in A are a run (the staircase), and
        one of them must lie above the half-plane."""
        first = np.searchsorted(nadir_e, ie + tol_e, side="right")  # corners with E > ie
        last = np.searchsorted(-nadir_a, -(ia + tol_a), side="left") - 1  # corners with A > ia
        ok = first <= last
        if b is not None and ok.any():
            i = np.nonzero(ok)[0]
            lo, hi = first[i], last[i]
            q = np.floor(np.log2(hi - lo + 1)).astype(np.int64)
            best = np.empty(len(i))
            for level in np.unique(q):
                at = q == level
                table = sparse[level]
                best[at] = np.maximum(table[lo[at]], table[hi[at] - 2**level + 1])
            ok[i] = b[i] * (1 - WeightedCompletion.SLACK) < best
        return ok

    for n in range(k):
        if deadline is not None and time.perf_counter() > deadline:
            raise LabelsStopped("time limit")
        # sources: the sensor labels of layer n, then its depot labels (last = depot, p = 0)
        src_mask = np.concatenate([s_mask, d_mask])
        src_from = np.concatenate([s_last + 1, np.zeros(len(d_mask), dtype=np.int64)])
        src_p = np.concatenate([s_p, np.zeros(len(d_mask), dtype=np.int64)])
        src_e = np.concatenate([s_e, d_e])
        src_a = np.concatenate([s_a, d_a])
        parts: list[tuple[np.ndarray, ...]] = []
        candidates = 0
        for j in range(k):
            free = np.nonzero((src_mask >> j) & 1 == 0)[0]
            if not len(free):
                continue
            fr = src_from[free]
            ne = src_e[free] + e[fr, j + 1]
            na = src_a[free] + src_p[free] * t[fr, j + 1]
            nm = src_mask[free] | (1 << j)
            npos = src_p[free] + 1
            rest = full ^ nm
            ie = ne + tables.h_energy[rest, j]
            ia = na + npos * tables.t_back[j] + tables.t_back_sum[rest]
            if weighted is None:
                ok = alive(ie, ia)
            else:
                ok = alive(ie, ia, mu * ne + na + weighted.route_bound(rest, j, npos))
            if ok.any():
                sel = free[ok]
                parts.append((nm[ok], np.full(len(sel), j), npos[ok], ne[ok], na[ok], sel))
                candidates += len(sel)
                if candidates > 4 * label_cap:
                    raise LabelsStopped(f"more than {4 * label_cap} candidate labels in layer {n + 1}")
        if parts:
            nm, nl, npos, ne, na, par = (np.concatenate([p[c] for p in parts]) for c in range(6))
            key = (nm * k + nl) * (k + 1) + npos
            keep = nondominated_indices(ne, na, group=key)
            s_mask, s_last, s_p, s_e, s_a, s_par = nm[keep], nl[keep], npos[keep], ne[keep], na[keep], par[keep]
        else:
            s_mask, s_last, s_p, s_e, s_a, s_par = empty_i, empty_i, empty_i, empty_f, empty_f, empty_i
        if len(s_mask) > label_cap:
            raise LabelsStopped(f"more than {label_cap} labels in layer {n + 1}")
        # returns to the depot
        de = s_e + e[s_last + 1, 0]
        da = s_a + s_p * t[s_last + 1, 0]
        rest = full ^ s_mask
        ok = alive(
            de + tables.h_depot[rest],
            da + tables.t_back_sum[rest],
            None if weighted is None else mu * de + da + weighted.depot_bound(rest),
        )
        idx = np.nonzero(ok)[0]
        keep = nondominated_indices(de[idx], da[idx], group=s_mask[idx])
        d_mask, d_e, d_a, d_par = s_mask[idx][keep], de[idx][keep], da[idx][keep], idx[keep]
        layers_s.append((s_mask, s_last, s_p, s_e, s_a, s_par))
        layers_d.append((d_mask, d_e, d_a, d_par))
        total += len(s_mask) + len(d_mask)
        layer_log.append((len(s_mask), len(d_mask)))
        if total > total_cap:
            raise LabelsStopped(f"more than {total_cap} labels")
        peak = max(peak, len(s_mask))

    points = [(float(d_e[i]), float(d_a[i]), _trips(layers_s, layers_d, k, int(i))) for i in range(len(d_mask))]
    points += [(ke, ka, kt) for ke, ka, kt in known if e1 + tol_e < ke < e2 - tol_e and a2 + tol_a < ka < a1 - tol_a]
    points.sort(key=lambda q: (q[0], q[1]))
    front: list[tuple[float, float, Trips]] = []
    for q in points:
        if not (e1 + tol_e < q[0] < e2 - tol_e and a2 + tol_a < q[1] < a1 - tol_a):
            continue
        if front and (front[-1][1] <= q[1] + tol_a):
            continue
        if front and q[0] <= front[-1][0] + tol_e:
            front.pop()
        front.append(q)
    return LabelledBox(front, total, table_s, time.perf_counter() - t0 - table_s, peak, {"layers": layer_log})


def _trips(layers_s: list[tuple[np.ndarray, ...]], layers_d: list[tuple[np.ndarray, ...]], k: int, index: int) -> Trips:
    """The trips of depot label ``index`` of the last layer, read back through the parents: a depot
    label returned from a sensor label of its layer; a sensor label came from a sensor label or a
    depot label (indices past the sensor labels) of the layer before."""
    trips: list[list[int]] = []
    current: list[int] = []
    n, at_depot, i = k, True, index
    while True:
        if at_depot:
            if current:
                trips.append(current[::-1])
                current = []
            if n == 0:
                break
            i, at_depot = int(layers_d[n][3][i]), False
            continue
        current.append(int(layers_s[n][1][i]) + 1)
        parent = int(layers_s[n][5][i])
        before = len(layers_s[n - 1][0])
        n -= 1
        if parent >= before:
            i, at_depot = parent - before, True
        else:
            i = parent
    return trips[::-1]
