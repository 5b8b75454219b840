"""Formulations: each builds a solver-neutral model (or solves directly), looked up by name."""

from __future__ import annotations

import importlib
from typing import TypeAlias

from uavbench.formulations.base import (
    DecompositionFormulation,
    DirectFormulation,
    FormulationError,
    FormulationInfo,
    MilpFormulation,
)

Formulation: TypeAlias = MilpFormulation | DirectFormulation | DecompositionFormulation

#: name -> "module:class"; modules are imported on first use
FORMULATION_PATHS: dict[str, str] = {
    "flow": "uavbench.formulations.flow:FlowFormulation",
    "flow-strong": "uavbench.formulations.flow:StrongFlowFormulation",
    "position": "uavbench.formulations.position:PositionFormulation",
    "hamiltonian": "uavbench.formulations.flow:HamiltonianFormulation",
    "tsp-mtz": "uavbench.formulations.tsp_mtz:TspMtzFormulation",
    "star": "uavbench.formulations.star:StarFormulation",
    "dp": "uavbench.formulations.dp:DPFormulation",
    "dp-hamiltonian": "uavbench.formulations.dp:DPHamiltonianFormulation",
    "dp-tsp": "uavbench.formulations.dp:DPTspFormulation",
    "benders": "uavbench.formulations.benders:BendersFormulation",
    "benders-strong": "uavbench.formulations.benders:StrongBendersFormulation",
    "benders-bc": "uavbench.formulations.benders:BendersBranchAndCutFormulation",
    "benders-bc-strong": "uavbench.formulations.benders:StrongBendersBranchAndCutFormulation",
    "benders-scip": "uavbench.formulations.benders:FrameworkBendersFormulation",
    "heuristic": "uavbench.formulations.heuristic:HeuristicFormulation",
    "position-rcf": "uavbench.formulations.position_rcf:PositionRcfFormulation",
    "bpc": "uavbench.formulations.bpc:BpcFormulation",
    "auto": "uavbench.formulations.auto:AutoFormulation",
    "tsp-bc": "uavbench.formulations.energy_route:TspBcFormulation",
    "energy-bc": "uavbench.formulations.energy_route:EnergyBcFormulation",
    "position-bc": "uavbench.formulations.position_bc:PositionBcFormulation",
}


class UnknownFormulation(KeyError):
    def __str__(self) -> str:
        return f"unknown formulation {self.args[0]!r}: choose one of {', '.join(FORMULATION_PATHS)}"


def formulation_names() -> list[str]:
    return list(FORMULATION_PATHS)


def get_formulation(name: str) -> Formulation:
    if name not in FORMULATION_PATHS:
        raise UnknownFormulation(name)
    module_name, class_name = FORMULATION_PATHS[name].split(":")
    formulation: Formulation = getattr(importlib.import_module(module_name), class_name)()
    return formulation


__all__ = [
    "FORMULATION_PATHS",
    "DecompositionFormulation",
    "DirectFormulation",
    "Formulation",
    "FormulationError",
    "FormulationInfo",
    "MilpFormulation",
    "UnknownFormulation",
    "formulation_names",
    "get_formulation",
]
