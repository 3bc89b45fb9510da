"""Scripted events of a mission file: when they are due and what they do to the world.

Both the simulator and the Gymnasium environments fire events through these functions, so
a fault means the same thing wherever a mission runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from auvplan.mission.mission import current_from_spec
from auvplan.mission.schema import BatteryDrops, CurrentAppears, Event, ObstacleAppears, SensorFails
from auvplan.vehicle import VehicleState
from auvplan.world.grid import Cell
from auvplan.world.objects import Current, Obstacle
from auvplan.world.truth import WorldTruth

SENSOR_OF = {"camera_fails": "camera", "sonar_fails": "imaging_sonar"}


def due_events(events: Sequence[Event], fired: set[int], step: int, cell: Cell) -> list[int]:
    """Indices of the events not fired yet that are due: at this step, or on entering a box
    the vehicle is now in."""
    due = []
    for i, ev in enumerate(events):
        if i in fired:
            continue
        if ev.at_step is not None and ev.at_step != step:
            continue
        box = ev.on_enter
        if box is not None and not all(box.lo[a] <= cell[a] <= box.hi[a] for a in range(3)):
            continue
        due.append(i)
    return due


@dataclass(frozen=True)
class EventEffect:
    """What an event did: a sentence for people and the same facts as fields."""

    detail: str
    data: dict[str, Any]


def apply_event(ev: Event, truth: WorldTruth, vehicle: VehicleState) -> EventEffect:
    """Change the truth or the vehicle as the event says.

    The fields of the effect: current_appears {current: {lo, hi, direction, strength,
    name}}; obstacle_appears {lo, hi, except: the vehicle's cell, left free};
    camera/sonar/capability_fails {capability}; battery_drops {to_wh, battery_wh}.
    """
    if isinstance(ev, CurrentAppears):
        cur = current_from_spec(ev.current)
        truth.add_current(cur)
        detail = (
            f"{cur.name} {list(cur.lo)}..{list(cur.hi)} towards {ev.current.direction}, "
            f"strength {cur.strength}"
        )
        return EventEffect(detail, {"current": current_fields(cur)})
    if isinstance(ev, ObstacleAppears):
        ob = Obstacle(ev.obstacle.lo, ev.obstacle.hi)
        truth.blocked.update(c for c in ob.cells if c != vehicle.cell)
        truth.obstacles.append(ob)
        data = {"lo": list(ob.lo), "hi": list(ob.hi), "except": [list(vehicle.cell)]}
        return EventEffect(f"obstacle {list(ob.lo)}..{list(ob.hi)}", data)
    if isinstance(ev, SensorFails):
        cap = SENSOR_OF.get(ev.kind, ev.capability)
        assert cap is not None  # validated: capability_fails names its capability
        vehicle.capabilities[cap] = False
        return EventEffect(f"{cap} failed", {"capability": cap})
    if isinstance(ev, BatteryDrops):
        vehicle.battery_wh = min(vehicle.battery_wh, ev.to_wh)
        data = {"to_wh": ev.to_wh, "battery_wh": vehicle.battery_wh}
        return EventEffect(f"battery dropped to {ev.to_wh} Wh", data)
    raise TypeError(f"unknown event {ev!r}")


def current_fields(cur: Current) -> dict[str, Any]:
    """A current as plain data: {lo, hi, direction, strength, name}."""
    return {
        "lo": list(cur.lo),
        "hi": list(cur.hi),
        "direction": list(cur.direction),
        "strength": cur.strength,
        "name": cur.name,
    }
