"""The closed loop: executive over the simulated ground truth, with scripted events.

Each step: fire the events due; sensors perceive the truth and update the world model; the
executive selects an action (capability check included); the world stepper applies it on
the truth (the move, any current's push, the energy: sim/stepper.py's WorldStepper, the
same function the Gymnasium environments step with, or, with ``dynamics: continuous``,
sim/continuous.py's ContinuousStepper, picked by ``make_stepper`` from the mission); the
status monitor reads the stepper's judgement of the outcome against the plan.
The run ends when the plan is exhausted, the vehicle surfaces after an emergency, the
battery dies, or `max_steps` is reached. Everything is written to a :class:`RunLog`.

The simulator talks to the executive through its methods (`initial_plan`, `decide`,
`perceived`, `observed_target`, `monitor`, `mission_timed_out`) and reads what it reports;
it knows no mission kind: the mission's task (tasks/) judges the outcome and writes its
section of the log.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from auvplan.adapter.adapter import MissionAdapter, ProgressFactory
from auvplan.executive import Decision, Executive
from auvplan.mission.events import current_fields
from auvplan.mission.mission import Mission, current_from_spec
from auvplan.sim.log import EventRecord, RunLog, SceneInfo, StepRecord
from auvplan.sim.stepper import Stepper, make_stepper
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import ACTION_NAMES
from auvplan.world.model import WorldModel
from auvplan.world.truth import WorldTruth


class Simulation:
    """One mission run. Build it, call `run()`, read the returned RunLog."""

    def __init__(
        self,
        mission: Mission,
        replan: bool | None = None,
        seed: int | None = None,
        learning_progress: ProgressFactory | None = None,
        adapter: MissionAdapter | None = None,
    ):
        """`adapter`: the mission adapter the executive asks for plans (default: a fresh
        MissionAdapter; auvplan.ros.sim_bridge passes one that asks a ROS node)."""
        self.mission = mission
        self.seed = mission.spec.seed if seed is None else seed
        self.replan = mission.spec.adapter.replan if replan is None else replan
        self.rng = np.random.default_rng(self.seed)
        self.stepper: Stepper = make_stepper(mission)
        self.truth: WorldTruth = self.stepper.truth
        self.model: WorldModel = mission.new_world_model(self.seed)
        self.vehicle: VehicleState = mission.new_vehicle()
        self.adapter = adapter or MissionAdapter(
            mission, seed=self.seed, learning_progress=learning_progress, replans=self.replan
        )
        self.executive = Executive(mission, self.adapter, self.replan)
        self._target_seen = False
        self.log = RunLog(
            scenario=mission.name,
            mission_type=mission.kind,
            seed=self.seed,
            replanner=self.replan,
            battery_start_wh=self.vehicle.battery_wh,
            trajectory=[self.vehicle.cell],
            scene=self._scene(),
            dynamics=mission.spec.dynamics,
        )

    # ------------------------------------------------------------------ main loop
    def run(self) -> RunLog:
        """Run the mission to its end: the plan is done, the mission ended, the battery is
        dead, or max_steps is reached. At max_steps the mission ends and the vehicle
        surfaces in closed loop, within surfacing_allowance() more steps."""
        self._perceive(0)
        self.executive.initial_plan(self.vehicle, self.model, 0)
        self.log.plan = self.executive.plan.describe()
        max_steps = self.mission.spec.max_steps
        step = self._loop(0, max_steps)
        if step >= max_steps and self._underway():
            self.executive.mission_timed_out(step, max_steps)
            step = self._loop(step, step + self.surfacing_allowance())
        self._finish(step)
        return self.log

    def surfacing_allowance(self) -> int:
        """Steps the vehicle may take to surface after max_steps: twice the world's
        depth, width and length together (room to climb around what blocks the way up)."""
        return 2 * sum(self.mission.spec.world.size)

    def _underway(self) -> bool:
        v = self.vehicle
        return v.battery_wh > 0.0 and v.cell[2] > 0 and not self.executive.ended

    def _loop(self, step: int, stop: int) -> int:
        """Step the closed loop from `step` until `stop` or the end; the step reached."""
        while step < stop:
            self._fire_events(step)
            self._perceive(step)
            decision = self.executive.decide(self.vehicle, self.model, step)
            if decision.end or decision.action is None:
                break
            self._act(decision, step)
            step += 1
            if self.vehicle.battery_wh <= 0.0:
                break
        return step

    def _act(self, decision: Decision, step: int) -> None:
        v = self.vehicle
        assert decision.action is not None
        done = self.stepper.move(v, decision.action, step, self.rng, decision.expected)
        outcome = done.move
        self.log.energy_used_wh += done.energy_wh
        self.log.duration_s += done.duration_s
        self.log.trajectory.append(v.cell)
        self.executive.monitor(decision, done, v, self.model)
        self.log.step_records.append(
            StepRecord(
                step=step,
                primitive=decision.primitive,
                action=ACTION_NAMES[decision.action],
                cell=v.cell,
                heading=v.heading_name,
                battery_wh=round(v.battery_wh, 6),
                energy_wh=round(done.energy_wh, 6),
                pushed=outcome.pushed,
                whale_cell=self.truth.whale_cell(step + 1),
                contact=outcome.blocked,
                phase=self.executive.phase,
            )
        )

    # ------------------------------------------------------------------ perception
    def _perceive(self, step: int) -> None:
        v = self.vehicle
        sonar = self.mission.sonar
        if sonar is not None and v.has("imaging_sonar"):
            seen = self.stepper.sonar_contacts(sonar, v)
            fresh = sorted(c for c in seen if c not in self.model.blocked)
            new = self.model.add_blocked(fresh)
            if new:
                self.log.events.append(
                    EventRecord(
                        step,
                        "perception",
                        f"imaging sonar detected {len(seen)} blocked cells",
                        {"sensor": "imaging_sonar", "blocked": [list(c) for c in fresh]},
                    )
                )
            self.executive.perceived(self.model, new)
        camera = self.mission.camera
        whale = self.truth.whale_cell(step)
        if camera is None or whale is None or not v.has("camera"):
            return
        detected = self.stepper.sees_target(camera, v, whale, self.rng)
        if detected:
            if not self._target_seen:
                self._target_seen = True
                self.log.events.append(
                    EventRecord(
                        step,
                        "perception",
                        f"whale perceived at {list(whale)}",
                        {"sensor": "camera", "whale": list(whale)},
                    )
                )
            if self.log.step_records:
                self.log.step_records[-1].whale_perceived = True
        if v.camera_range_factor != 1.0:  # the range the vehicle believes, in turbid water
            camera = replace(camera, range_cells=camera.range_cells * v.camera_range_factor)
        self.model.observe_whale(camera, v.cell, v.heading, whale if detected else None, step)
        self.executive.observed_target(self.model, step, detected)

    # ------------------------------------------------------------------ events
    def _fire_events(self, step: int) -> None:
        for e in self.stepper.fire_events(step, self.vehicle):
            self.log.events.append(EventRecord(step, e.kind, e.effect.detail, e.effect.data))

    # ------------------------------------------------------------------ results
    def _finish(self, step: int) -> None:
        log, ex, v = self.log, self.executive, self.vehicle
        log.steps = step
        log.max_steps = self.mission.spec.max_steps
        log.samples = list(self.stepper.samples)
        camera = self.mission.camera
        if log.dynamics == "continuous" and camera is not None:
            log.camera = {
                "range_m": camera.range_cells * self.mission.frame.cell_size_m,
                "fov_deg": camera.fov_deg,
            }
        log.surfaced = v.cell[2] == 0
        log.adapter_calls = list(ex.adapter_calls)
        log.plan = log.plan or ex.plan.describe()
        log.final_plan = ex.plan.describe()
        log.events.extend(EventRecord(s, "alarm", text) for s, text in ex.status.notes)
        log.events.sort(key=lambda e: e.step)
        if v.cell[2] == 0 and v.mode == Mode.RUNNING:
            v.mode = Mode.SURFACED
        outcome, reason = self._outcome(step)
        log.outcome, log.reason = outcome, reason  # type: ignore[assignment]
        ex.task.summarize(log, self.truth)

    def _outcome(self, step: int) -> tuple[str, str]:
        """The outcome and its reason. A run ends safely at the surface; one that ends
        below it says why (battery, no way up, the surfacing allowance), and a mission
        that did its task but could not surface is failed, not completed."""
        v = self.vehicle
        if v.battery_wh <= 0.0:
            before = f" ({self.executive.status.reason})" if self.executive.status.reason else ""
            return "failed", f"battery exhausted at step {step}, at {list(v.cell)}{before}"
        outcome, reason = self._task_outcome(step)
        if v.cell[2] == 0:
            return outcome, reason
        if self.executive.ended:  # the executive's reason already says why it stopped
            return ("failed" if outcome == "completed" else outcome), reason
        if self.executive.timed_out:
            reason += (
                f"; the vehicle did not reach the surface in the {self.surfacing_allowance()} "
                f"steps allowed after max_steps, it is at {list(v.cell)}"
            )
        else:
            reason += f"; the run ended below the surface, at {list(v.cell)}"
        return ("failed" if outcome == "completed" else outcome), reason

    def _task_outcome(self, step: int) -> tuple[str, str]:
        """What became of the task, and the reason; it names max_steps when that ended it."""
        outcome, reason = self._task_result(step)
        if self.executive.timed_out and "max_steps" not in reason:
            reason += f"; max_steps ({self.mission.spec.max_steps}) reached while surfacing"
        return outcome, reason

    def _task_result(self, step: int) -> tuple[str, str]:
        ex = self.executive
        if ex.status.outcome is not None:
            return ex.status.outcome, ex.status.reason
        return ex.task.outcome(self.log, ex.timed_out)

    def final_scene(self) -> SceneInfo:
        """The scene as it ended: currents and obstacles that appeared during the run too,
        each with the step it appeared (see SceneInfo)."""
        scene = self._scene()
        for e in self.log.events:
            if e.kind == "current_appears":
                scene.currents.append({**e.data["current"], "step": e.step})
            elif e.kind == "obstacle_appears":
                scene.obstacle_boxes.append({**e.data, "step": e.step})
        scene.obstacles = sorted(self.truth.blocked)
        return scene

    def _scene(self) -> SceneInfo:
        """The scene at the start: charted obstacles and the currents there from the start."""
        m = self.mission
        spec = m.spec
        currents = [
            {**current_fields(current_from_spec(c), c.speed_mps), "step": None}
            for c in spec.currents
        ]
        boxes = [
            {"lo": list(b.lo), "hi": list(b.hi), "except": [], "step": None}
            for b in spec.world.obstacles
        ]
        return SceneInfo(
            size=spec.world.size,
            start=spec.world.start,
            pipeline=m.pipeline.cells if m.pipeline else [],
            currents=currents,
            obstacles=sorted(self.truth.blocked),
            area=m.area,
            start_heading=spec.world.start_heading,
            obstacle_boxes=boxes,
        )


def run_mission(
    mission: Mission,
    replan: bool | None = None,
    seed: int | None = None,
    learning_progress: ProgressFactory | None = None,
    dynamics: str | None = None,
) -> RunLog:
    """Run one mission to its end and return the log. `learning_progress` makes a progress
    callback for each learning run of the adapter (a progress bar, say); `dynamics`
    ("grid" or "continuous") overrides the mission file's."""
    mission = mission.with_dynamics(dynamics)
    sim = Simulation(mission, replan=replan, seed=seed, learning_progress=learning_progress)
    log = sim.run()
    log.scene = sim.final_scene()
    return log
