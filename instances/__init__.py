"""Instances: physics, generators, the file format, and the independent solution checker."""

from uavbench.instances.evaluation import Evaluation, SolutionError, Trips, Weights, evaluate
from uavbench.instances.instance import Instance, InstanceError, PhysicalLayout, make_instance
from uavbench.instances.physics import NAMED_SPEEDS_MPS, RotorcraftPower, UAVParams

__all__ = [
    "NAMED_SPEEDS_MPS",
    "Evaluation",
    "Instance",
    "InstanceError",
    "PhysicalLayout",
    "RotorcraftPower",
    "SolutionError",
    "Trips",
    "UAVParams",
    "Weights",
    "evaluate",
    "make_instance",
]
