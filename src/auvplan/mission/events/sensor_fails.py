"""``camera_fails``, ``sonar_fails``, ``capability_fails``: a capability of the vehicle
fails (the camera, the imaging sonar, or one named); the executive's capability check
notices it as soon as a primitive that needs it runs or is about to start."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import CapabilityName

if TYPE_CHECKING:
    from auvplan.mission.schema import MissionFile

SENSOR_OF = {"camera_fails": "camera", "sonar_fails": "imaging_sonar"}
"""The capability each sensor's failure names (capability_fails names its own)."""


class SensorFails(EventSpec):
    kind: Literal["camera_fails", "sonar_fails", "capability_fails"]
    capability: CapabilityName | None = Field(
        default=None, description="capability_fails: its name, 1 to 100 characters"
    )

    @property
    def failed(self) -> str | None:
        """The capability that fails."""
        return SENSOR_OF.get(self.kind, self.capability)

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        from auvplan.mission.schema import _cut, _show, capabilities

        if self.kind == "capability_fails" and not self.capability:
            problems.append(f"{where}.capability: capability_fails needs the capability's name")
        elif self.kind == "capability_fails" and self.capability not in capabilities(m):
            names = _cut(", ".join(sorted(capabilities(m))), 300)
            problems.append(
                f"{where}.capability: the vehicle has no capability {_show(self.capability)} "
                f"(it has: {names})"
            )
        if self.kind == "camera_fails" and m.vehicle.sensors.camera is None:
            problems.append(f"{where}: camera_fails, but vehicle.sensors.camera is not fitted")
        if self.kind == "sonar_fails" and m.vehicle.sensors.imaging_sonar is None:
            problems.append(
                f"{where}: sonar_fails, but vehicle.sensors.imaging_sonar is not fitted"
            )

    def apply(self, world: EventWorld) -> EventEffect:
        """{capability}."""
        cap = self.failed
        assert cap is not None  # validated: capability_fails names its capability
        world.vehicle.capabilities[cap] = False
        world.vehicle.failure_notes.pop(cap, None)  # failed outright, whatever the water
        return EventEffect(f"{cap} failed", {"capability": cap})
