"""A position-indexed (time-dependent) arc formulation of the multi-return problem.

z_ijp = 1 when the UAV flies from i to j having collected p sensors on the current trip (p = 0 from
the depot, p >= 1 from a sensor, which is then the p-th of its trip). The AoI weight of an arc is
its position, so the cost sum (a E_ij + b p T_ij) z_ijp is exact and linear, the flow variables of
P1 disappear (y_ij = sum_p p z_ijp), and a cycle that misses the depot is impossible because
positions grow by one along every path. This is the time-dependent TSP idea of Picard & Queyranne
(1978) applied to trips; its LP bound is far stronger than the flow model's, at the price of about
K times more variables.
"""

from __future__ import annotations

import numpy as np

from uavbench.formulations.base import BuiltModel, FormulationInfo, MilpFormulation, trips_from_successors
from uavbench.formulations.model import ModelBuilder
from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance


class PositionFormulation(MilpFormulation):
    info = FormulationInfo(
        "position", "milp", "multi", False, "position-indexed arc MILP (time-dependent; strong LP bound)"
    )

    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        k = instance.num_sensors
        sensors = range(1, k + 1)
        t_mat, e_mat = instance.time_s, instance.energy_j
        b = ModelBuilder(self.info.name)
        z: dict[tuple[int, int, int], int] = {}
        for j in sensors:
            z[0, j, 0] = b.add_var(f"z_0_{j}_0", 0, 1, integer=True, cost=weights.energy * e_mat[0, j])
        for i in sensors:
            for j in [0, *sensors]:
                if j == i:
                    continue
                top = k if j == 0 else k - 1  # at most K-1 sensors precede the head of an arc into a sensor
                for p in range(1, top + 1):
                    cost = weights.energy * e_mat[i, j] + weights.aoi_sum * p * t_mat[i, j]
                    z[i, j, p] = b.add_var(f"z_{i}_{j}_{p}", 0, 1, integer=True, cost=cost)
        into: dict[tuple[int, int], list[int]] = {}  # (sensor, position on arrival) -> columns
        out_of: dict[tuple[int, int], list[int]] = {}  # (sensor, its position) -> columns
        for (i, j, p), col in z.items():
            if j != 0:
                into.setdefault((j, p), []).append(col)
            if i != 0:
                out_of.setdefault((i, p), []).append(col)
        for j in sensors:
            b.add_row([(c, 1.0) for p in range(k) for c in into.get((j, p), [])], 1.0, 1.0, f"enter_{j}")
            for p in range(1, k + 1):
                terms = [(c, 1.0) for c in into.get((j, p - 1), [])] + [(c, -1.0) for c in out_of.get((j, p), [])]
                if terms:
                    b.add_row(terms, 0.0, 0.0, f"pass_{j}_{p}")
        departures = [(z[0, j, 0], 1.0) for j in sensors]
        returns = [(col, -1.0) for (i, j, _p), col in z.items() if j == 0]
        b.add_row(departures + returns, 0.0, 0.0, "depot_balance")
        model = b.build(formulation=self.info.name, num_sensors=k)
        energy_coefs = np.zeros(model.num_vars)
        aoi_coefs = np.zeros(model.num_vars)
        for (i, j, p), col in z.items():
            energy_coefs[col] = e_mat[i, j]
            aoi_coefs[col] = p * t_mat[i, j]

        def trips(values: np.ndarray) -> Trips:
            succ: dict[int, list[int]] = {}
            for (i, j, _p), col in z.items():
                if values[col] > 0.5:
                    succ.setdefault(i, []).append(j)
            return trips_from_successors(k, succ)

        return BuiltModel(model, trips, energy_coefs, aoi_coefs)
