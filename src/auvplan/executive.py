"""The mission executive: action selector, capability check and status monitor (fig. 4.4).

The executive runs a plan primitive by primitive. Before a primitive starts, and before each
of its steps, the capability check asks: does the vehicle still have what the primitive
needs; is there battery to do it and still surface with the reserve; is the next cell free
as far as the world model knows? After each step the status monitor compares the outcome
with what the plan expected. A failed check or a deviation calls the mission adapter, which
replans from the current state and world model; when no plan can still achieve the mission,
the executive runs emergencySurface and the mission ends as aborted. With replanning off
(the no-replanner baseline) a deviation is met by steering back in closed loop, and a
primitive that cannot be completed ends the mission as failed, after an emergency surface.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvplan.adapter.adapter import MissionAdapter, ReplanResult
from auvplan.adapter.pipeline import advance_phase
from auvplan.adapter.record import ReplanRecord
from auvplan.control.surfacing import SurfaceGuide
from auvplan.following import Decision, evade, nominal_cell
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, PlannedStep, Primitive, steer, steer_heading
from auvplan.trackers import make_tracker
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import (
    HEADING_NAMES,
    Cell,
    SimpleAction,
    action_effect,
    chebyshev,
    heading_index,
)
from auvplan.world.model import WorldModel

INSTANT = ("initializeVehicle", "alarm", "stopVehicle")
SURFACING = ("surface", "emergencySurface")  # closed loop on the world model's map
STEERED = (*SURFACING, "waitForTarget", "followTarget", "hover")  # no planned expansion
MAX_REPLANS_PER_STEP = 3
MAX_DECISION_PASSES = 64


@dataclass
class MissionStatus:
    outcome: str | None = None
    reason: str = ""
    notes: list[tuple[int, str]] = field(default_factory=list)


def expand(prim: Primitive, cell: Cell, heading: int, mission: Mission) -> list[PlannedStep]:
    """Steps of a closed-loop primitive from (cell, heading), simulated in still water."""
    targets = _targets(prim, cell, mission)
    steps: list[PlannedStep] = []
    want_h = heading_index(str(prim.params["heading"])) if prim.name == "heading" else None
    limit = 4 * sum(mission.grid.shape)
    for target in targets:
        while len(steps) < limit * len(targets):
            a = steer(cell, heading, target) if want_h is None else steer_heading(heading, want_h)
            if a is None:
                break
            delta, new_h = action_effect(a, heading)
            nxt = (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))
            cell = nxt if mission.grid.contains(nxt) else cell
            heading = int(new_h)
            steps.append(PlannedStep(a, cell, heading))
    return steps


def _targets(prim: Primitive, cell: Cell, mission: Mission) -> list[Cell]:
    p = prim.params
    if prim.target is not None and prim.steps:
        return [prim.steps[-1].cell]
    if prim.target is not None:
        return [prim.target]
    if prim.name == "goto":
        return [(int(p["x"]), int(p["y"]), cell[2])]  # type: ignore[call-overload]
    if prim.name == "depth":
        return [(cell[0], cell[1], int(p["z"]))]  # type: ignore[call-overload]
    if prim.name == "trackPipeline" and mission.pipeline is not None:
        cells = mission.pipeline.cells
        end = p.get("to_index")
        end_i = len(cells) - 1 if end is None else int(end)  # type: ignore[call-overload]
        start_i = int(np.argmin([max(abs(c[i] - cell[i]) for i in range(3)) for c in cells]))
        return cells[start_i : end_i + 1] if start_i <= end_i else [cells[end_i]]
    if prim.name == "heading":
        return [cell]
    return []


class Executive:
    """Runs a plan on a vehicle; asks the adapter for a new one when the plan breaks."""

    def __init__(self, mission: Mission, adapter: MissionAdapter, replan: bool) -> None:
        self.mission = mission
        self.adapter = adapter
        self.replan_enabled = replan
        self.plan = Plan([])
        self.index = 0
        self.pending: str | None = None
        self.status = MissionStatus()
        self.replans: list[ReplanRecord] = []
        self.phase = 0
        self.sensor: str | None = None
        self.emergency = False
        self._steps: list[PlannedStep] = []
        self._cursor = 0
        self._started = False
        self._deviated = False
        self._recovering = 0
        self._taken = 0
        self._limit = 0
        self._failures = 0
        self.ended = False
        self.timed_out = False
        self.surfacing = SurfaceGuide()
        self.whale = make_tracker(mission, adapter, self.replans.append)

    # ------------------------------------------------------------------ plans
    def set_plan(self, plan: Plan, vehicle: VehicleState) -> None:
        prims = list(plan.primitives)
        if vehicle.mode == Mode.OFF and not any(p.name == "initializeVehicle" for p in prims):
            prims.insert(0, Primitive("initializeVehicle"))
        self.plan = Plan(prims, plan.source)
        self.index = 0
        self._started = False

    def initial_plan(self, vehicle: VehicleState, model: WorldModel, step: int) -> None:
        plan = self.mission.operator_plan()
        if plan is not None:
            self.set_plan(plan, vehicle)
            return
        if self.mission.kind == "whale_tracking":
            self.set_plan(self._whale_plan(), vehicle)
            return
        result = self.adapter.replan_pipeline(model, vehicle, self.phase, "initial plan", step)
        self._record(result)
        if result.plan is None:
            self._emergency(f"emergency surface: {result.reason}", "aborted")
        else:
            self.sensor = result.sensor
            self.set_plan(result.plan, vehicle)

    def _whale_plan(self) -> Plan:
        m = self.mission.spec
        start = m.world.start
        wait = getattr(m.mission, "wait_timeout", 80)
        return Plan(
            [
                Primitive("initializeVehicle"),
                Primitive("waitForTarget", {"steps": wait}),
                Primitive("followTarget"),
                Primitive("goto", {"to": start}, closed_loop=True),
                Primitive("surface"),
            ],
            source="adapter",
        )

    def _record(self, result: ReplanResult) -> None:
        self.replans.append(result.record)

    def remaining_plan(self) -> list[str]:
        return self.plan.describe()[self.index :]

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
        for _ in range(MAX_DECISION_PASSES):
            if self.pending is not None:
                self._resolve(self.pending, vehicle, model, step)
            prim = self.current
            if self.ended or prim is None:
                return Decision(None, "", end=True)
            decision = self._try(prim, vehicle, model, step)
            if decision is not None:
                return decision
        self._end(f"the executive found no executable action in {MAX_DECISION_PASSES} passes")
        return Decision(None, "", end=True)

    def _resolve(self, cause: str, vehicle: VehicleState, model: WorldModel, step: int) -> None:
        """Handle a flagged failure: replan, or surface, or end a failed emergency surface."""
        self.pending = None
        self._failures += 1
        if self.emergency:
            self._end(f"the emergency surface did not reach the surface: {cause}")
        elif self._failures > MAX_REPLANS_PER_STEP:
            cause = f"{cause}; replanning gave no executable plan {self._failures - 1} times"
            self._emergency(f"emergency surface: {cause}", "aborted")
        else:
            self._handle_failure(cause, vehicle, model, step)

    def _try(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None:
        """One pass of the action selector on the current primitive: the decision to act on,
        or None when the pass changed the state instead."""
        if not self._started:
            problem = self.check_capabilities(prim, vehicle, model)
            if problem is not None:
                self.pending = problem
                return None
            self._start(prim, vehicle)
            if prim.name in INSTANT:
                self._instant(prim, vehicle, step)
                self._advance()
                return None
        decision = self._next_step(prim, vehicle, model, step)
        if decision is None:
            self._advance()
            return None
        if decision.action is None:  # the primitive failed: handle it on the next pass
            if self.pending is None:
                self.pending = self.whale.failure or f"{prim.describe()} failed"
            return None
        if decision.expected is not None and (problem := self._battery_short(prim, vehicle)):
            self.pending = problem
            return None
        if self.next_cell_blocked(decision, vehicle, model):
            self.pending = (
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

    def _start(self, prim: Primitive, vehicle: VehicleState) -> None:
        self._started = True
        self._deviated = False
        self._recovering = 0
        self._taken = 0
        self._cursor = 0
        if prim.steps is not None:
            self._steps = list(prim.steps)
        elif prim.closed_loop or prim.name in STEERED:
            self._steps = []
        else:
            self._steps = expand(prim, vehicle.cell, vehicle.heading, self.mission)

    def _advance(self) -> None:
        self.index += 1
        self._started = False

    def _instant(self, prim: Primitive, vehicle: VehicleState, step: int) -> None:
        if prim.name == "initializeVehicle":
            vehicle.mode = Mode.RUNNING
        elif prim.name == "alarm":
            failed = vehicle.failed_capabilities()
            self.status.notes.append(
                (step, "alarm: " + (", ".join(failed) + " failed" if failed else "all ok"))
            )
        elif prim.name == "stopVehicle":
            vehicle.mode = Mode.STOPPED
            self.plan = Plan(self.plan.primitives[: self.index + 1], self.plan.source)

    def _next_step(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None:
        if prim.name == "waitForTarget":
            return self.whale.wait(prim, model, self._taken_inc())
        if prim.name == "followTarget":
            return self.whale.follow(prim, vehicle, model, step)
        if prim.name in SURFACING:
            return self._surface_step(prim, vehicle, model)
        if prim.closed_loop:
            return self._closed_loop(prim, vehicle, model, step)
        if prim.name == "hover":
            if self._taken >= int(prim.params.get("steps") or 1):  # type: ignore[call-overload]
                return None
            self._taken += 1
            return Decision(int(SimpleAction.HOVER), prim.describe(), None)
        if self._deviated:
            return self._recover(prim, vehicle)
        if self._cursor >= len(self._steps):
            return None
        planned = self._steps[self._cursor]
        self._cursor += 1
        self._taken += 1
        return Decision(planned.action, prim.describe(), planned)

    def _closed_loop(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None:
        """Steer to the primitive's target each step, evading the whale when its predicted
        cell is near; fail after 4 times the straight-line number of steps."""
        target = prim.target
        assert target is not None
        a = steer(vehicle.cell, vehicle.heading, target)
        if a is None:
            return None
        self._taken += 1
        if self._taken == 1:
            self._limit = 4 * (chebyshev(vehicle.cell, target) + 4)
        if self._taken > self._limit:
            self.pending = f"{prim.describe()} did not reach {list(target)} in {self._limit} steps"
            return Decision(None, prim.describe())
        if model.whale is not None:
            a = evade(vehicle, model.whale.predict(step), a, self.mission.grid.contains)
        return Decision(a, prim.describe(), None)

    def _surface_step(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel
    ) -> Decision | None:
        """surface and emergencySurface: the next move of the way up (control.surfacing),
        found again from where the vehicle is each step; done at z = 0."""
        guidance = self.surfacing.action(model, vehicle.cell, vehicle.heading)
        if guidance.action is None and not guidance.reason:
            return None
        if guidance.action is None:
            self.pending = f"{prim.describe()} failed: {guidance.reason}"
            return Decision(None, prim.describe())
        self._taken += 1
        return Decision(guidance.action, prim.describe(), None)

    def _taken_inc(self) -> int:
        self._taken += 1
        return self._taken

    def _recover(self, prim: Primitive, vehicle: VehicleState) -> Decision | None:
        """No replanner: steer back in closed loop to the planned state the vehicle missed,
        then resume the plan; give up after `patience` steps without getting there."""
        target = self._steps[self._cursor - 1]
        if vehicle.cell == target.cell and vehicle.heading == target.heading:
            self._deviated, self._recovering = False, 0
            return self._next_step(prim, vehicle, None, 0)  # type: ignore[arg-type]
        a = steer(vehicle.cell, vehicle.heading, target.cell)
        if a is None:
            a = steer_heading(vehicle.heading, target.heading)
        self._recovering += 1
        if a is None or self._recovering > self.mission.spec.adapter.patience:
            self.pending = (
                f"{prim.describe()} could not be completed: {self._recovering - 1} steps spent "
                f"steering back to {list(target.cell)} {HEADING_NAMES[target.heading]}, the "
                f"vehicle is at {list(vehicle.cell)}"
            )
            return Decision(None, prim.describe())
        return Decision(a, prim.describe(), None)

    # ------------------------------------------------------------------ checks
    def check_capabilities(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel
    ) -> str | None:
        """The capability check of figure 4.4; None when the primitive may run."""
        if prim.name == "emergencySurface":
            return None
        missing = [c for c in prim.needs if not vehicle.has(c)]
        if missing:
            return f"capability check failed for {prim.describe()}: {', '.join(missing)} failed"
        if prim.name not in INSTANT and vehicle.mode == Mode.OFF:
            return f"capability check failed for {prim.describe()}: vehicle not initialized"
        if prim.name in SURFACING:  # the energy check never stops the way up
            return None
        steps = (
            prim.steps
            if prim.steps is not None
            else expand(prim, vehicle.cell, vehicle.heading, self.mission)
        )
        need = self._energy(steps, vehicle) + self.mission.reserve_wh
        end_depth = steps[-1].cell[2] if steps else vehicle.cell[2]
        need += self.mission.energy.surface_energy(end_depth)
        if need > vehicle.battery_wh:
            return (
                f"capability check failed for {prim.describe()}: needs {need:.1f} Wh with "
                f"surfacing and reserve, {vehicle.battery_wh:.1f} Wh left"
            )
        return None

    def _battery_short(self, prim: Primitive, vehicle: VehicleState) -> str | None:
        """The battery part of the capability check, for the rest of a running primitive."""
        if prim.name in SURFACING:
            return None
        rest = self._steps[self._cursor - 1 :]
        need = self._energy(rest, vehicle) + self.mission.reserve_wh
        need += self.mission.energy.surface_energy(rest[-1].cell[2] if rest else vehicle.cell[2])
        if need <= vehicle.battery_wh:
            return None
        return (
            f"capability check failed for {prim.describe()}: the rest needs {need:.1f} Wh with "
            f"surfacing and reserve, {vehicle.battery_wh:.1f} Wh left"
        )

    def _energy(self, steps: list[PlannedStep], vehicle: VehicleState) -> float:
        if not steps:
            return 0.0
        heads = [vehicle.heading] + [s.heading for s in steps[:-1]]
        actions = np.array([s.action for s in steps])
        return float(self.mission.energy.step_energy(actions, np.array(heads)).sum())

    def next_cell_blocked(
        self, decision: Decision, vehicle: VehicleState, model: WorldModel
    ) -> bool:
        if decision.action is None:
            return False
        nxt = nominal_cell(vehicle.cell, vehicle.heading, decision.action)
        return nxt != vehicle.cell and nxt in model.blocked

    def plan_blocked(self, model: WorldModel) -> bool:
        """Does the rest of the plan pass through a cell the model now knows is blocked?"""
        rest = self._steps[self._cursor :]
        for prim in self.plan.primitives[self.index + 1 :]:
            rest = rest + list(prim.steps or [])
        return any(s.cell in model.blocked for s in rest)

    # ------------------------------------------------------------------ status monitor
    def perceived(self, model: WorldModel, new_obstacles: bool) -> None:
        """New sonar contacts: replan if the rest of the plan runs into them."""
        if new_obstacles and not self.emergency and self.plan_blocked(model):
            self.pending = "obstacle detected on the planned path by the imaging sonar"

    def monitor(
        self,
        decision: Decision,
        origin: Cell,
        vehicle: VehicleState,
        model: WorldModel,
        pushed: Cell | None,
        contact: bool = False,
    ) -> None:
        """The status monitor: compare the outcome with the plan's expectation, update the
        world model with the drift felt, an obstacle touched (`contact`: the move was refused
        by something solid, the cell it aimed at is blocked) and the mission progress, and
        flag what needs a replan."""
        model.feel_current(origin, vehicle.cell, pushed)
        if contact and decision.action is not None:
            model.add_blocked({nominal_cell(origin, vehicle.heading, decision.action)})
        if self.mission.pipeline is not None:
            levels = self.adapter.sensor_levels(vehicle)
            view = levels.view if levels is not None else -1
            self.phase = advance_phase(self.mission.pipeline, self.phase, vehicle.cell, view)
        if self.emergency:
            return
        exp = decision.expected
        if exp is not None and (exp.cell != vehicle.cell or exp.heading != vehicle.heading):
            cause = self._deviation_cause(exp, decision, origin, vehicle, pushed)
            if self.replan_enabled:
                self.pending = cause
            else:
                self._deviated = True
        prim = self.current
        if prim is not None and self._started and self.pending is None:
            missing = [c for c in prim.needs if not vehicle.has(c)]
            if missing:
                self.pending = (
                    f"capability check failed for {prim.describe()}: {', '.join(missing)} failed"
                )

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

    @property
    def pipeline_done(self) -> bool:
        p = self.mission.pipeline
        return p is not None and self.phase > len(p.segments)

    def _handle_failure(
        self, cause: str, vehicle: VehicleState, model: WorldModel, step: int
    ) -> None:
        if self.emergency:
            return
        if self.pipeline_done:  # nothing is left to plan: only the way up remains
            self._surface_now(step, f"{cause}; the pipeline is inspected: surfacing")
            return
        if not self.replan_enabled:
            self._emergency(f"{cause}; no replanner, emergency surface", "failed")
            return
        if self.whale.failure is not None:  # the whale never came: end the mission, surface
            self.status.outcome, self.status.reason = "failed", self.whale.failure
            self.plan = Plan([Primitive("surface")], "executive")
            self.index, self._started, self.whale.failure = 0, False, None
            return
        if self.mission.kind == "whale_tracking":
            self._emergency(f"emergency surface: {cause}", "aborted")
            return
        result = self.adapter.replan_pipeline(model, vehicle, self.phase, cause, step)
        self._record(result)
        if result.plan is None:
            self._emergency(f"emergency surface: {result.reason} ({cause})", "aborted")
            return
        self.sensor = result.sensor
        self.set_plan(result.plan, vehicle)

    def _surface_now(self, step: int, note: str) -> None:
        """Surface in closed loop, keeping the outcome the mission has earned so far."""
        self.status.notes.append((step, note))
        self.emergency = True
        self.plan = Plan([Primitive("emergencySurface")], "executive")
        self.index = 0
        self._started = False

    def mission_timed_out(self, step: int, max_steps: int) -> None:
        """max_steps is reached: the mission ends here, and the vehicle surfaces in closed
        loop (the outcome, decided at the end, says that max_steps was reached)."""
        if self.ended:
            return
        self.timed_out = True
        what = "the final surface" if self.pipeline_done or self.emergency else "the mission"
        self._surface_now(step, f"max_steps ({max_steps}) reached during {what}: surfacing")

    def _emergency(self, reason: str, outcome: str) -> None:
        self.emergency = True
        self.status.outcome = outcome
        self.status.reason = reason
        self.plan = Plan([Primitive("emergencySurface")], "executive")
        self.index = 0
        self._started = False
