"""The vehicle's world model: what it believes, built only from what it has perceived.

It starts from the mission description (the grid, the charted pipeline, known obstacles)
and grows with perceptions: obstacles seen by the sonar, currents felt as drift, the whale's
last sighting. `version` increases whenever the belief changes in a way that can change a
plan, so the executive knows when the plan it runs was made on an outdated model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import Cell, Grid, chebyshev
from auvplan.world.objects import Pipeline


@dataclass
class BelievedCurrent:
    """A current the vehicle has felt: the cells it believes it covers, its direction and the
    strength estimated as pushes / steps spent inside it."""

    direction: Cell
    cells: set[Cell] = field(default_factory=set)
    pushes: int = 0
    visits: int = 0

    @property
    def strength(self) -> float:
        return self.pushes / self.visits if self.visits else 0.0


@dataclass
class WhaleTrack:
    """Recent sightings of the whale; velocity (cells per step) from the oldest to the newest
    sighting kept, which averages out the whale's cell-by-cell motion."""

    sightings: list[tuple[Cell, int]]
    keep: int = 8

    @property
    def cell(self) -> Cell:
        return self.sightings[-1][0]

    @property
    def step(self) -> int:
        return self.sightings[-1][1]

    @property
    def velocity(self) -> tuple[float, float, float]:
        (c0, t0), (c1, t1) = self.sightings[0], self.sightings[-1]
        if t1 == t0:
            return (0.0, 0.0, 0.0)
        return (
            (c1[0] - c0[0]) / (t1 - t0),
            (c1[1] - c0[1]) / (t1 - t0),
            (c1[2] - c0[2]) / (t1 - t0),
        )

    def add(self, cell: Cell, step: int) -> None:
        self.sightings.append((cell, step))
        del self.sightings[: -self.keep]

    def predict(self, step: int) -> Cell:
        dt = step - self.step
        v = self.velocity
        c = self.cell
        return (
            int(round(c[0] + v[0] * dt)),
            int(round(c[1] + v[1] * dt)),
            int(round(c[2] + v[2] * dt)),
        )


@dataclass
class WorldModel:
    grid: Grid
    pipeline: Pipeline | None = None
    blocked: set[Cell] = field(default_factory=set)
    currents: list[BelievedCurrent] = field(default_factory=list)
    current_spread: int = 1
    whale: WhaleTrack | None = None
    version: int = 0

    # ---------------------------------------------------------------- updates
    def add_blocked(self, cells: set[Cell]) -> bool:
        """Record obstacle cells seen by the sonar; True if any is new."""
        new = cells - self.blocked
        if new:
            self.blocked |= new
            self.version += 1
        return bool(new)

    def feel_current(self, cell: Cell, pushed: Cell | None) -> bool:
        """Update the current belief after a step that ended in `cell`.

        `pushed` is the drift direction the status monitor measured, or None when the
        vehicle arrived where it meant to. True if the belief changed the known region.
        """
        for cur in self.currents:
            if cell in cur.cells:
                cur.visits += 1
                cur.pushes += pushed == cur.direction
        if pushed is None:
            return False
        cur = next((c for c in self.currents if c.direction == pushed), None)
        if cur is None:
            cur = BelievedCurrent(pushed, pushes=1, visits=1)
            self.currents.append(cur)
        region = {
            (x, y, z)
            for x in range(cell[0] - self.current_spread, cell[0] + self.current_spread + 1)
            for y in range(cell[1] - self.current_spread, cell[1] + self.current_spread + 1)
            for z in range(cell[2] - self.current_spread, cell[2] + self.current_spread + 1)
            if self.grid.contains((x, y, z))
        }
        # the drift acted on the cell before the push too
        origin = tuple(cell[i] - pushed[i] for i in range(3))
        if self.grid.contains(origin):  # type: ignore[arg-type]
            region.add(origin)  # type: ignore[arg-type]
        new = region - cur.cells
        cur.cells |= new
        self.version += 1
        return True

    def see_whale(self, cell: Cell, step: int) -> None:
        if self.whale is None:
            self.whale = WhaleTrack([(cell, step)])
        else:
            self.whale.add(cell, step)

    def lose_whale(self) -> None:
        self.whale = None

    # ---------------------------------------------------------------- queries
    def is_blocked(self, cell: Cell) -> bool:
        return cell in self.blocked or not self.grid.contains(cell)

    def current_fields(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Per-cell believed current: direction (n_cells, 3) and strength (n_cells,)."""
        n = self.grid.n_cells
        direction = np.zeros((n, 3), dtype=np.int64)
        strength = np.zeros(n, dtype=np.float64)
        for cur in self.currents:
            if not cur.cells:
                continue
            idx = self.grid.cell_index(np.array(sorted(cur.cells)))
            direction[idx] = cur.direction
            strength[idx] = max(cur.strength, 0.05)
        return direction, strength

    def near_blocked(self, cell: Cell, radius: int) -> bool:
        return any(chebyshev(cell, b) <= radius for b in self.blocked)
