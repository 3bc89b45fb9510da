"""Objects of the underwater world: pipeline, sea currents, obstacles and a whale.

These are plain geometric descriptions. The simulator's ground truth holds them as they
are; the vehicle's world model holds what the vehicle has perceived of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import BoxCells, Cell

DIRECTIONS: dict[str, Cell] = {
    "+x": (1, 0, 0),
    "-x": (-1, 0, 0),
    "+y": (0, 1, 0),
    "-y": (0, -1, 0),
    "up": (0, 0, -1),
    "down": (0, 0, 1),
}


def _sign(v: int) -> int:
    return (v > 0) - (v < 0)


@dataclass(frozen=True)
class PipelineSegment:
    """One straight, axis-aligned leg of a pipeline, from `start` to `end`."""

    start: Cell
    end: Cell
    arc_start: int

    @property
    def axis(self) -> int:
        diffs = [abs(self.end[i] - self.start[i]) for i in range(3)]
        return int(np.argmax(diffs))

    @property
    def direction(self) -> NDArray[np.int64]:
        d = np.zeros(3, dtype=np.int64)
        d[self.axis] = _sign(self.end[self.axis] - self.start[self.axis])
        return d

    @property
    def length(self) -> int:
        return abs(self.end[self.axis] - self.start[self.axis])

    def along(self, cells: NDArray[np.integer]) -> NDArray[np.float64]:
        """Distance travelled along this leg by each cell's projection, in [0, length]."""
        rel = np.asarray(cells, dtype=np.int64) - np.asarray(self.start, dtype=np.int64)
        return np.clip(rel @ self.direction, 0, self.length).astype(np.float64)

    def offset(self, cells: NDArray[np.integer]) -> NDArray[np.int64]:
        """Chebyshev distance from each cell to the nearest cell of this leg."""
        c = np.asarray(cells, dtype=np.int64)
        u = self.along(c).astype(np.int64)
        nearest = np.asarray(self.start, dtype=np.int64) + u[..., None] * self.direction
        return np.abs(c - nearest).max(axis=-1)


@dataclass(frozen=True)
class Pipeline:
    """A pipeline laid as a polyline of axis-aligned legs near the seabed.

    The first waypoint is the entrance point; the last is the end. `cells` lists every cell
    in inspection order, so a cell's index is its arc length from the entrance.
    """

    waypoints: tuple[Cell, ...]

    @property
    def entrance(self) -> Cell:
        return self.waypoints[0]

    @property
    def end(self) -> Cell:
        return self.waypoints[-1]

    @property
    def segments(self) -> list[PipelineSegment]:
        segs, arc = [], 0
        for a, b in pairwise(self.waypoints):
            seg = PipelineSegment(a, b, arc)
            segs.append(seg)
            arc += seg.length
        return segs

    @property
    def length(self) -> int:
        return sum(s.length for s in self.segments)

    @property
    def cells(self) -> list[Cell]:
        out = [self.entrance]
        for seg in self.segments:
            for i in range(1, seg.length + 1):
                c = np.asarray(seg.start) + i * seg.direction
                out.append((int(c[0]), int(c[1]), int(c[2])))
        return out

    def offset(self, cells: NDArray[np.integer]) -> NDArray[np.int64]:
        """Chebyshev distance from each cell to the nearest pipeline cell."""
        return np.min(np.stack([s.offset(cells) for s in self.segments]), axis=0)


@dataclass(frozen=True)
class Current:
    """A sea current: an inclusive box of cells, a direction, and a strength.

    Strength is the probability, each step, that the current pushes a vehicle inside the
    box one cell along `direction` after the vehicle's own move.
    """

    lo: Cell
    hi: Cell
    direction: Cell
    strength: float
    name: str = "current"

    def contains(self, cells: NDArray[np.integer]) -> NDArray[np.bool_]:
        c = np.asarray(cells)
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        return np.all((c >= lo) & (c <= hi), axis=-1)

    @property
    def cells(self) -> BoxCells:
        """The box's cells, as a lazy sequence (a box can hold millions)."""
        return BoxCells(self.lo, self.hi)


@dataclass(frozen=True)
class Obstacle:
    """Blocked cells: an inclusive box. Use the box (``lo``, ``hi``) where you can:
    ``cells`` is a lazy sequence, and an Occupancy fills it as one slice."""

    lo: Cell
    hi: Cell
    name: str = "obstacle"

    @property
    def cells(self) -> BoxCells:
        return BoxCells(self.lo, self.hi)


@dataclass(frozen=True)
class Whale:
    """A moving target following a path of waypoints at `speed` cells per step.

    The path between waypoints is walked one axis at a time (x, then y, then z). Movement is
    deterministic: after t steps the whale has travelled floor(speed * t) cells, wrapping
    around when `loop` is set, otherwise stopping at the last waypoint.
    """

    waypoints: tuple[Cell, ...]
    speed: float = 0.5
    loop: bool = True
    start_step: int = 0
    path: tuple[Cell, ...] = field(init=False)

    def __post_init__(self) -> None:
        cells = [self.waypoints[0]]
        targets = list(self.waypoints[1:]) + ([self.waypoints[0]] if self.loop else [])
        for target in targets:
            cur = list(cells[-1])
            for axis in range(3):
                while cur[axis] != target[axis]:
                    cur[axis] += _sign(target[axis] - cur[axis])
                    cells.append((cur[0], cur[1], cur[2]))
        if self.loop and len(cells) > 1:
            cells.pop()
        object.__setattr__(self, "path", tuple(cells))

    def position(self, step: int) -> Cell:
        travelled = int(np.floor(self.speed * max(0, step - self.start_step) + 1e-9))
        if self.loop:
            return self.path[travelled % len(self.path)]
        return self.path[min(travelled, len(self.path) - 1)]
