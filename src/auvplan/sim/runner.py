"""The closed loop: executive over the simulated ground truth, with scripted events.

Each step: fire the events due; sensors perceive the truth and update the world model; the
executive selects an action (capability check included); the truth applies it (and any
current's push); the battery pays its energy; the status monitor compares the outcome with
the plan. The run ends when the plan is exhausted, the vehicle surfaces after an emergency,
the battery dies, or `max_steps` is reached. Everything is written to a :class:`RunLog`.
"""

from __future__ import annotations

import numpy as np

from auvplan.adapter.adapter import MissionAdapter, ProgressFactory
from auvplan.executive import Decision, Executive
from auvplan.mission.events import apply_event, current_fields, due_events
from auvplan.mission.mission import Mission, current_from_spec
from auvplan.sim.log import EventRecord, RunLog, SceneInfo, StepRecord
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import ACTION_NAMES, Cell, chebyshev
from auvplan.world.model import WorldModel
from auvplan.world.truth import WorldTruth

BELIEF_SAMPLE_EVERY = 5
BELIEF_SAMPLE_SIZE = 40


class Simulation:
    """One mission run. Build it, call `run()`, read the returned RunLog."""

    def __init__(
        self,
        mission: Mission,
        replan: bool | None = None,
        seed: int | None = None,
        learning_progress: ProgressFactory | None = None,
    ):
        self.mission = mission
        self.seed = mission.spec.seed if seed is None else seed
        self.replan = mission.spec.adapter.replan if replan is None else replan
        self.rng = np.random.default_rng(self.seed)
        self.truth: WorldTruth = mission.new_truth()
        self.model: WorldModel = mission.new_world_model()
        self.vehicle: VehicleState = mission.new_vehicle()
        self.adapter = MissionAdapter(mission, seed=self.seed, learning_progress=learning_progress)
        self.executive = Executive(mission, self.adapter, self.replan)
        self.fired: set[int] = set()
        self.belief: list[dict[str, object]] = []
        self.inspected: dict[int, str] = {}
        self.log = RunLog(
            scenario=mission.name,
            mission_type=mission.kind,
            seed=self.seed,
            replanner=self.replan,
            battery_start_wh=self.vehicle.battery_wh,
            trajectory=[self.vehicle.cell],
            scene=self._scene(),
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
        before = v.cell
        outcome = self.truth.move(v.cell, v.heading, decision.action, step, self.rng)
        cur = self.truth.current_at(before)
        energy = float(
            self.mission.energy.step_energy(
                decision.action,
                v.heading,
                None if cur is None else np.asarray(cur.direction),
                0.0 if cur is None else cur.strength,
            )
        )
        v.cell, v.heading = outcome.cell, outcome.heading
        v.battery_wh = max(0.0, v.battery_wh - energy)
        self.log.energy_used_wh += energy
        self.log.trajectory.append(v.cell)
        self.executive.monitor(decision, before, v, self.model, outcome.pushed, outcome.blocked)
        self.log.step_records.append(
            StepRecord(
                step=step,
                primitive=decision.primitive,
                action=ACTION_NAMES[decision.action],
                cell=v.cell,
                heading=v.heading_name,
                battery_wh=round(v.battery_wh, 6),
                energy_wh=round(energy, 6),
                pushed=outcome.pushed,
                whale_cell=self.truth.whale_cell(step + 1),
                contact=outcome.blocked,
                phase=self.executive.phase if self.mission.pipeline is not None else None,
            )
        )
        self._inspect()

    # ------------------------------------------------------------------ perception
    def _perceive(self, step: int) -> None:
        v = self.vehicle
        sonar = self.mission.sonar
        if sonar is not None and v.has("imaging_sonar"):
            seen = sonar.detect(v.cell, self.truth.blocked)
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
        detected = camera.perceive(v.cell, v.heading, whale, self.rng)
        if detected:
            w = self.executive.whale
            if w.first_perceived_step is None:
                w.first_perceived_step = step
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
        self.model.observe_whale(camera, v.cell, v.heading, whale if detected else None, step)
        self._trace_belief(step)

    def _trace_belief(self, step: int) -> None:
        """Log the belief: its mean and spread every step, a sample of its particles every
        BELIEF_SAMPLE_EVERY steps (for the figures and the report)."""
        b = self.model.whale_belief
        if b is None or not b.started or (self.belief and self.belief[-1]["step"] == step):
            return
        entry: dict[str, object] = {
            "step": step,
            "mean": [round(float(x), 3) for x in b.mean],
            "spread": round(b.spread, 4),
        }
        if step % BELIEF_SAMPLE_EVERY == 0:
            entry["particles"] = np.round(b.sample(BELIEF_SAMPLE_SIZE), 2).tolist()
        self.belief.append(entry)

    def _inspect(self) -> None:
        """Truth-side bookkeeping: pipeline cells imaged by a working sensor."""
        pipeline = self.mission.pipeline
        prim = self.executive.current
        if pipeline is None or prim is None or prim.name != "trackPipeline":
            return
        levels = self.adapter.sensor_levels(self.vehicle)
        if levels is None or levels.name != prim.sensor:
            return
        for i, c in enumerate(pipeline.cells):
            if i not in self.inspected and chebyshev(c, self.vehicle.cell) <= levels.view:
                self.inspected[i] = levels.name

    # ------------------------------------------------------------------ events
    def _fire_events(self, step: int) -> None:
        events = self.mission.spec.events
        for i in due_events(events, self.fired, step, self.vehicle.cell):
            self.fired.add(i)
            effect = apply_event(events[i], self.truth, self.vehicle)
            self.log.events.append(EventRecord(step, events[i].kind, effect.detail, effect.data))

    # ------------------------------------------------------------------ results
    def _finish(self, step: int) -> None:
        log, ex, v = self.log, self.executive, self.vehicle
        log.steps = step
        log.max_steps = self.mission.spec.max_steps
        log.surfaced = v.cell[2] == 0
        log.replans = list(ex.replans)
        log.plan = log.plan or ex.plan.describe()
        log.final_plan = ex.plan.describe()
        log.events.extend(EventRecord(s, "alarm", text) for s, text in ex.status.notes)
        log.events.sort(key=lambda e: e.step)
        if v.cell[2] == 0 and v.mode == Mode.RUNNING:
            v.mode = Mode.SURFACED
        outcome, reason = self._outcome(step)
        log.outcome, log.reason = outcome, reason  # type: ignore[assignment]
        if self.mission.pipeline is not None:
            n = len(self.mission.pipeline.cells)
            log.pipeline = {
                "inspected_fraction": round(len(self.inspected) / n, 4),
                "inspected_with": sorted(set(self.inspected.values())),
                "reached_end": ex.pipeline_done,
                "legs": len(self.mission.pipeline.segments),
            }
        if self.mission.kind == "whale_tracking":
            log.whale = self._whale_summary()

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
        if self.mission.pipeline is None:
            return self._whale_outcome(step)
        max_steps = f"max_steps ({self.mission.spec.max_steps}) reached"
        if ex.pipeline_done:
            reason = "pipeline inspected from the entrance to the end; surfaced"
            return "completed", reason + (
                f"; {max_steps} during the final surface" if ex.timed_out else ""
            )
        if ex.timed_out:
            return "failed", f"{max_steps} before the pipeline's end"
        return "failed", "the plan ended before the pipeline's end was reached"

    def _whale_outcome(self, step: int) -> tuple[str, str]:
        w = self.executive.whale
        m = self.mission.spec.mission
        need = int(getattr(m, "min_tracking_steps", 1))
        if self._collided():
            return "failed", "the vehicle hit the whale"
        if w.tracking_steps >= need:
            if w.lost_step is None:
                return "completed", f"followed the whale for {w.tracking_steps} steps"
            return "completed", (
                f"followed the whale for {w.tracking_steps} steps, lost it at step "
                f"{w.lost_step} and returned to the start"
            )
        if w.first_perceived_step is None:
            return "failed", "the whale was never perceived"
        return "failed", (
            f"track lost at step {w.lost_step} after {w.tracking_steps} steps of following "
            f"(fewer than {need}); returned to the start"
            if w.lost_step is not None
            else f"followed for only {w.tracking_steps} steps (fewer than {need})"
        )

    def _collided(self) -> bool:
        return any(
            r.whale_cell is not None and r.whale_cell == r.cell for r in self.log.step_records
        )

    def _whale_summary(self) -> dict[str, object]:
        w = self.executive.whale
        start = self.mission.spec.world.start
        after = self.log.trajectory[w.lost_step :] if w.lost_step is not None else []
        returned = w.lost_step is not None and any(c == start for c in after)
        dists = [
            chebyshev(r.cell, r.whale_cell)
            for r in self.log.step_records
            if r.whale_cell is not None and r.primitive.startswith("followTarget")
        ]
        return {
            "first_perceived_step": w.first_perceived_step,
            "tracking_steps": w.tracking_steps,
            "track_lost_step": w.lost_step,
            "returned_to_start": returned,
            "mean_follow_distance": round(float(np.mean(dists)), 4) if dists else None,
            "tracker": getattr(self.mission.spec.mission, "tracker", "thesis"),
            "spread_limit": self._spread_limit(),
            "belief": self.belief,
            "planning_s": [round(t, 6) for t in getattr(w, "planning_s", [])],
            "whale_path": [list(self.truth.whale_cell(t) or ()) for t in range(self.log.steps + 1)],
        }

    def _spread_limit(self) -> float | None:
        m = self.mission.spec.mission
        if getattr(m, "tracker", "thesis") != "belief":
            return None
        return float(m.belief.spread_limit)  # type: ignore[union-attr]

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
        area = None
        if m.kind == "whale_tracking":
            a = spec.mission.area  # type: ignore[union-attr]
            area = (a.lo, a.hi)
        currents = [{**current_fields(current_from_spec(c)), "step": None} for c in spec.currents]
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
            area=area,
            start_heading=spec.world.start_heading,
            obstacle_boxes=boxes,
        )


def _inside(cell: Cell, lo: Cell, hi: Cell) -> bool:
    return all(lo[i] <= cell[i] <= hi[i] for i in range(3))


def run_mission(
    mission: Mission,
    replan: bool | None = None,
    seed: int | None = None,
    learning_progress: ProgressFactory | None = None,
) -> RunLog:
    """Run one mission to its end and return the log. `learning_progress` makes a progress
    callback for each learning run of the adapter (a progress bar, say)."""
    sim = Simulation(mission, replan=replan, seed=seed, learning_progress=learning_progress)
    log = sim.run()
    log.scene = sim.final_scene()
    return log
