"""The paper's flow-based MILP (P1/P3), its tightened variant, and Liu et al.'s single-tour mode.

Variables: binary x_ij on every ordered pair i != j of {0 (depot), 1..K}, and flow y_ij >= 0 which, by
the paper's Lemma 2, equals the number of sensors visited since the last departure from the depot
when x_ij = 1 (and 0 otherwise). Cost: sum a E_ij x_ij + b T_ij y_ij; by eq. (7) the second sum is
the total AoI, so this is a * energy + b * (K * average AoI).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavbench.formulations.base import BuiltModel, FormulationInfo, MilpFormulation, trips_from_successors
from uavbench.formulations.model import ModelBuilder
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance


@dataclass(frozen=True)
class ArcIndex:
    """Column positions of x_ij and y_ij in the flow models."""

    num_sensors: int
    arcs: tuple[tuple[int, int], ...]
    x: dict[tuple[int, int], int]
    y: dict[tuple[int, int], int]

    def successors(self, values: np.ndarray) -> dict[int, list[int]]:
        succ: dict[int, list[int]] = {}
        for (i, j), col in self.x.items():
            if values[col] > 0.5:
                succ.setdefault(i, []).append(j)
        return succ

    def trips(self, values: np.ndarray) -> Trips:
        return trips_from_successors(self.num_sensors, self.successors(values))


def build_flow(instance: Instance, weights: Weights, *, strong: bool, single_trip: bool, name: str) -> BuiltModel:
    k = instance.num_sensors
    nodes = range(k + 1)
    sensors = range(1, k + 1)
    arcs = tuple((i, j) for i in nodes for j in nodes if i != j)
    t_mat, e_mat = instance.time_s, instance.energy_j
    b = ModelBuilder(name)
    x: dict[tuple[int, int], int] = {}
    y: dict[tuple[int, int], int] = {}
    for i, j in arcs:
        x[i, j] = b.add_var(f"x_{i}_{j}", 0.0, 1.0, integer=True, cost=weights.energy * e_mat[i, j])
    for i, j in arcs:
        # (P1.5) y_0i = 0 is a row in the paper's model; the strong model fixes it as a bound.
        upper = 0.0 if (strong and i == 0) else float(k)
        y[i, j] = b.add_var(f"y_{i}_{j}", 0.0, upper, cost=weights.aoi_sum * t_mat[i, j], implied_integer=True)

    depot_out = [(x[0, j], 1.0) for j in sensors]
    depot_in = [(x[i, 0], 1.0) for i in sensors]
    if single_trip:
        b.add_row(depot_out, 1.0, 1.0, "one_departure")
        b.add_row(depot_in, 1.0, 1.0, "one_return")
    else:
        b.add_row(depot_out + [(c, -1.0) for c, _ in depot_in], 0.0, 0.0, "depot_balance")  # (P1.1)
    for j in sensors:
        b.add_row([(x[i, j], 1.0) for i in nodes if i != j], 1.0, 1.0, f"in_{j}")  # (P1.2)
        b.add_row([(x[j, i], 1.0) for i in nodes if i != j], 1.0, 1.0, f"out_{j}")  # (P1.3)
    for i in sensors:  # (P1.4) flow out minus flow in is one at every sensor
        terms = [(y[i, j], 1.0) for j in nodes if j != i] + [(y[j, i], -1.0) for j in nodes if j != i]
        b.add_row(terms, 1.0, 1.0, f"flow_{i}")
    if not strong:
        for j in sensors:  # (P1.5)
            b.add_row([(y[0, j], 1.0)], 0.0, 0.0, f"no_flow_from_depot_{j}")
    for i, j in arcs:  # (P1.6) y_ij <= K x_ij, tightened in the strong model
        if strong and i == 0:
            continue
        cap = float(k - 1) if (strong and j != 0) else float(k)
        b.add_row([(y[i, j], 1.0), (x[i, j], -cap)], upper=0.0, name=f"cap_{i}_{j}")
    if strong:
        for i in sensors:
            for j in nodes:
                if j == i:
                    continue
                # An arc out of a sensor carries at least that sensor, and at least two sensors
                # when the sensor's predecessor is not the depot: y_ij >= 2 x_ij - x_0i.
                b.add_row([(y[i, j], 1.0), (x[i, j], -2.0), (x[0, i], 1.0)], lower=0.0, name=f"floor_{i}_{j}")
        for i in sensors:
            for j in sensors:
                if i < j:  # a 2-cycle between sensors misses the depot (Lemma 1)
                    b.add_row([(x[i, j], 1.0), (x[j, i], 1.0)], upper=1.0, name=f"two_cycle_{i}_{j}")
        # Flow conservation summed over the sensors: the flow into the depot is exactly K.
        b.add_row([(y[i, 0], 1.0) for i in sensors], float(k), float(k), "total_flow")

    model = b.build(formulation=name, num_sensors=k)
    index = ArcIndex(k, arcs, x, y)
    energy_coefs = np.zeros(model.num_vars)
    aoi_coefs = np.zeros(model.num_vars)
    for arc in arcs:
        energy_coefs[x[arc]] = e_mat[arc]
        aoi_coefs[y[arc]] = t_mat[arc]
    return BuiltModel(model, index.trips, energy_coefs, aoi_coefs)


class FlowFormulation(MilpFormulation):
    """P1 exactly as the paper writes it: all seven constraint groups, nothing added."""

    info = FormulationInfo("flow", "milp", "multi", False, "the paper's flow MILP (P1/P3), exactly as written")

    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        return build_flow(instance, weights, strong=False, single_trip=False, name=self.info.name)


class StrongFlowFormulation(MilpFormulation):
    """P1 with valid tightenings; each keeps every solution of P1 (Lemma 2 gives y = f):

    - y_0j = 0 as a bound instead of a row;
    - y_ij <= (K-1) x_ij on arcs into a sensor (at most K-1 sensors precede the last one);
    - y_ij >= 2 x_ij - x_0i on arcs out of sensor i (the arc carries i itself, plus at least one
      earlier sensor unless i was entered from the depot);
    - x_ij + x_ji <= 1 for sensor pairs (a 2-cycle misses the depot, which Lemma 1 forbids);
    - sum_i y_i0 = K (the flow rows summed over all sensors, with y_0j = 0).

    The first two alone lift the root bound of the authors' K = 8 case from 647.0 to 761.2.
    """

    info = FormulationInfo(
        "flow-strong", "milp", "multi", False, "flow MILP with tightened flow bounds and 2-cycle cuts"
    )

    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        return build_flow(instance, weights, strong=True, single_trip=False, name=self.info.name)


class HamiltonianFormulation(MilpFormulation):
    """Liu et al.'s single-return mode: the flow model with exactly one departure and one return.

    With ``--weights 0,1`` it is their age-optimal tour; with other weights, the best single tour
    for those weights.
    """

    info = FormulationInfo(
        "hamiltonian", "milp", "single", False, "flow MILP with one departure and one return (Liu et al.)"
    )

    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        return build_flow(instance, weights, strong=False, single_trip=True, name=self.info.name)
