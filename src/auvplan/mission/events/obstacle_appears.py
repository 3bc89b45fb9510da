"""``obstacle_appears``: the box's cells (but the vehicle's own) become blocked, a dropped
container say; the imaging sonar detects them within its range."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import Box

if TYPE_CHECKING:
    from auvplan.mission.schema import MissionFile


class ObstacleAppears(EventSpec):
    kind: Literal["obstacle_appears"]
    obstacle: Box

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        inside(self.obstacle.lo, f"{where}.obstacle.lo")
        inside(self.obstacle.hi, f"{where}.obstacle.hi")

    def blocked_cells(self) -> int:
        return self.obstacle.volume

    def apply(self, world: EventWorld) -> EventEffect:
        """{lo, hi, except: the vehicle's cell, left free}."""
        from auvplan.world.objects import Obstacle

        truth, vehicle = world.truth, world.vehicle
        ob = Obstacle(self.obstacle.lo, self.obstacle.hi)
        truth.blocked.update(c for c in ob.cells if c != vehicle.cell)
        truth.obstacles.append(ob)
        data = {"lo": list(ob.lo), "hi": list(ob.hi), "except": [list(vehicle.cell)]}
        return EventEffect(f"obstacle {list(ob.lo)}..{list(ob.hi)}", data)
