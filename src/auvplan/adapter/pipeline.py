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

Rewards (thesis 5.2), for a transition (p, s) -> (p', s') under action a:

    approach:  r = entrance * [p' = 1]                       (+10 at the entrance point)
    tracking:  r = level(offset(s')) - top + gamma * Phi(p', s') - Phi(p, s)
                   + completion * [p' = done]
    always:    - energy_per_wh * E(a, current at s)

level() is the sensor's table by the distance to the leg (camera: +1 on it, +0.5 and +0.25
at one and two cells, -2 beyond its view; sonar: its own table), top = level(0), and
Phi(p, s) = top * (arc length of the leg start + the projection of s on the leg). Phi is a
potential of the progress made along the pipeline: each cell advanced on the pipeline earns
top, so a step that advances one cell at drift d earns exactly the thesis's level(d), while
a step that does not advance costs level(d) - top <= 0. Any loop returns at most 0 before
energy (potential differences telescope), so the only way to collect reward is to inspect
the pipeline to its end.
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
        table = np.array(self.levels + (self.lost,))
        return table[np.minimum(offset, len(self.levels))]


@dataclass(frozen=True)
class PipelineRewardSpec:
    entrance: float
    completion: float
    energy_per_wh: float


@dataclass
class PipelineMDP:
    """The MDP with its state encoding."""

    mdp: TabularMDP
    grid: Grid
    first_phase: int
    n_phases: int
    pipeline: Pipeline
    sensor: SensorLevels

    @property
    def done(self) -> int:
        return self.mdp.n_states - 1

    def encode(self, phase: int, cell: Cell, heading: int) -> int:
        c = int(self.grid.cell_index(np.asarray(cell)))
        return ((phase - self.first_phase) * self.grid.n_cells + c) * N_HEADINGS + heading

    def decode(self, s: int) -> tuple[int, Cell, int] | None:
        if s == self.done:
            return None
        heading = s % N_HEADINGS
        rest = s // N_HEADINGS
        phase, c = divmod(rest, self.grid.n_cells)
        g = self.grid
        x, yz = divmod(c, g.ny * g.nz)
        y, z = divmod(yz, g.nz)
        return phase + self.first_phase, (x, y, z), heading


def leg_done(pipeline: Pipeline, view: int, grid: Grid) -> list[NDArray[np.bool_]]:
    """For phase p (0 = approach), which cells complete it."""
    cells = grid.all_cells()
    out = [np.all(cells == np.asarray(pipeline.entrance), axis=1)]
    for seg in pipeline.segments:
        out.append((seg.along(cells) >= seg.length) & (seg.offset(cells) <= view))
    return out


def build_pipeline_mdp(
    grid: Grid,
    model: WorldModel,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
    gamma: float,
    first_phase: int = 0,
) -> PipelineMDP:
    """Assemble the successor arrays for phases first_phase .. n_legs (see module doc)."""
    pipeline = model.pipeline
    if pipeline is None:
        raise ValueError("the world model has no pipeline")
    segs = pipeline.segments
    n_phases = len(segs) + 1 - first_phase
    cells = grid.all_cells()
    n_cells = grid.n_cells
    blocked = grid.occupancy(model.blocked).ravel()
    cur_dir, cur_str = model.current_fields()

    # moves: (n_cells, H, A)
    h_idx = np.arange(N_HEADINGS)[:, None]
    a_idx = np.arange(N_ACTIONS)[None, :]
    delta, new_h = action_effect(a_idx, h_idx)  # (H, A, 3), (H, A)
    c1 = cells[:, None, None, :] + delta[None]
    ok = grid.in_bounds(c1)
    c1_idx = np.where(ok, grid.cell_index(np.where(ok[..., None], c1, 0)), -1)
    own = np.arange(n_cells)[:, None, None]
    c1_idx = np.where((c1_idx < 0) | blocked[np.maximum(c1_idx, 0)], own, c1_idx)
    c1_idx = np.broadcast_to(c1_idx, (n_cells, N_HEADINGS, N_ACTIONS))

    has_current = bool(np.any(cur_str > 0))
    K = 2 if has_current else 1
    if has_current:
        c2 = cells[c1_idx] + cur_dir[:, None, None, :]
        ok2 = grid.in_bounds(c2)
        c2_idx = np.where(ok2, grid.cell_index(np.where(ok2[..., None], c2, 0)), -1)
        c2_idx = np.where((c2_idx < 0) | blocked[np.maximum(c2_idx, 0)], c1_idx, c2_idx)
        p_push = np.broadcast_to(cur_str[:, None, None], c1_idx.shape)
        succ_cell = np.stack([c1_idx, c2_idx], axis=-1)
        succ_prob = np.stack([1.0 - p_push, p_push], axis=-1)
    else:
        succ_cell = c1_idx[..., None]
        succ_prob = np.ones(c1_idx.shape + (1,))
    succ_head = np.broadcast_to(new_h[None, :, :, None], succ_cell.shape)

    step_e = energy.step_energy(
        a_idx[None], h_idx[None], cur_dir[:, None, None, :], cur_str[:, None, None]
    )
    energy_cost = rewards.energy_per_wh * np.broadcast_to(step_e, c1_idx.shape)

    done_masks = leg_done(pipeline, sensor.view, grid)
    top = sensor.levels[0]
    phi, level = _potentials(pipeline, sensor, cells, top)

    S = n_phases * n_cells * N_HEADINGS + 1
    done = S - 1
    next_state = np.empty((S, N_ACTIONS, K), dtype=np.int32)
    prob = np.zeros((S, N_ACTIONS, K))
    reward = np.zeros((S, N_ACTIONS))
    block = n_cells * N_HEADINGS
    for local in range(n_phases):
        p = local + first_phase
        advance = done_masks[p][succ_cell]
        last = p == len(segs)
        nxt = np.where(
            advance,
            done if last else (local + 1) * block + succ_cell * N_HEADINGS + succ_head,
            local * block + succ_cell * N_HEADINGS + succ_head,
        )
        r = _phase_reward(p, advance, last, succ_cell, phi, level, top, rewards, gamma)
        sl = slice(local * block, (local + 1) * block)
        next_state[sl] = nxt.reshape(block, N_ACTIONS, K)
        prob[sl] = succ_prob.reshape(block, N_ACTIONS, K)
        expected = (succ_prob * r).sum(-1)
        if p >= 1:
            expected = expected - phi[p][:, None, None]
        reward[sl] = (expected - energy_cost).reshape(block, N_ACTIONS)
    next_state[done] = done
    prob[done] = 0.0
    prob[done, :, 0] = 1.0
    terminal = np.zeros(S, dtype=bool)
    terminal[done] = True
    mdp = TabularMDP(next_state, prob, reward, gamma, terminal, ACTION_NAMES)
    return PipelineMDP(mdp, grid, first_phase, n_phases, pipeline, sensor)


def _potentials(
    pipeline: Pipeline, sensor: SensorLevels, cells: NDArray[np.int64], top: float
) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]]:
    """Phi(p, cell) and level(p, cell) for every phase; phase 0 (approach) has none."""
    zeros = np.zeros(len(cells))
    phi, level = [zeros], [zeros]
    for seg in pipeline.segments:
        phi.append(top * (seg.arc_start + seg.along(cells)))
        level.append(sensor.level(seg.offset(cells)))
    phi.append(np.full(len(cells), top * pipeline.length))  # the done state's potential
    return phi, level


def _phase_reward(
    p: int,
    advance: NDArray[np.bool_],
    last: bool,
    succ_cell: NDArray[np.int64],
    phi: list[NDArray[np.float64]],
    level: list[NDArray[np.float64]],
    top: float,
    rewards: PipelineRewardSpec,
    gamma: float,
) -> NDArray[np.float64]:
    """The successor-dependent part of the reward (the -Phi(p, s) term is added by the caller)."""
    if p == 0:
        return np.where(advance, rewards.entrance, 0.0)
    phi_next = np.where(advance, phi[p + 1][succ_cell], phi[p][succ_cell])
    r = level[p][succ_cell] - top + gamma * phi_next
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
