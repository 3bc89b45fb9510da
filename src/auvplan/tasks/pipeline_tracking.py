"""Pipeline tracking (thesis 5.2): reach the pipeline at its entrance, inspect it leg by leg
to its end with a working sensor, surface.

Plans come from the mission adapter's pipeline MDP (adapter/pipeline.py), the initial one
and every replan; progress is the MDP's phase (0: the approach, j + 1: leg j, legs + 1:
done), advanced by the same rule the MDP's phases follow. The run log's ``pipeline``
section: ``inspected_fraction`` (pipeline cells imaged by a working sensor while
trackPipeline ran), ``inspected_with``, ``reached_end``, ``legs``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.pipeline import advance_phase
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Primitive
from auvplan.tasks.base import RecordCall, Task, TaskPlan
from auvplan.vehicle import VehicleState
from auvplan.world.grid import chebyshev
from auvplan.world.model import WorldModel
from auvplan.world.objects import Pipeline

if TYPE_CHECKING:
    from auvplan.sim.log import RunLog
    from auvplan.world.truth import WorldTruth


class PipelineTracking(Task):
    kind: ClassVar[str] = "pipeline_tracking"
    finished_text: ClassVar[str] = "the pipeline is inspected"

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: RecordCall) -> None:
        super().__init__(mission, adapter, record)
        pipeline = mission.pipeline
        assert pipeline is not None
        self.pipeline: Pipeline = pipeline
        self._phase = 0
        self.inspected: dict[int, str] = {}

    def initial_plan(self, vehicle: VehicleState, model: WorldModel, step: int) -> TaskPlan:
        result = self.adapter.replan_pipeline(model, vehicle, self._phase, "initial plan", step)
        self.record(result.record, "initial")
        return TaskPlan(result.plan, result.reason)

    def recover(self, cause: str, vehicle: VehicleState, model: WorldModel, step: int) -> TaskPlan:
        result = self.adapter.replan_pipeline(model, vehicle, self._phase, cause, step)
        self.record(result.record, "replan")
        return TaskPlan(result.plan, f"{result.reason} ({cause})")

    def progress(self, vehicle: VehicleState, primitive: Primitive | None) -> None:
        levels = self.adapter.sensor_levels(vehicle)
        view = levels.view if levels is not None else -1
        self._phase = advance_phase(self.pipeline, self._phase, vehicle.cell, view)
        sensor = None if primitive is None else primitive.inspects()
        if sensor is None or levels is None or levels.name != sensor:
            return
        for i, c in enumerate(self.pipeline.cells):
            if i not in self.inspected and chebyshev(c, vehicle.cell) <= levels.view:
                self.inspected[i] = levels.name

    @property
    def finished(self) -> bool:
        return self._phase > len(self.pipeline.segments)

    @property
    def phase(self) -> int | None:
        return self._phase

    def outcome(self, log: RunLog, timed_out: bool) -> tuple[str, str]:
        max_steps = f"max_steps ({self.mission.spec.max_steps}) reached"
        if self.finished:
            reason = "pipeline inspected from the entrance to the end; surfaced"
            return "completed", reason + (
                f"; {max_steps} during the final surface" if timed_out else ""
            )
        if timed_out:
            return "failed", f"{max_steps} before the pipeline's end"
        return "failed", "the plan ended before the pipeline's end was reached"

    def summarize(self, log: RunLog, truth: WorldTruth) -> None:
        n = len(self.pipeline.cells)
        log.pipeline = {
            "inspected_fraction": round(len(self.inspected) / n, 4),
            "inspected_with": sorted(set(self.inspected.values())),
            "reached_end": self.finished,
            "legs": len(self.pipeline.segments),
        }
