"""``current_appears``: a new sea current starts (it takes precedence over older ones where
they overlap); the vehicle notices only its drift, through the status monitor."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import CurrentSpec

if TYPE_CHECKING:
    from auvplan.mission.schema import MissionFile
    from auvplan.world.objects import Current


class CurrentAppears(EventSpec):
    kind: Literal["current_appears"]
    current: CurrentSpec

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        inside(self.current.lo, f"{where}.current.lo")
        inside(self.current.hi, f"{where}.current.hi")

    def apply(self, world: EventWorld) -> EventEffect:
        """The truth's current, and (continuous) a flow of the ocean: {current: {lo, hi,
        direction, strength, name, speed_mps if given}}."""
        from auvplan.mission.mission import current_from_spec

        cur = current_from_spec(self.current)
        world.truth.add_current(cur)
        world.new_flows.append(self.current)
        detail = (
            f"{cur.name} {list(cur.lo)}..{list(cur.hi)} towards {self.current.direction}, "
            f"strength {cur.strength}"
        )
        return EventEffect(detail, {"current": current_fields(cur, self.current.speed_mps)})


def current_fields(cur: Current, speed_mps: float | None = None) -> dict[str, Any]:
    """A current as plain data: {lo, hi, direction, strength, name}, and its `speed_mps`
    when the mission file gives one (the continuous flow's speed)."""
    fields: dict[str, Any] = {
        "lo": list(cur.lo),
        "hi": list(cur.hi),
        "direction": list(cur.direction),
        "strength": cur.strength,
        "name": cur.name,
    }
    if speed_mps is not None:
        fields["speed_mps"] = speed_mps
    return fields
