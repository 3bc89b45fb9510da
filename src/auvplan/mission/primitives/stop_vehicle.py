"""stopVehicle: stop the vehicle (mode stopped); the plan ends here. Instant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Primitive
from auvplan.vehicle import Mode, VehicleState


@dataclass(kw_only=True)
class StopVehicle(Primitive):
    name: ClassVar[str] = "stopVehicle"
    runs_when_off: ClassVar[bool] = True

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        vehicle.mode = Mode.STOPPED
        ctx.stop_plan()
