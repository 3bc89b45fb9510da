"""initializeVehicle: power the vehicle on (mode running). Instant, no parameters.

The executive puts one at the head of a plan for a vehicle that is off.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Primitive
from auvplan.vehicle import Mode, VehicleState


@dataclass(kw_only=True)
class InitializeVehicle(Primitive):
    name: ClassVar[str] = "initializeVehicle"
    runs_when_off: ClassVar[bool] = True

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        vehicle.mode = Mode.RUNNING
