"""The mission executive: action selector, capability check and status monitor (fig. 4.4).

The executive runs a plan primitive by primitive, each through the primitives' one protocol
(mission/primitives/base.py): ``check`` before it starts (does the vehicle still have what
it needs; is there battery to do it and still surface with the reserve), then ``start``,
and each step ``done`` or ``step``; before each action, whether the next cell is free as
far as the world model knows. After each step the status monitor compares the outcome with
what the plan expected. A failed check or a deviation calls on the mission's task
(tasks/), which replans with the mission adapter from the current state and world model;
when no plan can still achieve the mission, the executive runs emergencySurface and the
mission ends as aborted. With replanning off (the no-replanner baseline) a deviation is met
by the primitive steering back in closed loop, and a primitive that cannot be completed
ends the mission as failed, after an emergency surface.

The executive knows no primitive and no mission kind by name: what differs between them is
in their classes.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.record import ReplanRecord
from auvplan.control.surfacing import SurfaceGuide
from auvplan.following import evade, evade_belief, nominal_cell
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import (
    Decision,
    Plan,
    PlannedStep,
    Primitive,
    SurfacingGuide,
    TargetTracker,
    make_primitive,
)
from auvplan.mission.primitives.initialize_vehicle import InitializeVehicle
from auvplan.tasks import Task, make_task
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import HEADING_NAMES, Cell, action_effect
from auvplan.world.model import WorldModel

__all__ = ["Decision", "Executive", "Failure", "MissionStatus", "StepOutcomeLike"]


class _MoveLike(Protocol):
    @property
    def pushed(self) -> Cell | None: ...
    @property
    def blocked(self) -> bool: ...


class StepOutcomeLike(Protocol):
    """What the status monitor reads of a step (sim/stepper.py StepOutcome): the cell it
    started from, the move (the drift felt, a contact), how much of a push the drift is,
    and the stepper's judgement whether the plan's expectation was reached."""

    @property
    def origin(self) -> Cell: ...
    @property
    def move(self) -> _MoveLike: ...
    @property
    def reached(self) -> bool: ...
    @property
    def push_strength(self) -> float: ...
    @property
    def note(self) -> str: ...
    @property
    def blocked_cell(self) -> Cell | None: ...


MAX_REPLANS_PER_STEP = 3
MAX_DECISION_PASSES = 64


@dataclass
class MissionStatus:
    outcome: str | None = None
    reason: str = ""
    notes: list[tuple[int, str]] = field(default_factory=list)


@dataclass(frozen=True)
class Failure:
    """A flagged failure: its cause, and whether it is final (nothing can still achieve the
    mission: it ends as failed and the vehicle surfaces) rather than a cause to replan."""

    cause: str
    final: bool = False


class _StepContext:
    """What the running primitive sees of the executive this step (primitives.Context)."""

    def __init__(self, executive: Executive, model: WorldModel, step: int) -> None:
        self._ex = executive
        self.model = model
        self.step = step

    @property
    def mission(self) -> Mission:
        return self._ex.mission

    @property
    def tracker(self) -> TargetTracker | None:
        return self._ex.task.tracker

    @property
    def surfacing(self) -> SurfacingGuide:
        return self._ex.surfacing

    def fail(self, cause: str, final: bool = False) -> None:
        self._ex.pending = Failure(cause, final)

    def note(self, text: str) -> None:
        self._ex.status.notes.append((self.step, text))

    def stop_plan(self) -> None:
        ex = self._ex
        ex.plan = Plan(ex.plan.primitives[: ex.index + 1], ex.plan.source)

    def avoid_target(self, vehicle: VehicleState, action: int) -> int:
        belief = self.model.whale_belief
        if belief is not None and belief.started:
            return evade_belief(vehicle, belief, action, self.mission.grid.contains)
        whale = self.model.predicted_whale(self.step)
        if whale is None:
            return action
        return evade(vehicle, whale, action, self.mission.grid.contains)


class Executive:
    """Runs a plan on a vehicle; asks the mission's task for a new one when the plan breaks.

    What it reports (read by the simulator; nothing else writes it): `plan`, `current`,
    `status`, `ended`, `timed_out`, `emergency`, `adapter_calls`, `phase` and the `task`.
    """

    def __init__(self, mission: Mission, adapter: MissionAdapter, replan: bool) -> None:
        self.mission = mission
        self.adapter = adapter
        self.replan_enabled = replan
        self.plan = Plan([])
        self.index = 0
        self.pending: Failure | None = None
        self.status = MissionStatus()
        self.adapter_calls: list[ReplanRecord] = []
        self.emergency = False
        self.ended = False
        self.timed_out = False
        self.surfacing = SurfaceGuide()
        self.task: Task = make_task(mission, adapter, self._record)
        self._started = False
        self._failures = 0
        self._plan_speed = 1.0  # the speed factor the plan was made for

    # ------------------------------------------------------------------ plans
    def set_plan(self, plan: Plan, vehicle: VehicleState) -> None:
        prims = list(plan.primitives)
        if vehicle.mode == Mode.OFF and not any(isinstance(p, InitializeVehicle) for p in prims):
            prims.insert(0, InitializeVehicle())
        self.plan = Plan(prims, plan.source)
        self.index = 0
        self._started = False
        self._plan_speed = vehicle.speed_factor

    def initial_plan(self, vehicle: VehicleState, model: WorldModel, step: int) -> None:
        """The operator's plan, else the task's (`plan: auto`)."""
        plan = self.mission.operator_plan()
        if plan is not None:
            self.set_plan(plan, vehicle)
            return
        made = self.task.initial_plan(vehicle, model, step)
        if made.plan is None:
            self._emergency(f"emergency surface: {made.reason}", "aborted")
        else:
            self.set_plan(made.plan, vehicle)

    def _record(self, record: ReplanRecord, kind: str) -> None:
        self.adapter_calls.append(replace(record, kind=kind))

    @property
    def phase(self) -> int | None:
        """The mission's progress, as the task measures it (None: the kind has none)."""
        return self.task.phase

    # ------------------------------------------------------------------ decisions
    @property
    def current(self) -> Primitive | None:
        return self.plan.primitives[self.index] if self.index < len(self.plan.primitives) else None

    def decide(self, vehicle: VehicleState, model: WorldModel, step: int) -> Decision:
        """The action selector: the next simple action, after the capability check.

        Each pass either returns an action, or changes the executive's state (a primitive
        done, a failure flagged, a new plan, an emergency surface, the end). A step makes at
        most MAX_DECISION_PASSES passes; the replanner is called at most
        MAX_REPLANS_PER_STEP times before an emergency surface; a failure of the emergency
        surface itself ends the mission. So a decision always comes.
        """
        self._failures = 0
        ctx = _StepContext(self, model, step)
        for _ in range(MAX_DECISION_PASSES):
            if self.pending is not None:
                self._resolve(self.pending, vehicle, model, step)
            prim = self.current
            if self.ended or prim is None:
                return Decision(None, "", end=True)
            decision = self._try(prim, vehicle, model, ctx)
            if decision is not None:
                return decision
        self._end(f"the executive found no executable action in {MAX_DECISION_PASSES} passes")
        return Decision(None, "", end=True)

    def _resolve(
        self, failure: Failure, vehicle: VehicleState, model: WorldModel, step: int
    ) -> None:
        """Handle a flagged failure: replan, or surface, or end a failed emergency surface."""
        self.pending = None
        self._failures += 1
        if self.emergency:
            self._end(f"the emergency surface did not reach the surface: {failure.cause}")
        elif self._failures > MAX_REPLANS_PER_STEP:
            cause = f"{failure.cause}; replanning gave no executable plan "
            cause += f"{self._failures - 1} times"
            self._emergency(f"emergency surface: {cause}", "aborted")
        else:
            self._handle_failure(failure, vehicle, model, step)

    def _try(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, ctx: _StepContext
    ) -> Decision | None:
        """One pass of the action selector on the current primitive: the decision to act on,
        or None when the pass changed the state instead."""
        if not self._started:
            problem = prim.check(vehicle, ctx)
            if problem is not None:
                self.pending = Failure(problem)
                return None
            self._started = True
            prim.start(vehicle, ctx)
        if prim.done(vehicle, ctx):
            self._advance()
            return None
        decision = prim.step(vehicle, ctx)
        if decision.action is None:  # the primitive failed: handle it on the next pass
            if self.pending is None:
                self.pending = Failure(f"{prim.describe()} failed")
            return None
        if decision.expected is not None and (problem := prim.battery_short(vehicle, ctx)):
            self.pending = Failure(problem)
            return None
        if self.next_cell_blocked(decision, vehicle, model):
            self.pending = Failure(
                f"capability check failed for {prim.describe()}: the next cell is known "
                "to be blocked"
            )
            return None
        return decision

    def _end(self, why: str) -> None:
        """End the mission where it is; the reason keeps what led here and adds `why`."""
        self.ended = True
        if self.status.outcome is None:
            self.status.outcome = "aborted"
        self.status.reason = f"{self.status.reason}; {why}" if self.status.reason else why

    def _advance(self) -> None:
        self.index += 1
        self._started = False

    # ------------------------------------------------------------------ checks
    def next_cell_blocked(
        self, decision: Decision, vehicle: VehicleState, model: WorldModel
    ) -> bool:
        if decision.action is None:
            return False
        nxt = nominal_cell(vehicle.cell, vehicle.heading, decision.action)
        return nxt != vehicle.cell and nxt in model.blocked

    def plan_blocked(self, model: WorldModel) -> bool:
        """Does the rest of the plan pass through a cell the model now knows is blocked?"""
        prim = self.current
        rest = list(prim.remaining()) if prim is not None and self._started else []
        for later in self.plan.primitives[self.index + 1 :]:
            rest += list(later.steps or [])
        return any(s.cell in model.blocked for s in rest)

    # ------------------------------------------------------------------ status monitor
    def perceived(self, model: WorldModel, new_obstacles: bool) -> None:
        """New sonar contacts: replan if the rest of the plan runs into them."""
        if new_obstacles and not self.emergency and self.plan_blocked(model):
            self.pending = Failure("obstacle detected on the planned path by the imaging sonar")

    def observed_target(self, model: WorldModel, step: int, seen: bool) -> None:
        """The camera looked for the target (`seen`: it perceived it); the world model has
        taken the observation in."""
        self.task.observed(model, step, seen)

    def monitor(
        self,
        decision: Decision,
        outcome: StepOutcomeLike,
        vehicle: VehicleState,
        model: WorldModel,
    ) -> None:
        """The status monitor: read the step's outcome (did it reach the plan's
        expectation? the stepper judges: sim/stepper.py), update the world model with the
        drift felt, an obstacle touched (`contact`: the move was refused by something solid,
        the cell it aimed at is blocked) and the mission progress, and flag what needs a
        replan."""
        origin = outcome.origin
        pushed = outcome.move.pushed
        contact = outcome.move.blocked
        model.feel_current(origin, vehicle.cell, pushed, outcome.push_strength)
        if contact and outcome.blocked_cell is not None:
            model.add_blocked({outcome.blocked_cell})
        prim = self.current
        self.task.progress(vehicle, prim)
        if self.emergency:
            return
        exp = decision.expected
        missing = [c for c in prim.needs if not vehicle.has(c)] if prim is not None else []
        if exp is not None and not outcome.reached:
            cause = self._deviation_cause(exp, decision, origin, vehicle, pushed)
            if outcome.note:
                cause += f" ({outcome.note})"
            if missing and self._started:  # both at once: the replan hears both
                cause += f"; {vehicle.failed_text(missing)}"
            if self.replan_enabled:
                self.pending = Failure(cause)
            elif prim is not None:
                prim.on_deviation()
        if prim is not None and self._started and self.pending is None:
            if missing:
                self.pending = Failure(
                    f"capability check failed for {prim.describe()}: {vehicle.failed_text(missing)}"
                )
            elif exp is not None and self.replan_enabled and self._speed_changed(vehicle):
                self.pending = Failure(
                    f"the thrusters left give {vehicle.speed_factor:.0%} of the cruise speed: "
                    "replan with the reduced speed"
                )

    def _speed_changed(self, vehicle: VehicleState) -> bool:
        """A planned step runs on a plan made for another speed factor (a thruster lost or
        regained thrust): its energies and durations no longer hold."""
        return abs(vehicle.speed_factor - self._plan_speed) > 1e-9

    @staticmethod
    def _deviation_cause(
        exp: PlannedStep,
        decision: Decision,
        origin: Cell,
        vehicle: VehicleState,
        pushed: Cell | None,
    ) -> str:
        where = f"expected {list(exp.cell)} {HEADING_NAMES[exp.heading]}, reached"
        where += f" {list(vehicle.cell)} {vehicle.heading_name}"
        if pushed is not None:
            return f"deviation: {where}, drift {list(pushed)} felt"
        assert decision.action is not None
        delta, _ = action_effect(decision.action, vehicle.heading)
        nominal = tuple(origin[i] + int(delta[i]) for i in range(3))
        if nominal == vehicle.cell:
            return (
                f"world model corrected: no drift at {list(origin)}, where a current was "
                f"believed ({where})"
            )
        return f"deviation: {where}"

    def _handle_failure(
        self, failure: Failure, vehicle: VehicleState, model: WorldModel, step: int
    ) -> None:
        cause = failure.cause
        if self.emergency:
            return
        if self.task.finished:  # nothing is left to plan: only the way up remains
            self._surface_now(step, f"{cause}; {self.task.finished_text}: surfacing")
            return
        if not self.replan_enabled:
            self._emergency(f"{cause}; no replanner, emergency surface", "failed")
            return
        if failure.final:  # the mission cannot be achieved: end it, surface
            self.status.outcome, self.status.reason = "failed", cause
            self.plan = Plan([make_primitive("surface")], "executive")
            self.index, self._started = 0, False
            return
        made = self.task.recover(cause, vehicle, model, step)
        if made.plan is None:
            self._emergency(f"emergency surface: {made.reason}", "aborted")
            return
        self.set_plan(made.plan, vehicle)

    def _surface_now(self, step: int, note: str) -> None:
        """Surface in closed loop, keeping the outcome the mission has earned so far."""
        self.status.notes.append((step, note))
        self._begin_emergency_surface()

    def mission_timed_out(self, step: int, max_steps: int) -> None:
        """max_steps is reached: the mission ends here, and the vehicle surfaces in closed
        loop (the outcome, decided at the end, says that max_steps was reached)."""
        if self.ended:
            return
        self.timed_out = True
        what = "the final surface" if self.task.finished or self.emergency else "the mission"
        self._surface_now(step, f"max_steps ({max_steps}) reached during {what}: surfacing")

    def _emergency(self, reason: str, outcome: str) -> None:
        self.status.outcome = outcome
        self.status.reason = reason
        self._begin_emergency_surface()

    def _begin_emergency_surface(self) -> None:
        """The plan becomes emergencySurface alone. A failure still pending belongs to the
        plan given up (a deviation on the step max_steps was reached at), not to the
        surfacing, so it is dropped: only the surfacing's own failures end it."""
        self.emergency = True
        self.pending = None
        self.plan = Plan([make_primitive("emergencySurface")], "executive")
        self.index = 0
        self._started = False
