"""What the vehicle's sensors report from the ground truth.

- Camera: sees targets within `range_cells` (Euclidean) and inside a horizontal field of view
  of `fov_deg` centred on the heading (the view geometry is auvplan.sensors.camera's
  ``view_cone``, shared with the continuous world's MetricCamera: ``Camera.metric``); each
  step a visible target is perceived with probability `detection_prob` (the whale
  experiments use 1.0, 0.75, 0.5 and 0.25). Looking down, it images the pipeline within two
  cells (thesis 5.2; the reward table's width).
- Imaging sonar: detects blocked cells within `range_cells` (Chebyshev) all around; in
  continuous mode the same sonar in metres (``ImagingSonar.metric``: MetricSonar, range
  range_cells · s, Euclidean to each blocked cell's cube) from the vehicle's pose.
- The vehicle feels a current only by the drift it causes (the status monitor sees it).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.sensors.camera import MetricCamera, view_cone
from auvplan.sensors.sonar import MetricSonar
from auvplan.world.grid import HEADING_VECTORS, Cell, chebyshev
from auvplan.world.occupancy import Occupancy


@dataclass(frozen=True)
class Camera:
    range_cells: float = 6.0
    fov_deg: float = 120.0
    detection_prob: float = 1.0

    def sees(
        self, offset: NDArray[np.integer[Any]], heading: NDArray[np.integer[Any]] | int
    ) -> NDArray[np.bool_]:
        """Whether targets at `offset` = target - vehicle cell (..., 3) are in view from
        `heading` (broadcast): within `range_cells` (Euclidean) and, unless straight above
        or below, within fov_deg / 2 of the heading in the horizontal plane. This is
        :meth:`sees_along` with the heading's unit vector (``HEADING_VECTORS``), i.e. the
        one view geometry :func:`auvplan.sensors.camera.view_cone`; the simulator, the whale
        MDP and the whale belief use it."""
        return self.sees_along(offset, HEADING_VECTORS[np.asarray(heading)])

    def sees_along(self, offset: ArrayLike, forward: ArrayLike) -> NDArray[np.bool_]:
        """Whether targets at `offset` (..., 3), in cells, are in view of the camera facing
        the horizontal unit vector `forward` (..., 2 or 3; broadcast): ``view_cone(offset,
        forward, range_cells, fov_deg)``, |t| <= range_cells and the angle test."""
        return view_cone(offset, forward, self.range_cells, self.fov_deg)

    def metric(self, cell_size_m: float) -> MetricCamera:
        """The same camera in metres on a map of cells of `cell_size_m`: range
        range_cells · cell_size_m, the same field of view and detection probability. At
        cell centres (offsets c·s, the yaw of the heading) it sees what :meth:`sees` sees."""
        return MetricCamera(self.range_cells * cell_size_m, self.fov_deg, self.detection_prob)

    def in_view(self, cell: Cell, heading: int, target: Cell) -> bool:
        return bool(self.sees(np.subtract(target, cell), heading))

    def in_view_many(
        self, cell: Cell, heading: int, targets: NDArray[np.integer[Any]]
    ) -> NDArray[np.bool_]:
        """in_view for each row of `targets` (n, 3)."""
        return self.sees(np.asarray(targets) - np.asarray(cell), heading)

    def perceive(
        self, cell: Cell, heading: int, target: Cell | None, rng: np.random.Generator
    ) -> bool:
        """One step's detection of the target: in view, then a Bernoulli draw."""
        if target is None or not self.in_view(cell, heading, target):
            return False
        return bool(rng.random() < self.detection_prob)


@dataclass(frozen=True)
class ImagingSonar:
    range_cells: int = 4

    def metric(self, cell_size_m: float) -> MetricSonar:
        """The same sonar in metres on a map of cells of `cell_size_m`: range range_cells ·
        cell_size_m (Euclidean, to an obstacle's nearest point), all around."""
        return MetricSonar(self.range_cells * cell_size_m)

    def detect(self, cell: Cell, blocked: Collection[Cell]) -> set[Cell]:
        """The blocked cells within range: of an Occupancy, only the cube of cells within
        range is looked at (a local slice), never the whole grid."""
        if isinstance(blocked, Occupancy):
            return blocked.cells_within(cell, self.range_cells)
        return {b for b in blocked if chebyshev(cell, b) <= self.range_cells}
