"""One step of the true world: the one function that advances it, for the simulator and
the Gymnasium environments alike.

A step is, in this order (docs/architecture.md, "One simulation step"):

1. ``fire_events(step, vehicle)``: the scripted events due now (``at_step``, or
   ``on_enter`` of the vehicle's cell) change the truth or the vehicle, then the vehicle
   senses what lasts (mission/events/: the water's visibility);
2. ``move(vehicle, action, step, rng)``: the truth applies the simple action (a move out
   of the grid, into a blocked cell or into the whale's cell stays put), then the current
   at the cell the vehicle left pushes it with probability ``strength``; the battery pays
   the step's energy E(a, c) with that true current (vehicle.py's energy model). After a
   ``thruster_fails`` event whose thrusters left give only the speed factor f < 1
   (``VehicleState.speed_factor``), a forward move still reaches its cell but takes
   Δt / f and pays E_f(forward, c), its hotel load over that longer time: the adapter's
   ``move_energy`` (adapter/pipeline.py), the same slowed move the continuous vehicle flies
   and the planner plans with, so the replan a thruster loss asks for plans the grid's
   own energy.

The simulator (sim/runner.py) and the environments (gym/) call these two and nothing else
to change the truth or the vehicle's pose and battery, so a mission means the same thing
wherever it runs. A continuous vehicle replaces this stepper, not its callers: the
:class:`Stepper` protocol is what both offer, and :func:`make_stepper` picks one by the
mission's ``dynamics`` from ``STEPPERS`` (grid: this module's :class:`WorldStepper`;
continuous: sim/continuous.py's ``ContinuousStepper``).

The step's outcome (:class:`StepOutcome`) carries the status monitor's judgement,
``reached``: did the step reach the state the plan expected? On the grid that is the
cell and the heading the plan expected, exactly; in metres the stepper judges it by the
manoeuvre's cross-track error and along-track progress (sim/continuous.py). The executive
reads the judgement and has one rule for both.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from auvplan.adapter.pipeline import move_energy
from auvplan.mission.events import (
    EventEffect,
    EventWorld,
    apply_event,
    due_events,
    sense_conditions,
)
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import PlannedStep
from auvplan.vehicle import EnergyModel, VehicleState
from auvplan.world.grid import Cell, SimpleAction, action_effect
from auvplan.world.perception import Camera, ImagingSonar
from auvplan.world.truth import MoveOutcome, WorldTruth


@dataclass(frozen=True)
class StepOutcome:
    """What one step did: where the vehicle came from, the true move and its energy.

    `duration_s`: the simulated time the step took; `reached`: whether the step reached
    what the plan expected (module docstring); `cross_track_m`, `along_track_m`: the
    manoeuvre's errors in metres (0 on the grid); `push_strength`: how much of a push the
    felt drift `move.pushed` is, in [0, 1] (the grid's push is a whole one; in metres the
    speed felt, sim/continuous.py); `note`: the judgement's figures, for the log."""

    origin: Cell
    move: MoveOutcome
    energy_wh: float
    duration_s: float = 0.0
    reached: bool = True
    cross_track_m: float = 0.0
    along_track_m: float = 0.0
    push_strength: float = 1.0
    note: str = ""
    blocked_cell: Cell | None = None


@dataclass(frozen=True)
class FiredEvent:
    """A scripted event that fired: its index in the mission file, kind and effect."""

    index: int
    kind: str
    effect: EventEffect


class Stepper(Protocol):
    """What the simulator asks of a world stepper (grid or continuous)."""

    mission: Mission
    truth: WorldTruth

    def fire_events(self, step: int, vehicle: VehicleState) -> list[FiredEvent]: ...

    def move(
        self,
        vehicle: VehicleState,
        action: int,
        step: int,
        rng: np.random.Generator,
        expected: PlannedStep | None = None,
    ) -> StepOutcome: ...

    def sees_target(
        self, camera: Camera, vehicle: VehicleState, target: Cell | None, rng: np.random.Generator
    ) -> bool: ...

    def sonar_contacts(self, sonar: ImagingSonar, vehicle: VehicleState) -> set[Cell]: ...

    @property
    def duration_s(self) -> float: ...

    @property
    def samples(self) -> list[dict[str, Any]]: ...


#: The steppers by the mission file's ``dynamics``: "module:class", imported on first use.
STEPPERS: dict[str, str] = {
    "grid": "auvplan.sim.stepper:WorldStepper",
    "continuous": "auvplan.sim.continuous:ContinuousStepper",
}


def make_stepper(mission: Mission) -> Stepper:
    """A fresh stepper of the mission's ``dynamics`` (``STEPPERS``)."""
    module, name = STEPPERS[mission.spec.dynamics].split(":")
    cls = getattr(importlib.import_module(module), name)
    stepper: Stepper = cls.for_mission(mission)
    return stepper


def nominal_cell(cell: Cell, heading: int, action: int) -> Cell:
    """The cell `action` aims at from `cell` facing `heading` (still water)."""
    delta, _ = action_effect(action, heading)
    return (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))


@dataclass
class WorldStepper:
    """Advances one run's true world and vehicle; fresh for every run (`for_mission`)."""

    mission: Mission
    truth: WorldTruth
    energy: EnergyModel
    fired: set[int] = field(default_factory=set)
    steps: int = 0
    samples: list[dict[str, Any]] = field(default_factory=list)  # none on the grid
    slowed_s: float = 0.0  # the extra seconds slowed forward moves took

    @classmethod
    def for_mission(cls, mission: Mission) -> WorldStepper:
        """A stepper over a fresh ground truth of `mission`."""
        return cls(mission, mission.new_truth(), mission.energy)

    def fire_events(self, step: int, vehicle: VehicleState) -> list[FiredEvent]:
        """Fire the events due at `step` with the vehicle where it is; each fires once."""
        events = self.mission.spec.events
        world = EventWorld(self.truth, vehicle, self.mission, step, self.duration_s)
        out = []
        for i in due_events(events, self.fired, step, vehicle.cell):
            self.fired.add(i)
            out.append(FiredEvent(i, events[i].kind, apply_event(events[i], world)))
        sense_conditions(world)
        return out

    @property
    def duration_s(self) -> float:
        """Simulated time so far: steps · step_seconds, plus what slowed forward moves took
        beyond that (step_seconds / f each: module docstring)."""
        return self.steps * self.energy.step_seconds + self.slowed_s

    def sees_target(
        self, camera: Camera, vehicle: VehicleState, target: Cell | None, rng: np.random.Generator
    ) -> bool:
        """One look of the camera at the target from the vehicle's cell and heading, its
        range scaled by the water's visibility (``visibility_changes``)."""
        k = self.truth.visibility.factor(self.duration_s)
        if k != 1.0:
            camera = replace(camera, range_cells=camera.range_cells * k)
        return camera.perceive(vehicle.cell, vehicle.heading, target, rng)

    def sonar_contacts(self, sonar: ImagingSonar, vehicle: VehicleState) -> set[Cell]:
        """The blocked cells the imaging sonar detects from the vehicle's cell (Chebyshev
        range, world/perception.py)."""
        return sonar.detect(vehicle.cell, self.truth.blocked)

    def move(
        self,
        vehicle: VehicleState,
        action: int,
        step: int,
        rng: np.random.Generator,
        expected: PlannedStep | None = None,
    ) -> StepOutcome:
        """Apply `action` on the truth, move the vehicle and pay the step's energy; the
        plan's expectation is reached when the cell and heading are the expected ones."""
        origin = vehicle.cell
        cur = self.truth.current_at(origin)
        outcome = self.truth.move(origin, vehicle.heading, action, step, rng)
        f = vehicle.speed_factor
        energy = float(
            move_energy(
                self.energy,
                action,
                vehicle.heading,
                None if cur is None else np.asarray(cur.direction),
                0.0 if cur is None else cur.strength,
                f,
            )
        )
        seconds = self.energy.step_seconds
        if action == SimpleAction.FORWARD and 0.0 < f < 1.0:
            seconds /= f
        vehicle.cell, vehicle.heading = outcome.cell, outcome.heading
        vehicle.battery_wh = max(0.0, vehicle.battery_wh - energy)
        self.steps += 1
        self.slowed_s += seconds - self.energy.step_seconds
        reached = expected is None or (
            expected.cell == outcome.cell and expected.heading == outcome.heading
        )
        aimed = None
        if outcome.blocked:
            aimed = nominal_cell(origin, vehicle.heading, action)
        return StepOutcome(origin, outcome, energy, seconds, reached, blocked_cell=aimed)
