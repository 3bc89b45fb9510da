"""The local metric frame and the map: grid cells <-> metres, yaw <-> compass headings.

The local frame (the one frame of the continuous world)
--------------------------------------------------------
Every position of the continuous world (vehicle, currents, obstacles, pipeline, whale) is in
one local metric frame, in metres:

* x points **east**, y points **north**, z is the **depth**, positive **down** (z = 0 is
  the sea surface). With z down this triple is left-handed; it is the grid's own convention
  (a larger cell z is deeper), so a cell and a point read the same way.
* yaw ψ (radians, in (-π, π]) is measured from east (+x) towards north (+y),
  counter-clockwise seen from above: the forward unit vector in the horizontal plane is
  (cos ψ, sin ψ). ψ = 0 faces east, π/2 north, π west, -π/2 south. (A compass bearing,
  clockwise from north, is π/2 - ψ.) The body frame of auvplan.dynamics is x forward,
  y to port, heave positive down; its kinematics and these conventions are the same.
* time t is in seconds from the mission's start; velocities are in m/s.

The ROS side (REP-103 "Standard Units of Measure and Coordinate Conventions", REP-105
"Coordinate Frames for Mobile Platforms"): a ``map``/``odom`` frame in ENU is
(x_enu, y_enu, z_enu) = (x, y, -z) with the same yaw (REP-103's yaw: 0 faces +x, east,
counter-clockwise positive); an ``_ned`` frame (x north, y east, z down) is
(x_ned, y_ned, z_ned) = (y, x, z) with yaw_ned = π/2 - ψ. :func:`to_enu` and :func:`to_ned`
do the conversion; the exporters (export/scene.py) already place a grid cell at
(x·s, y·s, -z·s) in ENU, which is this module's cell centre.

The map
-------
The mission adapter plans on a grid of cells of side ``cell_size_m`` = s. Cell (i, j, k)
is the cube of points p with

    (i - ½)·s <= x < (i + ½)·s,  (j - ½)·s <= y < (j + ½)·s,  (k - ½)·s <= z < (k + ½)·s,

so its **centre is (i·s, j·s, k·s)** and the containing cell of a point is
round-half-up(p / s) = floor(p / s + ½). This choice keeps every existing mission file
valid: a file's point given in cells (``world.units: cells``, the default) means the cell
centre p = cell·s; the surface cell k = 0 is centred on depth 0, the surface itself; the
exporters' and ROS bridge's "cell times s" and "round to the nearest cell" already agree
with it. With ``world.units: m`` a file gives metres, used as they are. The map covers
[-s/2, (n - ½)·s) on each axis; the part of the surface cell above z = 0 is air.

Default cell size: 5 m. The thesis's step is 10 s and one simple action moves one cell, so
the cell is what the vehicle covers in a step at its cruise speed: 0.5 m/s (about 1 knot, a
typical survey speed of a small inspection ROV/AUV such as LUMA, whose 5 x 1000 W thrusters
push a hull of about 1 m; half the dynamics model's top surge speed of 1.0 m/s) gives 5 m.
A 5 m cell also holds the hull with a few hull lengths of margin, so "the next cell is
free" is a meaningful check, and a 30-cell world is a 150 m box, the scale of an intake
pipeline inspection.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.errors import AuvplanError
from auvplan.world.grid import HEADING_VECTORS, N_HEADINGS, Cell, Grid

DEFAULT_CELL_SIZE_M = 5.0  # metres: cruise speed 0.5 m/s x the thesis's 10 s step
DEFAULT_STEP_SECONDS = 10.0  # the thesis's step, s
DEFAULT_CRUISE_SPEED_MPS = DEFAULT_CELL_SIZE_M / DEFAULT_STEP_SECONDS  # 0.5 m/s
MAX_CELL_SIZE_M = 1000.0

Units = Literal["cells", "m"]


class FrameError(AuvplanError):
    """A point or cell outside the map, or a map with an impossible size."""


def yaw_of_heading(heading: int) -> float:
    """The yaw ψ (radians, from east counter-clockwise, in (-π, π]) a compass heading index
    faces: N=0 -> π/2, E=1 -> 0, S=2 -> -π/2, W=3 -> π; i.e. ψ = atan2(v_y, v_x) of
    ``HEADING_VECTORS[heading]``."""
    v = HEADING_VECTORS[int(heading) % N_HEADINGS]
    return math.atan2(float(v[1]), float(v[0]))


def heading_of_yaw(yaw: float | ArrayLike) -> Any:
    """The nearest compass heading index of a yaw (radians): the quarter turn
    q = round(ψ / (π/2)) mod 4 (0: east, 1: north, 2: west, 3: south) maps to the index
    (1 - q) mod 4 (N=0, E=1, S=2, W=3); a yaw exactly between two headings goes to the
    even quarter (numpy's round half to even). Vectorised; a scalar in, an int out."""
    q = np.mod(np.round(np.asarray(yaw, dtype=np.float64) / (math.pi / 2)), 4).astype(np.int64)
    h = np.mod(1 - q, N_HEADINGS)
    return int(h) if h.ndim == 0 else h


def forward_vector(yaw: float | ArrayLike) -> NDArray[np.float64]:
    """The horizontal forward unit vector (cos ψ, sin ψ, 0) of each yaw, shape (..., 3)."""
    y = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.cos(y), np.sin(y), np.zeros_like(y)], axis=-1)


def wrap_angle(angle: float | ArrayLike) -> Any:
    """An angle wrapped into (-π, π] (the dynamics' yaw range): π - ((π - a) mod 2π)."""
    a = math.pi - np.mod(math.pi - np.asarray(angle, dtype=np.float64), 2 * math.pi)
    return float(a) if a.ndim == 0 else a


def to_enu(points: ArrayLike) -> NDArray[np.float64]:
    """Local points (x east, y north, z depth) in REP-103 ENU: (x, y, -z)."""
    p = np.array(points, dtype=np.float64)
    p[..., 2] = -p[..., 2]
    return p


def to_ned(points: ArrayLike) -> NDArray[np.float64]:
    """Local points in REP-103 NED (x north, y east, z down): (y, x, z)."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 1], p[..., 0], p[..., 2]], axis=-1)


def yaw_to_ned(yaw: float) -> float:
    """A local yaw (from east, counter-clockwise) as a NED yaw (from north, clockwise):
    π/2 - ψ, wrapped into (-π, π]."""
    return float(wrap_angle(math.pi / 2 - yaw))


@dataclass(frozen=True)
class MapFrame:
    """The map: a grid of ``shape`` = (nx, ny, nz) cells of side ``cell_size_m`` = s on the
    local frame; cell (i, j, k) has its centre at (i·s, j·s, k·s) (see the module's
    docstring for the rule and why)."""

    cell_size_m: float = DEFAULT_CELL_SIZE_M
    shape: tuple[int, int, int] = (30, 30, 30)

    def __post_init__(self) -> None:
        s = self.cell_size_m
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s):
            raise FrameError(f"cell_size_m: must be a finite number of metres, got {s!r}")
        if not 0.0 < s <= MAX_CELL_SIZE_M:
            raise FrameError(f"cell_size_m: must be in (0, {MAX_CELL_SIZE_M:g}] m, got {s!r}")
        shape = tuple(self.shape)
        if len(shape) != 3 or not all(isinstance(n, int | np.integer) and n >= 1 for n in shape):
            raise FrameError(f"shape: must be three ints >= 1, got {self.shape!r}")
        object.__setattr__(self, "cell_size_m", float(s))
        object.__setattr__(self, "shape", tuple(int(n) for n in shape))

    @classmethod
    def from_grid(cls, grid: Grid, cell_size_m: float = DEFAULT_CELL_SIZE_M) -> MapFrame:
        """The map of a :class:`~auvplan.world.grid.Grid` at ``cell_size_m``."""
        return cls(cell_size_m, (grid.nx, grid.ny, grid.nz))

    # ---------------------------------------------------------------- bounds
    @property
    def lower_m(self) -> NDArray[np.float64]:
        """The map's low corner in metres: (-s/2, -s/2, -s/2)."""
        return np.full(3, -0.5 * self.cell_size_m)

    @property
    def upper_m(self) -> NDArray[np.float64]:
        """The map's high corner in metres (exclusive): ((n - ½)·s) per axis."""
        return (np.asarray(self.shape, dtype=np.float64) - 0.5) * self.cell_size_m

    def contains_cell(self, cells: ArrayLike) -> Any:
        """Whether each cell (..., 3) is on the map: 0 <= c < n per axis."""
        c = np.asarray(cells)
        inside = np.all((c >= 0) & (c < np.asarray(self.shape)), axis=-1)
        return bool(inside) if inside.ndim == 0 else inside

    def contains_point(self, points: ArrayLike) -> Any:
        """Whether each point (..., 3) in metres lies in a cell of the map:
        -s/2 <= p < (n - ½)·s per axis."""
        p = np.asarray(points, dtype=np.float64)
        inside = np.all((p >= self.lower_m) & (p < self.upper_m), axis=-1)
        return bool(inside) if inside.ndim == 0 else inside

    # ---------------------------------------------------------------- cells <-> metres
    def cell_centre(self, cells: ArrayLike) -> NDArray[np.float64]:
        """The centre of each cell (..., 3) in metres: c·s."""
        return np.asarray(cells, dtype=np.float64) * self.cell_size_m

    def cell_box_m(
        self, lo: Sequence[int], hi: Sequence[int]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The metric box covered by the inclusive box of cells lo..hi:
        (lo·s - s/2, hi·s + s/2)."""
        s = self.cell_size_m
        return (
            np.asarray(lo, dtype=np.float64) * s - 0.5 * s,
            np.asarray(hi, dtype=np.float64) * s + 0.5 * s,
        )

    def containing_cell(self, points: ArrayLike) -> NDArray[np.int64]:
        """The cell (..., 3) that contains each point in metres: floor(p / s + ½); not
        checked against the map (see :meth:`cell_of`)."""
        p = np.asarray(points, dtype=np.float64)
        return np.floor(p / self.cell_size_m + 0.5).astype(np.int64)

    def cell_of(self, point: ArrayLike, where: str = "point") -> Cell:
        """The map cell of one point in metres; a point off the map (or not finite) raises
        :class:`FrameError` naming `where` and the point."""
        p = np.asarray(point, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise FrameError(f"{where}: must be three finite metres, got {np.asarray(point)!r}")
        if not self.contains_point(p):
            raise FrameError(
                f"{where}: {p.tolist()} m is off the map "
                f"[{self.lower_m.tolist()}, {self.upper_m.tolist()}) m"
            )
        c = self.containing_cell(p)
        return (int(c[0]), int(c[1]), int(c[2]))

    def clip_cell(self, cells: ArrayLike) -> NDArray[np.int64]:
        """Each cell clipped onto the map: min(max(c, 0), n - 1) per axis."""
        return np.clip(np.asarray(cells, dtype=np.int64), 0, np.asarray(self.shape) - 1)

    def to_metres(self, values: ArrayLike, units: Units) -> NDArray[np.float64]:
        """Points of a mission file in metres: cells (``units: cells``) mean cell centres
        c·s; metres (``units: m``) are returned as they are."""
        if units == "cells":
            return self.cell_centre(values)
        if units == "m":
            return np.asarray(values, dtype=np.float64)
        raise FrameError(f"units: must be 'cells' or 'm', got {units!r}")

    def to_cells(self, points: ArrayLike) -> NDArray[np.float64]:
        """Points in metres as fractional cell coordinates p / s (cell centres are
        integers)."""
        return np.asarray(points, dtype=np.float64) / self.cell_size_m
