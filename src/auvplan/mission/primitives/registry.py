"""The primitives by name: a new primitive is one module and one line here."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from auvplan.errors import AuvplanError
from auvplan.mission.primitives.alarm import Alarm
from auvplan.mission.primitives.base import PlannedStep, Primitive
from auvplan.mission.primitives.depth import Depth
from auvplan.mission.primitives.emergency_surface import EmergencySurface
from auvplan.mission.primitives.follow_target import FollowTarget
from auvplan.mission.primitives.goto import Goto
from auvplan.mission.primitives.heading import Heading
from auvplan.mission.primitives.hover import Hover
from auvplan.mission.primitives.initialize_vehicle import InitializeVehicle
from auvplan.mission.primitives.plan_ahead import PlanAhead
from auvplan.mission.primitives.stop_vehicle import StopVehicle
from auvplan.mission.primitives.surface import Surface
from auvplan.mission.primitives.track_pipeline import TrackPipeline
from auvplan.mission.primitives.wait_for_target import WaitForTarget

if TYPE_CHECKING:
    from auvplan.mission.schema import PrimitiveSpec

PRIMITIVES: dict[str, type[Primitive]] = {
    cls.name: cls
    for cls in (
        InitializeVehicle,
        Heading,
        Depth,
        Goto,
        TrackPipeline,
        WaitForTarget,
        FollowTarget,
        Hover,
        Surface,
        EmergencySurface,
        StopVehicle,
        Alarm,
        PlanAhead,
    )
}
"""Every primitive class by its name (thesis 4.2, after JUNIOR 2014), in the order the
mission file's schema lists them."""


def primitive_class(name: str) -> type[Primitive]:
    """The class of primitive `name`; AuvplanError naming the known ones otherwise."""
    try:
        return PRIMITIVES[name]
    except KeyError:
        known = ", ".join(PRIMITIVES)
        raise AuvplanError(f"unknown primitive {name!r} (known: {known})") from None


def make_primitive(
    name: str,
    params: dict[str, Any] | None = None,
    steps: list[PlannedStep] | None = None,
    sensor: str | None = None,
    closed_loop: bool = False,
) -> Primitive:
    """A primitive by name: its parameters as a mission file names them, its planned
    expansion `steps` (the adapter's), its sensor and whether it steers in closed loop.
    A parameter it does not take raises AuvplanError naming both."""
    prim = primitive_class(name)(steps=steps, sensor=sensor, closed_loop=closed_loop)
    prim.params = dict(params or {})
    return prim


def primitive_from_spec(spec: PrimitiveSpec) -> Primitive:
    """The primitive of one entry of an operator's plan (mission file `plan`)."""
    return primitive_class(spec.primitive).from_spec(spec)
