"""Closed-loop surfacing on the world model's map: the way up that the surface and
emergencySurface primitives follow.

The last safety action must not be open loop. Every step, the guidance searches the world
model's map, from the cell the vehicle is in now, for the cheapest way to any cell at the
surface (z = 0), and the vehicle takes the first move of it. So a current that pushes the
vehicle off its way, or an obstacle found overhead, changes the next move: the vehicle
climbs around what blocks it, and fights or leaves a current.

The search is A* over the cells not known to be blocked, with the six unit moves (up, down
and the four horizontal neighbours). The cost of a move out of cell c along the unit
vector m is

    c(c, m) = 1 + p(c) * k(d(c), m),   k = 9 against the flow (d . m < 0), 2 across it,
                                        0 with it,

where d(c) is the believed current's direction at c and p(c) its believed strength (the
probability of a push per step). A strong current against the move is about ten steps
dear, so the way out of it sideways is cheaper than fighting it, and fighting it is still
possible when nothing else is. The heuristic h(c) = z(c) is admissible: every move costs at
least 1 and rises at most one cell. Cells the vehicle has not perceived count as free; a
move that runs into an unknown obstacle is refused by the world, the status monitor marks
the cell as blocked in the world model (contact), and the next search goes round it.

The search expands at most `max_expansions` cells. When it stops there (a very large
enclosed space), the vehicle heads for the expanded cell nearest the surface, which is the
best it can know. When the open set empties first, no way to the surface exists in the
world model, and the guidance says so.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

from auvplan.mission.primitives import steer
from auvplan.world.grid import Cell, Grid
from auvplan.world.model import WorldModel

MOVES: tuple[Cell, ...] = ((0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1))
AGAINST, ACROSS = 9.0, 2.0
MAX_EXPANSIONS = 50_000


@dataclass(frozen=True)
class SurfaceGuidance:
    """The next simple action toward the surface, or why there is none."""

    action: int | None
    reason: str = ""


def believed_push(model: WorldModel, cell: Cell) -> tuple[Cell, float] | None:
    """The believed current at `cell`: (direction, strength), None where none is believed."""
    for cur in reversed(model.currents):
        if cell in cur.cells:
            return cur.direction, cur.strength_at(cell)
    return None


def move_cost(model: WorldModel, cell: Cell, move: Cell) -> float:
    """c(c, m) of the module docstring."""
    push = believed_push(model, cell)
    if push is None:
        return 1.0
    d, p = push
    along = d[0] * move[0] + d[1] * move[1] + d[2] * move[2]
    k = AGAINST if along < 0 else (ACROSS if along == 0 else 0.0)
    return 1.0 + p * k


def _free(model: WorldModel, grid: Grid, cell: Cell) -> bool:
    return grid.contains(cell) and cell not in model.blocked


def _column_clear(model: WorldModel, cell: Cell) -> bool:
    """Is the way straight up known free and out of every believed current?"""
    x, y, z = cell
    return all(
        (x, y, k) not in model.blocked and believed_push(model, (x, y, k)) is None for k in range(z)
    )


def way_up(
    model: WorldModel, start: Cell, max_expansions: int = MAX_EXPANSIONS
) -> list[Cell] | None:
    """The cells of the cheapest known way from `start` to the surface (start excluded);
    [] at the surface; None when the world model holds no way up (see module docstring)."""
    if start[2] == 0:
        return []
    if _column_clear(model, start):
        return [(start[0], start[1], k) for k in range(start[2] - 1, -1, -1)]
    grid = model.grid
    g = {start: 0.0}
    came: dict[Cell, Cell] = {}
    heap = [(float(start[2]), 0.0, start)]
    best = start
    done: set[Cell] = set()
    while heap and len(done) < max_expansions:
        _, cost, cell = heapq.heappop(heap)
        if cell in done:
            continue
        done.add(cell)
        if cell[2] == 0:
            return _path(came, start, cell)
        if cell[2] < best[2]:
            best = cell
        for m in MOVES:
            nxt = (cell[0] + m[0], cell[1] + m[1], cell[2] + m[2])
            if nxt in done or not _free(model, grid, nxt):
                continue
            c = cost + move_cost(model, cell, m)
            if c < g.get(nxt, float("inf")):
                g[nxt], came[nxt] = c, cell
                heapq.heappush(heap, (c + nxt[2], c, nxt))
    if not heap:
        return None
    if best == start:  # expansions ran out level with the start: the cheapest open cell
        best = min(heap)[2]
    return _path(came, start, best)


def _path(came: dict[Cell, Cell], start: Cell, end: Cell) -> list[Cell]:
    out = []
    while end != start:
        out.append(end)
        end = came[end]
    return out[::-1]


class SurfaceGuide:
    """The surfacing guidance of one vehicle: the way up is searched again whenever the
    vehicle is not where the last way said it would be, or the world model changed (its
    `version`); otherwise the rest of the last way is followed."""

    def __init__(self, max_expansions: int = MAX_EXPANSIONS) -> None:
        self.max_expansions = max_expansions
        self._way: list[Cell] = []
        self._version = -1

    def action(self, model: WorldModel, cell: Cell, heading: int) -> SurfaceGuidance:
        """The next simple action of the way up from (cell, heading); action None with an
        empty reason at the surface, with the reason when the world model holds no way."""
        if cell[2] == 0:
            return SurfaceGuidance(None)
        if self._way and self._way[0] == cell:
            self._way.pop(0)
        if not self._way or model.version != self._version or not _adjacent(cell, self._way[0]):
            way = way_up(model, cell, self.max_expansions)
            if way is None:
                self._way = []
                return SurfaceGuidance(
                    None,
                    f"no way to the surface from {list(cell)} in the world model: every "
                    f"way up is blocked ({len(model.blocked)} cells known to be blocked)",
                )
            self._way, self._version = way, model.version
        return SurfaceGuidance(steer(cell, heading, self._way[0]))


def _adjacent(a: Cell, b: Cell) -> bool:
    return abs(a[0] - b[0]) + abs(a[1] - b[1]) + abs(a[2] - b[2]) == 1
