"""Closed-loop steering on the grid: the next simple action toward a cell or a heading."""

from __future__ import annotations

from auvplan.world.grid import HEADING_VECTORS, Cell, SimpleAction


def steer(cell: Cell, heading: int, target: Cell) -> int | None:
    """The next simple action that brings the vehicle toward `target`, or None if there.

    Vertical first when the target is shallower (surfacing is the safe direction), then the
    horizontal axis with the larger gap: turn to face it, then move forward.
    """
    dz = target[2] - cell[2]
    if dz < 0:
        return int(SimpleAction.UP)
    dx, dy = target[0] - cell[0], target[1] - cell[1]
    if dx == 0 and dy == 0:
        return int(SimpleAction.DOWN) if dz > 0 else None
    if abs(dx) >= abs(dy):
        want = (1 if dx > 0 else -1, 0)
    else:
        want = (0, 1 if dy > 0 else -1)
    want_h = next(h for h in range(4) if tuple(HEADING_VECTORS[h][:2]) == want)
    if want_h == heading:
        return int(SimpleAction.FORWARD)
    if want_h == (heading + 2) % 4:
        return int(SimpleAction.BACKWARD)
    return int(SimpleAction.TURN_RIGHT if want_h == (heading + 1) % 4 else SimpleAction.TURN_LEFT)


def steer_heading(heading: int, target_heading: int) -> int | None:
    """The turn toward `target_heading`, or None when the vehicle faces it."""
    if heading == target_heading:
        return None
    return int(
        SimpleAction.TURN_RIGHT if target_heading == (heading + 1) % 4 else SimpleAction.TURN_LEFT
    )
