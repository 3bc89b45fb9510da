"""One step of the true world: the one function that advances it, for the simulator and
the Gymnasium environments alike.

A step is, in this order (docs/architecture.md, "One simulation step"):

1. ``fire_events(step, vehicle)``: the scripted events due now (``at_step``, or
   ``on_enter`` of the vehicle's cell) change the truth or the vehicle;
2. ``move(vehicle, action, step, rng)``: the truth applies the simple action (a move out
   of the grid, into a blocked cell or into the whale's cell stays put), then the current
   at the cell the vehicle left pushes it with probability ``strength``; the battery pays
   the step's energy E(a, c) with that true current (vehicle.py's energy model).

The simulator (sim/runner.py) and the environments (gym/) call these two and nothing else
to change the truth or the vehicle's pose and battery, so a mission means the same thing
wherever it runs. A continuous vehicle replaces this stepper, not its callers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvplan.mission.events import EventEffect, apply_event, due_events
from auvplan.mission.mission import Mission
from auvplan.vehicle import EnergyModel, VehicleState
from auvplan.world.grid import Cell
from auvplan.world.truth import MoveOutcome, WorldTruth


@dataclass(frozen=True)
class StepOutcome:
    """What one step did: where the vehicle came from, the true move and its energy."""

    origin: Cell
    move: MoveOutcome
    energy_wh: float


@dataclass(frozen=True)
class FiredEvent:
    """A scripted event that fired: its index in the mission file, kind and effect."""

    index: int
    kind: str
    effect: EventEffect


@dataclass
class WorldStepper:
    """Advances one run's true world and vehicle; fresh for every run (`for_mission`)."""

    mission: Mission
    truth: WorldTruth
    energy: EnergyModel
    fired: set[int] = field(default_factory=set)

    @classmethod
    def for_mission(cls, mission: Mission) -> WorldStepper:
        """A stepper over a fresh ground truth of `mission`."""
        return cls(mission, mission.new_truth(), mission.energy)

    def fire_events(self, step: int, vehicle: VehicleState) -> list[FiredEvent]:
        """Fire the events due at `step` with the vehicle where it is; each fires once."""
        events = self.mission.spec.events
        out = []
        for i in due_events(events, self.fired, step, vehicle.cell):
            self.fired.add(i)
            out.append(FiredEvent(i, events[i].kind, apply_event(events[i], self.truth, vehicle)))
        return out

    def move(
        self, vehicle: VehicleState, action: int, step: int, rng: np.random.Generator
    ) -> StepOutcome:
        """Apply `action` on the truth, move the vehicle and pay the step's energy."""
        origin = vehicle.cell
        cur = self.truth.current_at(origin)
        outcome = self.truth.move(origin, vehicle.heading, action, step, rng)
        energy = float(
            self.energy.step_energy(
                action,
                vehicle.heading,
                None if cur is None else np.asarray(cur.direction),
                0.0 if cur is None else cur.strength,
            )
        )
        vehicle.cell, vehicle.heading = outcome.cell, outcome.heading
        vehicle.battery_wh = max(0.0, vehicle.battery_wh - energy)
        return StepOutcome(origin, outcome, energy)
