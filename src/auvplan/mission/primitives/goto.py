"""goto: go to <x, y> at the depth it starts at (or to the cell `to`).

| parameter | type | meaning |
| --- | --- | --- |
| x, y | cell indices | where to go, at this depth (an operator's plan) |
| to | cell | the cell to reach (the adapter's plans and the return to the start) |

Needs thrusters and the IMU. With `closed_loop` it steers to `to` step by step, away from
the whale when it comes near (the whale mission's return to the start).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from auvplan.mission.primitives.planned import PlannedPrimitive
from auvplan.world.grid import Cell

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission


@dataclass(kw_only=True)
class Goto(PlannedPrimitive):
    name: ClassVar[str] = "goto"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "imu")
    required: ClassVar[tuple[str, ...]] = ("x", "y")

    x: int | None = None
    y: int | None = None
    to: Cell | None = None

    def targets(self, cell: Cell, mission: Mission) -> list[Cell]:
        if self.target is not None or self.x is None or self.y is None:
            return super().targets(cell, mission)
        return [(int(self.x), int(self.y), cell[2])]
