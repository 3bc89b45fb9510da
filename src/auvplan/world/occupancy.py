"""Blocked cells as an occupancy grid with the API of a set of cells.

A world of up to 500 x 500 x 500 cells with a large obstacle holds millions of blocked
cells: as a Python set of tuples that is about 100 bytes a cell (GBs), and every copy,
difference or scan of it costs as much. :class:`Occupancy` keeps one bool per cell of the
grid (125 MB at 500^3, whatever is blocked), and answers the set operations the rest of the
code uses:

* ``cell in occ`` (False for cells outside the grid), ``len(occ)``, ``bool(occ)``;
* iteration over the blocked cells in (x, y, z) order, so ``sorted(occ) == list(occ)``;
* ``occ.add(cell)``, ``occ.discard(cell)``, ``occ.update(cells, ...)`` (returning how many
  were new), ``occ |= cells``; set algebra with plain sets (``cells - occ``, ``occ & cells``,
  ...) gives plain sets;
* box operations that never enumerate cells: :meth:`Occupancy.add_box` fills an obstacle's
  box, :meth:`Occupancy.box` is a local view, :meth:`Occupancy.cells_within` lists the
  blocked cells near a point (what an imaging sonar sees).

Cells outside the grid are never stored (no move can reach them, and the grid's edge
already stops the vehicle). :class:`OccupancyField` makes a dataclass attribute of this type
that converts whatever iterable of cells is assigned to it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, MutableSet
from itertools import islice
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import BoxCells, Cell

#: Cells converted to an index array at a time when updating from a plain iterable.
UPDATE_BATCH = 1 << 16


class Occupancy(MutableSet[Cell]):
    """The blocked cells of a grid of ``shape`` (see the module docstring)."""

    __slots__ = ("_count", "_shape", "array")

    def __init__(self, shape: tuple[int, int, int], cells: Iterable[Cell] = ()) -> None:
        self.array: NDArray[np.bool_] = np.zeros(shape, dtype=bool)
        self._shape = (int(shape[0]), int(shape[1]), int(shape[2]))
        self._count = 0
        self.update(cells)

    @classmethod
    def of(cls, shape: tuple[int, int, int], cells: Iterable[Cell]) -> Occupancy:
        """``cells`` itself when it is an Occupancy of this shape, else a new one."""
        if isinstance(cells, Occupancy) and cells.array.shape == tuple(shape):
            return cells
        return cls(shape, cells)

    # ------------------------------------------------------------------ the set API
    def __contains__(self, cell: object) -> bool:
        try:
            x, y, z = cast(Cell, cell)
            nx, ny, nz = self._shape
            return 0 <= x < nx and 0 <= y < ny and 0 <= z < nz and self.array.item(x, y, z)
        except (TypeError, ValueError):  # not three integer coordinates
            return False

    def __len__(self) -> int:
        return self._count

    def __bool__(self) -> bool:
        return self._count > 0

    def __iter__(self) -> Iterator[Cell]:
        """The blocked cells in (x, y, z) order, one x-slab at a time."""
        for x in np.flatnonzero(self.array.any(axis=(1, 2))).tolist():
            ys, zs = np.nonzero(self.array[x])
            for y, z in zip(ys.tolist(), zs.tolist(), strict=True):
                yield (x, y, z)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Occupancy):
            return self._count == other._count and np.array_equal(self.array, other.array)
        return super().__eq__(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Occupancy(shape={self.array.shape}, blocked={self._count})"

    @classmethod
    def _from_iterable(cls, it: Iterable[Any]) -> set[Any]:
        """Set algebra (``-``, ``&``, ``|``, ``^``) with an Occupancy gives a plain set."""
        return set(it)

    def add(self, value: Cell) -> None:
        self._add_array(np.asarray([value], dtype=np.int64))

    def discard(self, value: Cell) -> None:
        if value in self:
            self.array[value] = False
            self._count -= 1

    def update(self, *others: Iterable[Cell]) -> int:
        """Block the cells of every iterable (an Occupancy or a box is added whole, other
        iterables in batches); the number of cells that were not blocked before."""
        new = 0
        for cells in others:
            if isinstance(cells, Occupancy):
                new += self._add_mask(cells.array)
            elif isinstance(cells, BoxCells):
                new += self.add_box(cells.lo, cells.hi)
            else:
                it = iter(cells)
                while batch := list(islice(it, UPDATE_BATCH)):
                    new += self._add_array(np.asarray(batch, dtype=np.int64).reshape(-1, 3))
        return new

    def __ior__(self, it: Iterable[Cell]) -> Occupancy:  # type: ignore[override,misc]
        self.update(it)
        return self

    def copy(self) -> Occupancy:
        out = Occupancy((self.array.shape[0], self.array.shape[1], self.array.shape[2]))
        out.array[...] = self.array
        out._count = self._count
        return out

    # ------------------------------------------------------------------ boxes
    def _slices(self, lo: Cell, hi: Cell) -> tuple[slice, slice, slice]:
        """The inclusive box lo..hi clipped to the grid, as slices."""
        shape = self.array.shape
        return (
            slice(max(lo[0], 0), min(hi[0], shape[0] - 1) + 1),
            slice(max(lo[1], 0), min(hi[1], shape[1] - 1) + 1),
            slice(max(lo[2], 0), min(hi[2], shape[2] - 1) + 1),
        )

    def box(self, lo: Cell, hi: Cell) -> NDArray[np.bool_]:
        """A view of the occupancy of the inclusive box lo..hi (clipped to the grid)."""
        return self.array[self._slices(lo, hi)]

    def add_box(self, lo: Cell, hi: Cell, keep_free: Cell | None = None) -> int:
        """Block every cell of the inclusive box lo..hi (clipped to the grid) except
        ``keep_free`` (a cell that must stay free: where the vehicle is); the number of
        cells newly blocked."""
        view = self.box(lo, hi)
        free = keep_free is not None and keep_free not in self
        new = view.size - int(np.count_nonzero(view))
        view[...] = True
        self._count += new
        if free and keep_free is not None and keep_free in self:
            self.discard(keep_free)
            new -= 1
        return new

    def cells_within(self, center: Cell, radius: int) -> set[Cell]:
        """The blocked cells within Chebyshev ``radius`` of ``center``: a scan of the local
        cube only."""
        lo = (center[0] - radius, center[1] - radius, center[2] - radius)
        hi = (center[0] + radius, center[1] + radius, center[2] + radius)
        sl = self._slices(lo, hi)
        found = np.argwhere(self.array[sl])
        if found.size == 0:
            return set()
        found += np.array([sl[0].start, sl[1].start, sl[2].start])
        return {(int(x), int(y), int(z)) for x, y, z in found.tolist()}

    def any_within(self, center: Cell, radius: int) -> bool:
        lo = (center[0] - radius, center[1] - radius, center[2] - radius)
        hi = (center[0] + radius, center[1] + radius, center[2] + radius)
        return bool(self.box(lo, hi).any())

    # ------------------------------------------------------------------ internals
    def _add_mask(self, mask: NDArray[np.bool_]) -> int:
        if mask.shape != self.array.shape:
            raise ValueError(f"occupancy of shape {mask.shape} for a grid {self.array.shape}")
        new = int(np.count_nonzero(mask & ~self.array))
        self.array |= mask
        self._count += new
        return new

    def _add_array(self, cells: NDArray[np.int64]) -> int:
        shape = np.asarray(self.array.shape)
        inside = np.all((cells >= 0) & (cells < shape), axis=1)
        if not inside.all():
            cells = cells[inside]
        flat_idx = np.unique(np.ravel_multi_index(cells.T, self.array.shape))
        flat = self.array.reshape(-1)
        new = int(np.count_nonzero(~flat[flat_idx]))
        flat[flat_idx] = True
        self._count += new
        return new


class OccupancyField:
    """A dataclass field holding an :class:`Occupancy` of the owner's ``grid``: any iterable
    of cells assigned to it (in the constructor too) is converted; an Occupancy of the same
    shape is kept as it is (shared, as assigning a set shares it). Its default is empty.
    The owner must define ``grid`` before this field."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = "_" + name

    def __get__(self, obj: object, objtype: type | None = None) -> Occupancy:
        if obj is None:
            return ()  # type: ignore[return-value]  # the dataclass default: no cells
        occ: Occupancy = obj.__dict__[self._name]
        return occ

    def __set__(self, obj: object, value: Iterable[Cell]) -> None:
        shape = obj.grid.shape  # type: ignore[attr-defined]
        obj.__dict__[self._name] = Occupancy.of(shape, value)
