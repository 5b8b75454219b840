"""A lower bound valid at every weight: a Held-Karp tour bound, and the AoI sum's shortest paths.

The objective of a solution (trips from the depot) is ``a E + b A``, with the arc leaving the p-th
sensor of a trip weighted ``a E_ij + b p T_ij`` and the arc leaving the depot ``a E_0j``. Two valid
lower bounds follow, for any matrices (no triangle inequality needed):

**Tour bound.** Let ``c_ij = a E_ij + theta b T_ij`` for a sensor i, ``c_0j = a E_0j``, for some
theta in [0, 1], and ``c'_ij = min(c_ij, c_i0 + c_0j)`` between sensors (``c'`` = ``c`` on depot
arcs). Concatenating the trips of a solution gives a Hamiltonian cycle 0, s_1, ..., s_K of the depot
and the sensors. Each consecutive pair inside a trip costs ``a E + b p T >= c >= c'`` (p >= 1,
theta <= 1); a trip boundary (s_i ends a trip of m sensors, s_{i+1} starts the next) costs ``a E_i0
+ b m T_i0 + a E_0j >= c_i0 + c_0j >= c'_ij``; the first and last arcs cost at least ``c'``. So the
part of the objective on those arcs, ``a E + theta b A``, is at least the c'-cost of a Hamiltonian
cycle, hence at least any lower bound on the asymmetric TSP over ``c'``. For that: adding node
potentials ``-g_i / 2 + g_j / 2`` to ``c'`` leaves every cycle's cost unchanged (each node is left
and entered once), and a directed cycle costs at least its undirected cost under ``s_ij =
min(c''_ij, c''_ji)``; the Held-Karp 1-tree bound (subgradient ascent on node penalties, every
penalty vector giving a valid value) on ``s`` is then valid. On the suite's physical instances the
arc energy is a symmetric flight part plus the hover at the tail, so ``c''`` is symmetric for the
least-squares potentials and nothing is lost in ``s``.

**AoI bound.** A sensor's age is the time of the path from leaving it back to the depot, at least
the shortest-path time ``A_s`` from it to the depot; so ``A >= A_min = sum_s A_s`` (the star attains
it when T obeys the triangle inequality, which makes it exact at the AoI end).

Combined: ``a E + b A = (a E + theta b A) + (1 - theta) b A >= HK(c'_theta) + (1 - theta) b A_min``,
computed at theta = 1 (all the time in the tour) and theta = 0 (energy tour plus A_min); the bound is
the larger. At the energy end (b = 0) both are the Held-Karp bound on the energy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import shortest_path

from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance

#: subgradient iterations of one Held-Karp bound, and its step-size rule
HK_ITERATIONS = 400
HK_PATIENCE = 15
#: iterations done even past the deadline (a bound cut at a few iterations is far too weak)
HK_MIN_ITERATIONS = 20


@dataclass
class TourBound:
    value: float
    method: str
    time_s: float
    iterations: int
    #: the parts: Held-Karp bound of the tour matrix and the AoI shortest-path sum A_min (seconds)
    tour_part: float = 0.0
    aoi_min_s: float = 0.0
    theta: float = 1.0


def aoi_lower_bound(instance: Instance) -> float:
    """A_min = sum over sensors of the shortest-path time to the depot (module docstring)."""
    t = np.asarray(instance.time_s, dtype=float)
    if instance.num_sensors == 0:
        return 0.0
    dist = shortest_path(t.T, method="D", directed=True, indices=[0])[0]  # from 0 in T^T = to 0 in T
    return float(dist[1:].sum())


def shortcut_matrix(instance: Instance, weights: Weights, theta: float) -> np.ndarray:
    """The directed matrix c' of the module docstring for ``a E + theta b T``."""
    e = np.asarray(instance.energy_j, dtype=float)
    t = np.asarray(instance.time_s, dtype=float)
    c = weights.energy * e + theta * weights.aoi_sum * t
    c[0, :] = weights.energy * e[0, :]
    via = c[:, :1] + c[:1, :]
    c[1:, 1:] = np.minimum(c[1:, 1:], via[1:, 1:])
    return c


def tour_bound_ceiling(instance: Instance, weights: Weights, trips: Sequence[Sequence[int]]) -> float:
    """A value the tour bound can never exceed: at each theta, the Held-Karp value on s is at most
    the s-cost of any tour, hence (potentials cancel on a cycle, s <= c'' elementwise) at most the
    c'-cost of the cycle that runs the trips one after the other. So when another valid bound is at
    least this, computing the tour bound is of no use."""
    order = [0, *(s for trip in trips for s in trip), 0]
    a_min = aoi_lower_bound(instance) if weights.aoi_sum > 0 else 0.0
    out = -math.inf
    for theta in (1.0, 0.0):
        c = shortcut_matrix(instance, weights, theta)
        cycle = float(sum(c[i, j] for i, j in zip(order[:-1], order[1:], strict=True)))
        out = max(out, cycle + (1.0 - theta) * weights.aoi_sum * a_min)
    return out


def tour_matrix(instance: Instance, weights: Weights, theta: float) -> np.ndarray:
    """The symmetric matrix s of the module docstring for ``a E + theta b T``."""
    c = shortcut_matrix(instance, weights, theta)
    g = (c - c.T).mean(axis=1)
    shifted = c - g[:, None] / 2 + g[None, :] / 2
    s = np.minimum(shifted, shifted.T)
    np.fill_diagonal(s, np.inf)
    return s


def one_tree(w: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost and node degrees of the minimum 1-tree: a spanning tree of nodes 1..n (Prim) plus
    the two cheapest edges of node 0."""
    n1 = len(w)
    deg = np.zeros(n1, dtype=np.int64)
    if n1 == 2:
        return float(2 * w[0, 1]), np.array([2, 2])
    key = w[1].copy()
    parent = np.ones(n1, dtype=np.int64)
    done = np.zeros(n1, dtype=bool)
    done[0] = done[1] = True
    key[done] = np.inf
    total = 0.0
    for _ in range(n1 - 2):
        j = int(np.argmin(key))
        total += float(key[j])
        deg[j] += 1
        deg[parent[j]] += 1
        done[j] = True
        key[j] = np.inf
        row = w[j]
        better = (row < key) & ~done
        key[better] = row[better]
        parent[better] = j
    two = np.argpartition(w[0, 1:], 1)[:2] + 1
    total += float(w[0, two].sum())
    deg[0] = 2
    deg[two] += 1
    return total, deg


def held_karp(
    s: np.ndarray, upper: float | None, deadline: float | None, iterations: int = HK_ITERATIONS
) -> tuple[float, int]:
    """The best Held-Karp 1-tree value over a subgradient ascent on node penalties (each value is a
    valid lower bound on the symmetric TSP over s), and the iterations done."""
    n1 = len(s)
    if n1 < 2:
        return 0.0, 0
    if n1 == 2:
        return float(2 * s[0, 1]), 1
    w = s.copy()
    np.fill_diagonal(w, np.inf)
    pi = np.zeros(n1)
    best = -math.inf
    mu, since, done = 2.0, 0, 0
    for _ in range(iterations):
        if deadline is not None and done >= HK_MIN_ITERATIONS and time.perf_counter() > deadline:
            break
        tree, deg = one_tree(w + pi[:, None] + pi[None, :])
        value = tree - 2.0 * float(pi.sum())
        done += 1
        if value > best + 1e-12 * abs(value):
            best, since = value, 0
        else:
            since += 1
            if since >= HK_PATIENCE:
                mu, since = mu / 2, 0
        grad = (deg - 2).astype(float)
        norm = float(grad @ grad)
        if norm == 0:
            break  # the 1-tree is a tour: the bound is the optimum
        target = upper if upper is not None and upper > value else value * 1.01 + 1e-12
        pi += mu * (target - value) / norm * grad
        if mu < 1e-6:
            break
    return best, done


def tour_lower_bound(
    instance: Instance, weights: Weights, upper: float | None = None, time_limit_s: float | None = None
) -> TourBound:
    """max over theta in {1, 0} of HK(c'_theta) + (1 - theta) b A_min (module docstring)."""
    start = time.perf_counter()
    deadline = None if time_limit_s is None else start + time_limit_s
    a_min = aoi_lower_bound(instance) if weights.aoi_sum > 0 else 0.0
    thetas = (1.0, 0.0) if weights.aoi_sum > 0 and weights.energy > 0 else (1.0,)
    best = TourBound(-math.inf, "", 0.0, 0)
    total_its = 0
    for k, theta in enumerate(thetas):
        if weights.energy == 0 and weights.aoi_sum > 0:
            part, its = 0.0, 0  # a tour over b T alone is dominated by b A_min
            theta = 0.0
        else:
            share = None if deadline is None else start + (time_limit_s or 0.0) * (k + 1) / len(thetas)
            part, its = held_karp(tour_matrix(instance, weights, theta), upper, share)
        total_its += its
        value = part + (1.0 - theta) * weights.aoi_sum * a_min
        if value > best.value:
            best = TourBound(value, "", 0.0, 0, part, a_min, theta)
    best.iterations = total_its
    best.time_s = time.perf_counter() - start
    best.method = (
        "Held-Karp 1-tree bound (subgradient) on min(c_ij, c_i0 + c_0j) for a E + theta b T, plus "
        f"(1 - theta) b A_min (shortest paths to the depot); theta = {best.theta:g}"
    )
    return best
