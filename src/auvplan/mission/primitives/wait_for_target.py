"""waitForTarget: hold station until the camera perceives the target (the whale).

| parameter | type | meaning |
| --- | --- | --- |
| steps | int | how long to wait (default: the mission's `wait_timeout`) |

Needs the camera. Done when the world model holds a track of the target. When the wait
runs out, nothing can still achieve the mission: it ends as failed and the vehicle
surfaces. The tracker (`mission.tracker`, trackers.py) decides each step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Decision, Primitive
from auvplan.vehicle import VehicleState
from auvplan.world.grid import SimpleAction


@dataclass(kw_only=True)
class WaitForTarget(Primitive):
    name: ClassVar[str] = "waitForTarget"
    base_needs: ClassVar[tuple[str, ...]] = ("camera",)
    missions: ClassVar[tuple[str, ...]] = ("whale_tracking",)

    wait: int | None = field(default=None, metadata={"param": "steps"})
    _taken: int = field(default=0, init=False, compare=False, repr=False)

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        self._taken = 0

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        return ctx.model.whale is not None

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        assert ctx.tracker is not None, "waitForTarget runs in a whale-tracking mission"
        self._taken += 1
        decision = ctx.tracker.wait(self, ctx.model, self._taken)
        if decision is None:  # the tracker saw the target first
            return Decision(int(SimpleAction.HOVER), self.describe())
        if decision.action is None:
            ctx.fail(ctx.tracker.failure or f"{self.describe()} failed", final=True)
        return decision
