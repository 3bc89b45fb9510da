"""emergencySurface: the way up when the mission cannot go on; the mission then ends.

No parameters and no capability check: it must always run. It climbs as surface does
(closed loop on the world model's map). When it fails too, the mission ends where it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context
from auvplan.mission.primitives.surface import Surface
from auvplan.vehicle import VehicleState


@dataclass(kw_only=True)
class EmergencySurface(Surface):
    name: ClassVar[str] = "emergencySurface"
    base_needs: ClassVar[tuple[str, ...]] = ()

    def check(self, vehicle: VehicleState, ctx: Context) -> str | None:
        return None
