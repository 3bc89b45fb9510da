"""followTarget: follow the target (the whale) inside the mission area.

No parameters. Needs thrusters, the IMU and the camera. The tracker (`mission.tracker`,
trackers.py) gives each step's action, inside the mission's area and never next to where
the whale is predicted, until the track is lost or `follow_steps` are done; the tracker
decides both at once, so `done` asks it for the step and `step` returns that answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Decision, Primitive
from auvplan.vehicle import VehicleState


@dataclass(kw_only=True)
class FollowTarget(Primitive):
    name: ClassVar[str] = "followTarget"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "imu", "camera")
    missions: ClassVar[tuple[str, ...]] = ("whale_tracking",)

    _next: Decision | None = field(default=None, init=False, compare=False, repr=False)

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        assert ctx.tracker is not None, "followTarget runs in a whale-tracking mission"
        self._next = ctx.tracker.follow(self, vehicle, ctx.model, ctx.step)
        return self._next is None

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        decision, self._next = self._next, None
        assert decision is not None, "followTarget.step without done() first"
        return decision
