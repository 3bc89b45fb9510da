"""The ground truth of the simulated world, owned by the simulator alone.

The mission adapter never reads this object: it plans on the vehicle's
:class:`~auvplan.world.model.WorldModel`. Scripted events change the truth while a mission
runs (a current appears, an obstacle is dropped on the track, a thruster loses thrust, the water
turns turbid: ``thruster_health``, ``visibility``).

Blocked cells are an :class:`~auvplan.world.occupancy.Occupancy` (one bool per cell, the
API of a set), filled box by box from the obstacles, never cell by cell.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvplan.sensors.camera import CLEAR_WATER, Visibility
from auvplan.world.grid import Cell, Grid, action_effect
from auvplan.world.objects import Current, Obstacle, Pipeline, Whale
from auvplan.world.occupancy import OccupancyField


@dataclass
class MoveOutcome:
    """What one simple action did in the true world."""

    cell: Cell
    heading: int
    pushed: Cell | None
    blocked: bool
    current: Current | None


@dataclass
class WorldTruth:
    grid: Grid
    pipeline: Pipeline | None = None
    currents: list[Current] = field(default_factory=list)
    obstacles: list[Obstacle] = field(default_factory=list)
    whale: Whale | None = None
    blocked: OccupancyField = OccupancyField()  # noqa: RUF009 - a descriptor: converts sets
    thruster_health: tuple[float, ...] | None = None  # None: every thruster whole
    visibility: Visibility = CLEAR_WATER  # the water's, over simulated seconds

    def __post_init__(self) -> None:
        for ob in self.obstacles:
            self.blocked.add_box(ob.lo, ob.hi)

    def add_obstacle(self, obstacle: Obstacle, keep_free: Cell | None = None) -> None:
        """Add an obstacle's box; ``keep_free`` (the vehicle's cell) stays free."""
        self.obstacles.append(obstacle)
        self.blocked.add_box(obstacle.lo, obstacle.hi, keep_free)

    def add_current(self, current: Current) -> None:
        self.currents.append(current)

    def current_at(self, cell: Cell) -> Current | None:
        for cur in reversed(self.currents):
            if bool(cur.contains(np.asarray(cell))):
                return cur
        return None

    def whale_cell(self, step: int) -> Cell | None:
        return None if self.whale is None else self.whale.position(step)

    def free(self, cell: Cell, step: int) -> bool:
        return (
            self.grid.contains(cell) and cell not in self.blocked and cell != self.whale_cell(step)
        )

    def move(
        self, cell: Cell, heading: int, action: int, step: int, rng: np.random.Generator
    ) -> MoveOutcome:
        """Apply one simple action, then the local current's push (thesis 5.2 boundaries)."""
        delta, new_h = action_effect(action, heading)
        target = (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))
        blocked = target != cell and target in self.blocked
        moved = target if self.free(target, step) else cell
        current = self.current_at(cell)
        pushed: Cell | None = None
        if current is not None and rng.random() < current.strength:
            d = current.direction
            pushed_cell = (moved[0] + d[0], moved[1] + d[1], moved[2] + d[2])
            if self.free(pushed_cell, step):
                moved, pushed = pushed_cell, d
        return MoveOutcome(moved, int(new_h), pushed, blocked, current)
