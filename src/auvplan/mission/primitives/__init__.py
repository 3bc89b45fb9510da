"""Mission primitives (thesis 4.2, after JUNIOR 2014) as objects, and plans made of them.

One class a primitive, one module each, all in :data:`PRIMITIVES` (registry.py); a new
primitive is one module and one line there. Each class declares its typed parameters, the
capabilities it needs and the mission kinds it belongs in, and runs through one protocol
(`check`, `start`, `done`, `step`: base.py) with a context from the executive.

| primitive | parameters | needs | effect |
| --- | --- | --- | --- |
| initializeVehicle |  |  | power on: mode running |
| heading | heading | thrusters, imu | turn to a compass heading |
| depth | z | thrusters, pressure_sensor | climb or dive to depth z |
| goto | x, y (or to) | thrusters, imu | go to <x, y> at this depth |
| trackPipeline | to_index (or to); sensor | thrusters, imu, the sensor | follow the pipeline |
| waitForTarget | steps (timeout) | camera | hold until the whale is seen |
| followTarget |  | thrusters, imu, camera | follow the whale |
| hover | steps | thrusters | hold station |
| surface |  | thrusters, pressure_sensor | climb to z = 0 |
| emergencySurface |  | (none: it must always run) | climb to z = 0, end mission |
| stopVehicle |  |  | stop: mode stopped |
| alarm |  |  | report failed capabilities |
| planAhead |  |  | ask the adapter for the next stretch of the route |
"""

from auvplan.mission.primitives.base import (
    Context,
    Decision,
    Plan,
    PlannedStep,
    Primitive,
    SurfacingGuide,
    TargetTracker,
)
from auvplan.mission.primitives.registry import (
    PRIMITIVES,
    make_primitive,
    primitive_class,
    primitive_from_spec,
)
from auvplan.mission.primitives.steering import steer, steer_heading

__all__ = [
    "PRIMITIVES",
    "Context",
    "Decision",
    "Plan",
    "PlannedStep",
    "Primitive",
    "SurfacingGuide",
    "TargetTracker",
    "make_primitive",
    "primitive_class",
    "primitive_from_spec",
    "steer",
    "steer_heading",
]
