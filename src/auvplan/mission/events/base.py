"""What every scripted event is: a strict spec with one trigger, a cross-field check and
an effect (docs/missions.md, "Events").

An event kind is one module of this package defining a subclass of :class:`EventSpec`
(its ``kind`` a Literal of the names it answers to, its further keys as pydantic fields),
and one line in registry.py. The schema's ``Event`` union is built from the registry, the
simulator and the Gymnasium environments fire every kind through :func:`apply_event`.

The effect of a spec, ``apply(world)``, changes the :class:`EventWorld`: the ground truth
(what the world now is) and the vehicle's state (what the vehicle itself notices at once:
a capability lost, the battery's charge, a thruster's health); it returns an
:class:`EventEffect`, a sentence for people and the same facts as plain data for the run
log. A kind whose effect goes on after it fired (a ramp) also defines ``sense(world)``,
which every step calls for every kind of the registry (:func:`sense_conditions`).

Imports: pydantic and mission/fields.py at module level; the truth, the vehicle and the
dynamics only inside the effects (importing the schema stays light).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pydantic import Field, model_validator

from auvplan.mission.fields import MAX_STEPS, Box, Int, _Strict

if TYPE_CHECKING:
    from auvplan.mission.fields import CurrentSpec
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import MissionFile
    from auvplan.vehicle import VehicleState
    from auvplan.world.truth import WorldTruth

Inside = Callable[[Any, str], None]
"""The geometry check's ``inside(point, where)``: appends a problem when the point is
outside the world."""


@dataclass(frozen=True)
class EventEffect:
    """What an event did: a sentence for people and the same facts as fields."""

    detail: str
    data: dict[str, Any]


@dataclass
class EventWorld:
    """What an event's effect may change, and when it fires.

    `truth` and `vehicle` as the stepper holds them; `mission` the mission run; `step` the
    step it fires at and `time_s` the simulated time then (grid: step · Δt; continuous:
    the model's clock). `new_flows` collects the currents an effect started (the
    continuous stepper adds each to its ocean as a velocity field)."""

    truth: WorldTruth
    vehicle: VehicleState
    mission: Mission
    step: int
    time_s: float
    new_flows: list[CurrentSpec] = field(default_factory=list)


class EventSpec(_Strict):
    """The trigger every event has: exactly one of ``at_step`` and ``on_enter``."""

    kind: str
    at_step: Int | None = Field(
        default=None, ge=0, le=MAX_STEPS, description="an int in [0, max_steps)"
    )
    on_enter: Box | None = None

    @model_validator(mode="after")
    def _trigger(self) -> EventSpec:
        if (self.at_step is None) == (self.on_enter is None):
            raise ValueError("an event needs exactly one trigger: at_step or on_enter")
        return self

    # ------------------------------------------------------------------ the protocol
    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        """Cross-field checks beyond the trigger's (appended to `problems`, each naming
        `where` and the field); the default has none."""

    def blocked_cells(self) -> int:
        """Cells the event blocks (the schema's bound on all obstacles); 0 by default."""
        return 0

    def apply(self, world: EventWorld) -> EventEffect:
        """Change the world as the event says (module docstring)."""
        raise NotImplementedError(f"event {self.kind!r} has no effect")

    @classmethod
    def sense(cls, world: EventWorld) -> None:
        """Every step, after the events due fired: what the vehicle keeps noticing of the
        kind's lasting effect. The default: nothing."""
