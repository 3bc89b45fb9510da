"""The pipeline tracking MDP, built from the vehicle's world model.

State: (phase, cell, heading), plus one absorbing `done` state. Phase 0 is the approach to
the pipeline's entrance; phase j + 1 is the tracking of leg j. Keeping the leg in the state
makes progress along the pipeline part of the state, so reward cannot be farmed by looping
and the inspection cannot be skipped by cutting to a later leg.

Actions: the seven simple actions (forward, backward, turn left/right, up, down, hover).

Transitions: the action's move (a move out of the grid or into a cell the world model knows
to be blocked leaves the vehicle in place), then, inside a current the model believes in,
a push one cell along its direction with the believed strength as probability (K = 2).
Leg j is done when the vehicle reaches the leg's end (projection at the end, within the
sensor's view); the approach is done on reaching the entrance point.

Planning boxes: each phase's states cover the cells of a box around what that phase is
about (the approach: the vehicle and the entrance; leg j: the leg), grown by `margin` cells
on every side and clipped to the grid; a move out of the box is refused like a move out of
the grid. Far-away cells cannot be part of a good plan (every step out of the sensor's view
costs), so the boxes shrink the MDP several times over without changing the plans that
matter. `margin=None` plans on the whole grid.

Rewards (thesis 5.2), for a transition (p, s) -> (p', s') under action a, where
u(s) is the distance along the leg of the projection of s and du = u(s') - u(s) is the
progress the step made along the pipeline (-1, 0 or +1 cell):

    approach:  r = entrance * [p' = 1]                    (+10 at the entrance point)
    tracking:  r = level(d(s')) * max(du, 0)  if the sensor sees the pipeline from s'
               r = lost                       otherwise (the camera cannot see it: -2)
                   - top * max(-du, 0)        (going back along the pipeline)
                   + completion * [p' = done]
    always:    - energy_per_wh * E(a, current at s)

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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import ACTION_NAMES, N_ACTIONS, N_HEADINGS, Cell, Grid, action_effect
from auvplan.world.model import WorldModel
from auvplan.world.objects import Pipeline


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
    """The cells of one phase's states: the inclusive box lo..hi, from state `offset` on."""

    phase: int
    lo: Cell
    hi: Cell
    offset: int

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

    def encode(self, phase: int, cell: Cell, heading: int) -> int:
        box = self.boxes[phase - self.first_phase]
        local = int(box.local_index(np.asarray(cell)))
        if local < 0:
            raise ValueError(f"cell {cell} is outside the planning box of phase {phase}")
        return box.offset + local * N_HEADINGS + heading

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
    grid: Grid, pipeline: Pipeline, first_phase: int, vehicle: Cell, margin: int | None
) -> list[PhaseBox]:
    """The planning box of every phase from `first_phase` on (see the module docstring)."""
    boxes, offset = [], 0
    segs = pipeline.segments
    for p in range(first_phase, len(segs) + 1):
        if margin is None:
            lo, hi = (0, 0, 0), (grid.nx - 1, grid.ny - 1, grid.nz - 1)
        else:
            pts = [pipeline.entrance] if p == 0 else [segs[p - 1].start, segs[p - 1].end]
            if p == first_phase:
                pts.append(vehicle)
            arr = np.array(pts)
            lo_a = np.maximum(arr.min(0) - margin, 0)
            hi_a = np.minimum(arr.max(0) + margin, np.array(grid.shape) - 1)
            lo = (int(lo_a[0]), int(lo_a[1]), int(lo_a[2]))
            hi = (int(hi_a[0]), int(hi_a[1]), int(hi_a[2]))
        box = PhaseBox(p, lo, hi, offset)
        boxes.append(box)
        offset += box.n_states
    return boxes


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
) -> PipelineMDP:
    """Assemble the successor arrays for phases first_phase .. n_legs (see module doc)."""
    pipeline = model.pipeline
    if pipeline is None:
        raise ValueError("the world model has no pipeline")
    if margin is not None:
        margin = max(margin, sensor.view + 1)
    start = vehicle if vehicle is not None else pipeline.entrance
    boxes = phase_boxes(grid, pipeline, first_phase, start, margin)
    blocked = grid.occupancy(model.blocked)
    cur_dir, cur_str = model.current_fields()
    K = 2 if bool(np.any(cur_str > 0)) else 1
    parts = [
        _phase_arrays(
            box, boxes, grid, pipeline, blocked, cur_dir, cur_str, K, sensor, rewards, energy
        )
        for box in boxes
    ]
    S = boxes[-1].offset + boxes[-1].n_states + 1
    done_row = (np.full((1, N_ACTIONS, K), S - 1), _unit_prob(K), np.zeros((1, N_ACTIONS)))
    next_state = np.concatenate([p[0] for p in parts] + [done_row[0]]).astype(np.int32)
    prob = np.concatenate([p[1] for p in parts] + [done_row[1]])
    reward = np.concatenate([p[2] for p in parts] + [done_row[2]])
    terminal = np.zeros(S, dtype=bool)
    terminal[-1] = True
    mdp = TabularMDP(next_state, prob, reward, gamma, terminal, ACTION_NAMES)
    return PipelineMDP(mdp, boxes, pipeline, sensor)


def _unit_prob(K: int) -> NDArray[np.float64]:
    p = np.zeros((1, N_ACTIONS, K))
    p[..., 0] = 1.0
    return p


UNIT_MOVES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, -1], [0, 0, 1], [0, 0, 0]],
    dtype=np.int64,
)


def _move_id(delta: NDArray[np.int64]) -> NDArray[np.int64]:
    """Index into UNIT_MOVES of each displacement (..., 3)."""
    eq = np.all(delta[..., None, :] == UNIT_MOVES, axis=-1)
    return np.argmax(eq, axis=-1)


def _neighbours(
    box: PhaseBox, grid: Grid, blocked: NDArray[np.bool_], cells: NDArray[np.int64]
) -> NDArray[np.int64]:
    """(m, 7) local index reached from each box cell by each unit move; a move out of the
    grid or the box or into a blocked cell leaves the vehicle where it is."""
    target = cells[:, None, :] + UNIT_MOVES[None]
    local = box.local_index(target)
    safe = np.clip(target, 0, np.array(grid.shape) - 1)
    ok = grid.in_bounds(target) & (local >= 0) & ~blocked[safe[..., 0], safe[..., 1], safe[..., 2]]
    return np.where(ok, local, np.arange(len(cells))[:, None])


def _phase_arrays(
    box: PhaseBox,
    boxes: list[PhaseBox],
    grid: Grid,
    pipeline: Pipeline,
    blocked: NDArray[np.bool_],
    cur_dir: NDArray[np.int64],
    cur_str: NDArray[np.float64],
    K: int,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """next_state, prob and reward rows of one phase's states, all (m, H, A[, K]) arrays of
    box-local cell indices until the final state numbering."""
    cells = box.cells()  # (m, 3)
    m = len(cells)
    gidx = grid.cell_index(cells)
    nbr = _neighbours(box, grid, blocked, cells)
    h_idx = np.arange(N_HEADINGS)[:, None]
    a_idx = np.arange(N_ACTIONS)[None, :]
    delta, new_h = action_effect(a_idx, h_idx)  # (H, A, 3), (H, A)
    c1 = nbr[:, _move_id(delta)]  # (m, H, A)
    if K == 2:
        push = _move_id(cur_dir[gidx])  # (m,): 6 = no current
        c2 = nbr[c1, push[:, None, None]]
        p_push = np.broadcast_to(cur_str[gidx][:, None, None], c1.shape)
        succ = np.stack([c1, c2], axis=-1)  # (m, H, A, 2)
        prob = np.stack([1.0 - p_push, p_push], axis=-1)
    else:
        succ = c1[..., None]
        prob = np.ones((*c1.shape, 1))
    succ_h = np.broadcast_to(new_h[None, :, :, None], succ.shape)

    p = box.phase
    last = p == len(pipeline.segments)
    done_cell = leg_done(pipeline, sensor.view, p, cells)
    if last:
        adv_state = np.full(m, boxes[-1].offset + boxes[-1].n_states)
        adv_idx = np.broadcast_to(adv_state[succ], succ.shape)
    else:
        nxt_box = boxes[p + 1 - boxes[0].phase]
        nxt_local = nxt_box.local_index(cells)
        done_cell &= nxt_local >= 0
        adv_idx = nxt_box.offset + nxt_local[succ] * N_HEADINGS + succ_h
    advance = done_cell[succ]
    stay_idx = box.offset + succ * N_HEADINGS + succ_h
    next_state = np.where(advance, adv_idx, stay_idx)

    r = _transition_reward(p, advance, last, cells, succ, pipeline, sensor, rewards)
    step_e = energy.step_energy(
        a_idx[None], h_idx[None], cur_dir[gidx][:, None, None, :], cur_str[gidx][:, None, None]
    )
    reward = (prob * r).sum(-1) - rewards.energy_per_wh * step_e
    shape = (box.n_states, N_ACTIONS, K)
    return next_state.reshape(shape), prob.reshape(shape), reward.reshape(shape[:2])


def _transition_reward(
    p: int,
    advance: NDArray[np.bool_],
    last: bool,
    cells: NDArray[np.int64],
    succ: NDArray[np.int64],
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
) -> NDArray[np.float64]:
    """r(p, s, s') of the module docstring, for every (cell, heading, action, successor);
    `succ` holds box-local indices of the successor cells."""
    if p == 0:
        return np.where(advance, rewards.entrance, 0.0)
    seg = pipeline.segments[p - 1]
    along = seg.along(cells)
    offset = seg.offset(cells)
    du = along[succ] - along[:, None, None, None]
    top = sensor.levels[0]
    level = np.where(offset <= sensor.view, sensor.level(offset), np.nan)[succ]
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
