"""Arc data, the optimal split of a giant tour into trips, start tours and the giant tour of a
solution: the parts of the heuristic (:mod:`uavbench.formulations.heuristic`) that work on one
order of all sensors.

The cost of one trip ``0 -> s_1 -> ... -> s_m -> 0`` under weights (a, b) is
``a * E(trip) + b * sum_p p * T(s_p, s_{p+1})``: the arc leaving the p-th sensor is paid once for
each of the p sensors visited before it (the checker's recursive AoI, ``instances/evaluation.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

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
