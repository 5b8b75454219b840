"""Formulations: each builds a solver-neutral model (or solves directly), looked up by name.

Other installed packages add formulations through the ``uavbench.formulations`` entry-point group
(:mod:`uavbench.formulations.plugins`); a plugin that fails to load raises :class:`FormulationError`
with one line.
"""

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
from uavbench.formulations.plugins import FORMULATION_GROUP, PluginError, load_plugin, plugin_paths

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
        return f"unknown formulation {self.args[0]!r}: choose one of {', '.join(formulation_names())}"


def _plugins() -> dict[str, str]:
    """The entry-point formulations whose names no built-in formulation takes."""
    return {name: path for name, path in plugin_paths(FORMULATION_GROUP).items() if name not in FORMULATION_PATHS}


def formulation_names() -> list[str]:
    """The built-in formulations, then those of installed plugins."""
    return [*FORMULATION_PATHS, *_plugins()]


def get_formulation(name: str) -> Formulation:
    if name in FORMULATION_PATHS:
        module_name, class_name = FORMULATION_PATHS[name].split(":")
        formulation: Formulation = getattr(importlib.import_module(module_name), class_name)()
        return formulation
    path = _plugins().get(name)
    if path is None:
        raise UnknownFormulation(name)
    try:
        cls = load_plugin(FORMULATION_GROUP, name, path)
    except PluginError as exc:
        raise FormulationError(str(exc)) from None
    if not (isinstance(cls, type) and issubclass(cls, MilpFormulation | DirectFormulation | DecompositionFormulation)):
        raise FormulationError(f"plugin {name!r} ({FORMULATION_GROUP} = {path!r}) is not a formulation class")
    try:
        plugin: Formulation = cls()
    except Exception as exc:  # the plugin's constructor
        text = f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
        raise FormulationError(f"plugin {name!r} ({FORMULATION_GROUP} = {path!r}) failed to start: {text}") from None
    return plugin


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
