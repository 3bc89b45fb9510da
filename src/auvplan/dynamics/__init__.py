"""The continuous vehicle: 4-DOF manoeuvring model, thrusters, energy (docs/dynamics.md).

Imports point down only: this package uses numpy, scipy, numba, pydantic and
``auvplan.errors``, and nothing else of auvplan.
"""

from auvplan.dynamics.model import Nav, VehicleModel, wrap_angle
from auvplan.dynamics.params import DOF_NAMES, Dof4, DynamicsSpec, ThrusterSpec
from auvplan.dynamics.thrusters import (
    MaxSpeeds,
    ThrustAllocator,
    damping_speed,
    max_speed,
    steady_power,
    thruster_power,
)

__all__ = [
    "DOF_NAMES",
    "Dof4",
    "DynamicsSpec",
    "MaxSpeeds",
    "Nav",
    "ThrustAllocator",
    "ThrusterSpec",
    "VehicleModel",
    "damping_speed",
    "max_speed",
    "steady_power",
    "thruster_power",
    "wrap_angle",
]
