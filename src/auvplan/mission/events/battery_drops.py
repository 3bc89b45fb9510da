"""``battery_drops``: the battery's charge becomes min(charge, ``to_wh``), a failed cell;
the battery part of the capability check notices it before the next planned step."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import Real

if TYPE_CHECKING:
    from auvplan.mission.schema import MissionFile


class BatteryDrops(EventSpec):
    kind: Literal["battery_drops"]
    to_wh: Real = Field(ge=0.0, le=1e6, description="Wh; in [0, vehicle.battery_wh]")

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        if self.to_wh > m.vehicle.battery_wh:
            problems.append(
                f"{where}.to_wh: {self.to_wh} exceeds the battery capacity {m.vehicle.battery_wh}"
            )

    def apply(self, world: EventWorld) -> EventEffect:
        """{to_wh, battery_wh}."""
        v = world.vehicle
        v.battery_wh = min(v.battery_wh, self.to_wh)
        data = {"to_wh": self.to_wh, "battery_wh": v.battery_wh}
        return EventEffect(f"battery dropped to {self.to_wh} Wh", data)
