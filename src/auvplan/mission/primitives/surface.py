"""surface: climb to the surface (z = 0), in closed loop on the world model's map.

No parameters. Needs thrusters and the pressure sensor. Each step the surfacing guidance
(control/surfacing.py) gives the next move of the cheapest known way up, found again from
where the vehicle is, so a current's push or an obstacle found overhead changes the way.
The energy check never stops the way up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Decision, Primitive
from auvplan.vehicle import VehicleState


@dataclass(kw_only=True)
class Surface(Primitive):
    name: ClassVar[str] = "surface"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "pressure_sensor")

    def energy_problem(self, vehicle: VehicleState, ctx: Context) -> str | None:
        return None

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        return vehicle.cell[2] == 0

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        guidance = ctx.surfacing.action(ctx.model, vehicle.cell, vehicle.heading)
        if guidance.action is None:
            ctx.fail(f"{self.describe()} failed: {guidance.reason}")
        return Decision(guidance.action, self.describe(), None)
