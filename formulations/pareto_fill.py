"""Filling the certified front's upper set between its supported points: a Pareto local search.

Weighted-sum searches (the dichotomic search of :mod:`uavbench.formulations.pareto_certified`)
only ever aim at *supported* points, the vertices of the front's convex hull; the front's other
points lie inside the triangles between them, and an upper set without them leaves those
triangles in the hypervolume gap however good the lower bound is. This search starts from the
upper set and keeps an archive of mutually non-dominated solutions; from each archive member it
tries every neighbour of four cheap kinds and keeps those no archive member dominates:

* split a trip in two at any position (more energy, less AoI: the sensors before the cut return
  sooner);
* merge two trips into one, in either order and either direction (less energy, more AoI);
* eject one sensor from its trip into a trip of its own;
* reverse a trip.

Trip energy and AoI sum come from the arc matrices as the checker defines them (a sensor's age is
the flight time from it back to the depot, so a trip's AoI sum is the sum over its arcs of the
arc's time times the number of sensors collected before it); every solution the caller reports is
re-evaluated by the checker all the same. Heuristic: it proves nothing and needs no proof, since
the upper set is only ever an upper set.
"""

from __future__ import annotations

import bisect
import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from uavbench.instances.instance import Instance

Trip = tuple[int, ...]
Solution = tuple[Trip, ...]


class TripCosts:
    """Energy and AoI sum of single trips, from the arc matrices, memoised."""

    def __init__(self, instance: Instance) -> None:
        self.e = np.asarray(instance.energy_j, dtype=float)
        self.t = np.asarray(instance.time_s, dtype=float)
        self.memo: dict[Trip, tuple[float, float]] = {}

    def __call__(self, trip: Trip) -> tuple[float, float]:
        got = self.memo.get(trip)
        if got is None:
            stops = (0, *trip, 0)
            energy = aoi = 0.0
            for p in range(len(stops) - 1):
                a, b = stops[p], stops[p + 1]
                energy += self.e[a, b]
                aoi += p * self.t[a, b]
            got = (float(energy), float(aoi))
            if len(self.memo) < 300_000:  # bounded memory at K = 100
                self.memo[trip] = got
        return got

    def total(self, sol: Solution) -> tuple[float, float]:
        parts = [self(tr) for tr in sol]
        return sum(p[0] for p in parts), sum(p[1] for p in parts)


class Archive:
    """Mutually non-dominated (E, A_sum) solutions, sorted by energy (AoI then strictly falls)."""

    def __init__(self, rtol: float = 1e-9) -> None:
        self.energy: list[float] = []
        self.aoi: list[float] = []
        self.sols: list[Solution] = []
        self.rtol = rtol

    def dominated(self, e: float, a: float) -> bool:
        i = bisect.bisect_right(self.energy, e * (1 + self.rtol)) - 1
        return i >= 0 and self.aoi[i] <= a * (1 + self.rtol)

    def insert(self, e: float, a: float, sol: Solution) -> bool:
        """Adds the solution unless dominated (or equal, within ``rtol``); drops the members it
        dominates."""
        if self.dominated(e, a):
            return False
        i = bisect.bisect_left(self.energy, e * (1 - self.rtol))  # ties within rtol count as equal
        j = i
        while j < len(self.energy) and self.aoi[j] >= a * (1 - self.rtol):
            j += 1
        self.energy[i:j], self.aoi[i:j], self.sols[i:j] = [e], [a], [sol]
        return True

    def __contains__(self, sol: Solution) -> bool:
        return sol in self.sols


def _canonical(trips: Sequence[Sequence[int]]) -> Solution:
    return tuple(sorted(tuple(int(s) for s in tr) for tr in trips if len(tr)))


def neighbours(sol: Solution) -> list[Solution]:
    """Every split, merge, ejection and reversal of one solution (module docstring)."""
    out: list[Solution] = []
    trips = list(sol)
    for i, tr in enumerate(trips):
        rest = trips[:i] + trips[i + 1 :]
        for q in range(1, len(tr)):
            out.append(_canonical([*rest, tr[:q], tr[q:]]))
        if len(tr) > 1:
            out.append(_canonical([*rest, tr[::-1]]))
            if len(tr) > 2:
                for q in range(len(tr)):
                    out.append(_canonical([*rest, tr[:q] + tr[q + 1 :], (tr[q],)]))
    for i in range(len(trips)):
        for j in range(i + 1, len(trips)):
            a, b = trips[i], trips[j]
            rest = trips[:i] + trips[i + 1 : j] + trips[j + 1 :]
            for merged in (a + b, b + a, a[::-1] + b, a + b[::-1]):
                out.append(_canonical([*rest, merged]))
    return out


def fill_front(instance: Instance, starts: Sequence[Sequence[Sequence[int]]], deadline: float) -> list[list[list[int]]]:
    """The archive's solutions (lists of trips) after a Pareto local search from ``starts`` that
    stops at ``deadline`` (a ``time.perf_counter()`` value) or when no member has an untried
    neighbour; by energy."""
    cost = TripCosts(instance)
    archive = Archive()
    queue: deque[Solution] = deque()
    for trips in starts:
        sol = _canonical(trips)
        e, a = cost.total(sol)
        if archive.insert(e, a, sol):
            queue.append(sol)
    while queue and time.perf_counter() < deadline:
        sol = queue.popleft()
        if sol not in archive:
            continue
        for nb in neighbours(sol):
            e, a = cost.total(nb)
            if archive.insert(e, a, nb):
                queue.append(nb)
            if time.perf_counter() >= deadline:
                break
    return [[list(tr) for tr in sol] for sol in archive.sols]
