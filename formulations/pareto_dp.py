"""The exact energy-AoI front by a bi-objective dynamic program (Pareto label sets, bound-set pruning).

The scalar dynamic program of :mod:`uavbench.formulations.dp` keeps one cost per Held-Karp state
(visited set, last sensor) and one per subset in the partition step. Here every state keeps the set
of its non-dominated (energy, AoI sum) pairs instead:

1. *Trip labels.* ``L[S, l]`` holds the non-dominated (E, A) of the paths depot -> ... -> l over
   the sensor set S, where A counts the arcs so far with their AoI weights (the arc leaving the
   p-th sensor of a trip carries p times its time, eq. (7)). What is added to a path later depends
   only on (S, l), so a label dominated within its state can never complete to a non-dominated
   solution. Closing each path at the depot gives the front of single trips over every subset.
2. *Partition.* ``F[S]`` is the front of all multi-return solutions over S: the non-dominated part
   of ``trip[T] (+) F[S - T]`` over the trips T that hold S's lowest sensor (Minkowski sums).

Without pruning these sets grow quickly, so every label is tested against an *upper bound set* U
(the supported points, from scalar dynamic programs at a few weights) and a *lower bound set* for
what the rest of the solution can add (the same scalar programs solved for every subset of sensors,
``opt_w[R] <= w . (E, A)`` of any partition of R, giving a polyhedral bound). A label whose every
completion is weakly dominated by a point of U is dropped; the points of U themselves survive the
(non-strict) test and are found again with their trips. The result is the whole front, supported
and unsupported points alike, every point with a witness.

Floating-point ties: two points closer than ``TOL`` (relative to the instance's energy and AoI
scales) in one objective and not better in the other are one point; the better is kept.

The same machinery answers one epsilon-constraint subproblem exactly (``min E s.t. A <= eps``,
then min A): :meth:`BiobjectiveDP.run` with a single upper bound box; this is what the
``epsilon`` method uses over the dynamic program.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from uavbench.formulations.base import FormulationError
from uavbench.formulations.dp import MAX_SENSORS, DPTimeLimit
from uavbench.instances.evaluation import Trips
from uavbench.instances.instance import Instance

TOL = 1e-9
#: lambdas (in the normalised objective space) of the scalar programs behind the bounds
BOUND_LAMBDAS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 1.0)
_CHUNK = 4096


class _Deadline:
    def __init__(self, time_limit_s: float | None) -> None:
        self.at = None if time_limit_s is None else time.perf_counter() + time_limit_s

    def check(self) -> None:
        if self.at is not None and time.perf_counter() > self.at:
            raise DPTimeLimit


class _Buffer:
    """A growable 1-D numpy array (amortised doubling)."""

    def __init__(self, dtype: type, capacity: int = 1024) -> None:
        self.data: np.ndarray = np.empty(capacity, dtype=dtype)
        self.size = 0

    def extend(self, values: np.ndarray) -> None:
        need = self.size + len(values)
        if need > len(self.data):
            grown = np.empty(max(need, 2 * len(self.data)), dtype=self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size : need] = values
        self.size = need

    def view(self) -> np.ndarray:
        return self.data[: self.size]


def nondominated_indices(
    e: np.ndarray, a: np.ndarray, tol_e: float = 0.0, tol_a: float = 0.0, group: np.ndarray | None = None
) -> np.ndarray:
    """Indices of the non-dominated points (within each group), sorted by group then energy.

    Exact ties keep one point; a point within ``tol_e`` in energy of one with lower AoI (or within
    ``tol_a`` in AoI of one with lower energy) is treated as dominated by it.
    """
    n = len(e)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if group is None:
        order = np.lexsort((a, e))
        a_s = a[order]
        prev = np.minimum.accumulate(a_s)
        keep = np.empty(n, dtype=bool)
        keep[0] = True
        keep[1:] = a_s[1:] < prev[:-1]
        idx = order[keep]
        same = np.ones(max(len(idx) - 1, 0), dtype=bool)
    else:
        order = np.lexsort((a, e, group))
        g_s = group[order].astype(np.int64)
        # exact running minimum of AoI within each group: AoI ranks, offset so that earlier groups
        # hold larger values than any later one
        _, rank = np.unique(a[order], return_inverse=True)
        key = rank.astype(np.int64) + (int(g_s.max()) - g_s) * (n + 1)
        prev = np.minimum.accumulate(key)
        keep = np.empty(n, dtype=bool)
        keep[0] = True
        keep[1:] = key[1:] < prev[:-1]
        idx = order[keep]
        gk = g_s[keep]
        same = gk[1:] == gk[:-1]
    if len(idx) > 1 and (tol_e > 0 or tol_a > 0):
        ek, ak = e[idx], a[idx]
        close_a = (ak[:-1] - ak[1:] <= tol_a) & same
        close_e = (ek[1:] - ek[:-1] <= tol_e) & same & ~close_a
        drop = np.zeros(len(idx), dtype=bool)
        drop[:-1] |= close_e
        drop[1:] |= close_a
        idx = idx[~drop]
    return idx


@dataclass
class FrontStats:
    labels: int = 0
    trip_points: int = 0
    partition_points: int = 0
    candidates: int = 0
    bound_time_s: float = 0.0
    label_time_s: float = 0.0
    partition_time_s: float = 0.0
    supported: int = 0
    extra: dict[str, object] = field(default_factory=dict)


def _positions(masks: np.ndarray, k: int) -> np.ndarray:
    """(n, p) sensor indices (0-based, ascending) of masks that all have p bits."""
    bits = (masks[:, None] >> np.arange(k)) & 1
    p = int(bits[0].sum())
    return np.nonzero(bits)[1].reshape(len(masks), p)


class BiobjectiveDP:
    """Exact bi-objective dynamic program over one instance (``mode`` 'multi' or 'single')."""

    def __init__(
        self,
        instance: Instance,
        mode: str = "multi",
        time_limit_s: float | None = None,
        max_sensors: int | None = None,
    ) -> None:
        k = instance.num_sensors
        limit = max_sensors if max_sensors is not None else MAX_SENSORS[mode]
        if k > limit:
            raise FormulationError(
                f"the bi-objective dynamic program in {mode} mode is limited to K <= {limit}; this instance has K = {k}"
            )
        if mode not in ("multi", "single"):
            raise ValueError(f"mode must be 'multi' or 'single', not {mode!r}")
        self.instance = instance
        self.mode = mode
        self.k = k
        self.full = (1 << k) - 1
        e, t = instance.energy_j, instance.time_s
        self.e_ss, self.t_ss = e[1:, 1:], t[1:, 1:]
        self.e_out, self.e_back, self.t_back = e[0, 1:], e[1:, 0], t[1:, 0]
        self.popcount = np.array([bin(m).count("1") for m in range(1 << k)], dtype=np.int64)
        self.stats = FrontStats()
        start = time.perf_counter()
        deadline = _Deadline(time_limit_s)
        self._scalar_bounds(deadline)
        self.stats.bound_time_s = time.perf_counter() - start

    # ----------------------------------------------------------------------------------------
    # scalar programs: bounds for every subset and the supported points of the full set

    def _scalar_tables(self, w: np.ndarray, deadline: _Deadline) -> dict[str, np.ndarray]:
        """For weights w (W, 2): best single trip and best partition of every mask, with their
        (E, A). Layer-vectorised Held-Karp, then the subset partition."""
        k, n_masks = self.k, 1 << self.k
        nw = len(w)
        we, wa = w[:, 0][:, None, None], w[:, 1][:, None, None]
        inf = np.inf
        cost = np.full((nw, n_masks, k), inf)
        ev = np.zeros((nw, n_masks, k))
        av = np.zeros((nw, n_masks, k))
        single = 1 << np.arange(k)
        cost[:, single, np.arange(k)] = w[:, 0][:, None] * self.e_out[None, :]
        ev[:, single, np.arange(k)] = self.e_out[None, :]
        masks_by_count = [np.nonzero(self.popcount == p)[0] for p in range(k + 1)]
        for p in range(2, k + 1):
            deadline.check()
            masks = masks_by_count[p]
            pos = _positions(masks, k)  # (n, p)
            m_rep = np.repeat(masks, p)
            l_rep = pos.reshape(-1)
            pred = m_rep ^ (1 << l_rep)
            arc_c = we * self.e_ss[None, :, :] + wa * (p - 1) * self.t_ss[None, :, :]  # (W, K, K)
            for lo in range(0, len(pred), _CHUNK):
                sl = slice(lo, lo + _CHUNK)
                pr, ll, mm = pred[sl], l_rep[sl], m_rep[sl]
                cand = cost[:, pr, :] + arc_c[:, :, ll].transpose(0, 2, 1)  # (W, n, K) over j
                j = np.argmin(cand, axis=2)
                best = np.take_along_axis(cand, j[:, :, None], 2)[:, :, 0]
                cost[:, mm, ll] = best
                ev[:, mm, ll] = np.take_along_axis(ev[:, pr, :], j[:, :, None], 2)[:, :, 0] + self.e_ss[j, ll[None, :]]
                av[:, mm, ll] = (
                    np.take_along_axis(av[:, pr, :], j[:, :, None], 2)[:, :, 0] + (p - 1) * self.t_ss[j, ll[None, :]]
                )
        cnt = self.popcount[:, None]
        close_c = cost + we * self.e_back[None, None, :] + wa * cnt[None] * self.t_back[None, None, :]
        close_c[:, 0, :] = inf
        last = np.argmin(close_c, axis=2)
        trip_c = np.take_along_axis(close_c, last[:, :, None], 2)[:, :, 0]
        trip_e = np.take_along_axis(ev, last[:, :, None], 2)[:, :, 0] + self.e_back[last]
        trip_a = np.take_along_axis(av, last[:, :, None], 2)[:, :, 0] + self.popcount[None, :] * self.t_back[last]
        trip_c[:, 0] = 0.0
        trip_e[:, 0] = 0.0
        trip_a[:, 0] = 0.0
        out = {"trip_c": trip_c, "trip_e": trip_e, "trip_a": trip_a}
        if self.mode == "single":
            return out
        opt_c = np.full((nw, n_masks), inf)
        opt_e = np.zeros((nw, n_masks))
        opt_a = np.zeros((nw, n_masks))
        opt_c[:, 0] = 0.0
        for p in range(1, k + 1):
            deadline.check()
            masks = masks_by_count[p]
            pos = _positions(masks, k)
            low = 1 << pos[:, 0]
            rest_pos = pos[:, 1:]
            table = ((np.arange(1 << (p - 1))[:, None] >> np.arange(p - 1)) & 1).astype(np.int64)
            step = max(1, (1 << 20) // max(1, (1 << (p - 1)) * nw))
            for lo in range(0, len(masks), step):
                sl = slice(lo, lo + step)
                subs = table @ (1 << rest_pos[sl]).T if p > 1 else np.zeros((1, len(masks[sl])), dtype=np.int64)
                trips = subs | low[sl][None, :]  # (2^(p-1), n)
                others = masks[sl][None, :] ^ trips
                total = trip_c[:, trips] + opt_c[:, others]  # (W, subs, n)
                i = np.argmin(total, axis=1)  # (W, n)
                t_sel = np.take_along_axis(trips[None, :, :].repeat(nw, 0), i[:, None, :], 1)[:, 0, :]
                o_sel = masks[sl][None, :] ^ t_sel
                rows = np.arange(nw)[:, None]
                opt_c[:, masks[sl]] = np.take_along_axis(total, i[:, None, :], 1)[:, 0, :]
                opt_e[:, masks[sl]] = trip_e[rows, t_sel] + opt_e[rows, o_sel]
                opt_a[:, masks[sl]] = trip_a[rows, t_sel] + opt_a[rows, o_sel]
        out.update(opt_c=opt_c, opt_e=opt_e, opt_a=opt_a)
        return out

    def _scalar_bounds(self, deadline: _Deadline) -> None:
        key = "opt" if self.mode == "multi" else "trip"
        raw = self._scalar_tables(np.array([[1.0, 0.0], [0.0, 1.0]]), deadline)
        full = self.full
        e_min, a_at_e = raw[f"{key}_e"][0, full], raw[f"{key}_a"][0, full]
        a_min, e_at_a = raw[f"{key}_a"][1, full], raw[f"{key}_e"][1, full]
        d_e = max(e_at_a - e_min, 1e-12 * max(1.0, e_min))
        d_a = max(a_at_e - a_min, 1e-12 * max(1.0, a_min))
        lam = np.array(BOUND_LAMBDAS)
        w = np.column_stack([(1.0 - lam) / d_e, lam / d_a])
        # a few weights at a time: the Held-Karp tables are (weights x 2^K x K)
        parts = [self._scalar_tables(w[i : i + 4], deadline) for i in range(0, len(w), 4)]
        tables = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
        self.weights = w
        self.scale_e = max(e_at_a, 1.0)
        self.scale_a = max(a_at_e, 1.0)
        self.tol_e = TOL * self.scale_e
        self.tol_a = TOL * self.scale_a
        self.tol_w = TOL * (w[:, 0] * self.scale_e + w[:, 1] * self.scale_a)
        # lower bound of what a partition of R adds, per weight: opt_w[R] (multi) or 0 (single)
        self.rest_bound: np.ndarray | None = tables["opt_c"] if self.mode == "multi" else None
        pts_e = tables[f"{key}_e"][:, full]
        pts_a = tables[f"{key}_a"][:, full]
        idx = nondominated_indices(pts_e, pts_a, self.tol_e, self.tol_a)
        self.supported = np.column_stack([pts_e[idx], pts_a[idx]])
        self.stats.supported = len(idx)

    def _rest_bound(self) -> np.ndarray:
        assert self.rest_bound is not None, "rest bounds exist in the multi-return mode only"
        return self.rest_bound

    def lubs_from_points(self, points: np.ndarray) -> np.ndarray:
        """Local upper bounds of a non-dominated point set sorted by energy (with the two
        outer ones pushed far out)."""
        big_e, big_a = 1e3 * self.scale_e, 1e3 * self.scale_a
        pe, pa = points[:, 0], points[:, 1]
        inner = np.column_stack([pe[1:], pa[:-1]])
        return np.vstack([[pe[0], big_a], inner, [big_e, pa[-1]]])

    # ----------------------------------------------------------------------------------------
    # the label passes

    def _survive(self, b: np.ndarray, lub_w: np.ndarray) -> np.ndarray:
        """b (n, W): lower bounds w . z >= b of the completions; keep a label when some local
        upper bound l satisfies w . l >= b for every weight (it lies in the completion region)."""
        out = np.empty(len(b), dtype=bool)
        for lo in range(0, len(b), _CHUNK):
            chunk = b[lo : lo + _CHUNK] - self.tol_w[None, :]
            out[lo : lo + _CHUNK] = (chunk[:, None, :] <= lub_w[None, :, :]).all(axis=2).any(axis=1)
        return out

    def run(
        self, lubs: np.ndarray | None = None, time_limit_s: float | None = None
    ) -> list[tuple[float, float, Trips]]:
        """Every non-dominated (energy, AoI sum) point z with z <= l for some local upper bound l
        of ``lubs`` (default: those of the supported points, i.e. the whole front), each with its
        trips, sorted by energy."""
        deadline = _Deadline(time_limit_s)
        if lubs is None:
            lubs = self.lubs_from_points(self.supported)
        lub_w = np.asarray(lubs) @ self.weights.T  # (m, W)
        t0 = time.perf_counter()
        self._labels(lub_w, deadline)
        t1 = time.perf_counter()
        self.stats.label_time_s = t1 - t0
        final = self._partition(lub_w, deadline) if self.mode == "multi" else None
        self.stats.partition_time_s = time.perf_counter() - t1
        return self._collect(final)

    def _labels(self, lub_w: np.ndarray, deadline: _Deadline) -> None:
        k, full = self.k, self.full
        we, wa = self.weights[:, 0], self.weights[:, 1]
        n_masks = 1 << k
        self.blk_e: list[np.ndarray | None] = [None] * n_masks
        self.blk_a: list[np.ndarray | None] = [None] * n_masks
        self.blk_last: list[np.ndarray | None] = [None] * n_masks
        self.blk_parent: list[np.ndarray | None] = [None] * n_masks
        trip_e, trip_a, trip_mask, trip_label = _Buffer(float), _Buffer(float), _Buffer(np.int64), _Buffer(np.int64)
        self.trip_off = np.zeros(n_masks + 1, dtype=np.int64)
        e_ss_inf = self.e_ss + np.diag(np.full(k, np.inf))
        t_ss_inf = self.t_ss + np.diag(np.full(k, np.inf))
        bits = 1 << np.arange(k)
        empty_f = np.zeros(0)
        empty_i = np.zeros(0, dtype=np.int64)
        labels = 0
        for mask in range(1, n_masks):
            if mask & 0xFF == 0:
                deadline.check()
            m = int(self.popcount[mask])
            members = np.nonzero(mask & bits)[0]
            rest = full ^ mask
            outside = np.nonzero(rest & bits)[0]
            if m == 1:
                last = int(members[0])
                ce, ca = np.array([self.e_out[last]]), np.zeros(1)
                cl, cp = np.array([last], dtype=np.int64), np.zeros(1, dtype=np.int64)
            else:
                parts_e, parts_a, parts_l, parts_p = [], [], [], []
                for member in members:
                    last = int(member)
                    pred = mask ^ (1 << last)
                    pe = self.blk_e[pred]
                    if pe is None or len(pe) == 0:
                        continue
                    pj = self.blk_last[pred]
                    parts_e.append(pe + self.e_ss[pj, last])
                    parts_a.append(self.blk_a[pred] + (m - 1) * self.t_ss[pj, last])
                    parts_l.append(np.full(len(pe), last, dtype=np.int64))
                    parts_p.append(np.arange(len(pe), dtype=np.int64))
                if not parts_e:
                    self._store_block(mask, empty_f, empty_f, empty_i, empty_i)
                    self.trip_off[mask + 1] = trip_e.size
                    continue
                ce = np.concatenate(parts_e)
                ca = np.concatenate(parts_a)
                cl = np.concatenate(parts_l)
                cp = np.concatenate(parts_p)
                keep = nondominated_indices(ce, ca, self.tol_e, self.tol_a, group=cl)
                ce, ca, cl, cp = ce[keep], ca[keep], cl[keep], cp[keep]
            # bound on what completing the path (and the other sensors) adds, per weight
            if self.mode == "multi":
                if len(outside):
                    d_e = np.minimum(self.e_back[cl], (self.e_ss[cl][:, outside] - self.e_out[outside][None, :]).min(1))
                    tau = np.minimum(self.t_back[cl], self.t_ss[cl][:, outside].min(1))
                else:
                    d_e, tau = self.e_back[cl], self.t_back[cl]
                add = we[None, :] * d_e[:, None] + wa[None, :] * (m * tau)[:, None]
                add += self._rest_bound()[:, rest][None, :]
            else:
                cols_e = np.column_stack([e_ss_inf[:, outside], self.e_back]) if len(outside) else self.e_back[:, None]
                cols_t = np.column_stack([t_ss_inf[:, outside], self.t_back]) if len(outside) else self.t_back[:, None]
                min_e, min_t = cols_e.min(1), cols_t.min(1)
                sum_e, sum_t = min_e[outside].sum(), min_t[outside].sum()
                fut_e = min_e[cl] + sum_e
                fut_t = min_t[cl] + sum_t
                add = we[None, :] * fut_e[:, None] + wa[None, :] * (m * fut_t + sum_t)[:, None]
            b = ce[:, None] * we[None, :] + ca[:, None] * wa[None, :] + add
            ok = self._survive(b, lub_w)
            ce, ca, cl, cp = ce[ok], ca[ok], cl[ok], cp[ok]
            self._store_block(mask, ce, ca, cl, cp)
            labels += len(ce)
            # close the paths at the depot: the single-trip front over this mask
            if len(ce) and (self.mode == "multi" or mask == full):
                te = ce + self.e_back[cl]
                ta = ca + m * self.t_back[cl]
                keep = nondominated_indices(te, ta, self.tol_e, self.tol_a)
                te, ta, lab = te[keep], ta[keep], keep
                if self.mode == "multi":
                    bt = te[:, None] * we[None, :] + ta[:, None] * wa[None, :] + self._rest_bound()[:, rest][None, :]
                    ok = self._survive(bt, lub_w)
                    te, ta, lab = te[ok], ta[ok], lab[ok]
                trip_e.extend(te)
                trip_a.extend(ta)
                trip_mask.extend(np.full(len(te), mask, dtype=np.int64))
                trip_label.extend(lab.astype(np.int64))
            self.trip_off[mask + 1] = trip_e.size
        self.trip_e, self.trip_a = trip_e.view().copy(), trip_a.view().copy()
        self.trip_mask, self.trip_label = trip_mask.view().copy(), trip_label.view().copy()
        self.stats.labels = labels
        self.stats.trip_points = len(self.trip_e)

    def _store_block(self, mask: int, e: np.ndarray, a: np.ndarray, last: np.ndarray, parent: np.ndarray) -> None:
        self.blk_e[mask] = e
        self.blk_a[mask] = a
        self.blk_last[mask] = last
        self.blk_parent[mask] = parent

    def _partition(self, lub_w: np.ndarray, deadline: _Deadline) -> np.ndarray:
        k, full = self.k, self.full
        we, wa = self.weights[:, 0], self.weights[:, 1]
        n_masks = 1 << k
        f_e, f_a = _Buffer(float), _Buffer(float)
        f_trip, f_rest = _Buffer(np.int64), _Buffer(np.int64)
        f_e.extend(np.zeros(1))  # F[0]: the empty partition, index 0
        f_a.extend(np.zeros(1))
        f_trip.extend(np.array([-1]))
        f_rest.extend(np.array([-1]))
        f_off = np.zeros(n_masks, dtype=np.int64)
        f_len = np.zeros(n_masks, dtype=np.int64)
        f_len[0] = 1
        t_off, t_len = self.trip_off[:-1], np.diff(self.trip_off)
        tables = [((np.arange(1 << r)[:, None] >> np.arange(r)) & 1).astype(np.int64) for r in range(k)]
        candidates = 0
        for mask in range(1, n_masks):
            if mask & 0x3F == 0:
                deadline.check()
            low = mask & -mask
            rest = mask ^ low
            pos = np.nonzero((rest >> np.arange(k)) & 1)[0]
            subs = tables[len(pos)] @ (1 << pos) if len(pos) else np.zeros(1, dtype=np.int64)
            trips = low | subs
            others = mask ^ trips
            la, lb = t_len[trips], f_len[others]
            n = la * lb
            sel = n > 0
            f_off[mask] = f_e.size
            if not sel.any():
                continue
            trips, others, la, lb, n = trips[sel], others[sel], la[sel], lb[sel], n[sel]
            total = int(n.sum())
            candidates += total
            grp = np.repeat(np.arange(len(n)), n)
            start = np.cumsum(n) - n
            kk = np.arange(total) - start[grp]
            lbg = lb[grp]
            ia = t_off[trips][grp] + kk // lbg
            ib = f_off[others][grp] + kk % lbg
            fe_all, fa_all = f_e.view(), f_a.view()
            ce = self.trip_e[ia] + fe_all[ib]
            ca = self.trip_a[ia] + fa_all[ib]
            keep = nondominated_indices(ce, ca, self.tol_e, self.tol_a)
            ce, ca, ia, ib = ce[keep], ca[keep], ia[keep], ib[keep]
            if mask != full:
                rest_all = full ^ mask
                b = ce[:, None] * we[None, :] + ca[:, None] * wa[None, :] + self._rest_bound()[:, rest_all][None, :]
                ok = self._survive(b, lub_w)
                ce, ca, ia, ib = ce[ok], ca[ok], ia[ok], ib[ok]
            f_off[mask] = f_e.size
            f_len[mask] = len(ce)
            f_e.extend(ce)
            f_a.extend(ca)
            f_trip.extend(ia)
            f_rest.extend(ib)
        self.f_e, self.f_a = f_e.view(), f_a.view()
        self.f_trip, self.f_rest = f_trip.view(), f_rest.view()
        self.stats.partition_points = f_e.size - 1
        self.stats.candidates = candidates
        return np.arange(f_off[full], f_off[full] + f_len[full])

    # ----------------------------------------------------------------------------------------
    # witnesses

    def _trip_order(self, trip_index: int) -> list[int]:
        mask = int(self.trip_mask[trip_index])
        idx = int(self.trip_label[trip_index])
        seq: list[int] = []
        while mask:
            last = int(self.blk_last[mask][idx])  # type: ignore[index]
            seq.append(last + 1)
            idx = int(self.blk_parent[mask][idx])  # type: ignore[index]
            mask ^= 1 << last
        return seq[::-1]

    def _collect(self, final: np.ndarray | None) -> list[tuple[float, float, Trips]]:
        out: list[tuple[float, float, Trips]] = []
        if self.mode == "single":
            lo, hi = self.trip_off[self.full], self.trip_off[self.full + 1]
            for i in range(lo, hi):
                out.append((float(self.trip_e[i]), float(self.trip_a[i]), [self._trip_order(i)]))
        else:
            assert final is not None
            for f in final:
                trips: Trips = []
                node = int(f)
                while node > 0:
                    trips.append(self._trip_order(int(self.f_trip[node])))
                    node = int(self.f_rest[node])
                out.append((float(self.f_e[f]), float(self.f_a[f]), trips))
        out.sort(key=lambda p: (p[0], p[1]))
        return out
