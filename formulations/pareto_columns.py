"""Every trip a box of the front can use, and the set-partition model over them (two-phase method).

For weights w the q-route bound (:mod:`uavbench.formulations.walk_bound`) gives duals u with
sum(u) = LB under which every q-route, hence every trip, has reduced cost c_w(t) - sum_{i in t} u_i
>= 0; a solution costs LB plus the reduced costs of its trips. A solution with w.z <= U (every
solution in the box z1, z2 has w.z <= U = w.(E2, A1)) therefore flies only trips of reduced cost
<= U - LB. :func:`enumerate_trips` lists them all by a label-setting enumeration of elementary
paths from the depot: a label (visited set S, last sensor l, energy E and AoI sum A so far) is kept
when its reduced cost plus the least reduced cost of a 2-cycle-free completion from l (the backward
q-route labels) is within the gap, and when no label of the same (S, l) has both E and A no
larger (what a completion adds depends only on |S|, l and the continuation). Closed trips are kept
per visited set when non-dominated in (E, A): a solution using a dominated one is dominated.

Inside the box the problem is then a set partition with two linear objectives (:class:`ColumnRegion`),
whose LP relaxation is far tighter than that of the position model: each box MILP (the w-minimal
point strictly inside a box, or the proof that it is empty) takes milliseconds where the reduced
position MILP took seconds. A sub-box of the box uses the same columns (its solutions are the
box's), with the extra reduced-cost fixing of its own smaller U.

When the enumeration would exceed its label cap the box is too wide for it: the caller splits the
box another way first (the weighted solve of phase 1) and tries again on the parts.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import Cut, LinearModel
from uavbench.formulations.pareto_dp import nondominated_indices
from uavbench.formulations.pareto_errors import ExactSolveError, ExactTimeLimit
from uavbench.formulations.solvers.base import SolverResult, Status
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

#: labels (partial paths) the enumeration may hold in all, before it gives up on a box
LABEL_CAP = 1_500_000
#: labels extended at once (memory: this times K candidates)
_CHUNK = 20_000
#: extra reduced-cost slack (relative to the bound's scale) against float noise
RC_SLACK_RTOL = 1e-7


class EnumerationStopped(Exception):
    """The label cap or the deadline was reached: the box is too wide to enumerate in time."""


@dataclass
class TripColumns:
    """The trips of reduced cost <= gap, non-dominated per visited set."""

    masks: np.ndarray  # visited set, bit i - 1 for sensor i
    energy: np.ndarray
    aoi: np.ndarray  # AoI sum of the trip (eq. 7 weights)
    trips: list[tuple[int, ...]]  # sensor ids, 1-based, in flying order
    labels: int
    time_s: float


def enumerate_trips(
    instance: Instance,
    weights: Weights,
    duals: np.ndarray,
    gap: float,
    *,
    label_cap: int | None = None,
    deadline: float | None = None,
    mu: float = 0.0,
    cuts: Sequence[tuple[int, float]] = (),
) -> TripColumns:
    """Every elementary trip whose reduced cost under ``duals`` is <= gap, the non-dominated
    (E, A) ones per visited set (module docstring). Raises :class:`EnumerationStopped` past
    ``label_cap`` labels or the deadline.

    ``mu`` (a dual per trip) and ``cuts`` (subset-row cuts: (bitmask, bit i - 1 for sensor i;
    penalty -sigma >= 0)) extend the reduced cost to that of branch-price-and-cut's master:
    c(t) - u(t) - mu + sum_r penalty_r floor(|t & S_r| / 2) (:func:`trip_reduced_costs`). The
    penalties depend on the visited set only, so the dominance per (set, last) stands, and the
    completion bounds (no penalties) stay lower bounds."""
    from uavbench.formulations.walk_bound import QRoutePricer

    start = time.perf_counter()
    label_cap = LABEL_CAP if label_cap is None else label_cap
    k = instance.num_sensors
    e = np.asarray(instance.energy_j, dtype=float)
    t = np.asarray(instance.time_s, dtype=float)
    we, wa = float(weights.energy), float(weights.aoi_sum)
    u = np.asarray(duals, dtype=float)
    # the trip's dual mu is paid once, at the end: the paths' own reduced costs must stay within
    # gap + mu (mu <= 0 tightens)
    limit = gap + RC_SLACK_RTOL * max(abs(gap), abs(float(u.sum())), 1.0) + float(mu)
    cut_masks = np.array([int(m) for m, _p in cuts], dtype=np.int64)
    cut_pen = np.array([float(p) for _m, p in cuts], dtype=float)
    if np.any(cut_pen < 0):
        raise ValueError("subset-row penalties must be >= 0 (cut duals <= 0)")
    bits0 = np.int64(1) << np.arange(k, dtype=np.int64)
    # pen_by[r, j]: cut r's penalty if it holds sensor j (0-based)
    pen_by = ((cut_masks[:, None] & bits0[None, :]) != 0) * cut_pen[:, None]
    pricer = QRoutePricer(instance, weights)
    longest, *_ = pricer.arc_reduced_costs(u, limit)
    # least reduced cost of finishing from sensor l as the p-th visit, l's own dual left out
    back = pricer._backward(u, longest)
    comp = [b[0] + u for b in back]
    e_ss, t_ss = e[1:, 1:], t[1:, 1:]
    e_back, t_back = e[1:, 0], t[1:, 0]
    bits = np.int64(1) << np.arange(k, dtype=np.int64)

    # layer 1
    j = np.arange(k)
    r = we * e[0, 1:] - u
    ok = r + comp[0] <= limit
    layer = {
        "mask": bits[ok],
        "last": j[ok],
        "E": e[0, 1:][ok],
        "A": np.zeros(int(ok.sum())),
        "r": r[ok],
        "parent": np.full(int(ok.sum()), -1, dtype=np.int64),
    }
    layers = [layer]
    labels = len(layer["mask"])
    out_mask, out_e, out_a, out_ref = [], [], [], []
    m = 1
    while True:
        if deadline is not None and time.perf_counter() > deadline:
            raise EnumerationStopped("deadline")
        lab = layers[-1]
        n = len(lab["mask"])
        if n == 0:
            break
        # close every path at the depot
        te = lab["E"] + e_back[lab["last"]]
        ta = lab["A"] + m * t_back[lab["last"]]
        rc = lab["r"] + we * e_back[lab["last"]] + wa * m * t_back[lab["last"]]
        keep = np.nonzero(rc <= limit)[0]
        out_mask.append(lab["mask"][keep])
        out_e.append(te[keep])
        out_a.append(ta[keep])
        out_ref.append(np.column_stack([np.full(len(keep), m - 1), keep]))
        if m >= longest or m >= k:
            break
        # extend by one sensor (the (m + 1)-th visit)
        parts: list[dict[str, np.ndarray]] = []
        arc_c = we * e_ss + wa * m * t_ss  # [l, j]
        for lo in range(0, n, _CHUNK):
            sl = slice(lo, lo + _CHUNK)
            mk, la = lab["mask"][sl], lab["last"][sl]
            nr = lab["r"][sl, None] + arc_c[la] - u[None, :]
            if len(cut_masks):
                # visiting j pays cut r's penalty when the path already holds an odd number of r's sensors
                odd = (np.bitwise_count(mk[:, None] & cut_masks[None, :]) & 1).astype(float)
                nr = nr + odd @ pen_by
            free = (mk[:, None] & bits[None, :]) == 0
            ok = free & (nr + comp[m][None, :] <= limit)
            ii, jj = np.nonzero(ok)
            parts.append(
                {
                    "mask": mk[ii] | bits[jj],
                    "last": jj,
                    "E": lab["E"][sl][ii] + e_ss[la[ii], jj],
                    "A": lab["A"][sl][ii] + m * t_ss[la[ii], jj],
                    "r": nr[ii, jj],
                    "parent": ii + lo,
                }
            )
        new = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        if len(new["mask"]):
            idx = nondominated_indices(new["E"], new["A"], group=new["mask"] * k + new["last"])
            new = {key: v[idx] for key, v in new.items()}
        labels += len(new["mask"])
        if labels > label_cap:
            raise EnumerationStopped(f"more than {label_cap} labels")
        layers.append(new)
        m += 1
    masks = np.concatenate(out_mask)
    en = np.concatenate(out_e)
    ao = np.concatenate(out_a)
    ref = np.concatenate(out_ref) if out_ref else np.zeros((0, 2), dtype=np.int64)
    idx = nondominated_indices(en, ao, group=masks) if len(masks) else np.zeros(0, dtype=np.int64)
    trips = []
    for i in idx:
        layer_no, pos = int(ref[i, 0]), int(ref[i, 1])
        seq: list[int] = []
        while layer_no >= 0:
            lab = layers[layer_no]
            seq.append(int(lab["last"][pos]) + 1)
            pos = int(lab["parent"][pos])
            layer_no -= 1
        trips.append(tuple(reversed(seq)))
    return TripColumns(masks[idx], en[idx], ao[idx], trips, labels, time.perf_counter() - start)


def trip_reduced_costs(
    cols: TripColumns,
    weights: Weights,
    u: np.ndarray,
    k: int,
    mu: float = 0.0,
    cuts: Sequence[tuple[int, float]] = (),
) -> np.ndarray:
    """Reduced cost of each column: w.(E, A) - sum of its duals - mu + its subset-row penalties
    (``cuts`` as :func:`enumerate_trips`)."""
    member = ((cols.masks[:, None] >> np.arange(k, dtype=np.int64)[None, :]) & 1).astype(float)
    rc = weights.energy * cols.energy + weights.aoi_sum * cols.aoi - member @ u - float(mu)
    masks = cols.masks.astype(np.int64)
    for mask, pen in cuts:
        rc = rc + float(pen) * (np.bitwise_count(masks & np.int64(mask)) // 2)
    return rc


def partition_model(columns: TripColumns, k: int) -> LinearModel:
    """The set partition of the sensors over the columns (objective set later)."""
    rows = (
        np.concatenate([np.asarray(tr, dtype=np.int64) - 1 for tr in columns.trips])
        if columns.trips
        else (np.zeros(0, dtype=np.int64))
    )
    cols = np.repeat(np.arange(len(columns.trips)), [len(tr) for tr in columns.trips])
    n = len(columns.trips)
    matrix = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(k, n))
    return LinearModel(
        name="front-box-partition",
        var_names=[f"t{c}" for c in range(n)],
        lb=np.zeros(n),
        ub=np.ones(n),
        is_integer=np.ones(n, dtype=bool),
        implied_integer=np.zeros(n, dtype=bool),
        objective=np.zeros(n),
        objective_constant=0.0,
        matrix=matrix,
        row_lower=np.ones(k),
        row_upper=np.ones(k),
        row_names=[f"cover_{j}" for j in range(1, k + 1)],
        metadata={"formulation": "front-box-partition", "num_sensors": k},
    )


def objective_cap(coefs: np.ndarray, which: str, upper: float) -> Cut:
    """The row ``coefs @ x <= upper`` that caps one objective (``which``: energy or aoi) of a region."""
    nz = np.nonzero(coefs)[0]
    return Cut(tuple(int(i) for i in nz), tuple(float(v) for v in coefs[nz]), upper=upper, kind=f"{which}_cap")


def region_answer(res: SolverResult, solver: str, what: str) -> np.ndarray | None:
    """A region MILP's point, None if it is infeasible (the box is empty); a time limit or any other
    ending stops the front method (:class:`ExactTimeLimit`, :class:`ExactSolveError`)."""
    if res.status == Status.TIME_LIMIT:
        raise ExactTimeLimit
    if res.status == Status.INFEASIBLE:
        return None
    if res.status != Status.OPTIMAL or res.x is None:
        raise ExactSolveError(f"{solver} ended '{res.status.value}' on {what}: {res.message}")
    return np.asarray(res.x)


class ColumnRegion:
    """Every solution with w.z <= upper, as a set partition over the enumerated trips.

    The same interface as :class:`uavbench.formulations.pareto_exact.Region`: ``minimise`` solves
    it exactly under caps on energy, AoI sum and w.z (a cap on w.z also drops the trips whose
    reduced cost exceeds it less the bound)."""

    def __init__(
        self,
        instance: Instance,
        weights: Weights,
        upper: float,
        bound: Any,
        adapter: Any,
        threads: int,
        clock: Any,
        label_cap: int | None = None,
        within: TripColumns | None = None,
    ) -> None:
        self.instance, self.weights, self.upper = instance, weights, upper
        self.adapter, self.threads, self.clock = adapter, threads, clock
        self.bound = float(bound.value)
        self.bound_converged = bound.converged
        self.u = np.asarray(bound.duals, dtype=float)
        #: branch-price-and-cut duals (:mod:`uavbench.formulations.pareto_bpc_bound`): a dual per
        #: trip and subset-row penalties; the q-route bound has neither
        self.mu = float(getattr(bound, "mu", 0.0))
        self.cuts = list(getattr(bound, "cuts", ()))
        gap = max(upper - self.bound, 0.0)
        k = instance.num_sensors
        if within is None:
            left = clock.left()
            cols = enumerate_trips(
                instance,
                weights,
                self.u,
                gap,
                label_cap=label_cap,
                deadline=None if left is None else time.perf_counter() + left,
                mu=self.mu,
                cuts=self.cuts,
            )
        else:  # a sub-box: the columns of its parent box with reduced cost <= gap at these weights
            rc = trip_reduced_costs(within, weights, self.u, k, self.mu, self.cuts)
            keep = np.nonzero(rc <= gap + RC_SLACK_RTOL * max(abs(upper), 1.0))[0]
            cols = TripColumns(
                within.masks[keep],
                within.energy[keep],
                within.aoi[keep],
                [within.trips[i] for i in keep],
                within.labels,
                0.0,
            )
        self.columns = cols
        self.model = partition_model(cols, k)
        self.coefs = {"energy": cols.energy, "aoi": cols.aoi}
        self.coefs["weighted"] = weights.energy * cols.energy + weights.aoi_sum * cols.aoi
        self.rc = trip_reduced_costs(cols, weights, self.u, k, self.mu, self.cuts)
        self.index = {tr: c for c, tr in enumerate(cols.trips)}
        self.solves = 0
        self.milp_s = 0.0

    def sub(self, weights: Weights, upper: float, bound: Any) -> ColumnRegion:
        """The region of a box inside this one (w.z <= upper there), over this region's columns."""
        return ColumnRegion(
            self.instance, weights, upper, bound, self.adapter, self.threads, self.clock, within=self.columns
        )

    @property
    def arcs(self) -> int:
        return len(self.columns.trips)

    def vector(self, trips: Trips) -> np.ndarray | None:
        x = np.zeros(self.arcs)
        for trip in trips:
            c = self.index.get(tuple(trip))
            if c is None:
                return None
            x[c] = 1.0
        return x

    def _cap(self, which: str, upper: float) -> Cut:
        return objective_cap(self.coefs[which], which, upper)

    def minimise(self, objective: str, caps: dict[str, float], starts: Sequence[Trips] = ()) -> Trips | None:
        """Exact minimum of 'energy', 'aoi' or 'weighted' under caps {kind: upper}; None if infeasible."""
        from uavbench.formulations.solvers import Capability
        from uavbench.formulations.solvers.base import SolveOptions

        if self.arcs == 0:
            return None
        ub = np.ones(self.arcs)
        if "weighted" in caps:
            slack = RC_SLACK_RTOL * max(abs(self.upper), 1.0)
            ub = np.where(self.rc > caps["weighted"] - self.bound + slack, 0.0, 1.0)
        model = LinearModel(**{**self.model.__dict__, "ub": ub})
        model = model.with_rows([self._cap(kk, v) for kk, v in caps.items()]).with_objective(self.coefs[objective])
        start = None
        if Capability.MIP_START in self.adapter.capabilities:
            for trips in starts:
                x0 = self.vector(trips)
                if (
                    x0 is not None
                    and all(float(self.coefs[kk] @ x0) <= v for kk, v in caps.items())
                    and (ub @ x0 >= x0.sum())
                ):
                    start = x0
                    break
        res = self.adapter.solve(
            model, SolveOptions(time_limit_s=self.clock.left(), threads=self.threads, mip_start=start)
        )
        self.solves += 1
        self.milp_s += res.solve_time_s
        x = region_answer(res, self.adapter.name, "a box partition MILP")
        if x is None:
            return None
        return [list(self.columns.trips[c]) for c in np.nonzero(x > 0.5)[0]]

    def record(self) -> dict[str, Any]:
        return {
            "subproblem": "set partition over enumerated trips",
            "weights": [self.weights.energy, self.weights.aoi_sum],
            "lower_bound": self.bound,
            "bound_converged": self.bound_converged,
            "upper": self.upper,
            "trips": self.arcs,
            "labels": self.columns.labels,
            "enumeration_s": round(self.columns.time_s, 4),
            "milp_solves": self.solves,
            "milp_s": round(self.milp_s, 4),
        }


#: two values closer than this (relative to the largest) are one value (as the bi-objective DP's TOL)
TIE_RTOL = 1e-9
#: partial partitions the box dynamic program may hold in all, before the box falls back to MILPs
DP_LABEL_CAP = 1_500_000


def box_front(
    region: ColumnRegion, e_cap: float, a_cap: float, deadline: float | None = None, label_cap: int | None = None
) -> list[tuple[float, float, Trips]]:
    """Every non-dominated (E, A) point with E < e_cap and A < a_cap among the partitions of the
    sensors into the region's trips with w.z <= region.upper, each with its trips, by energy.

    A dynamic program over covered sets (increasing as integers: the next trip holds the lowest
    sensor not yet covered, so it only enlarges the set), one Pareto label set per covered set. A
    partial partition is dropped when its reduced cost (the rest adds >= 0) exceeds U - LB, or its
    energy or AoI sum already reaches a cap (the rest adds >= 0 to both), or another partition
    of the same set has both objectives no larger (the rest is the same). Raises
    :class:`EnumerationStopped` past ``label_cap`` labels or the deadline."""
    label_cap = DP_LABEL_CAP if label_cap is None else label_cap
    cols = region.columns
    k = region.instance.num_sensors
    full = (1 << k) - 1
    gap = max(region.upper - region.bound, 0.0) + RC_SLACK_RTOL * max(abs(region.upper), 1.0)
    c_mask = cols.masks.astype(np.int64)
    c_e, c_a, c_rc = cols.energy, cols.aoi, region.rc
    lowest = np.zeros(len(c_mask), dtype=np.int64)
    if len(c_mask):
        lowest = np.log2(c_mask & -c_mask).round().astype(np.int64)
    by_low = [np.nonzero(lowest == i)[0] for i in range(k)]
    none = np.full(1, -1, dtype=np.int64)
    pending: dict[int, list[tuple[np.ndarray, ...]]] = {0: [(np.zeros(1), np.zeros(1), np.zeros(1), none, none)]}
    done: dict[int, tuple[np.ndarray, ...]] = {}
    heap = [0]
    labels = 0
    while heap:
        if deadline is not None and time.perf_counter() > deadline:
            raise EnumerationStopped("deadline")
        s = heapq.heappop(heap)
        chunks = pending.pop(s)
        e, a, rc, par, col = (np.concatenate([c[i] for c in chunks]) for i in range(5))
        if len(chunks) > 1 or s == 0:
            idx = nondominated_indices(e, a)
            e, a, rc, par, col = e[idx], a[idx], rc[idx], par[idx], col[idx]
        done[s] = (e, a, rc, par, col)
        if s == full:
            continue
        free = ~s & full
        i = (free & -free).bit_length() - 1
        cand = by_low[i]
        cand = cand[(c_mask[cand] & s) == 0]
        if len(cand) == 0:
            continue
        ne = e[:, None] + c_e[cand][None, :]
        na = a[:, None] + c_a[cand][None, :]
        nr = rc[:, None] + c_rc[cand][None, :]
        ok = (nr <= gap) & (ne < e_cap) & (na < a_cap)
        li, ci = np.nonzero(ok)
        if len(li) == 0:
            continue
        labels += len(li)
        if labels > label_cap:
            raise EnumerationStopped(f"more than {label_cap} partial partitions")
        targets = s | c_mask[cand[ci]]
        order = np.argsort(targets, kind="stable")
        targets, li, ci = targets[order], li[order], ci[order]
        cuts = np.nonzero(np.diff(targets))[0] + 1
        for grp in np.split(np.arange(len(targets)), cuts):
            tgt = int(targets[grp[0]])
            ll, cc = li[grp], cand[ci[grp]]
            chunk = (ne[ll, ci[grp]], na[ll, ci[grp]], nr[ll, ci[grp]], ll.astype(np.int64), cc.astype(np.int64))
            if tgt not in pending:
                pending[tgt] = []
                heapq.heappush(heap, tgt)
            pending[tgt].append(chunk)
    if full not in done:
        return []
    e, a, _rc, par, col = done[full]
    scale_e, scale_a = max(float(np.abs(e).max(initial=0.0)), 1.0), max(float(np.abs(a).max(initial=0.0)), 1.0)
    final = nondominated_indices(e, a, TIE_RTOL * scale_e, TIE_RTOL * scale_a)
    out: list[tuple[float, float, Trips]] = []
    for n in final:
        trips: Trips = []
        state, label = full, int(n)
        while state:
            _e, _a, _r, p_, c_ = done[state]
            column = int(c_[label])
            trips.append(list(cols.trips[column]))
            state, label = state ^ int(c_mask[column]), int(p_[label])
        out.append((float(e[n]), float(a[n]), trips))
    return sorted(out)
