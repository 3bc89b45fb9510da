"""heading: turn to a compass heading.

| parameter | type | meaning |
| --- | --- | --- |
| heading | N, E, S or W | the heading to face |

Needs thrusters and the IMU. Expanded into the turns from the heading it starts with.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from auvplan.mission.primitives.planned import PlannedPrimitive
from auvplan.mission.primitives.steering import steer_heading
from auvplan.world.grid import Cell, heading_index

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission


@dataclass(kw_only=True)
class Heading(PlannedPrimitive):
    name: ClassVar[str] = "heading"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "imu")
    required: ClassVar[tuple[str, ...]] = ("heading",)

    heading: str | None = None

    def targets(self, cell: Cell, mission: Mission) -> list[Cell]:
        return [cell]

    def _steer(self, cell: Cell, heading: int, target: Cell) -> int | None:
        assert self.heading is not None
        return steer_heading(heading, heading_index(self.heading))
