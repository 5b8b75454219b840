"""Exhaustive enumeration of every solution of small instances: the ground truth of the tests.

Written from the problem statement alone (trips are ordered sequences partitioning the sensors),
sharing no code with the formulations or the dynamic program.
"""

from __future__ import annotations

from collections.abc import Iterator
from itertools import combinations, permutations

from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.instance import Instance


def all_multi_trip_solutions(sensors: list[int]) -> Iterator[list[list[int]]]:
    """Every set of ordered trips covering the sensors once (the trip holding the smallest first)."""
    if not sensors:
        yield []
        return
    first, rest = sensors[0], sensors[1:]
    for size in range(len(rest) + 1):
        for companions in combinations(rest, size):
            members = [first, *companions]
            remaining = [s for s in rest if s not in companions]
            for order in permutations(members):
                for others in all_multi_trip_solutions(remaining):
                    yield [list(order), *others]


def all_single_tours(sensors: list[int]) -> Iterator[list[list[int]]]:
    for order in permutations(sensors):
        yield [list(order)]


def enumerate_optimum(instance: Instance, weights: Weights, mode: str = "multi") -> float:
    """Minimum weighted cost (without constant) over all solutions of the mode."""
    sensors = list(instance.sensors)
    source = all_multi_trip_solutions(sensors) if mode == "multi" else all_single_tours(sensors)
    best = float("inf")
    for trips in source:
        ev = evaluate(instance, trips)
        best = min(best, weights.cost(ev.energy_j, ev.aoi_sum_s))
    return best


def enumerate_points(instance: Instance, mode: str = "multi") -> list[tuple[float, float]]:
    """(energy, average AoI) of every solution."""
    sensors = list(instance.sensors)
    source = all_multi_trip_solutions(sensors) if mode == "multi" else all_single_tours(sensors)
    points = []
    for trips in source:
        ev = evaluate(instance, trips)
        points.append((ev.energy_j, ev.avg_aoi_s))
    return points
