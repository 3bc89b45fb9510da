"""alarm: report the failed capabilities (or that all are working) in the run log. Instant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Primitive
from auvplan.vehicle import VehicleState


@dataclass(kw_only=True)
class Alarm(Primitive):
    name: ClassVar[str] = "alarm"
    runs_when_off: ClassVar[bool] = True

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        failed = vehicle.failed_capabilities()
        ctx.note("alarm: " + (", ".join(failed) + " failed" if failed else "all ok"))
