"""Pipeline tracking (thesis 5.2): reach the pipeline at its entrance, inspect it leg by leg
to its end with a working sensor, surface.

Plans come from the mission adapter's pipeline MDP (adapter/pipeline.py), the initial one
and every replan; progress is the MDP's phase (0: the approach, j + 1: leg j, legs + 1:
done), advanced by the same rule the MDP's phases follow. The run log's ``pipeline``
section: ``inspected_fraction`` (pipeline cells imaged by a working sensor while
trackPipeline ran), ``inspected_with``, ``reached_end``, ``legs``.

What the sensor images. On the grid, a pipeline cell c is imaged from the vehicle's cell v
when chebyshev(c, v) <= view, the sensor's view in cells (camera 2, sonar 3: the width of
its reward table). In continuous mode the sensor looks down from the vehicle's pose
(``VehicleState.sensor_pose_m``) through :class:`~auvplan.sensors.PipelineView` in
metres, on a map of cells of side s:

    lateral range  view · s,   altitude in [-s/2, k · view · s]

(k the camera's measured visibility factor, 1 for the sonar; the pipeline's cells at their
centres c·s, so a pipeline within the vehicle's own cell counts as below it). A pipeline
cell is imaged when the view sees its centre; leg j is done when the view sees the leg
(its nearest point, :meth:`PipelineView.observe`) with the along-leg distance of that
point at least the leg's length less s/2 (the vehicle within half a cell of the leg's
end; a leg with no horizontal extent keeps the cell rule). The approach is done on
reaching the entrance's cell, on both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.pipeline import advance_phase, leg_done
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Primitive
from auvplan.sensors import PipelineView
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
        pose = vehicle.sensor_pose_m
        if pose is None or levels is None:
            self._phase = advance_phase(self.pipeline, self._phase, vehicle.cell, view)
        else:
            self._phase = self._metric_phase(vehicle, pose[:3], view)
        sensor = None if primitive is None else primitive.inspects()
        if sensor is None or levels is None or levels.name != sensor:
            return
        if pose is None:
            seen = [chebyshev(c, vehicle.cell) <= levels.view for c in self.pipeline.cells]
        else:
            k = self._visibility(vehicle)
            seen = self._view(view).sees(pose[:3], self._cells_m, k).tolist()
        for i, imaged in enumerate(seen):
            if imaged and i not in self.inspected:
                self.inspected[i] = levels.name

    # ------------------------------------------------------------------ metres
    @property
    def _cells_m(self) -> NDArray[np.float64]:
        """The pipeline's cells' centres, metres."""
        return self.mission.frame.cell_centre(np.array(self.pipeline.cells))

    def _view(self, view: int) -> PipelineView:
        """The pipeline view of a sensor of `view` cells on the map (module docstring)."""
        s = self.mission.frame.cell_size_m
        return PipelineView(view * s, view * s, -s / 2.0)

    def _visibility(self, vehicle: VehicleState) -> float:
        """k: the camera's measured visibility; the sonar sees through turbid water."""
        levels = self.adapter.sensor_levels(vehicle)
        return vehicle.camera_range_factor if levels and levels.name == "camera" else 1.0

    def _metric_phase(self, vehicle: VehicleState, position: tuple[float, ...], view: int) -> int:
        """The phase after this step in continuous mode (module docstring); `view` is the
        sensor's view in cells."""
        phase = self._phase
        segs = self.pipeline.segments
        ends = self.mission.frame.cell_centre(np.array(self.pipeline.waypoints))
        s = self.mission.frame.cell_size_m
        sensor, k = self._view(view), self._visibility(vehicle)
        while phase <= len(segs):
            if phase == 0:
                done = vehicle.cell == self.pipeline.entrance
            else:
                a, b = ends[phase - 1], ends[phase]
                if np.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:  # a vertical leg: the cell rule
                    cells = np.array([vehicle.cell])
                    done = bool(leg_done(self.pipeline, view, phase, cells)[0])
                else:
                    seen = sensor.observe(position, np.array([a, b]), k)
                    length = float(np.linalg.norm(b - a))
                    done = seen is not None and seen.along_m >= length - s / 2.0
            if not done:
                break
            phase += 1
        return phase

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
