"""Trajectory refinement by SCA, under its old name: the code lives in
:mod:`uavbench.formulations.refinement`, split by concern (conic solvers, discretisation, pass
physics, the convex pass model, initial trajectories, the SCA loop, routes). This module re-exports
its public names so that ``from uavbench.formulations.sca import refine_route`` keeps working."""

from __future__ import annotations

from uavbench.formulations.refinement.conic import (
    CONIC_SOLVERS,
    SOLVER_OPTIONS,
    ConicSolverInfo,
    conic_solver_info,
    conic_solver_table,
)
from uavbench.formulations.refinement.discretisation import Discretisation, resample_trajectory
from uavbench.formulations.refinement.errors import DiscretisationTooShort, RefinementError
from uavbench.formulations.refinement.initial import (
    INITIALS,
    initial_fly_hover,
    initial_straight,
    initial_tuned,
    initial_v_path,
)
from uavbench.formulations.refinement.loop import PassResult, SCAIteration, SCAOptions, refine_pass
from uavbench.formulations.refinement.pass_model import SCHEMES, PassModel, clear_model_cache, get_model
from uavbench.formulations.refinement.physics import MBIT
from uavbench.formulations.refinement.route import RouteRefinement, pass_specs, refine_route

__all__ = [
    "CONIC_SOLVERS",
    "INITIALS",
    "MBIT",
    "SCHEMES",
    "SOLVER_OPTIONS",
    "ConicSolverInfo",
    "Discretisation",
    "DiscretisationTooShort",
    "PassModel",
    "PassResult",
    "RefinementError",
    "RouteRefinement",
    "SCAIteration",
    "SCAOptions",
    "clear_model_cache",
    "conic_solver_info",
    "conic_solver_table",
    "get_model",
    "initial_fly_hover",
    "initial_straight",
    "initial_tuned",
    "initial_v_path",
    "pass_specs",
    "refine_pass",
    "refine_route",
    "resample_trajectory",
]
