"""trackPipeline: follow the pipeline, imaging it with a sensor.

| parameter | type | meaning |
| --- | --- | --- |
| to_index | pipeline cell index | where to stop (default: the pipeline's end) |
| to | cell | the cell to reach (the adapter's plans) |
| sensor | camera or imaging_sonar | what images the pipeline (default: camera) |

Needs thrusters, the IMU and its sensor. An operator's trackPipeline steers along the
pipeline's cells from the one nearest the vehicle to `to_index`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from auvplan.mission.primitives.base import Primitive
from auvplan.mission.primitives.planned import PlannedPrimitive
from auvplan.world.grid import Cell

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import PrimitiveSpec


@dataclass(kw_only=True)
class TrackPipeline(PlannedPrimitive):
    name: ClassVar[str] = "trackPipeline"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters", "imu")
    missions: ClassVar[tuple[str, ...]] = ("pipeline_tracking",)

    to: Cell | None = None
    to_index: int | None = None

    @classmethod
    def from_spec(cls, spec: PrimitiveSpec) -> Primitive:
        return cls(to_index=spec.to_index, sensor=spec.sensor or "camera")

    def targets(self, cell: Cell, mission: Mission) -> list[Cell]:
        if self.target is not None or mission.pipeline is None:
            return super().targets(cell, mission)
        cells = mission.pipeline.cells
        end_i = len(cells) - 1 if self.to_index is None else int(self.to_index)
        start_i = int(np.argmin([max(abs(c[i] - cell[i]) for i in range(3)) for c in cells]))
        return cells[start_i : end_i + 1] if start_i <= end_i else [cells[end_i]]

    def inspects(self) -> str | None:
        return self.sensor
