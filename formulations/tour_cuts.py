"""Tour costs and subtour separation for the branch-and-cut TSP (:mod:`uavbench.formulations.tsp_bc`).

Two pieces that need no solver:

* :func:`tour_problem` turns an instance into the cost matrix of a travelling-salesman tour over the
  depot and the sensors. An arc's energy is hover at its tail plus flight, ``E_ij = h_i + F_ij``;
  every tour leaves each node once, so the hover part is a constant and the rest is symmetric: the
  matrix is tested for node potentials ``u`` with ``E_ij - u_i`` symmetric, and then the edge
  (degree-2) formulation applies. In the multi-return mode the UAV may pass through the depot
  between two sensors, so the exact minimum energy is the tour over ``c'_ij = min(E_ij, E_i0 +
  E_0j)`` (each sensor is visited once, only the depot may be revisited; a tour over c' splits into
  trips at the arcs flown through the depot, and every set of trips chains into such a tour).
* :func:`violated_subtours` finds subtour-elimination (DFJ) rows violated by a point, integral or
  fractional: connected components of the support graph first, then a maximum flow from the depot
  to every sensor not yet separated (the minimum cut of a fractional point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components, maximum_flow

from uavbench.instances.instance import Instance

#: relative tolerance for symmetry, for potentials and for a tie between a direct arc and the depot
TOUR_RTOL = 1e-9
#: a cut is violated when x(delta(S)) is below its right-hand side by more than this
CUT_TOL = 1e-6
#: capacities are scaled to integers for scipy's maximum flow
FLOW_SCALE = 1_000_000


@dataclass(frozen=True)
class TourProblem:
    """A TSP over ``n = K + 1`` nodes whose optimum is the route's minimum energy.

    ``cost`` is the (potential-shifted) matrix; a tour's energy is its ``cost`` plus ``offset``.
    ``via_depot[i, j]``: sensor i -> sensor j is cheaper through the depot (a new trip starts);
    ``tie[i, j]``: both ways cost the same energy (within :data:`TOUR_RTOL`), so the AoI decides.
    """

    cost: np.ndarray
    offset: float
    symmetric: bool
    mode: str
    via_depot: np.ndarray
    tie: np.ndarray
    tolerance: float

    @property
    def n(self) -> int:
        return int(self.cost.shape[0])

    def tour_cost(self, order: list[int]) -> float:
        stops = [0, *order, 0]
        return float(sum(self.cost[a, b] for a, b in zip(stops[:-1], stops[1:], strict=True)))


def symmetric_potentials(matrix: np.ndarray, tol: float) -> np.ndarray | None:
    """``u`` (u_0 = 0) with ``matrix - u[:, None]`` symmetric, or None if there is none."""
    d = matrix - matrix.T
    u = d[:, 0].copy()
    if np.abs(d - (u[:, None] - u[None, :])).max(initial=0.0) <= tol:
        return u
    return None


def tour_problem(instance: Instance, mode: str) -> TourProblem:
    """The TSP whose optimum is the minimum energy of one tour (``single``) or of any set of trips
    (``multi``, where sensor-to-sensor legs may pass through the depot)."""
    e = np.array(instance.energy_j, dtype=float)
    np.fill_diagonal(e, 0.0)
    n = e.shape[0]
    tol = TOUR_RTOL * max(1.0, float(np.abs(e).max(initial=0.0)))
    u = symmetric_potentials(e, tol)
    offset = 0.0
    if u is not None:
        e = e - u[:, None]
        e = 0.5 * (e + e.T)
        offset = float(u.sum())
    via = np.zeros((n, n), dtype=bool)
    tie = np.zeros((n, n), dtype=bool)
    if mode == "multi" and n > 2:
        # via the depot: e_i0 + e_0j (the potential of the depot is 0, so the shift is unchanged)
        through = e[:, [0]] + e[[0], :]
        sensors = np.ones((n, n), dtype=bool)
        sensors[0, :] = sensors[:, 0] = False
        np.fill_diagonal(sensors, False)
        via = sensors & (through < e - tol)
        tie = sensors & (np.abs(through - e) <= tol)
        e = np.where(via, through, e)
    elif mode not in ("single", "multi"):
        raise ValueError(f"unknown mode {mode!r}")
    np.fill_diagonal(e, 0.0)
    return TourProblem(e, offset, u is not None, mode, via, tie, tol)


# -- subtour separation --------------------------------------------------------------------------------


def _components(n: int, tails: np.ndarray, heads: np.ndarray) -> tuple[int, np.ndarray]:
    graph = sp.csr_matrix((np.ones(len(tails)), (tails, heads)), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return int(count), labels


def component_sets(n: int, tails: np.ndarray, heads: np.ndarray, values: np.ndarray) -> list[np.ndarray]:
    """Node sets (bool masks without the depot's component) of the support's components when the
    support is disconnected; these are the violated DFJ rows of an integral point."""
    keep = values > CUT_TOL
    count, labels = _components(n, tails[keep], heads[keep])
    if count <= 1:
        return []
    return [labels == c for c in range(count) if c != labels[0]]


def crossing(sets: np.ndarray, tails: np.ndarray, heads: np.ndarray, directed: bool) -> np.ndarray:
    """(cuts x edges) bool: edge in delta(S) (symmetric) or arc entering S (directed)."""
    a, b = sets[:, tails], sets[:, heads]
    return (~a & b) if directed else (a != b)


def violated_subtours(
    n: int,
    tails: np.ndarray,
    heads: np.ndarray,
    values: np.ndarray,
    directed: bool,
    max_cuts: int = 0,
    slack: float = -CUT_TOL,
) -> list[np.ndarray]:
    """Node sets S (0 not in S) whose DFJ row is violated by the point: x(delta(S)) < 2 for edges,
    x(arcs entering S) < 1 for arcs. Exact: components, then a maximum flow 0 -> t for every t not
    yet inside a violated set (the sink side of a minimum cut below the right-hand side). A
    positive ``slack`` also returns the sets whose rows are tight (within ``slack``)."""
    found = component_sets(n, tails, heads, values)
    if found:
        return found
    keep = values > CUT_TOL
    t_, h_, v_ = tails[keep], heads[keep], values[keep]
    cap = np.rint(v_ * FLOW_SCALE).astype(np.int64)
    if directed:
        rows, cols, data = t_, h_, cap
    else:
        rows, cols, data = np.concatenate([t_, h_]), np.concatenate([h_, t_]), np.concatenate([cap, cap])
    graph = sp.csr_matrix((data.astype(np.int32), (rows, cols)), shape=(n, n))
    graph.sum_duplicates()
    rhs = 1.0 if directed else 2.0
    covered = np.zeros(n, dtype=bool)
    covered[0] = True
    sets: list[np.ndarray] = []
    seen: set[bytes] = set()
    for t in range(1, n):
        if covered[t]:
            continue
        res = maximum_flow(graph, 0, t)
        if res.flow_value >= (rhs + slack) * FLOW_SCALE:
            continue
        residual = graph - res.flow
        residual.data = np.where(residual.data > 0, residual.data, 0)
        residual.eliminate_zeros()
        reach = breadth_first_order(residual, 0, directed=True, return_predecessors=False)
        side = np.ones(n, dtype=bool)
        side[reach] = False
        value = float(v_[crossing(side[None, :], t_, h_, directed)[0]].sum())
        if value < rhs + slack and side.tobytes() not in seen:
            seen.add(side.tobytes())
            sets.append(side)
            covered |= side
            if max_cuts and len(sets) >= max_cuts:
                break
        covered[t] = True
    return sets


def cut_value(sets: np.ndarray, tails: np.ndarray, heads: np.ndarray, values: np.ndarray, directed: bool) -> np.ndarray:
    """The left-hand side of each set's DFJ row at a point."""
    return crossing(sets, tails, heads, directed).astype(float) @ values


def violated_blossoms(
    n: int, tails: np.ndarray, heads: np.ndarray, values: np.ndarray, max_cuts: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """2-matching (blossom) rows violated by a fractional point of the edge formulation, by the
    odd-component heuristic of Padberg & Hong (1980): each component H of the fractional edges is a
    handle, the edges at 1 with one end in H are its teeth; with an odd number k >= 3 of disjoint
    teeth, ``x(delta(H) - T) - x(T) >= 1 - k`` is valid for every tour. Returns (H mask, tooth
    positions into the given edge arrays) of each violated one."""
    frac = (values > CUT_TOL) & (values < 1.0 - CUT_TOL)
    if not frac.any():
        return []
    count, labels = _components(n, tails[frac], heads[frac])
    touched = np.zeros(n, dtype=bool)
    touched[tails[frac]] = True
    touched[heads[frac]] = True
    ones = np.nonzero(values >= 1.0 - CUT_TOL)[0]
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for c in range(count):
        handle = (labels == c) & touched
        if handle.sum() < 3:
            continue
        a, b = handle[tails[ones]], handle[heads[ones]]
        teeth = ones[a != b]
        ends = np.concatenate([tails[teeth], heads[teeth]])
        if len(teeth) < 3 or len(teeth) % 2 == 0 or len(np.unique(ends)) != len(ends):
            continue
        cross = handle[tails] != handle[heads]
        lhs = float(values[cross].sum() - 2.0 * values[teeth].sum())
        if lhs < 1.0 - len(teeth) - CUT_TOL:
            found.append((handle, teeth))
            if max_cuts and len(found) >= max_cuts:
                break
    return found
