"""The 3D grid, compass headings and the vehicle's simple actions (thesis 1.3, 5.2).

Cells are integer (x, y, z) triples; z = 0 is the surface and a larger z is deeper. A move
that would leave the grid leaves the vehicle where it is (thesis 5.2).

Headings are the four compass directions, indexed clockwise: N (+y), E (+x), S (-y), W (-x).
The simple actions are relative to the heading: forward, backward, turn left, turn right,
up, down, and hover (station keeping).
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import overload

import numpy as np
from numpy.typing import NDArray

Cell = tuple[int, int, int]

HEADING_NAMES = ("N", "E", "S", "W")
HEADING_VECTORS = np.array([[0, 1, 0], [1, 0, 0], [0, -1, 0], [-1, 0, 0]], dtype=np.int64)
N_HEADINGS = 4


class SimpleAction(IntEnum):
    """The vehicle's simple actions; their order is the MDP's action index."""

    FORWARD = 0
    BACKWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    UP = 4
    DOWN = 5
    HOVER = 6

    @property
    def label(self) -> str:
        return self.name.lower()


ACTION_NAMES = tuple(a.label for a in SimpleAction)
N_ACTIONS = len(SimpleAction)
UP_VECTOR = np.array([0, 0, -1], dtype=np.int64)


def heading_index(name: str) -> int:
    """The index of a compass heading name ('N', 'E', 'S', 'W')."""
    return HEADING_NAMES.index(name.upper())


def action_effect(
    action: NDArray[np.integer] | int, heading: NDArray[np.integer] | int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Displacement and new heading of each (action, heading) pair, vectorised.

    Returns (delta (..., 3), new_heading (...)).
    """
    a = np.asarray(action, dtype=np.int64)
    h = np.asarray(heading, dtype=np.int64)
    a, h = np.broadcast_arrays(a, h)
    delta = np.zeros((*a.shape, 3), dtype=np.int64)
    fwd = HEADING_VECTORS[h]
    delta = np.where((a == SimpleAction.FORWARD)[..., None], fwd, delta)
    delta = np.where((a == SimpleAction.BACKWARD)[..., None], -fwd, delta)
    delta = np.where((a == SimpleAction.UP)[..., None], UP_VECTOR, delta)
    delta = np.where((a == SimpleAction.DOWN)[..., None], -UP_VECTOR, delta)
    new_h = np.where(a == SimpleAction.TURN_LEFT, (h - 1) % N_HEADINGS, h)
    new_h = np.where(a == SimpleAction.TURN_RIGHT, (h + 1) % N_HEADINGS, new_h)
    return delta, new_h


@dataclass(frozen=True)
class Grid:
    """A bounded nx x ny x nz grid of cells."""

    nx: int = 30
    ny: int = 30
    nz: int = 30

    @property
    def shape(self) -> Cell:
        return (self.nx, self.ny, self.nz)

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny * self.nz

    def contains(self, cell: Cell) -> bool:
        x, y, z = cell
        return 0 <= x < self.nx and 0 <= y < self.ny and 0 <= z < self.nz

    def in_bounds(self, cells: NDArray[np.integer]) -> NDArray[np.bool_]:
        """Vectorised containment test for an (..., 3) array of cells."""
        c = np.asarray(cells)
        return (
            (c[..., 0] >= 0)
            & (c[..., 0] < self.nx)
            & (c[..., 1] >= 0)
            & (c[..., 1] < self.ny)
            & (c[..., 2] >= 0)
            & (c[..., 2] < self.nz)
        )

    def cell_index(self, cells: NDArray[np.integer]) -> NDArray[np.int64]:
        """Flat index x * ny * nz + y * nz + z of an (..., 3) array of cells."""
        c = np.asarray(cells, dtype=np.int64)
        return (c[..., 0] * self.ny + c[..., 1]) * self.nz + c[..., 2]

    def all_cells(self) -> NDArray[np.int64]:
        """Every cell as an (n_cells, 3) array, in flat-index order."""
        x, y, z = np.meshgrid(
            np.arange(self.nx), np.arange(self.ny), np.arange(self.nz), indexing="ij"
        )
        return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.int64)

    def occupancy(self, cells: Collection[Cell]) -> NDArray[np.bool_]:
        """A boolean (nx, ny, nz) array, True at the given cells (a copy of an Occupancy's
        array; a box is filled as a slice; cells outside the grid are left out)."""
        from auvplan.world.occupancy import Occupancy

        return Occupancy.of(self.shape, cells).array.copy()


@dataclass(frozen=True)
class BoxCells(Sequence[Cell]):
    """The cells of the inclusive box lo..hi, in (x, y, z) order, without listing them: a
    read-only sequence (len, index, iteration, ``in``) whose memory does not grow with the
    box. An :class:`~auvplan.world.occupancy.Occupancy` fills it as one slice."""

    lo: Cell
    hi: Cell

    @property
    def shape(self) -> Cell:
        return (
            max(0, self.hi[0] - self.lo[0] + 1),
            max(0, self.hi[1] - self.lo[1] + 1),
            max(0, self.hi[2] - self.lo[2] + 1),
        )

    def __len__(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @overload
    def __getitem__(self, i: int) -> Cell: ...
    @overload
    def __getitem__(self, i: slice) -> list[Cell]: ...
    def __getitem__(self, i: int | slice) -> Cell | list[Cell]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        j = i + n if i < 0 else i
        if not 0 <= j < n:
            raise IndexError(f"box cell index {i} out of range for {n} cells")
        _, ny, nz = self.shape
        x, yz = divmod(j, ny * nz)
        y, z = divmod(yz, nz)
        return (self.lo[0] + x, self.lo[1] + y, self.lo[2] + z)

    def __iter__(self) -> Iterator[Cell]:
        lo, hi = self.lo, self.hi
        for x in range(lo[0], hi[0] + 1):
            for y in range(lo[1], hi[1] + 1):
                for z in range(lo[2], hi[2] + 1):
                    yield (x, y, z)

    def __contains__(self, cell: object) -> bool:
        try:
            return all(self.lo[i] <= cell[i] <= self.hi[i] for i in range(3))  # type: ignore[index]
        except (TypeError, IndexError):
            return False


def box_cells(lo: Cell, hi: Cell) -> list[Cell]:
    """All cells of the inclusive box lo..hi."""
    return [
        (x, y, z)
        for x in range(lo[0], hi[0] + 1)
        for y in range(lo[1], hi[1] + 1)
        for z in range(lo[2], hi[2] + 1)
    ]


def chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2]))
