"""Closing a box of the front by enumerated trips whose gap is certified by the box's own points.

A box between two neighbouring known front points z1 (left) and z2 (right) holds every front point
between them. Enumerating the trips for the box's corner (E2, A1) needs the reduced-cost gap
U - LB with U = w.(E2, A1): wide boxes keep ~10^5 trips (K = 20). Most of that gap is never used:
the front inside the box lies far below its corner.

The *staircase* argument. Let h_0 = z1, h_1, ..., h_n, h_{n+1} = z2 be feasible points in the box,
sorted by energy (A decreasing among the non-dominated ones). Every point of the box that no h_i
weakly dominates lies in a *local box* E < E_{i+1}, A < A_i for some i, so it has
w.z < w.(E_{i+1}, A_i) = U_i for every w >= 0, and each of its trips has reduced cost
<= g* = max_i U_i - LB. If the trips enumerated at a gap g >= g* give the front of the box over
them (the restricted front, a dynamic program over the trips), that front is the box's exact front:
a missing point would use trips of reduced cost <= g* only, so the restricted problem holds it.

:func:`close_box` therefore enumerates at a small gap g0 first, takes the restricted front as the
staircase, and is done if its g* <= g0; otherwise it enumerates once more at g* (now sufficient:
the staircase stands) and searches only the local boxes. The dynamic program
(:func:`staircase_front`) drops a partial partition unless a local box can still hold its
completion: the rest of the sensors adds at least the least leaving-arc energy and time of each
(every sensor has one leaving arc, of AoI weight >= 1), and at least their duals in w.z.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavbench.formulations.pareto_columns import RC_SLACK_RTOL, TIE_RTOL, ColumnRegion, EnumerationStopped
from uavbench.formulations.pareto_dp import nondominated_indices
from uavbench.instances.evaluation import Trips
from uavbench.instances.instance import Instance

#: partial partitions the staircase dynamic program may hold in all
STAIR_LABEL_CAP = 3_000_000
#: the first enumeration's gap: the duality gap at the box's ends plus this share of the box's height
FIRST_GAP_SHARE = 0.1
#: labels the phase-1 enumeration (trips below a pair's segment) may hold before the pair falls
#: back to the weighted position-rcf solve
PHASE1_LABEL_CAP = 1_500_000
#: two values within this (relative) are one value
SAME_RTOL = 1e-9


def least_leaving(instance: Instance) -> tuple[np.ndarray, np.ndarray]:
    """Per sensor (0-based) lower bounds whose sums over any sensor set R bound what the trips over
    R add to a solution's energy and AoI sum: energy, the least arc leaving each sensor (each has
    one leaving arc); AoI, the time back to the depot when times obey the triangle inequality
    (then a trip's AoI sum is at least the sum of its sensors' return times: the arc leaving the
    p-th visit carries weight p, and t(s_p, 0) <= the rest of the trip from s_p), else the least
    leaving time (each leaving arc has AoI weight >= 1)."""
    e = np.asarray(instance.energy_j, dtype=float)[1:].copy()
    t = np.asarray(instance.time_s, dtype=float)
    k = instance.num_sensors
    diag = (np.arange(k), np.arange(k) + 1)
    e[diag] = np.inf
    back = t[1:, 0]
    ts = t[1:, 1:]
    # t(i, 0) <= t(i, j) + t(j, 0) for all sensors i, j (the depot row aside)
    triangle = bool(np.all(back[:, None] <= ts + back[None, :] + 1e-12 * max(float(back.max(initial=0.0)), 1.0)))
    if triangle:
        return e.min(axis=1), back.copy()
    tl = t[1:].copy()
    tl[diag] = np.inf
    return e.min(axis=1), tl.min(axis=1)


class Staircase:
    """The local boxes of a sorted non-dominated point list: corner i = (E_{i+1}, A_i), its gap
    U_i - LB at weights w; ``alive`` tests whether some local box can hold a completion."""

    def __init__(self, points: list[tuple[float, float]], w: Any, bound: float) -> None:
        pts = sorted(points)
        self.points = pts
        e = np.array([p[0] for p in pts])
        a = np.array([p[1] for p in pts])
        self.ce = e[1:] * (1 - SAME_RTOL)
        self.ca = a[:-1] * (1 - SAME_RTOL)
        self.gaps = w.energy * e[1:] + w.aoi_sum * a[:-1] - bound
        n = len(self.gaps)
        # best[lo, hi]: the largest gap among local boxes lo..hi
        best = np.full((n + 1, n + 1), -np.inf)
        for lo in range(n):
            best[lo, lo:n] = np.maximum.accumulate(self.gaps[lo:])
        self.best = best
        self.neg_ca = -self.ca

    @property
    def gap(self) -> float:
        return float(self.gaps.max()) if len(self.gaps) else -np.inf

    def alive(self, e_low: np.ndarray, a_low: np.ndarray, rc: np.ndarray, slack: float) -> np.ndarray:
        lo = np.searchsorted(self.ce, e_low, side="right")  # first box with e_low < CE
        hi = np.searchsorted(self.neg_ca, -a_low, side="left")  # boxes < hi have a_low < CA
        ok = lo < hi
        out = np.zeros(len(rc), dtype=bool)
        idx = np.nonzero(ok)[0]
        out[idx] = rc[idx] <= self.best[lo[idx], hi[idx] - 1] + slack
        return out

    def holds(self, e: float, a: float) -> bool:
        """True if (e, a) lies in a local box (no staircase point weakly dominates it)."""
        return bool(self.alive(np.array([e]), np.array([a]), np.array([-np.inf]), 0.0)[0])


def staircase_front(
    region: ColumnRegion,
    stairs: Staircase,
    lows: tuple[np.ndarray, np.ndarray],
    deadline: float | None = None,
    label_cap: int | None = None,
) -> list[tuple[float, float, Trips]]:
    """Every non-dominated (E, A) point over the region's trips that lies in a local box of
    ``stairs`` (no staircase point weakly dominates it), each with its trips, by energy.

    A dynamic program over covered sets with one Pareto label set per set: the next trip holds the
    lowest sensor not yet covered, so the sets whose lowest uncovered sensor is i are complete once
    the sets of lower i are extended, and are extended together (one vectorised layer per i). A
    new partial partition is kept only if a local box can still hold its completion (module
    docstring) and its reduced cost is within the region's gap. Raises
    :class:`EnumerationStopped` past ``label_cap`` labels or the deadline."""
    label_cap = STAIR_LABEL_CAP if label_cap is None else label_cap
    cols = region.columns
    k = region.instance.num_sensors
    full = (1 << k) - 1
    slack = RC_SLACK_RTOL * max(abs(region.upper), 1.0)
    # a partial partition past the region's own gap: outside the restricted problem
    region_gap = max(region.upper - region.bound, 0.0) + slack
    c_mask = cols.masks.astype(np.int64)
    c_e, c_a, c_rc = cols.energy, cols.aoi, region.rc
    le, la = lows
    bitmat = ((c_mask[:, None] >> np.arange(k, dtype=np.int64)[None, :]) & 1).astype(float)
    c_le, c_la = bitmat @ le, bitmat @ la  # the lower-bound sums of each column's sensors
    tot_le, tot_la = float(le.sum()), float(la.sum())
    lowest = np.zeros(len(c_mask), dtype=np.int64)
    if len(c_mask):
        lowest = np.log2(c_mask & -c_mask).round().astype(np.int64)
    by_low = [np.nonzero(lowest == i)[0] for i in range(k)]
    keys = ("state", "e", "a", "rc", "ce", "ca", "pl", "pi", "col")
    z = np.zeros(1)
    m1 = np.full(1, -1, dtype=np.int64)
    pending: list[list[dict[str, np.ndarray]]] = [[] for _ in range(k + 1)]
    pending[0].append(dict(zip(keys, (np.zeros(1, dtype=np.int64), z, z, z, z, z, m1, m1, m1), strict=True)))
    done: list[dict[str, np.ndarray] | None] = [None] * (k + 1)
    labels = 0
    for i in range(k + 1):
        if deadline is not None and time.perf_counter() > deadline:
            raise EnumerationStopped("deadline")
        if not pending[i]:
            continue
        lab = {key: np.concatenate([c[key] for c in pending[i]]) for key in keys}
        pending[i] = []
        idx = nondominated_indices(lab["e"], lab["a"], group=lab["state"])
        lab = {key: v[idx] for key, v in lab.items()}
        done[i] = lab
        if i == k:
            break
        cand = by_low[i]
        n = len(lab["e"])
        if len(cand) == 0 or n == 0:
            continue
        step = max(1, 4_000_000 // len(cand))
        for lo in range(0, n, step):
            if deadline is not None and time.perf_counter() > deadline:
                raise EnumerationStopped("deadline")
            st = lab["state"][lo : lo + step]
            li, cj = np.nonzero((st[:, None] & c_mask[cand][None, :]) == 0)
            li = li + lo
            cc = cand[cj]
            ne = lab["e"][li] + c_e[cc]
            na = lab["a"][li] + c_a[cc]
            nr = lab["rc"][li] + c_rc[cc]
            nce = lab["ce"][li] + c_le[cc]
            nca = lab["ca"][li] + c_la[cc]
            pre = np.nonzero(nr <= region_gap)[0]
            ok = stairs.alive(ne[pre] + (tot_le - nce[pre]), na[pre] + (tot_la - nca[pre]), nr[pre], slack)
            sel = pre[ok]
            if len(sel) == 0:
                continue
            labels += len(sel)
            if labels > label_cap:
                raise EnumerationStopped(f"more than {label_cap} partial partitions")
            tgt = lab["state"][li[sel]] | c_mask[cc[sel]]
            free = ~tgt & full
            layer = np.where(free == 0, k, np.log2(np.where(free == 0, 1, free & -free)).round().astype(np.int64))
            chunk = {
                "state": tgt,
                "e": ne[sel],
                "a": na[sel],
                "rc": nr[sel],
                "ce": nce[sel],
                "ca": nca[sel],
                "pl": np.full(len(sel), i, dtype=np.int64),
                "pi": li[sel].astype(np.int64),
                "col": cc[sel].astype(np.int64),
            }
            order = np.argsort(layer, kind="stable")
            layer_s = layer[order]
            cuts = np.nonzero(np.diff(layer_s))[0] + 1
            for grp in np.split(order, cuts):
                pending[int(layer[grp[0]])].append({key: v[grp] for key, v in chunk.items()})
    last = done[k]
    if last is None or len(last["e"]) == 0:
        return []
    e, a = last["e"], last["a"]
    scale_e, scale_a = max(float(np.abs(e).max(initial=0.0)), 1.0), max(float(np.abs(a).max(initial=0.0)), 1.0)
    final = nondominated_indices(e, a, TIE_RTOL * scale_e, TIE_RTOL * scale_a)
    out: list[tuple[float, float, Trips]] = []
    for n_ in final:
        if not stairs.holds(float(e[n_]), float(a[n_])):
            continue
        trips: Trips = []
        layer_no, pos = k, int(n_)
        while layer_no > 0:
            cur = done[layer_no]
            assert cur is not None
            trips.append(list(cols.trips[int(cur["col"][pos])]))
            layer_no, pos = int(cur["pl"][pos]), int(cur["pi"][pos])
        out.append((float(e[n_]), float(a[n_]), trips))
    return sorted(out)


@dataclass
class BoxClosing:
    """What :func:`close_box` found and how: the points strictly inside the box (each with its
    trips, by energy) and the record of its enumerations."""

    points: list[tuple[float, float, Trips]]
    record: dict[str, Any]


def close_box(
    instance: Instance,
    z1: tuple[float, float],
    z2: tuple[float, float],
    w: Any,
    bound: Any,
    adapter: Any,
    threads: int,
    clock: Any,
    *,
    first_share: float = FIRST_GAP_SHARE,
    label_cap: int | None = None,
    dp_label_cap: int | None = None,
) -> BoxClosing:
    """The exact front strictly inside the box z1 (left), z2 (right): (E, A) ends of known front
    points, ``bound`` the q-route bound at w (value and duals). Two passes at most (module
    docstring); raises :class:`EnumerationStopped` when an enumeration or the dynamic program
    exceeds its cap (the box is then too wide for this route)."""
    lb = float(bound.value)
    level = max(w.energy * z1[0] + w.aoi_sum * z1[1], w.energy * z2[0] + w.aoi_sum * z2[1])
    corner = w.energy * z2[0] + w.aoi_sum * z1[1]
    if corner < lb - RC_SLACK_RTOL * max(abs(corner), 1.0):
        raise ValueError(f"the box's corner {corner:.12g} lies below the bound {lb:.12g}: its ends are not solutions")
    lows = least_leaving(instance)
    gap = max(level - lb, 0.0) + first_share * max(corner - level, 0.0)
    passes: list[dict[str, Any]] = []
    stairs = Staircase([z1, z2], w, lb)
    found: list[tuple[float, float, Trips]] = []
    for _ in range(2):
        left = clock.left()
        t0 = time.process_time()
        region = ColumnRegion(instance, w, lb + gap, bound, adapter, threads, clock, label_cap=label_cap)
        t1 = time.process_time()
        deadline = None if left is None else time.perf_counter() + clock.left()
        pts = staircase_front(region, stairs, lows, deadline=deadline, label_cap=dp_label_cap)
        t2 = time.process_time()
        merged = _nondominated([*found, *pts])
        found = merged
        stairs = Staircase([z1, *[(p[0], p[1]) for p in found], z2], w, lb)
        need = stairs.gap
        passes.append(
            {
                "gap": gap,
                "trips": region.arcs,
                "labels": region.columns.labels,
                "enumeration_cpu_s": round(t1 - t0, 4),
                "dp_cpu_s": round(t2 - t1, 4),
                "points": len(pts),
                "gap_needed": need,
            }
        )
        if need <= gap + RC_SLACK_RTOL * max(abs(corner), 1.0):
            return BoxClosing(found, {"route": "staircase", "passes": passes, "closed": True})
        gap = need
    # the second pass ran at a gap that the first pass's staircase certified as sufficient
    return BoxClosing(found, {"route": "staircase", "passes": passes, "closed": True})


def _nondominated(points: list[tuple[float, float, Trips]]) -> list[tuple[float, float, Trips]]:
    if not points:
        return []
    e = np.array([p[0] for p in points])
    a = np.array([p[1] for p in points])
    se, sa = max(float(np.abs(e).max()), 1.0), max(float(np.abs(a).max()), 1.0)
    idx = nondominated_indices(e, a, TIE_RTOL * se, TIE_RTOL * sa)
    return sorted((points[i] for i in idx), key=lambda p: (p[0], p[1]))
