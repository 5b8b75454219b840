"""The minimum-energy single tour (the paper's TSP baseline and E_min extreme), by Miller-Tucker-Zemlin.

u_i in [1, K] is sensor i's position on the tour; u_i - u_j + K x_ij <= K - 1 forbids subtours
among sensors. The positions are declared integer (an optimal tour admits integral ones), so the
model is all-integer. It optimises energy alone; among tours of equal energy the direction with
the smaller AoI is returned (a tour and its reverse cost the same energy when E is symmetric).
"""

from __future__ import annotations

import numpy as np

from uavbench.formulations.base import BuiltModel, FormulationInfo, MilpFormulation, trips_from_successors
from uavbench.formulations.model import ModelBuilder
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance


class TspMtzFormulation(MilpFormulation):
    info = FormulationInfo("tsp-mtz", "milp", "single", True, "minimum-energy single tour, MTZ subtour rows")

    def build(self, instance: Instance, weights: Weights) -> BuiltModel:
        k = instance.num_sensors
        nodes = range(k + 1)
        sensors = range(1, k + 1)
        e_mat = instance.energy_j
        b = ModelBuilder(self.info.name)
        x = {
            (i, j): b.add_var(f"x_{i}_{j}", 0, 1, integer=True, cost=e_mat[i, j])
            for i in nodes
            for j in nodes
            if i != j
        }
        u = {i: b.add_var(f"u_{i}", 1.0, float(k), integer=True) for i in sensors}
        b.add_row([(x[0, j], 1.0) for j in sensors], 1.0, 1.0, "one_departure")
        b.add_row([(x[i, 0], 1.0) for i in sensors], 1.0, 1.0, "one_return")
        for j in sensors:
            b.add_row([(x[i, j], 1.0) for i in nodes if i != j], 1.0, 1.0, f"in_{j}")
            b.add_row([(x[j, i], 1.0) for i in nodes if i != j], 1.0, 1.0, f"out_{j}")
        for i in sensors:
            for j in sensors:
                if i != j:
                    b.add_row([(u[i], 1.0), (u[j], -1.0), (x[i, j], float(k))], upper=float(k - 1), name=f"mtz_{i}_{j}")
        model = b.build(formulation=self.info.name, num_sensors=k)
        energy_coefs = np.zeros(model.num_vars)
        for arc, col in x.items():
            energy_coefs[col] = e_mat[arc]

        def trips(values: np.ndarray) -> Trips:
            succ: dict[int, list[int]] = {}
            for (i, j), col in x.items():
                if values[col] > 0.5:
                    succ.setdefault(i, []).append(j)
            found = trips_from_successors(k, succ)
            if len(found) == 1 and len(found[0]) == k:
                forward, backward = found[0], found[0][::-1]
                ev_f, ev_b = evaluate(instance, [forward]), evaluate(instance, [backward])
                same_energy = abs(ev_f.energy_j - ev_b.energy_j) <= 1e-12 * max(1.0, ev_f.energy_j)
                if same_energy and ev_b.aoi_sum_s < ev_f.aoi_sum_s:
                    return [backward]
            return found

        return BuiltModel(model, trips, energy_coefs, None)
