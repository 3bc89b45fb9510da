"""Scripted events of a mission file: when they are due and what they do to the world.

Both the simulator and the Gymnasium environments fire events through these functions, so
a fault means the same thing wherever a mission runs.
"""

from __future__ import annotations

from collections.abc import Sequence

from auvplan.mission.mission import current_from_spec
from auvplan.mission.schema import BatteryDrops, CurrentAppears, Event, ObstacleAppears, SensorFails
from auvplan.vehicle import VehicleState
from auvplan.world.grid import Cell
from auvplan.world.objects import Obstacle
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


def apply_event(ev: Event, truth: WorldTruth, vehicle: VehicleState) -> str:
    """Change the truth or the vehicle as the event says; a sentence describing it."""
    if isinstance(ev, CurrentAppears):
        cur = current_from_spec(ev.current)
        truth.add_current(cur)
        return (
            f"{cur.name} {list(cur.lo)}..{list(cur.hi)} towards {ev.current.direction}, "
            f"strength {cur.strength}"
        )
    if isinstance(ev, ObstacleAppears):
        ob = Obstacle(ev.obstacle.lo, ev.obstacle.hi)
        truth.blocked.update(c for c in ob.cells if c != vehicle.cell)
        truth.obstacles.append(ob)
        return f"obstacle {list(ob.lo)}..{list(ob.hi)}"
    if isinstance(ev, SensorFails):
        cap = SENSOR_OF.get(ev.kind, ev.capability)
        assert cap is not None  # validated: capability_fails names its capability
        vehicle.capabilities[cap] = False
        return f"{cap} failed"
    if isinstance(ev, BatteryDrops):
        vehicle.battery_wh = min(vehicle.battery_wh, ev.to_wh)
        return f"battery dropped to {ev.to_wh} Wh"
    raise TypeError(f"unknown event {ev!r}")
