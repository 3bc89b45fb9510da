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
    """A current the vehicle has felt: the cells it believes the current covers, its
    direction, and per-cell counts of the steps spent there and the pushes felt.

    Strength of a cell: pushes / steps measured in that cell (the maximum-likelihood value of
    the push probability); a believed cell not yet visited is assumed as strong as the
    strongest cell measured (the cautious guess: a current is a coherent body of water).
    """

    direction: Cell
    cells: set[Cell] = field(default_factory=set)
    pushes: dict[Cell, int] = field(default_factory=dict)
    visits: dict[Cell, int] = field(default_factory=dict)

    @property
    def strength(self) -> float:
        return max((self.pushes.get(c, 0) / n for c, n in self.visits.items()), default=0.0)

    def strength_at(self, cell: Cell) -> float:
        n = self.visits.get(cell, 0)
        return self.pushes.get(cell, 0) / n if n else self.strength

    def record(self, cell: Cell, pushed: bool) -> None:
        self.visits[cell] = self.visits.get(cell, 0) + 1
        if pushed:
            self.pushes[cell] = self.pushes.get(cell, 0) + 1


@dataclass
class WhaleTrack:
    """Recent sightings of the whale; velocity (cells per step) from the oldest to the newest
    sighting kept, which averages out the whale's cell-by-cell motion."""

    sightings: list[tuple[Cell, int]]
    keep: int = 4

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
            round(c[0] + v[0] * dt),
            round(c[1] + v[1] * dt),
            round(c[2] + v[2] * dt),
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

    def feel_current(self, origin: Cell, cell: Cell, pushed: Cell | None) -> bool:
        """Update the current belief after a step from `origin` that ended in `cell`.

        `pushed` is the drift the status monitor measured, or None when the vehicle arrived
        where it meant to. The push acted on the step started in `origin` (the current at
        the cell the vehicle left, as in the simulator), so the counts go to `origin`; a new
        push also marks the cells within `current_spread` of it as believed current.
        Returns True when the believed region grew.
        """
        for cur in self.currents:
            if origin in cur.cells:
                cur.record(origin, pushed == cur.direction)
        if pushed is None:
            return False
        known = next((c for c in self.currents if c.direction == pushed), None)
        if known is None:
            known = BelievedCurrent(pushed)
            known.record(origin, True)
            self.currents.append(known)
        cur = known
        r = self.current_spread
        region = {
            (x, y, z)
            for x in range(origin[0] - r, origin[0] + r + 1)
            for y in range(origin[1] - r, origin[1] + r + 1)
            for z in range(origin[2] - r, origin[2] + r + 1)
            if self.grid.contains((x, y, z))
        }
        new = region - cur.cells
        cur.cells |= new
        self.version += 1
        return bool(new)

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
            cells = sorted(cur.cells)
            idx = self.grid.cell_index(np.array(cells))
            direction[idx] = cur.direction
            default = cur.strength  # for believed cells not visited yet
            measured = [
                cur.pushes.get(c, 0) / cur.visits[c] if c in cur.visits else default for c in cells
            ]
            strength[idx] = np.maximum(measured, 0.05)
        return direction, strength

    def near_blocked(self, cell: Cell, radius: int) -> bool:
        return any(chebyshev(cell, b) <= radius for b in self.blocked)
