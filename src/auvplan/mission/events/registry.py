"""The event kinds: a new kind is one module of this package and one line here."""

from __future__ import annotations

from auvplan.mission.events.base import EventSpec
from auvplan.mission.events.battery_drops import BatteryDrops
from auvplan.mission.events.current_appears import CurrentAppears
from auvplan.mission.events.obstacle_appears import ObstacleAppears
from auvplan.mission.events.sensor_fails import SensorFails
from auvplan.mission.events.thruster_fails import ThrusterFails
from auvplan.mission.events.visibility_changes import VisibilityChanges

EVENT_SPECS: tuple[type[EventSpec], ...] = (
    CurrentAppears,
    ObstacleAppears,
    SensorFails,
    BatteryDrops,
    ThrusterFails,
    VisibilityChanges,
)
"""Every event spec, in the order the schema's union lists them."""


def kind_names(spec: type[EventSpec]) -> tuple[str, ...]:
    """The `kind` values a spec answers to (its Literal's arguments)."""
    ann = spec.model_fields["kind"].annotation
    return tuple(getattr(ann, "__args__", ()))


EVENT_KINDS: dict[str, type[EventSpec]] = {
    name: spec for spec in EVENT_SPECS for name in kind_names(spec)
}
"""The spec of every event kind, by the `kind` a mission file gives."""
