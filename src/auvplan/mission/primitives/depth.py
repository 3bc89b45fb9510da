"""depth: climb or dive to a depth.

| parameter | type | meaning |
| --- | --- | --- |
| z | cell index | the depth to reach (0: the surface) |

Needs thrusters and the pressure sensor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from auvplan.mission.primitives.planned import PlannedPrimitive
from auvplan.world.grid import Cell

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission


@dataclass(kw_only=True)
class Depth(PlannedPrimitive):
    name: ClassVar[str] = "depth"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "pressure_sensor")
    required: ClassVar[tuple[str, ...]] = ("z",)

    z: int | None = None

    def targets(self, cell: Cell, mission: Mission) -> list[Cell]:
        if self.z is None:
            return super().targets(cell, mission)
        return [(cell[0], cell[1], int(self.z))]
