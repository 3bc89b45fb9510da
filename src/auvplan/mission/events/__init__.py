"""Scripted events of a mission file: when they are due and what they do to the world.

One module a kind (current_appears.py, obstacle_appears.py, sensor_fails.py: camera,
sonar and capability failures, battery_drops.py, thruster_fails.py,
visibility_changes.py), each with its spec and its effect (base.py: the protocol),
listed in registry.py; the schema's ``Event`` union is built from the registry. Both the
simulator and the Gymnasium environments fire events through these functions, so a fault
means the same thing wherever a mission runs.
"""

from __future__ import annotations

from collections.abc import Sequence

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld
from auvplan.mission.events.current_appears import current_fields
from auvplan.mission.events.registry import EVENT_KINDS, EVENT_SPECS
from auvplan.world.grid import Cell

__all__ = [
    "EVENT_KINDS",
    "EVENT_SPECS",
    "EventEffect",
    "EventSpec",
    "EventWorld",
    "apply_event",
    "current_fields",
    "due_events",
    "sense_conditions",
]


def due_events(events: Sequence[EventSpec], fired: set[int], step: int, cell: Cell) -> list[int]:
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


def apply_event(ev: EventSpec, world: EventWorld) -> EventEffect:
    """Change the truth or the vehicle as the event says (its kind's module)."""
    return ev.apply(world)


def sense_conditions(world: EventWorld) -> None:
    """What the vehicle keeps noticing of lasting effects, each step (every kind's
    ``sense``: the water's visibility, say)."""
    for spec in EVENT_SPECS:
        spec.sense(world)
