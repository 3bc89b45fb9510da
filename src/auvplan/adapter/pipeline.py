"""The pipeline tracking MDP, built from the vehicle's world model.

State: (phase, cell, heading), plus one absorbing `done` state. Phase 0 is the approach to
the pipeline's entrance; phase j + 1 is the tracking of leg j. Keeping the leg in the state
makes progress along the pipeline part of the state, so reward cannot be farmed by looping
and the inspection cannot be skipped by cutting to a later leg.

Actions: the seven simple actions (forward, backward, turn left/right, up, down, hover).

Transitions: the action's move (a move out of the grid or into a cell the world model knows
to be blocked leaves the vehicle in place), then, inside a current the model believes in,
a push one cell along its direction with the believed strength as probability (K = 2
successors a row when the boxes hold a believed current, else K = 1). The states of the
cells known blocked are terminal (absorbing, value 0): no move enters them.
Leg j is done when the vehicle reaches the leg's end (projection at the end, within the
sensor's view); the approach is done on reaching the entrance point.

Planning boxes: each phase's states cover the cells of a box around what that phase is
about (the approach: the vehicle and the entrance; leg j: the leg), grown by `margin` cells
on every side and clipped to the grid; a move out of the box is refused like a move out of
the grid. Far-away cells cannot be part of a good plan (every step out of the sensor's view
costs), so the boxes shrink the MDP several times over without changing the plans that
matter. `margin=None` plans on the whole grid. When the way round a current or an obstacle
lies outside them, the adapter widens them (adapter/budget.py): the cells of a coarse
search's path (adapter/search.py) join each phase's box, then the margin doubles, up to the
whole grid.

Approach corridor: when the approach's box (the vehicle and the entrance, far apart in a big
world) would make the model too large, the approach is split into `pieces` boxes along the
straight line from the vehicle to the entrance, each around its stretch of the line grown by
the margin: a corridor. The state of piece i is (piece i, cell, heading); reaching the end
of its stretch (a waypoint cell on the line, moved to the nearest free cell if the world
model knows it blocked) moves the vehicle on to piece i + 1 at the same cell, and only the
last piece ends on the entrance (and earns its reward). The plan then passes through the
waypoints, which in still water costs at most a turn or two per piece more than the best
approach. Only the region's cells are ever allocated: the model, the believed currents and
the known obstacles are all taken box by box.

Rewards (thesis 5.2), for a transition (p, s) -> (p', s') under action a, where
u(s) is the distance along the leg of the projection of s and du = u(s') - u(s) is the
progress the step made along the pipeline (-1, 0 or +1 cell):

    approach:  r = entrance * [p' = 1]                    (+10 at the entrance point)
    tracking:  r = level(d(s')) * max(du, 0)  if the sensor sees the pipeline from s'
               r = lost                       otherwise (the camera cannot see it: -2)
                   - top * max(-du, 0)        (going back along the pipeline)
                   + completion * [p' = done]
    always:    - energy_per_wh * E_f(a, current at s)

E_f is the energy model's step energy E(a, c) (auvplan.vehicle.EnergyModel) at the speed
factor f of the vehicle's thrusters (``VehicleState.speed_factor``, set by a
``thruster_fails`` event: f = min(1, surge_ms(h) / v_cruise)). In continuous mode a forward
move flies the cell at f times the cruise speed, so it lasts Δt / f (sim/continuous.py):
the hotel load runs that much longer, while the thrusters still do the work of one cell.
The planner charges exactly that (:func:`move_energy`):

    E_f(forward, c) = E(forward, c) + P_hotel * Δt * (1/f - 1) / 3600      (Wh)
                    = P_hotel * Δt/f + (P_thrust(forward) + P_current(c)) * Δt
    E_f(a, c)       = E(a, c)                        for every other action

(backward, turns, up, down and hover fly at their own speeds: the simulator slows only the
forward manoeuvre). The slower move's cost is all in its energy: the success
probabilities stay as they are (a slow forward move still reaches its cell), so nothing is
counted twice. At f = 1 E_f is E, bit for bit. The model cache keys on f, so a model built
for the whole thrusters is rebuilt, not patched, after a loss.

level() is the sensor's table by the drift d(s') from the leg (camera: +1 on it, +0.5 and
+0.25 at one and two cells, thesis values), top = level(0). So a step that advances one cell
while tracking at drift d earns the thesis's level(d); a step off the sensor's view earns
the thesis's -2. Unlike a reward on the state alone, reward is paid for *progress*: hovering
over the pipeline earns nothing, and since every cell advanced earns at most top while
every cell gone back costs top, any loop returns at most 0 before energy. Progress made out
of the sensor's view earns nothing, so skipping part of the pipeline forfeits its reward.
The only way to collect reward is to inspect the pipeline, in order, to its end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

# at import, not in _near: loading scipy.ndimage takes ~90 ms, which would fall into the
# first replan after an obstacle is detected
from scipy.ndimage import maximum_filter

from auvplan.adapter._build_kernel import box_neighbours, write_rows
from auvplan.mdp import TabularMDP
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import (
    ACTION_NAMES,
    N_ACTIONS,
    N_HEADINGS,
    Cell,
    Grid,
    SimpleAction,
    action_effect,
)
from auvplan.world.model import WorldModel
from auvplan.world.objects import Pipeline
from auvplan.world.occupancy import Occupancy


@dataclass(frozen=True)
class SensorLevels:
    """Inspection value of a pipeline cell by drift distance; beyond the table: `lost`."""

    name: str
    levels: tuple[float, ...]
    lost: float

    @property
    def view(self) -> int:
        return len(self.levels) - 1

    def level(self, offset: NDArray[np.int64]) -> NDArray[np.float64]:
        table = np.array((*self.levels, self.lost))
        return table[np.minimum(offset, len(self.levels))]


@dataclass(frozen=True)
class PipelineRewardSpec:
    entrance: float
    completion: float
    energy_per_wh: float


@dataclass(frozen=True)
class PhaseBox:
    """The cells of one phase's states: the inclusive box lo..hi, from state `offset` on.
    `goal` is set on an approach piece that is not the last: the waypoint cell that moves
    the vehicle on to the next piece (None: the phase's own completion). `exit_value` is
    paid on reaching the goal of the last box when that is a waypoint (a receding
    horizon's stretch, adapter/horizon.py: the value of the rest of the route)."""

    phase: int
    lo: Cell
    hi: Cell
    offset: int
    goal: Cell | None = None
    exit_value: float = 0.0

    @property
    def shape(self) -> Cell:
        return (
            self.hi[0] - self.lo[0] + 1,
            self.hi[1] - self.lo[1] + 1,
            self.hi[2] - self.lo[2] + 1,
        )

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def n_states(self) -> int:
        return self.n_cells * N_HEADINGS

    def cells(self) -> NDArray[np.int64]:
        return Grid(*self.shape).all_cells() + np.asarray(self.lo, dtype=np.int64)

    def local_index(self, cells: NDArray[np.int64]) -> NDArray[np.int64]:
        """Index of each cell inside the box, -1 for cells outside it."""
        rel = np.asarray(cells, dtype=np.int64) - np.asarray(self.lo, dtype=np.int64)
        shape = np.asarray(self.shape)
        inside = np.all((rel >= 0) & (rel < shape), axis=-1)
        idx = (rel[..., 0] * shape[1] + rel[..., 1]) * shape[2] + rel[..., 2]
        return np.where(inside, idx, -1)


@dataclass
class PipelineMDP:
    """The MDP with its state encoding."""

    mdp: TabularMDP
    boxes: list[PhaseBox]
    pipeline: Pipeline
    sensor: SensorLevels

    @property
    def first_phase(self) -> int:
        return self.boxes[0].phase

    @property
    def done(self) -> int:
        return self.mdp.n_states - 1

    @property
    def block_starts(self) -> NDArray[np.int64]:
        """The first state of each box, then the `done` state: blocks no transition leaves
        for an earlier one (a phase moves on only to the next box, and `done` absorbs), so
        value iteration may solve them from the last (mdp.value_iteration's `blocks`)."""
        return np.array([b.offset for b in self.boxes] + [self.done], dtype=np.int64)

    def encode(self, phase: int, cell: Cell, heading: int) -> int:
        """The state of (phase, cell, heading): in the first of the phase's boxes that holds
        the cell (the approach's pieces overlap; the vehicle starts in the first)."""
        for box in self.boxes:
            if box.phase == phase:
                local = int(box.local_index(np.asarray(cell)))
                if local >= 0:
                    return box.offset + local * N_HEADINGS + heading
        raise ValueError(f"cell {cell} is outside the planning box of phase {phase}")

    def decode(self, s: int) -> tuple[int, Cell, int] | None:
        if s == self.done:
            return None
        box = next(b for b in reversed(self.boxes) if s >= b.offset)
        local, heading = divmod(s - box.offset, N_HEADINGS)
        _, ny, nz = box.shape
        x, yz = divmod(local, ny * nz)
        y, z = divmod(yz, nz)
        return box.phase, (box.lo[0] + x, box.lo[1] + y, box.lo[2] + z), heading


def leg_done(
    pipeline: Pipeline, view: int, phase: int, cells: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """Which cells complete `phase` (0: reaching the entrance; j + 1: the end of leg j)."""
    if phase == 0:
        return np.all(cells == np.asarray(pipeline.entrance), axis=-1)
    seg = pipeline.segments[phase - 1]
    return (seg.along(cells) >= seg.length) & (seg.offset(cells) <= view)


def phase_boxes(
    grid: Grid,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    margin: int | None,
    pieces: int = 1,
    blocked: Occupancy | None = None,
    extra: dict[int, list[Cell]] | None = None,
) -> list[PhaseBox]:
    """The planning box of every phase from `first_phase` on (see the module docstring);
    with `pieces` > 1 (and a margin) the approach is a corridor of that many boxes.
    `extra` adds cells to a phase's box before it is grown by the margin (the way round
    that adapter/search.py found, from the vehicle; a one-box approach only); the box of
    the vehicle's own leg then spans that path and the leg's end, not the part of the leg
    behind the vehicle."""
    boxes: list[PhaseBox] = []
    extra = extra or {}
    segs = pipeline.segments
    for p in range(first_phase, len(segs) + 1):
        offset = boxes[-1].offset + boxes[-1].n_states if boxes else 0
        if p == 0 and margin is not None and pieces > 1:
            boxes += _corridor(grid, pipeline.entrance, vehicle, margin, pieces, blocked, offset)
            continue
        if margin is None:
            lo, hi = (0, 0, 0), (grid.nx - 1, grid.ny - 1, grid.nz - 1)
        else:
            pts = [pipeline.entrance] if p == 0 else [segs[p - 1].start, segs[p - 1].end]
            if p == first_phase and p > 0 and extra.get(p):
                pts = [segs[p - 1].end]  # the path from the vehicle: the leg behind it is done
            pts = pts + extra.get(p, [])
            inside = [vehicle] if p == first_phase else []  # the vehicle must be inside
            lo, hi = _grown_box(grid, pts, margin, inside)
        boxes.append(PhaseBox(p, lo, hi, offset))
    return boxes


def _grown_box(
    grid: Grid, pts: Sequence[Cell], margin: int, extra: Sequence[Cell] = ()
) -> tuple[Cell, Cell]:
    """The bounding box of `pts` grown by `margin`, clipped to the grid, then grown (only if
    needed) to hold the `extra` cells."""
    arr = np.array(pts)
    lo_a = np.maximum(arr.min(0) - margin, 0)
    hi_a = np.minimum(arr.max(0) + margin, np.array(grid.shape) - 1)
    for c in extra:
        lo_a, hi_a = np.minimum(lo_a, np.asarray(c)), np.maximum(hi_a, np.asarray(c))
    return _cell(lo_a), _cell(hi_a)


def _cell(a: NDArray[np.integer[Any]]) -> Cell:
    return (int(a[0]), int(a[1]), int(a[2]))


def corridor_waypoints(start: Cell, end: Cell, pieces: int) -> list[Cell]:
    """`pieces` + 1 cells evenly along the straight line from start to end (both ends
    included), rounded to cells."""
    s, e = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    return [_cell(np.rint(s + (e - s) * k / pieces).astype(np.int64)) for k in range(pieces + 1)]


def _corridor(
    grid: Grid,
    entrance: Cell,
    vehicle: Cell,
    margin: int,
    pieces: int,
    blocked: Occupancy | None,
    offset: int,
) -> list[PhaseBox]:
    """The approach as `pieces` boxes along the line vehicle -> entrance (module doc)."""
    pts = corridor_waypoints(vehicle, entrance, pieces)
    out = []
    for k in range(pieces):
        lo, hi = _grown_box(grid, [pts[k], pts[k + 1]], margin)
        goal = None if k == pieces - 1 else _free_near(pts[k + 1], margin, blocked)
        out.append(PhaseBox(0, lo, hi, offset, goal))
        offset += out[-1].n_states
    return out


def _free_near(cell: Cell, radius: int, blocked: Occupancy | None) -> Cell:
    """`cell`, or when it is known blocked the nearest free cell (Chebyshev, then the
    lowest index) within `radius`; the cell itself when none is free."""
    if blocked is None or cell not in blocked:
        return cell
    lo = (max(cell[0] - radius, 0), max(cell[1] - radius, 0), max(cell[2] - radius, 0))
    hi = (cell[0] + radius, cell[1] + radius, cell[2] + radius)
    free = np.argwhere(~blocked.box(lo, hi)) + np.asarray(lo)
    if free.size == 0:
        return cell
    dist = np.abs(free - np.asarray(cell)).max(axis=1)
    return _cell(free[int(np.argmin(dist))])


def move_energy(
    energy: EnergyModel,
    action: NDArray[np.integer[Any]] | int,
    heading: NDArray[np.integer[Any]] | int,
    current_dir: NDArray[np.integer[Any]] | None = None,
    current_strength: NDArray[np.floating[Any]] | float = 0.0,
    speed_factor: float = 1.0,
) -> NDArray[np.float64]:
    """E_f(a, c) of the module docstring (Wh): the step energy, a forward move's hotel load
    taken over its longer duration Δt / f. f >= 1 (or an invalid f <= 0) gives the energy
    model's own step energy unchanged."""
    e = energy.step_energy(action, heading, current_dir, current_strength)
    if not 0.0 < speed_factor < 1.0:
        return e
    return np.asarray(
        e
        + np.where(
            np.asarray(action) == SimpleAction.FORWARD, slow_extra_wh(energy, speed_factor), 0.0
        )
    )


def slow_extra_wh(energy: EnergyModel, speed_factor: float) -> float:
    """The extra energy of one forward move at speed factor f: P_hotel * Δt * (1/f - 1)
    / 3600 Wh (0 at f >= 1)."""
    if not 0.0 < speed_factor < 1.0:
        return 0.0
    return energy.hotel_power_w * energy.step_seconds * (1.0 / speed_factor - 1.0) / 3600.0


def build_pipeline_mdp(
    grid: Grid,
    model: WorldModel,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
    gamma: float,
    first_phase: int = 0,
    vehicle: Cell | None = None,
    margin: int | None = None,
    speed_factor: float = 1.0,
) -> PipelineMDP:
    """Assemble the successor arrays for phases first_phase .. n_legs (see module doc)."""
    if model.pipeline is None:
        raise ValueError("the world model has no pipeline")
    cache = PipelineModelCache(grid, model.pipeline, rewards, energy, gamma, margin)
    return cache.mdp(model, sensor, first_phase, vehicle, speed_factor=speed_factor)


UNIT_MOVES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, -1], [0, 0, 1], [0, 0, 0]],
    dtype=np.int64,
)
NO_MOVE = 6
_H = np.arange(N_HEADINGS)[:, None]
_A = np.arange(N_ACTIONS)[None, :]
_DELTA, _NEW_H = action_effect(_A, _H)  # (H, A, 3), (H, A)


_MOVE_LOOKUP = np.full(27, NO_MOVE, dtype=np.int64)
_MOVE_LOOKUP[(UNIT_MOVES[:, 0] + 1) * 9 + (UNIT_MOVES[:, 1] + 1) * 3 + UNIT_MOVES[:, 2] + 1] = (
    np.arange(len(UNIT_MOVES))
)


def _move_id(delta: NDArray[np.int64]) -> NDArray[np.int64]:
    """Index into UNIT_MOVES of each displacement (..., 3) with components in -1..1."""
    d = np.asarray(delta, dtype=np.int64)
    return _MOVE_LOOKUP[(d[..., 0] + 1) * 9 + (d[..., 1] + 1) * 3 + d[..., 2] + 1]


_MOVE_ID = _move_id(_DELTA)  # (H, A)


@dataclass
class _BoxTables:
    """What a phase box's rows are built from, apart from the believed currents: the box's
    cells, each cell's neighbour by each unit move (blocked and out-of-box moves stay), and
    the leg geometry (progress u, sensor level, completion) of every cell."""

    box: PhaseBox
    cells: NDArray[np.int64]
    nbr: NDArray[np.int64]
    along: NDArray[np.float64] | None
    level: NDArray[np.float64] | None
    done: NDArray[np.bool_]
    advance_base: NDArray[np.int64]
    last: bool
    sealed: NDArray[np.bool_] | None = None  # the cells known blocked: terminal states


def _neighbours(
    box: PhaseBox, blocked: NDArray[np.bool_], cells: NDArray[np.int64]
) -> NDArray[np.int64]:
    """(m, 7) local index reached from each cell by each unit move; a move out of the box
    (which lies inside the grid) or into a blocked cell (`blocked`: the box's own
    occupancy) leaves the vehicle where it is."""
    return box_neighbours(
        np.ascontiguousarray(cells, dtype=np.int64),
        box.local_index(cells).astype(np.int64),
        UNIT_MOVES,
        np.asarray(box.lo, dtype=np.int64),
        np.asarray(box.shape, dtype=np.int64),
        np.ascontiguousarray(blocked),
    )


def _box_tables(
    i: int,
    boxes: list[PhaseBox],
    pipeline: Pipeline,
    blocked: NDArray[np.bool_],
    sensor: SensorLevels,
) -> _BoxTables:
    """The tables of box i; a step that completes the box moves on to box i + 1 (the last
    box: to `done`)."""
    box = boxes[i]
    cells = box.cells()
    p = box.phase
    last = i == len(boxes) - 1
    if box.goal is not None:
        done = np.all(cells == np.asarray(box.goal), axis=-1)
    else:
        done = leg_done(pipeline, sensor.view, p, cells)
    if last:
        advance_base = np.full(len(cells), box.offset + box.n_states)
    else:
        nxt = boxes[i + 1]
        local = nxt.local_index(cells)
        done &= local >= 0
        advance_base = nxt.offset + np.maximum(local, 0) * N_HEADINGS
    along = level = None
    if p > 0:
        seg = pipeline.segments[p - 1]
        along = seg.along(cells)
        offset = seg.offset(cells)
        level = np.where(offset <= sensor.view, sensor.level(offset), np.nan)
    nbr = _neighbours(box, blocked, cells)
    return _BoxTables(box, cells, nbr, along, level, done, advance_base, last)


def _write_rows(
    t: _BoxTables,
    rows: NDArray[np.int64],
    push: NDArray[np.int64],
    strength: NDArray[np.float64],
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
    mdp_arrays: tuple[NDArray[np.integer[Any]], NDArray[np.float64], NDArray[np.float64]],
    speed_factor: float = 1.0,
) -> None:
    """Write the rows of the box cells `rows` (all headings and actions) into the MDP's
    arrays, given every box cell's believed current (push: UNIT_MOVES index, strength).
    Only the box that ends on the entrance earns the entrance reward (not an approach
    piece that ends on a waypoint), and the completion bonus only the box that ends on the
    pipeline's end; a box that ends on a waypoint pays its `exit_value` there instead."""
    next_state, prob, reward = mdp_arrays
    # E(a, h, current) = e0[h, a] + strength * ek[push, h, a], from the energy model itself
    e_still = np.broadcast_to(energy.step_energy(_A, _H), _MOVE_ID.shape)
    ek = np.stack(
        [energy.step_energy(_A, _H, UNIT_MOVES[d], 1.0) - e_still for d in range(len(UNIT_MOVES))]
    )
    # E_f: a slowed forward move's longer hotel load (module docstring); e0 = E at f = 1
    e0 = np.ascontiguousarray(
        np.broadcast_to(move_energy(energy, _A, _H, None, 0.0, speed_factor), _MOVE_ID.shape)
    )
    tracking = t.along is not None and t.level is not None
    entrance = rewards.entrance if t.box.goal is None else t.box.exit_value
    completion = rewards.completion if t.box.goal is None else t.box.exit_value
    empty = np.zeros(1)
    write_rows(
        rows.astype(np.int64),
        t.nbr,
        _MOVE_ID,
        _NEW_H.astype(np.int64),
        push.astype(np.int64),
        strength.astype(np.float64),
        t.done,
        t.advance_base.astype(np.int64),
        t.last,
        t.box.offset,
        t.along if t.along is not None else empty,
        t.level if t.level is not None else empty,
        tracking,
        sensor.levels[0],
        sensor.lost,
        entrance,
        completion,
        e0,
        ek,
        rewards.energy_per_wh,
        next_state,
        prob,
        reward,
    )


@dataclass
class _BoxFacts:
    """The world-model facts one box's rows encode: its occupancy and believed currents."""

    blocked: NDArray[np.bool_]
    push: NDArray[np.int64]
    strength: NDArray[np.float64]

    @classmethod
    def of(cls, model: WorldModel, boxes: list[PhaseBox]) -> list[_BoxFacts]:
        fields = model.box_current_fields([(b.lo, b.hi) for b in boxes])
        return [
            cls(model.blocked.box(b.lo, b.hi).copy(), _move_id(direction), strength)
            for b, (direction, strength) in zip(boxes, fields, strict=True)
        ]


@dataclass
class _Entry:
    """A built MDP, the tables it came from, and the world-model facts it encodes."""

    pmdp: PipelineMDP
    tables: list[_BoxTables]
    facts: list[_BoxFacts]


def effective_margin(margin: int | None, sensor: SensorLevels) -> int | None:
    """The planning margin used: at least the sensor's view + 1, so that every cell from
    which the sensor sees the pipeline is in the box; None stays None (the whole grid)."""
    return None if margin is None else max(margin, sensor.view + 1)


class PipelineModelCache:
    """Builds the pipeline MDP and keeps it between replans: when only the believed currents
    or the known obstacles changed, it rewrites the rows of the cells concerned in place
    instead of rebuilding every state's successors (a replan's model update then costs the
    size of the change, not of the MDP). Everything it reads of the world model is read box
    by box: nothing the size of the whole grid is allocated."""

    def __init__(
        self,
        grid: Grid,
        pipeline: Pipeline,
        rewards: PipelineRewardSpec,
        energy: EnergyModel,
        gamma: float,
        margin: int | None,
    ) -> None:
        self.grid, self.pipeline = grid, pipeline
        self.rewards, self.energy, self.gamma, self.margin = rewards, energy, gamma, margin
        self._entry: _Entry | None = None
        self.key: tuple[object, ...] | None = None
        self.rows_rebuilt = 0

    def boxes(self, sensor: SensorLevels, first_phase: int, vehicle: Cell | None) -> list[PhaseBox]:
        """The planning boxes with the cache's own margin and a one-box approach."""
        start = vehicle if vehicle is not None else self.pipeline.entrance
        margin = effective_margin(self.margin, sensor)
        return phase_boxes(self.grid, self.pipeline, first_phase, start, margin)

    def mdp(
        self,
        model: WorldModel,
        sensor: SensorLevels,
        first_phase: int,
        vehicle: Cell | None,
        boxes: list[PhaseBox] | None = None,
        speed_factor: float = 1.0,
    ) -> PipelineMDP:
        """The MDP on `boxes` (default: :meth:`boxes`), patched or built, its energy that of
        speed factor `speed_factor` (module docstring; part of the key)."""
        if boxes is None:
            boxes = self.boxes(sensor, first_phase, vehicle)
        facts = _BoxFacts.of(model, boxes)
        K = 2 if any(bool(x.strength.any()) for x in facts) else 1  # a current in the boxes
        f = min(1.0, float(speed_factor))
        key = (sensor, first_phase, tuple((b.lo, b.hi, b.goal, b.exit_value) for b in boxes), K, f)
        entry = self._entry
        if entry is None or key != self.key or _unblocked(entry.facts, facts):
            self._entry = self._build(boxes, facts, K, sensor, f)
            self.key = key
        else:
            self._patch(entry, facts, sensor, f)
        assert self._entry is not None
        return self._entry.pmdp

    def _build(
        self,
        boxes: list[PhaseBox],
        facts: list[_BoxFacts],
        K: int,
        sensor: SensorLevels,
        speed_factor: float = 1.0,
    ) -> _Entry:
        tables = [
            _box_tables(i, boxes, self.pipeline, f.blocked, sensor) for i, f in enumerate(facts)
        ]
        S = boxes[-1].offset + boxes[-1].n_states + 1
        next_state = np.empty((S, N_ACTIONS, K), dtype=np.int32)
        prob = np.empty((S, N_ACTIONS, K))
        reward = np.empty((S, N_ACTIONS))
        arrays = (next_state, prob, reward)
        for t, f in zip(tables, facts, strict=True):
            rows = np.arange(len(t.cells))
            _write_rows(
                t,
                rows,
                f.push,
                f.strength,
                sensor,
                self.rewards,
                self.energy,
                arrays,
                speed_factor,
            )
        terminal = np.zeros(S, dtype=bool)
        for t, f in zip(tables, facts, strict=True):
            t.sealed = np.zeros(len(t.cells), dtype=bool)
            _seal(t, f.blocked.ravel(), arrays, terminal)
        _seal_states(np.array([S - 1]), arrays, terminal)
        mdp = TabularMDP(next_state, prob, reward, self.gamma, terminal, ACTION_NAMES)
        self.rows_rebuilt = S - 1
        return _Entry(PipelineMDP(mdp, boxes, self.pipeline, sensor), tables, facts)

    def _patch(
        self,
        entry: _Entry,
        facts: list[_BoxFacts],
        sensor: SensorLevels,
        speed_factor: float = 1.0,
    ) -> None:
        """Rewrite the rows of the cells whose believed current changed or that lie within
        two cells of a newly blocked one (a row reads its cell's neighbours and their
        neighbours), box by box."""
        mdp = entry.pmdp.mdp
        arrays = (mdp.next_state, mdp.prob, mdp.reward)
        self.rows_rebuilt = 0
        for t, old, new in zip(entry.tables, entry.facts, facts, strict=True):
            changed = ((new.push != old.push) | (new.strength != old.strength)).ravel()
            fresh = new.blocked & ~old.blocked
            if fresh.any():
                rows_nbr = np.flatnonzero(_near(fresh, 1))
                t.nbr[rows_nbr] = _neighbours(t.box, new.blocked, t.cells[rows_nbr])
                changed |= _near(fresh, 2)
                _seal(t, fresh.ravel(), arrays, mdp.terminal_mask)
            if t.sealed is not None:
                changed &= ~t.sealed  # terminal: stays absorbing
            rows = np.flatnonzero(changed)
            if len(rows) == 0:
                continue
            _write_rows(
                t,
                rows,
                new.push,
                new.strength,
                sensor,
                self.rewards,
                self.energy,
                arrays,
                speed_factor,
            )
            self.rows_rebuilt += len(rows) * N_HEADINGS
        entry.facts = facts


def _seal(
    t: _BoxTables,
    cells: NDArray[np.bool_],
    mdp_arrays: tuple[NDArray[np.integer[Any]], NDArray[np.float64], NDArray[np.float64]],
    terminal: NDArray[np.bool_],
) -> None:
    """Make the states of the box cells `cells` (a flat mask) terminal: every move into a
    blocked cell is refused, so no state reaches them, and as terminal states their value is
    0 at once (an obstacle's inside cannot reach `done`: its values would converge at rate
    gamma, the slowest part of a solve). The table keeps them in `sealed`."""
    assert t.sealed is not None
    t.sealed |= cells
    local = np.flatnonzero(cells)[:, None] * N_HEADINGS + np.arange(N_HEADINGS)
    _seal_states((t.box.offset + local).ravel(), mdp_arrays, terminal)


def _seal_states(
    idx: NDArray[np.integer[Any]],
    mdp_arrays: tuple[NDArray[np.integer[Any]], NDArray[np.float64], NDArray[np.float64]],
    terminal: NDArray[np.bool_],
) -> None:
    """States `idx` absorbing with reward 0 and terminal, in place."""
    next_state, prob, reward = mdp_arrays
    next_state[idx], prob[idx], reward[idx] = idx[:, None, None], 0.0, 0.0
    prob[idx, :, 0] = 1.0
    terminal[idx] = True


def _unblocked(old: list[_BoxFacts], new: list[_BoxFacts]) -> bool:
    """Is a cell the cached model holds blocked no longer blocked? (then it is rebuilt)"""
    return any(bool((o.blocked & ~n.blocked).any()) for o, n in zip(old, new, strict=True))


def _near(mask: NDArray[np.bool_], radius: int) -> NDArray[np.bool_]:
    """Flat mask of the cells of a box within Chebyshev `radius` of a True cell of `mask`
    (the box's own (nx, ny, nz) mask)."""
    if radius > 0 and mask.any():
        mask = maximum_filter(mask, size=2 * radius + 1, mode="constant", cval=False)
    return mask.ravel()


def transition_reward(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    phase: int,
    cell: Cell,
    next_cell: Cell,
) -> float:
    """r(p, s, s') of the module docstring for one realised transition, energy excluded:
    the reward the MDP's rows are built from (for environments that step the true world)."""
    c = np.array([cell, next_cell], dtype=np.int64)
    advance = bool(leg_done(pipeline, sensor.view, phase, c[1:])[0])
    if phase == 0:
        return rewards.entrance if advance else 0.0
    seg = pipeline.segments[phase - 1]
    along, offset = seg.along(c), seg.offset(c)
    level = np.where(offset <= sensor.view, sensor.level(offset), np.nan)
    last = phase == len(pipeline.segments)
    r = _progress_reward(
        along[1:] - along[0], level[1:], np.array([advance]), last, sensor, rewards
    )
    return float(r[0])


def _progress_reward(
    du: NDArray[np.float64],
    level: NDArray[np.float64],
    advance: NDArray[np.bool_],
    last: bool,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
) -> NDArray[np.float64]:
    """The tracking reward of the module docstring from the progress du, the sensor level at
    the successor (NaN: out of view) and whether the step completes the leg."""
    top = sensor.levels[0]
    r = np.where(np.isnan(level), sensor.lost, np.nan_to_num(level) * np.maximum(du, 0.0))
    r = r - top * np.maximum(-du, 0.0)
    if last:
        r = r + np.where(advance, rewards.completion, 0.0)
    return r


def advance_phase(pipeline: Pipeline, phase: int, cell: Cell, view: int) -> int:
    """The mission progress after reaching `cell`: the same rule the MDP's phases follow.

    Returns len(legs) + 1 once the last leg is done.
    """
    segs = pipeline.segments
    while phase <= len(segs):
        if phase == 0:
            done = cell == pipeline.entrance
        else:
            seg = segs[phase - 1]
            c = np.asarray([cell])
            done = bool(seg.along(c)[0] >= seg.length and seg.offset(c)[0] <= view)
        if not done:
            break
        phase += 1
    return phase
