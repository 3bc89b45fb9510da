"""What the vehicle's sensors report from the ground truth.

- Camera: sees targets within `range_cells` (Euclidean) and inside a horizontal field of view
  of `fov_deg` centred on the heading; each step a visible target is perceived with
  probability `detection_prob` (the whale experiments use 1.0, 0.75, 0.5 and 0.25). Looking
  down, it images the pipeline within two cells (thesis 5.2; the reward table's width).
- Imaging sonar: detects blocked cells within `range_cells` (Chebyshev) all around.
- The vehicle feels a current only by the drift it causes (the status monitor sees it).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from auvplan.world.grid import HEADING_VECTORS, Cell, chebyshev
from auvplan.world.occupancy import Occupancy


@dataclass(frozen=True)
class Camera:
    range_cells: float = 6.0
    fov_deg: float = 120.0
    detection_prob: float = 1.0

    def in_view(self, cell: Cell, heading: int, target: Cell) -> bool:
        dx, dy, dz = (target[i] - cell[i] for i in range(3))
        if math.sqrt(dx * dx + dy * dy + dz * dz) > self.range_cells:
            return False
        if dx == 0 and dy == 0:
            return True
        hx, hy, _ = HEADING_VECTORS[heading]
        cos = (dx * hx + dy * hy) / math.hypot(dx, dy)
        return cos >= math.cos(math.radians(self.fov_deg / 2)) - 1e-12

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

    def detect(self, cell: Cell, blocked: Collection[Cell]) -> set[Cell]:
        """The blocked cells within range: of an Occupancy, only the cube of cells within
        range is looked at (a local slice), never the whole grid."""
        if isinstance(blocked, Occupancy):
            return blocked.cells_within(cell, self.range_cells)
        return {b for b in blocked if chebyshev(cell, b) <= self.range_cells}
