"""Granular 2-opt and Or-opt inside one long trip, each move priced in O(1) by prefix sums.

A trip ``s_0 = 0, s_1, ..., s_m, s_{m+1} = 0`` costs ``sum_k c_k`` over its arcs k = 0..m from
``s_k`` to ``s_{k+1}``, ``c_k = ae(s_k, s_{k+1}) + k * bt(s_k, s_{k+1})``: the arc leaving the k-th
sensor carries k times its time (the AoI weight). Moving or reversing a block of the trip changes the
weights of its arcs, so a block's cost is read from prefix sums. With the forward arc data
``fe_k = ae(s_k, s_{k+1})``, ``ft_k = bt(s_k, s_{k+1})`` and the reversed ``re_k = ae(s_{k+1}, s_k)``,
``rt_k = bt(s_{k+1}, s_k)``, and prefix sums ``F[y] - F[x] = sum_{k=x}^{y-1} f_k``:

* the block of original positions x..y placed as it is with its first sensor at position P costs
  ``FE(x, y) + (P - x) FT(x, y) + KFT(x, y)`` (KFT the prefix sums of k ft_k): its arc k moves to
  weight k + P - x;
* placed reversed (s_y first, at P) it costs ``RE(x, y) + (P + y - 1) RT(x, y) - KRT(x, y)``: the arc
  from s_{k+1} to s_k then leaves position P + y - 1 - k.

2-opt reverses x..y in place (P = x). Or-opt moves the segment x..y (1-3 sensors, either
orientation) between s_z and s_{z+1}: forward (z > y) the block y+1..z moves L = y - x + 1 places
earlier (its internal arcs change by -L FT(y+1, z)) and the segment starts at z - L + 1; backward
(z < x - 1) the block z+1..x-1 moves L places later (+L FT(z+1, x-1)) and the segment starts at
z + 1. The candidates come from neighbour lists (the ``near`` nearest sensors of each end that lie
in the trip, plus the moves next to the depot), all priced in one vectorised batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class TripPrefix:
    """Prefix sums of one trip's forward and reversed arcs (module docstring)."""

    def __init__(self, ae: np.ndarray, bt: np.ndarray, trip: Sequence[int]) -> None:
        st = np.asarray([0, *trip, 0], dtype=np.int64)
        self.st = st
        self.m = len(trip)
        tail, head = st[:-1], st[1:]
        k = np.arange(self.m + 1, dtype=float)
        self.fe, self.ft = ae[tail, head], bt[tail, head]
        re, rt = ae[head, tail], bt[head, tail]

        def cum(v: np.ndarray) -> np.ndarray:
            return np.concatenate([[0.0], np.cumsum(v)])

        self.cfe, self.cft, self.ckft = cum(self.fe), cum(self.ft), cum(k * self.ft)
        self.cre, self.crt, self.ckrt = cum(re), cum(rt), cum(k * rt)
        self.arc = self.fe + k * self.ft  # cost of arc k as it is
        self.ae, self.bt = ae, bt

    def forward(self, x: np.ndarray, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return (self.cfe[y] - self.cfe[x]) + (p - x) * (self.cft[y] - self.cft[x]) + (self.ckft[y] - self.ckft[x])

    def reversed(self, x: np.ndarray, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return (self.cre[y] - self.cre[x]) + (p + y - 1) * (self.crt[y] - self.crt[x]) - (self.ckrt[y] - self.ckrt[x])

    def link(self, u: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Cost of an arc between stop indices u -> v leaving position p."""
        su, sv = self.st[u], self.st[v]
        return self.ae[su, sv] + p * self.bt[su, sv]

    def two_opt_delta(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cost change of reversing positions x..y (1 <= x < y <= m)."""
        new = self.link(x - 1, y, x - 1) + self.reversed(x, y, x) + self.link(x, y + 1, y)
        return new - (self.arc[x - 1] + self.forward(x, y, x) + self.arc[y])

    def or_opt_delta(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, rev: np.ndarray) -> np.ndarray:
        """Cost change of moving positions x..y between z and z + 1 (z < x - 1 or z > y), reversed
        where ``rev``."""
        length = y - x + 1
        head = np.where(rev, y, x)
        tail = np.where(rev, x, y)
        old = self.arc[x - 1] + self.forward(x, y, x) + self.arc[y] + self.arc[np.maximum(z, 0)]
        ahead = z > y
        start = np.where(ahead, z - length + 1, z + 1)
        seg = np.where(rev, self.reversed(x, y, start), self.forward(x, y, start))
        zc = np.minimum(z, self.m)
        fwd_new = (
            self.link(x - 1, y + 1, x - 1)
            - length * (self.cft[zc] - self.cft[np.minimum(y + 1, zc)])
            + self.link(zc, head, zc - length)
            + self.link(tail, zc + 1, zc)
        )
        zb = np.maximum(z, 0)
        xb = np.maximum(x - 1, zb + 1)
        back_new = (
            self.link(zb, head, zb)
            + self.link(tail, zb + 1, zb + length)
            + length * (self.cft[xb] - self.cft[np.minimum(zb + 1, xb)])
            + self.link(x - 1, y + 1, y)
        )
        return np.where(ahead, fwd_new, back_new) + seg - old


def _two_opt_candidates(pos_near: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    i = np.repeat(np.arange(1, m + 1), pos_near.shape[1])
    j = pos_near.ravel()
    ok = j > 0
    i, j = i[ok], j[ok]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    # the arc (s_lo, s_hi) appears as (s_{x-1}, s_y) or as (s_x, s_{y+1}); next to the depot too
    x = np.concatenate([lo + 1, lo, np.ones(m, dtype=np.int64), np.arange(1, m + 1)])
    y = np.concatenate([hi, hi - 1, np.arange(1, m + 1), np.full(m, m)])
    ok = (x >= 1) & (y <= m) & (x < y)
    return x[ok], y[ok]


def _or_opt_candidates(pos_near: np.ndarray, m: int, max_len: int) -> tuple[np.ndarray, ...]:
    xs, ys, zs, rs = [], [], [], []
    for length in range(1, min(max_len, m - 1) + 1):
        x = np.arange(1, m - length + 2)
        y = x + length - 1
        near = np.hstack([pos_near[x - 1], pos_near[y - 1]])  # sensors near either end (positions)
        targets = np.hstack([near, near - 1, np.zeros((len(x), 1), dtype=np.int64), np.full((len(x), 1), m)])
        valid = np.hstack([near > 0, near > 0, np.ones((len(x), 2), dtype=bool)])
        xx = np.broadcast_to(x[:, None], targets.shape)
        yy = np.broadcast_to(y[:, None], targets.shape)
        valid &= (targets < xx - 1) | (targets > yy)
        for rev in (False, True) if length > 1 else (False,):
            xs.append(xx[valid])
            ys.append(yy[valid])
            zs.append(targets[valid])
            rs.append(np.full(int(valid.sum()), rev))
    if not xs:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty, np.zeros(0, dtype=bool)
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(zs), np.concatenate(rs)


def apply_two_opt(trip: list[int], x: int, y: int) -> list[int]:
    return trip[: x - 1] + trip[x - 1 : y][::-1] + trip[y:]


def apply_or_opt(trip: list[int], x: int, y: int, z: int, rev: bool) -> list[int]:
    seg = trip[x - 1 : y]
    if rev:
        seg = seg[::-1]
    if z > y:
        return trip[: x - 1] + trip[y:z] + seg + trip[z:]
    return trip[:z] + seg + trip[z : x - 1] + trip[y:]


def best_trip_move(
    ae: np.ndarray,
    bt: np.ndarray,
    trip: list[int],
    neighbours: np.ndarray,
    near: int = 8,
    max_len: int = 3,
) -> tuple[float, list[int]] | None:
    """The best granular 2-opt or Or-opt move of one trip: (cost change, new trip), or None.
    ``neighbours[u]`` lists the other sensors nearest u first (row 0 unused)."""
    m = len(trip)
    if m < 3:
        return None
    pre = TripPrefix(ae, bt, trip)
    where = np.zeros(len(ae), dtype=np.int64)  # position in the trip, 0 = not in it
    t = np.asarray(trip, dtype=np.int64)
    where[t] = np.arange(1, m + 1)
    pos_near = where[neighbours[t, :near]]
    x2, y2 = _two_opt_candidates(pos_near, m)
    d2 = pre.two_opt_delta(x2, y2)
    xo, yo, zo, ro = _or_opt_candidates(pos_near, m, max_len)
    do = pre.or_opt_delta(xo, yo, zo, ro)
    best2 = int(np.argmin(d2)) if d2.size else -1
    besto = int(np.argmin(do)) if do.size else -1
    v2 = float(d2[best2]) if best2 >= 0 else np.inf
    vo = float(do[besto]) if besto >= 0 else np.inf
    if v2 <= vo and best2 >= 0:
        return v2, apply_two_opt(trip, int(x2[best2]), int(y2[best2]))
    if besto >= 0:
        return vo, apply_or_opt(trip, int(xo[besto]), int(yo[besto]), int(zo[besto]), bool(ro[besto]))
    return None
