"""hover: hold station for a number of steps.

| parameter | type | meaning |
| --- | --- | --- |
| steps | int | how many steps (default 1) |

Needs the thrusters. Hovering expects no particular state: a current's push during a hover
is no deviation from the plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from auvplan.mission.primitives.base import (
    Context,
    Decision,
    PlannedStep,
    Primitive,
)
from auvplan.vehicle import VehicleState
from auvplan.world.grid import SimpleAction


@dataclass(kw_only=True)
class Hover(Primitive):
    name: ClassVar[str] = "hover"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters",)
    required: ClassVar[tuple[str, ...]] = ("steps",)

    hold: int | None = field(default=None, metadata={"param": "steps"})
    _taken: int = field(default=0, init=False, compare=False, repr=False)

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        self._taken = 0

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        return self._taken >= int(self.hold or 1)

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        self._taken += 1
        return Decision(int(SimpleAction.HOVER), self.describe(), None)

    def remaining(self) -> list[PlannedStep]:
        return list(self.steps or [])
