"""What the vehicle's sensors report from the ground truth.

- Camera: sees targets within `range_cells` (Euclidean) and inside a horizontal field of view
  of `fov_deg` centred on the heading; each step a visible target is perceived with
  probability `detection_prob` (the whale experiments use 1.0, 0.75, 0.5 and 0.25). Looking
  down, it images the pipeline within two cells (thesis 5.2; the reward table's width).
- Imaging sonar: detects blocked cells within `range_cells` (Chebyshev) all around.
- The vehicle feels a current only by the drift it causes (the status monitor sees it).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
        or below, within fov_deg / 2 of the heading in the horizontal plane. The one
        definition of the camera's view: the simulator, the whale MDP and the whale belief
        use it."""
        t = np.asarray(offset, dtype=np.float64)
        dist = np.sqrt((t**2).sum(-1))
        horiz = np.hypot(t[..., 0], t[..., 1])
        hv = HEADING_VECTORS[np.asarray(heading)]
        dot = t[..., 0] * hv[..., 0] + t[..., 1] * hv[..., 1]
        cos_half = np.cos(np.radians(self.fov_deg / 2)) - 1e-12
        with np.errstate(invalid="ignore", divide="ignore"):
            inside = np.where(horiz > 0, dot / np.where(horiz > 0, horiz, 1.0) >= cos_half, True)
        return np.asarray((dist <= self.range_cells) & inside)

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

    def detect(self, cell: Cell, blocked: Collection[Cell]) -> set[Cell]:
        """The blocked cells within range: of an Occupancy, only the cube of cells within
        range is looked at (a local slice), never the whole grid."""
        if isinstance(blocked, Occupancy):
            return blocked.cells_within(cell, self.range_cells)
        return {b for b in blocked if chebyshev(cell, b) <= self.range_cells}
