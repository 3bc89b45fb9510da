"""Whale tracking (thesis 5.3): wait at the start until the whale is in the camera's view,
follow it inside the mission area without hitting it, return to the start when the track
is lost, surface.

The plan is the task's own (initializeVehicle, waitForTarget for `wait_timeout` steps,
followTarget, a closed-loop goto back to the start, surface); the mission adapter gives
the follow policy, through the tracker (`mission.tracker`, trackers.py): its first policy
is the ``initial`` adapter call, each new one for a changed course estimate a ``replan``.
With no plan left to make, a failure ends in an emergency surface. The run's outcome:
completed after `min_tracking_steps` steps of following without a collision. The run
log's whale fields: ``first_perceived_step``, ``tracking_steps``, ``track_lost_step``,
``returned_to_start``, ``mean_follow_distance``, ``tracker``, ``spread_limit``,
``belief``, ``planning_s``, ``whale_path``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.record import ReplanRecord
from auvplan.following import WhaleFollower
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, make_primitive
from auvplan.mission.schema import WhaleMission
from auvplan.tasks.base import RecordCall, Task, TaskPlan
from auvplan.trackers import make_tracker
from auvplan.vehicle import VehicleState
from auvplan.world.grid import chebyshev
from auvplan.world.model import WorldModel

if TYPE_CHECKING:
    from auvplan.sim.log import RunLog
    from auvplan.world.truth import WorldTruth


BELIEF_SAMPLE_EVERY = 5
BELIEF_SAMPLE_SIZE = 40


class WhaleTracking(Task):
    kind: ClassVar[str] = "whale_tracking"

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: RecordCall) -> None:
        super().__init__(mission, adapter, record)
        spec = mission.spec.mission
        assert isinstance(spec, WhaleMission)
        self.spec: WhaleMission = spec
        self._called = False
        self.follower: WhaleFollower = make_tracker(mission, adapter, self._record_policy)
        self.tracker = self.follower
        self.belief: list[dict[str, Any]] = []

    def _record_policy(self, record: ReplanRecord) -> None:
        """The tracker's adapter calls: the first policy is the initial one."""
        self.record(record, "replan" if self._called else "initial")
        self._called = True

    def initial_plan(self, vehicle: VehicleState, model: WorldModel, step: int) -> TaskPlan:
        start = self.mission.spec.world.start
        return TaskPlan(
            Plan(
                [
                    make_primitive("initializeVehicle"),
                    make_primitive("waitForTarget", {"steps": self.spec.wait_timeout}),
                    make_primitive("followTarget"),
                    make_primitive("goto", {"to": start}, closed_loop=True),
                    make_primitive("surface"),
                ],
                source="adapter",
            )
        )

    def observed(self, model: WorldModel, step: int, seen: bool) -> None:
        """Note the first sighting; trace the belief: its mean and spread every step, a
        sample of its particles every BELIEF_SAMPLE_EVERY steps (figures, the report)."""
        if seen and self.follower.first_perceived_step is None:
            self.follower.first_perceived_step = step
        b = model.whale_belief
        if b is None or not b.started or (self.belief and self.belief[-1]["step"] == step):
            return
        entry: dict[str, Any] = {
            "step": step,
            "mean": [round(float(x), 3) for x in b.mean],
            "spread": round(b.spread, 4),
        }
        if step % BELIEF_SAMPLE_EVERY == 0:
            entry["particles"] = np.round(b.sample(BELIEF_SAMPLE_SIZE), 2).tolist()
        self.belief.append(entry)

    def outcome(self, log: RunLog, timed_out: bool) -> tuple[str, str]:
        w, need = self.follower, self.spec.min_tracking_steps
        if any(r.whale_cell is not None and r.whale_cell == r.cell for r in log.step_records):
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

    def summarize(self, log: RunLog, truth: WorldTruth) -> None:
        w = self.follower
        start = self.mission.spec.world.start
        after = log.trajectory[w.lost_step :] if w.lost_step is not None else []
        returned = w.lost_step is not None and any(c == start for c in after)
        dists = [
            chebyshev(r.cell, r.whale_cell)
            for r in log.step_records
            if r.whale_cell is not None and r.primitive.startswith("followTarget")
        ]
        belief = self.spec.tracker == "belief"
        log.whale = {
            "first_perceived_step": w.first_perceived_step,
            "tracking_steps": w.tracking_steps,
            "track_lost_step": w.lost_step,
            "returned_to_start": returned,
            "mean_follow_distance": round(float(np.mean(dists)), 4) if dists else None,
            "tracker": self.spec.tracker,
            "spread_limit": float(self.spec.belief.spread_limit) if belief else None,
            "belief": self.belief,
            "planning_s": [round(t, 6) for t in getattr(w, "planning_s", [])],
            "whale_path": [list(truth.whale_cell(t) or ()) for t in range(log.steps + 1)],
        }
