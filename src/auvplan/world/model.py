"""The vehicle's world model: what it believes, built only from what it has perceived.

It starts from the mission description (the grid, the charted pipeline, known obstacles)
and grows with perceptions: obstacles seen by the sonar, currents felt as drift, the whale's
last sighting. `version` increases whenever the belief changes in a way that can change a
plan, so the executive knows when the plan it runs was made on an outdated model.

Known obstacles are an :class:`~auvplan.world.occupancy.Occupancy` (one bool per cell, with
the API of a set of cells), so a world of 500^3 cells with a large charted obstacle holds
its belief in bounded memory; assigning any iterable of cells to ``blocked`` converts it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import Cell, Grid
from auvplan.world.objects import Pipeline
from auvplan.world.occupancy import OccupancyField
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief

#: The strength assumed for a believed current cell, at least (a felt current is real).
MIN_BELIEVED_STRENGTH = 0.05


@dataclass
class BelievedCurrent:
    """A current the vehicle has felt: the cells it believes the current covers, its
    direction, and per-cell counts of the steps spent there and the pushes felt.

    Strength of a cell: pushes / steps measured in that cell (the maximum-likelihood value of
    the push probability); a believed cell not yet visited is assumed as strong as the
    strongest cell measured (the cautious guess: a current is a coherent body of water).
    A push felt counts its amount: 1 for the grid's whole-cell push, the fraction
    min(1, speed · Δt / s) for a current measured in metres (sim/continuous.py), so the
    strength is the mean drift per step in cells either way.
    """

    direction: Cell
    cells: set[Cell] = field(default_factory=set)
    pushes: dict[Cell, float] = field(default_factory=dict)
    visits: dict[Cell, int] = field(default_factory=dict)
    _records: int = field(default=0, init=False, repr=False, compare=False)
    _field: tuple[object, tuple[NDArray[np.int64], NDArray[np.float64]]] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    @property
    def strength(self) -> float:
        return max((self.pushes.get(c, 0) / n for c, n in self.visits.items()), default=0.0)

    def strength_at(self, cell: Cell) -> float:
        n = self.visits.get(cell, 0)
        return self.pushes.get(cell, 0) / n if n else self.strength

    def record(self, cell: Cell, pushed: bool, amount: float = 1.0) -> None:
        self._records += 1
        self.visits[cell] = self.visits.get(cell, 0) + 1
        if pushed:
            self.pushes[cell] = self.pushes.get(cell, 0) + amount

    def field(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The believed cells, sorted (m, 3), and each one's strength, at least
        MIN_BELIEVED_STRENGTH (read-only arrays). The last answer is kept until a step is
        recorded or the cells change (they only grow: a believed cell is never dropped), so
        the planner's several reads of one replan sort the cells once."""
        key = (id(self.cells), len(self.cells), self._records)
        if self._field is not None and self._field[0] == key:
            return self._field[1]
        out = self._computed_field()
        for a in out:
            a.setflags(write=False)
        self._field = (key, out)
        return out

    def _computed_field(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        cells = sorted(self.cells)
        default = self.strength  # for believed cells not visited yet
        measured = [
            self.pushes.get(c, 0) / self.visits[c] if c in self.visits else default for c in cells
        ]
        arr = np.array(cells, dtype=np.int64).reshape(-1, 3)
        return arr, np.maximum(np.asarray(measured, dtype=np.float64), MIN_BELIEVED_STRENGTH)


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
    blocked: OccupancyField = OccupancyField()  # noqa: RUF009 - a descriptor: converts sets
    currents: list[BelievedCurrent] = field(default_factory=list)
    current_spread: int = 1
    whale: WhaleTrack | None = None
    whale_belief: WhaleBelief | None = None
    version: int = 0
    _observed_step: int = -1

    # ---------------------------------------------------------------- updates
    def add_blocked(self, cells: Iterable[Cell]) -> bool:
        """Record obstacle cells seen by the sonar; True if any is new."""
        new = self.blocked.update(cells)
        if new:
            self.version += 1
        return bool(new)

    def feel_current(
        self, origin: Cell, cell: Cell, pushed: Cell | None, amount: float = 1.0
    ) -> bool:
        """Update the current belief after a step from `origin` that ended in `cell`.

        `pushed` is the drift the status monitor measured, or None when the vehicle arrived
        where it meant to; `amount` in (0, 1] how much of a push per step it is (the grid: 1;
        in metres the speed felt · Δt / s, BelievedCurrent). The push acted on the step
        started in `origin` (the current at the cell the vehicle left, as in the
        simulator), so the counts go to `origin`; a new
        push also marks the cells within `current_spread` of it as believed current.
        Returns True when the believed region grew.
        """
        for cur in self.currents:
            if origin in cur.cells:
                cur.record(origin, pushed == cur.direction, amount)
        if pushed is None:
            return False
        known = next((c for c in self.currents if c.direction == pushed), None)
        if known is None:
            known = BelievedCurrent(pushed)
            known.record(origin, True, amount)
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

    def observe_whale(
        self, camera: Camera, cell: Cell, heading: int, detected: Cell | None, step: int
    ) -> None:
        """One step's camera observation of the whale: a detection at `detected`, or None
        (looked from (cell, heading) and saw nothing). A detection extends the sightings;
        the belief, if the mission keeps one, first predicts the whale's motion since the
        last observation, then weighs its particles by this one (non-detections too)."""
        if detected is not None:
            self.see_whale(detected, step)
        b = self.whale_belief
        if b is None:
            return
        for _ in range(max(0, step - max(self._observed_step, 0))):
            b.predict()
        if step > self._observed_step:
            b.update(camera, cell, heading, detected)
            self._observed_step = step

    def see_whale(self, cell: Cell, step: int) -> None:
        if self.whale is None:
            self.whale = WhaleTrack([(cell, step)])
        else:
            self.whale.add(cell, step)

    def lose_whale(self) -> None:
        self.whale = None

    def predicted_whale(self, step: int) -> Cell | None:
        """Where the whale most probably is at `step`: the belief's mean cell when the
        mission keeps a belief (it goes on filtering after the track is given up), else
        the sightings' straight-line prediction; None when nothing is known."""
        b = self.whale_belief
        if b is not None and b.started:
            return b.cell()
        return None if self.whale is None else self.whale.predict(step)

    # ---------------------------------------------------------------- queries
    def is_blocked(self, cell: Cell) -> bool:
        return cell in self.blocked or not self.grid.contains(cell)

    def has_currents(self) -> bool:
        """Does the model believe in a current anywhere?"""
        return any(cur.cells for cur in self.currents)

    def current_fields(
        self, lo: Cell | None = None, hi: Cell | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Believed current of every cell of the inclusive box lo..hi (default: the whole
        grid), in the box's flat (x, y, z) order: direction (m, 3) and strength (m,), 0 where
        none is believed. Only the box is allocated (a planning box, not the whole grid)."""
        lo = (0, 0, 0) if lo is None else lo
        hi = (self.grid.nx - 1, self.grid.ny - 1, self.grid.nz - 1) if hi is None else hi
        return self.box_current_fields([(lo, hi)])[0]

    def box_current_fields(
        self, boxes: Sequence[tuple[Cell, Cell]]
    ) -> list[tuple[NDArray[np.int64], NDArray[np.float64]]]:
        """:meth:`current_fields` of each box (lo, hi), the believed cells read once."""
        believed = [(cur.direction, *cur.field()) for cur in self.currents if cur.cells]
        return [_fill_box(believed, lo, hi) for lo, hi in boxes]

    def currents_at(
        self, cells: NDArray[np.integer]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Believed current (direction (n, 3), strength (n,)) at each of the cells (n, 3)."""
        query = self.grid.cell_index(np.asarray(cells, dtype=np.int64).reshape(-1, 3))
        direction = np.zeros((len(query), 3), dtype=np.int64)
        strength = np.zeros(len(query), dtype=np.float64)
        for cur in self.currents:
            if not cur.cells:
                continue
            believed, values = cur.field()
            flat = self.grid.cell_index(believed)  # sorted, as the cells are
            pos = np.minimum(np.searchsorted(flat, query), len(flat) - 1)
            hit = flat[pos] == query
            direction[hit] = cur.direction
            strength[hit] = values[pos[hit]]
        return direction, strength

    def near_blocked(self, cell: Cell, radius: int) -> bool:
        """Is a known obstacle within Chebyshev ``radius`` of the cell? (a local look)"""
        return self.blocked.any_within(cell, radius)


Believed = tuple[Cell, NDArray[np.int64], NDArray[np.float64]]


def _fill_box(
    believed: list[Believed], lo: Cell, hi: Cell
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Direction (m, 3) and strength (m,) of the box lo..hi from the believed currents
    (direction, sorted cells, strengths), later currents over earlier ones."""
    shape = np.array([hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1])
    n = int(shape.prod())
    direction = np.zeros((n, 3), dtype=np.int64)
    strength = np.zeros(n, dtype=np.float64)
    for d, cells, values in believed:
        rel = cells - np.asarray(lo, dtype=np.int64)
        inside = np.all((rel >= 0) & (rel < shape), axis=1)
        r = rel[inside]
        idx = (r[:, 0] * shape[1] + r[:, 1]) * shape[2] + r[:, 2]
        direction[idx] = d
        strength[idx] = values[inside]
    return direction, strength
